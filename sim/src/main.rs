//! `sea-sim`: the emulated drives of one bus of a robot file on a SocketCAN interface, as a
//! process of its own, the way hardware would be.
//!
//! ```text
//! sea-sim --bus vcan0 --config robot.toml [--bus-name NAME] [--pacing lockstep|realtime]
//!         [--fault SPEC]... [--couple A,B[,C...]]... [--seed N] [--fd]
//! ```
//!
//! It runs until SIGTERM or SIGINT, then prints its frame counters and exits with status 0.
//! Bad arguments exit with status 2, a bad robot file or an interface that cannot be opened
//! with status 1, each with a message saying what is wrong.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, Ordering};

use nix::sys::signal::{SigSet, Signal};
use sea_sim::process::{self, Args};

fn run(args: &Args) -> Result<(), String> {
    // SIGTERM and SIGINT are blocked in every thread and taken by one waiting thread
    // (sigwait), which raises the flag the emulator loop checks between slices.
    let signals: SigSet = [Signal::SIGTERM, Signal::SIGINT].into_iter().collect();
    signals
        .thread_block()
        .map_err(|e| format!("cannot block SIGTERM/SIGINT: {e}"))?;
    let caught = Arc::new(AtomicI32::new(0));
    let flag = Arc::clone(&caught);
    std::thread::spawn(move || {
        if let Ok(signal) = signals.wait() {
            flag.store(signal as i32, Ordering::Release);
        }
    });

    let c = process::run(args, &|| caught.load(Ordering::Acquire) != 0, "sea-sim")?;
    let signal = Signal::try_from(caught.load(Ordering::Acquire))
        .map(Signal::as_str)
        .unwrap_or("a signal");
    eprintln!(
        "sea-sim: {signal}: stopping; frames received {}, sent {}, send failures {}, \
         undecodable {}, SYNCs {}, garbage {}, flood {}",
        c.received, c.sent, c.send_failures, c.undecodable, c.syncs, c.garbage, c.flood
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match process::parse(std::env::args_os().skip(1)) {
        Ok(args) => args,
        Err(e) => {
            // A usage error (stderr, exit 2) or --help/--version (stdout, exit 0).
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("sea-sim: {message}");
            ExitCode::FAILURE
        }
    }
}
