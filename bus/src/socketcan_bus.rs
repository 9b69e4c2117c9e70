//! [`CanBus`] on a Linux SocketCAN raw socket (real controllers and vcan).

use std::io::IoSliceMut;
use std::os::fd::{AsFd, AsRawFd};
use std::time::Instant;

use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::socket::{ControlMessageOwned, MsgFlags, getsockopt, recvmsg, setsockopt, sockopt};
use nix::sys::time::TimeSpec;
use sea_protocol::frame::{CanId, Frame, FrameKind};
use socketcan::frame::{AsPtr, CanAnyFrame, CanDataFrame, CanFdFrame};
use socketcan::id::{
    CAN_EFF_FLAG, CAN_EFF_MASK, CAN_ERR_FLAG, CAN_ERR_MASK, CAN_RTR_FLAG, CAN_SFF_MASK, CANFD_BRS,
    FdFlags,
};
use socketcan::socket::{CAN_MTU, CANFD_MTU};
use socketcan::{
    CanFdSocket, CanFilter, CanSocket, EmbeddedFrame, ExtendedId, Id, Socket, SocketOptions,
    StandardId,
};

use crate::filter::IdFilter;
use crate::status::bump;
use crate::{BusError, BusMode, BusStatus, CanBus, MAX_READS_PER_CALL};

/// A non-blocking SocketCAN raw socket bound to one interface.
///
/// Opened with every controller error class enabled (`CAN_RAW_ERR_FILTER`), so error frames
/// are decoded into [`CanBus::status`] and never returned as data; with the kernel's
/// defaults otherwise: other sockets on the same host see our frames (`CAN_RAW_LOOPBACK`),
/// we do not see our own (`CAN_RAW_RECV_OWN_MSGS` off), every identifier is accepted until
/// [`CanBus::set_filters`] is called.
///
/// Bus state comes from error frames, which are read on the receive path: keep receiving
/// (every cycle) for [`CanBus::status`] to stay current. It is advisory: `send` hands every
/// frame to the kernel whatever the state says (an error frame can be forged by any local
/// process; a really bus-off controller makes the kernel refuse frames). The kernel reports an interface
/// going down to a receiver once (`ENETDOWN` → [`BusError::InterfaceDown`]), later receives
/// just find nothing; `send` reports it every time.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: RawSocket,
    status: BusStatus,
    /// The socket's cumulative drop count (`SO_RXQ_OVFL`) as last reported.
    socket_drops: u32,
}

/// Room for the `SO_RXQ_OVFL` control message (`CMSG_SPACE(4)` is 24 bytes on 64-bit
/// Linux), aligned as `struct cmsghdr` requires.
#[repr(C, align(8))]
struct ControlBuffer([u8; 64]);

/// Offset of the payload in `struct can_frame` and `struct canfd_frame`.
const DATA_OFFSET: usize = 8;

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

/// How reading until a data frame ended.
enum Drained {
    Frame(Frame),
    /// The queue is empty.
    Empty,
    /// Stopped at the read cap or the deadline with frames possibly still queued (counted
    /// in [`BusStatus::receive_cut_offs`]).
    CutOff,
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
        // Have the kernel attach its count of frames dropped on this socket's full receive
        // queue to every frame it delivers, so losses are counted, not silent.
        setsockopt(&socket.as_fd(), sockopt::RxqOvfl, &1)
            .map_err(|e| BusError::from_errno(e as i32))?;
        Ok(Self {
            socket,
            status: BusStatus::default(),
            socket_drops: 0,
        })
    }

    /// Asks the kernel for a receive queue of `bytes` (`SO_RCVBUFFORCE` when the process may,
    /// else `SO_RCVBUF`, which the kernel caps at `net.core.rmem_max`) and returns the size
    /// it granted. The kernel counts each frame's whole buffer (several hundred bytes), not
    /// its 16 or 72 bytes, against this. A setup call.
    pub fn set_rx_queue_bytes(&mut self, bytes: usize) -> Result<usize, BusError> {
        let fd = self.socket.as_fd();
        if setsockopt(&fd, sockopt::RcvBufForce, &bytes).is_err() {
            setsockopt(&fd, sockopt::RcvBuf, &bytes).map_err(|e| BusError::from_errno(e as i32))?;
        }
        getsockopt(&fd, sockopt::RcvBuf).map_err(|e| BusError::from_errno(e as i32))
    }

    /// Reads one frame from the socket without waiting (`recvmsg(2)`, for the drop count).
    fn read_once(&mut self) -> Result<Received, BusError> {
        let mut raw = [0u8; CANFD_MTU];
        let mut control = ControlBuffer([0; 64]);
        let mut drops = None;
        let bytes = {
            let mut iov = [IoSliceMut::new(&mut raw)];
            let msg = match recvmsg::<()>(
                self.socket.as_fd().as_raw_fd(),
                &mut iov,
                Some(&mut control.0),
                MsgFlags::MSG_DONTWAIT,
            ) {
                Ok(msg) => msg,
                Err(Errno::EINTR) => return Ok(Received::Consumed),
                Err(e) => return Err(BusError::from_errno(e as i32)),
            };
            if let Ok(cmsgs) = msg.cmsgs() {
                for cmsg in cmsgs {
                    if let ControlMessageOwned::RxqOvfl(n) = cmsg {
                        drops = Some(n);
                    }
                }
            }
            msg.bytes
        };
        if let Some(total) = drops {
            let new = total.wrapping_sub(self.socket_drops);
            self.socket_drops = total;
            self.status.rx_overflows = self.status.rx_overflows.saturating_add(u64::from(new));
        }
        Ok(decode(&raw, bytes, &mut self.status))
    }

    /// Reads until a data frame, an empty queue, or a cut-off: `reads` (the frames this
    /// call has read so far) reaching [`MAX_READS_PER_CALL`], or `deadline` having passed
    /// when a frame that is not data was read. A cut-off is counted.
    fn drain_until_data(
        &mut self,
        reads: &mut usize,
        deadline: Option<Instant>,
    ) -> Result<Drained, BusError> {
        while *reads < MAX_READS_PER_CALL {
            let received = match self.read_once() {
                Ok(r) => r,
                Err(BusError::WouldBlock) => return Ok(Drained::Empty),
                Err(e) => return Err(e),
            };
            *reads += 1;
            match received {
                Received::Data(frame) => return Ok(Drained::Frame(frame)),
                Received::Consumed if deadline.is_some_and(|d| Instant::now() >= d) => break,
                Received::Consumed => {}
            }
        }
        bump(&mut self.status.receive_cut_offs);
        Ok(Drained::CutOff)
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
        // Every frame goes to the kernel whatever the error frames said: they are what a
        // controller reports, but any local process with a raw socket can forge one, and a
        // sender that believed a forged bus-off would fall silent (issue 13 finding 1). A
        // really bus-off controller refuses frames itself (a full queue, ENOBUFS).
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
        match self.drain_until_data(&mut 0, None)? {
            Drained::Frame(frame) => Ok(frame),
            Drained::Empty | Drained::CutOff => Err(BusError::WouldBlock),
        }
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Frame, BusError> {
        // Bounded: the reads of all passes together stop at MAX_READS_PER_CALL, and a pass
        // that found the queue empty returns once the deadline has passed or sleeps until
        // the socket is readable or the deadline passes.
        let mut reads = 0;
        // A deadline already past when called: like try_recv (the cap alone), so a few
        // error frames do not hide data frames queued behind them.
        let cut_at = (Instant::now() < deadline).then_some(deadline);
        loop {
            match self.drain_until_data(&mut reads, cut_at)? {
                Drained::Frame(frame) => return Ok(frame),
                Drained::CutOff => return Err(BusError::WouldBlock),
                Drained::Empty => {}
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

/// Turns the `can_frame`/`canfd_frame` bytes the kernel delivered (`bytes` of them) into a
/// [`Frame`]; folds an error frame into `status`; counts a frame that cannot be represented
/// (remote, bad length) in [`BusStatus::skipped_frames`].
fn decode(raw: &[u8; CANFD_MTU], bytes: usize, status: &mut BusStatus) -> Received {
    let word = u32::from_ne_bytes([raw[0], raw[1], raw[2], raw[3]]);
    let len = usize::from(raw[4]);
    let fd_flags = raw[5];
    if word & CAN_ERR_FLAG != 0 {
        let mut data = [0u8; 8];
        data.copy_from_slice(&raw[DATA_OFFSET..DATA_OFFSET + 8]);
        status.apply_error_frame(word & CAN_ERR_MASK, &data);
        return Received::Consumed;
    }
    let payload = raw.get(DATA_OFFSET..DATA_OFFSET + len);
    let frame = match (bytes, can_id(word), payload) {
        _ if word & CAN_RTR_FLAG != 0 => None,
        (CAN_MTU, Some(id), Some(data)) => Frame::classic(id, data).ok(),
        (CANFD_MTU, Some(id), Some(data)) => {
            Frame::fd(id, data, fd_flags & CANFD_BRS as u8 != 0).ok()
        }
        // Neither CAN_MTU nor CANFD_MTU bytes, or a length past the buffer: not a frame.
        _ => None,
    };
    match frame {
        Some(frame) => Received::Data(frame),
        None => {
            bump(&mut status.skipped_frames);
            Received::Consumed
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

    /// A `can_frame` / `canfd_frame` as the kernel lays it out.
    fn kernel_frame(word: u32, len: u8, flags: u8, data: &[u8]) -> [u8; CANFD_MTU] {
        let mut raw = [0u8; CANFD_MTU];
        raw[..4].copy_from_slice(&word.to_ne_bytes());
        raw[4] = len;
        raw[5] = flags;
        raw[DATA_OFFSET..DATA_OFFSET + data.len()].copy_from_slice(data);
        raw
    }

    fn decoded(raw: &[u8; CANFD_MTU], bytes: usize, status: &mut BusStatus) -> Option<Frame> {
        match decode(raw, bytes, status) {
            Received::Data(frame) => Some(frame),
            Received::Consumed => None,
        }
    }

    #[test]
    fn kernel_frames_decode_to_frames() {
        let mut status = BusStatus::default();
        let classic = kernel_frame(0x181, 3, 0, &[1, 2, 3]);
        assert_eq!(
            decoded(&classic, CAN_MTU, &mut status),
            Frame::classic(CanId::standard(0x181).unwrap(), &[1, 2, 3]).ok()
        );
        let fd = kernel_frame(0x42 | CAN_EFF_FLAG, 12, CANFD_BRS as u8 | 0x04, &[9; 12]);
        assert_eq!(
            decoded(&fd, CANFD_MTU, &mut status),
            Frame::fd(CanId::extended(0x42).unwrap(), &[9; 12], true).ok()
        );
        assert_eq!(status, BusStatus::default());
    }

    #[test]
    fn unrepresentable_kernel_frames_are_counted_and_skipped() {
        let mut status = BusStatus::default();
        let rtr = kernel_frame(0x181 | CAN_RTR_FLAG, 8, 0, &[]);
        let classic_too_long = kernel_frame(0x181, 9, 0, &[0; 9]);
        let fd_bad_length = kernel_frame(0x181, 13, 0, &[0; 13]);
        let odd_size = kernel_frame(0x181, 1, 0, &[0]);
        assert_eq!(decoded(&rtr, CAN_MTU, &mut status), None);
        assert_eq!(decoded(&classic_too_long, CAN_MTU, &mut status), None);
        assert_eq!(decoded(&fd_bad_length, CANFD_MTU, &mut status), None);
        assert_eq!(decoded(&odd_size, 20, &mut status), None);
        let past_buffer = kernel_frame(0x181, 255, 0, &[]);
        assert_eq!(decoded(&past_buffer, CANFD_MTU, &mut status), None);
        assert_eq!(status.skipped_frames, 5);
        assert_eq!(status.error_frames, 0);
    }

    #[test]
    fn kernel_error_frames_fold_into_status() {
        let mut status = BusStatus::default();
        // CAN_ERR_BUSOFF, as a controller driver sends it.
        let bus_off = kernel_frame(CAN_ERR_FLAG | 0x040, 8, 0, &[0; 8]);
        assert_eq!(decoded(&bus_off, CAN_MTU, &mut status), None);
        assert_eq!(status.state, crate::BusState::BusOff);
        assert_eq!((status.error_frames, status.skipped_frames), (1, 0));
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
