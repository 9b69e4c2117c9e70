//! Process data objects on the wire: a PDO is raw bytes on a PDO COB-ID; what the bytes mean
//! is the business of a [`PdoMap`](crate::pdo_map::PdoMap).

use crate::cob::{NodeId, PdoChannel};
use crate::frame::{CLASSIC_MAX_LEN, FD_LENGTHS, FD_MAX_LEN, FrameKind};

/// Up to 64 payload bytes of a PDO, stored inline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PdoPayload {
    bytes: [u8; FD_MAX_LEN],
    len: u8,
}

impl PdoPayload {
    /// A payload of up to 64 bytes; `None` if longer.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        if bytes.len() > FD_MAX_LEN {
            return None;
        }
        let mut b = [0u8; FD_MAX_LEN];
        for (dst, src) in b.iter_mut().zip(bytes) {
            *dst = *src;
        }
        Some(Self {
            bytes: b,
            len: bytes.len() as u8,
        })
    }

    /// A zeroed payload of `len` bytes (at most 64; longer is cut to 64).
    pub(crate) const fn zeroed(len: u8) -> Self {
        Self {
            bytes: [0; FD_MAX_LEN],
            len: if len as usize > FD_MAX_LEN {
                FD_MAX_LEN as u8
            } else {
                len
            },
        }
    }

    /// The bytes, all 64 (those past `len()` are zero).
    pub(crate) fn raw_mut(&mut self) -> &mut [u8; FD_MAX_LEN] {
        &mut self.bytes
    }

    /// The payload bytes.
    pub fn as_bytes(&self) -> &[u8] {
        let (head, _) = self.bytes.split_at(self.len as usize);
        head
    }

    /// Length in bytes.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the payload is empty.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A PDO frame: which PDO of which node, classic or FD, and its bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Pdo {
    channel: PdoChannel,
    node: NodeId,
    kind: FrameKind,
    payload: PdoPayload,
}

/// Why a PDO could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PdoFrameError {
    /// A classic PDO longer than 8 bytes.
    ClassicTooLong {
        /// The payload length.
        len: usize,
    },
    /// A CAN FD PDO whose length is not one of the FD lengths.
    InvalidFdLength {
        /// The payload length.
        len: usize,
    },
}

impl Pdo {
    /// A PDO; fails if the payload does not fit the frame kind.
    pub fn new(
        channel: PdoChannel,
        node: NodeId,
        kind: FrameKind,
        payload: PdoPayload,
    ) -> Result<Self, PdoFrameError> {
        let len = payload.len();
        match kind {
            FrameKind::Classic if len > CLASSIC_MAX_LEN => {
                return Err(PdoFrameError::ClassicTooLong { len });
            }
            FrameKind::Fd { .. } if !FD_LENGTHS.iter().any(|&l| l as usize == len) => {
                return Err(PdoFrameError::InvalidFdLength { len });
            }
            _ => {}
        }
        Ok(Self {
            channel,
            node,
            kind,
            payload,
        })
    }

    /// A PDO from parts whose length the caller has already checked against the kind.
    pub(crate) const fn from_checked_parts(
        channel: PdoChannel,
        node: NodeId,
        kind: FrameKind,
        payload: PdoPayload,
    ) -> Self {
        Self {
            channel,
            node,
            kind,
            payload,
        }
    }

    /// Which PDO (TPDO/RPDO 1–4).
    pub const fn channel(&self) -> PdoChannel {
        self.channel
    }

    /// The node it belongs to.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Classic or FD.
    pub const fn kind(&self) -> FrameKind {
        self.kind
    }

    /// The payload.
    pub const fn payload(&self) -> &PdoPayload {
        &self.payload
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cob::PdoNumber;

    #[test]
    fn length_must_fit_the_frame_kind() {
        let ch = PdoChannel::tpdo(PdoNumber::One);
        let node = NodeId::new(1).unwrap();
        let nine = PdoPayload::new(&[0; 9]).unwrap();
        assert_eq!(
            Pdo::new(ch, node, FrameKind::Classic, nine),
            Err(PdoFrameError::ClassicTooLong { len: 9 })
        );
        assert_eq!(
            Pdo::new(ch, node, FrameKind::Fd { brs: true }, nine),
            Err(PdoFrameError::InvalidFdLength { len: 9 })
        );
        let twelve = PdoPayload::new(&[0; 12]).unwrap();
        let pdo = Pdo::new(ch, node, FrameKind::Fd { brs: true }, twelve).unwrap();
        assert_eq!(pdo.payload().len(), 12);
        assert!(PdoPayload::new(&[0; 65]).is_none());
    }
}
