//! The `CanBus` conformance suite: every case is a generic function run against the
//! in-memory loopback hub (always) and against SocketCAN on vcan (the `vcan_` tests,
//! ignored on hosts without CAN; `tests/run` runs them in a QEMU guest).
//!
//! A "pair" is two endpoints on one bus: two ports of one hub, or two raw sockets on one
//! vcan interface (`SEA_VCAN_CLASSIC`, default `vcan0`; `SEA_VCAN_FD` with the CAN FD MTU,
//! default `vcan3`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use sea_bus::{
    ACCEPT_ALL, BusError, BusMode, BusState, CanBus, IdFilter, LoopbackHub, SocketCanBus,
};
use sea_protocol::frame::{CanId, EXTENDED_ID_MAX, FD_LENGTHS, Frame, STANDARD_ID_MAX};

mod common;
use common::timed_recv_until;

/// How long a case waits for a frame that must arrive: generous, it only bounds a failure.
const ARRIVAL: Duration = Duration::from_secs(5);

fn std_id(raw: u16) -> CanId {
    CanId::standard(raw).unwrap()
}

fn ext_id(raw: u32) -> CanId {
    CanId::extended(raw).unwrap()
}

/// Receives one frame that must arrive within [`ARRIVAL`].
fn expect_frame<B: CanBus>(bus: &mut B) -> Frame {
    match bus.recv_until(Instant::now() + ARRIVAL) {
        Ok(frame) => frame,
        Err(e) => panic!("expected a frame, got {e:?}"),
    }
}

/// Asserts nothing more is queued. Every case sends a frame the receiver must get after
/// the ones that must not arrive, so "nothing queued" is checked after delivery, not by
/// waiting.
fn expect_empty<B: CanBus>(bus: &mut B) {
    assert_eq!(bus.try_recv(), Err(BusError::WouldBlock));
}

/// The conformance cases, generic over the implementation.
mod cases {
    use super::*;

    /// Classic frames of every length 0–8 arrive unchanged.
    pub fn classic_round_trip_every_length<B: CanBus>((mut a, mut b): (B, B)) {
        for len in 0..=8u8 {
            let payload: Vec<u8> = (0..len).map(|i| 0xA0 ^ (i * 17)).collect();
            let sent = Frame::classic(std_id(0x180 + u16::from(len)), &payload).unwrap();
            a.send(&sent).unwrap();
            let got = expect_frame(&mut b);
            assert_eq!(got, sent, "length {len}");
            assert!(!got.is_fd());
        }
        expect_empty(&mut b);
    }

    /// CAN FD frames of every FD length, with and without bit-rate switch, arrive unchanged.
    pub fn fd_round_trip_every_length<B: CanBus>((mut a, mut b): (B, B)) {
        for brs in [false, true] {
            for len in FD_LENGTHS {
                let payload: Vec<u8> = (0..len).map(|i| i.wrapping_mul(31) ^ 0x5A).collect();
                let sent = Frame::fd(std_id(0x280), &payload, brs).unwrap();
                a.send(&sent).unwrap();
                let got = expect_frame(&mut b);
                assert_eq!(got, sent, "length {len}, brs {brs}");
                assert!(got.is_fd());
            }
        }
        expect_empty(&mut b);
    }

    /// An FD endpoint carries classic and FD frames interleaved, each keeping its kind.
    pub fn fd_bus_carries_classic_frames_too<B: CanBus>((mut a, mut b): (B, B)) {
        let frames = [
            Frame::classic(std_id(0x80), &[]).unwrap(),
            Frame::fd(std_id(0x181), &[1; 8], false).unwrap(),
            Frame::classic(std_id(0x201), &[2; 8]).unwrap(),
            Frame::fd(std_id(0x281), &[3; 64], true).unwrap(),
        ];
        for f in &frames {
            a.send(f).unwrap();
        }
        for f in &frames {
            assert_eq!(expect_frame(&mut b), *f);
        }
    }

    /// 1000 frames, sent in bursts of 100 back to back, arrive complete and in order.
    pub fn bursts_keep_order<B: CanBus>((mut a, mut b): (B, B)) {
        for burst in 0..10u16 {
            for i in 0..100u16 {
                let n = burst * 100 + i;
                a.send(&Frame::classic(std_id(0x181), &n.to_le_bytes()).unwrap())
                    .unwrap();
            }
            for i in 0..100u16 {
                let n = burst * 100 + i;
                let got = expect_frame(&mut b);
                assert_eq!(got.data(), n.to_le_bytes(), "frame {n}");
            }
        }
        expect_empty(&mut b);
    }

    /// A stream of 1000 frames sent from another thread while this one receives arrives in
    /// order, without duplicates, and every frame that does not arrive is counted in
    /// `rx_overflows` (a kernel socket queue may overflow when the receiver falls behind;
    /// the loopback ports' queues hold the whole stream, so there nothing may be lost).
    pub fn cross_thread_stream_keeps_order<B: CanBus + Send + 'static>((mut a, mut b): (B, B)) {
        const STREAM: u16 = 1000;
        let sender = std::thread::spawn(move || {
            for n in 0..STREAM {
                let f = Frame::classic(std_id(0x182), &n.to_le_bytes()).unwrap();
                let mut tries = 0u32;
                loop {
                    match a.send(&f) {
                        Ok(()) => break,
                        Err(BusError::TxQueueFull) if tries < 100_000 => {
                            tries += 1;
                            std::thread::yield_now();
                        }
                        Err(e) => panic!("send {n}: {e:?}"),
                    }
                }
            }
            a
        });
        let mut received = 0u64;
        let mut last: Option<u16> = None;
        while last != Some(STREAM - 1) {
            match b.recv_until(Instant::now() + ARRIVAL) {
                Ok(f) => {
                    let n = u16::from_le_bytes([f.data()[0], f.data()[1]]);
                    assert!(last.is_none_or(|l| n > l), "frame {n} after {last:?}");
                    last = Some(n);
                    received += 1;
                }
                Err(BusError::WouldBlock) => break, // the tail was lost: counted below
                Err(e) => panic!("receive: {e:?}"),
            }
        }
        // A trailer sent into the now-empty queue carries the up-to-date loss count.
        let mut a = sender.join().unwrap();
        let trailer = Frame::classic(std_id(0x183), &[]).unwrap();
        a.send(&trailer).unwrap();
        assert_eq!(expect_frame(&mut b), trailer);
        let lost = b.status().rx_overflows;
        assert_eq!(
            received + lost,
            u64::from(STREAM),
            "{received} received, {lost} lost"
        );
        assert!(received > 0);
        println!("cross-thread stream: {received} received, {lost} lost and counted");
    }

    /// With nothing sent, `recv_until` returns WouldBlock no earlier than the deadline,
    /// promptly after it, and sleeps rather than spins while it waits.
    pub fn recv_until_honours_the_deadline<B: CanBus>((_a, mut b): (B, B)) {
        let wait = Duration::from_millis(200);
        let (got, elapsed, cpu) = timed_recv_until(&mut b, wait);
        assert_eq!(got, Err(BusError::WouldBlock));
        assert!(elapsed >= wait, "returned early: {elapsed:?}");
        // Generous: the bound only catches a wait that never ends; the machine is shared
        // and the guest is emulated, so no tight latency figure belongs here.
        assert!(elapsed < wait + ARRIVAL, "returned late: {elapsed:?}");
        // A spinning wait burns its whole 200 ms; a sleeping one a few hundred µs. Half the
        // wait separates the two with room for a slow emulated guest.
        assert!(
            cpu < wait / 2,
            "used {cpu:?} of CPU while waiting {elapsed:?}"
        );
        // A deadline in the past is a single non-blocking check.
        assert_eq!(b.recv_until(Instant::now()), Err(BusError::WouldBlock));
    }

    /// A frame that arrives while `recv_until` waits is returned at once, not held until
    /// the deadline.
    pub fn recv_until_returns_a_frame_that_arrives_in_time<B: CanBus + Send + 'static>(
        (mut a, mut b): (B, B),
    ) {
        let sent = Frame::classic(std_id(0x183), &[7, 7]).unwrap();
        let sender = std::thread::spawn(move || {
            // The scenario, not synchronisation: the frame comes while the receiver is
            // (most likely) already asleep; the assertions hold either way.
            std::thread::sleep(Duration::from_millis(50));
            a.send(&sent).unwrap();
            a
        });
        let long = Duration::from_secs(30);
        let start = Instant::now();
        let got = b.recv_until(start + long);
        let elapsed = start.elapsed();
        assert_eq!(got, Ok(sent));
        assert!(elapsed < long, "held until the deadline: {elapsed:?}");
        sender.join().unwrap();
    }

    /// `try_recv` on an empty queue is WouldBlock, and returns a frame once one is queued.
    pub fn try_recv_on_empty_would_block<B: CanBus>((mut a, mut b): (B, B)) {
        expect_empty(&mut b);
        expect_empty(&mut a);
        let f = Frame::classic(std_id(0x184), &[1]).unwrap();
        a.send(&f).unwrap();
        // Wait for delivery first (a kernel may deliver asynchronously), then check that
        // try_recv sees the next queued frame without waiting.
        a.send(&f).unwrap();
        assert_eq!(expect_frame(&mut b), f);
        let deadline = Instant::now() + ARRIVAL;
        let second = loop {
            match b.try_recv() {
                Err(BusError::WouldBlock) if Instant::now() < deadline => std::thread::yield_now(),
                other => break other,
            }
        };
        assert_eq!(second, Ok(f));
        expect_empty(&mut b);
    }

    /// Filters pass what they match and reject the rest (format included); an empty list
    /// rejects everything; ACCEPT_ALL restores reception of everything.
    pub fn filters_pass_and_reject<B: CanBus>((mut a, mut b): (B, B)) {
        let tpdo1_any_node = IdFilter::new(std_id(0x180), 0x780);
        let one_extended = IdFilter::exact(ext_id(0x0123_4567));
        b.set_filters(&[tpdo1_any_node, one_extended]).unwrap();
        let rejected = [
            Frame::classic(std_id(0x201), &[1]).unwrap(),
            Frame::classic(std_id(0x080), &[]).unwrap(),
            Frame::classic(ext_id(0x181), &[2]).unwrap(),
            Frame::classic(ext_id(0x0123_4568), &[3]).unwrap(),
        ];
        let passed = [
            Frame::classic(std_id(0x181), &[4]).unwrap(),
            Frame::classic(std_id(0x1FF), &[5]).unwrap(),
            Frame::classic(ext_id(0x0123_4567), &[6]).unwrap(),
        ];
        for f in rejected.iter().chain(&passed) {
            a.send(f).unwrap();
        }
        for f in &passed {
            assert_eq!(expect_frame(&mut b), *f);
        }
        expect_empty(&mut b);

        // Nothing at all, proved by a second endpoint that does get the frames.
        b.set_filters(&[]).unwrap();
        a.set_filters(ACCEPT_ALL).unwrap();
        let f = Frame::classic(std_id(0x181), &[8]).unwrap();
        b.send(&f).unwrap();
        assert_eq!(expect_frame(&mut a), f);
        let f2 = Frame::classic(std_id(0x182), &[9]).unwrap();
        a.send(&f2).unwrap();
        b.send(&f).unwrap();
        assert_eq!(
            expect_frame(&mut a),
            f,
            "a's own frame f2 must not come back to a"
        );
        expect_empty(&mut b);

        b.set_filters(ACCEPT_ALL).unwrap();
        a.send(&f2).unwrap();
        assert_eq!(expect_frame(&mut b), f2);
    }

    /// A sender never receives its own frame; the other endpoint does.
    pub fn sender_does_not_receive_its_own_frame<B: CanBus>((mut a, mut b): (B, B)) {
        let from_a = Frame::classic(std_id(0x185), &[0xA]).unwrap();
        let from_b = Frame::classic(std_id(0x186), &[0xB]).unwrap();
        a.send(&from_a).unwrap();
        b.send(&from_b).unwrap();
        assert_eq!(expect_frame(&mut b), from_a);
        assert_eq!(expect_frame(&mut a), from_b);
        // Both frames have been delivered to both endpoints by now, own copies included if
        // they were (wrongly) looped back.
        expect_empty(&mut a);
        expect_empty(&mut b);
    }

    /// 29-bit identifiers round-trip, and are kept apart from 11-bit ones of equal value.
    pub fn extended_ids_round_trip<B: CanBus>((mut a, mut b): (B, B)) {
        let frames = [
            Frame::classic(ext_id(0), &[1]).unwrap(),
            Frame::classic(std_id(0), &[2]).unwrap(),
            Frame::classic(ext_id(0x7FF), &[3]).unwrap(),
            Frame::classic(std_id(STANDARD_ID_MAX as u16), &[4]).unwrap(),
            Frame::classic(ext_id(0x0ABC_DEF0), &[5; 8]).unwrap(),
            Frame::classic(ext_id(EXTENDED_ID_MAX), &[6]).unwrap(),
        ];
        for f in &frames {
            a.send(f).unwrap();
        }
        for f in &frames {
            let got = expect_frame(&mut b);
            assert_eq!(got, *f);
            assert_eq!(got.id().is_extended(), f.id().is_extended());
        }
    }

    /// A classic endpoint refuses to send CAN FD with a typed error, and still works after.
    pub fn classic_endpoint_refuses_fd<B: CanBus>((mut a, mut b): (B, B)) {
        assert_eq!(a.mode(), BusMode::Classic);
        let fd = Frame::fd(std_id(0x281), &[1; 12], false).unwrap();
        assert_eq!(a.send(&fd), Err(BusError::FrameNotSupported));
        let classic = Frame::classic(std_id(0x281), &[1; 8]).unwrap();
        a.send(&classic).unwrap();
        assert_eq!(expect_frame(&mut b), classic);
    }

    /// A fresh endpoint is error-active with zero counters.
    pub fn fresh_endpoint_is_error_active<B: CanBus>((a, b): (B, B)) {
        for bus in [&a, &b] {
            let status = bus.status();
            assert_eq!(status.state, BusState::ErrorActive);
            assert_eq!(status.error_frames, 0);
            assert_eq!(status.skipped_frames, 0);
            assert_eq!(status.rx_overflows, 0);
            assert_eq!(status.receive_cut_offs, 0);
        }
    }

    /// Issue 13 finding 12, the part every implementation shares: a flood from another
    /// endpoint, of frames this one's filters refuse, neither holds `recv_until` past its
    /// deadline nor makes it spin while it waits (the kernel's filters, or the hub's, drop
    /// them before they wake the receiver). A frame the filters pass still arrives after.
    /// The loopback hub carries no error frames, so this is its worst flood; SocketCAN's
    /// error-frame flood is `vcan_finding_12_*` in tests/socketcan.rs.
    pub fn finding_12_a_refused_flood_does_not_hold_recv_until<B: CanBus + Send + 'static>(
        (mut a, mut b): (B, B),
    ) {
        let passed = Frame::classic(std_id(0x181), &[1]).unwrap();
        b.set_filters(&[IdFilter::exact(passed.id())]).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let (started_tx, started) = mpsc::channel();
        let flooding = Arc::clone(&stop);
        let flooder = std::thread::spawn(move || {
            let refused = Frame::classic(std_id(0x700), &[0; 8]).unwrap();
            let mut sent = 0u64;
            while !flooding.load(Ordering::Relaxed) {
                match a.send(&refused) {
                    Ok(()) => sent += 1,
                    Err(BusError::TxQueueFull) => std::thread::yield_now(),
                    Err(e) => panic!("flood: {e:?}"),
                }
                if sent == 1 {
                    let _ = started_tx.send(());
                }
            }
            (a, sent)
        });
        started.recv_timeout(ARRIVAL).expect("the flood started");
        let wait = Duration::from_millis(100);
        let (got, elapsed, cpu) = timed_recv_until(&mut b, wait);
        stop.store(true, Ordering::Relaxed);
        let (mut a, sent) = flooder.join().unwrap();
        assert_eq!(got, Err(BusError::WouldBlock));
        assert!(elapsed >= wait, "returned early: {elapsed:?}");
        // As in recv_until_honours_the_deadline: the bound catches a wait the flood holds
        // up, not latency; the CPU bound (half the wait) catches one it makes spin.
        assert!(
            elapsed < wait + ARRIVAL,
            "held past the deadline: {elapsed:?}"
        );
        assert!(
            cpu < wait / 2,
            "used {cpu:?} of CPU waiting {elapsed:?} under the flood"
        );
        assert_eq!(
            b.status().receive_cut_offs,
            0,
            "nothing was read, nothing cut off"
        );
        a.send(&passed).unwrap();
        assert_eq!(expect_frame(&mut b), passed);
        println!("{sent} refused frames flooded while recv_until waited {elapsed:?}");
    }
}

fn loopback_pair(mode: BusMode) -> (sea_bus::LoopbackPort, sea_bus::LoopbackPort) {
    let hub = LoopbackHub::default();
    (hub.port(mode), hub.port(mode))
}

fn vcan_interface(mode: BusMode) -> String {
    let (var, default) = match mode {
        BusMode::Classic => ("SEA_VCAN_CLASSIC", "vcan0"),
        BusMode::Fd => ("SEA_VCAN_FD", "vcan3"),
    };
    std::env::var(var).unwrap_or_else(|_| default.to_owned())
}

/// Serialises the vcan tests of this binary: every socket on an interface hears every
/// frame sent on it, so two cases running at once would see each other's traffic.
static VCAN: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Two sockets of `mode` on the vcan interface for `iface_mode` (classic or FD MTU). A
/// socket hears only frames sent after it was opened, so the pair starts clean once the
/// caller holds [`VCAN`].
fn vcan_pair_on(iface_mode: BusMode, mode: BusMode) -> (SocketCanBus, SocketCanBus) {
    let iface = vcan_interface(iface_mode);
    let open = || SocketCanBus::open(&iface, mode).unwrap_or_else(|e| panic!("open {iface}: {e}"));
    (open(), open())
}

/// Generates one loopback test and one (ignored) vcan test per case. The vcan pair is two
/// sockets on the classic-MTU interface for classic cases, the FD-MTU one for FD cases.
macro_rules! conformance {
    ($( $case:ident: $loopback:ident, $vcan:ident, $iface:ident, $mode:ident; )*) => {
        $(
            #[test]
            fn $loopback() {
                cases::$case(loopback_pair(BusMode::$mode));
            }

            #[test]
            #[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
            fn $vcan() {
                let _alone = VCAN.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                cases::$case(vcan_pair_on(BusMode::$iface, BusMode::$mode));
            }
        )*
    };
}

conformance! {
    classic_round_trip_every_length:
        loopback_classic_round_trip_every_length, vcan_classic_round_trip_every_length,
        Classic, Classic;
    fd_round_trip_every_length:
        loopback_fd_round_trip_every_length, vcan_fd_round_trip_every_length, Fd, Fd;
    fd_bus_carries_classic_frames_too:
        loopback_fd_bus_carries_classic_frames_too, vcan_fd_bus_carries_classic_frames_too,
        Fd, Fd;
    bursts_keep_order: loopback_bursts_keep_order, vcan_bursts_keep_order, Classic, Classic;
    cross_thread_stream_keeps_order:
        loopback_cross_thread_stream_keeps_order, vcan_cross_thread_stream_keeps_order,
        Classic, Classic;
    recv_until_honours_the_deadline:
        loopback_recv_until_honours_the_deadline, vcan_recv_until_honours_the_deadline,
        Classic, Classic;
    recv_until_returns_a_frame_that_arrives_in_time:
        loopback_recv_until_returns_a_frame_that_arrives_in_time,
        vcan_recv_until_returns_a_frame_that_arrives_in_time, Classic, Classic;
    try_recv_on_empty_would_block:
        loopback_try_recv_on_empty_would_block, vcan_try_recv_on_empty_would_block,
        Classic, Classic;
    filters_pass_and_reject:
        loopback_filters_pass_and_reject, vcan_filters_pass_and_reject, Classic, Classic;
    sender_does_not_receive_its_own_frame:
        loopback_sender_does_not_receive_its_own_frame,
        vcan_sender_does_not_receive_its_own_frame, Classic, Classic;
    extended_ids_round_trip:
        loopback_extended_ids_round_trip, vcan_extended_ids_round_trip, Classic, Classic;
    classic_endpoint_refuses_fd:
        loopback_classic_endpoint_refuses_fd, vcan_classic_endpoint_refuses_fd,
        Classic, Classic;
    fresh_endpoint_is_error_active:
        loopback_fresh_endpoint_is_error_active, vcan_fresh_endpoint_is_error_active,
        Classic, Classic;
    finding_12_a_refused_flood_does_not_hold_recv_until:
        loopback_finding_12_a_refused_flood_does_not_hold_recv_until,
        vcan_finding_12_a_refused_flood_does_not_hold_recv_until, Classic, Classic;
}
