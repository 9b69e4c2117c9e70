//! The one encode and the one strict decode entry point of the CAN wire format.
//!
//! [`decode`] classifies a frame's COB-ID and decodes its payload into a [`Message`], or
//! says exactly why not ([`DecodeError`]); [`encode`] turns a message back into a frame.
//! Every message is built from validated parts, so `encode` cannot fail, and
//! `decode(&encode(&m)) == Ok(m)` for every message (property-tested).
//!
//! NMT, SYNC, EMCY, SDO and heartbeat are classic frames (CiA 301); a CAN FD frame on one
//! of their COB-IDs is rejected. PDOs may be classic or FD; their payload is kept raw and
//! decoded through a [`PdoMap`](crate::pdo_map::PdoMap).

use crate::cob::{Cob, CobError, NodeId};
use crate::emcy::{Emcy, EmcyError};
use crate::frame::{Frame, FrameKind};
use crate::heartbeat::{self, HeartbeatError, NmtState};
use crate::nmt::{NmtCommand, NmtError};
use crate::pdo::{Pdo, PdoPayload};
use crate::sdo::{SdoError, SdoRequest, SdoResponse};
use crate::sync::{Sync, SyncError};

/// Every message of the supported CANopen subset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Message {
    /// NMT node control (0x000).
    Nmt(NmtCommand),
    /// SYNC (0x080).
    Sync(Sync),
    /// Emergency of a node (0x080 + node).
    Emcy {
        /// Producer.
        node: NodeId,
        /// The emergency.
        emcy: Emcy,
    },
    /// Heartbeat or boot-up of a node (0x700 + node).
    Heartbeat {
        /// Producer.
        node: NodeId,
        /// Its NMT state.
        state: NmtState,
    },
    /// An expedited SDO request to a node (0x600 + node).
    SdoRequest {
        /// The SDO server addressed.
        node: NodeId,
        /// The request.
        request: SdoRequest,
    },
    /// An expedited SDO response of a node (0x580 + node).
    SdoResponse {
        /// The SDO server answering.
        node: NodeId,
        /// The response.
        response: SdoResponse,
    },
    /// A PDO (raw payload; decode it through the node's map).
    Pdo(Pdo),
}

/// Why a frame is not a valid message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The identifier is not a supported COB-ID (or is extended).
    Cob(CobError),
    /// A CAN FD frame on a COB-ID that is classic-only (everything but PDOs).
    FdNotAllowed {
        /// The COB-ID.
        cob: Cob,
    },
    /// A bad NMT frame.
    Nmt(NmtError),
    /// A bad SYNC frame.
    Sync(SyncError),
    /// A bad EMCY frame.
    Emcy {
        /// Producer.
        node: NodeId,
        /// What is wrong.
        error: EmcyError,
    },
    /// A bad heartbeat frame.
    Heartbeat {
        /// Producer.
        node: NodeId,
        /// What is wrong.
        error: HeartbeatError,
    },
    /// A bad or unsupported SDO frame.
    Sdo {
        /// The SDO server's node.
        node: NodeId,
        /// What is wrong.
        error: SdoError,
    },
}

impl DecodeError {
    /// The node the bad frame came from or was meant for, when its COB-ID names one (for
    /// per-node rejected-frame counters).
    pub const fn node(&self) -> Option<NodeId> {
        match *self {
            Self::Emcy { node, .. } | Self::Heartbeat { node, .. } | Self::Sdo { node, .. } => {
                Some(node)
            }
            Self::FdNotAllowed { cob } => cob.node(),
            Self::Cob(_) | Self::Nmt(_) | Self::Sync(_) => None,
        }
    }
}

/// Decodes a frame strictly: exact lengths, reserved bits clear, values in range.
pub fn decode(frame: &Frame) -> Result<Message, DecodeError> {
    let cob = Cob::from_id(frame.id()).map_err(DecodeError::Cob)?;
    let data = frame.data();
    if let Cob::Pdo(channel, node) = cob {
        // The frame guarantees a length valid for its kind; PdoPayload holds up to 64.
        let payload = PdoPayload::new(data).unwrap_or(PdoPayload::zeroed(0));
        return Ok(Message::Pdo(Pdo::from_checked_parts(
            channel,
            node,
            frame.kind(),
            payload,
        )));
    }
    if frame.is_fd() {
        return Err(DecodeError::FdNotAllowed { cob });
    }
    match cob {
        Cob::Nmt => NmtCommand::decode(data)
            .map(Message::Nmt)
            .map_err(DecodeError::Nmt),
        Cob::Sync => Sync::decode(data)
            .map(Message::Sync)
            .map_err(DecodeError::Sync),
        Cob::Emcy(node) => Emcy::decode(data)
            .map(|emcy| Message::Emcy { node, emcy })
            .map_err(|error| DecodeError::Emcy { node, error }),
        Cob::Heartbeat(node) => heartbeat::decode(data)
            .map(|state| Message::Heartbeat { node, state })
            .map_err(|error| DecodeError::Heartbeat { node, error }),
        Cob::SdoRx(node) => SdoRequest::decode(data)
            .map(|request| Message::SdoRequest { node, request })
            .map_err(|error| DecodeError::Sdo { node, error }),
        Cob::SdoTx(node) => SdoResponse::decode(data)
            .map(|response| Message::SdoResponse { node, response })
            .map_err(|error| DecodeError::Sdo { node, error }),
        Cob::Pdo(..) => Err(DecodeError::FdNotAllowed { cob }),
    }
}

impl Message {
    /// The COB-ID this message travels on.
    pub const fn cob(&self) -> Cob {
        match *self {
            Self::Nmt(_) => Cob::Nmt,
            Self::Sync(_) => Cob::Sync,
            Self::Emcy { node, .. } => Cob::Emcy(node),
            Self::Heartbeat { node, .. } => Cob::Heartbeat(node),
            Self::SdoRequest { node, .. } => Cob::SdoRx(node),
            Self::SdoResponse { node, .. } => Cob::SdoTx(node),
            Self::Pdo(ref pdo) => Cob::Pdo(pdo.channel(), pdo.node()),
        }
    }
}

/// Encodes a message into its frame.
pub fn encode(message: &Message) -> Frame {
    let id = message.cob().id();
    let classic = |bytes: &[u8]| Frame::with_payload(id, FrameKind::Classic, bytes);
    match *message {
        Message::Nmt(cmd) => classic(&cmd.encode()),
        Message::Sync(sync) => {
            let (bytes, len) = sync.encode();
            classic(bytes.get(..len).unwrap_or(&[]))
        }
        Message::Emcy { emcy, .. } => classic(&emcy.encode()),
        Message::Heartbeat { state, .. } => classic(&heartbeat::encode(state)),
        Message::SdoRequest { request, .. } => classic(&request.encode()),
        Message::SdoResponse { response, .. } => classic(&response.encode()),
        Message::Pdo(ref pdo) => Frame::with_payload(id, pdo.kind(), pdo.payload().as_bytes()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cob::{PdoChannel, PdoNumber};
    use crate::emcy::ErrorRegister;
    use crate::frame::CanId;
    use crate::nmt::{NmtCommandSpecifier, NmtTarget};
    use crate::sdo::{ObjectAddr, SdoAbortCode, SdoData};
    use crate::sync::SyncCounter;

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }

    fn frame(id: u16, data: &[u8]) -> Frame {
        Frame::classic(CanId::standard(id).unwrap(), data).unwrap()
    }

    fn round_trip(m: Message, id: u16, bytes: &[u8]) {
        let f = encode(&m);
        assert_eq!(f.id().raw(), id as u32, "{m:?}");
        assert_eq!(f.data(), bytes, "{m:?}");
        assert_eq!(decode(&f), Ok(m));
    }

    #[test]
    fn each_message_on_the_wire() {
        round_trip(
            Message::Nmt(NmtCommand {
                specifier: NmtCommandSpecifier::Start,
                target: NmtTarget::All,
            }),
            0x000,
            &[0x01, 0x00],
        );
        round_trip(Message::Sync(Sync { counter: None }), 0x080, &[]);
        round_trip(
            Message::Sync(Sync {
                counter: SyncCounter::new(17),
            }),
            0x080,
            &[17],
        );
        round_trip(
            Message::Emcy {
                node: node(3),
                emcy: Emcy {
                    error_code: 0x8130,
                    error_register: ErrorRegister::new(0x11).unwrap(),
                    vendor: [0; 5],
                },
            },
            0x083,
            &[0x30, 0x81, 0x11, 0, 0, 0, 0, 0],
        );
        round_trip(
            Message::Heartbeat {
                node: node(1),
                state: NmtState::Operational,
            },
            0x701,
            &[0x05],
        );
        round_trip(
            Message::SdoRequest {
                node: node(2),
                request: SdoRequest::Download {
                    addr: ObjectAddr::new(0x1017, 0),
                    data: SdoData::u16(10),
                },
            },
            0x602,
            &[0x2B, 0x17, 0x10, 0x00, 0x0A, 0x00, 0, 0],
        );
        round_trip(
            Message::SdoResponse {
                node: node(2),
                response: SdoResponse::Abort {
                    addr: ObjectAddr::new(0x2000, 0),
                    code: SdoAbortCode::ReadOnly,
                },
            },
            0x582,
            &[0x80, 0x00, 0x20, 0x00, 0x02, 0x00, 0x01, 0x06],
        );
        let pdo = Pdo::new(
            PdoChannel::tpdo(PdoNumber::One),
            node(1),
            FrameKind::Classic,
            PdoPayload::new(&[0x37, 0x06]).unwrap(),
        )
        .unwrap();
        round_trip(Message::Pdo(pdo), 0x181, &[0x37, 0x06]);
    }

    #[test]
    fn fd_pdo_keeps_its_kind() {
        let id = CanId::standard(0x281).unwrap();
        let f = Frame::fd(id, &[1; 24], true).unwrap();
        let Ok(Message::Pdo(pdo)) = decode(&f) else {
            panic!()
        };
        assert_eq!(pdo.kind(), FrameKind::Fd { brs: true });
        assert_eq!(pdo.channel(), PdoChannel::tpdo(PdoNumber::Two));
        assert_eq!(encode(&Message::Pdo(pdo)), f);
    }

    #[test]
    fn strict_errors() {
        assert_eq!(
            decode(&Frame::classic(CanId::extended(0x181).unwrap(), &[]).unwrap()),
            Err(DecodeError::Cob(CobError::ExtendedId { raw: 0x181 }))
        );
        assert_eq!(
            decode(&frame(0x100, &[])),
            Err(DecodeError::Cob(CobError::Unknown { raw: 0x100 }))
        );
        let fd = Frame::fd(CanId::standard(0x701).unwrap(), &[5], false).unwrap();
        assert_eq!(
            decode(&fd),
            Err(DecodeError::FdNotAllowed {
                cob: Cob::Heartbeat(node(1))
            })
        );
        assert_eq!(
            decode(&frame(0x000, &[1])),
            Err(DecodeError::Nmt(NmtError::WrongLength { len: 1 }))
        );
        assert_eq!(
            decode(&frame(0x080, &[0])),
            Err(DecodeError::Sync(SyncError::CounterOutOfRange { raw: 0 }))
        );
        let e = decode(&frame(0x705, &[0x03])).unwrap_err();
        assert_eq!(
            e,
            DecodeError::Heartbeat {
                node: node(5),
                error: HeartbeatError::UnknownState { raw: 3 }
            }
        );
        assert_eq!(e.node(), Some(node(5)));
        assert_eq!(
            decode(&frame(0x585, &[0x00, 0, 0, 0, 0, 0, 0, 0])),
            Err(DecodeError::Sdo {
                node: node(5),
                error: SdoError::UnsupportedCommand { command: 0 }
            })
        );
        assert_eq!(
            decode(&frame(0x085, &[0; 4])),
            Err(DecodeError::Emcy {
                node: node(5),
                error: EmcyError::WrongLength { len: 4 }
            })
        );
    }
}
