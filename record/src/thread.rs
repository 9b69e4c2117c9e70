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
}

/// Log lines the log queue holds: a queue of its own, so log lines never take a frame's
/// place (a burst of them while the disk stalls would otherwise fill the frames' queue).
const LOG_QUEUE: usize = 256;

/// Queues log lines for a [`RecorderThread`]'s `/sea/log` channel from any (non-RT) thread.
/// A sender does not keep the recorder alive: the recording ends when its owner finishes
/// or drops it, and later lines are refused.
#[derive(Clone)]
pub struct LogSender {
    logs: SyncSender<Box<LogRecord>>,
}

impl LogSender {
    /// Queues `record`; false if the queue is full or the recorder has ended (the line is
    /// then not recorded). Allocates: not for the RT thread.
    pub fn send(&self, record: LogRecord) -> bool {
        self.logs.try_send(Box::new(record)).is_ok()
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
    logs: SyncSender<Box<LogRecord>>,
    free: Receiver<Box<TelemetryFrame>>,
    /// A buffer a full queue gave back, used before the next free one (it is never freed
    /// here: the pushing thread may be the RT thread).
    spare: Option<Box<TelemetryFrame>>,
    dropped: u64,
    stopped: Arc<AtomicBool>,
    /// Raised by [`finish`](Self::finish) and drop: the thread writes what is queued and
    /// ends (log senders still held elsewhere do not keep it running).
    finishing: Arc<AtomicBool>,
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
        let (jobs_tx, jobs_rx) = sync_channel::<Job>(capacity);
        let (logs_tx, logs_rx) = sync_channel::<Box<LogRecord>>(LOG_QUEUE);
        let (free_tx, free_rx) = sync_channel::<Box<TelemetryFrame>>(capacity);
        for _ in 0..capacity {
            // The channel holds `capacity`: this never fails.
            let _ = free_tx.try_send(Box::new(TelemetryFrame::new(0)));
        }
        let stopped = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stopped);
        let finishing = Arc::new(AtomicBool::new(false));
        let done = Arc::clone(&finishing);
        let thread = std::thread::Builder::new()
            .name("sea-record".into())
            .spawn(move || {
                let queues = Queues {
                    jobs: jobs_rx,
                    logs: logs_rx,
                    free: free_tx,
                    finishing: done,
                };
                let result = run(recorder, &queues);
                if let Err(e) = &result {
                    flag.store(true, Ordering::Release);
                    report(e);
                    drain(&queues);
                }
                result
            })?;
        Ok(Self {
            jobs: Some(jobs_tx),
            logs: logs_tx,
            free: free_rx,
            spare: None,
            dropped: 0,
            stopped,
            finishing,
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
        let buffer = self.spare.take().or_else(|| self.free.try_recv().ok());
        let (Some(jobs), Some(mut buf)) = (self.jobs.as_ref(), buffer) else {
            self.dropped += 1;
            return false;
        };
        *buf = *frame;
        match jobs.try_send(Job::Frame(buf)) {
            Ok(()) => true,
            Err(TrySendError::Full(job) | TrySendError::Disconnected(job)) => {
                // The buffer is kept for the next frame: dropping it here would free memory
                // on the pushing (RT) thread and shrink the pool for good.
                if let Job::Frame(buf) = job {
                    self.spare = Some(buf);
                }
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
    pub fn log_sender(&self) -> LogSender {
        LogSender {
            logs: self.logs.clone(),
        }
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
        self.finishing.store(true, Ordering::Release);
        self.jobs = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) | None => Err(RecordError::ThreadPanicked),
        }
    }
}

impl Drop for RecorderThread {
    fn drop(&mut self) {
        self.finishing.store(true, Ordering::Release);
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The thread's ends of the queues.
struct Queues {
    jobs: Receiver<Job>,
    logs: Receiver<Box<LogRecord>>,
    free: SyncSender<Box<TelemetryFrame>>,
    finishing: Arc<AtomicBool>,
}

impl Queues {
    /// Whether the owner is finishing; read before a pass over the queues, so what the
    /// owner queued before it raised the flag is taken by that pass.
    fn finishing(&self) -> bool {
        self.finishing.load(Ordering::Acquire)
    }
}

fn run(mut recorder: Recorder, q: &Queues) -> Result<RecordingSummary, RecordError> {
    // Publish time of the last message and when it arrived: the clock for idle flushes.
    let mut last: Option<(u64, Instant)> = None;
    loop {
        let finishing = q.finishing();
        // Polling, not a blocking receive: a receiver blocked in the channel would make each
        // push wake it (a futex syscall on the pushing thread, which may be the daemon's RT
        // thread). A poll every POLL of the queue is 2 frames at 1 kHz, far below any
        // sensible capacity.
        let mut idle = true;
        while let Ok(record) = q.logs.try_recv() {
            recorder.write_log(&record)?;
            last = Some((record.timestamp_ns, Instant::now()));
            idle = false;
        }
        match q.jobs.try_recv() {
            Ok(Job::Frame(frame)) => {
                recorder.write(&frame)?;
                last = Some((frame.timestamp_ns, Instant::now()));
                let _ = q.free.try_send(frame);
                continue;
            }
            Ok(Job::Info(info, now_ns)) => {
                recorder.set_info(&info, now_ns)?;
                continue;
            }
            // The owner is gone: the last pass took what was left.
            Err(TryRecvError::Disconnected) if idle => return recorder.finish(),
            Err(TryRecvError::Disconnected | TryRecvError::Empty) => {}
        }
        if finishing && idle {
            return recorder.finish();
        }
        if let Some((t, at)) = last {
            let now = t.saturating_add(at.elapsed().as_nanos() as u64);
            recorder.flush_if_due(now)?;
        }
        if idle {
            std::thread::sleep(POLL);
        }
    }
}

/// After the recorder stopped: hands the queued buffers back, writing nothing, until the
/// owner finishes. The thread stays alive so that a push racing the stop never sees a closed
/// queue (and never frees a buffer on the pushing thread).
fn drain(q: &Queues) {
    loop {
        let finishing = q.finishing();
        while q.logs.try_recv().is_ok() {}
        match q.jobs.try_recv() {
            Ok(Job::Frame(frame)) => {
                let _ = q.free.try_send(frame);
            }
            Ok(Job::Info(..)) => {}
            Err(TryRecvError::Empty) if !finishing => std::thread::sleep(POLL),
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
        }
    }
}
