//! [`Service`]: iceoryx2's `ipc::Service` with every building block that iceoryx2 0.10 keeps
//! in POSIX shared memory (`/dev/shm`, one flat namespace every local user can list, create
//! in and, for its `*global_mgmt` segment, write) replaced by its file-backed counterpart
//! under the root directory. The files are memory-mapped exactly as the POSIX objects are;
//! on a tmpfs root (`/run/sea`, `$XDG_RUNTIME_DIR`, `/dev/shm/sea-<uid>`) they are the same
//! kind of pages.
//!
//! | concept | `ipc::Service` (0.10) | [`Service`] |
//! |---|---|---|
//! | global management segment, service dynamic configs, connections, data segments, event state | `/dev/shm/<prefix>…` | `<root>/<prefix>…` |
//! | static service configs, node details, monitoring locks, event sockets | under the root | under the root (same) |
//!
//! Nothing of it is outside the root directory, so whoever cannot enter that directory can
//! neither read, write, create, replace nor delete any of it (finding 5 of issue 13: a
//! world-writable `/dev/shm/iox2_…global_mgmt`, whose name did not depend on the root, let
//! any user block every node creation).
//!
//! iceoryx2 0.10 implements a service type by `Service` and the hidden marker trait
//! `ServiceInternal` (public, `#[doc(hidden)]`, with default methods only); the file-backed
//! implementations are public in `iceoryx2-cal` (`dynamic_storage::file`,
//! `shared_memory::file`, `zero_copy_connection::file`). Both ends of a connection must use
//! this same type: sead and `sea-client` do.

use core::fmt::Debug;

use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::trigger::State;
use iceoryx2_cal::event::trigger::unix_datagram_socket::GenericUnixDatagramSocketTrigger;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, hash, monitoring, reactor, resizable_shared_memory,
    serialize, shared_memory, static_storage, zero_copy_connection,
};

/// The iceoryx2 service type of sead and its clients: `Node<sea_ipc::Service>`; every
/// resource is a file under the configured root directory (module docs).
#[derive(Debug, Clone)]
pub struct Service {}

/// A file under the root directory, memory-mapped.
type FileStorage<T> = dynamic_storage::file::Storage<T>;

impl iceoryx2::service::Service for Service {
    type StaticStorage = static_storage::file::Storage;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = FileStorage<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = FileStorage<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::file::Memory<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::dynamic::DynamicMemory<
        PoolAllocator,
        shared_memory::file::Memory<PoolAllocator>,
    >;
    type Connection = zero_copy_connection::file::Connection;
    type Event = GenericUnixDatagramSocketTrigger<
        RelocatableCountingBitSet,
        FileStorage<State<RelocatableCountingBitSet, ()>>,
    >;
    type Monitoring = monitoring::file_lock::FileLockMonitoring;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        FileStorage<KeyType>;
    type BlackboardPayload = shared_memory::file::Memory<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<Service> for Service {}
