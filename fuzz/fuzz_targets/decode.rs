//! Feeds arbitrary bytes, as a CAN frame, into the strict decoder and through every default
//! PDO map of the reference node. Any panic is a bug; so is a decoded message that does not
//! survive encode → decode.
//!
//! Input layout: byte 0 flags (bit 0 extended id, bit 1 CAN FD, bit 2 BRS), bytes 1–4 the
//! identifier (LE, masked to 11 or 29 bits), byte 5 the length selector (classic: 0–8;
//! FD: index into the FD lengths), then the payload (zero-filled if the input is short).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_protocol::cia402::Statusword;
use sea_protocol::frame::{CanId, FD_LENGTHS, Frame};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::{Command, DriveKind, Feedback};
use sea_protocol::signal::SignalMap;
use sea_protocol::{Message, decode, encode};

fn frame_from(data: &[u8]) -> Option<Frame> {
    let (&flags, rest) = data.split_first()?;
    let id_bytes: [u8; 4] = rest.get(..4)?.try_into().ok()?;
    let raw = u32::from_le_bytes(id_bytes);
    let (&len_sel, payload) = rest.get(4..)?.split_first()?;
    let id = if flags & 1 != 0 {
        CanId::extended(raw & 0x1FFF_FFFF).ok()?
    } else {
        CanId::standard((raw & 0x7FF) as u16).ok()?
    };
    let mut bytes = [0u8; 64];
    for (d, s) in bytes.iter_mut().zip(payload) {
        *d = *s;
    }
    if flags & 2 != 0 {
        let len = FD_LENGTHS[len_sel as usize % FD_LENGTHS.len()] as usize;
        Frame::fd(id, &bytes[..len], flags & 4 != 0).ok()
    } else {
        Frame::classic(id, &bytes[..len_sel as usize % 9]).ok()
    }
}

fuzz_target!(|data: &[u8]| {
    let Some(frame) = frame_from(data) else {
        return;
    };
    if let Ok(message) = decode(&frame) {
        let again = encode(&message);
        assert_eq!(decode(&again), Ok(message), "re-encoding changed the message");
        if let Message::Pdo(pdo) = message {
            for kind in DriveKind::ALL {
                for format in [PdoFormat::Classic, PdoFormat::Fd] {
                    let _ = kind.tpdo(format).decode_pdo(&pdo);
                    let _ = kind.rpdo(format).decode_pdo(&pdo);
                }
            }
        }
    }
    for kind in DriveKind::ALL {
        for format in [PdoFormat::Classic, PdoFormat::Fd] {
            let tpdo = kind.tpdo(format);
            let rpdo = kind.rpdo(format);
            let signals = SignalMap::reference(kind);
            if let Ok(fb) = Feedback::decode(&tpdo, &signals, frame.data()) {
                let _ = fb.statusword.state();
                // What decodes re-encodes to the same bytes.
                let bytes = fb.encode(&tpdo, &signals).expect("decoded feedback re-encodes");
                assert_eq!(bytes.as_bytes(), frame.data());
            }
            if let Ok(cmd) = Command::decode(&rpdo, &signals, frame.data()) {
                let bytes = cmd.encode(&rpdo, &signals).expect("decoded command re-encodes");
                assert_eq!(bytes.as_bytes(), frame.data());
            }
        }
    }
    if let [a, b, ..] = *frame.data() {
        let _ = Statusword::new(u16::from_le_bytes([a, b])).state();
    }
});
