use std::vec::Vec;

use proptest::prelude::*;

use super::*;

const NAME: ObjectAddr = ObjectAddr::new(0x1008, 0);

/// One object in memory: its value, whether it may be written, and a fixed size (an
/// integer parameter) or none (a string).
struct Dict {
    addr: ObjectAddr,
    value: Vec<u8>,
    writable: bool,
    fixed: Option<usize>,
    writes: usize,
}

impl Dict {
    fn string(value: &[u8]) -> Self {
        Self {
            addr: NAME,
            value: value.to_vec(),
            writable: true,
            fixed: None,
            writes: 0,
        }
    }

    fn find(&self, addr: ObjectAddr) -> Result<(), SdoAbortCode> {
        if addr == self.addr {
            Ok(())
        } else {
            Err(SdoAbortCode::ObjectDoesNotExist)
        }
    }
}

impl ObjectAccess for Dict {
    fn read(&mut self, addr: ObjectAddr, buf: &mut [u8; CAPACITY]) -> Result<usize, SdoAbortCode> {
        self.find(addr)?;
        let n = self.value.len().min(CAPACITY);
        buf[..n].copy_from_slice(&self.value[..n]);
        Ok(self.value.len())
    }

    fn check_download(
        &mut self,
        addr: ObjectAddr,
        size: Option<usize>,
    ) -> Result<(), SdoAbortCode> {
        self.find(addr)?;
        if !self.writable {
            return Err(SdoAbortCode::ReadOnly);
        }
        match (self.fixed, size) {
            (Some(f), Some(s)) if s > f => Err(SdoAbortCode::LengthTooHigh),
            (Some(f), Some(s)) if s < f => Err(SdoAbortCode::LengthTooLow),
            _ => Ok(()),
        }
    }

    fn write(&mut self, addr: ObjectAddr, data: &[u8]) -> Result<(), SdoAbortCode> {
        self.check_download(addr, Some(data.len()))?;
        self.value = data.to_vec();
        self.writes += 1;
        Ok(())
    }
}

/// Runs a transfer between `client` (its first request given) and `server` to its end: the
/// result and the number of request frames. Bounded: a transfer of CAPACITY bytes takes
/// 1 + ⌈CAPACITY / 7⌉ requests; more is a failure.
fn exchange(
    client: &mut Client,
    first: [u8; SDO_LEN],
    server: &mut Server,
    dict: &mut Dict,
) -> (Result<(), TransferError>, usize) {
    let mut request = first;
    for frames in 1..=CAPACITY / SEGMENT_LEN + 3 {
        let Some(response) = server.on_request(&request, dict) else {
            panic!("the server did not answer {request:02X?}");
        };
        match client.on_response(&response) {
            Ok(Step::Send(next)) => request = next,
            Ok(Step::Done) => return (Ok(()), frames),
            Err(e) => return (Err(e), frames),
        }
    }
    panic!("transfer did not end");
}

fn pattern(len: usize, seed: u8) -> Vec<u8> {
    (0..len)
        .map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed))
        .collect()
}

/// Request frames of a transfer of `len` bytes: one initiate, then (segmented: 0 or more
/// than 4 bytes) one per 7 bytes, at least one.
fn frames_for(len: usize) -> usize {
    if (1..=4).contains(&len) {
        1
    } else {
        1 + len.div_ceil(SEGMENT_LEN).max(1)
    }
}

#[test]
fn client_and_server_interoperate_for_every_length() {
    let mut client = Client::new();
    let mut server = Server::new();
    for len in 0..=CAPACITY {
        let value = pattern(len, len as u8);
        // Upload.
        let mut dict = Dict::string(&value);
        let first = client.start_upload(NAME);
        let (result, frames) = exchange(&mut client, first, &mut server, &mut dict);
        assert_eq!(result, Ok(()), "upload of {len} bytes");
        assert_eq!(client.data(), &value[..], "upload of {len} bytes");
        assert_eq!(frames, frames_for(len), "upload of {len} bytes");
        assert!(!client.is_active() && !server.is_active());
        // Download of another value of the same length.
        let new = pattern(len, 0xA5);
        let first = client.start_download(NAME, &new).unwrap();
        let (result, frames) = exchange(&mut client, first, &mut server, &mut dict);
        assert_eq!(result, Ok(()), "download of {len} bytes");
        assert_eq!(dict.value, new, "download of {len} bytes");
        assert_eq!(dict.writes, 1);
        assert_eq!(frames, frames_for(len), "download of {len} bytes");
        assert!(!client.is_active() && !server.is_active());
    }
}

proptest! {
    /// Any value up to the capacity, any object, either direction, with a client and a
    /// server reused across transfers.
    #[test]
    fn any_value_round_trips(
        values in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..=CAPACITY), 1..6),
        index in any::<u16>(),
        sub in any::<u8>(),
    ) {
        let addr = ObjectAddr::new(index, sub);
        let mut client = Client::new();
        let mut server = Server::new();
        for value in values {
            let mut dict = Dict { addr, ..Dict::string(&value) };
            let first = client.start_upload(addr);
            let (result, _) = exchange(&mut client, first, &mut server, &mut dict);
            prop_assert_eq!(result, Ok(()));
            prop_assert_eq!(client.data(), &value[..]);
            let reversed: Vec<u8> = value.iter().rev().copied().collect();
            let first = client.start_download(addr, &reversed).unwrap();
            let (result, _) = exchange(&mut client, first, &mut server, &mut dict);
            prop_assert_eq!(result, Ok(()));
            prop_assert_eq!(&dict.value, &reversed);
        }
    }

    /// Every 8-byte frame: decodes to a value or a typed error; what decodes re-encodes to a
    /// frame that decodes to the same value.
    #[test]
    fn decoders_are_total_and_re_encode(frame in any::<[u8; 8]>()) {
        if let Ok(r) = Request::decode(&frame) {
            prop_assert_eq!(Request::decode(&r.encode()), Ok(r));
        }
        if let Ok(r) = Response::decode(&frame) {
            prop_assert_eq!(Response::decode(&r.encode()), Ok(r));
        }
    }

    /// A client fed arbitrary responses never panics, never holds more than its capacity
    /// and ends within a bounded number of frames or keeps asking for one frame at a time.
    #[test]
    fn client_survives_arbitrary_responses(frames in proptest::collection::vec(any::<[u8; 8]>(), 1..50)) {
        let mut client = Client::new();
        client.start_upload(NAME);
        for f in frames {
            let _ = client.on_response(&f);
            prop_assert!(client.data().len() <= CAPACITY);
        }
    }
}

#[test]
fn frames_byte_by_byte() {
    // Initiate upload response, segmented, size 17 (0x41); an upload segment request, toggle
    // 0 (0x60) and 1 (0x70); the last upload segment with 3 bytes (t = 1, n = 4, c = 1: 0x19).
    let r = Response::InitiateUpload {
        addr: NAME,
        data: Initiate::Sized(17),
    };
    assert_eq!(r.encode(), [0x41, 0x08, 0x10, 0x00, 17, 0, 0, 0]);
    assert_eq!(
        Request::UploadSegment { toggle: false }.encode(),
        [0x60, 0, 0, 0, 0, 0, 0, 0]
    );
    assert_eq!(
        Request::UploadSegment { toggle: true }.encode(),
        [0x70, 0, 0, 0, 0, 0, 0, 0]
    );
    let last = Response::UploadSegment {
        toggle: true,
        segment: Segment::new(b"abc").unwrap(),
        last: true,
    };
    assert_eq!(last.encode(), [0x19, b'a', b'b', b'c', 0, 0, 0, 0]);
    // A full segment, t = 0, not last: 0x00.
    let full = Request::DownloadSegment {
        toggle: false,
        segment: Segment::new(b"1234567").unwrap(),
        last: false,
    };
    assert_eq!(
        full.encode(),
        [0x00, b'1', b'2', b'3', b'4', b'5', b'6', b'7']
    );
    // Initiate download, segmented, size 300 (0x21); without a size (0x20).
    let init = Request::InitiateDownload {
        addr: NAME,
        data: Initiate::Sized(300),
    };
    assert_eq!(init.encode(), [0x21, 0x08, 0x10, 0x00, 0x2C, 0x01, 0, 0]);
    let unsized_init = Request::InitiateDownload {
        addr: NAME,
        data: Initiate::Unsized,
    };
    assert_eq!(unsized_init.encode(), [0x20, 0x08, 0x10, 0, 0, 0, 0, 0]);
    // Download segment responses: 0x20 and 0x30.
    assert_eq!(
        Response::DownloadSegment { toggle: false }.encode(),
        [0x20, 0, 0, 0, 0, 0, 0, 0]
    );
    assert_eq!(
        Response::DownloadSegment { toggle: true }.encode(),
        [0x30, 0, 0, 0, 0, 0, 0, 0]
    );
    for frame in [r.encode(), last.encode()] {
        assert!(Response::decode(&frame).is_ok());
    }
    for frame in [full.encode(), init.encode(), unsized_init.encode()] {
        assert!(Request::decode(&frame).is_ok());
    }
    // The expedited frames decode as expedited initiates.
    let exp = SdoRequest::Download {
        addr: NAME,
        data: SdoData::u16(7),
    };
    assert_eq!(
        Request::decode(&exp.encode()),
        Ok(Request::InitiateDownload {
            addr: NAME,
            data: Initiate::Expedited(SdoData::u16(7)),
        })
    );
}

#[test]
fn strict_decoding() {
    // A segment with n = 4 and a non-zero unused byte.
    assert_eq!(
        Response::decode(&[0x19, 1, 2, 3, 9, 0, 0, 0]),
        Err(SdoError::ReservedBitsSet { command: 0x19 })
    );
    // Upload segment request with low bits or data.
    assert_eq!(
        Request::decode(&[0x61, 0, 0, 0, 0, 0, 0, 0]),
        Err(SdoError::ReservedBitsSet { command: 0x61 })
    );
    assert_eq!(
        Request::decode(&[0x60, 0, 0, 0, 0, 0, 0, 1]),
        Err(SdoError::ReservedBitsSet { command: 0x60 })
    );
    // Segmented initiate with n set, or unsized with bytes 4–7 not zero.
    assert_eq!(
        Request::decode(&[0x25, 0x08, 0x10, 0, 9, 0, 0, 0]),
        Err(SdoError::ReservedBitsSet { command: 0x25 })
    );
    assert_eq!(
        Response::decode(&[0x40, 0x08, 0x10, 0, 9, 0, 0, 0]),
        Err(SdoError::ReservedBitsSet { command: 0x40 })
    );
    // Block transfer and command 7, both directions; a short frame.
    for cmd in [0xA0u8, 0xC0, 0xE0] {
        assert_eq!(
            Request::decode(&[cmd, 0, 0, 0, 0, 0, 0, 0]),
            Err(SdoError::UnsupportedCommand { command: cmd })
        );
        assert_eq!(
            Response::decode(&[cmd, 0, 0, 0, 0, 0, 0, 0]),
            Err(SdoError::UnsupportedCommand { command: cmd })
        );
    }
    assert_eq!(
        Request::decode(&[0x60; 7]),
        Err(SdoError::WrongLength { len: 7 })
    );
}

#[test]
fn client_toggle_mismatch_aborts_with_0503() {
    let mut client = Client::new();
    client.start_upload(NAME);
    assert!(matches!(
        client.on_response(
            &Response::InitiateUpload {
                addr: NAME,
                data: Initiate::Sized(10)
            }
            .encode()
        ),
        Ok(Step::Send([0x60, ..]))
    ));
    // The server answers the first request (t = 0) with t = 1.
    let wrong = Response::UploadSegment {
        toggle: true,
        segment: Segment::new(b"1234567").unwrap(),
        last: false,
    };
    let e = client.on_response(&wrong.encode()).unwrap_err();
    assert_eq!(e, TransferError::ToggleMismatch);
    assert_eq!(e.abort_code(), Some(SdoAbortCode::ToggleBitNotAlternated));
    assert!(!client.is_active());
    assert_eq!(
        client.abort(e.abort_code().unwrap()),
        [0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05]
    );
    assert_eq!(
        client.on_response(&wrong.encode()),
        Err(TransferError::NotActive)
    );
}

#[test]
fn client_refuses_what_does_not_fit() {
    let mut client = Client::new();
    client.start_upload(NAME);
    let big = Response::InitiateUpload {
        addr: NAME,
        data: Initiate::Sized(CAPACITY as u32 + 1),
    };
    let e = client.on_response(&big.encode()).unwrap_err();
    assert_eq!(e, TransferError::TooLong { size: CAPACITY + 1 });
    assert_eq!(e.abort_code(), Some(SdoAbortCode::OutOfMemory));
    // Unsized: the segment that would pass the capacity.
    client.start_upload(NAME);
    let unsized_init = Response::InitiateUpload {
        addr: NAME,
        data: Initiate::Unsized,
    };
    assert!(client.on_response(&unsized_init.encode()).is_ok());
    let mut toggle = false;
    let mut received = 0;
    let e = loop {
        let seg = Response::UploadSegment {
            toggle,
            segment: Segment::new(b"abcdefg").unwrap(),
            last: false,
        };
        match client.on_response(&seg.encode()) {
            Ok(Step::Send(_)) => received += SEGMENT_LEN,
            Ok(Step::Done) => panic!("an unterminated upload completed"),
            Err(e) => break e,
        }
        toggle = !toggle;
        assert!(received <= CAPACITY);
    };
    assert_eq!(
        e,
        TransferError::TooLong {
            size: received + SEGMENT_LEN
        }
    );
    assert!(received + SEGMENT_LEN > CAPACITY);
    // A download longer than the buffer is refused before a frame is sent.
    assert_eq!(
        client.start_download(NAME, &[0; CAPACITY + 1]),
        Err(TransferError::TooLong { size: CAPACITY + 1 })
    );
}

#[test]
fn client_checks_size_object_and_command() {
    let mut client = Client::new();
    // Fewer bytes than announced.
    client.start_upload(NAME);
    client
        .on_response(
            &Response::InitiateUpload {
                addr: NAME,
                data: Initiate::Sized(9),
            }
            .encode(),
        )
        .unwrap();
    let short = Response::UploadSegment {
        toggle: false,
        segment: Segment::new(b"abc").unwrap(),
        last: true,
    };
    let e = client.on_response(&short.encode()).unwrap_err();
    assert_eq!(
        e,
        TransferError::SizeMismatch {
            indicated: 9,
            received: 3
        }
    );
    assert_eq!(e.abort_code(), Some(SdoAbortCode::TypeLengthMismatch));
    // The response names another object.
    client.start_upload(NAME);
    let other = ObjectAddr::new(0x1009, 0);
    let e = client
        .on_response(
            &Response::InitiateUpload {
                addr: other,
                data: Initiate::Sized(9),
            }
            .encode(),
        )
        .unwrap_err();
    assert_eq!(e, TransferError::WrongObject { addr: other });
    // A download response to an upload.
    client.start_upload(NAME);
    let e = client
        .on_response(&Response::InitiateDownload { addr: NAME }.encode())
        .unwrap_err();
    assert_eq!(e, TransferError::Unexpected { command: 0x60 });
    assert_eq!(e.abort_code(), Some(SdoAbortCode::InvalidCommand));
    // The server aborts: its code, and nothing to send back.
    client.start_download(NAME, b"a long name").unwrap();
    let abort = Response::Abort {
        addr: NAME,
        code: SdoAbortCode::ReadOnly,
    };
    let e = client.on_response(&abort.encode()).unwrap_err();
    assert_eq!(e, TransferError::Aborted(SdoAbortCode::ReadOnly));
    assert_eq!(e.abort_code(), None);
    // A block-transfer answer is a frame error.
    client.start_upload(NAME);
    assert_eq!(
        client.on_response(&[0xC0, 0x08, 0x10, 0, 0, 0, 0, 0]),
        Err(TransferError::Frame(SdoError::UnsupportedCommand {
            command: 0xC0
        }))
    );
}

fn answer(server: &mut Server, dict: &mut Dict, request: Request) -> Option<Response> {
    server
        .on_request(&request.encode(), dict)
        .map(|r| Response::decode(&r).unwrap())
}

fn abort_of(code: SdoAbortCode, addr: ObjectAddr) -> Option<Response> {
    Some(Response::Abort { addr, code })
}

#[test]
fn server_aborts_what_a_real_drive_aborts() {
    let mut server = Server::new();
    let mut dict = Dict::string(b"sea-reference-em-torque");
    // Toggle not alternated in an upload: 0x0503_0000, naming the object.
    assert!(matches!(
        answer(
            &mut server,
            &mut dict,
            Request::InitiateUpload { addr: NAME }
        ),
        Some(Response::InitiateUpload {
            data: Initiate::Sized(23),
            ..
        })
    ));
    assert!(
        answer(
            &mut server,
            &mut dict,
            Request::UploadSegment { toggle: false }
        )
        .is_some()
    );
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::UploadSegment { toggle: false }
        ),
        abort_of(SdoAbortCode::ToggleBitNotAlternated, NAME)
    );
    assert!(!server.is_active());
    // A segment outside a transfer: 0x0504_0001, no object.
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::UploadSegment { toggle: false }
        ),
        abort_of(SdoAbortCode::InvalidCommand, ObjectAddr::new(0, 0))
    );
    // Block upload / download initiate: 0x0504_0001 naming the object.
    assert_eq!(
        Response::decode(
            &server
                .on_request(&[0xA4, 0x08, 0x10, 0, 0x7F, 0, 0, 0], &mut dict)
                .unwrap()
        ),
        Ok(Response::Abort {
            addr: NAME,
            code: SdoAbortCode::InvalidCommand
        })
    );
    assert_eq!(
        Response::decode(
            &server
                .on_request(&[0xC2, 0x08, 0x10, 0, 30, 0, 0, 0], &mut dict)
                .unwrap()
        ),
        Ok(Response::Abort {
            addr: NAME,
            code: SdoAbortCode::InvalidCommand
        })
    );
    // Segments longer than announced: 0x0607_0010, and nothing written.
    let init = Request::InitiateDownload {
        addr: NAME,
        data: Initiate::Sized(5),
    };
    assert_eq!(
        answer(&mut server, &mut dict, init),
        Some(Response::InitiateDownload { addr: NAME })
    );
    let seg = Request::DownloadSegment {
        toggle: false,
        segment: Segment::new(b"abcdef").unwrap(),
        last: true,
    };
    assert_eq!(
        answer(&mut server, &mut dict, seg),
        abort_of(SdoAbortCode::TypeLengthMismatch, NAME)
    );
    // Fewer than announced.
    answer(&mut server, &mut dict, init);
    let seg = Request::DownloadSegment {
        toggle: false,
        segment: Segment::new(b"abc").unwrap(),
        last: true,
    };
    assert_eq!(
        answer(&mut server, &mut dict, seg),
        abort_of(SdoAbortCode::TypeLengthMismatch, NAME)
    );
    assert_eq!(dict.writes, 0);
    // Toggle not alternated in a download.
    answer(
        &mut server,
        &mut dict,
        Request::InitiateDownload {
            addr: NAME,
            data: Initiate::Unsized,
        },
    );
    let seg = Request::DownloadSegment {
        toggle: true,
        segment: Segment::new(b"abc").unwrap(),
        last: true,
    };
    assert_eq!(
        answer(&mut server, &mut dict, seg),
        abort_of(SdoAbortCode::ToggleBitNotAlternated, NAME)
    );
    // Larger than the buffer, unsized: 0x0504_0005 at the segment that passes it.
    answer(
        &mut server,
        &mut dict,
        Request::InitiateDownload {
            addr: NAME,
            data: Initiate::Unsized,
        },
    );
    let mut toggle = false;
    let last = loop {
        let seg = Request::DownloadSegment {
            toggle,
            segment: Segment::new(b"1234567").unwrap(),
            last: false,
        };
        let r = answer(&mut server, &mut dict, seg);
        if !matches!(r, Some(Response::DownloadSegment { .. })) {
            break r;
        }
        toggle = !toggle;
    };
    assert_eq!(last, abort_of(SdoAbortCode::OutOfMemory, NAME));
    // Announced larger than the buffer: refused at the initiate.
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::InitiateDownload {
                addr: NAME,
                data: Initiate::Sized(CAPACITY as u32 + 1)
            }
        ),
        abort_of(SdoAbortCode::OutOfMemory, NAME)
    );
    // The object's own aborts at the initiate: unknown, read-only, fixed length.
    let other = ObjectAddr::new(0x1009, 0);
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::InitiateUpload { addr: other }
        ),
        abort_of(SdoAbortCode::ObjectDoesNotExist, other)
    );
    dict.fixed = Some(4);
    assert_eq!(
        answer(&mut server, &mut dict, init),
        abort_of(SdoAbortCode::LengthTooHigh, NAME)
    );
    dict.writable = false;
    assert_eq!(
        answer(&mut server, &mut dict, init),
        abort_of(SdoAbortCode::ReadOnly, NAME)
    );
    // A client's abort is not answered and ends the transfer; so is a frame that is not
    // 8 bytes.
    dict.writable = true;
    dict.fixed = None;
    answer(
        &mut server,
        &mut dict,
        Request::InitiateUpload { addr: NAME },
    );
    assert!(server.is_active());
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::Abort {
                addr: NAME,
                code: SdoAbortCode::Timeout
            }
        ),
        None
    );
    assert!(!server.is_active());
    assert_eq!(server.on_request(&[0x40, 0x08, 0x10], &mut dict), None);
    assert_eq!(dict.writes, 0);
}

#[test]
fn an_empty_value_is_one_empty_segment() {
    let mut server = Server::new();
    let mut dict = Dict::string(b"");
    assert_eq!(
        answer(
            &mut server,
            &mut dict,
            Request::InitiateUpload { addr: NAME }
        ),
        Some(Response::InitiateUpload {
            addr: NAME,
            data: Initiate::Sized(0)
        })
    );
    assert_eq!(
        server.on_request(
            &Request::UploadSegment { toggle: false }.encode(),
            &mut dict
        ),
        Some([0x0F, 0, 0, 0, 0, 0, 0, 0])
    );
}
