//! [`Spool`]: the MCAP writer's output stream, held in memory until the recorder commits it,
//! then written to the file in one positional write followed by a [`TRAILER`].
//!
//! The file is therefore a complete MCAP file after every commit (a chunk and its message
//! indexes, or the header, schemas and channels): the data so far, then a DataEnd record, a
//! Footer without a summary section and the closing magic. The next commit writes over the
//! trailer, from the end of the last complete chunk. When a write fails (ENOSPC, EIO, EFBIG)
//! [`Spool::salvage`] writes the trailer again at the end of the last complete chunk, over
//! bytes the file already holds (no new space needed on a full disk, except on
//! copy-on-write file systems), and cuts the file there: what is left is a valid MCAP file
//! holding every complete chunk. Readers scan a file without summary section linearly (the
//! Python `mcap` reader, `mcap`'s Rust `MessageStream`, Foxglove).

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use mcap::records::op;

/// Where a recording's bytes go: positional writes and truncation (a file, or a test's
/// simulated disk).
pub(crate) trait Sink: Send {
    /// Writes a prefix of `buf` at `offset`; returns its length (as pwrite(2): may be short).
    fn write_at(&mut self, buf: &[u8], offset: u64) -> io::Result<usize>;
    /// Sets the length (as ftruncate(2)).
    fn set_len(&mut self, len: u64) -> io::Result<()>;
}

impl Sink for File {
    fn write_at(&mut self, buf: &[u8], offset: u64) -> io::Result<usize> {
        std::os::unix::fs::FileExt::write_at(self, buf, offset)
    }

    fn set_len(&mut self, len: u64) -> io::Result<()> {
        File::set_len(self, len)
    }
}

/// Length of [`TRAILER`].
pub(crate) const TRAILER_LEN: usize = 13 + 29 + 8;

/// What follows the data of a file being recorded: a DataEnd record (data section CRC 0:
/// not computed), a Footer with no summary section (summary start 0, offset start 0, CRC
/// 0), and the magic.
pub(crate) const TRAILER: [u8; TRAILER_LEN] = trailer();

const fn trailer() -> [u8; TRAILER_LEN] {
    let mut t = [0u8; TRAILER_LEN];
    // DataEnd: opcode, record length 4 (u64 LE), data_section_crc 0 (u32).
    t[0] = op::DATA_END;
    t[1] = 4;
    // Footer: opcode, record length 20, summary_start 0, summary_offset_start 0, CRC 0.
    t[13] = op::FOOTER;
    t[14] = 20;
    let mut i = 0;
    while i < mcap::MAGIC.len() {
        t[13 + 29 + i] = mcap::MAGIC[i];
        i += 1;
    }
    t
}

/// What [`Spool::salvage`] left in the file.
#[derive(Debug)]
pub enum FileLeft {
    /// Every complete chunk, then the trailer: a valid MCAP file without summary section.
    Closed,
    /// Every complete chunk and nothing after it, no footer: the trailer could not be
    /// written. Readers that tolerate a missing footer (recovery mode, `mcap recover`) read
    /// every chunk.
    Truncated,
    /// Nothing: the failure came before the header was written (the file is empty).
    Empty,
    /// The file could not be cut back to its last complete chunk (this error): it may end in
    /// part of a chunk, which a reader in recovery mode stops at.
    Damaged(io::Error),
}

impl core::fmt::Display for FileLeft {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Closed => write!(
                f,
                "the file is a valid MCAP file up to the last complete chunk (no summary \
                 section: readers scan it)"
            ),
            Self::Truncated => write!(
                f,
                "the file ends with the last complete chunk but has no footer (read it in \
                 recovery mode, e.g. `mcap recover`)"
            ),
            Self::Empty => write!(f, "nothing readable was written (the file is empty)"),
            Self::Damaged(e) => write!(
                f,
                "the file could not be cut back to its last complete chunk ({e}): a reader \
                 in recovery mode reads the complete chunks"
            ),
        }
    }
}

/// The state a [`Spool`] shares with its recorder, which cannot reach the spool while the
/// MCAP writer owns it.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    /// Set before the MCAP writer writes the summary section and footer: the next commit is
    /// the file's last and gets no trailer.
    pub closing: AtomicBool,
    /// Bytes committed (the file's size without the trailer).
    pub committed: AtomicU64,
}

/// The MCAP writer's stream (see the module docs). Writes and seeks happen in memory; a flush
/// commits what was written since the last commit.
pub(crate) struct Spool {
    sink: Box<dyn Sink>,
    shared: Arc<Shared>,
    /// File offset of `pending[0]`: the end of the last commit.
    committed: u64,
    /// Bytes written since the last commit (a chunk and its indexes; capacity kept).
    pending: Vec<u8>,
    /// The stream position.
    pos: u64,
    /// Whether the trailer is in the file at `committed`.
    trailer_written: bool,
    /// The error of the first failed commit; every later one fails the same way.
    error: Option<io::Error>,
}

/// A copy of `e` (same errno, so the same text).
fn copy(e: &io::Error) -> io::Error {
    e.raw_os_error().map_or_else(
        || io::Error::new(e.kind(), e.to_string()),
        io::Error::from_raw_os_error,
    )
}

/// Writes all of `buf` at `offset`: loops on short writes, reports the first error.
fn write_all_at(sink: &mut dyn Sink, mut buf: &[u8], mut offset: u64) -> io::Result<()> {
    while !buf.is_empty() {
        match sink.write_at(buf, offset) {
            Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
            Ok(n) => {
                buf = &buf[n..];
                offset += n as u64;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

impl Spool {
    /// A spool writing to `sink` (empty) from offset 0.
    pub fn new(sink: Box<dyn Sink>, shared: Arc<Shared>) -> Self {
        Self {
            sink,
            shared,
            committed: 0,
            pending: Vec::new(),
            pos: 0,
            trailer_written: false,
            error: None,
        }
    }

    /// Writes what is pending at the end of the last commit, with the trailer after it
    /// unless the file is being closed.
    fn commit(&mut self) -> io::Result<()> {
        if let Some(e) = &self.error {
            return Err(copy(e));
        }
        let closing = self.shared.closing.load(Ordering::Relaxed);
        if self.pending.is_empty() && self.trailer_written && !closing {
            return Ok(());
        }
        let data = self.pending.len();
        if !closing {
            self.pending.extend_from_slice(&TRAILER);
        }
        let mut res = write_all_at(&mut *self.sink, &self.pending, self.committed);
        if closing && res.is_ok() {
            // The footer ends the file: nothing of an earlier trailer may follow it.
            res = self.sink.set_len(self.committed + data as u64);
        }
        match res {
            Ok(()) => {
                self.committed += data as u64;
                self.shared
                    .committed
                    .store(self.committed, Ordering::Relaxed);
                self.pending.clear();
                self.trailer_written = !closing;
                Ok(())
            }
            Err(e) => {
                self.pending.truncate(data);
                let c = copy(&e);
                self.error = Some(e);
                Err(c)
            }
        }
    }

    /// The error that stopped this spool, if one did.
    pub fn take_error(&mut self) -> Option<io::Error> {
        self.error.take()
    }

    /// After a failed commit: puts the trailer back at the end of the last complete chunk and
    /// cuts the file there (see the module docs); says what the file is now.
    pub fn salvage(mut self) -> FileLeft {
        let end = self.committed;
        if end == 0 {
            return match self.sink.set_len(0) {
                Ok(()) => FileLeft::Empty,
                Err(e) => FileLeft::Damaged(e),
            };
        }
        // Over the bytes the failed write left there (allocated already), then the cut: no
        // space is freed before the trailer is in place.
        let closed = write_all_at(&mut *self.sink, &TRAILER, end)
            .and_then(|()| self.sink.set_len(end + TRAILER_LEN as u64));
        match closed {
            Ok(()) => FileLeft::Closed,
            Err(_) => match self.sink.set_len(end) {
                Ok(()) => FileLeft::Truncated,
                Err(e) => FileLeft::Damaged(e),
            },
        }
    }
}

impl Write for Spool {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let Some(at) = self.pos.checked_sub(self.committed) else {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "sea-record: write before the committed part of the file",
            ));
        };
        let at = at as usize;
        if at > self.pending.len() {
            self.pending.resize(at, 0);
        }
        let overlap = (self.pending.len() - at).min(buf.len());
        self.pending[at..at + overlap].copy_from_slice(&buf[..overlap]);
        self.pending.extend_from_slice(&buf[overlap..]);
        self.pos += buf.len() as u64;
        Ok(buf.len())
    }

    /// Commits (the MCAP writer flushes its stream after every finished chunk and after the
    /// footer).
    fn flush(&mut self) -> io::Result<()> {
        self.commit()
    }
}

impl Seek for Spool {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let end = self.committed + self.pending.len() as u64;
        let to = match pos {
            SeekFrom::Start(n) => Some(n),
            SeekFrom::End(d) => end.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        self.pos = to.ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, "seek before the file's start")
        })?;
        Ok(self.pos)
    }
}
