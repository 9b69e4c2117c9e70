//! `sead --record FILE.mcap`: the daemon's own MCAP recorder of every cycle's telemetry.
//!
//! An iceoryx2 subscriber (like `sea record`) can miss frames when it is descheduled, since
//! the telemetry service buffers only a few; this recorder is fed by the RT thread itself,
//! so a recording has every cycle. The RT side only copies the frame into one of a fixed
//! pool of preallocated buffers ([`sea_record::RecorderThread::push`]: no allocation, no
//! lock, no syscall); compression and disk writes happen on the recorder's own thread. When
//! every buffer is in flight (the disk stalled for longer than the pool covers) frames are
//! dropped and counted, never waited for.
//!
//! A write that fails (a full disk, EIO, a file size limit) stops the recording at once: the
//! recorder thread logs one line naming the file, the error and the frames on disk, and the
//! file is left a valid MCAP file up to its last complete chunk (see `sea_record::FileLeft`);
//! from then on the RT side's push is one atomic load. The loop never waits for the recorder
//! and goes on as before.

use std::path::Path;

use sea_protocol::shm::control::DaemonInfo;
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_record::{Recorder, RecorderConfig, RecorderThread};

use crate::ports::TelemetrySink;

/// Frame buffers of the recorder: 512 ms of telemetry at 1 kHz (each buffer 8 296 bytes,
/// 4.2 MB in all, allocated at start-up).
pub const RECORD_BUFFERS: usize = 512;

/// A telemetry sink that records each frame (see the module docs).
pub struct RecordingSink {
    thread: Option<RecorderThread>,
}

impl RecordingSink {
    /// Creates `path` (zstd chunks finished every 100 ms, so a crash loses at most that)
    /// with `info` as its first `/sea/info` message, and starts the recorder thread.
    /// A failed write is logged at once, from the recorder thread.
    pub fn start(path: &Path, info: &DaemonInfo, now_ns: u64) -> Result<Self, String> {
        ignore_file_size_signal()
            .map_err(|e| format!("cannot ignore SIGXFSZ for the recording: {e}"))?;
        let recorder = Recorder::create(RecorderConfig::new(path), info, now_ns)
            .map_err(|e| format!("cannot record to {}: {e}", path.display()))?;
        let thread = RecorderThread::spawn_with_report(recorder, RECORD_BUFFERS, |e| {
            tracing::error!("recording: {e}; the control loop goes on");
        })
        .map_err(|e| format!("cannot start the recorder thread: {e}"))?;
        Ok(Self {
            thread: Some(thread),
        })
    }

    /// A sender of log lines into the recording's `/sea/log` channel (None when off).
    pub fn log_sender(&self) -> Option<sea_record::LogSender> {
        self.thread.as_ref().map(RecorderThread::log_sender)
    }

    /// A sink that records nothing (no `--record`).
    pub fn off() -> Self {
        Self { thread: None }
    }

    /// Finishes the file; returns a line saying what was written (None when off).
    pub fn finish(&mut self) -> Option<String> {
        let thread = self.thread.take()?;
        let dropped = thread.dropped();
        Some(match thread.finish() {
            Ok(s) => format!(
                "recorded {} frames in {} chunks to {} ({dropped} dropped)",
                s.frames,
                s.chunks,
                s.files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Err(e) => format!("recording failed: {e} ({dropped} frames dropped)"),
        })
    }
}

/// Makes a write past the file size limit (RLIMIT_FSIZE, `ulimit -f`) fail with EFBIG, which
/// stops the recording, instead of killing the daemon with SIGXFSZ (its default action).
fn ignore_file_size_signal() -> nix::Result<()> {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: SIG_IGN installs no handler code; the disposition is process-wide and sead sets
    // no other for SIGXFSZ.
    unsafe { signal(Signal::SIGXFSZ, SigHandler::SigIgn) }.map(|_| ())
}

impl TelemetrySink for RecordingSink {
    fn publish(&mut self, frame: &TelemetryFrame) {
        if let Some(t) = &mut self.thread {
            t.push(frame);
        }
    }

    fn notify_cycle(&mut self) {}
}
