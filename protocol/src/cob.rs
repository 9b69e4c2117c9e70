//! COB-IDs of the CANopen predefined connection set (CiA 301 §7.3.5) and node ids.
//!
//! A COB-ID is an 11-bit identifier whose top four bits are the function code and whose low
//! seven bits are the node id. [`Cob::from_id`] classifies an identifier into one of the
//! functions this crate speaks; everything else (TIME, LSS, foreign traffic, 29-bit ids) is a
//! typed [`CobError`].

use crate::frame::CanId;

/// Highest node id of a CANopen network.
pub const NODE_ID_MAX: u8 = 127;

/// A CANopen node id, 1–127 (validated on construction).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

/// A node id outside 1–127.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidNodeId {
    /// The value that was given.
    pub raw: u8,
}

impl NodeId {
    /// A node id; fails outside 1–127.
    pub const fn new(raw: u8) -> Result<Self, InvalidNodeId> {
        if raw == 0 || raw > NODE_ID_MAX {
            Err(InvalidNodeId { raw })
        } else {
            Ok(Self(raw))
        }
    }

    /// The numeric node id (1–127).
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl TryFrom<u8> for NodeId {
    type Error = InvalidNodeId;

    fn try_from(raw: u8) -> Result<Self, Self::Error> {
        Self::new(raw)
    }
}

/// PDO number 1–4 of the predefined connection set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PdoNumber {
    /// PDO 1.
    One = 1,
    /// PDO 2.
    Two = 2,
    /// PDO 3.
    Three = 3,
    /// PDO 4.
    Four = 4,
}

impl PdoNumber {
    /// All four PDO numbers, in order.
    pub const ALL: [PdoNumber; 4] = [Self::One, Self::Two, Self::Three, Self::Four];

    /// The PDO number for 1–4, or `None`.
    pub const fn new(n: u8) -> Option<Self> {
        match n {
            1 => Some(Self::One),
            2 => Some(Self::Two),
            3 => Some(Self::Three),
            4 => Some(Self::Four),
            _ => None,
        }
    }

    /// The number, 1–4.
    pub const fn get(self) -> u8 {
        self as u8
    }
}

/// Direction of a PDO, named from the drive's side as CANopen does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PdoDirection {
    /// TPDO: transmitted by the drive (feedback, drive → daemon).
    Transmit,
    /// RPDO: received by the drive (commands, daemon → drive).
    Receive,
}

/// Which PDO: direction and number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PdoChannel {
    /// TPDO or RPDO.
    pub direction: PdoDirection,
    /// 1–4.
    pub number: PdoNumber,
}

impl PdoChannel {
    /// TPDO `number` (drive → daemon).
    pub const fn tpdo(number: PdoNumber) -> Self {
        Self {
            direction: PdoDirection::Transmit,
            number,
        }
    }

    /// RPDO `number` (daemon → drive).
    pub const fn rpdo(number: PdoNumber) -> Self {
        Self {
            direction: PdoDirection::Receive,
            number,
        }
    }

    /// The COB-ID base (function code << 7) of this PDO.
    pub const fn base(self) -> u16 {
        // TPDOn = 0x180 + (n-1)·0x100, RPDOn = 0x200 + (n-1)·0x100.
        let step = (self.number.get() as u16 - 1) * 0x100;
        match self.direction {
            PdoDirection::Transmit => 0x180 + step,
            PdoDirection::Receive => 0x200 + step,
        }
    }
}

/// COB-ID of the NMT master's node control command.
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// COB-ID base of EMCY (+ node id).
pub const COB_EMCY_BASE: u16 = 0x080;
/// COB-ID base of SDO server → client responses (+ node id).
pub const COB_SDO_TX_BASE: u16 = 0x580;
/// COB-ID base of SDO client → server requests (+ node id).
pub const COB_SDO_RX_BASE: u16 = 0x600;
/// COB-ID base of heartbeat / boot-up (+ node id).
pub const COB_HEARTBEAT_BASE: u16 = 0x700;

/// A classified COB-ID: the CANopen function and, where it has one, the node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cob {
    /// NMT node control, 0x000.
    Nmt,
    /// SYNC, 0x080.
    Sync,
    /// Emergency from a node, 0x080 + node.
    Emcy(NodeId),
    /// A PDO of a node: TPDO1–4 0x180/0x280/0x380/0x480 + node, RPDO1–4
    /// 0x200/0x300/0x400/0x500 + node.
    Pdo(PdoChannel, NodeId),
    /// SDO server → client (the drive's answer), 0x580 + node.
    SdoTx(NodeId),
    /// SDO client → server (a request to the drive), 0x600 + node.
    SdoRx(NodeId),
    /// Heartbeat / boot-up of a node, 0x700 + node.
    Heartbeat(NodeId),
}

/// Why an identifier is not a COB-ID this crate speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CobError {
    /// A 29-bit identifier: CANopen uses 11-bit identifiers only.
    ExtendedId {
        /// The identifier.
        raw: u32,
    },
    /// An 11-bit identifier outside the supported subset of the predefined connection set
    /// (for example TIME 0x100, LSS 0x7E4/0x7E5, or a function code with node id 0).
    Unknown {
        /// The identifier.
        raw: u16,
    },
}

impl Cob {
    /// Classifies an identifier.
    pub const fn from_id(id: CanId) -> Result<Self, CobError> {
        if id.is_extended() {
            return Err(CobError::ExtendedId { raw: id.raw() });
        }
        let raw = (id.raw() & 0x7FF) as u16;
        let function = raw >> 7;
        let node = match NodeId::new((raw & 0x7F) as u8) {
            Ok(node) => node,
            Err(_) => {
                // Node bits 0: only NMT and SYNC are defined.
                return match raw {
                    COB_NMT => Ok(Self::Nmt),
                    COB_SYNC => Ok(Self::Sync),
                    _ => Err(CobError::Unknown { raw }),
                };
            }
        };
        let cob = match function {
            0x1 => Self::Emcy(node),
            0x3 => Self::Pdo(PdoChannel::tpdo(PdoNumber::One), node),
            0x4 => Self::Pdo(PdoChannel::rpdo(PdoNumber::One), node),
            0x5 => Self::Pdo(PdoChannel::tpdo(PdoNumber::Two), node),
            0x6 => Self::Pdo(PdoChannel::rpdo(PdoNumber::Two), node),
            0x7 => Self::Pdo(PdoChannel::tpdo(PdoNumber::Three), node),
            0x8 => Self::Pdo(PdoChannel::rpdo(PdoNumber::Three), node),
            0x9 => Self::Pdo(PdoChannel::tpdo(PdoNumber::Four), node),
            0xA => Self::Pdo(PdoChannel::rpdo(PdoNumber::Four), node),
            0xB => Self::SdoTx(node),
            0xC => Self::SdoRx(node),
            0xE => Self::Heartbeat(node),
            _ => return Err(CobError::Unknown { raw }),
        };
        Ok(cob)
    }

    /// The 11-bit COB-ID value.
    pub const fn raw(self) -> u16 {
        match self {
            Self::Nmt => COB_NMT,
            Self::Sync => COB_SYNC,
            Self::Emcy(n) => COB_EMCY_BASE + n.get() as u16,
            Self::Pdo(ch, n) => ch.base() + n.get() as u16,
            Self::SdoTx(n) => COB_SDO_TX_BASE + n.get() as u16,
            Self::SdoRx(n) => COB_SDO_RX_BASE + n.get() as u16,
            Self::Heartbeat(n) => COB_HEARTBEAT_BASE + n.get() as u16,
        }
    }

    /// The identifier of this COB-ID.
    pub const fn id(self) -> CanId {
        // Every COB-ID above is at most 0x500 + 127 or 0x700 + 127 < 0x800.
        CanId::standard_masked(self.raw())
    }

    /// The node this COB-ID belongs to, if any (NMT and SYNC have none).
    pub const fn node(self) -> Option<NodeId> {
        match self {
            Self::Nmt | Self::Sync => None,
            Self::Emcy(n)
            | Self::Pdo(_, n)
            | Self::SdoTx(n)
            | Self::SdoRx(n)
            | Self::Heartbeat(n) => Some(n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }

    #[test]
    fn node_ids_are_1_to_127() {
        assert_eq!(NodeId::new(0), Err(InvalidNodeId { raw: 0 }));
        assert_eq!(NodeId::new(1).map(NodeId::get), Ok(1));
        assert_eq!(NodeId::new(127).map(NodeId::get), Ok(127));
        assert_eq!(NodeId::new(128), Err(InvalidNodeId { raw: 128 }));
    }

    #[test]
    fn predefined_connection_set_ids() {
        let n = node(1);
        let cases = [
            (Cob::Nmt, 0x000),
            (Cob::Sync, 0x080),
            (Cob::Emcy(n), 0x081),
            (Cob::Pdo(PdoChannel::tpdo(PdoNumber::One), n), 0x181),
            (Cob::Pdo(PdoChannel::rpdo(PdoNumber::One), n), 0x201),
            (Cob::Pdo(PdoChannel::tpdo(PdoNumber::Two), n), 0x281),
            (Cob::Pdo(PdoChannel::rpdo(PdoNumber::Two), n), 0x301),
            (Cob::Pdo(PdoChannel::tpdo(PdoNumber::Three), n), 0x381),
            (Cob::Pdo(PdoChannel::rpdo(PdoNumber::Three), n), 0x401),
            (Cob::Pdo(PdoChannel::tpdo(PdoNumber::Four), n), 0x481),
            (Cob::Pdo(PdoChannel::rpdo(PdoNumber::Four), n), 0x501),
            (Cob::SdoTx(n), 0x581),
            (Cob::SdoRx(n), 0x601),
            (Cob::Heartbeat(n), 0x701),
        ];
        for (cob, raw) in cases {
            assert_eq!(cob.raw(), raw, "{cob:?}");
            assert_eq!(Cob::from_id(CanId::standard(raw).unwrap()), Ok(cob));
        }
    }

    #[test]
    fn every_standard_id_classifies_consistently() {
        let mut known = 0;
        for raw in 0..=0x7FFu16 {
            match Cob::from_id(CanId::standard(raw).unwrap()) {
                Ok(cob) => {
                    known += 1;
                    assert_eq!(cob.raw(), raw);
                    assert_eq!(cob.id().raw(), raw as u32);
                }
                Err(e) => assert_eq!(e, CobError::Unknown { raw }),
            }
        }
        // NMT + SYNC + 12 node functions × 127 nodes.
        assert_eq!(known, 2 + 12 * 127);
    }

    #[test]
    fn unsupported_and_extended_ids_are_errors() {
        for raw in [0x100u16, 0x101, 0x180, 0x7E4, 0x7E5, 0x680, 0x6FF, 0x700] {
            assert_eq!(
                Cob::from_id(CanId::standard(raw).unwrap()),
                Err(CobError::Unknown { raw })
            );
        }
        assert_eq!(
            Cob::from_id(CanId::extended(0x181).unwrap()),
            Err(CobError::ExtendedId { raw: 0x181 })
        );
    }
}
