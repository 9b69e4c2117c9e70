//! The independent reader of the recording tests: the Python `mcap` and `mcap-ros2-support`
//! packages from PyPI (pinned below), installed into a virtual environment of their own
//! under the target directory on first use, running `record/tools/crosscheck.py`. Shared by
//! sea-record's, sead's and the CLI's tests (`#[path]`).
//!
//! Needs `python3` with the `venv` module and, once per target directory, access to PyPI.
//! When either is missing the test fails saying so: it is never skipped.

#![allow(dead_code)] // Each test binary uses a different part.

#[path = "lock.rs"]
pub mod lock;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The packages, pinned (the versions the tests were written against).
const PACKAGES: [&str; 2] = ["mcap==1.6.0", "mcap-ros2-support==0.6.0"];

/// The workspace's `target` directory (or `CARGO_TARGET_DIR`): the test executable is
/// `<target>/<profile>/deps/<test>-<hash>`.
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.ancestors()
        .nth(3)
        .expect("the test executable is in <target>/<profile>/deps")
        .to_path_buf()
}

fn run(command: &mut Command, what: &str) {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run {command:?}: {e}"));
    assert!(
        out.status.success(),
        "{what}: {command:?} failed ({}):\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The venv's python, with the packages installed (once; test processes running at the same
/// time wait for each other on a lock file).
pub fn python() -> PathBuf {
    let venv = target_dir().join("py-mcap");
    let _lock = lock::hold(&target_dir().join("py-mcap.lock"));
    let python = venv.join("bin/python");
    let marker = venv.join("sea-installed");
    let wanted = PACKAGES.join(" ");
    if std::fs::read_to_string(&marker).ok().as_deref() != Some(wanted.as_str()) {
        let _ = std::fs::remove_dir_all(&venv);
        run(
            Command::new("python3").arg("-m").arg("venv").arg(&venv),
            "creating the Python venv for the independent MCAP reader (needs python3-venv)",
        );
        run(
            Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(PACKAGES),
            "installing the Python mcap packages from PyPI (needs network once)",
        );
        std::fs::write(&marker, &wanted).expect("write the venv marker");
    }
    python
}

/// What the Python reader found in one file.
#[derive(Debug)]
pub struct PythonRead {
    /// `/sea/telemetry` sequence numbers, in file order.
    pub sequences: Vec<u64>,
    /// Everything it printed.
    pub output: String,
}

/// Reads `path` with crosscheck.py: every telemetry message intact, sequence numbers
/// contiguous (increasing with `allow_gaps`); panics with its output if not.
pub fn read(path: &Path, allow_gaps: bool) -> PythonRead {
    read_with(path, allow_gaps, &[])
}

/// The units the Python reader found in `path`'s last `/sea/info`, one line per actuator:
/// `1 knee rotary effort=N·m displacement=rad velocity=rad/s stiffness=N·m/rad` (the file
/// checked as [`read`] does, with gaps allowed).
pub fn units(path: &Path) -> Vec<String> {
    read_with(path, true, &["--units"])
        .output
        .lines()
        .filter_map(|l| l.strip_prefix("units: "))
        .map(str::to_string)
        .collect()
}

/// The `/sea/log` messages the Python reader found in `path`, each as the JSON object it
/// printed (its fields and `log_time`), after checking them against `foxglove.Log` (the file
/// checked as [`read`] does, with gaps allowed).
pub fn logs(path: &Path) -> Vec<String> {
    read_with(path, true, &["--log"])
        .output
        .lines()
        .filter_map(|l| l.strip_prefix("log: "))
        .map(str::to_string)
        .collect()
}

fn read_with(path: &Path, allow_gaps: bool, extra: &[&str]) -> PythonRead {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("record/tools/crosscheck.py");
    let mut c = Command::new(python());
    // The units are UTF-8 (N·m): whatever the locale, print them as such.
    c.env("PYTHONIOENCODING", "utf-8");
    c.arg(&script).arg("--sequences").args(extra);
    if allow_gaps {
        c.arg("--allow-gaps");
    }
    let out = c.arg(path).output().expect("run crosscheck.py");
    let output = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "the Python mcap reader refused {}:\n{output}",
        path.display()
    );
    let line = output
        .lines()
        .find_map(|l| l.strip_prefix("sequences:"))
        .unwrap_or_else(|| panic!("no sequences line:\n{output}"));
    let sequences = line
        .split_whitespace()
        .map(|s| s.parse().expect("a sequence number"))
        .collect();
    PythonRead { sequences, output }
}
