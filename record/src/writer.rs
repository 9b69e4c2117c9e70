//! [`Recorder`]: telemetry frames in, MCAP files out.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use mcap::records::MessageHeader;
use mcap::{Compression, McapError, WriteOptions, Writer};
use sea_protocol::shm::control::DaemonInfo;
use sea_protocol::shm::telemetry::TelemetryFrame;

use crate::cdr::{MAX_MESSAGE_LEN, TELEMETRY_SCHEMA, TELEMETRY_SCHEMA_NAME, encode_telemetry};
use crate::info::{INFO_SCHEMA, INFO_SCHEMA_NAME, info_json};
use crate::log::{LOG_SCHEMA, LOG_SCHEMA_NAME, LOG_TOPIC, LogRecord, log_json};
use crate::spool::{FileLeft, Shared, Sink, Spool};

/// The topic of the per-cycle channel.
pub const TELEMETRY_TOPIC: &str = "/sea/telemetry";
/// The topic of the static-info channel.
pub const INFO_TOPIC: &str = "/sea/info";

/// When to start a new file. Either limit may be off; both off: one file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Rotation {
    /// Start a new file at the first chunk boundary once the file holds this many bytes.
    pub max_bytes: Option<u64>,
    /// Start a new file before the first frame published this many ns after the file's first
    /// frame.
    pub max_duration_ns: Option<u64>,
}

impl Rotation {
    /// Whether either limit is set (the files are then numbered, see [`numbered_path`]).
    pub const fn is_enabled(&self) -> bool {
        self.max_bytes.is_some() || self.max_duration_ns.is_some()
    }
}

/// How to record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecorderConfig {
    /// The output file; with [`Rotation`] the base of the numbered files.
    pub path: PathBuf,
    /// Finish the open chunk (and hand it to the OS) before it would hold messages this far
    /// apart, ns of publish time: a crash loses at most this much.
    pub flush_interval_ns: u64,
    /// Finish the open chunk once it holds this many frames (at least 1).
    pub flush_frames: u32,
    /// When to start a new file.
    pub rotation: Rotation,
    /// zstd level (0: zstd's default, 3).
    pub zstd_level: u32,
}

impl RecorderConfig {
    /// Defaults for `path`: a chunk at least every 100 ms or 1 000 frames, no rotation, zstd
    /// level 3.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            flush_interval_ns: 100_000_000,
            flush_frames: 1000,
            rotation: Rotation::default(),
            zstd_level: 0,
        }
    }
}

/// What went wrong while recording.
#[derive(Debug)]
pub enum RecordError {
    /// A file could not be created.
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Writing a file failed (a full disk: ENOSPC; EIO; a file size limit: EFBIG), on the
    /// first write that did: the recording stopped there and the file was cut back to its
    /// last complete chunk ([`FileLeft`] says how it ends).
    Stopped {
        /// The file.
        path: PathBuf,
        /// The write's error.
        source: std::io::Error,
        /// Telemetry frames in complete chunks on disk (all files of the recording): what a
        /// reader finds.
        frames: u64,
        /// Frames handed to the recorder that are not in the file: those of the chunk that
        /// could not be written (and the frame whose write found it so).
        lost: u64,
        /// What the file is now.
        left: FileLeft,
    },
    /// The MCAP writer refused a call (after the recording stopped, for example).
    Mcap {
        /// The file being written.
        path: PathBuf,
        /// Why.
        source: McapError,
    },
    /// The recorder thread panicked.
    ThreadPanicked,
}

impl core::fmt::Display for RecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Create { path, source } => {
                write!(f, "cannot create {}: {source}", path.display())
            }
            Self::Stopped {
                path,
                source,
                frames,
                lost,
                left,
            } => write!(
                f,
                "writing {} failed: {source}; the recording stopped with {frames} frames on \
                 disk ({lost} lost with the unfinished chunk); {left}",
                path.display()
            ),
            Self::Mcap { path, source } => write!(f, "writing {}: {source}", path.display()),
            Self::ThreadPanicked => write!(f, "the recorder thread panicked"),
        }
    }
}

impl std::error::Error for RecordError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Create { source, .. } | Self::Stopped { source, .. } => Some(source),
            Self::Mcap { source, .. } => Some(source),
            Self::ThreadPanicked => None,
        }
    }
}

/// The file of number `index` for a rotated recording: `out.mcap` → `out-0000.mcap`,
/// `out-0001.mcap`, … (the extension is kept; none gives `.mcap`).
pub fn numbered_path(base: &Path, index: u32) -> PathBuf {
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = base
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mcap".to_owned());
    base.with_file_name(format!("{stem}-{index:04}.{ext}"))
}

/// What a recording wrote.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct RecordingSummary {
    /// The files, in order.
    pub files: Vec<PathBuf>,
    /// Telemetry frames written: in chunks complete on disk (a frame is counted when its
    /// chunk is).
    pub frames: u64,
    /// Info messages written (one at the start of each file, plus one per change), counted
    /// as frames are.
    pub info_messages: u64,
    /// Log messages written ([`LOG_TOPIC`]), counted as frames are.
    pub log_messages: u64,
    /// Chunks finished.
    pub chunks: u64,
}

/// The channels whose messages are JSON text.
#[derive(Clone, Copy, Debug)]
enum JsonChannel {
    /// [`INFO_TOPIC`].
    Info,
    /// [`LOG_TOPIC`].
    Log,
}

/// Opens the sink of a new file (`File::create` but in tests).
pub(crate) type Opener = Box<dyn FnMut(&Path) -> std::io::Result<Box<dyn Sink>> + Send>;

/// One open MCAP file.
struct OpenFile {
    path: PathBuf,
    writer: Writer<Spool>,
    /// What its spool tells while the writer owns it.
    shared: Arc<Shared>,
    telemetry_channel: u16,
    info_channel: u16,
    log_channel: u16,
    /// Publish time of its first frame.
    first_frame_ns: Option<u64>,
}

/// Writes telemetry frames to MCAP: channel [`TELEMETRY_TOPIC`] (ros2msg
/// `sea_msgs/msg/Telemetry`, CDR) one message per frame, and [`INFO_TOPIC`] (JSON) with the
/// daemon's description at the start of every file and whenever it changes, and
/// [`LOG_TOPIC`] (`foxglove.Log`, JSON) with the daemon's log lines. Chunks are zstd
/// compressed and finished per [`RecorderConfig::flush_interval_ns`] /
/// [`RecorderConfig::flush_frames`]; each finished chunk is written to the OS at once in one
/// write, followed by a DataEnd record and a footer without summary section, so the file is a
/// valid MCAP file after every chunk and a killed recorder loses at most the open chunk. log
/// and publish time are the frame's `timestamp_ns` (CLOCK_MONOTONIC); the MCAP message
/// sequence is the frame sequence's low 32 bits.
///
/// A write that fails (a full disk: ENOSPC; EIO; EFBIG) stops the recording at once: the
/// call returns [`RecordError::Stopped`], the file is cut back to its last complete chunk
/// and closed there (still a valid MCAP file, see [`FileLeft`]), and every later call fails.
///
/// It does blocking file I/O and compression: call it from a non-RT thread (a telemetry
/// subscriber), never from the loop. Per frame it allocates nothing (the encode buffer is
/// preallocated); finishing a chunk or a file does.
///
/// Dropping it finishes the file (summary and footer), ignoring errors; [`Recorder::finish`]
/// reports them.
pub struct Recorder {
    config: RecorderConfig,
    open: Opener,
    file: Option<OpenFile>,
    next_index: u32,
    buf: Vec<u8>,
    info: DaemonInfo,
    info_text: String,
    log_text: String,
    summary: RecordingSummary,
    /// Whether a chunk holds messages not yet finished.
    chunk_open: bool,
    /// Frames in the open chunk.
    chunk_frames: u32,
    /// Info messages in the open chunk.
    chunk_infos: u64,
    /// Log messages in the open chunk.
    chunk_logs: u64,
    /// Publish time of the open chunk's first message.
    chunk_start_ns: u64,
}

impl Recorder {
    /// Creates the first file and writes the schemas, channels and `info` (as of publish time
    /// `now_ns`).
    pub fn create(
        config: RecorderConfig,
        info: &DaemonInfo,
        now_ns: u64,
    ) -> Result<Self, RecordError> {
        let open: Opener =
            Box::new(|path: &Path| File::create(path).map(|f| Box::new(f) as Box<dyn Sink>));
        Self::create_with(config, info, now_ns, open)
    }

    /// [`Recorder::create`] writing each file to the sink `open` gives.
    pub(crate) fn create_with(
        config: RecorderConfig,
        info: &DaemonInfo,
        now_ns: u64,
        open: Opener,
    ) -> Result<Self, RecordError> {
        let mut r = Self {
            config,
            open,
            file: None,
            next_index: 0,
            buf: Vec::with_capacity(MAX_MESSAGE_LEN),
            info: *info,
            info_text: String::with_capacity(4096),
            log_text: String::with_capacity(512),
            summary: RecordingSummary::default(),
            chunk_open: false,
            chunk_frames: 0,
            chunk_infos: 0,
            chunk_logs: 0,
            chunk_start_ns: 0,
        };
        info_json(info, &mut r.info_text);
        r.open_next(now_ns)?;
        Ok(r)
    }

    /// The error of a call after the recording stopped.
    fn stopped(&self) -> RecordError {
        RecordError::Mcap {
            path: self
                .summary
                .files
                .last()
                .cloned()
                .unwrap_or_else(|| self.config.path.clone()),
            source: McapError::AttemptedWriteAfterFailure,
        }
    }

    /// Stops the recording after the MCAP writer failed with `source`: cuts the file back to
    /// its last complete chunk and closes it there.
    fn fail(&mut self, source: McapError) -> RecordError {
        let lost = u64::from(self.chunk_frames);
        self.chunk_open = false;
        self.chunk_frames = 0;
        self.chunk_infos = 0;
        self.chunk_logs = 0;
        let Some(f) = self.file.take() else {
            return self.stopped();
        };
        let mut spool = f.writer.into_inner();
        let source = match (spool.take_error(), source) {
            (Some(e), _) | (None, McapError::Io(e)) => e,
            (None, other) => std::io::Error::other(other.to_string()),
        };
        RecordError::Stopped {
            path: f.path,
            source,
            frames: self.summary.frames,
            lost,
            left: spool.salvage(),
        }
    }

    fn open_next(&mut self, now_ns: u64) -> Result<(), RecordError> {
        let path = if self.config.rotation.is_enabled() {
            numbered_path(&self.config.path, self.next_index)
        } else {
            self.config.path.clone()
        };
        let sink = (self.open)(&path).map_err(|source| RecordError::Create {
            path: path.clone(),
            source,
        })?;
        let shared = Arc::new(Shared::default());
        let mcap = |source| RecordError::Mcap {
            path: path.clone(),
            source,
        };
        // Everything below goes to memory; the file is written by the flush at the end.
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(self.config.zstd_level)
            // Compress on this thread: no worker threads competing with the RT loop.
            .compression_threads(0)
            // Chunks end only where this recorder says (flush), never in between.
            .chunk_size(None)
            .library(concat!("sea-record/", env!("CARGO_PKG_VERSION")))
            .create(Spool::new(sink, Arc::clone(&shared)))
            .map_err(mcap)?;
        let telemetry_schema = writer
            .add_schema(
                TELEMETRY_SCHEMA_NAME,
                "ros2msg",
                TELEMETRY_SCHEMA.as_bytes(),
            )
            .map_err(mcap)?;
        let telemetry_channel = writer
            .add_channel(telemetry_schema, TELEMETRY_TOPIC, "cdr", &BTreeMap::new())
            .map_err(mcap)?;
        let info_schema = writer
            .add_schema(INFO_SCHEMA_NAME, "jsonschema", INFO_SCHEMA.as_bytes())
            .map_err(mcap)?;
        let info_channel = writer
            .add_channel(info_schema, INFO_TOPIC, "json", &BTreeMap::new())
            .map_err(mcap)?;
        let log_schema = writer
            .add_schema(LOG_SCHEMA_NAME, "jsonschema", LOG_SCHEMA.as_bytes())
            .map_err(mcap)?;
        let log_channel = writer
            .add_channel(log_schema, LOG_TOPIC, "json", &BTreeMap::new())
            .map_err(mcap)?;
        self.file = Some(OpenFile {
            path: path.clone(),
            writer,
            shared,
            telemetry_channel,
            info_channel,
            log_channel,
            first_frame_ns: None,
        });
        self.summary.files.push(path);
        self.next_index += 1;
        self.write_info(now_ns)?;
        // The schemas and the info are on disk before the first frame.
        self.flush()
    }

    fn write_info(&mut self, now_ns: u64) -> Result<(), RecordError> {
        self.write_json(JsonChannel::Info, now_ns)
    }

    /// Writes the text of JSON channel `which` (`info_text` or `log_text`) as its next
    /// message at `t` into the open chunk.
    fn write_json(&mut self, which: JsonChannel, t: u64) -> Result<(), RecordError> {
        let Some(f) = self.file.as_mut() else {
            return Err(self.stopped());
        };
        let (channel_id, sequence, text) = match which {
            JsonChannel::Info => (
                f.info_channel,
                self.summary.info_messages + self.chunk_infos,
                &self.info_text,
            ),
            JsonChannel::Log => (
                f.log_channel,
                self.summary.log_messages + self.chunk_logs,
                &self.log_text,
            ),
        };
        let header = MessageHeader {
            channel_id,
            sequence: sequence as u32,
            log_time: t,
            publish_time: t,
        };
        let res = f.writer.write_to_known_channel(&header, text.as_bytes());
        if let Err(e) = res {
            return Err(self.fail(e));
        }
        match which {
            JsonChannel::Info => self.chunk_infos += 1,
            JsonChannel::Log => self.chunk_logs += 1,
        }
        if !self.chunk_open {
            self.chunk_open = true;
            self.chunk_start_ns = t;
        }
        Ok(())
    }

    /// Records a new description if it differs from the last one (owners change, for
    /// example); `now_ns` is its publish time.
    pub fn set_info(&mut self, info: &DaemonInfo, now_ns: u64) -> Result<(), RecordError> {
        if *info == self.info {
            return Ok(());
        }
        self.info = *info;
        info_json(info, &mut self.info_text);
        self.write_info(now_ns)
    }

    /// Records one log line at its own time (`record.timestamp_ns`, CLOCK_MONOTONIC like the
    /// frames'). It goes into the open chunk: a file rotates only at a frame.
    pub fn write_log(&mut self, record: &LogRecord) -> Result<(), RecordError> {
        log_json(record, &mut self.log_text);
        self.write_json(JsonChannel::Log, record.timestamp_ns)
    }

    /// Records one frame (its configured actuators). May finish the open chunk, or the file
    /// and start the next one.
    pub fn write(&mut self, frame: &TelemetryFrame) -> Result<(), RecordError> {
        let t = frame.timestamp_ns;
        let ready = if self.rotation_due(t) {
            self.rotate(t)
        } else if self.chunk_open
            && t.saturating_sub(self.chunk_start_ns) >= self.config.flush_interval_ns
        {
            // The open chunk's first message is due: it goes to disk before this frame.
            self.flush()
        } else {
            Ok(())
        };
        if let Err(mut e) = ready {
            if let RecordError::Stopped { lost, .. } = &mut e {
                // This frame is not written either.
                *lost += 1;
            }
            return Err(e);
        }
        encode_telemetry(frame, &mut self.buf);
        let Some(f) = self.file.as_mut() else {
            return Err(self.stopped());
        };
        f.first_frame_ns.get_or_insert(t);
        let header = MessageHeader {
            channel_id: f.telemetry_channel,
            sequence: frame.sequence as u32,
            log_time: t,
            publish_time: t,
        };
        let res = f.writer.write_to_known_channel(&header, &self.buf);
        if let Err(e) = res {
            return Err(self.fail(e));
        }
        if !self.chunk_open {
            self.chunk_open = true;
            self.chunk_start_ns = t;
        }
        self.chunk_frames += 1;
        if self.chunk_frames >= self.config.flush_frames.max(1) {
            self.flush()?;
        }
        Ok(())
    }

    /// Finishes the open chunk if its first message is at least
    /// [`RecorderConfig::flush_interval_ns`] older than `now_ns` (CLOCK_MONOTONIC): call it
    /// when no frame came for a while (the daemon stopped), so the last frames reach the
    /// disk. Returns whether it flushed.
    pub fn flush_if_due(&mut self, now_ns: u64) -> Result<bool, RecordError> {
        if self.chunk_open
            && now_ns.saturating_sub(self.chunk_start_ns) >= self.config.flush_interval_ns
        {
            self.flush()?;
            return Ok(true);
        }
        Ok(false)
    }

    /// Finishes the open chunk (if any) and writes it to the OS, with the closing records
    /// after it.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        if let Err(e) = f.writer.flush() {
            return Err(self.fail(e));
        }
        if self.chunk_open {
            self.summary.chunks += 1;
        }
        self.summary.frames += u64::from(self.chunk_frames);
        self.summary.info_messages += self.chunk_infos;
        self.summary.log_messages += self.chunk_logs;
        self.chunk_open = false;
        self.chunk_frames = 0;
        self.chunk_infos = 0;
        self.chunk_logs = 0;
        Ok(())
    }

    fn rotation_due(&self, t: u64) -> bool {
        let Some(f) = self.file.as_ref() else {
            return false;
        };
        let r = self.config.rotation;
        let by_size = r
            .max_bytes
            .is_some_and(|m| f.shared.committed.load(Ordering::Relaxed) >= m);
        let by_time = match (r.max_duration_ns, f.first_frame_ns) {
            (Some(d), Some(first)) => t.saturating_sub(first) >= d,
            _ => false,
        };
        by_size || by_time
    }

    fn rotate(&mut self, now_ns: u64) -> Result<(), RecordError> {
        self.finish_file()?;
        self.open_next(now_ns)
    }

    fn finish_file(&mut self) -> Result<(), RecordError> {
        // The open chunk first, on its own: should the summary section not fit on the disk,
        // the chunk is in the file all the same.
        self.flush()?;
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        f.shared.closing.store(true, Ordering::Relaxed);
        if let Err(e) = f.writer.finish() {
            return Err(self.fail(e));
        }
        self.file = None;
        Ok(())
    }

    /// What has been written so far.
    pub fn summary(&self) -> &RecordingSummary {
        &self.summary
    }

    /// The file being written (none after the recording stopped).
    pub fn current_path(&self) -> Option<&Path> {
        self.file.as_ref().map(|f| f.path.as_path())
    }

    /// Finishes the last file (summary section, footer) and tells what was written. After
    /// the recording stopped on an error, an error ([`RecordError::Mcap`]) and nothing
    /// written.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        if self.file.is_none() {
            return Err(self.stopped());
        }
        self.finish_file()?;
        Ok(core::mem::take(&mut self.summary))
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Errors are finish()'s to report; a drop can only do its best.
        let _ = self.finish_file();
    }
}

#[cfg(test)]
mod tests;
