//! CAN frames as the protocol sees them: an identifier and a classic (≤ 8 bytes) or CAN FD
//! (≤ 64 bytes, one of the FD lengths) payload, stored inline so a frame is `Copy` and needs
//! no allocation.

/// Largest payload of a classic CAN data frame, in bytes.
pub const CLASSIC_MAX_LEN: usize = 8;
/// Largest payload of a CAN FD data frame, in bytes.
pub const FD_MAX_LEN: usize = 64;
/// The payload lengths a CAN FD frame can carry (its DLC codes 0–15).
pub const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
/// Largest 11-bit (standard) identifier.
pub const STANDARD_ID_MAX: u32 = 0x7FF;
/// Largest 29-bit (extended) identifier.
pub const EXTENDED_ID_MAX: u32 = 0x1FFF_FFFF;

/// Why a frame could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// The identifier does not fit its format (11 or 29 bits).
    IdOutOfRange {
        /// The identifier that was given.
        raw: u32,
        /// Whether it was meant as a 29-bit identifier.
        extended: bool,
    },
    /// The payload is longer than the frame kind allows.
    PayloadTooLong {
        /// The payload length that was given.
        len: usize,
        /// The maximum for this frame kind.
        max: usize,
    },
    /// A CAN FD payload whose length is not one of [`FD_LENGTHS`].
    InvalidFdLength {
        /// The payload length that was given.
        len: usize,
    },
}

/// A CAN identifier: 11-bit standard (all of CANopen) or 29-bit extended (foreign traffic
/// a bus may carry; the CANopen decoder rejects it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanId {
    raw: u32,
    extended: bool,
}

impl CanId {
    /// An 11-bit identifier; fails above [`STANDARD_ID_MAX`].
    pub const fn standard(raw: u16) -> Result<Self, FrameError> {
        if raw as u32 > STANDARD_ID_MAX {
            return Err(FrameError::IdOutOfRange {
                raw: raw as u32,
                extended: false,
            });
        }
        Ok(Self {
            raw: raw as u32,
            extended: false,
        })
    }

    /// A 29-bit identifier; fails above [`EXTENDED_ID_MAX`].
    pub const fn extended(raw: u32) -> Result<Self, FrameError> {
        if raw > EXTENDED_ID_MAX {
            return Err(FrameError::IdOutOfRange {
                raw,
                extended: true,
            });
        }
        Ok(Self {
            raw,
            extended: true,
        })
    }

    /// An 11-bit identifier from a value the caller knows fits (bits above 11 are dropped),
    /// for COB-IDs built from validated parts.
    pub(crate) const fn standard_masked(raw: u16) -> Self {
        Self {
            raw: (raw as u32) & STANDARD_ID_MAX,
            extended: false,
        }
    }

    /// The identifier's numeric value.
    pub const fn raw(self) -> u32 {
        self.raw
    }

    /// Whether this is a 29-bit identifier.
    pub const fn is_extended(self) -> bool {
        self.extended
    }
}

/// Classic CAN or CAN FD, with FD's bit-rate-switch flag.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// Classic CAN 2.0 data frame, up to 8 bytes.
    Classic,
    /// CAN FD data frame, up to 64 bytes.
    Fd {
        /// Bit rate switch: the data phase runs at the data bit rate.
        brs: bool,
    },
}

/// A CAN data frame with its payload stored inline.
///
/// Invariants (enforced by the constructors): a classic payload is at most 8 bytes, an FD
/// payload has one of the [`FD_LENGTHS`], and bytes past `len` are zero (so equality of two
/// frames is equality of what is on the wire).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    id: CanId,
    kind: FrameKind,
    len: u8,
    data: [u8; FD_MAX_LEN],
}

impl Frame {
    /// A classic CAN frame; fails if `payload` is longer than 8 bytes.
    pub fn classic(id: CanId, payload: &[u8]) -> Result<Self, FrameError> {
        if payload.len() > CLASSIC_MAX_LEN {
            return Err(FrameError::PayloadTooLong {
                len: payload.len(),
                max: CLASSIC_MAX_LEN,
            });
        }
        Ok(Self::with_payload(id, FrameKind::Classic, payload))
    }

    /// A CAN FD frame; fails if `payload`'s length is not one of [`FD_LENGTHS`].
    pub fn fd(id: CanId, payload: &[u8], brs: bool) -> Result<Self, FrameError> {
        if payload.len() > FD_MAX_LEN {
            return Err(FrameError::PayloadTooLong {
                len: payload.len(),
                max: FD_MAX_LEN,
            });
        }
        if !FD_LENGTHS.iter().any(|&l| l as usize == payload.len()) {
            return Err(FrameError::InvalidFdLength { len: payload.len() });
        }
        Ok(Self::with_payload(id, FrameKind::Fd { brs }, payload))
    }

    /// A CAN FD frame whose payload is zero-padded up to the next valid FD length.
    pub fn fd_padded(id: CanId, payload: &[u8], brs: bool) -> Result<Self, FrameError> {
        let len = fd_length_at_least(payload.len()).ok_or(FrameError::PayloadTooLong {
            len: payload.len(),
            max: FD_MAX_LEN,
        })?;
        let mut frame = Self::with_payload(id, FrameKind::Fd { brs }, payload);
        frame.len = len;
        Ok(frame)
    }

    /// Builds a frame without checking the length against the kind. Total: a payload longer
    /// than 64 bytes is cut to 64. Crate callers pass lengths they have already validated.
    pub(crate) fn with_payload(id: CanId, kind: FrameKind, payload: &[u8]) -> Self {
        let len = if payload.len() < FD_MAX_LEN {
            payload.len()
        } else {
            FD_MAX_LEN
        };
        let mut data = [0u8; FD_MAX_LEN];
        let (head, _) = data.split_at_mut(len);
        let (src, _) = payload.split_at(len);
        head.copy_from_slice(src);
        Self {
            id,
            kind,
            len: len as u8,
            data,
        }
    }

    /// The frame's identifier.
    pub const fn id(&self) -> CanId {
        self.id
    }

    /// Classic or FD.
    pub const fn kind(&self) -> FrameKind {
        self.kind
    }

    /// Whether this is a CAN FD frame.
    pub const fn is_fd(&self) -> bool {
        matches!(self.kind, FrameKind::Fd { .. })
    }

    /// The payload, exactly `len` bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The payload length in bytes.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the payload is empty.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The smallest valid CAN FD payload length that holds `len` bytes, if any.
pub fn fd_length_at_least(len: usize) -> Option<u8> {
    FD_LENGTHS.iter().copied().find(|&l| l as usize >= len)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(raw: u16) -> CanId {
        CanId::standard(raw).unwrap()
    }

    #[test]
    fn identifiers_are_range_checked() {
        assert!(CanId::standard(0x7FF).is_ok());
        assert_eq!(
            CanId::standard(0x800),
            Err(FrameError::IdOutOfRange {
                raw: 0x800,
                extended: false
            })
        );
        assert!(CanId::extended(EXTENDED_ID_MAX).is_ok());
        assert!(CanId::extended(EXTENDED_ID_MAX + 1).is_err());
    }

    #[test]
    fn classic_frames_hold_at_most_eight_bytes() {
        let f = Frame::classic(id(0x181), &[1, 2, 3]).unwrap();
        assert_eq!(f.data(), &[1, 2, 3]);
        assert!(!f.is_fd());
        assert_eq!(
            Frame::classic(id(0x181), &[0; 9]),
            Err(FrameError::PayloadTooLong { len: 9, max: 8 })
        );
    }

    #[test]
    fn fd_frames_take_only_fd_lengths() {
        for len in 0..=FD_MAX_LEN {
            let valid = FD_LENGTHS.contains(&(len as u8));
            assert_eq!(
                Frame::fd(id(1), &[0xAA; 64][..len], true).is_ok(),
                valid,
                "{len}"
            );
        }
        assert_eq!(
            Frame::fd(id(1), &[0; 65], false),
            Err(FrameError::PayloadTooLong { len: 65, max: 64 })
        );
    }

    #[test]
    fn fd_padding_rounds_up_with_zeros() {
        let f = Frame::fd_padded(id(1), &[7; 9], false).unwrap();
        assert_eq!(f.len(), 12);
        assert_eq!(&f.data()[9..], &[0, 0, 0]);
        assert_eq!(fd_length_at_least(49), Some(64));
        assert_eq!(fd_length_at_least(65), None);
    }
}
