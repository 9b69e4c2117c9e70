//! The boundary between the RT core and the IPC layer (`/work/notes/daemon-ipc-boundary.md`).
//!
//! The RT loop never calls iceoryx2; the IPC layer never touches CAN. They meet here:
//!
//! - [`SetpointSource`]: what the RT loop reads each cycle (newest setpoint frame per client);
//! - [`TelemetrySink`]: where the RT loop puts each cycle's telemetry and the cycle event;
//! - [`Ownership`]: one owner client id per actuator, written by the IPC thread, read by the
//!   RT thread, lock-free;
//! - [`RtCommand`] / [`RtReply`]: requests the IPC thread has validated (ownership, bounds),
//!   applied by the RT thread at the end of a cycle (DESIGN.md §2 step 8), and its answers,
//!   through two bounded lock-free single-producer single-consumer queues ([`spsc`]);
//! - [`LoopStatus`]: what the RT thread tells everyone else (cycle counter for the watchdog,
//!   degraded flags, whether bring-up finished);
//! - [`DaemonDescription`]: the static facts the IPC layer needs to answer `GetInfo` and to
//!   validate gains and setpoints.
//!
//! It also holds the in-memory implementations the daemon's `--sim` mode (until the IPC layer
//! is wired) and the in-process tests use: [`memory_setpoints`] and [`LatestTelemetry`].

use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};

use sea_protocol::reference_node::DriveKind;
use sea_protocol::shm::control::{ControlResult, DaemonInfo, GainBounds, Gains};
use sea_protocol::shm::setpoint::{SetpointBounds, SetpointFrame};
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_protocol::shm::{ActuatorMask, FixedName, FixedPath, MAX_ACTUATORS};

/// Setpoint frames the RT loop takes per cycle at most (one, the newest, per client).
pub const MAX_CLIENTS: usize = 16;

/// Capacity of each of the command and reply queues the daemon creates.
pub const COMMAND_QUEUE_CAPACITY: usize = 64;

/// What the RT loop reads each cycle: the newest setpoint frame per publisher.
pub trait SetpointSource {
    /// Calls `f` for every setpoint frame received since the last call (bounded: at most
    /// [`MAX_CLIENTS`] frames, the newest per client). RT-safe: no allocation, no locks, no
    /// blocking. The RT loop checks each frame (header, ownership, bounds) itself.
    fn drain(&mut self, f: &mut dyn FnMut(&SetpointFrame));
}

/// Where the RT loop puts each cycle's telemetry. RT-safe: no allocation, no locks, no
/// blocking; a failure to deliver is the sink's to count, never the loop's to wait for.
pub trait TelemetrySink {
    /// Publishes this cycle's frame (called once per cycle, after the RPDOs were sent).
    fn publish(&mut self, frame: &TelemetryFrame);
    /// Notifies the cycle event (called right after [`publish`](Self::publish)).
    fn notify_cycle(&mut self);
}

/// One owner client id per actuator (0 = unowned), shared lock-free between the IPC thread
/// (which claims and releases) and the RT thread (which accepts setpoints only from the
/// owner).
#[derive(Debug)]
pub struct Ownership {
    owners: [AtomicU64; MAX_ACTUATORS],
}

impl Default for Ownership {
    fn default() -> Self {
        Self::new()
    }
}

impl Ownership {
    /// Every actuator unowned.
    pub fn new() -> Self {
        Self {
            owners: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    /// The owner of actuator `index` (0: unowned or no such actuator).
    pub fn owner(&self, index: usize) -> u64 {
        self.owners
            .get(index)
            .map_or(0, |o| o.load(Ordering::Acquire))
    }

    /// Makes `client` (non-zero) the owner of `index` if it is unowned or already
    /// `client`'s. Fails with the current owner (0 for an invalid index or client id).
    pub fn try_claim(&self, index: usize, client: u64) -> Result<(), u64> {
        let Some(slot) = self.owners.get(index) else {
            return Err(0);
        };
        if client == 0 {
            return Err(0);
        }
        match slot.compare_exchange(0, client, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => Ok(()),
            Err(current) if current == client => Ok(()),
            Err(current) => Err(current),
        }
    }

    /// Releases `index` if `client` owns it; returns whether it did.
    pub fn release(&self, index: usize, client: u64) -> bool {
        self.owners.get(index).is_some_and(|slot| {
            client != 0
                && slot
                    .compare_exchange(client, 0, Ordering::AcqRel, Ordering::Acquire)
                    .is_ok()
        })
    }

    /// The actuators `client` owns.
    pub fn owned_by(&self, client: u64) -> ActuatorMask {
        let mut mask = ActuatorMask::EMPTY;
        if client != 0 {
            for (i, slot) in self.owners.iter().enumerate() {
                if slot.load(Ordering::Acquire) == client {
                    mask.insert(i);
                }
            }
        }
        mask
    }
}

/// Why actuators go to their safe state through [`RtCommand::ReleaseToSafe`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ReleaseReason {
    /// The owner released them: zero force, force loop disabled, no fault.
    Released,
    /// The owner died: zero force, force loop disabled, `CLIENT_LOST` latched until cleared.
    ClientLost,
}

/// A request the IPC thread has validated (version, ownership, gain bounds) for the RT thread
/// to apply at the end of a cycle. Each command concerns a set of actuators and is applied to
/// all of them or (if any cannot take it) to none; `request_id` comes back in the [`RtReply`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RtCommand {
    /// Enable the force loop (refused with `Faulted` while a fault is latched, `NotReady`
    /// while a drive is still bringing up).
    Enable {
        /// Echoed in the reply.
        request_id: u64,
        /// The actuators.
        actuators: ActuatorMask,
    },
    /// Disable the force loop: zero force, drive stays operational (state Ready).
    Disable {
        /// Echoed in the reply.
        request_id: u64,
        /// The actuators.
        actuators: ActuatorMask,
    },
    /// Clear latched faults (the supervisor goes back to bringing up the drive).
    ClearFaults {
        /// Echoed in the reply.
        request_id: u64,
        /// The actuators.
        actuators: ActuatorMask,
    },
    /// Replace the force-loop gains (already checked against
    /// [`ActuatorDescription::gain_bounds`]; the RT thread checks again and refuses with
    /// `InvalidGains` rather than apply gains its law cannot take).
    SetGains {
        /// Echoed in the reply.
        request_id: u64,
        /// The actuators.
        actuators: ActuatorMask,
        /// The new gains.
        gains: Gains,
    },
    /// The owner released the actuators or died: safe state (zero force, loop disabled).
    /// Never refused; the reply carries `request_id` (0 if the IPC layer needs none).
    ReleaseToSafe {
        /// Echoed in the reply.
        request_id: u64,
        /// The actuators.
        actuators: ActuatorMask,
        /// Why.
        reason: ReleaseReason,
    },
}

impl RtCommand {
    /// The request id to echo.
    pub const fn request_id(&self) -> u64 {
        match *self {
            Self::Enable { request_id, .. }
            | Self::Disable { request_id, .. }
            | Self::ClearFaults { request_id, .. }
            | Self::SetGains { request_id, .. }
            | Self::ReleaseToSafe { request_id, .. } => request_id,
        }
    }

    /// The actuators concerned.
    pub const fn actuators(&self) -> ActuatorMask {
        match *self {
            Self::Enable { actuators, .. }
            | Self::Disable { actuators, .. }
            | Self::ClearFaults { actuators, .. }
            | Self::SetGains { actuators, .. }
            | Self::ReleaseToSafe { actuators, .. } => actuators,
        }
    }
}

/// The RT thread's answer to an [`RtCommand`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtReply {
    /// Applied to every actuator of the command.
    Done {
        /// The command's request id.
        request_id: u64,
    },
    /// Applied to none.
    Refused {
        /// The command's request id.
        request_id: u64,
        /// Why, as the contract's result code (`Faulted`, `NotReady`, `InvalidGains`,
        /// `NoSuchActuator`).
        result: ControlResult,
        /// The first actuator that could not take the command.
        actuator: u32,
        /// The [`FaultFlags`](sea_protocol::shm::telemetry::FaultFlags) bits of the fault
        /// conditions the refusal waits for (0: none, or not a fault).
        detail: u32,
    },
}

/// What the RT thread publishes about itself for the non-RT threads (watchdog, IPC, status).
#[derive(Debug, Default)]
pub struct LoopStatus {
    cycle: AtomicU64,
    degraded: AtomicU32,
    ready: AtomicBool,
}

impl LoopStatus {
    /// Completed cycles (the watchdog pings only while this advances).
    pub fn cycle(&self) -> u64 {
        self.cycle.load(Ordering::Acquire)
    }

    /// Records a completed cycle (RT thread).
    pub fn set_cycle(&self, cycle: u64) {
        self.cycle.store(cycle, Ordering::Release);
    }

    /// [`DegradedFlags`](sea_protocol::shm::telemetry::DegradedFlags) bits of the RT bring-up.
    pub fn degraded(&self) -> u32 {
        self.degraded.load(Ordering::Acquire)
    }

    /// Sets the degraded bits (once, after RT bring-up).
    pub fn set_degraded(&self, bits: u32) {
        self.degraded.store(bits, Ordering::Release);
    }

    /// Whether every drive finished bring-up (successfully or into a latched fault).
    pub fn is_ready(&self) -> bool {
        self.ready.load(Ordering::Acquire)
    }

    /// Records that bring-up finished (RT thread).
    pub fn set_ready(&self, ready: bool) {
        self.ready.store(ready, Ordering::Release);
    }
}

/// Static facts about one actuator, for `GetInfo` and for validating requests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorDescription {
    /// Its name.
    pub name: FixedName,
    /// Its drive kind.
    pub kind: DriveKind,
    /// Gains `SetGains` may set.
    pub gain_bounds: GainBounds,
    /// Setpoints it accepts (the RT loop checks them too).
    pub setpoint_bounds: SetpointBounds,
}

/// Static facts about the daemon instance, handed to the IPC layer at start-up.
#[derive(Clone, Debug, PartialEq)]
pub struct DaemonDescription {
    /// The instance name (services live under `sea/<instance>/`).
    pub instance: FixedName,
    /// Loop period, ns.
    pub period_ns: u64,
    /// The robot file the daemon runs.
    pub robot_file: FixedPath,
    /// Per actuator index, in configuration order (at most [`MAX_ACTUATORS`]).
    pub actuators: Vec<ActuatorDescription>,
}

impl DaemonDescription {
    /// The info clients get in every control response (and recordings in `/sea/info`): this
    /// description with the run's epoch, degraded flags and current owners (their process
    /// ids are the control thread's to add: it knows the clients).
    pub fn info(&self, daemon_epoch: u64, degraded: u32, ownership: &Ownership) -> DaemonInfo {
        let mut info = DaemonInfo::EMPTY;
        info.actuator_count = self.actuators.len() as u32;
        info.period_ns = self.period_ns;
        info.daemon_epoch = daemon_epoch;
        info.daemon_pid = std::process::id();
        info.degraded = degraded;
        info.instance = self.instance;
        info.robot_file = self.robot_file;
        for (i, a) in self.actuators.iter().enumerate() {
            if let (Some(kind), Some(name), Some(owner)) = (
                info.actuator_kinds.get_mut(i),
                info.actuator_names.get_mut(i),
                info.owners.get_mut(i),
            ) {
                *kind = a.kind as u8;
                *name = a.name;
                *owner = ownership.owner(i);
            }
        }
        info
    }
}

/// What the IPC layer receives from the daemon: its ends of the shared state.
pub struct IpcPorts {
    /// The static description.
    pub description: DaemonDescription,
    /// Actuator ownership (IPC writes, RT reads).
    pub ownership: Arc<Ownership>,
    /// The RT loop's status.
    pub status: Arc<LoopStatus>,
    /// Commands to the RT thread.
    pub commands: spsc::Sender<RtCommand>,
    /// Its replies.
    pub replies: spsc::Receiver<RtReply>,
}

/// What the RT loop keeps: the other ends.
pub struct RtPorts {
    /// Actuator ownership.
    pub ownership: Arc<Ownership>,
    /// The loop's status, to update.
    pub status: Arc<LoopStatus>,
    /// Commands from the IPC thread.
    pub commands: spsc::Receiver<RtCommand>,
    /// Replies to it.
    pub replies: spsc::Sender<RtReply>,
}

/// Creates the shared state and both ends (queues of [`COMMAND_QUEUE_CAPACITY`]).
pub fn ports(description: DaemonDescription) -> (IpcPorts, RtPorts) {
    let ownership = Arc::new(Ownership::new());
    let status = Arc::new(LoopStatus::default());
    let (command_tx, command_rx) = spsc::channel(COMMAND_QUEUE_CAPACITY);
    let (reply_tx, reply_rx) = spsc::channel(COMMAND_QUEUE_CAPACITY);
    (
        IpcPorts {
            description,
            ownership: Arc::clone(&ownership),
            status: Arc::clone(&status),
            commands: command_tx,
            replies: reply_rx,
        },
        RtPorts {
            ownership,
            status,
            commands: command_rx,
            replies: reply_tx,
        },
    )
}

/// A bounded, preallocated, lock-free single-producer single-consumer queue of `Copy` items.
///
/// `send` and `recv` never allocate, lock or block; each end is used by one thread at a time
/// (they take `&mut self` and neither end is `Clone`).
pub mod spsc {
    use super::*;

    struct Ring<T> {
        slots: Box<[UnsafeCell<MaybeUninit<T>>]>,
        /// Items taken so far (written by the receiver only).
        head: AtomicUsize,
        /// Items put so far (written by the sender only).
        tail: AtomicUsize,
    }

    // SAFETY: a slot is written by the sender only while it is free (tail − head < capacity,
    // published to the receiver by the Release store of `tail`) and read by the receiver only
    // while it is full (published back by the Release store of `head`), so the two ends never
    // access the same slot at once; `T: Send` lets the items cross threads.
    unsafe impl<T: Copy + Send> Sync for Ring<T> {}

    /// The producing end.
    pub struct Sender<T> {
        ring: Arc<Ring<T>>,
    }

    /// The consuming end.
    pub struct Receiver<T> {
        ring: Arc<Ring<T>>,
    }

    /// A queue holding up to `capacity` items (at least 1), all slots allocated now.
    pub fn channel<T: Copy + Send>(capacity: usize) -> (Sender<T>, Receiver<T>) {
        let slots = (0..capacity.max(1))
            .map(|_| UnsafeCell::new(MaybeUninit::uninit()))
            .collect();
        let ring = Arc::new(Ring {
            slots,
            head: AtomicUsize::new(0),
            tail: AtomicUsize::new(0),
        });
        (
            Sender {
                ring: Arc::clone(&ring),
            },
            Receiver { ring },
        )
    }

    impl<T: Copy + Send> Sender<T> {
        /// Puts `item` at the back; gives it back if the queue is full.
        pub fn send(&mut self, item: T) -> Result<(), T> {
            let ring = &*self.ring;
            let tail = ring.tail.load(Ordering::Relaxed);
            let head = ring.head.load(Ordering::Acquire);
            if tail.wrapping_sub(head) >= ring.slots.len() {
                return Err(item);
            }
            let Some(slot) = ring.slots.get(tail % ring.slots.len()) else {
                return Err(item);
            };
            // SAFETY: the slot is free (see `Ring`'s Sync impl) and only this end writes.
            unsafe { (*slot.get()).write(item) };
            ring.tail.store(tail.wrapping_add(1), Ordering::Release);
            Ok(())
        }
    }

    impl<T: Copy + Send> Receiver<T> {
        /// Takes the item at the front, if any.
        pub fn recv(&mut self) -> Option<T> {
            let ring = &*self.ring;
            let head = ring.head.load(Ordering::Relaxed);
            let tail = ring.tail.load(Ordering::Acquire);
            if head == tail {
                return None;
            }
            let slot = ring.slots.get(head % ring.slots.len())?;
            // SAFETY: the slot was written and published by the sender's Release store of
            // `tail`, which the Acquire load above observed; `T: Copy`, so reading leaves
            // nothing to drop.
            let item = unsafe { (*slot.get()).assume_init() };
            ring.head.store(head.wrapping_add(1), Ordering::Release);
            Some(item)
        }
    }
}

/// An in-memory [`SetpointSource`]: setpoint frames sent through a preallocated SPSC queue
/// (from a test, or any thread in `--sim` mode without the IPC layer).
pub struct MemorySetpointSource {
    frames: spsc::Receiver<SetpointFrame>,
}

/// The writing end of [`MemorySetpointSource`].
pub struct MemorySetpointWriter {
    frames: spsc::Sender<SetpointFrame>,
}

/// An in-memory setpoint channel holding up to [`MAX_CLIENTS`] frames between two cycles.
pub fn memory_setpoints() -> (MemorySetpointWriter, MemorySetpointSource) {
    let (frames_tx, frames_rx) = spsc::channel(MAX_CLIENTS);
    (
        MemorySetpointWriter { frames: frames_tx },
        MemorySetpointSource { frames: frames_rx },
    )
}

impl MemorySetpointWriter {
    /// Queues a frame for the next cycle; gives it back if [`MAX_CLIENTS`] are already queued.
    pub fn send(&mut self, frame: SetpointFrame) -> Result<(), Box<SetpointFrame>> {
        self.frames.send(frame).map_err(Box::new)
    }
}

impl SetpointSource for MemorySetpointSource {
    fn drain(&mut self, f: &mut dyn FnMut(&SetpointFrame)) {
        for _ in 0..MAX_CLIENTS {
            match self.frames.recv() {
                Some(frame) => f(&frame),
                None => break,
            }
        }
    }
}

/// An in-memory [`TelemetrySink`] keeping the newest frame and counting publications and
/// cycle notifications.
pub struct LatestTelemetry {
    /// The newest frame published.
    pub latest: Box<TelemetryFrame>,
    /// Frames published.
    pub published: u64,
    /// Cycle events notified.
    pub notified: u64,
}

impl Default for LatestTelemetry {
    fn default() -> Self {
        Self {
            latest: Box::new(TelemetryFrame::new(0)),
            published: 0,
            notified: 0,
        }
    }
}

impl TelemetrySink for LatestTelemetry {
    fn publish(&mut self, frame: &TelemetryFrame) {
        *self.latest = *frame;
        self.published = self.published.wrapping_add(1);
    }

    fn notify_cycle(&mut self) {
        self.notified = self.notified.wrapping_add(1);
    }
}

impl<S: SetpointSource + ?Sized> SetpointSource for Box<S> {
    fn drain(&mut self, f: &mut dyn FnMut(&SetpointFrame)) {
        (**self).drain(f);
    }
}

impl<T: TelemetrySink + ?Sized> TelemetrySink for Box<T> {
    fn publish(&mut self, frame: &TelemetryFrame) {
        (**self).publish(frame);
    }

    fn notify_cycle(&mut self) {
        (**self).notify_cycle();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sea_protocol::shm::setpoint::ActuatorSetpoint;

    #[test]
    fn spsc_is_fifo_bounded_and_wraps() {
        let (mut tx, mut rx) = spsc::channel::<u32>(3);
        for round in 0..5u32 {
            for i in 0..3 {
                assert_eq!(tx.send(round * 10 + i), Ok(()));
            }
            assert_eq!(tx.send(99), Err(99), "a full queue gives the item back");
            for i in 0..3 {
                assert_eq!(rx.recv(), Some(round * 10 + i));
            }
            assert_eq!(rx.recv(), None);
        }
    }

    #[test]
    fn spsc_across_threads_keeps_every_item_in_order() {
        let (mut tx, mut rx) = spsc::channel::<u64>(8);
        const N: u64 = 100_000;
        let producer = std::thread::spawn(move || {
            let mut next = 0;
            while next < N {
                if tx.send(next).is_ok() {
                    next += 1;
                } else {
                    std::thread::yield_now();
                }
            }
        });
        let mut expected = 0;
        while expected < N {
            match rx.recv() {
                Some(v) => {
                    assert_eq!(v, expected);
                    expected += 1;
                }
                None => std::thread::yield_now(),
            }
        }
        producer.join().unwrap();
        assert_eq!(rx.recv(), None);
    }

    #[test]
    fn ownership_has_one_owner() {
        let o = Ownership::new();
        assert_eq!(o.owner(3), 0);
        assert_eq!(o.try_claim(3, 7), Ok(()));
        assert_eq!(o.try_claim(3, 7), Ok(()), "claiming again is fine");
        assert_eq!(o.try_claim(3, 8), Err(7));
        assert_eq!(o.try_claim(3, 0), Err(0));
        assert_eq!(o.try_claim(64, 7), Err(0));
        assert!(!o.release(3, 8));
        assert_eq!(o.owned_by(7), ActuatorMask::single(3).unwrap());
        assert!(o.release(3, 7));
        assert_eq!(o.owner(3), 0);
        assert_eq!(o.owner(99), 0);
    }

    #[test]
    fn memory_setpoints_deliver_and_bound() {
        let (mut w, mut src) = memory_setpoints();
        let mut f = SetpointFrame::new(5);
        f.set(0, ActuatorSetpoint::force(1.0));
        for i in 0..MAX_CLIENTS as u64 {
            assert!(w.send(SetpointFrame { sequence: i, ..f }).is_ok());
        }
        assert!(w.send(f).is_err());
        let mut seen = Vec::new();
        src.drain(&mut |fr| seen.push(fr.sequence));
        assert_eq!(seen, (0..MAX_CLIENTS as u64).collect::<Vec<_>>());
        src.drain(&mut |_| panic!("nothing left"));
    }

    #[test]
    fn latest_telemetry_keeps_the_newest() {
        let mut t = LatestTelemetry::default();
        let mut f = TelemetryFrame::new(2);
        f.sequence = 9;
        t.publish(&f);
        t.notify_cycle();
        assert_eq!((t.latest.sequence, t.published, t.notified), (9, 1, 1));
    }

    #[test]
    fn commands_know_their_id_and_mask() {
        let m = ActuatorMask::first(2);
        let c = RtCommand::ReleaseToSafe {
            request_id: 4,
            actuators: m,
            reason: ReleaseReason::ClientLost,
        };
        assert_eq!((c.request_id(), c.actuators()), (4, m));
    }
}
