//! Round-trip latency of a classic 8-byte frame through each `CanBus` implementation: the
//! main thread sends, an echo thread receives and sends it back, the main thread receives.
//! Prints percentiles; asserts nothing about time (DESIGN.md §7: numbers go in reports).
//!
//!   cargo bench -p sea-bus --bench round_trip                 # loopback hub
//!   <bench binary> --vcan vcan0                               # SocketCAN (needs vcan)

use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, CanBus, LoopbackHub, SocketCanBus};
use sea_protocol::frame::{CanId, Frame};

const ROUNDS: usize = 20_000;

fn echo<B: CanBus>(mut bus: B, rounds: usize) {
    for _ in 0..rounds {
        match bus.recv_until(Instant::now() + Duration::from_secs(5)) {
            Ok(frame) => send_retrying(&mut bus, &frame),
            Err(e) => panic!("echo receive: {e}"),
        }
    }
}

fn send_retrying<B: CanBus>(bus: &mut B, frame: &Frame) {
    loop {
        match bus.send(frame) {
            Ok(()) => return,
            Err(BusError::TxQueueFull) => std::thread::yield_now(),
            Err(e) => panic!("send: {e}"),
        }
    }
}

fn measure<B: CanBus + Send + 'static>(name: &str, mut near: B, far: B) {
    let echoer = std::thread::spawn(move || echo(far, ROUNDS));
    let mut samples = Vec::with_capacity(ROUNDS);
    let id = CanId::standard(0x181).unwrap_or_else(|e| panic!("{e:?}"));
    for n in 0..ROUNDS {
        let frame =
            Frame::classic(id, &(n as u64).to_le_bytes()).unwrap_or_else(|e| panic!("{e:?}"));
        let start = Instant::now();
        send_retrying(&mut near, &frame);
        match near.recv_until(start + Duration::from_secs(5)) {
            Ok(back) if back == frame => samples.push(start.elapsed()),
            other => panic!("round {n}: {other:?}"),
        }
    }
    echoer
        .join()
        .unwrap_or_else(|_| panic!("echo thread panicked"));
    samples.sort();
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "{name}: {ROUNDS} round trips, µs: min {:.1}  median {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
        at(0.0),
        at(0.5),
        at(0.99),
        at(0.999),
        at(1.0)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(pos) = args.iter().position(|a| a == "--vcan") {
        let iface = args.get(pos + 1).map_or("vcan0", String::as_str);
        let open = || {
            SocketCanBus::open(iface, BusMode::Classic).unwrap_or_else(|e| panic!("{iface}: {e}"))
        };
        measure(&format!("socketcan {iface}"), open(), open());
    } else {
        let hub = LoopbackHub::default();
        measure(
            "loopback",
            hub.port(BusMode::Classic),
            hub.port(BusMode::Classic),
        );
    }
}
