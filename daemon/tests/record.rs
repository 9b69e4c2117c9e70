//! `sead --sim --record` onto a file system that fills up mid-run (issue 13 finding 7): the
//! daemon says so at once (one line: the file, the error, the frames on disk), its loop goes
//! on, and the file reads — by sea-record and by the Python `mcap` reader — up to the last
//! complete chunk, every cycle from 1 on intact.
//!
//! Needs root (it mounts a 256 KiB tmpfs; CI runs as root) and, once per target directory,
//! PyPI (record/tests/support/mcap_oracle.rs); without either it fails, never skips.

#[path = "../../record/tests/support/lines.rs"]
mod lines;
#[path = "../../record/tests/support/mcap_oracle.rs"]
mod oracle;
#[path = "../../record/tests/support/tmpfs.rs"]
mod tmpfs;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use lines::{Lines, number_after};
use sea_record::{Recorded, read_file};

/// Bound on start-up and shutdown (debug build, two cores shared with other builds); every
/// wait ends as soon as its condition holds.
const PATIENCE: Duration = Duration::from_secs(60);
/// Bound from the disk being full to the report: the next chunk is due 100 ms of cycles
/// later and the recorder polls every 2 ms, so the report normally comes within about
/// 0.1 s; 3 s leaves room for a loaded machine, and "silently" (the finding) is never.
const PROMPT: Duration = Duration::from_secs(3);
/// Poll interval while waiting for the file to grow (each poll re-checks its condition).
const POLL: Duration = Duration::from_millis(20);

/// The machine-wide `sead --sim` slot the CLI's tests use too (client/tests/common): one
/// such daemon at a time, as their SCHED_FIFO threads starve each other on two cores.
fn serial_slot() -> File {
    oracle::lock::hold(&std::env::temp_dir().join("sea-client-tests-sead-sim.lock"))
}

/// `sead --sim --record`, its stderr read line by line.
struct Sead {
    child: Child,
    lines: Lines,
}

impl Sead {
    fn spawn(record: &Path, ipc: &Path) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_sead"))
            .arg("--sim")
            .arg("--record")
            .arg(record)
            .env("SEA_IPC_ROOT", ipc)
            .env("SEA_IPC_PREFIX", format!("rec{}_", std::process::id()))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn sead --sim --record");
        let lines = Lines::read(child.stderr.take().expect("sead's stderr"));
        Self { child, lines }
    }

    /// The next line of sead's that `matches`, within `PATIENCE`.
    fn wait_line(&mut self, what: &str, matches: impl Fn(&str) -> bool) -> (Instant, String) {
        self.lines.wait(what, PATIENCE, matches)
    }

    fn log(&self) -> String {
        self.lines.text()
    }

    fn assert_running(&mut self, what: &str) {
        if let Some(status) = self.child.try_wait().expect("try_wait sead") {
            panic!("sead exited ({status}) {what}; it said:\n{}", self.log());
        }
    }

    /// SIGTERM, then the exit within `PATIENCE`; returns it and all sead said.
    fn stop(mut self) -> (std::process::ExitStatus, String) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).expect("SIGTERM sead");
        let deadline = Instant::now() + PATIENCE;
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("try_wait sead") {
                break status;
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "sead did not exit within {PATIENCE:?} of SIGTERM:\n{}",
                    self.log()
                );
            }
            std::thread::sleep(POLL);
        };
        // sead exited: its stderr ends, and the rest of it is there.
        (status, self.lines.rest(PATIENCE))
    }
}

impl Drop for Sead {
    fn drop(&mut self) {
        // A failing test: no daemon left behind (a no-op after stop).
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn finding_7_sead_record_on_a_full_disk_reports_at_once_runs_on_and_leaves_a_readable_file() {
    let _slot = serial_slot();
    let fs = tmpfs::Tmpfs::mount("sead-finding7", "256k");
    let ipc: PathBuf =
        std::env::temp_dir().join(format!("sead-finding7-ipc-{}", std::process::id()));
    std::fs::create_dir_all(&ipc).expect("the iceoryx2 root directory");
    let out = fs.dir().join("run.mcap");
    let mut sead = Sead::spawn(&out, &ipc);
    sead.wait_line("recording announcement", |l| {
        l.contains("recording telemetry to")
    });

    // Some chunks (100 ms of cycles each) on disk, then the disk fills up.
    let deadline = Instant::now() + PATIENCE;
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 24 * 1024 {
        sead.assert_running("before the disk was full");
        assert!(
            Instant::now() < deadline,
            "the recording did not grow:\n{}",
            sead.log()
        );
        std::thread::sleep(POLL);
    }
    let filled = fs.fill();
    let full_at = Instant::now();
    let report_line = |l: &str| l.starts_with("sead: error: recording: writing ");
    let (at, report) = sead.wait_line("report of the full disk", report_line);
    let delay = at.saturating_duration_since(full_at);
    assert!(
        delay < PROMPT,
        "reported {delay:?} after the disk was full: {report}"
    );
    assert!(
        report.contains(&out.display().to_string())
            && report.contains("No space left on device (os error 28)"),
        "the report names the file and the error: {report}"
    );
    let frames = number_after(&report, "with ");
    assert!(frames > 0, "{report}");

    // The loop goes on: the status line's cycle count keeps growing past the recording.
    let status = |l: &str| l.starts_with("sead: cycle ");
    let (_, first) = sead.wait_line("status line after the report", status);
    let (_, second) = sead.wait_line("second status line after the report", status);
    let (c1, c2) = (
        number_after(&first, "cycle "),
        number_after(&second, "cycle "),
    );
    assert!(
        frames < c1 && c1 < c2,
        "cycles {c1}, {c2} after {frames} recorded:\n{}",
        sead.log()
    );
    sead.assert_running("after the report");
    let (exit, log) = sead.stop();
    assert!(exit.success(), "sead exited {exit} after SIGTERM:\n{log}");
    assert_eq!(
        log.lines().filter(|l| report_line(l)).count(),
        1,
        "reported once:\n{log}"
    );

    // sea-record's reader: a complete MCAP file, every cycle from 1 to the last reported.
    let mut sequences = Vec::new();
    let summary = read_file(&out, |m| {
        if let Recorded::Telemetry { frame, .. } = m {
            sequences.push(frame.sequence);
        }
    })
    .expect("sea-record reads the file");
    assert_eq!(summary.tail_error, None, "the file ends with its footer");
    let expected: Vec<u64> = (1..=frames).collect();
    assert_eq!(sequences, expected, "cycles 1..={frames}, contiguous");
    // The independent reader agrees, message for message.
    let python = oracle::read(&out, false);
    assert_eq!(python.sequences, expected, "{}", python.output);
    eprintln!(
        "finding 7 (sead): disk full ({filled} bytes of filler) → reported after {delay:?}; \
         {frames} cycles in the file, read by both readers; the loop ran on to cycle {c2}"
    );
    let _ = std::fs::remove_dir_all(&ipc);
}
