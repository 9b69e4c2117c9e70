//! The `candump` examples in `protocol/README.md` are real frames: every example line
//! decodes strictly, and every PDO example decodes through one of the reference node's
//! default maps; the segmented SDO example (which the expedited decoder refuses) is one
//! complete transfer, replayed through the segmented SDO client. A README edit that garbles
//! an example fails here.

use sea_protocol::frame::{CanId, Frame};
use sea_protocol::message::DecodeError;
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::sdo::ObjectAddr;
use sea_protocol::sdo_segmented::{Client, Request, Response, Step};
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
    let mut segmented = Vec::new();
    for line in README.lines().map(str::trim_start) {
        let Some(frame) = parse(line) else { continue };
        let message = match decode(&frame) {
            Ok(m) => m,
            // Segmented SDO: not for the expedited decoder, strict for the segmented one.
            Err(DecodeError::Sdo { .. }) => {
                let data = frame.data();
                let ok = match frame.id().raw() {
                    0x600..=0x67F => Request::decode(data).is_ok(),
                    _ => Response::decode(data).is_ok(),
                };
                assert!(ok, "README line {line:?}: not a segmented SDO frame");
                segmented.push(frame);
                checked += 1;
                continue;
            }
            Err(e) => panic!("README line {line:?}: {e:?}"),
        };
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
    // The segmented example (its initiate request is expedited-decodable, so the list starts
    // at the initiate response): replayed through the client, its requests are the
    // example's, byte for byte, and the value is the device name the example spells.
    let (initiate, pairs) = segmented.split_first().expect("the segmented SDO example");
    let mut client = Client::new();
    client.start_upload(ObjectAddr::new(0x1008, 0));
    let mut step = client.on_response(initiate.data());
    for pair in pairs.chunks(2) {
        let [req, resp] = pair else {
            panic!("the segmented example ends with a request")
        };
        assert_eq!(
            step,
            Ok(Step::Send(req.data().try_into().unwrap())),
            "{req:?}"
        );
        step = client.on_response(resp.data());
    }
    assert_eq!(step, Ok(Step::Done));
    assert_eq!(client.data(), b"sea-reference-em-torque");
}
