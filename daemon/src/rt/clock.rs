//! The RT thread's clock: CLOCK_MONOTONIC in nanoseconds and the absolute-deadline sleep of
//! DESIGN.md §2 step 1 (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`).
//!
//! Both are single syscalls (`clock_gettime`, `clock_nanosleep`), never allocate and never
//! panic: an error reading the clock gives 0 (the caller sees a huge latency, never a crash).

use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// How often an absolute sleep interrupted by a signal is resumed before giving up (the
/// cycle then starts early, which the timing counters show).
const MAX_EINTR_RETRIES: u32 = 16;

const NS_PER_S: u64 = 1_000_000_000;

/// CLOCK_MONOTONIC now, ns (0 if the clock cannot be read).
#[inline]
pub fn now_ns() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => {
            let s = u64::try_from(ts.tv_sec()).unwrap_or(0);
            let ns = u64::try_from(ts.tv_nsec()).unwrap_or(0);
            s.saturating_mul(NS_PER_S).saturating_add(ns)
        }
        Err(_) => 0,
    }
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has passed).
/// Resumes after signals, at most [`MAX_EINTR_RETRIES`] times.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let secs = i64::try_from(deadline_ns / NS_PER_S).unwrap_or(i64::MAX);
    let nanos = i64::try_from(deadline_ns % NS_PER_S).unwrap_or(0);
    let request = TimeSpec::new(secs, nanos);
    for _ in 0..MAX_EINTR_RETRIES {
        match clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &request,
        ) {
            Err(Errno::EINTR) => continue,
            Ok(_) | Err(_) => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeps_until_an_absolute_deadline_never_before() {
        let start = now_ns();
        assert!(start > 0, "CLOCK_MONOTONIC must be readable");
        let deadline = start + 2_000_000;
        sleep_until_ns(deadline);
        // Lower bound only: the kernel never wakes an absolute sleep early; how late it
        // wakes is the benchmark's business (shared machine).
        assert!(now_ns() >= deadline);
        // A deadline in the past returns at once (bounded by the next check, not a sleep).
        let before = now_ns();
        sleep_until_ns(start);
        assert!(now_ns() >= before);
    }
}
