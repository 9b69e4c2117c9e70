//! `sea record` when the disk fills up or the file size limit is reached (issue 13 finding 7):
//! it exits at once with status 1 and a message naming the file, the error and the frames on
//! disk, and leaves a file that sea-record and the Python `mcap` reader read up to the last
//! complete chunk, every message intact.
//!
//! Needs root (a 256 KiB tmpfs is mounted; CI runs as root), `prlimit` (util-linux) and, once
//! per target directory, PyPI (record/tests/support/mcap_oracle.rs); without them it fails,
//! never skips. Build sead first (`cargo build -p sead`, see tests/common).

mod common;
#[path = "../../record/tests/support/lines.rs"]
mod lines;
#[path = "../../record/tests/support/mcap_oracle.rs"]
mod oracle;
#[path = "../../record/tests/support/tmpfs.rs"]
mod tmpfs;

use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use common::{PATIENCE, SimDaemon, sea_binary};
use lines::{Lines, number_after};
use sea_record::{Recorded, read_file};

/// Bound from the disk being full to `sea record`'s exit: its next chunk is due 100 ms of
/// telemetry later, it looks at the writer after every wait for a cycle (≤ 100 ms); so about
/// 0.2 s, and 3 s leaves room for a loaded machine. "Silently" (the finding) is never.
const PROMPT: Duration = Duration::from_secs(3);
/// Poll interval of the waits (each re-checks its condition).
const POLL: Duration = Duration::from_millis(20);

/// Starts `sea record OUT` against `sim`, under the command `wrapper` (e.g. `prlimit …`) if
/// one is given, and waits until it says it records.
fn start_recording(sim: &SimDaemon, out: &Path, wrapper: &[&str]) -> (Child, Lines) {
    let mut c = match wrapper.split_first() {
        Some((program, args)) => {
            let mut c = Command::new(program);
            c.args(args).arg(sea_binary()).arg("record").arg(out);
            sim.env().apply(&mut c);
            c
        }
        None => {
            let mut c = sim.sea_command(&["record"]);
            c.arg(out);
            c
        }
    };
    let mut child = c
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("spawn {c:?}: {e}"));
    let mut lines = Lines::read(child.stderr.take().expect("sea's stderr"));
    lines.wait("the recording's start", PATIENCE, |l| {
        l.contains("sea: recording")
    });
    (child, lines)
}

/// Waits (bounded) for `child` to exit; returns its status and when it was seen exited.
fn wait_exit(child: &mut Child, lines: &Lines) -> (ExitStatus, Instant) {
    let deadline = Instant::now() + PATIENCE;
    loop {
        if let Some(status) = child.try_wait().expect("try_wait sea record") {
            return (status, Instant::now());
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "sea record still running after {PATIENCE:?}:\n{}",
                lines.text()
            );
        }
        std::thread::sleep(POLL);
    }
}

/// Checks what `sea record` said when it stopped (status 1, the file, `error`) and the file
/// it left: a complete MCAP file holding the `N` frames the message gives, read the same by
/// sea-record and the Python reader, in increasing cycle order (a subscriber misses cycles).
fn check_stopped(status: ExitStatus, said: &str, out: &Path, error: &str) -> u64 {
    assert_eq!(
        status.code(),
        Some(1),
        "exit status 1, not a signal:\n{said}"
    );
    assert!(
        said.contains(&format!(
            "sea: error: writing {} failed: {error}",
            out.display()
        )),
        "the message names the file and {error:?}:\n{said}"
    );
    let frames = number_after(said, "with ");
    assert!(frames > 0, "{said}");
    let mut sequences = Vec::new();
    let summary = read_file(out, |m| {
        if let Recorded::Telemetry { frame, .. } = m {
            sequences.push(frame.sequence);
        }
    })
    .expect("sea-record reads the file");
    assert_eq!(summary.tail_error, None, "the file ends with its footer");
    assert_eq!(
        sequences.len() as u64,
        frames,
        "the frames the message gives"
    );
    assert!(
        sequences[0] >= 1 && sequences.windows(2).all(|w| w[0] < w[1]),
        "{sequences:?}"
    );
    let python = oracle::read(out, true);
    assert_eq!(python.sequences, sequences, "{}", python.output);
    frames
}

#[test]
fn finding_7_sea_record_on_a_full_disk_exits_at_once_with_the_error_and_a_readable_file() {
    let sim = SimDaemon::start();
    let fs = tmpfs::Tmpfs::mount("sea-record-finding7", "256k");
    let out = fs.dir().join("out.mcap");
    let (mut child, mut lines) = start_recording(&sim, &out, &[]);
    // Some chunks on disk, then the disk fills up.
    let deadline = Instant::now() + PATIENCE;
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 16 * 1024 {
        assert!(
            child.try_wait().expect("try_wait").is_none() && Instant::now() < deadline,
            "sea record stopped or its file did not grow:\n{}",
            lines.text()
        );
        std::thread::sleep(POLL);
    }
    let filled = fs.fill();
    let full_at = Instant::now();
    let (status, exited_at) = wait_exit(&mut child, &lines);
    let delay = exited_at.saturating_duration_since(full_at);
    let said = lines.rest(PATIENCE);
    assert!(
        delay < PROMPT,
        "exited {delay:?} after the disk was full:\n{said}"
    );
    let frames = check_stopped(status, &said, &out, "No space left on device (os error 28)");
    eprintln!(
        "finding 7 (sea record): disk full ({filled} bytes of filler) → exit 1 after \
         {delay:?}; {frames} frames in the file, read by both readers"
    );
}

#[test]
fn finding_7_sea_record_past_the_file_size_limit_stops_with_efbig_instead_of_dying() {
    let sim = SimDaemon::start();
    let out = sim.env().root.join("limited.mcap");
    let limit: u64 = 64 * 1024;
    let fsize = format!("--fsize={limit}");
    assert!(
        Path::new("/usr/bin/prlimit").is_file(),
        "this test needs prlimit (util-linux); it is not skipped"
    );
    // Without SIGXFSZ ignored, the first write past the limit kills sea (signal 25).
    let (mut child, lines) = start_recording(&sim, &out, &["/usr/bin/prlimit", &fsize, "--"]);
    let (status, _) = wait_exit(&mut child, &lines);
    let mut lines = lines;
    let said = lines.rest(PATIENCE);
    let frames = check_stopped(status, &said, &out, "File too large (os error 27)");
    let len = std::fs::metadata(&out).expect("the file").len();
    assert!(len <= limit, "{len} bytes under a limit of {limit}");
    eprintln!("finding 7 (sea record, ulimit -f): EFBIG → exit 1; {frames} frames, {len} bytes");
}
