//! The `candump` examples in `protocol/README.md` are real frames: every example line
//! decodes strictly, and every PDO example decodes through one of the reference node's
//! default maps. A README edit that garbles an example fails here.

use sea_protocol::frame::{CanId, Frame};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::{Message, decode};

const README: &str = include_str!("../README.md");

/// One example line: `can0  <id>  [<len>]  <bytes> [comment]`. A two-digit length is a
/// CAN FD frame (the README's convention, as `candump` prints FD frames).
fn parse(line: &str) -> Option<Frame> {
    let mut tokens = line.split_whitespace();
    if tokens.next()? != "can0" {
        return None;
    }
    let id = u16::from_str_radix(tokens.next()?, 16).ok()?;
    let len_token = tokens.next()?;
    let len: usize = len_token
        .strip_prefix('[')?
        .strip_suffix(']')?
        .parse()
        .ok()?;
    let fd = len_token.len() == 4;
    let bytes: Vec<u8> = tokens
        .take(len)
        .map(|t| u8::from_str_radix(t, 16))
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("README line {line:?}: bad byte ({e})"));
    assert_eq!(
        bytes.len(),
        len,
        "README line {line:?}: fewer bytes than its length"
    );
    let id = CanId::standard(id).unwrap_or_else(|e| panic!("README line {line:?}: {e:?}"));
    let frame = if fd {
        Frame::fd(id, &bytes, false)
    } else {
        Frame::classic(id, &bytes)
    };
    Some(frame.unwrap_or_else(|e| panic!("README line {line:?}: {e:?}")))
}

#[test]
fn every_candump_example_decodes() {
    let mut checked = 0;
    let mut pdos = 0;
    for line in README.lines().map(str::trim_start) {
        let Some(frame) = parse(line) else { continue };
        let message = decode(&frame).unwrap_or_else(|e| panic!("README line {line:?}: {e:?}"));
        if let Message::Pdo(pdo) = message {
            let format = if frame.is_fd() {
                PdoFormat::Fd
            } else {
                PdoFormat::Classic
            };
            let fits = DriveKind::ALL.iter().any(|k| {
                k.tpdo(format).decode_pdo(&pdo).is_ok() || k.rpdo(format).decode_pdo(&pdo).is_ok()
            });
            assert!(fits, "README line {line:?} fits no default map");
            pdos += 1;
        }
        checked += 1;
    }
    // The README has examples of every frame type (5 NMT, 2 SYNC, 3+ heartbeat, 2+ EMCY,
    // 8+ SDO, 5+ PDO); fewer found means the parser or the page broke.
    assert!(checked >= 25, "only {checked} example lines found");
    assert!(pdos >= 5, "only {pdos} PDO example lines found");
}
