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
//! The cause (the second test): a `sea` whose IPC root's filesystem is nearly full dies of
//! SIGBUS in iceoryx2's sparse mappings, on every call while the filesystem stays full.
//!
//! Needs the sead binary: `cargo build -p sead` first (see `common`).

mod common;

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Output, Stdio};

use common::{SimDaemon, describe, sea_binary, sead_binary};
use sea_client::cli::common::{EXIT_FAILED, EXIT_NO_DAEMON, EXIT_OK};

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

/// Finding 13's cause, found by attacking the IPC root's filesystem: iceoryx2 maps its files
/// sparse, so a `sea` on a root whose filesystem has only 8–32 KiB left (a tmpfs some test or
/// log filled — the guest's were small) touched a page the filesystem could not back and died
/// of SIGBUS, on every call until the space came back (measured before the fix: exit by
/// signal 7 at 8, 16 and 32 KiB left; with 4 KiB left iceoryx2 failed cleanly, with ≥ 64 KiB
/// it worked). Now sea and sead check the free space before they create a file there: with
/// too little, `sea status` exits with an IPC error that names the root and the space and a
/// new sead refuses to start the same way; with the space back, both work again.
///
/// It mounts a 64 MiB tmpfs in a private mount namespace (`unshare --mount`, where this
/// binary runs [`zz_child_full_ipc_filesystem`]), so it must run as root (CI does): as any
/// other user it fails saying so rather than skip.
#[test]
fn finding_13_a_full_ipc_filesystem_is_an_error_not_a_signal() {
    assert!(
        nix_is_root(),
        "this test mounts a tmpfs in a private mount namespace: run it as root (CI does)"
    );
    // The child mounts its tmpfs over a fresh temp directory of its own (TMPDIR), not over
    // the system's: a checkout under /tmp would vanish under it (examples/, the binaries).
    let tmp = std::env::temp_dir().join(format!("sea-f13-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("create the child's temp directory");
    let out = Command::new("unshare")
        .args(["--mount", "--propagation", "private"])
        .arg(std::env::current_exe().expect("this test binary"))
        .args([
            "--exact",
            "zz_child_full_ipc_filesystem",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, "1")
        .env("TMPDIR", &tmp)
        // Not under SEA_TEST_WRAPPER: valgrind writes its own files to the temp directory,
        // which the child fills (the other test runs every sea under it).
        .env_remove("SEA_TEST_WRAPPER")
        .stdin(Stdio::null())
        .output()
        .expect("run unshare (util-linux)");
    let _ = std::fs::remove_dir(&tmp);
    assert!(
        out.status.success(),
        "the child in its own mount namespace failed:\n{}",
        describe(&out)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("1 passed"),
        "the child test did not run:\n{}",
        describe(&out)
    );
}

/// Set by the parent test for the child it runs in a private mount namespace.
const CHILD_ENV: &str = "SEA_TEST_FULL_FS_CHILD";

fn nix_is_root() -> bool {
    nix::unistd::Uid::effective().is_root()
}

/// Leaves `leave` bytes free on the filesystem of `dir` by writing `dir/filler`.
fn fill_leaving(dir: &std::path::Path, leave: u64) {
    use std::io::Write;
    let filler = dir.join("filler");
    let _ = std::fs::remove_file(&filler);
    let free = free_bytes(dir);
    assert!(free > leave, "{free} bytes free, cannot leave {leave}");
    let mut f = std::fs::File::create(&filler).expect("create the filler");
    let block = vec![0xA5u8; 4096];
    let mut left = free - leave;
    while left > 0 {
        let n = left.min(block.len() as u64) as usize;
        f.write_all(&block[..n]).expect("write the filler");
        left -= n as u64;
    }
    f.sync_all().expect("sync the filler");
    let now = free_bytes(dir);
    assert!(
        now <= leave + 4096,
        "{now} bytes free after the filler, wanted {leave}"
    );
}

fn free_bytes(dir: &std::path::Path) -> u64 {
    let out = Command::new("df")
        .args(["--output=avail", "-B1"])
        .arg(dir)
        .output()
        .expect("run df");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .nth(1)
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or_else(|| panic!("df's answer: {}", describe(&out)))
}

#[test]
#[ignore = "child process of finding_13_a_full_ipc_filesystem_is_an_error_not_a_signal"]
fn zz_child_full_ipc_filesystem() {
    // It mounts over the temp directory: only ever in the namespace its parent made.
    assert!(
        std::env::var_os(CHILD_ENV).is_some(),
        "run only by finding_13_a_full_ipc_filesystem_is_an_error_not_a_signal"
    );
    // The test fixtures put the IPC root (and sead's log) under the temp directory (the
    // parent's fresh TMPDIR): a small tmpfs there, seen by this process and its children
    // only.
    let tmp = std::env::temp_dir();
    let mount = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64m", "tmpfs"])
        .arg(&tmp)
        .output()
        .expect("run mount");
    assert!(mount.status.success(), "mount: {}", describe(&mount));
    let sim = SimDaemon::start();
    exits_with(&sea(&sim, &["status"]), EXIT_OK, "sea status, space left");
    let root = sim.env().root.clone();
    for leave_kib in [8u64, 16, 32, 512] {
        fill_leaving(&root, leave_kib * 1024);
        for args in COMMANDS {
            let out = sea(&sim, args);
            exits_with(
                &out,
                EXIT_FAILED,
                &format!("sea {args:?} with {leave_kib} KiB left"),
            );
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                err.contains(&root.display().to_string()) && err.contains("KiB free"),
                "sea {args:?} with {leave_kib} KiB left: the error names the root and its \
                 free space\n{}",
                describe(&out)
            );
        }
        // A new daemon refuses the same way (another prefix: not the running one's).
        let mut second = Command::new(sead_binary());
        second.arg("--sim").stdin(Stdio::null());
        sim.env().apply(&mut second);
        second.env("SEA_IPC_PREFIX", "full_");
        let refused = second.output().expect("run a second sead");
        assert_eq!(refused.status.signal(), None, "{}", describe(&refused));
        assert_ne!(refused.status.code(), Some(0), "{}", describe(&refused));
        assert!(
            String::from_utf8_lossy(&refused.stderr).contains("KiB free"),
            "sead with {leave_kib} KiB left says why\n{}",
            describe(&refused)
        );
    }
    // The space back: sea works again against the daemon that kept serving.
    std::fs::remove_file(root.join("filler")).expect("remove the filler");
    for args in COMMANDS {
        exits_with(
            &sea(&sim, args),
            EXIT_OK,
            &format!("sea {args:?}, space back"),
        );
    }
}
