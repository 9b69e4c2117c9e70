//! NMT node control (COB-ID 0x000, CiA 301 §7.2.8.3.1): two bytes, the command specifier and
//! the addressed node (0 = all nodes).

use crate::cob::NodeId;

/// The NMT command specifier (byte 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NmtCommandSpecifier {
    /// 0x01: start remote node (→ operational).
    Start = 0x01,
    /// 0x02: stop remote node (→ stopped).
    Stop = 0x02,
    /// 0x80: enter pre-operational.
    EnterPreOperational = 0x80,
    /// 0x81: reset node (application and communication).
    ResetNode = 0x81,
    /// 0x82: reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommandSpecifier {
    /// All command specifiers.
    pub const ALL: [Self; 5] = [
        Self::Start,
        Self::Stop,
        Self::EnterPreOperational,
        Self::ResetNode,
        Self::ResetCommunication,
    ];

    /// The specifier for a raw byte, or `None` for an undefined one.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0x01 => Some(Self::Start),
            0x02 => Some(Self::Stop),
            0x80 => Some(Self::EnterPreOperational),
            0x81 => Some(Self::ResetNode),
            0x82 => Some(Self::ResetCommunication),
            _ => None,
        }
    }

    /// The raw byte.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// Which nodes an NMT command addresses (byte 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NmtTarget {
    /// Node id 0: every node on the bus.
    All,
    /// One node.
    Node(NodeId),
}

impl NmtTarget {
    /// The raw byte (0 for all nodes).
    pub const fn raw(self) -> u8 {
        match self {
            Self::All => 0,
            Self::Node(n) => n.get(),
        }
    }

    /// Whether a node with id `node` obeys this command.
    pub fn addresses(self, node: NodeId) -> bool {
        match self {
            Self::All => true,
            Self::Node(n) => n == node,
        }
    }
}

/// An NMT node-control command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NmtCommand {
    /// What to do.
    pub specifier: NmtCommandSpecifier,
    /// To whom.
    pub target: NmtTarget,
}

/// Why an NMT frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NmtError {
    /// NMT frames carry exactly 2 bytes.
    WrongLength {
        /// The length received.
        len: usize,
    },
    /// Byte 0 is not one of the five command specifiers.
    UnknownCommand {
        /// The byte received.
        raw: u8,
    },
    /// Byte 1 is above 127.
    InvalidNode {
        /// The byte received.
        raw: u8,
    },
}

/// Length of an NMT frame.
pub const NMT_LEN: usize = 2;

impl NmtCommand {
    /// Decodes the payload of a frame with COB-ID 0x000.
    pub fn decode(data: &[u8]) -> Result<Self, NmtError> {
        let &[cs, node] = data else {
            return Err(NmtError::WrongLength { len: data.len() });
        };
        let specifier =
            NmtCommandSpecifier::from_raw(cs).ok_or(NmtError::UnknownCommand { raw: cs })?;
        let target = if node == 0 {
            NmtTarget::All
        } else {
            NmtTarget::Node(NodeId::new(node).map_err(|_| NmtError::InvalidNode { raw: node })?)
        };
        Ok(Self { specifier, target })
    }

    /// The two payload bytes.
    pub const fn encode(self) -> [u8; NMT_LEN] {
        [self.specifier.raw(), self.target.raw()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_node_5_is_01_05() {
        let cmd = NmtCommand {
            specifier: NmtCommandSpecifier::Start,
            target: NmtTarget::Node(NodeId::new(5).unwrap()),
        };
        assert_eq!(cmd.encode(), [0x01, 0x05]);
        assert_eq!(NmtCommand::decode(&[0x01, 0x05]), Ok(cmd));
    }

    #[test]
    fn node_zero_addresses_all() {
        let cmd = NmtCommand::decode(&[0x81, 0x00]).unwrap();
        assert_eq!(cmd.specifier, NmtCommandSpecifier::ResetNode);
        assert_eq!(cmd.target, NmtTarget::All);
        assert!(cmd.target.addresses(NodeId::new(99).unwrap()));
        let one = NmtTarget::Node(NodeId::new(3).unwrap());
        assert!(one.addresses(NodeId::new(3).unwrap()));
        assert!(!one.addresses(NodeId::new(4).unwrap()));
    }

    #[test]
    fn every_specifier_round_trips_and_others_are_rejected() {
        for raw in 0..=255u8 {
            match NmtCommandSpecifier::from_raw(raw) {
                Some(cs) => assert_eq!(cs.raw(), raw),
                None => assert_eq!(
                    NmtCommand::decode(&[raw, 0]),
                    Err(NmtError::UnknownCommand { raw })
                ),
            }
        }
        assert_eq!(NmtCommandSpecifier::ALL.len(), 5);
    }

    #[test]
    fn bad_length_and_node_are_rejected() {
        assert_eq!(
            NmtCommand::decode(&[1]),
            Err(NmtError::WrongLength { len: 1 })
        );
        assert_eq!(
            NmtCommand::decode(&[1, 2, 3]),
            Err(NmtError::WrongLength { len: 3 })
        );
        assert_eq!(
            NmtCommand::decode(&[1, 128]),
            Err(NmtError::InvalidNode { raw: 128 })
        );
    }
}
