//! Every message type of the wire protocol through SocketCAN: one socket sends, a second
//! socket on the same vcan interface receives, and each frame must arrive unchanged, in
//! order, and decode (strictly, with `sea_protocol::decode`) to the message it was encoded
//! from. PDOs are also decoded through the map they were encoded with, and their raw and SI
//! values compared.
//!
//! The classic test runs on `SEA_VCAN_CLASSIC` with classic sockets: NMT (every command,
//! broadcast and addressed), SYNC with and without every counter value, EMCY, heartbeat in
//! every NMT state including boot-up, SDO expedited upload/download requests and responses
//! of 1–4 bytes, SDO aborts both ways, and the classic TPDO and RPDO default map of every
//! drive kind. The FD test runs the same set plus the CAN FD default maps on `SEA_VCAN_FD`
//! with CAN FD sockets (an FD bus carries the classic CANopen services too).
//!
//! Each test writes a summary of what it checked straight to stdout (past the test
//! harness's capture), so `tests/run` shows it.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, BusState, CanBus, SocketCanBus};
use sea_hil::{exclusive_vcan, vcan_classic, vcan_fd};
use sea_protocol::cob::{NodeId, PdoChannel, PdoDirection, PdoNumber};
use sea_protocol::emcy::{Emcy, ErrorRegister};
use sea_protocol::frame::{Frame, FrameKind};
use sea_protocol::heartbeat::NmtState;
use sea_protocol::nmt::{NmtCommand, NmtCommandSpecifier, NmtTarget};
use sea_protocol::pdo_map::{PdoFormat, PdoMap};
use sea_protocol::reference_node::DriveKind;
use sea_protocol::sdo::{ObjectAddr, SdoAbortCode, SdoData, SdoRequest, SdoResponse};
use sea_protocol::sync::{SYNC_COUNTER_MAX, Sync, SyncCounter};
use sea_protocol::{Message, decode, encode};

/// How long a frame that must arrive may take: generous (the guest is TCG-emulated); it
/// only bounds a failure, a passing run never waits for it.
const ARRIVAL: Duration = Duration::from_secs(5);

/// Frames sent before the receiver drains them: enough to check ordering across a queue,
/// far below what the default socket receive buffer holds (no drops, checked below).
const BATCH: usize = 32;

/// Node ids used across the cases: the extremes of 1–127 and a few between.
const NODES: [u8; 5] = [1, 2, 42, 64, 127];

/// Variants of values per PDO map: the raw extremes, zero, next to the extremes, then
/// pseudo-random values.
const PDO_VARIANTS: usize = 8;

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

/// One message to send; for a PDO also the map and the raw values it was encoded from.
struct Case {
    message: Message,
    pdo: Option<(PdoMap, Vec<i64>)>,
}

impl Case {
    fn plain(message: Message) -> Self {
        Self { message, pdo: None }
    }
}

/// The category a message is counted under in the summary. The match is exhaustive on
/// purpose: a new message type does not compile until this test covers it.
fn label(m: &Message) -> &'static str {
    match m {
        Message::Nmt(NmtCommand {
            target: NmtTarget::All,
            ..
        }) => "NMT broadcast",
        Message::Nmt(NmtCommand {
            target: NmtTarget::Node(_),
            ..
        }) => "NMT addressed",
        Message::Sync(Sync { counter: None }) => "SYNC without counter",
        Message::Sync(Sync { counter: Some(_) }) => "SYNC with counter",
        Message::Emcy { .. } => "EMCY",
        Message::Heartbeat {
            state: NmtState::BootUp,
            ..
        } => "boot-up",
        Message::Heartbeat { .. } => "heartbeat",
        Message::SdoRequest { request, .. } => match request {
            SdoRequest::Upload { .. } => "SDO upload request",
            SdoRequest::Download { .. } => "SDO download request",
            SdoRequest::Abort { .. } => "SDO abort (client)",
        },
        Message::SdoResponse { response, .. } => match response {
            SdoResponse::Upload { .. } => "SDO upload response",
            SdoResponse::Download { .. } => "SDO download response",
            SdoResponse::Abort { .. } => "SDO abort (server)",
        },
        Message::Pdo(pdo) => match (pdo.channel().direction, pdo.kind()) {
            (PdoDirection::Transmit, FrameKind::Classic) => "TPDO classic",
            (PdoDirection::Receive, FrameKind::Classic) => "RPDO classic",
            (PdoDirection::Transmit, FrameKind::Fd { .. }) => "TPDO FD",
            (PdoDirection::Receive, FrameKind::Fd { .. }) => "RPDO FD",
        },
    }
}

/// Every category a classic bus must have carried.
const CLASSIC_LABELS: [&str; 15] = [
    "NMT broadcast",
    "NMT addressed",
    "SYNC without counter",
    "SYNC with counter",
    "EMCY",
    "boot-up",
    "heartbeat",
    "SDO upload request",
    "SDO download request",
    "SDO abort (client)",
    "SDO upload response",
    "SDO download response",
    "SDO abort (server)",
    "TPDO classic",
    "RPDO classic",
];

/// The categories only an FD bus carries.
const FD_LABELS: [&str; 2] = ["TPDO FD", "RPDO FD"];

/// NMT, SYNC, EMCY, heartbeat and SDO: every classic-only message type, with varied fields.
fn service_cases() -> Vec<Case> {
    let mut cases = Vec::new();

    // NMT: every command specifier, to all nodes and to single nodes.
    for specifier in NmtCommandSpecifier::ALL {
        let targets =
            std::iter::once(NmtTarget::All).chain(NODES.map(|n| NmtTarget::Node(node(n))));
        for target in targets {
            cases.push(Case::plain(Message::Nmt(NmtCommand { specifier, target })));
        }
    }

    // SYNC: without a counter, then every counter value 1–240.
    cases.push(Case::plain(Message::Sync(Sync { counter: None })));
    for raw in 1..=SYNC_COUNTER_MAX {
        let counter = SyncCounter::new(raw).unwrap();
        cases.push(Case::plain(Message::Sync(Sync {
            counter: Some(counter),
        })));
    }

    // EMCY: error reset, generic, current, voltage, temperature, communication, profile,
    // manufacturer codes, with their error-register bits and vendor bytes.
    let emcys: [(u16, u8, [u8; 5]); 8] = [
        (0x0000, 0x00, [0; 5]),
        (0x1000, ErrorRegister::GENERIC, [1, 2, 3, 4, 5]),
        (
            0x2310,
            ErrorRegister::GENERIC | ErrorRegister::CURRENT,
            [0xFF; 5],
        ),
        (
            0x3210,
            ErrorRegister::GENERIC | ErrorRegister::VOLTAGE,
            [0x80, 0, 0, 0, 0x01],
        ),
        (
            0x4310,
            ErrorRegister::GENERIC | ErrorRegister::TEMPERATURE,
            [0x7F, 0x55, 0xAA, 0, 9],
        ),
        (
            0x8130,
            ErrorRegister::GENERIC | ErrorRegister::COMMUNICATION,
            [0, 0, 0, 0, 0xFE],
        ),
        (
            0x8611,
            ErrorRegister::GENERIC | ErrorRegister::PROFILE,
            [0x10, 0x20, 0x30, 0x40, 0x50],
        ),
        (
            0xFF00,
            ErrorRegister::GENERIC | ErrorRegister::MANUFACTURER,
            [0xDE, 0xAD, 0xBE, 0xEF, 0],
        ),
    ];
    for (i, (error_code, register, vendor)) in emcys.into_iter().enumerate() {
        cases.push(Case::plain(Message::Emcy {
            node: node(NODES[i % NODES.len()]),
            emcy: Emcy {
                error_code,
                error_register: ErrorRegister::new(register).unwrap(),
                vendor,
            },
        }));
    }

    // Heartbeat: every NMT state (boot-up included) from every node of NODES.
    for state in NmtState::ALL {
        for n in NODES {
            cases.push(Case::plain(Message::Heartbeat {
                node: node(n),
                state,
            }));
        }
    }

    // SDO: uploads and downloads of 1–4 bytes both ways, at varied objects.
    let objects = [
        ObjectAddr::new(0x1017, 0),
        ObjectAddr::new(0x6040, 0),
        ObjectAddr::new(0x2000, 0),
        ObjectAddr::new(0x1018, 4),
        ObjectAddr::new(0xFFFF, 0xFF),
    ];
    let data_bytes = [0xA5, 0x01, 0xFE, 0x80];
    for (i, addr) in objects.into_iter().enumerate() {
        let n = node(NODES[i]);
        cases.push(Case::plain(Message::SdoRequest {
            node: n,
            request: SdoRequest::Upload { addr },
        }));
        cases.push(Case::plain(Message::SdoResponse {
            node: n,
            response: SdoResponse::Download { addr },
        }));
        for len in 1..=4 {
            // Rotate the bytes per object so no two frames carry the same data.
            let bytes: Vec<u8> = (0..len)
                .map(|k| data_bytes[(k + i) % 4] ^ (i as u8))
                .collect();
            let data = SdoData::new(&bytes).unwrap();
            cases.push(Case::plain(Message::SdoRequest {
                node: n,
                request: SdoRequest::Download { addr, data },
            }));
            cases.push(Case::plain(Message::SdoResponse {
                node: n,
                response: SdoResponse::Upload { addr, data },
            }));
        }
    }

    // SDO abort, both directions: a spread of CiA 301 codes and one it does not define
    // (which must be preserved as received).
    let codes = [
        0x0503_0000,
        0x0504_0000,
        0x0504_0001,
        0x0601_0000,
        0x0601_0001,
        0x0601_0002,
        0x0602_0000,
        0x0604_0041,
        0x0607_0010,
        0x0609_0011,
        0x0609_0031,
        0x0800_0000,
        0x0800_0022,
        0x0800_0024,
        0x1234_5678,
    ];
    assert_eq!(
        SdoAbortCode::from_raw(0x1234_5678),
        SdoAbortCode::Other(0x1234_5678),
        "the last code must be one CiA 301 does not define"
    );
    for (i, raw) in codes.into_iter().enumerate() {
        let n = node(NODES[i % NODES.len()]);
        let addr = objects[i % objects.len()];
        let code = SdoAbortCode::from_raw(raw);
        cases.push(Case::plain(Message::SdoRequest {
            node: n,
            request: SdoRequest::Abort { addr, code },
        }));
        cases.push(Case::plain(Message::SdoResponse {
            node: n,
            response: SdoResponse::Abort { addr, code },
        }));
    }
    cases
}

/// A deterministic pseudo-random 64-bit value (splitmix64).
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The raw value of variant `variant` in `lo..=hi`.
fn raw_value(lo: i64, hi: i64, variant: usize, salt: u64) -> i64 {
    match variant {
        0 => lo,
        1 => hi,
        2 => 0,
        3 => lo + 1,
        4 => hi - 1,
        _ => {
            let span = (hi - lo) as u64 + 1;
            lo + (mix(salt ^ ((variant as u64) << 32)) % span) as i64
        }
    }
}

/// The TPDO and RPDO default maps of every drive kind in `format`, each with
/// [`PDO_VARIANTS`] value sets, on varied PDO numbers and nodes; FD frames alternate the
/// bit-rate switch.
fn pdo_cases(format: PdoFormat) -> Vec<Case> {
    let mut cases = Vec::new();
    for kind in DriveKind::ALL {
        let maps = [
            (PdoDirection::Transmit, kind.tpdo(format)),
            (PdoDirection::Receive, kind.rpdo(format)),
        ];
        for (direction, map) in maps {
            for v in 0..PDO_VARIANTS {
                let number = PdoNumber::ALL[v % 4];
                let channel = match direction {
                    PdoDirection::Transmit => PdoChannel::tpdo(number),
                    PdoDirection::Receive => PdoChannel::rpdo(number),
                };
                let salt = (u64::from(kind.raw()) << 8) | (direction as u64);
                let raw: Vec<i64> = map
                    .entries()
                    .iter()
                    .enumerate()
                    .map(|(i, e)| {
                        let (lo, hi) = e.raw_range();
                        raw_value(lo, hi, v, salt ^ ((i as u64) << 16))
                    })
                    .collect();
                let si: Vec<f64> = map
                    .entries()
                    .iter()
                    .zip(&raw)
                    .map(|(e, &r)| r as f64 * e.scale)
                    .collect();
                let pdo = map
                    .encode_pdo(channel, node(NODES[v % NODES.len()]), v % 2 == 0, &si)
                    .unwrap_or_else(|e| panic!("{kind:?} {direction:?} variant {v}: {e:?}"));
                cases.push(Case {
                    message: Message::Pdo(pdo),
                    pdo: Some((map, raw)),
                });
            }
        }
    }
    cases
}

/// Sends every case from one socket on `iface`, receives on another, and checks each frame
/// arrived unchanged and in order and decodes back to its message. Returns the number of
/// frames per category.
fn round_trip_all(iface: &str, mode: BusMode, cases: &[Case]) -> BTreeMap<&'static str, usize> {
    // The kernel creates a vcan with the CAN FD MTU; the classic test proves a classic bus
    // carries everything only if the interface really is classic (tests/scripts/vcan-up).
    let mtu = std::fs::read_to_string(format!("/sys/class/net/{iface}/mtu"))
        .unwrap_or_else(|e| panic!("MTU of {iface}: {e}"));
    let want = match mode {
        BusMode::Classic => "16",
        BusMode::Fd => "72",
    };
    assert_eq!(mtu.trim(), want, "{iface} must have the {mode:?} MTU");
    let open = || SocketCanBus::open(iface, mode).unwrap_or_else(|e| panic!("open {iface}: {e}"));
    let (mut tx, mut rx) = (open(), open());
    let mut counts = BTreeMap::new();
    let mut received = 0usize;
    for (b, batch) in cases.chunks(BATCH).enumerate() {
        let frames: Vec<Frame> = batch.iter().map(|c| encode(&c.message)).collect();
        for (i, frame) in frames.iter().enumerate() {
            tx.send(frame)
                .unwrap_or_else(|e| panic!("send of frame {} failed: {e:?}", b * BATCH + i));
        }
        for (i, (case, sent)) in batch.iter().zip(&frames).enumerate() {
            let n = b * BATCH + i;
            let what = label(&case.message);
            let got = rx
                .recv_until(Instant::now() + ARRIVAL)
                .unwrap_or_else(|e| panic!("frame {n} ({what}) did not arrive: {e:?}"));
            assert_eq!(
                &got, sent,
                "frame {n} ({what}): changed on the way or out of order"
            );
            assert_eq!(
                decode(&got),
                Ok(case.message),
                "frame {n} ({what}) decodes to what was sent"
            );
            if let (Message::Pdo(pdo), Some((map, raw))) = (&case.message, &case.pdo) {
                let values = map
                    .decode_pdo(pdo)
                    .unwrap_or_else(|e| panic!("frame {n} ({what}) through its map: {e:?}"));
                assert_eq!(values.raw(), &raw[..], "frame {n} ({what}): raw values");
                // Exact: the SI values sent were computed as raw × scale, as decode does.
                let si: Vec<f64> = map
                    .entries()
                    .iter()
                    .zip(raw)
                    .map(|(e, &r)| r as f64 * e.scale)
                    .collect();
                assert_eq!(values.si(), &si[..], "frame {n} ({what}): SI values");
            }
            *counts.entry(what).or_insert(0) += 1;
            received += 1;
        }
    }
    assert_eq!(received, cases.len(), "every frame sent arrived");
    assert_eq!(
        rx.try_recv(),
        Err(BusError::WouldBlock),
        "nothing arrived beyond what was sent"
    );
    assert_eq!(
        tx.try_recv(),
        Err(BusError::WouldBlock),
        "the sender does not hear itself"
    );
    let status = rx.status();
    assert_eq!(status.rx_overflows, 0, "no frame was dropped: {status:?}");
    assert_eq!(status.skipped_frames, 0, "no frame was skipped: {status:?}");
    assert_eq!(status.state, BusState::ErrorActive);
    counts
}

/// Number of SDO frames per data length (expedited 1–4 bytes), requests and responses.
fn sdo_lengths(cases: &[Case]) -> [usize; 4] {
    let mut lengths = [0; 4];
    for c in cases {
        let data = match c.message {
            Message::SdoRequest {
                request: SdoRequest::Download { data, .. },
                ..
            }
            | Message::SdoResponse {
                response: SdoResponse::Upload { data, .. },
                ..
            } => data,
            _ => continue,
        };
        lengths[data.len() - 1] += 1;
    }
    lengths
}

/// Writes the summary to stdout directly, past the harness's output capture, on a line of its
/// own (libtest has printed "test <name> ... " and prints the outcome after it).
fn summary(test: &str, iface: &str, cases: &[Case], counts: &BTreeMap<&str, usize>) {
    let total: usize = counts.values().sum();
    let per: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let lengths = sdo_lengths(cases);
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "\n{test}: {iface}: {total} of {} frames sent arrived in order, unchanged, and decoded \
         equal to what was sent ({}; SDO data lengths 1/2/3/4 bytes: {}/{}/{}/{})",
        cases.len(),
        per.join(", "),
        lengths[0],
        lengths[1],
        lengths[2],
        lengths[3],
    )
    .unwrap();
}

fn check_coverage(counts: &BTreeMap<&str, usize>, labels: &[&str], cases: &[Case]) {
    for l in labels {
        assert!(
            counts.get(l).copied().unwrap_or(0) > 0,
            "no {l} frame was checked"
        );
    }
    assert!(
        sdo_lengths(cases).iter().all(|&n| n > 0),
        "every expedited length 1–4 is checked"
    );
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_wire_every_message_type_classic() {
    let _alone = exclusive_vcan();
    let iface = vcan_classic();
    let mut cases = service_cases();
    cases.extend(pdo_cases(PdoFormat::Classic));
    let counts = round_trip_all(&iface, BusMode::Classic, &cases);
    check_coverage(&counts, &CLASSIC_LABELS, &cases);
    summary(
        "vcan_wire_every_message_type_classic",
        &iface,
        &cases,
        &counts,
    );
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_wire_every_message_type_fd() {
    let _alone = exclusive_vcan();
    let iface = vcan_fd();
    let mut cases = service_cases();
    cases.extend(pdo_cases(PdoFormat::Classic));
    cases.extend(pdo_cases(PdoFormat::Fd));
    let counts = round_trip_all(&iface, BusMode::Fd, &cases);
    check_coverage(&counts, &CLASSIC_LABELS, &cases);
    check_coverage(&counts, &FD_LABELS, &cases);
    // Both settings of the bit-rate switch were carried.
    for brs in [false, true] {
        assert!(
            cases.iter().any(|c| matches!(
                c.message,
                Message::Pdo(p) if p.kind() == FrameKind::Fd { brs }
            )),
            "an FD PDO with brs = {brs} was checked"
        );
    }
    summary("vcan_wire_every_message_type_fd", &iface, &cases, &counts);
}
