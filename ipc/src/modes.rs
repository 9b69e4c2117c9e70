//! Taking others' bits off what iceoryx2 created: [`secure`].
//!
//! iceoryx2 0.10 has no run-time setting for the modes of its files: it applies fixed modes
//! with `fchmod`/`chmod` after creating each one, so the process's umask (the unit's
//! `UMask=`) has no effect (finding 6 of issue 13). Built with its `dev_permissions`
//! feature (this crate enables it) the final modes are `0666` (dynamic storage, shared
//! memory, connections, monitoring locks, event sockets), `0444` (static configs, node
//! details, tags) and `0777` (directories); without it they are `0600`/`0400`/`0750`, which
//! locks every other member of the group out.
//!
//! So the boundary is the root directory ([`crate::Root`]): nobody outside its group can
//! enter it. [`secure`] then brings what this process owns in it to the group-only modes
//! and the root's group: `0666` → `0660`, `0444` → `0440`, directories `0777` → `2770`. It
//! changes only those exact final modes, never a file still being created (iceoryx2 marks
//! creation in progress by other modes: `0200`, `0600`), so it cannot race with iceoryx2's
//! own permission changes. A file a process creates later (a connection made lazily when a
//! peer appears) keeps iceoryx2's mode until that process calls [`secure`] again (sead every
//! second, a client when it connects or reconnects); it is inside the closed root meanwhile.

use std::fs;
use std::io;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use nix::unistd::Uid;

use crate::Root;

/// How deep iceoryx2's tree is: `<root>/nodes/<node id>/<file>`.
const MAX_DEPTH: usize = 3;
/// Entries examined per call at most (a bound on the time one call takes).
pub const MAX_ENTRIES: usize = 4096;

/// What one [`secure`] call did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Secured {
    /// Entries examined.
    pub examined: usize,
    /// Entries whose group or mode were changed.
    pub changed: usize,
    /// Entries that could not be changed (the first error is in `first_error`).
    pub failed: usize,
    /// The first failure: path and error.
    pub first_error: Option<(PathBuf, String)>,
    /// [`MAX_ENTRIES`] reached before the walk ended.
    pub truncated: bool,
}

/// The group-only mode for an entry iceoryx2 left at `mode` (permission bits), or `None`
/// when it is not one of iceoryx2's final modes under `dev_permissions` (module docs).
pub fn group_mode(mode: u32, is_dir: bool) -> Option<u32> {
    match (mode & 0o7777, is_dir) {
        (0o777, true) => Some(0o2770),
        (0o666, false) => Some(0o660),
        (0o444, false) => Some(0o440),
        _ => None,
    }
}

/// Gives every entry this process owns under `root` the root's group and the group-only
/// mode of [`group_mode`] (module docs). Bounded by [`MAX_ENTRIES`]; entries that vanish
/// meanwhile (another process removing its files) are not failures.
pub fn secure(root: &Root) -> Secured {
    let me = Uid::effective().as_raw();
    let mut done = Secured::default();
    let mut pending: Vec<(PathBuf, usize)> = vec![(root.path().to_path_buf(), 0)];
    while let Some((dir, depth)) = pending.pop() {
        let entries = match fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
            Err(e) => {
                note_failure(&mut done, &dir, &e);
                continue;
            }
        };
        for entry in entries.flatten() {
            if done.examined == MAX_ENTRIES {
                done.truncated = true;
                return done;
            }
            done.examined += 1;
            let path = entry.path();
            let Ok(meta) = fs::symlink_metadata(&path) else {
                continue;
            };
            if meta.file_type().is_symlink() {
                continue;
            }
            if meta.is_dir() && depth + 1 < MAX_DEPTH {
                pending.push((path.clone(), depth + 1));
            }
            if meta.uid() != me {
                continue;
            }
            match fix(&path, &meta, root.gid()) {
                Ok(true) => done.changed += 1,
                Ok(false) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => note_failure(&mut done, &path, &e),
            }
        }
    }
    done
}

/// Group first (chown may clear set-group-ID bits), then mode.
fn fix(path: &Path, meta: &fs::Metadata, gid: u32) -> io::Result<bool> {
    let mut changed = false;
    if meta.gid() != gid {
        std::os::unix::fs::lchown(path, None, Some(gid))?;
        changed = true;
    }
    if let Some(mode) = group_mode(meta.permissions().mode(), meta.is_dir()) {
        fs::set_permissions(path, fs::Permissions::from_mode(mode))?;
        changed = true;
    }
    Ok(changed)
}

fn note_failure(done: &mut Secured, path: &Path, e: &io::Error) {
    done.failed += 1;
    if done.first_error.is_none() {
        done.first_error = Some((path.to_path_buf(), e.to_string()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::root::tests::{Scratch, mode, require_root};

    fn make(path: &Path, mode: u32) {
        fs::write(path, b"x").unwrap();
        fs::set_permissions(path, fs::Permissions::from_mode(mode)).unwrap();
    }

    fn make_dir(path: &Path, mode: u32) {
        fs::create_dir(path).unwrap();
        fs::set_permissions(path, fs::Permissions::from_mode(mode)).unwrap();
    }

    #[test]
    fn group_mode_maps_only_iceoryx2s_final_modes() {
        assert_eq!(group_mode(0o666, false), Some(0o660));
        assert_eq!(group_mode(0o444, false), Some(0o440));
        assert_eq!(group_mode(0o777, true), Some(0o2770));
        assert_eq!(
            group_mode(0o100666, false),
            Some(0o660),
            "file type bits ignored"
        );
        // Creation in progress (iceoryx2's markers) and anything else: untouched.
        for m in [0o200, 0o600, 0o400, 0o644, 0o660, 0o440] {
            assert_eq!(group_mode(m, false), None, "{m:o}");
        }
        for m in [0o755, 0o750, 0o2770, 0o700] {
            assert_eq!(group_mode(m, true), None, "{m:o}");
        }
        assert_eq!(
            group_mode(0o777, false),
            None,
            "a file is never made executable"
        );
    }

    #[test]
    fn secure_brings_this_users_entries_to_group_only_modes_and_touches_nothing_else() {
        let s = Scratch::new("secure");
        let root = Root::resolve(Some(&s.0)).unwrap();
        let p = |name: &str| s.0.join(name);
        make(&p("dynamic"), 0o666);
        make(&p("static"), 0o444);
        make(&p("creating"), 0o200);
        make(&p("being-written"), 0o600);
        make_dir(&p("nodes"), 0o777);
        make_dir(&p("nodes/1"), 0o777);
        make(&p("nodes/1/details"), 0o444);
        make_dir(&p("nodes/1/deeper"), 0o777);
        make(&p("nodes/1/deeper/beyond"), 0o666);
        let done = secure(&root);
        assert_eq!(mode(&p("dynamic")), 0o660);
        assert_eq!(mode(&p("static")), 0o440);
        assert_eq!(
            mode(&p("creating")),
            0o200,
            "creation in progress: untouched"
        );
        assert_eq!(mode(&p("being-written")), 0o600);
        assert_eq!(mode(&p("nodes")), 0o2770);
        assert_eq!(mode(&p("nodes/1")), 0o2770);
        assert_eq!(mode(&p("nodes/1/details")), 0o440);
        assert_eq!(mode(&p("nodes/1/deeper")), 0o2770);
        assert_eq!(
            mode(&p("nodes/1/deeper/beyond")),
            0o666,
            "below iceoryx2's depth: not walked"
        );
        assert_eq!((done.changed, done.failed), (6, 0), "{done:?}");
        assert!(!done.truncated);
        assert_eq!(secure(&root).changed, 0, "a second call has nothing to do");
    }

    #[test]
    fn secure_gives_this_users_entries_the_roots_group() {
        require_root();
        let s = Scratch::new("group");
        // A group the entries are not in: nogroup (65534).
        std::os::unix::fs::chown(&s.0, None, Some(65534)).unwrap();
        let root = Root::resolve(Some(&s.0)).unwrap();
        assert_eq!(root.gid(), 65534);
        make(&s.0.join("f"), 0o600);
        make_dir(&s.0.join("d"), 0o777);
        std::os::unix::fs::chown(s.0.join("f"), None, Some(0)).unwrap();
        std::os::unix::fs::chown(s.0.join("d"), None, Some(0)).unwrap();
        let done = secure(&root);
        for name in ["f", "d"] {
            let meta = fs::metadata(s.0.join(name)).unwrap();
            assert_eq!(meta.gid(), 65534, "{name}");
        }
        assert_eq!(mode(&s.0.join("f")), 0o600, "group changed, mode kept");
        assert_eq!(mode(&s.0.join("d")), 0o2770);
        assert_eq!(done.changed, 2);
    }
}
