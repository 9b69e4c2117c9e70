//! The workspace binaries the scenarios run as processes (`sead`, `sea-sim`), found next to
//! the test executable: cargo puts an integration test in `target/<profile>/deps/` and the
//! workspace binaries in `target/<profile>/`.

use std::path::PathBuf;

/// The command that builds what the suite runs, for the error message.
pub const BUILD_HINT: &str = "cargo build -p sead -p sea-sim --bins";

/// The path of workspace binary `name` in the test executable's profile directory
/// (`target/debug/` for `target/debug/deps/hil-…`). Panics, saying how to build it, when it
/// is absent: a scenario cannot run without it, and skipping would hide that.
pub fn workspace_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("the test executable lies in target/<profile>/deps/");
    let path = profile_dir.join(name);
    assert!(
        path.is_file(),
        "sea-hil: {} not found: the HIL suite runs the workspace binaries as processes; build \
         them into the same target directory first: `{BUILD_HINT}` (with the same \
         CARGO_TARGET_DIR as the tests)",
        path.display()
    );
    path
}
