//! Helpers shared by the bus test binaries.

use std::time::{Duration, Instant};

use sea_bus::{BusError, CanBus, Frame};

/// CPU time this thread has used, from /proc (Linux; present on the host and in the guest).
/// The kernel brings the figure up to date at scheduler ticks, so it may be a tick stale.
pub fn thread_cpu_time() -> Duration {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
    let ns: u64 = text.split_whitespace().next().unwrap().parse().unwrap();
    Duration::from_nanos(ns)
}

/// One `recv_until(now + wait)` on `bus`, measured: its result, the wall time it took and
/// the CPU time this thread spent in it.
pub fn timed_recv_until<B: CanBus>(
    bus: &mut B,
    wait: Duration,
) -> (Result<Frame, BusError>, Duration, Duration) {
    let cpu_before = thread_cpu_time();
    let start = Instant::now();
    let got = bus.recv_until(start + wait);
    let elapsed = start.elapsed();
    (got, elapsed, thread_cpu_time() - cpu_before)
}
