//! Proof that the RT paths of both `CanBus` implementations allocate nothing: a counting
//! global allocator (sea-alloc-count's, one per test binary, hence this file) counts the
//! allocations made by the current thread around repeated send / receive / status calls.

use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, CanBus, LoopbackHub, SocketCanBus};
use sea_protocol::frame::{CanId, Frame};

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

/// Allocations this thread makes while running `f`.
fn allocations_during(f: impl FnOnce()) -> u64 {
    sea_alloc_count::allocations_during(f).1
}

fn frames() -> [Frame; 2] {
    let id = CanId::standard(0x181).unwrap();
    [
        Frame::classic(id, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(),
        Frame::fd(id, &[9; 64], true).unwrap(),
    ]
}

/// Sends and receives `rounds` times over the pair, including the empty-queue paths
/// (`try_recv` and an already-expired `recv_until`, both WouldBlock), and `status`.
fn exercise<B: CanBus>(a: &mut B, b: &mut B, rounds: usize) {
    let sent = frames();
    for _ in 0..rounds {
        for f in &sent {
            a.send(f).unwrap();
            let got = b
                .recv_until(Instant::now() + Duration::from_secs(5))
                .unwrap();
            assert_eq!(got, *f);
        }
        assert_eq!(b.try_recv(), Err(BusError::WouldBlock));
        assert_eq!(b.recv_until(Instant::now()), Err(BusError::WouldBlock));
        assert_eq!(b.status().rx_overflows, 0);
    }
}

#[test]
fn counting_allocator_sees_allocations() {
    // The proof below is only as good as the counter: show it counts.
    let n = allocations_during(|| drop(std::hint::black_box(vec![0u8; 64])));
    assert_eq!(n, 1);
}

#[test]
fn loopback_send_and_receive_allocate_nothing() {
    let hub = LoopbackHub::default();
    let mut a = hub.port(BusMode::Fd);
    let mut b = hub.port(BusMode::Fd);
    let n = allocations_during(|| exercise(&mut a, &mut b, 10_000));
    assert_eq!(n, 0, "allocations on the loopback send/recv path");
}

#[test]
fn loopback_blocking_receive_across_threads_allocates_nothing() {
    let hub = LoopbackHub::default();
    let mut tx = hub.port(BusMode::Classic);
    let mut rx = hub.port(BusMode::Classic);
    let sender = std::thread::spawn(move || {
        let f = frames()[0];
        allocations_during(|| {
            for _ in 0..1000 {
                tx.send(&f).unwrap();
            }
        })
    });
    let received = allocations_during(|| {
        for _ in 0..1000 {
            rx.recv_until(Instant::now() + Duration::from_secs(5))
                .unwrap();
        }
        // And a wait that times out, through the condition variable.
        let deadline = Instant::now() + Duration::from_millis(20);
        assert_eq!(rx.recv_until(deadline), Err(BusError::WouldBlock));
    });
    assert_eq!(
        sender.join().unwrap(),
        0,
        "allocations on the sending thread"
    );
    assert_eq!(received, 0, "allocations on the receiving thread");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_socketcan_send_and_receive_allocate_nothing() {
    let iface = std::env::var("SEA_VCAN_FD").unwrap_or_else(|_| "vcan3".to_owned());
    let mut a = SocketCanBus::open(&iface, BusMode::Fd).unwrap();
    let mut b = SocketCanBus::open(&iface, BusMode::Fd).unwrap();
    let n = allocations_during(|| exercise(&mut a, &mut b, 2_000));
    assert_eq!(n, 0, "allocations on the SocketCAN send/recv path");
    // A wait that times out in ppoll(2).
    let n = allocations_during(|| {
        let deadline = Instant::now() + Duration::from_millis(20);
        assert_eq!(b.recv_until(deadline), Err(BusError::WouldBlock));
    });
    assert_eq!(n, 0, "allocations in a ppoll wait");
}
