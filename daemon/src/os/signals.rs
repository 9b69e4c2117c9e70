//! SIGTERM and SIGINT → a stop flag the main loop polls (the RT loop checks it once per
//! cycle: one relaxed atomic load, no syscall).
//!
//! The handler only stores to a static atomic (async-signal-safe). iceoryx2 is told not to
//! install handlers of its own (`SignalHandlingMode::Disabled` in [`crate::ipc`]), so these
//! are the only ones.

use std::sync::atomic::{AtomicBool, Ordering};

use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};

static STOP: AtomicBool = AtomicBool::new(false);
static LAST_SIGNAL: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

extern "C" fn on_stop_signal(signal: nix::libc::c_int) {
    LAST_SIGNAL.store(signal, Ordering::Relaxed);
    STOP.store(true, Ordering::Release);
}

/// The process's stop flag: set by SIGTERM or SIGINT once [`install_stop_handlers`] ran, or
/// by [`StopFlag::request`]. Cheap to copy; every copy reads the same flag.
#[derive(Clone, Copy, Debug)]
pub struct StopFlag {
    _private: (),
}

impl StopFlag {
    /// Whether a stop was requested (RT-safe: one atomic load).
    pub fn is_set(&self) -> bool {
        STOP.load(Ordering::Acquire)
    }

    /// Requests a stop from inside the process (same effect as SIGTERM).
    pub fn request(&self) {
        STOP.store(true, Ordering::Release);
    }

    /// The signal that set the flag (`None` if none did, e.g. [`request`](Self::request)).
    pub fn signal(&self) -> Option<Signal> {
        Signal::try_from(LAST_SIGNAL.load(Ordering::Relaxed)).ok()
    }
}

/// Installs the SIGTERM and SIGINT handlers (restarting interrupted syscalls, so blocking
/// non-RT calls are not cut short) and returns the flag they set.
pub fn install_stop_handlers() -> Result<StopFlag, nix::Error> {
    let action = SigAction::new(
        SigHandler::Handler(on_stop_signal),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in [Signal::SIGTERM, Signal::SIGINT] {
        // SAFETY: the handler only stores to atomics, which is async-signal-safe.
        unsafe { sigaction(signal, &action) }?;
    }
    Ok(StopFlag { _private: () })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigterm_sets_the_flag_and_the_process_lives_on() {
        let stop = install_stop_handlers().unwrap();
        // Without our handler SIGTERM would kill the test process: that it returns at all is
        // half the test.
        nix::sys::signal::raise(Signal::SIGTERM).unwrap();
        assert!(stop.is_set(), "SIGTERM sets the stop flag");
        assert_eq!(stop.signal(), Some(Signal::SIGTERM));
    }
}
