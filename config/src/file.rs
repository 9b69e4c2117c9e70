//! Reading the robot file from disk, bounded: only a regular file, at most
//! [`MAX_FILE_BYTES`], opened so that nothing can make the read wait.
//!
//! Whatever path a user (or a unit file, or an attacker who can write the config) gives,
//! the read ends promptly with the text or with one error naming the file and what would be
//! right: a FIFO without a writer does not block (`open` with `O_NONBLOCK`; the open file is
//! checked with `fstat`), a device is not read at all (`/dev/zero` would never end,
//! `/dev/watchdog` would arm on `open`: the path is checked with `stat` before it is
//! opened), and a regular file that grows while it is read is cut at the limit.

use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

use crate::error::ConfigError;

/// The largest robot file read, in bytes: 1 MiB.
///
/// The most verbose example describes its actuator, every key commented, in 2.4 KiB
/// (`examples/hydro-elastic-prototype.toml` from `[[actuator]]` on); the most actuators one
/// daemon serves ([`crate::MAX_ACTUATORS`], 64) written like that, each with a 16-point
/// spring curve (the force loop's most, `sea_control::MAX_CURVE_POINTS`, about 0.4 KiB),
/// come to about 180 KiB. 1 MiB leaves more than five times that for longer comments, and
/// bounds what the TOML parser and the validator are given: the costliest 1 MiB files (an
/// error every 4 bytes) are judged in about 2 s by a debug build on a loaded machine
/// (`tests/bounded_reads.rs` prints the times).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// What would be right, for the messages.
const EXPECTED: &str = "give the path of a robot description: a regular TOML file of at most 1 MiB";

/// Reads the robot file at `path`, named `file` in errors.
pub(crate) fn read(path: &Path, file: &str) -> Result<String, ConfigError> {
    let error = |message: String| ConfigError::new(file, None, "", message);
    let cannot_read = |e: std::io::Error| error(format!("cannot read it: {e}"));
    // The path first (following symlinks), so that a device is never opened.
    check_kind(&std::fs::metadata(path).map_err(cannot_read)?).map_err(error)?;
    let mut opened = match open_checked(path) {
        Ok(f) => f,
        Err(Refused::Io(e)) => return Err(cannot_read(e)),
        Err(Refused::Kind(message)) => return Err(error(message)),
    };
    let mut bytes = Vec::new();
    (&mut opened)
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot_read)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(error(format!(
            "grew past 1 MiB ({MAX_FILE_BYTES} bytes) while being read; {EXPECTED}"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = valid.iter().filter(|&&b| b == b'\n').count() + 1;
        let column = valid
            .rsplit(|&b| b == b'\n')
            .next()
            .map_or(0, |tail| String::from_utf8_lossy(tail).chars().count())
            + 1;
        ConfigError::new(
            file,
            Some(crate::Location {
                line: u32::try_from(line).unwrap_or(u32::MAX),
                column: u32::try_from(column).unwrap_or(u32::MAX),
            }),
            "",
            "not UTF-8 text (a TOML file is UTF-8): the byte here is not; save the file as UTF-8",
        )
    })
}

/// Why [`open_checked`] gave no file.
#[derive(Debug)]
enum Refused {
    Io(std::io::Error),
    /// Not a regular file of at most [`MAX_FILE_BYTES`]: what it is.
    Kind(String),
}

/// Opens `path` without waiting (`O_NONBLOCK`: a FIFO without a writer opens at once;
/// `O_NOCTTY`: a terminal does not become ours) and checks what was opened (`fstat`).
fn open_checked(path: &Path) -> Result<std::fs::File, Refused> {
    let opened = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(Refused::Io)?;
    check_kind(&opened.metadata().map_err(Refused::Io)?).map_err(Refused::Kind)?;
    Ok(opened)
}

/// Refuses a text of more than [`MAX_FILE_BYTES`] (`len` bytes) before it is parsed.
pub(crate) fn check_len(len: usize, file: &str) -> Result<(), ConfigError> {
    too_long(len as u64).map_or(Ok(()), |message| {
        Err(ConfigError::new(file, None, "", message))
    })
}

fn too_long(len: u64) -> Option<String> {
    (len > MAX_FILE_BYTES).then(|| {
        format!(
            "is {len} bytes, more than the 1 MiB ({MAX_FILE_BYTES} bytes) a robot file may \
             have; {EXPECTED}"
        )
    })
}

/// Refuses what is not a regular file of at most [`MAX_FILE_BYTES`].
fn check_kind(meta: &std::fs::Metadata) -> Result<(), String> {
    let kind = meta.file_type();
    let what = if kind.is_file() {
        return too_long(meta.len()).map_or(Ok(()), Err);
    } else if kind.is_dir() {
        "a directory"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    };
    Err(format!("is {what}, not a regular file; {EXPECTED}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opening_a_fifo_does_not_wait_for_a_writer_and_fstat_refuses_it() {
        // The path of a FIFO that replaced the file after the first check: the open must
        // return at once (a blocking open waits for a writer forever) and be refused.
        let dir = std::env::temp_dir().join(format!("sea-config-open-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("robot.toml");
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let (tx, rx) = std::sync::mpsc::channel();
        let path = fifo.clone();
        std::thread::spawn(move || {
            let _ = tx.send(open_checked(&path).map(drop));
        });
        let got = rx.recv_timeout(std::time::Duration::from_secs(20));
        let _ = std::fs::remove_dir_all(&dir);
        match got {
            Ok(Err(Refused::Kind(m))) => assert!(m.starts_with("is a FIFO (named pipe)"), "{m}"),
            Ok(other) => panic!("expected a refusal, got {other:?}"),
            Err(_) => panic!("open blocked on a FIFO without a writer"),
        }
    }

    #[test]
    fn regular_files_open() {
        let this = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
        assert!(open_checked(Path::new(this)).is_ok());
    }
}
