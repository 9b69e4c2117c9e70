//! # sea-bus
//!
//! **Responsibility:** moving [`sea_protocol::frame::Frame`]s on and off a CAN bus, and
//! reporting the bus's state. One trait, [`CanBus`], with a SocketCAN implementation for
//! real and virtual interfaces ([`SocketCanBus`]) and an in-memory loopback hub for
//! in-process use ([`LoopbackHub`] / [`LoopbackPort`]); one conformance suite
//! (`bus/tests/conformance.rs`) runs against both.
//!
//! **Allowed dependencies:** `sea-protocol`, `socketcan` (without default features), `nix`
//! (features `poll` and `signal`, for `ppoll(2)` with a nanosecond timeout).
//!
//! ## Real-time contract
//!
//! [`CanBus::send`], [`CanBus::try_recv`], [`CanBus::recv_until`] and [`CanBus::status`]
//! run on the daemon's RT thread: they never allocate, never panic and never block past
//! the deadline they are given. [`CanBus::set_filters`] is a setup call and may allocate.
//! The SocketCAN implementation makes only the CAN socket and clock syscalls (`write`,
//! `read`, `ppoll`); the loopback hub takes a mutex (it exists for `--sim` and tests, where
//! both ends live in one process).
//!
//! ## Semantics shared by every implementation
//!
//! - A frame sent on one endpoint is received, in order, by every *other* endpoint of the
//!   same bus whose filters accept it; the sender never receives its own frame.
//! - A [`BusMode::Classic`] endpoint neither sends nor receives CAN FD frames; a
//!   [`BusMode::Fd`] endpoint carries both.
//! - Frames that cannot be represented as a [`Frame`] (remote frames, invalid lengths) are
//!   skipped and counted in [`BusStatus::skipped_frames`], never returned.
//! - Error conditions reported by the controller are folded into [`BusStatus`].
//! - Every receive is bounded: [`CanBus::try_recv`] reads at most [`MAX_READS_PER_CALL`]
//!   frames from the queue, [`CanBus::recv_until`] as many and never past its deadline by
//!   more than one read; a flood of frames that are not data (error frames) cuts the call
//!   off with [`BusError::WouldBlock`], counted in [`BusStatus::receive_cut_offs`].

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod error;
mod filter;
mod loopback;
mod socketcan_bus;
mod status;

use std::time::Instant;

pub use error::BusError;
pub use filter::{ACCEPT_ALL, IdFilter};
pub use loopback::{DEFAULT_RX_CAPACITY, FaultInjector, LoopbackHub, LoopbackPort};
pub use sea_protocol::frame::Frame;
pub use socketcan_bus::SocketCanBus;
pub use status::{BusState, BusStatus};

/// Frames one receive call reads at most before it returns (a data frame as soon as one is
/// read; [`BusError::WouldBlock`] after this many error or skipped frames).
///
/// 64: more error frames than a 1 Mbit/s bus can carry in a millisecond (each failed
/// transmission costs at least ~21 bit times: an error flag, its echo, the delimiter and
/// the intermission, so ≤ ~48 per ms), so a real bus's burst within the default 1 kHz cycle
/// is read whole; and few enough that one call costs at most ~0.1 ms of `recvmsg(2)` on a
/// PC. Only a local flood (vcan, or a process forging error frames) reaches it.
pub const MAX_READS_PER_CALL: usize = 64;

/// Which frames an endpoint carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BusMode {
    /// Classic CAN 2.0 only: sending a CAN FD frame fails with
    /// [`BusError::FrameNotSupported`] and CAN FD frames on the bus are not received.
    Classic,
    /// CAN FD: both classic and CAN FD frames are sent and received.
    Fd,
}

/// One endpoint on a CAN bus.
///
/// Implementations: [`SocketCanBus`] (Linux SocketCAN) and [`LoopbackPort`] (in-memory).
/// See the crate docs for the semantics every implementation shares and for which methods
/// are real-time safe.
pub trait CanBus {
    /// Queues `frame` for transmission without waiting.
    ///
    /// Errors: [`BusError::TxQueueFull`] when the transmit queue has no room (retry later,
    /// this never waits), [`BusError::BusOff`] while the controller is bus-off (the
    /// loopback's emulated controller; SocketCAN leaves that to the kernel, which refuses
    /// frames of a bus-off controller with a full queue),
    /// [`BusError::InterfaceDown`], [`BusError::FrameNotSupported`] for a CAN FD frame on a
    /// [`BusMode::Classic`] endpoint or interface, [`BusError::Io`] for anything else.
    /// Sending while error-passive succeeds: the controller still transmits; the state is
    /// visible in [`CanBus::status`].
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;

    /// Returns the next received frame if one is already waiting, else
    /// [`BusError::WouldBlock`]. Never waits, and reads at most [`MAX_READS_PER_CALL`]
    /// frames that are not data before it gives up (counted in
    /// [`BusStatus::receive_cut_offs`]).
    fn try_recv(&mut self) -> Result<Frame, BusError>;

    /// Waits (sleeping, not spinning) until a frame is received or `deadline` passes.
    ///
    /// Returns the first frame that arrives before the deadline, or
    /// [`BusError::WouldBlock`] once the deadline has passed with none. A deadline already
    /// in the past behaves like [`CanBus::try_recv`]. `Instant` is `CLOCK_MONOTONIC`.
    /// Frames that are not data (error frames) do not hold it: after each it checks the
    /// deadline (if that was still ahead when called), so it returns at most one read after
    /// the deadline, and after [`MAX_READS_PER_CALL`] of them it returns
    /// [`BusError::WouldBlock`] even before the deadline (a flood; either cut-off is
    /// counted in [`BusStatus::receive_cut_offs`]).
    fn recv_until(&mut self, deadline: Instant) -> Result<Frame, BusError>;

    /// The bus state and error counters as of the last send or receive.
    fn status(&self) -> BusStatus;

    /// Replaces the receive filters: afterwards only frames accepted by at least one filter
    /// are received (an empty list receives nothing; [`ACCEPT_ALL`] receives everything,
    /// the state of a fresh endpoint). Frames already queued are not re-filtered.
    ///
    /// A setup call: it may allocate. Not for the RT loop.
    fn set_filters(&mut self, filters: &[IdFilter]) -> Result<(), BusError>;

    /// Whether this endpoint carries CAN FD frames.
    fn mode(&self) -> BusMode;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_send<T: Send>() {}
    fn is_send_sync<T: Send + Sync>() {}

    #[test]
    fn endpoints_can_move_to_their_threads() {
        // Compile-time facts, checked where the compiler can see them: the RT thread and the
        // emulator thread each own their endpoint; fault injectors and hubs are shared.
        is_send::<SocketCanBus>();
        is_send::<LoopbackPort>();
        is_send_sync::<LoopbackHub>();
        is_send_sync::<FaultInjector>();
        is_send_sync::<BusError>();
    }
}
