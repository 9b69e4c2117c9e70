//! The bus endpoints of the harness: any [`CanBus`] wrapped in [`Tracked`], which makes a
//! receive wait (bounded) for the frames other endpoints of the same bus have sent and that
//! have not arrived yet, so a single-threaded lockstep run is the same frame for frame over
//! the in-process loopback hub (where delivery is synchronous) and over SocketCAN vcan
//! (where a frame reaches the other sockets in the kernel's receive path, not necessarily
//! before `send` returns).
//!
//! Every endpoint of one bus shares a [`Ledger`] of the frames sent on it. An endpoint
//! expects every frame of a kind it carries (classic; FD too on a [`BusMode::Fd`]
//! endpoint) that the others sent after it was opened: the semantics both implementations
//! share (every other endpoint receives a frame, the sender does not; no filters here).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, BusStatus, CanBus, IdFilter, LoopbackHub, SocketCanBus};
use sea_protocol::frame::Frame;

/// How long a receive waits for a frame already sent on the bus before the test fails.
/// Delivery on vcan takes microseconds; the generous bound covers a loaded, TCG-emulated
/// guest and only matters when a frame is lost.
pub const DELIVERY_TIMEOUT: Duration = Duration::from_secs(5);

/// Frames sent on one bus by its tracked endpoints, by kind.
#[derive(Debug, Default)]
pub struct Ledger {
    classic: AtomicU64,
    fd: AtomicU64,
}

impl Ledger {
    fn counts(&self) -> (u64, u64) {
        (
            self.classic.load(Ordering::Acquire),
            self.fd.load(Ordering::Acquire),
        )
    }
}

/// A [`CanBus`] endpoint whose receives wait for the frames the bus's other endpoints sent.
#[derive(Debug)]
pub struct Tracked<B> {
    inner: B,
    name: String,
    ledger: Arc<Ledger>,
    /// The ledger when this endpoint was opened.
    base: (u64, u64),
    /// Frames this endpoint sent (classic, FD).
    own: (u64, u64),
    received: u64,
    send_failures: u64,
    /// Receives that found the queue empty while frames were in flight, and waited.
    waits: u64,
    /// How long such a receive waits before failing the test.
    timeout: Duration,
}

impl<B: CanBus> Tracked<B> {
    /// Wraps `inner`, one endpoint of the bus `ledger` counts; `name` for messages.
    pub fn new(inner: B, ledger: Arc<Ledger>, name: impl Into<String>) -> Self {
        let base = ledger.counts();
        Self {
            inner,
            name: name.into(),
            ledger,
            base,
            own: (0, 0),
            received: 0,
            send_failures: 0,
            waits: 0,
            timeout: DELIVERY_TIMEOUT,
        }
    }

    /// With a receive timeout other than [`DELIVERY_TIMEOUT`].
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// The wrapped endpoint.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// Frames received through this endpoint.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Receives that had to wait for a frame already sent (never over the loopback hub,
    /// where delivery is complete when `send` returns).
    pub fn waits(&self) -> u64 {
        self.waits
    }

    /// Sends the wrapped endpoint refused.
    pub fn send_failures(&self) -> u64 {
        self.send_failures
    }

    /// Frames sent by the other endpoints since this one was opened that it carries.
    pub fn expected(&self) -> u64 {
        let (classic, fd) = self.ledger.counts();
        let classic = classic - self.base.0 - self.own.0;
        let fd = fd - self.base.1 - self.own.1;
        match self.inner.mode() {
            BusMode::Classic => classic,
            BusMode::Fd => classic + fd,
        }
    }

    /// Of [`expected`](Self::expected), how many have neither arrived nor been reported lost
    /// (receive-queue overflow, or skipped as unrepresentable) by the endpoint.
    pub fn in_flight(&self) -> u64 {
        let status = self.inner.status();
        let accounted = self.received + status.rx_overflows + status.skipped_frames;
        let expected = self.expected();
        assert!(
            accounted <= expected,
            "{}: {accounted} frames received or lost, but only {expected} were sent by the \
             harness's endpoints: a frame from outside the test is on the bus (is another \
             test or process using the interface?)",
            self.name
        );
        expected - accounted
    }

    fn arrived(&mut self, result: Result<Frame, BusError>) -> Result<Frame, BusError> {
        if result.is_ok() {
            self.received += 1;
        }
        result
    }

    /// Waits for the next frame sent on the bus that has not arrived; fails the test when
    /// it does not arrive within the timeout ([`DELIVERY_TIMEOUT`] unless set).
    fn await_in_flight(&mut self) -> Result<Frame, BusError> {
        let pending = self.in_flight();
        self.waits += 1;
        let start = Instant::now();
        match self.inner.recv_until(start + self.timeout) {
            Err(BusError::WouldBlock) => panic!(
                "{}: {pending} frame(s) sent on the bus did not arrive within {:?} \
                 ({} received of {} expected)",
                self.name,
                self.timeout,
                self.received,
                self.expected()
            ),
            other => self.arrived(other),
        }
    }
}

impl<B: CanBus> CanBus for Tracked<B> {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let result = self.inner.send(frame);
        match result {
            Ok(()) if frame.is_fd() => {
                self.own.1 += 1;
                self.ledger.fd.fetch_add(1, Ordering::AcqRel);
            }
            Ok(()) => {
                self.own.0 += 1;
                self.ledger.classic.fetch_add(1, Ordering::AcqRel);
            }
            Err(_) => self.send_failures += 1,
        }
        result
    }

    fn try_recv(&mut self) -> Result<Frame, BusError> {
        match self.inner.try_recv() {
            Err(BusError::WouldBlock) if self.in_flight() > 0 => self.await_in_flight(),
            other => self.arrived(other),
        }
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Frame, BusError> {
        match self.inner.try_recv() {
            Err(BusError::WouldBlock) if self.in_flight() > 0 => self.await_in_flight(),
            Err(BusError::WouldBlock) => {
                let result = self.inner.recv_until(deadline);
                self.arrived(result)
            }
            other => self.arrived(other),
        }
    }

    fn status(&self) -> BusStatus {
        self.inner.status()
    }

    fn set_filters(&mut self, _filters: &[IdFilter]) -> Result<(), BusError> {
        panic!(
            "{}: the harness counts on every endpoint receiving every frame; filters would \
             make it wait for frames that never arrive",
            self.name
        )
    }

    fn mode(&self) -> BusMode {
        self.inner.mode()
    }
}

/// Where the harness's buses are: opens the endpoints of each bus of the plan.
pub trait Medium {
    /// The endpoint type.
    type Bus: CanBus;

    /// A new endpoint of mode `mode` on bus `index` of the plan.
    fn open(&mut self, index: usize, mode: BusMode) -> Self::Bus;

    /// A name for bus `index` in messages.
    fn describe(&self, index: usize) -> String;
}

/// One in-process loopback hub per bus.
#[derive(Debug, Default)]
pub struct Loopback {
    hubs: Vec<LoopbackHub>,
}

impl Medium for Loopback {
    type Bus = sea_bus::LoopbackPort;

    fn open(&mut self, index: usize, mode: BusMode) -> Self::Bus {
        while self.hubs.len() <= index {
            self.hubs.push(LoopbackHub::default());
        }
        self.hubs[index].port(mode)
    }

    fn describe(&self, index: usize) -> String {
        format!("loopback bus {index}")
    }
}

/// SocketCAN vcan interfaces, one per bus.
#[derive(Debug)]
pub struct Vcan {
    interfaces: Vec<String>,
}

/// The vcan tests of one process share the interfaces: one harness at a time holds this.
static VCAN_IN_USE: Mutex<()> = Mutex::new(());

/// The classic interface (env `SEA_VCAN_CLASSIC`, default `vcan0`).
pub fn classic_interface() -> String {
    std::env::var("SEA_VCAN_CLASSIC").unwrap_or_else(|_| "vcan0".to_owned())
}

/// The CAN FD interface (env `SEA_VCAN_FD`, default `vcan3`).
pub fn fd_interface() -> String {
    std::env::var("SEA_VCAN_FD").unwrap_or_else(|_| "vcan3".to_owned())
}

/// Asserts that `iface` has the MTU of `mode` (16 classic, 72 FD), so a classic run really
/// is on a classic bus (the kernel creates vcans with the FD MTU).
pub fn assert_mtu(iface: &str, mode: BusMode) {
    let mtu = std::fs::read_to_string(format!("/sys/class/net/{iface}/mtu"))
        .unwrap_or_else(|e| panic!("MTU of {iface} (is there such a vcan?): {e}"));
    let want = match mode {
        BusMode::Classic => "16",
        BusMode::Fd => "72",
    };
    assert_eq!(mtu.trim(), want, "{iface} must have the {mode:?} MTU");
}

impl Vcan {
    /// The interfaces for `modes` (one per bus): classic buses on [`classic_interface`],
    /// FD buses on [`fd_interface`], their MTUs checked; and the guard that keeps the other
    /// vcan tests of this process off them while held.
    pub fn for_buses(modes: &[BusMode]) -> (Self, MutexGuard<'static, ()>) {
        let guard = VCAN_IN_USE.lock().unwrap_or_else(|e| e.into_inner());
        let mut interfaces: Vec<String> = Vec::new();
        for &mode in modes {
            let iface = match mode {
                BusMode::Classic => classic_interface(),
                BusMode::Fd => fd_interface(),
            };
            assert!(
                !interfaces.contains(&iface),
                "two buses of the robot on {iface}: give the test a robot with one classic \
                 and one FD bus at most"
            );
            assert_mtu(&iface, mode);
            interfaces.push(iface);
        }
        (Self { interfaces }, guard)
    }

    /// The interface of bus `index`.
    pub fn interface(&self, index: usize) -> &str {
        &self.interfaces[index]
    }
}

impl Medium for Vcan {
    type Bus = SocketCanBus;

    fn open(&mut self, index: usize, mode: BusMode) -> Self::Bus {
        let iface = &self.interfaces[index];
        SocketCanBus::open(iface, mode).unwrap_or_else(|e| panic!("open {iface} ({mode:?}): {e}"))
    }

    fn describe(&self, index: usize) -> String {
        self.interfaces[index].clone()
    }
}
