//! An in-memory CAN bus for in-process use: the daemon's `--sim` mode and fast tests.

use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use sea_protocol::frame::Frame;

use crate::filter::{ACCEPT_ALL, IdFilter, any_accepts};
use crate::status::bump;
use crate::{BusError, BusMode, BusState, BusStatus, CanBus};

/// Receive-queue capacity of each port made by [`LoopbackHub::default`], in frames.
pub const DEFAULT_RX_CAPACITY: usize = 1024;

/// An in-memory CAN bus. Each [`LoopbackPort`] it hands out is one endpoint: a frame sent
/// on a port is received, in order, by every other open port whose mode and filters accept
/// it, and never by the sender (like SocketCAN without `CAN_RAW_RECV_OWN_MSGS`).
///
/// Every port has a bounded receive queue preallocated when the port is made; a frame that
/// finds it full is dropped and counted in [`BusStatus::rx_overflows`] (an RX overrun).
/// Sending and receiving allocate nothing. Ports may live on different threads; a blocking
/// receive sleeps on a condition variable. The hub's state sits behind one mutex, so this is
/// for simulation and tests, not for a production RT path.
///
/// Clones are handles on the same bus. Ports are meant to be made at setup: a dropped
/// port's slot (and its queue) stays allocated until the hub is gone.
#[derive(Clone, Debug)]
pub struct LoopbackHub {
    shared: Arc<Shared>,
    rx_capacity: usize,
}

#[derive(Debug)]
struct Shared {
    ports: Mutex<Vec<PortState>>,
}

#[derive(Debug)]
struct PortState {
    mode: BusMode,
    open: bool,
    queue: FrameQueue,
    filters: Vec<IdFilter>,
    interface_up: bool,
    tx_queue_full: bool,
    status: BusStatus,
    wake: Arc<Condvar>,
}

/// A fixed-capacity FIFO of frames, allocated once.
#[derive(Debug)]
struct FrameQueue {
    slots: Box<[Option<Frame>]>,
    head: usize,
    len: usize,
}

impl FrameQueue {
    fn with_capacity(capacity: usize) -> Self {
        Self {
            slots: vec![None; capacity].into_boxed_slice(),
            head: 0,
            len: 0,
        }
    }

    /// Appends `frame`; returns false (and keeps the queue as it was) when full.
    fn push(&mut self, frame: Frame) -> bool {
        let capacity = self.slots.len();
        if self.len == capacity {
            return false;
        }
        let tail = (self.head + self.len) % capacity;
        if let Some(slot) = self.slots.get_mut(tail) {
            *slot = Some(frame);
            self.len += 1;
            true
        } else {
            false
        }
    }

    fn pop(&mut self) -> Option<Frame> {
        if self.len == 0 {
            return None;
        }
        let frame = self.slots.get_mut(self.head).and_then(Option::take);
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        frame
    }

    fn clear(&mut self) {
        while self.pop().is_some() {}
    }
}

impl Default for LoopbackHub {
    /// A hub whose ports hold [`DEFAULT_RX_CAPACITY`] frames each.
    fn default() -> Self {
        Self::new(DEFAULT_RX_CAPACITY)
    }
}

impl LoopbackHub {
    /// A hub whose ports each queue up to `rx_capacity` received frames (0 drops every
    /// frame, counting each as an overflow).
    pub fn new(rx_capacity: usize) -> Self {
        Self {
            shared: Arc::new(Shared {
                ports: Mutex::new(Vec::new()),
            }),
            rx_capacity,
        }
    }

    /// A new endpoint on this bus (allocates its receive queue). It accepts every
    /// identifier until [`CanBus::set_filters`] is called.
    pub fn port(&self, mode: BusMode) -> LoopbackPort {
        let wake = Arc::new(Condvar::new());
        let mut ports = lock(&self.shared);
        ports.push(PortState {
            mode,
            open: true,
            queue: FrameQueue::with_capacity(self.rx_capacity),
            filters: ACCEPT_ALL.to_vec(),
            interface_up: true,
            tx_queue_full: false,
            status: BusStatus::default(),
            wake: Arc::clone(&wake),
        });
        LoopbackPort {
            shared: Arc::clone(&self.shared),
            index: ports.len() - 1,
            mode,
            wake,
        }
    }
}

fn lock(shared: &Shared) -> MutexGuard<'_, Vec<PortState>> {
    // A panic on another thread while holding the lock leaves the queues consistent
    // (every mutation is a single step), so a poisoned lock is still usable.
    shared.ports.lock().unwrap_or_else(PoisonError::into_inner)
}

/// One endpoint of a [`LoopbackHub`]; implements [`CanBus`]. `Send`: it can be moved to the
/// thread that uses it. Dropping it closes the endpoint.
#[derive(Debug)]
pub struct LoopbackPort {
    shared: Arc<Shared>,
    index: usize,
    mode: BusMode,
    wake: Arc<Condvar>,
}

/// The index of a port that is not in its hub: impossible by construction, reported as
/// an I/O error (`EBADF`) rather than a panic.
const NO_SUCH_PORT: BusError = BusError::Io(nix::errno::Errno::EBADF as i32);

impl LoopbackPort {
    /// A handle that simulates faults on this port from any thread (the test or the
    /// emulator), while the port itself is used elsewhere.
    pub fn fault_injector(&self) -> FaultInjector {
        FaultInjector {
            shared: Arc::clone(&self.shared),
            index: self.index,
        }
    }
}

impl CanBus for LoopbackPort {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let mut ports = lock(&self.shared);
        let me = ports.get(self.index).ok_or(NO_SUCH_PORT)?;
        if !me.interface_up {
            return Err(BusError::InterfaceDown);
        }
        if me.status.state == BusState::BusOff {
            return Err(BusError::BusOff);
        }
        if me.tx_queue_full {
            return Err(BusError::TxQueueFull);
        }
        if frame.is_fd() && me.mode == BusMode::Classic {
            return Err(BusError::FrameNotSupported);
        }
        for (index, port) in ports.iter_mut().enumerate() {
            let hears = index != self.index
                && port.open
                && port.interface_up
                && port.status.state != BusState::BusOff
                && (port.mode == BusMode::Fd || !frame.is_fd())
                && any_accepts(&port.filters, frame.id());
            if !hears {
                continue;
            }
            if port.queue.push(*frame) {
                port.wake.notify_one();
            } else {
                bump(&mut port.status.rx_overflows);
            }
        }
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Frame, BusError> {
        let mut ports = lock(&self.shared);
        let me = ports.get_mut(self.index).ok_or(NO_SUCH_PORT)?;
        if !me.interface_up {
            return Err(BusError::InterfaceDown);
        }
        me.queue.pop().ok_or(BusError::WouldBlock)
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Frame, BusError> {
        let mut ports = lock(&self.shared);
        // Bounded by the deadline: a pass returns a queued frame or, with none, returns at
        // the deadline or sleeps until then. The hub queues data frames only (no error
        // frames, filtered frames are never queued), so no flood can make a pass read
        // without returning; only wake-ups with nothing queued (an interface toggled,
        // spurious ones) repeat a pass, each checking the deadline.
        loop {
            let me = ports.get_mut(self.index).ok_or(NO_SUCH_PORT)?;
            if !me.interface_up {
                return Err(BusError::InterfaceDown);
            }
            if let Some(frame) = me.queue.pop() {
                return Ok(frame);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(BusError::WouldBlock);
            }
            ports = match self.wake.wait_timeout(ports, deadline - now) {
                Ok((guard, _)) => guard,
                Err(poisoned) => poisoned.into_inner().0,
            };
        }
    }

    fn status(&self) -> BusStatus {
        let ports = lock(&self.shared);
        ports.get(self.index).map(|p| p.status).unwrap_or_default()
    }

    fn set_filters(&mut self, filters: &[IdFilter]) -> Result<(), BusError> {
        let mut ports = lock(&self.shared);
        let me = ports.get_mut(self.index).ok_or(NO_SUCH_PORT)?;
        me.filters.clear();
        me.filters.extend_from_slice(filters);
        Ok(())
    }

    fn mode(&self) -> BusMode {
        self.mode
    }
}

impl Drop for LoopbackPort {
    fn drop(&mut self) {
        let mut ports = lock(&self.shared);
        if let Some(me) = ports.get_mut(self.index) {
            me.open = false;
            me.queue.clear();
        }
    }
}

/// Simulates faults on one [`LoopbackPort`] (see [`LoopbackPort::fault_injector`]), so the
/// daemon's fault handling can be tested. Cloneable, `Send` and `Sync`.
#[derive(Clone, Debug)]
pub struct FaultInjector {
    shared: Arc<Shared>,
    index: usize,
}

impl FaultInjector {
    /// Puts the port's controller into `state`. While [`BusState::BusOff`] the port sends
    /// nothing (`send` fails with [`BusError::BusOff`]) and receives nothing. Entering
    /// bus-off counts a bus-off event; leaving it counts a restart.
    pub fn set_bus_state(&self, state: BusState) {
        self.with_port(|port| {
            let was = port.status.state;
            if state == BusState::BusOff && was != BusState::BusOff {
                bump(&mut port.status.bus_off_events);
            }
            if was == BusState::BusOff && state != BusState::BusOff {
                bump(&mut port.status.restarts);
            }
            port.status.state = state;
        });
    }

    /// Takes the port's interface down (`false`) or up again. While down, `send` and the
    /// receives fail with [`BusError::InterfaceDown`] (a blocked receive wakes at once) and
    /// frames sent by others are not delivered to it; frames queued before stay queued.
    pub fn set_interface_up(&self, up: bool) {
        self.with_port(|port| {
            port.interface_up = up;
            port.wake.notify_all();
        });
    }

    /// Makes `send` fail with [`BusError::TxQueueFull`] (`true`) or work again.
    pub fn set_tx_queue_full(&self, full: bool) {
        self.with_port(|port| port.tx_queue_full = full);
    }

    fn with_port(&self, change: impl FnOnce(&mut PortState)) {
        let mut ports = lock(&self.shared);
        if let Some(port) = ports.get_mut(self.index) {
            change(port);
        }
    }
}

#[cfg(test)]
mod tests {
    use sea_protocol::frame::CanId;

    use super::*;

    fn frame(raw: u16) -> Frame {
        Frame::classic(CanId::standard(raw).unwrap(), &raw.to_le_bytes()).unwrap()
    }

    #[test]
    fn queue_is_fifo_and_bounded() {
        let mut q = FrameQueue::with_capacity(3);
        for raw in 1..=3 {
            assert!(q.push(frame(raw)));
        }
        assert!(!q.push(frame(4)), "full queue refuses");
        assert_eq!(q.pop(), Some(frame(1)));
        assert!(q.push(frame(5)), "wraps around");
        assert_eq!(q.pop(), Some(frame(2)));
        assert_eq!(q.pop(), Some(frame(3)));
        assert_eq!(q.pop(), Some(frame(5)));
        assert_eq!(q.pop(), None);
    }

    #[test]
    fn overflow_is_counted_at_the_receiver() {
        let hub = LoopbackHub::new(2);
        let mut tx = hub.port(BusMode::Classic);
        let mut rx = hub.port(BusMode::Classic);
        for raw in 1..=5 {
            tx.send(&frame(raw)).unwrap();
        }
        assert_eq!(rx.status().rx_overflows, 3);
        assert_eq!(tx.status().rx_overflows, 0);
        assert_eq!(rx.try_recv(), Ok(frame(1)));
        assert_eq!(rx.try_recv(), Ok(frame(2)));
        assert_eq!(rx.try_recv(), Err(BusError::WouldBlock));
    }

    #[test]
    fn every_other_port_hears_a_frame() {
        let hub = LoopbackHub::default();
        let mut a = hub.port(BusMode::Fd);
        let mut b = hub.port(BusMode::Fd);
        let mut c = hub.port(BusMode::Classic);
        a.send(&frame(0x181)).unwrap();
        assert_eq!(b.try_recv(), Ok(frame(0x181)));
        assert_eq!(c.try_recv(), Ok(frame(0x181)));
        assert_eq!(a.try_recv(), Err(BusError::WouldBlock));
    }

    #[test]
    fn classic_ports_neither_send_nor_hear_fd() {
        let hub = LoopbackHub::default();
        let mut fd = hub.port(BusMode::Fd);
        let mut classic = hub.port(BusMode::Classic);
        let f = Frame::fd(CanId::standard(0x281).unwrap(), &[1; 12], true).unwrap();
        assert_eq!(classic.send(&f), Err(BusError::FrameNotSupported));
        fd.send(&f).unwrap();
        assert_eq!(classic.try_recv(), Err(BusError::WouldBlock));
    }

    #[test]
    fn dropped_port_receives_nothing_and_costs_nothing() {
        let hub = LoopbackHub::new(1);
        let mut tx = hub.port(BusMode::Classic);
        let rx = hub.port(BusMode::Classic);
        drop(rx);
        tx.send(&frame(1)).unwrap();
        tx.send(&frame(2)).unwrap();
        // The closed port's slot stays in the hub: no overflow and an empty queue mean
        // nothing was queued to it.
        let ports = lock(&hub.shared);
        assert_eq!(ports[1].status.rx_overflows, 0);
        assert_eq!(ports[1].queue.len, 0);
    }

    #[test]
    fn simulated_faults_are_reported() {
        let hub = LoopbackHub::default();
        let mut a = hub.port(BusMode::Classic);
        let mut b = hub.port(BusMode::Classic);
        let faults = a.fault_injector();

        faults.set_tx_queue_full(true);
        assert_eq!(a.send(&frame(1)), Err(BusError::TxQueueFull));
        faults.set_tx_queue_full(false);

        faults.set_bus_state(BusState::ErrorPassive);
        a.send(&frame(2)).unwrap();
        assert_eq!(b.try_recv(), Ok(frame(2)), "error-passive still transmits");
        assert_eq!(a.status().state, BusState::ErrorPassive);

        faults.set_bus_state(BusState::BusOff);
        assert_eq!(a.send(&frame(3)), Err(BusError::BusOff));
        b.send(&frame(4)).unwrap();
        faults.set_bus_state(BusState::ErrorActive);
        assert_eq!(
            a.try_recv(),
            Err(BusError::WouldBlock),
            "bus-off hears nothing"
        );
        let status = a.status();
        assert_eq!((status.bus_off_events, status.restarts), (1, 1));

        faults.set_interface_up(false);
        assert_eq!(a.send(&frame(5)), Err(BusError::InterfaceDown));
        assert_eq!(a.try_recv(), Err(BusError::InterfaceDown));
        faults.set_interface_up(true);
        a.send(&frame(6)).unwrap();
        assert_eq!(b.try_recv(), Ok(frame(6)));
    }

    #[test]
    fn interface_down_wakes_a_blocked_receiver() {
        let hub = LoopbackHub::default();
        let mut rx = hub.port(BusMode::Classic);
        let faults = rx.fault_injector();
        let far = Instant::now() + std::time::Duration::from_secs(60);
        let waiter = std::thread::spawn(move || rx.recv_until(far));
        // Whether the waiter is already asleep or not, it must see the interface down.
        faults.set_interface_up(false);
        assert_eq!(waiter.join().unwrap(), Err(BusError::InterfaceDown));
    }
}
