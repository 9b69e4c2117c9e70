//! Latency of a classic 8-byte frame through each `CanBus` implementation, two ways:
//! "same thread" sends on one endpoint and receives on the other from one thread (the cost
//! of the calls and the delivery); "echo thread" has another thread receive the frame and
//! send it back (adds two cross-thread wake-ups, as between the daemon and an emulator).
//! Prints percentiles; asserts nothing about time (DESIGN.md §7: numbers go in reports).
//!
//!   cargo bench -p sea-bus --bench round_trip                 # loopback hub
//!   <bench binary> --vcan vcan0                               # SocketCAN (needs vcan)

use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, CanBus, LoopbackHub, SocketCanBus};
use sea_protocol::frame::{CanId, Frame};

const ROUNDS: usize = 20_000;
const PATIENCE: Duration = Duration::from_secs(5);

fn frame(n: usize) -> Frame {
    let id = CanId::standard(0x181).unwrap_or_else(|e| panic!("{e:?}"));
    Frame::classic(id, &(n as u64).to_le_bytes()).unwrap_or_else(|e| panic!("{e:?}"))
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

fn print(name: &str, what: &str, mut samples: Vec<Duration>) {
    samples.sort();
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "{name}, {what}: {} frames, µs: min {:.1}  median {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
        samples.len(),
        at(0.0),
        at(0.5),
        at(0.99),
        at(0.999),
        at(1.0)
    );
}

fn same_thread<B: CanBus>(name: &str, near: &mut B, far: &mut B) {
    let mut samples = Vec::with_capacity(ROUNDS);
    for n in 0..ROUNDS {
        let sent = frame(n);
        let start = Instant::now();
        send_retrying(near, &sent);
        match far.recv_until(start + PATIENCE) {
            Ok(got) if got == sent => samples.push(start.elapsed()),
            other => panic!("frame {n}: {other:?}"),
        }
    }
    print(name, "same thread, send -> receive", samples);
}

fn echo_thread<B: CanBus + Send + 'static>(name: &str, mut near: B, mut far: B) {
    let echoer = std::thread::spawn(move || {
        for _ in 0..ROUNDS {
            match far.recv_until(Instant::now() + PATIENCE) {
                Ok(got) => send_retrying(&mut far, &got),
                Err(e) => panic!("echo receive: {e}"),
            }
        }
    });
    let mut samples = Vec::with_capacity(ROUNDS);
    for n in 0..ROUNDS {
        let sent = frame(n);
        let start = Instant::now();
        send_retrying(&mut near, &sent);
        match near.recv_until(start + PATIENCE) {
            Ok(back) if back == sent => samples.push(start.elapsed()),
            other => panic!("round {n}: {other:?}"),
        }
    }
    echoer
        .join()
        .unwrap_or_else(|_| panic!("echo thread panicked"));
    print(name, "echo thread, round trip", samples);
}

fn measure<B: CanBus + Send + 'static>(name: &str, mut near: B, mut far: B) {
    same_thread(name, &mut near, &mut far);
    echo_thread(name, near, far);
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
