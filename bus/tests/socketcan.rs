//! SocketCAN behaviour beyond the conformance suite: what the kernel can deliver that the
//! loopback hub never does (remote frames, error frames), and interface faults. All need
//! vcan (`tests/run` runs them in a QEMU guest). Interfaces: `SEA_VCAN_CLASSIC` (default
//! `vcan0`), and `SEA_VCAN_SPARE` (default `vcan2`), which one test takes down and up again.

use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, BusState, CanBus, MAX_READS_PER_CALL, SocketCanBus};
use sea_protocol::frame::{CanId, Frame};
use socketcan::frame::{CanErrorFrame, CanRemoteFrame};
use socketcan::{CanSocket, EmbeddedFrame, Socket, StandardId};

mod common;

fn iface(var: &str, default: &str) -> String {
    std::env::var(var).unwrap_or_else(|_| default.to_owned())
}

fn classic_iface() -> String {
    iface("SEA_VCAN_CLASSIC", "vcan0")
}

fn expect_frame(bus: &mut SocketCanBus) -> Frame {
    match bus.recv_until(Instant::now() + Duration::from_secs(5)) {
        Ok(frame) => frame,
        Err(e) => panic!("expected a frame, got {e:?}"),
    }
}

fn marker(n: u8) -> Frame {
    Frame::classic(CanId::standard(0x700).unwrap(), &[n]).unwrap()
}

/// A raw socket of the socketcan crate, to put on the bus what `SocketCanBus` cannot send.
fn raw_socket(name: &str) -> CanSocket {
    CanSocket::open(name).unwrap_or_else(|e| panic!("open {name}: {e}"))
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_remote_frames_are_skipped_and_counted() {
    let name = classic_iface();
    let raw = raw_socket(&name);
    let mut bus = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let rtr = CanRemoteFrame::new_remote(StandardId::new(0x181).unwrap(), 8).unwrap();
    raw.write_frame(&rtr).unwrap();
    raw.write_frame(&marker_raw(1)).unwrap();
    assert_eq!(expect_frame(&mut bus), marker(1), "the RTR is not returned");
    assert_eq!(bus.status().skipped_frames, 1);
}

fn marker_raw(n: u8) -> socketcan::CanDataFrame {
    socketcan::CanDataFrame::new(StandardId::new(0x700).unwrap(), &[n]).unwrap()
}

/// vcan never produces error frames itself, but one written to the interface is
/// delivered to sockets whose error mask selects it, exactly as a controller's would be.
#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_error_frames_fold_into_bus_state() {
    let name = classic_iface();
    let raw = raw_socket(&name);
    let mut bus = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let mut peer = SocketCanBus::open(&name, BusMode::Classic).unwrap();

    // CAN_ERR_CRTL | CAN_ERR_CNT, TX passive, counters 130/5.
    let passive = CanErrorFrame::new_error(0x004 | 0x200, &[0, 0x20, 0, 0, 0, 0, 130, 5]).unwrap();
    raw.write_frame(&passive).unwrap();
    raw.write_frame(&marker_raw(1)).unwrap();
    assert_eq!(
        expect_frame(&mut bus),
        marker(1),
        "error frames are not returned as data"
    );
    let s = bus.status();
    assert_eq!(s.state, BusState::ErrorPassive);
    assert_eq!((s.tx_error_counter, s.rx_error_counter), (130, 5));
    bus.send(&marker(2)).unwrap();
    assert_eq!(expect_frame(&mut peer), marker(1));
    assert_eq!(
        expect_frame(&mut peer),
        marker(2),
        "error-passive still sends"
    );

    // CAN_ERR_BUSOFF.
    let bus_off = CanErrorFrame::new_error(0x040, &[0; 8]).unwrap();
    raw.write_frame(&bus_off).unwrap();
    raw.write_frame(&marker_raw(3)).unwrap();
    assert_eq!(expect_frame(&mut bus), marker(3));
    assert_eq!(bus.status().state, BusState::BusOff);
    // Issue 13 finding 1: a (forged) bus-off report does not silence the sender; the
    // kernel, not the report, decides what can be sent.
    bus.send(&marker(4)).unwrap();

    // CAN_ERR_RESTARTED.
    let restarted = CanErrorFrame::new_error(0x100, &[0; 8]).unwrap();
    raw.write_frame(&restarted).unwrap();
    raw.write_frame(&marker_raw(5)).unwrap();
    assert_eq!(expect_frame(&mut bus), marker(5));
    let s = bus.status();
    assert_eq!(s.state, BusState::ErrorActive);
    assert_eq!((s.error_frames, s.bus_off_events, s.restarts), (3, 1, 1));
    bus.send(&marker(6)).unwrap();
    // peer saw markers 3 and 5 from raw, 4 and 6 from bus (and decoded the error frames too).
    for n in [3, 4, 5, 6] {
        assert_eq!(expect_frame(&mut peer), marker(n));
    }
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_fd_frame_on_classic_mtu_interface_is_not_supported() {
    let name = classic_iface();
    // vcan defaults to the CAN FD MTU on current kernels: the classic interface must have
    // been set to 16 explicitly (`ip link set vcan0 mtu 16`), or this test proves nothing.
    let mtu = std::fs::read_to_string(format!("/sys/class/net/{name}/mtu")).unwrap();
    assert_eq!(mtu.trim(), "16", "{name} must have the classic MTU (16)");
    let mut a = SocketCanBus::open(&name, BusMode::Fd).unwrap();
    let mut b = SocketCanBus::open(&name, BusMode::Fd).unwrap();
    let fd = Frame::fd(CanId::standard(0x281).unwrap(), &[1; 12], false).unwrap();
    assert_eq!(a.send(&fd), Err(BusError::FrameNotSupported));
    let fd8 = Frame::fd(CanId::standard(0x281).unwrap(), &[1; 8], false).unwrap();
    assert_eq!(
        a.send(&fd8),
        Err(BusError::FrameNotSupported),
        "even within 8 bytes"
    );
    a.send(&marker(1)).unwrap();
    assert_eq!(expect_frame(&mut b), marker(1));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_missing_interface_is_interface_down() {
    assert_eq!(
        SocketCanBus::open("seanone0", BusMode::Classic).unwrap_err(),
        BusError::InterfaceDown
    );
}

fn ip_link(name: &str, state: &str) {
    let status = std::process::Command::new("ip")
        .args(["link", "set", "dev", name, state])
        .status()
        .unwrap_or_else(|e| panic!("run ip: {e}"));
    assert!(status.success(), "ip link set dev {name} {state}: {status}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_interface_down_is_reported_and_recovers() {
    let name = iface("SEA_VCAN_SPARE", "vcan2");
    let mut a = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let mut b = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    ip_link(&name, "down");
    let sent = a.send(&marker(1));
    let received = b.recv_until(Instant::now() + Duration::from_secs(5));
    ip_link(&name, "up");
    assert_eq!(sent, Err(BusError::InterfaceDown));
    assert_eq!(received, Err(BusError::InterfaceDown));
    a.send(&marker(2)).unwrap();
    assert_eq!(expect_frame(&mut b), marker(2));
}

/// A receiver that does not read while 5000 frames are sent overflows its socket's receive
/// queue (the default `rmem` holds a few hundred); the kernel's drop count (`SO_RXQ_OVFL`)
/// appears in `rx_overflows`, so every frame is either received, in order, or counted. The
/// kernel stamps the count on frames queued after the drops, so it arrives with the next
/// frame: here a trailer sent once the queue is drained.
#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_receive_queue_overflow_is_counted() {
    let name = classic_iface();
    let b = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let (received, lost) = flood_then_drain(&name, b);
    assert!(
        lost > 0,
        "5000 frames should overflow a default socket queue"
    );
    assert!(received > 0);
}

/// A larger receive queue holds more of the same flood.
#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_larger_rx_queue_holds_more_frames() {
    let name = classic_iface();
    let small = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let (small_received, _) = flood_then_drain(&name, small);
    let mut large = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let granted = large.set_rx_queue_bytes(8 << 20).unwrap();
    let (large_received, _) = flood_then_drain(&name, large);
    println!("rx queue of {granted} bytes: {large_received} received vs {small_received}");
    assert!(large_received > small_received);
}

/// Sends 5000 frames to `b` (which does not read meanwhile), then drains it; checks order
/// and that every frame is received or counted lost; returns (received, lost).
fn flood_then_drain(name: &str, mut b: SocketCanBus) -> (u64, u64) {
    const SENT: u16 = 5000;
    let mut a = SocketCanBus::open(name, BusMode::Classic).unwrap();
    for n in 0..SENT {
        let f = Frame::classic(CanId::standard(0x181).unwrap(), &n.to_le_bytes()).unwrap();
        loop {
            match a.send(&f) {
                Ok(()) => break,
                Err(BusError::TxQueueFull) => std::thread::yield_now(),
                Err(e) => panic!("send {n}: {e:?}"),
            }
        }
    }
    let mut received = 0u64;
    let mut last = None;
    loop {
        match b.try_recv() {
            Ok(f) => {
                let n = u16::from_le_bytes([f.data()[0], f.data()[1]]);
                assert!(last.is_none_or(|l| n > l), "frame {n} after {last:?}");
                last = Some(n);
                received += 1;
            }
            Err(BusError::WouldBlock) => break,
            Err(e) => panic!("receive: {e:?}"),
        }
    }
    let trailer = marker(0xFF);
    a.send(&trailer).unwrap();
    assert_eq!(expect_frame(&mut b), trailer);
    let lost = b.status().rx_overflows;
    println!("{SENT} sent to a reader that waited: {received} received, {lost} dropped");
    assert_eq!(received + lost, u64::from(SENT));
    (received, lost)
}

/// Issue 13 finding 12: under a flood of error frames the cycle stretched (168 ms against
/// 17 ms for a data flood of the same rate), because one receive read error frames for as
/// long as the kernel had any queued. Now a receive reads at most MAX_READS_PER_CALL
/// frames and `recv_until` stops at its deadline after an error frame; each cut-off is
/// counted, and what is left stays queued (or is dropped by the kernel and counted).
///
/// The flood is queued before the receives (5000 error frames, then a data frame): the
/// worst case, a queue that never runs dry. The bounds are on what was read, exactly, and
/// on the CPU time spent (immune to the emulated guest being descheduled). Before the fix
/// the first `try_recv` read all 5000 and returned the data frame behind them.
#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_finding_12_an_error_frame_flood_cannot_hold_recv_until_past_its_deadline() {
    const FLOOD: u64 = 5000;
    let cap = MAX_READS_PER_CALL as u64;
    let name = classic_iface();
    let mut bus = SocketCanBus::open(&name, BusMode::Classic).unwrap();
    let granted = bus.set_rx_queue_bytes(32 << 20).unwrap();
    // A witness that gets data frames only (no error mask): when it has the marker, the
    // kernel has delivered everything before it to `bus` too.
    let witness = raw_socket(&name);
    witness
        .set_read_timeout(Duration::from_secs(10))
        .expect("read timeout");
    let raw = raw_socket(&name);
    // CAN_ERR_BUSERROR: counted, changes no state.
    let error = CanErrorFrame::new_error(0x080, &[0; 8]).unwrap();
    for n in 0..FLOOD {
        raw.write_frame(&error)
            .unwrap_or_else(|e| panic!("error frame {n}: {e}"));
    }
    raw.write_frame(&marker_raw(1)).unwrap();
    let seen = witness
        .read_frame()
        .expect("the marker reaches the witness");
    assert_eq!(seen.data(), &[1], "the witness got the marker");

    // try_recv: exactly MAX_READS_PER_CALL error frames, then WouldBlock, counted.
    assert_eq!(bus.try_recv(), Err(BusError::WouldBlock));
    let s = bus.status();
    assert_eq!((s.error_frames, s.receive_cut_offs), (cap, 1), "{s:?}");

    // recv_until with a deadline already past: the same as try_recv.
    assert_eq!(bus.recv_until(Instant::now()), Err(BusError::WouldBlock));
    let s = bus.status();
    assert_eq!((s.error_frames, s.receive_cut_offs), (2 * cap, 2), "{s:?}");

    // recv_until with a deadline ahead: back by the deadline (after at most one read) or
    // after MAX_READS_PER_CALL reads, whichever first; the flood does not hold it.
    let wait = Duration::from_millis(2);
    let (got, elapsed, cpu) = common::timed_recv_until(&mut bus, wait);
    let s = bus.status();
    assert_eq!(got, Err(BusError::WouldBlock));
    let read = s.error_frames - 2 * cap;
    assert!(
        (1..=cap).contains(&read),
        "{read} error frames read in one call"
    );
    assert_eq!(s.receive_cut_offs, 3);
    // 64 reads cost ~2 ms of CPU in the TCG guest; /proc's figure is brought up to date at
    // scheduler ticks (4 ms at Debian's HZ=250), so it may be a tick stale at each end.
    assert!(
        cpu < Duration::from_millis(50),
        "{cpu:?} of CPU for {read} reads"
    );
    // Wall time only catches a call held for good: the guest may be descheduled.
    assert!(elapsed < wait + Duration::from_secs(2), "{elapsed:?}");
    println!(
        "rx queue {granted} bytes; {FLOOD} error frames queued: recv_until({wait:?}) read \
         {read} in {elapsed:?} ({cpu:?} CPU)"
    );

    // Nothing was lost: draining call by call reaches the marker behind the flood, each
    // call reading at most the cap.
    let mut calls = 3u64;
    let frame = loop {
        let before = bus.status().error_frames;
        let got = bus.try_recv();
        calls += 1;
        assert!(bus.status().error_frames - before <= cap);
        match got {
            Ok(frame) => break frame,
            Err(BusError::WouldBlock) => assert!(calls < FLOOD, "the marker never came"),
            Err(e) => panic!("receive: {e:?}"),
        }
    };
    assert_eq!(frame, marker(1));
    let s = bus.status();
    assert_eq!(
        s.error_frames + s.rx_overflows,
        FLOOD,
        "every error frame read or counted dropped: {s:?}"
    );
    assert_eq!(s.state, BusState::ErrorActive);
    println!(
        "drained in {calls} calls, {} cut off, {} dropped by the kernel",
        s.receive_cut_offs, s.rx_overflows
    );
}
