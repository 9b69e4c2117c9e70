//! A really full file system for the finding-7 tests of sead and the CLI (`#[path]`): a small
//! tmpfs the test mounts (`mount -t tmpfs -o size=…`; root needed, as CI runs) and fills.
//! When it cannot be mounted the test fails saying why: it is never skipped.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A tmpfs mounted on a fresh directory under the temporary directory; unmounted (and the
/// directory removed) on drop.
pub struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    /// Mounts a tmpfs of `size` (mount's syntax: `256k`) on a new directory named after
    /// `name` and this process.
    pub fn mount(name: &str, size: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .output()
            .unwrap_or_else(|e| panic!("cannot run mount: {e}"));
        assert!(
            out.status.success(),
            "cannot mount a {size} tmpfs on {} ({}: {}): this test needs root, as CI runs; it \
             is not skipped",
            dir.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
        Self { dir }
    }

    /// The mount point.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Fills what room is left with a file of zeros, up to the first ENOSPC; returns the
    /// bytes it took.
    pub fn fill(&self) -> u64 {
        let path = self.dir.join("filler");
        let mut f = std::fs::File::create(&path)
            .unwrap_or_else(|e| panic!("create {}: {e}", path.display()));
        let block = [0u8; 4096];
        let mut written = 0u64;
        loop {
            match f.write(&block) {
                Ok(0) => panic!("{}: a write of 0 bytes", path.display()),
                Ok(n) => written += n as u64,
                Err(e) if e.raw_os_error() == Some(28) => return written,
                Err(e) => panic!("filling {}: {e}", path.display()),
            }
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        // Only the mount and the directory this fixture made.
        let _ = Command::new("umount").arg(&self.dir).status();
        let _ = std::fs::remove_dir(&self.dir);
    }
}
