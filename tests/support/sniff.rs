//! A sniffer: a thread that receives every frame on some vcan interfaces (a socket of its
//! own on each, as `candump` would) until told to stop, and hands them back in order.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, CanBus, SocketCanBus};
use sea_protocol::frame::Frame;

/// Frames heard on one interface, in arrival order.
pub struct Heard {
    /// The interface.
    pub interface: String,
    /// The frames.
    pub frames: Vec<Frame>,
}

/// A running sniffer.
pub struct Sniffer {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<Heard>>,
}

impl Sniffer {
    /// Opens a socket on each `(interface, mode)` (receive queue enlarged to 4 MiB, so a
    /// burst is not dropped while the thread is descheduled) and starts receiving.
    pub fn start(interfaces: &[(String, BusMode)]) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = interfaces
            .iter()
            .map(|(name, mode)| {
                let mut bus = SocketCanBus::open(name, *mode)
                    .unwrap_or_else(|e| panic!("sniffer: cannot open {name}: {e}"));
                let _ = bus.set_rx_queue_bytes(4 << 20);
                let stop = Arc::clone(&stop);
                let interface = name.clone();
                std::thread::spawn(move || {
                    let mut frames = Vec::new();
                    loop {
                        match bus.recv_until(Instant::now() + Duration::from_millis(50)) {
                            Ok(f) => frames.push(f),
                            Err(BusError::WouldBlock) => {
                                if stop.load(Ordering::Acquire) {
                                    break;
                                }
                            }
                            Err(e) => panic!("sniffer on {interface}: {e}"),
                        }
                    }
                    Heard { interface, frames }
                })
            })
            .collect();
        Self { stop, threads }
    }

    /// Stops receiving once the interfaces have been quiet for 50 ms and returns what was
    /// heard, per interface in the order given.
    pub fn finish(self) -> Vec<Heard> {
        self.stop.store(true, Ordering::Release);
        self.threads
            .into_iter()
            .map(|t| t.join().expect("sniffer thread"))
            .collect()
    }
}
