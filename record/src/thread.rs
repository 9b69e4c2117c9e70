//! [`RecorderThread`]: a [`Recorder`] on its own thread behind a bounded pool of frame
//! buffers, so the receiving side (a telemetry subscriber) never waits for compression or
//! disk: finishing a chunk takes milliseconds (see the bench), and a push only copies.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use sea_protocol::shm::control::DaemonInfo;
use sea_protocol::shm::telemetry::TelemetryFrame;

use crate::log::LogRecord;
use crate::writer::{RecordError, Recorder, RecordingSummary};

/// How often the recorder thread looks for queued frames.
const POLL: Duration = Duration::from_millis(2);

enum Job {
    Frame(Box<TelemetryFrame>),
    Info(Box<DaemonInfo>, u64),
    Log(Box<LogRecord>),
}

/// Log lines beyond the frame buffers the queue holds (a log line never takes a frame's
/// place, nor a frame a log line's).
const LOG_QUEUE: usize = 256;

/// Queues log lines for a [`RecorderThread`]'s `/sea/log` channel from any (non-RT) thread.
#[derive(Clone)]
pub struct LogSender {
    jobs: SyncSender<Job>,
}

impl LogSender {
    /// Queues `record`; false if the queue is full or the recorder has ended (the line is
    /// then not recorded). Allocates: not for the RT thread.
    pub fn send(&self, record: LogRecord) -> bool {
        self.jobs.try_send(Job::Log(Box::new(record))).is_ok()
    }
}

/// A [`Recorder`] running on a thread of its own. [`push`](Self::push) copies the frame into
/// one of `capacity` preallocated buffers and never blocks, allocates or makes a syscall (the
/// thread polls the queue every 2 ms instead of sleeping in it), so the daemon's RT thread
/// can push; with every buffer in flight the frame is dropped and counted
/// ([`dropped`](Self::dropped)). While no frame comes the thread still finishes the open
/// chunk once due.
///
/// When the recorder fails (a full disk: see [`RecordError::Stopped`]) the thread stops
/// writing at once, raises [`stopped`](Self::stopped) and calls the report of
/// [`spawn_with_report`](Self::spawn_with_report) with the error; from then on `push` only
/// reads that flag and returns false. The thread keeps returning the buffers still queued
/// until [`finish`](Self::finish), which returns the error.
pub struct RecorderThread {
    jobs: Option<SyncSender<Job>>,
    free: Receiver<Box<TelemetryFrame>>,
    dropped: u64,
    stopped: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RecordingSummary, RecordError>>>,
}

impl RecorderThread {
    /// Starts the thread (named `sea-record`) with `capacity` frame buffers (at least 1;
    /// each 8 296 bytes). At 1 kHz, 256 buffers ride out a 256 ms stall.
    pub fn spawn(recorder: Recorder, capacity: usize) -> std::io::Result<Self> {
        Self::spawn_with_report(recorder, capacity, |_| {})
    }

    /// [`spawn`](Self::spawn), with `report` called on the recorder thread, once, as soon as
    /// the recording stopped on an error.
    pub fn spawn_with_report(
        recorder: Recorder,
        capacity: usize,
        report: impl FnOnce(&RecordError) + Send + 'static,
    ) -> std::io::Result<Self> {
        let capacity = capacity.max(1);
        let (jobs_tx, jobs_rx) = sync_channel::<Job>(capacity + LOG_QUEUE);
        let (free_tx, free_rx) = sync_channel::<Box<TelemetryFrame>>(capacity);
        for _ in 0..capacity {
            // The channel holds `capacity`: this never fails.
            let _ = free_tx.try_send(Box::new(TelemetryFrame::new(0)));
        }
        let stopped = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stopped);
        let thread = std::thread::Builder::new()
            .name("sea-record".into())
            .spawn(move || {
                let result = run(recorder, &jobs_rx, &free_tx);
                if let Err(e) = &result {
                    flag.store(true, Ordering::Release);
                    report(e);
                    drain(&jobs_rx, &free_tx);
                }
                result
            })?;
        Ok(Self {
            jobs: Some(jobs_tx),
            free: free_rx,
            dropped: 0,
            stopped,
            thread: Some(thread),
        })
    }

    /// Queues a copy of `frame`; false if the recording stopped on an error
    /// ([`stopped`](Self::stopped); not counted) or no buffer is free (counted in
    /// [`dropped`](Self::dropped)).
    pub fn push(&mut self, frame: &TelemetryFrame) -> bool {
        if self.stopped() {
            return false;
        }
        let (Some(jobs), Ok(mut buf)) = (self.jobs.as_ref(), self.free.try_recv()) else {
            self.dropped += 1;
            return false;
        };
        *buf = *frame;
        match jobs.try_send(Job::Frame(buf)) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped += 1;
                false
            }
        }
    }

    /// Queues a new description (written if it changed); false if the queue is full or the
    /// thread stopped. Allocates (a low-rate call).
    pub fn set_info(&mut self, info: &DaemonInfo, now_ns: u64) -> bool {
        self.jobs
            .as_ref()
            .is_some_and(|j| j.try_send(Job::Info(Box::new(*info), now_ns)).is_ok())
    }

    /// A sender of log lines into this recording (see [`LogSender`]).
    pub fn log_sender(&self) -> Option<LogSender> {
        self.jobs
            .as_ref()
            .map(|jobs| LogSender { jobs: jobs.clone() })
    }

    /// Frames dropped by [`push`](Self::push) so far for want of a free buffer.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether the recording stopped on an error ([`finish`](Self::finish) returns it). One
    /// atomic load: the RT thread may call it.
    pub fn stopped(&self) -> bool {
        self.stopped.load(Ordering::Acquire)
    }

    /// Writes what is queued, finishes the file and joins the thread.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        self.jobs = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) | None => Err(RecordError::ThreadPanicked),
        }
    }
}

impl Drop for RecorderThread {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    mut recorder: Recorder,
    jobs: &Receiver<Job>,
    free: &SyncSender<Box<TelemetryFrame>>,
) -> Result<RecordingSummary, RecordError> {
    // Publish time of the last frame and when it arrived: the clock for idle flushes.
    let mut last: Option<(u64, Instant)> = None;
    loop {
        // Polling, not a blocking receive: a receiver blocked in the channel would make each
        // push wake it (a futex syscall on the pushing thread, which may be the daemon's RT
        // thread). A poll every POLL of the queue is 2 frames at 1 kHz, far below any
        // sensible capacity.
        match jobs.try_recv() {
            Ok(Job::Frame(frame)) => {
                recorder.write(&frame)?;
                last = Some((frame.timestamp_ns, Instant::now()));
                let _ = free.try_send(frame);
            }
            Ok(Job::Info(info, now_ns)) => recorder.set_info(&info, now_ns)?,
            Ok(Job::Log(record)) => recorder.write_log(&record)?,
            Err(TryRecvError::Empty) => {
                if let Some((t, at)) = last {
                    let now = t.saturating_add(at.elapsed().as_nanos() as u64);
                    recorder.flush_if_due(now)?;
                }
                std::thread::sleep(POLL);
            }
            Err(TryRecvError::Disconnected) => return recorder.finish(),
        }
    }
}

/// After the recorder stopped: hands the queued buffers back, writing nothing, until the
/// owner finishes. The thread stays alive so that a push racing the stop never sees a closed
/// queue (and never frees a buffer on the pushing thread).
fn drain(jobs: &Receiver<Job>, free: &SyncSender<Box<TelemetryFrame>>) {
    loop {
        match jobs.try_recv() {
            Ok(Job::Frame(frame)) => {
                let _ = free.try_send(frame);
            }
            Ok(Job::Info(..) | Job::Log(..)) => {}
            Err(TryRecvError::Empty) => std::thread::sleep(POLL),
            Err(TryRecvError::Disconnected) => return,
        }
    }
}
