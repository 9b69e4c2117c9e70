//! An independent observer of the wire: a raw CAN socket per interface, opened apart from
//! every process under test, that receives every frame (data and error frames, as `candump
//! -e` would) with the kernel's receive timestamp (`SO_TIMESTAMPNS`), counts what its own
//! queue dropped (`SO_RXQ_OVFL`), and notes an interface going down (`ENETDOWN`) and
//! coming back instead of failing. What it saw is fed to a [`Watch`] (shared with the test,
//! so the test can wait on the wire), frame by frame, on the observer's thread.
//!
//! Times are seconds of CLOCK_REALTIME since the observer started ([`Observer::now`] on the
//! same clock for the events a test causes): guest wall time.

use std::io::IoSliceMut;
use std::os::fd::{AsFd, AsRawFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use nix::errno::Errno;
use nix::sys::socket::{ControlMessageOwned, MsgFlags, recvmsg, setsockopt, sockopt};
use socketcan::{CanFdSocket, Socket, SocketOptions};

/// `CAN_EFF_FLAG`: the identifier is 29-bit.
pub const EFF_FLAG: u32 = 0x8000_0000;
/// `CAN_RTR_FLAG`: a remote frame.
pub const RTR_FLAG: u32 = 0x4000_0000;
/// `CAN_ERR_FLAG`: an error frame (the rest of the identifier is the error class).
pub const ERR_FLAG: u32 = 0x2000_0000;
/// `CAN_ERR_BUSOFF`: the error class of a bus-off report.
pub const ERR_BUSOFF: u32 = 0x0000_0040;
/// `CAN_ERR_RESTARTED`: the error class of a controller restart report.
pub const ERR_RESTARTED: u32 = 0x0000_0100;

/// What the observer saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeenKind {
    /// A classic data frame.
    Classic,
    /// A CAN FD data frame.
    Fd,
    /// An error frame (`id` holds its class bits).
    Error,
    /// The interface went down (the socket reported `ENETDOWN`); no frame.
    Down,
}

/// One thing seen on one interface.
#[derive(Clone, Copy, Debug)]
pub struct Seen {
    /// Kernel receive time, s since the observer started (CLOCK_REALTIME; for
    /// [`SeenKind::Down`] the time the socket reported it).
    pub t: f64,
    /// Index of the interface in the list given to [`Observer::start`].
    pub bus: usize,
    /// What it is.
    pub kind: SeenKind,
    /// The identifier without the EFF/RTR/ERR flags (for an error frame: its class bits).
    pub id: u32,
    /// Payload length.
    pub len: u8,
    /// Payload (the first `len` bytes).
    pub data: [u8; 64],
}

impl Seen {
    /// The payload.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// Whether it is a data frame (classic or FD).
    pub fn is_data(&self) -> bool {
        matches!(self.kind, SeenKind::Classic | SeenKind::Fd)
    }

    /// The frame as sea-protocol's [`Frame`](sea_protocol::frame::Frame), for its strict
    /// decoder; `None` for error frames, downs, and what sea-protocol cannot represent.
    pub fn frame(&self) -> Option<sea_protocol::frame::Frame> {
        use sea_protocol::frame::{CanId, Frame};
        let id = if self.id <= 0x7FF {
            CanId::standard(self.id as u16).ok()?
        } else {
            CanId::extended(self.id).ok()?
        };
        match self.kind {
            SeenKind::Classic => Frame::classic(id, self.payload()).ok(),
            SeenKind::Fd => Frame::fd(id, self.payload(), true).ok(),
            SeenKind::Error | SeenKind::Down => None,
        }
    }
}

/// What the observer feeds frames to (on its thread, under a lock the test shares).
pub trait Watch: Send + 'static {
    /// One thing seen.
    fn seen(&mut self, s: &Seen);
}

/// A [`Watch`] that keeps everything, in arrival order per interface (interleaved across
/// interfaces in the order the threads took the lock; sort by `t` to merge), and the times
/// of the SYNCs (0x080) per interface, for waiting on a lockstep emulator's time (SYNCs × T).
#[derive(Default)]
pub struct Recorder {
    /// Everything seen.
    pub seen: Vec<Seen>,
    /// SYNC times per interface index.
    pub syncs: Vec<Vec<f64>>,
}

impl Recorder {
    /// The time of SYNC number `k` (0-based) on interface `bus`, once seen.
    pub fn sync(&self, bus: usize, k: usize) -> Option<f64> {
        self.syncs.get(bus).and_then(|v| v.get(k)).copied()
    }

    /// Drops the frames seen before `t` (bounds the memory of a long run); SYNC times and
    /// counts are kept.
    pub fn forget_before(&mut self, t: f64) {
        self.seen.retain(|s| s.t >= t);
    }

    /// The number of SYNCs seen on interface `bus` before `t` (the index of the first at or
    /// after it).
    pub fn sync_index_at(&self, bus: usize, t: f64) -> usize {
        self.syncs
            .get(bus)
            .map_or(0, |v| v.partition_point(|&s| s < t))
    }

    /// SYNCs seen on interface `bus` so far.
    pub fn sync_count(&self, bus: usize) -> usize {
        self.syncs.get(bus).map_or(0, Vec::len)
    }
}

impl Watch for Recorder {
    fn seen(&mut self, s: &Seen) {
        self.seen.push(*s);
        if s.is_data() && s.id == 0x080 {
            if self.syncs.len() <= s.bus {
                self.syncs.resize_with(s.bus + 1, Vec::new);
            }
            self.syncs[s.bus].push(s.t);
        }
    }
}

/// What the observer itself lost or suffered, per interface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ObserverHealth {
    /// Frames the kernel dropped on the observer's full receive queue (must be 0 for any
    /// count taken from the wire to be exact).
    pub dropped: u64,
    /// Times the interface was reported down.
    pub downs: u64,
}

/// A running observer.
pub struct Observer<W: Watch> {
    epoch: SystemTime,
    stop: Arc<AtomicBool>,
    watch: Arc<Mutex<W>>,
    threads: Vec<JoinHandle<ObserverHealth>>,
}

impl<W: Watch> Drop for Observer<W> {
    /// An observer dropped without [`Observer::finish`] (a failed scenario) stops its
    /// threads too.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        for t in std::mem::take(&mut self.threads) {
            let _ = t.join();
        }
    }
}

/// Seconds since `epoch` on CLOCK_REALTIME.
fn since(epoch: SystemTime, t: SystemTime) -> f64 {
    match t.duration_since(epoch) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

/// Room for the control messages (a timespec and the drop count).
#[repr(C, align(8))]
struct ControlBuffer([u8; 128]);

impl<W: Watch> Observer<W> {
    /// Opens a CAN FD raw socket on each interface (it receives classic frames too), with
    /// every error class, kernel timestamps, the drop count and a 4 MiB receive queue, and
    /// starts receiving into `watch`.
    pub fn start(interfaces: &[String], watch: W) -> Self {
        let epoch = SystemTime::now();
        let stop = Arc::new(AtomicBool::new(false));
        let watch = Arc::new(Mutex::new(watch));
        let threads = interfaces
            .iter()
            .enumerate()
            .map(|(bus, name)| {
                let socket = CanFdSocket::open(name)
                    .unwrap_or_else(|e| panic!("observer: cannot open {name}: {e}"));
                socket
                    .set_error_filter_accept_all()
                    .expect("observer: error filter");
                socket
                    .set_read_timeout(Duration::from_millis(50))
                    .expect("observer: read timeout");
                let fd = socket.as_fd();
                setsockopt(&fd, sockopt::ReceiveTimestampns, &true).expect("SO_TIMESTAMPNS");
                setsockopt(&fd, sockopt::RxqOvfl, &1).expect("SO_RXQ_OVFL");
                if setsockopt(&fd, sockopt::RcvBufForce, &(4usize << 20)).is_err() {
                    let _ = setsockopt(&fd, sockopt::RcvBuf, &(4usize << 20));
                }
                let stop = Arc::clone(&stop);
                let watch = Arc::clone(&watch);
                let name = name.clone();
                std::thread::spawn(move || receive(&socket, bus, &name, epoch, &stop, &watch))
            })
            .collect();
        Self {
            epoch,
            stop,
            watch,
            threads,
        }
    }

    /// Now, on the observer's clock (s since it started, CLOCK_REALTIME): stamp the events
    /// a test causes with it.
    pub fn now(&self) -> f64 {
        since(self.epoch, SystemTime::now())
    }

    /// The watch, locked (the observer threads wait meanwhile: keep it short).
    pub fn watch(&self) -> MutexGuard<'_, W> {
        self.watch.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Polls `f` on the watch every 10 ms until it returns `Some` or `timeout` passes
    /// (bounded; the condition is rechecked, never assumed).
    pub fn wait_for<T>(&self, timeout: Duration, mut f: impl FnMut(&W) -> Option<T>) -> Option<T> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(v) = f(&self.watch()) {
                return Some(v);
            }
            if std::time::Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Stops once each interface has been quiet for 50 ms; returns the watch and each
    /// interface's health.
    pub fn finish(mut self) -> (W, Vec<ObserverHealth>)
    where
        W: Default,
    {
        self.stop.store(true, Ordering::Release);
        let health = std::mem::take(&mut self.threads)
            .into_iter()
            .map(|t| t.join().expect("observer thread"))
            .collect();
        let watch = std::mem::take(&mut *self.watch());
        (watch, health)
    }
}

fn receive<W: Watch>(
    socket: &CanFdSocket,
    bus: usize,
    name: &str,
    epoch: SystemTime,
    stop: &AtomicBool,
    watch: &Mutex<W>,
) -> ObserverHealth {
    let mut health = ObserverHealth::default();
    let mut total_drops = 0u32;
    let mut stop_seen = None;
    loop {
        if stop_seen.is_none() && stop.load(Ordering::Acquire) {
            stop_seen = Some(std::time::Instant::now());
        }
        // A bus that never falls quiet after the stop (a flood left running): stop anyway,
        // bounded.
        if stop_seen.is_some_and(|t| t.elapsed() > Duration::from_secs(2)) {
            return health;
        }
        let mut raw = [0u8; 72];
        let mut control = ControlBuffer([0; 128]);
        let mut iov = [IoSliceMut::new(&mut raw)];
        let msg = recvmsg::<()>(
            socket.as_raw_fd(),
            &mut iov,
            Some(&mut control.0),
            MsgFlags::empty(),
        );
        let (bytes, stamp, drops) = match msg {
            Ok(msg) => {
                let mut stamp = None;
                let mut drops = None;
                if let Ok(cmsgs) = msg.cmsgs() {
                    for c in cmsgs {
                        match c {
                            ControlMessageOwned::ScmTimestampns(ts) => {
                                stamp = Some(
                                    UNIX_EPOCH
                                        + Duration::new(ts.tv_sec() as u64, ts.tv_nsec() as u32),
                                );
                            }
                            ControlMessageOwned::RxqOvfl(n) => drops = Some(n),
                            _ => {}
                        }
                    }
                }
                (msg.bytes, stamp, drops)
            }
            Err(Errno::EAGAIN | Errno::EINTR) => {
                if stop.load(Ordering::Acquire) {
                    return health;
                }
                continue;
            }
            Err(Errno::ENETDOWN) => {
                health.downs += 1;
                let s = Seen {
                    t: since(epoch, SystemTime::now()),
                    bus,
                    kind: SeenKind::Down,
                    id: 0,
                    len: 0,
                    data: [0; 64],
                };
                watch
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .seen(&s);
                continue;
            }
            Err(e) => panic!("observer on {name}: {e}"),
        };
        if let Some(total) = drops {
            health.dropped += u64::from(total.wrapping_sub(total_drops));
            total_drops = total;
        }
        if bytes < 8 {
            continue;
        }
        let can_id = u32::from_ne_bytes([raw[0], raw[1], raw[2], raw[3]]);
        let len = raw[4].min(64);
        let mut data = [0u8; 64];
        data[..usize::from(len)].copy_from_slice(&raw[8..8 + usize::from(len)]);
        let kind = if can_id & ERR_FLAG != 0 {
            SeenKind::Error
        } else if bytes == 72 {
            SeenKind::Fd
        } else {
            SeenKind::Classic
        };
        let id = if can_id & EFF_FLAG != 0 {
            can_id & 0x1FFF_FFFF
        } else {
            can_id
                & if kind == SeenKind::Error {
                    0x1FFF_FFFF
                } else {
                    0x7FF
                }
        };
        let s = Seen {
            t: since(epoch, stamp.unwrap_or_else(SystemTime::now)),
            bus,
            kind,
            id,
            len,
            data,
        };
        watch
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .seen(&s);
    }
}
