//! Issue 13, finding 13: `sea status` segfaulted on every call in one guest boot, and was
//! not reproduced since. Whatever state the daemon and its shared memory are in — serving,
//! a second daemon of the same instance refused beside it, killed with SIGKILL (its
//! iceoryx2 files left behind), restarted over those files — every `sea status`, `sea status
//! --json` and `sea top` ends with an exit code that says what is wrong, never with a signal.
//!
//! With `SEA_TEST_WRAPPER` set (e.g. `valgrind --error-exitcode=99 -q`), every `sea` runs
//! under it: `tests/run`'s sanitizer stage runs this test so, so that an invalid read of
//! shared memory that happens not to crash still fails (memcheck's exit status 99).
//!
//! Needs the sead binary: `cargo build -p sead` first (see `common`).

mod common;

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Output, Stdio};

use common::{SimDaemon, describe, sea_binary, sead_binary};
use sea_client::cli::common::{EXIT_NO_DAEMON, EXIT_OK};

/// Runs `sea args` against `sim`'s environment, under `SEA_TEST_WRAPPER` if it is set.
fn sea(sim: &SimDaemon, args: &[&str]) -> Output {
    let wrapper = std::env::var("SEA_TEST_WRAPPER").unwrap_or_default();
    let mut words = wrapper.split_whitespace();
    let mut command = match words.next() {
        Some(program) => {
            let mut c = Command::new(program);
            c.args(words).arg(sea_binary());
            c
        }
        None => Command::new(sea_binary()),
    };
    command.args(args).stdin(Stdio::null());
    sim.env().apply(&mut command);
    command.output().expect("run sea")
}

/// Asserts that `out` is an exit with `code`, not a death by a signal.
fn exits_with(out: &Output, code: u8, what: &str) {
    assert_eq!(
        out.status.signal(),
        None,
        "{what}: killed by signal {:?}\n{}",
        out.status.signal(),
        describe(out)
    );
    assert_eq!(
        out.status.code(),
        Some(i32::from(code)),
        "{what}: exit code\n{}",
        describe(out)
    );
}

const COMMANDS: [&[&str]; 3] = [&["status"], &["status", "--json"], &["top", "--count", "2"]];

#[test]
fn finding_13_sea_status_exits_with_a_code_in_every_daemon_state() {
    let mut sim = SimDaemon::start();
    for args in COMMANDS {
        exits_with(
            &sea(&sim, args),
            EXIT_OK,
            &format!("sea {args:?} against sead --sim"),
        );
    }

    // A second daemon of the same instance is refused; the first still serves.
    let mut second = Command::new(sead_binary());
    second.arg("--sim").stdin(Stdio::null());
    sim.env().apply(&mut second);
    let refused = second.output().expect("run a second sead");
    assert_eq!(refused.status.signal(), None, "{}", describe(&refused));
    assert_ne!(refused.status.code(), Some(0), "{}", describe(&refused));
    exits_with(
        &sea(&sim, &["status"]),
        EXIT_OK,
        "sea status beside a refused second sead",
    );

    // Killed with SIGKILL: its shared memory and node files stay behind.
    sim.kill_hard();
    for _ in 0..2 {
        exits_with(
            &sea(&sim, &["status"]),
            EXIT_NO_DAEMON,
            "sea status after sead was SIGKILLed",
        );
    }

    // Restarted over what the killed one left.
    sim.restart();
    for args in COMMANDS {
        exits_with(
            &sea(&sim, args),
            EXIT_OK,
            &format!("sea {args:?} after the restart"),
        );
    }
}
