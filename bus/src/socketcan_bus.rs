//! [`CanBus`] on a Linux SocketCAN raw socket (real controllers and vcan).

use std::os::fd::AsFd;
use std::time::Instant;

use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use sea_protocol::frame::{CanId, Frame, FrameKind};
use socketcan::frame::{AsPtr, CanAnyFrame, CanDataFrame, CanFdFrame};
use socketcan::id::{CAN_EFF_FLAG, CAN_EFF_MASK, CAN_ERR_MASK, CAN_SFF_MASK, FdFlags};
use socketcan::{
    CanFdSocket, CanFilter, CanSocket, EmbeddedFrame, ExtendedId, Frame as _, Id, Socket,
    SocketOptions, StandardId,
};

use crate::filter::IdFilter;
use crate::status::bump;
use crate::{BusError, BusMode, BusStatus, CanBus, status::BusState};

/// A non-blocking SocketCAN raw socket bound to one interface.
///
/// Opened with every controller error class enabled (`CAN_RAW_ERR_FILTER`), so error frames
/// are decoded into [`CanBus::status`] and never returned as data; with the kernel's
/// defaults otherwise: other sockets on the same host see our frames (`CAN_RAW_LOOPBACK`),
/// we do not see our own (`CAN_RAW_RECV_OWN_MSGS` off), every identifier is accepted until
/// [`CanBus::set_filters`] is called.
///
/// Bus state comes from error frames, which are read on the receive path: keep receiving
/// (every cycle) for [`CanBus::status`] to stay current and for [`BusError::BusOff`] on
/// `send` to clear once the controller reports its restart. The kernel reports an interface
/// going down to a receiver once (`ENETDOWN` → [`BusError::InterfaceDown`]), later receives
/// just find nothing; `send` reports it every time.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: RawSocket,
    status: BusStatus,
}

#[derive(Debug)]
enum RawSocket {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// What one read from the socket produced.
enum Received {
    Data(Frame),
    /// An error frame (folded into the status) or a skipped frame: read again.
    Consumed,
}

impl SocketCanBus {
    /// Opens a raw CAN socket on interface `ifname` (e.g. `"can0"`, `"vcan0"`).
    ///
    /// [`BusMode::Fd`] enables `CAN_RAW_FD_FRAMES`: the socket then sends and receives both
    /// classic and CAN FD frames (sending CAN FD needs an interface with the CAN FD MTU).
    /// Errors: [`BusError::InterfaceDown`] when there is no such interface,
    /// `Io(EAFNOSUPPORT)` when the kernel has no SocketCAN, `Io(errno)` otherwise.
    pub fn open(ifname: &str, mode: BusMode) -> Result<Self, BusError> {
        let socket = match mode {
            BusMode::Classic => RawSocket::Classic(CanSocket::open(ifname).map_err(io_err)?),
            BusMode::Fd => RawSocket::Fd(CanFdSocket::open(ifname).map_err(io_err)?),
        };
        socket.configure().map_err(io_err)?;
        Ok(Self {
            socket,
            status: BusStatus::default(),
        })
    }

    /// Reads one frame from the socket without waiting.
    fn read_once(&mut self) -> Result<Received, BusError> {
        let raw = match &self.socket {
            RawSocket::Classic(s) => s.read_frame().map(CanAnyFrame::from),
            RawSocket::Fd(s) => s.read_frame(),
        };
        match raw {
            Ok(frame) => Ok(self.convert(frame)),
            // A read of neither CAN_MTU nor CANFD_MTU bytes: not a frame we can use.
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                bump(&mut self.status.skipped_frames);
                Ok(Received::Consumed)
            }
            Err(e) if e.raw_os_error() == Some(Errno::EINTR as i32) => Ok(Received::Consumed),
            Err(e) => Err(BusError::from_io(&e)),
        }
    }

    /// Turns what the kernel delivered into a [`Frame`], or folds it into the status.
    fn convert(&mut self, raw: CanAnyFrame) -> Received {
        let frame = match raw {
            CanAnyFrame::Normal(f) => {
                can_id(f.id_word()).and_then(|id| Frame::classic(id, f.data()).ok())
            }
            CanAnyFrame::Fd(f) => {
                can_id(f.id_word()).and_then(|id| Frame::fd(id, f.data(), f.is_brs()).ok())
            }
            CanAnyFrame::Error(f) => {
                let mut data = [0u8; 8];
                let n = f.data().len().min(8);
                data[..n].copy_from_slice(&f.data()[..n]);
                self.status
                    .apply_error_frame(f.id_word() & CAN_ERR_MASK, &data);
                return Received::Consumed;
            }
            CanAnyFrame::Remote(_) => None,
        };
        match frame {
            Some(frame) => Received::Data(frame),
            None => {
                bump(&mut self.status.skipped_frames);
                Received::Consumed
            }
        }
    }

    /// Reads until a data frame or an empty queue; bounded by what the kernel has queued.
    fn drain_until_data(&mut self) -> Result<Frame, BusError> {
        loop {
            match self.read_once()? {
                Received::Data(frame) => return Ok(frame),
                Received::Consumed => {}
            }
        }
    }

    /// Sleeps in `ppoll(2)` until the socket is readable or `deadline` passes.
    fn wait_readable(&self, deadline: Instant) -> Result<(), BusError> {
        let remaining = deadline.saturating_duration_since(Instant::now());
        let fd = self.socket.as_fd();
        let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(TimeSpec::from_duration(remaining)), None) {
            Ok(_) | Err(Errno::EINTR) => Ok(()),
            Err(e) => Err(BusError::from_errno(e as i32)),
        }
    }
}

impl RawSocket {
    fn configure(&self) -> std::io::Result<()> {
        match self {
            Self::Classic(s) => {
                s.set_nonblocking(true)?;
                s.set_error_filter_accept_all()
            }
            Self::Fd(s) => {
                s.set_nonblocking(true)?;
                s.set_error_filter_accept_all()
            }
        }
    }

    fn as_fd(&self) -> std::os::fd::BorrowedFd<'_> {
        match self {
            Self::Classic(s) => s.as_fd(),
            Self::Fd(s) => s.as_fd(),
        }
    }

    fn set_filters(&self, filters: &[CanFilter]) -> std::io::Result<()> {
        match self {
            Self::Classic(s) if filters.is_empty() => s.set_filter_drop_all(),
            Self::Classic(s) => s.set_filters(filters),
            Self::Fd(s) if filters.is_empty() => s.set_filter_drop_all(),
            Self::Fd(s) => s.set_filters(filters),
        }
    }

    fn write<F: AsPtr + Into<CanAnyFrame> + Into<socketcan::CanFrame>>(
        &self,
        frame: &F,
    ) -> std::io::Result<()> {
        match self {
            Self::Classic(s) => s.write_frame(frame),
            Self::Fd(s) => s.write_frame(frame),
        }
    }
}

/// The socket's descriptor, for waiting on several buses at once (one `ppoll(2)` over every
/// bus of the daemon) before calling [`CanBus::try_recv`] on the readable ones.
impl AsFd for SocketCanBus {
    fn as_fd(&self) -> std::os::fd::BorrowedFd<'_> {
        self.socket.as_fd()
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        if self.status.state == BusState::BusOff {
            return Err(BusError::BusOff);
        }
        let id = hal_id(frame.id()).ok_or(BusError::FrameNotSupported)?;
        let result = match frame.kind() {
            FrameKind::Classic => {
                let raw = CanDataFrame::new(id, frame.data()).ok_or(BusError::FrameNotSupported)?;
                self.socket.write(&raw)
            }
            FrameKind::Fd { brs } => {
                let RawSocket::Fd(s) = &self.socket else {
                    return Err(BusError::FrameNotSupported);
                };
                let flags = if brs { FdFlags::BRS } else { FdFlags::empty() };
                let raw = CanFdFrame::with_flags(id, frame.data(), flags)
                    .ok_or(BusError::FrameNotSupported)?;
                s.write_frame(&raw)
            }
        };
        result.map_err(|e| match BusError::from_io(&e) {
            // A full socket send buffer is a full transmit queue, not "no frame yet".
            BusError::WouldBlock => BusError::TxQueueFull,
            // An FD frame on an interface without the CAN FD MTU: raw_sendmsg refuses the
            // size (EINVAL) or can_send the length (EMSGSIZE).
            BusError::Io(errno)
                if frame.is_fd()
                    && (errno == Errno::EINVAL as i32 || errno == Errno::EMSGSIZE as i32) =>
            {
                BusError::FrameNotSupported
            }
            other => other,
        })
    }

    fn try_recv(&mut self) -> Result<Frame, BusError> {
        self.drain_until_data()
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Frame, BusError> {
        loop {
            match self.drain_until_data() {
                Err(BusError::WouldBlock) => {}
                other => return other,
            }
            if Instant::now() >= deadline {
                return Err(BusError::WouldBlock);
            }
            self.wait_readable(deadline)?;
        }
    }

    fn status(&self) -> BusStatus {
        self.status
    }

    fn set_filters(&mut self, filters: &[IdFilter]) -> Result<(), BusError> {
        let kernel: Vec<CanFilter> = filters.iter().map(kernel_filter).collect();
        self.socket.set_filters(&kernel).map_err(io_err)
    }

    fn mode(&self) -> BusMode {
        match self.socket {
            RawSocket::Classic(_) => BusMode::Classic,
            RawSocket::Fd(_) => BusMode::Fd,
        }
    }
}

fn io_err(e: std::io::Error) -> BusError {
    BusError::from_io(&e)
}

/// The kernel's `can_filter` for an [`IdFilter`]: the format flag is always compared.
fn kernel_filter(f: &IdFilter) -> CanFilter {
    let flag = if f.is_extended() { CAN_EFF_FLAG } else { 0 };
    CanFilter::new(f.id_bits() | flag, f.mask() | CAN_EFF_FLAG)
}

/// Our identifier from a kernel `can_id` word (flags in the top bits).
fn can_id(word: u32) -> Option<CanId> {
    if word & CAN_EFF_FLAG != 0 {
        CanId::extended(word & CAN_EFF_MASK).ok()
    } else {
        u16::try_from(word & CAN_SFF_MASK)
            .ok()
            .and_then(|raw| CanId::standard(raw).ok())
    }
}

/// The `embedded-can` identifier the socketcan crate builds frames from.
fn hal_id(id: CanId) -> Option<Id> {
    if id.is_extended() {
        ExtendedId::new(id.raw()).map(Id::Extended)
    } else {
        u16::try_from(id.raw())
            .ok()
            .and_then(StandardId::new)
            .map(Id::Standard)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_ids_convert_both_formats() {
        assert_eq!(can_id(0x181), CanId::standard(0x181).ok());
        assert_eq!(
            can_id(0x1234_5678 | CAN_EFF_FLAG),
            CanId::extended(0x1234_5678).ok()
        );
        let ext = CanId::extended(0x1FFF_FFFF).unwrap();
        assert_eq!(hal_id(ext), ExtendedId::new(0x1FFF_FFFF).map(Id::Extended));
    }

    #[test]
    fn kernel_filters_compare_the_format_flag() {
        let std = IdFilter::new(CanId::standard(0x180).unwrap(), 0x780);
        assert_eq!(
            kernel_filter(&std),
            CanFilter::new(0x180, 0x780 | CAN_EFF_FLAG)
        );
        let ext = IdFilter::exact(CanId::extended(0x42).unwrap());
        assert_eq!(
            kernel_filter(&ext),
            CanFilter::new(0x42 | CAN_EFF_FLAG, CAN_EFF_MASK | CAN_EFF_FLAG)
        );
    }

    #[test]
    fn opening_without_socketcan_is_a_typed_error() {
        // Host kernels without AF_CAN give Io(EAFNOSUPPORT); with SocketCAN, a missing
        // interface gives InterfaceDown. Either way: an error, not a panic.
        let err = SocketCanBus::open("sea-no-such0", BusMode::Fd).unwrap_err();
        assert!(
            matches!(err, BusError::InterfaceDown | BusError::Io(_)),
            "{err:?}"
        );
    }
}
