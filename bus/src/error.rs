//! The one error type of every bus operation.

use core::fmt;

use nix::errno::Errno;

/// Why a bus operation did not complete. `Copy`, so the RT loop can match and count it
/// without allocation (the `embedded-can` `ErrorKind` style).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BusError {
    /// Nothing to receive (yet): the receive queue is empty, or the deadline passed.
    WouldBlock,
    /// The transmit queue has no room for the frame; it was not sent (`ENOBUFS`/`EAGAIN`).
    TxQueueFull,
    /// The controller is bus-off and does not transmit until it is restarted.
    BusOff,
    /// The network interface is down or gone (`ENETDOWN`, `ENXIO`, `ENODEV`).
    InterfaceDown,
    /// The frame cannot be carried by this endpoint: a CAN FD frame on a classic socket or
    /// on an interface without the CAN FD MTU.
    FrameNotSupported,
    /// Any other operating-system error, with its raw `errno`.
    Io(i32),
}

impl BusError {
    /// Classifies an `errno` from a CAN socket call.
    pub(crate) fn from_errno(errno: i32) -> Self {
        match Errno::from_raw(errno) {
            Errno::EAGAIN => Self::WouldBlock,
            Errno::ENOBUFS => Self::TxQueueFull,
            Errno::ENETDOWN | Errno::ENXIO | Errno::ENODEV => Self::InterfaceDown,
            _ => Self::Io(errno),
        }
    }

    /// Classifies an [`std::io::Error`]; one without an `errno` becomes `Io(EIO)`.
    pub(crate) fn from_io(err: &std::io::Error) -> Self {
        Self::from_errno(err.raw_os_error().unwrap_or(Errno::EIO as i32))
    }
}

impl fmt::Display for BusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::WouldBlock => f.write_str("no frame available"),
            Self::TxQueueFull => f.write_str("CAN transmit queue full"),
            Self::BusOff => f.write_str("CAN controller is bus-off"),
            Self::InterfaceDown => f.write_str("CAN interface is down or missing"),
            Self::FrameNotSupported => {
                f.write_str("frame not supported by this endpoint (CAN FD on a classic bus)")
            }
            Self::Io(errno) if errno == Errno::EAFNOSUPPORT as i32 => write!(
                f,
                "the kernel has no SocketCAN support (AF_CAN missing, errno {errno})"
            ),
            Self::Io(errno) => write!(
                f,
                "CAN I/O error: {} (errno {errno})",
                Errno::from_raw(errno).desc()
            ),
        }
    }
}

impl std::error::Error for BusError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errnos_map_to_typed_kinds() {
        assert_eq!(
            BusError::from_errno(Errno::EAGAIN as i32),
            BusError::WouldBlock
        );
        assert_eq!(
            BusError::from_errno(Errno::ENOBUFS as i32),
            BusError::TxQueueFull
        );
        for down in [Errno::ENETDOWN, Errno::ENXIO, Errno::ENODEV] {
            assert_eq!(BusError::from_errno(down as i32), BusError::InterfaceDown);
        }
        assert_eq!(
            BusError::from_errno(Errno::EPERM as i32),
            BusError::Io(Errno::EPERM as i32)
        );
    }

    #[test]
    fn io_errors_without_errno_become_eio() {
        let err = std::io::Error::from(std::io::ErrorKind::WriteZero);
        assert_eq!(BusError::from_io(&err), BusError::Io(Errno::EIO as i32));
    }

    #[test]
    fn display_names_missing_af_can() {
        let text = BusError::Io(Errno::EAFNOSUPPORT as i32).to_string();
        assert!(text.contains("AF_CAN"), "{text}");
    }
}
