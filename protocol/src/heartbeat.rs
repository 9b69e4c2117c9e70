//! Heartbeat and boot-up (COB-ID 0x700 + node, CiA 301 §7.2.8.3.2): one byte, the NMT state
//! of the producer. Bit 7 is the node-guarding toggle bit, reserved (0) in heartbeats.

/// The NMT state a heartbeat reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// 0x00: boot-up message, sent once after initialisation.
    BootUp = 0x00,
    /// 0x04: stopped.
    Stopped = 0x04,
    /// 0x05: operational (PDOs flow).
    Operational = 0x05,
    /// 0x7F: pre-operational (SDO only).
    PreOperational = 0x7F,
}

impl NmtState {
    /// All states.
    pub const ALL: [Self; 4] = [
        Self::BootUp,
        Self::Stopped,
        Self::Operational,
        Self::PreOperational,
    ];

    /// The state for a raw byte, or `None`.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0x00 => Some(Self::BootUp),
            0x04 => Some(Self::Stopped),
            0x05 => Some(Self::Operational),
            0x7F => Some(Self::PreOperational),
            _ => None,
        }
    }

    /// The raw byte.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// Why a heartbeat frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeartbeatError {
    /// A heartbeat carries exactly 1 byte.
    WrongLength {
        /// The length received.
        len: usize,
    },
    /// Bit 7 (the node-guarding toggle bit) is set.
    ToggleBitSet {
        /// The byte received.
        raw: u8,
    },
    /// Not one of 0x00, 0x04, 0x05, 0x7F.
    UnknownState {
        /// The byte received.
        raw: u8,
    },
}

/// Decodes the payload of a frame with COB-ID 0x700 + node.
pub fn decode(data: &[u8]) -> Result<NmtState, HeartbeatError> {
    let &[raw] = data else {
        return Err(HeartbeatError::WrongLength { len: data.len() });
    };
    if raw & 0x80 != 0 {
        return Err(HeartbeatError::ToggleBitSet { raw });
    }
    NmtState::from_raw(raw).ok_or(HeartbeatError::UnknownState { raw })
}

/// The one payload byte.
pub const fn encode(state: NmtState) -> [u8; 1] {
    [state.raw()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_round_trip() {
        for state in NmtState::ALL {
            assert_eq!(decode(&encode(state)), Ok(state));
        }
        assert_eq!(decode(&[0x05]), Ok(NmtState::Operational));
        assert_eq!(decode(&[0x7F]), Ok(NmtState::PreOperational));
    }

    #[test]
    fn bad_heartbeats_are_rejected() {
        assert_eq!(decode(&[]), Err(HeartbeatError::WrongLength { len: 0 }));
        assert_eq!(decode(&[5, 0]), Err(HeartbeatError::WrongLength { len: 2 }));
        assert_eq!(
            decode(&[0x85]),
            Err(HeartbeatError::ToggleBitSet { raw: 0x85 })
        );
        assert_eq!(
            decode(&[0x01]),
            Err(HeartbeatError::UnknownState { raw: 0x01 })
        );
    }
}
