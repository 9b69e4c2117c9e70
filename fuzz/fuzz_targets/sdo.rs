//! SDO framing, both directions: arbitrary bytes (any length) as the payload of a request
//! (0x600 + node, what the emulated drive receives) and of a response (0x580 + node, what
//! sead receives). No panic; a frame that is not 8 bytes is `WrongLength`; a normal
//! (segmented) initiate is reported as `Segmented`, never read as expedited data; what decodes
//! re-encodes to a frame that decodes to the same value, byte for byte when the size was
//! indicated (the canonical form the encoder writes); abort codes keep their raw value.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_protocol::sdo::{SDO_LEN, SdoAbortCode, SdoError, SdoRequest, SdoResponse};

/// Whether byte 0 is an initiate (download request / upload response) with e = 0: a
/// segmented transfer, which this subset refuses.
fn segmented_initiate(cmd: u8, specifier: u8) -> bool {
    cmd >> 5 == specifier && cmd & 0x10 == 0 && cmd & 0x02 == 0
}

/// Whether byte 0 is an expedited initiate with the size indicated (e = 1, s = 1).
fn canonical(cmd: u8) -> bool {
    cmd & 0x03 == 0x03
}

fuzz_target!(|data: &[u8]| {
    let request = SdoRequest::decode(data);
    let response = SdoResponse::decode(data);
    if data.len() != SDO_LEN {
        assert_eq!(request, Err(SdoError::WrongLength { len: data.len() }));
        assert_eq!(response, Err(SdoError::WrongLength { len: data.len() }));
        return;
    }
    let cmd = data[0];
    // ccs = 1 (initiate download) in a request, scs = 2 (initiate upload) in a response.
    if segmented_initiate(cmd, 1) {
        assert_eq!(request, Err(SdoError::Segmented { command: cmd }));
    }
    if segmented_initiate(cmd, 2) {
        assert_eq!(response, Err(SdoError::Segmented { command: cmd }));
    }
    if let Ok(r) = request {
        let bytes = r.encode();
        assert_eq!(
            SdoRequest::decode(&bytes),
            Ok(r),
            "request re-encoding changed it"
        );
        assert_eq!(r.addr().index, u16::from_le_bytes([data[1], data[2]]));
        assert_eq!(r.addr().subindex, data[3]);
        match r {
            SdoRequest::Download { data: d, .. } => {
                assert!((1..=4).contains(&d.len()));
                assert_eq!(d.as_bytes(), &data[4..4 + d.len()]);
                if canonical(cmd) {
                    assert_eq!(&bytes, data, "canonical download re-encodes byte for byte");
                }
            }
            SdoRequest::Upload { .. } | SdoRequest::Abort { .. } => assert_eq!(&bytes, data),
        }
    }
    if let Ok(r) = response {
        let bytes = r.encode();
        assert_eq!(
            SdoResponse::decode(&bytes),
            Ok(r),
            "response re-encoding changed it"
        );
        assert_eq!(r.addr().index, u16::from_le_bytes([data[1], data[2]]));
        match r {
            SdoResponse::Upload { data: d, .. } => {
                assert_eq!(d.as_bytes(), &data[4..4 + d.len()]);
                if canonical(cmd) {
                    assert_eq!(&bytes, data, "canonical upload re-encodes byte for byte");
                }
            }
            SdoResponse::Download { .. } | SdoResponse::Abort { .. } => assert_eq!(&bytes, data),
        }
    }
    let code = u32::from_le_bytes([data[4], data[5], data[6], data[7]]);
    assert_eq!(
        SdoAbortCode::from_raw(code).raw(),
        code,
        "abort code not preserved"
    );
});
