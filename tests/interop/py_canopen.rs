//! The independent CANopen implementation of the interoperability and EDS tests:
//! python-canopen from PyPI (pinned in `tests/interop/requirements.txt`), in the virtual
//! environment `tests/scripts/py-venv` makes under the target directory, and the scripts of
//! `tests/interop/`. Shared by sea-sim's EDS test and sea-hil's interop tests (`#[path]`).
//!
//! Needs `python3` with the `venv` module and, once per target directory, PyPI. When either
//! is missing the test fails saying so: it is never skipped. In the QEMU guest of the vcan
//! stage the host's files are read-only: the venv must have been made on the host first
//! (`tests/run` runs `tests/scripts/py-venv` before it boots the guest).

#![allow(dead_code)] // Each test binary uses a different part.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's root.
pub fn repo() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .find(|d| d.join("tests/scripts/py-venv").is_file())
        .expect("the repository root above CARGO_MANIFEST_DIR")
        .to_path_buf()
}

/// The workspace's `target` directory (or `CARGO_TARGET_DIR`): the test executable is
/// `<target>/<profile>/deps/<test>-<hash>`.
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.ancestors()
        .nth(3)
        .expect("the test executable is in <target>/<profile>/deps")
        .to_path_buf()
}

/// The venv's python, the venv made first when it is missing or stale.
pub fn python() -> PathBuf {
    let out = Command::new(repo().join("tests/scripts/py-venv"))
        .arg(target_dir())
        .output()
        .expect("run tests/scripts/py-venv");
    assert!(
        out.status.success(),
        "tests/scripts/py-venv failed: python-canopen is not available ({}):\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let python = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    assert!(python.is_file(), "py-venv printed {python:?}, not a file");
    python
}

/// A script of `tests/interop/`.
pub fn script(name: &str) -> PathBuf {
    repo().join("tests/interop").join(name)
}

/// Runs `command` to its end; panics with its output unless it succeeded.
pub fn run_ok(command: &mut Command, what: &str) -> Output {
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
    out
}
