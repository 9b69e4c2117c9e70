//! An exclusive lock on a file shared by test processes (`#[path]`): the Python venv's
//! installation, the machine-wide `sead --sim` slot.

use std::fs::File;
use std::path::Path;

/// Opens (creating) `path` and waits for an exclusive lock on it, held until the file is
/// dropped.
pub fn hold(path: &Path) -> File {
    let f = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    f.lock()
        .unwrap_or_else(|e| panic!("lock {}: {e}", path.display()));
    f
}
