//! Property tests: every message survives encode → decode; PDO maps round-trip values to
//! their resolution and refuse what does not fit; decoding arbitrary frames never panics.

use proptest::prelude::*;
use sea_protocol::cob::{NodeId, PdoChannel, PdoNumber};
use sea_protocol::emcy::{Emcy, ErrorRegister};
use sea_protocol::frame::{CanId, FD_LENGTHS, Frame, FrameKind};
use sea_protocol::heartbeat::NmtState;
use sea_protocol::nmt::{NmtCommand, NmtCommandSpecifier, NmtTarget};
use sea_protocol::pdo::{Pdo, PdoPayload};
use sea_protocol::pdo_map::{PdoEncodeError, PdoEntry, PdoFormat, PdoMap, Width};
use sea_protocol::reference_node::{Command, DriveKind, Feedback};
use sea_protocol::sdo::{ObjectAddr, SdoAbortCode, SdoData, SdoRequest, SdoResponse};
use sea_protocol::signal::SignalMap;
use sea_protocol::sync::{Sync, SyncCounter};
use sea_protocol::{Message, decode, encode};

fn node() -> impl Strategy<Value = NodeId> {
    (1u8..=127).prop_map(|n| NodeId::new(n).unwrap())
}

fn addr() -> impl Strategy<Value = ObjectAddr> {
    (any::<u16>(), any::<u8>()).prop_map(|(i, s)| ObjectAddr::new(i, s))
}

fn sdo_data() -> impl Strategy<Value = SdoData> {
    prop::collection::vec(any::<u8>(), 1..=4).prop_map(|v| SdoData::new(&v).unwrap())
}

fn abort_code() -> impl Strategy<Value = SdoAbortCode> {
    any::<u32>().prop_map(SdoAbortCode::from_raw)
}

fn pdo() -> impl Strategy<Value = Pdo> {
    let kind = prop_oneof![
        Just(FrameKind::Classic),
        any::<bool>().prop_map(|brs| FrameKind::Fd { brs })
    ];
    (
        any::<bool>(),
        1u8..=4,
        node(),
        kind,
        prop::collection::vec(any::<u8>(), 64),
        any::<prop::sample::Index>(),
    )
        .prop_map(|(tx, n, node, kind, bytes, len_pick)| {
            let number = PdoNumber::new(n).unwrap();
            let channel = if tx {
                PdoChannel::tpdo(number)
            } else {
                PdoChannel::rpdo(number)
            };
            let len = match kind {
                FrameKind::Classic => len_pick.index(9),
                FrameKind::Fd { .. } => FD_LENGTHS[len_pick.index(FD_LENGTHS.len())] as usize,
            };
            Pdo::new(channel, node, kind, PdoPayload::new(&bytes[..len]).unwrap()).unwrap()
        })
}

fn message() -> impl Strategy<Value = Message> {
    let nmt = (0usize..5, 0u8..=127).prop_map(|(cs, n)| {
        Message::Nmt(NmtCommand {
            specifier: NmtCommandSpecifier::ALL[cs],
            target: NodeId::new(n).map_or(NmtTarget::All, NmtTarget::Node),
        })
    });
    let sync = (0u8..=240).prop_map(|c| {
        Message::Sync(Sync {
            counter: SyncCounter::new(c),
        })
    });
    let emcy = (node(), any::<u16>(), any::<u8>(), any::<[u8; 5]>()).prop_map(
        |(node, code, reg, vendor)| Message::Emcy {
            node,
            emcy: Emcy {
                error_code: code,
                error_register: ErrorRegister::new(reg & !ErrorRegister::RESERVED).unwrap(),
                vendor,
            },
        },
    );
    let heartbeat = (node(), 0usize..4).prop_map(|(node, s)| Message::Heartbeat {
        node,
        state: NmtState::ALL[s],
    });
    let request = prop_oneof![
        addr().prop_map(|addr| SdoRequest::Upload { addr }),
        (addr(), sdo_data()).prop_map(|(addr, data)| SdoRequest::Download { addr, data }),
        (addr(), abort_code()).prop_map(|(addr, code)| SdoRequest::Abort { addr, code }),
    ];
    let response = prop_oneof![
        (addr(), sdo_data()).prop_map(|(addr, data)| SdoResponse::Upload { addr, data }),
        addr().prop_map(|addr| SdoResponse::Download { addr }),
        (addr(), abort_code()).prop_map(|(addr, code)| SdoResponse::Abort { addr, code }),
    ];
    prop_oneof![
        nmt,
        sync,
        emcy,
        heartbeat,
        (node(), request).prop_map(|(node, request)| Message::SdoRequest { node, request }),
        (node(), response).prop_map(|(node, response)| Message::SdoResponse { node, response }),
        pdo().prop_map(Message::Pdo),
    ]
}

/// Any frame the bus could hand us: standard or extended id, classic or FD, any valid
/// length, any bytes.
fn any_frame() -> impl Strategy<Value = Frame> {
    (
        any::<bool>(),
        any::<u32>(),
        0u8..3,
        prop::collection::vec(any::<u8>(), 64),
        any::<prop::sample::Index>(),
    )
        .prop_map(|(extended, raw, kind, bytes, len_pick)| {
            let id = if extended {
                CanId::extended(raw & 0x1FFF_FFFF).unwrap()
            } else {
                CanId::standard((raw & 0x7FF) as u16).unwrap()
            };
            match kind {
                0 => Frame::classic(id, &bytes[..len_pick.index(9)]).unwrap(),
                k => {
                    let len = FD_LENGTHS[len_pick.index(FD_LENGTHS.len())] as usize;
                    Frame::fd(id, &bytes[..len], k == 2).unwrap()
                }
            }
        })
}

fn all_maps() -> Vec<PdoMap> {
    let mut maps = Vec::new();
    for kind in DriveKind::ALL {
        for format in [PdoFormat::Classic, PdoFormat::Fd] {
            maps.push(kind.tpdo(format));
            maps.push(kind.rpdo(format));
        }
    }
    maps
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn every_message_round_trips(m in message()) {
        let frame = encode(&m);
        prop_assert_eq!(decode(&frame), Ok(m));
        prop_assert_eq!(frame.id().raw(), u32::from(m.cob().raw()));
    }

    #[test]
    fn decoding_any_frame_never_panics_and_accepted_frames_re_encode(frame in any_frame()) {
        if let Ok(m) = decode(&frame) {
            // What the decoder accepts, the encoder reproduces (SDO with unspecified size is
            // the one normalisation: it re-encodes with the size bit set).
            let again = encode(&m);
            prop_assert_eq!(decode(&again), Ok(m));
            prop_assert_eq!(again.id(), frame.id());
            prop_assert_eq!(again.len(), frame.len());
        }
        for map in all_maps() {
            let _ = map.decode(frame.data());
            for kind in DriveKind::ALL {
                let _ = Feedback::decode(&map, &SignalMap::reference(kind), frame.data());
                let _ = Command::decode(&map, &SignalMap::reference(kind), frame.data());
            }
        }
    }

    #[test]
    fn pdo_values_round_trip_to_half_a_count(
        seed in prop::collection::vec(-1.0f64..1.0, 16),
        map_index in 0usize..12,
    ) {
        let map = all_maps()[map_index];
        let values: Vec<f64> = map
            .entries()
            .iter()
            .zip(&seed)
            .map(|(e, s)| {
                let (lo, hi) = e.si_range();
                // Stay inside the representable range.
                let mid = (lo + hi) / 2.0;
                mid + s * (hi - lo) / 2.0 * 0.999
            })
            .collect();
        let payload = map.encode(&values).unwrap();
        prop_assert_eq!(payload.len(), map.len());
        let back = map.decode(payload.as_bytes()).unwrap();
        for ((e, v), got) in map.entries().iter().zip(&values).zip(back.si()) {
            prop_assert!((v - got).abs() <= e.scale / 2.0 * (1.0 + 1e-9), "{v} vs {got} ({e:?})");
        }
    }

    #[test]
    fn pdo_values_out_of_range_are_refused(excess in 1.0f64..1e6, negative in any::<bool>(), entry in 0usize..3) {
        let map = DriveKind::EmTorque.tpdo(PdoFormat::Classic);
        let e = map.entries()[entry];
        let (lo, hi) = e.si_range();
        let mut values = [0.0; 3];
        values[entry] = if negative { lo - excess * e.scale } else { hi + excess * e.scale };
        prop_assert_eq!(map.encode(&values), Err(PdoEncodeError::OutOfRange { entry: entry as u8 }));
    }

    #[test]
    fn arbitrary_valid_maps_round_trip(
        widths in prop::collection::vec((0usize..3, any::<bool>(), 1e-6f64..10.0), 1..16),
        raws in prop::collection::vec(any::<i64>(), 16),
    ) {
        // Pack entries back to back; FD if they exceed 8 bytes.
        let mut entries = Vec::new();
        let mut offset = 0usize;
        for (i, (w, signed, scale)) in widths.iter().enumerate() {
            let width = [Width::Bits8, Width::Bits16, Width::Bits32][*w];
            entries.push(PdoEntry::new(ObjectAddr::new(0x2000 + i as u16, 0), offset as u8, width, *signed, *scale));
            offset += width.bytes();
        }
        let (format, len) = if offset <= 8 {
            (PdoFormat::Classic, offset)
        } else {
            (PdoFormat::Fd, FD_LENGTHS.iter().map(|&l| l as usize).find(|&l| l >= offset).unwrap())
        };
        let map = PdoMap::new(format, len as u8, &entries).unwrap();
        let raw_in: Vec<i64> = entries
            .iter()
            .zip(&raws)
            .map(|(e, r)| {
                let (lo, hi) = e.raw_range();
                lo + r.rem_euclid(hi - lo + 1)
            })
            .collect();
        let si: Vec<f64> = entries.iter().zip(&raw_in).map(|(e, r)| *r as f64 * e.scale).collect();
        let payload = map.encode(&si).unwrap();
        let back = map.decode(payload.as_bytes()).unwrap();
        prop_assert_eq!(back.raw(), &raw_in[..]);
    }

    #[test]
    fn map_validation_is_total(
        raw_entries in prop::collection::vec((any::<u8>(), 0usize..3, any::<bool>(), any::<f64>(), 0u16..4), 0..20),
        len in any::<u8>(),
        fd in any::<bool>(),
    ) {
        let entries: Vec<PdoEntry> = raw_entries
            .iter()
            .map(|&(off, w, s, scale, obj)| {
                PdoEntry::new(ObjectAddr::new(0x2000 + obj, 0), off, [Width::Bits8, Width::Bits16, Width::Bits32][w], s, scale)
            })
            .collect();
        let format = if fd { PdoFormat::Fd } else { PdoFormat::Classic };
        if let Ok(map) = PdoMap::new(format, len, &entries) {
            // A valid map never reaches past its length and never overlaps.
            let mut used = [false; 64];
            for e in map.entries() {
                prop_assert!(e.end() <= map.len());
                for slot in &mut used[e.offset as usize..e.end()] {
                    prop_assert!(!*slot);
                    *slot = true;
                }
            }
        }
    }
}
