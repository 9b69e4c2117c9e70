//! Segmented SDO: arbitrary frames into sea-protocol's segmented decoders and into its SDO
//! client and server state machines. Input: byte 0 selects the client's transfer (bit 0: a
//! download, else an upload of 0x1008), byte 1 the length of the value (the server's string
//! object, and the client's download), then 8-byte frames, each fed to the client as a
//! response and to the server as a request. No panic; every frame decodes both ways to a
//! value or a typed error, and what decodes re-encodes to a frame that decodes to the same
//! value; every frame the client or the server sends decodes as a request / response; the
//! client never holds more than `CAPACITY` bytes; an upload that completes holds at most what
//! the frames carried (7 bytes a frame).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_protocol::sdo::{ObjectAddr, SdoAbortCode};
use sea_protocol::sdo_segmented::{CAPACITY, Client, ObjectAccess, Request, Response, Server, Step};

const NAME: ObjectAddr = ObjectAddr::new(0x1008, 0);
const HEARTBEAT: ObjectAddr = ObjectAddr::new(0x1017, 0);

/// A string object (0x1008, writable) and a 2-byte parameter (0x1017).
struct Dict {
    name: Vec<u8>,
    heartbeat: [u8; 2],
}

impl ObjectAccess for Dict {
    fn read(&mut self, addr: ObjectAddr, buf: &mut [u8; CAPACITY]) -> Result<usize, SdoAbortCode> {
        let value: &[u8] = match addr {
            NAME => &self.name,
            HEARTBEAT => &self.heartbeat,
            _ => return Err(SdoAbortCode::ObjectDoesNotExist),
        };
        buf[..value.len()].copy_from_slice(value);
        Ok(value.len())
    }

    fn check_download(&mut self, addr: ObjectAddr, size: Option<usize>) -> Result<(), SdoAbortCode> {
        match (addr, size) {
            (NAME, _) | (HEARTBEAT, None | Some(2)) => Ok(()),
            (HEARTBEAT, Some(_)) => Err(SdoAbortCode::TypeLengthMismatch),
            _ => Err(SdoAbortCode::ObjectDoesNotExist),
        }
    }

    fn write(&mut self, addr: ObjectAddr, data: &[u8]) -> Result<(), SdoAbortCode> {
        self.check_download(addr, Some(data.len()))?;
        assert!(data.len() <= CAPACITY, "the server wrote more than its capacity");
        match addr {
            NAME => self.name = data.to_vec(),
            _ => self.heartbeat.copy_from_slice(data),
        }
        Ok(())
    }
}

fuzz_target!(|data: &[u8]| {
    let (&flags, rest) = data.split_first().unwrap_or((&0, &[]));
    let (&len, frames) = rest.split_first().unwrap_or((&0, &[]));
    let value: Vec<u8> = (0..len).map(|i| i.wrapping_mul(13)).collect();
    let mut dict = Dict {
        name: value.clone(),
        heartbeat: [100, 0],
    };
    let mut client = Client::new();
    let first = if flags & 1 == 1 {
        client.start_download(NAME, &value).expect("255 bytes fit")
    } else {
        client.start_upload(NAME)
    };
    assert!(Request::decode(&first).is_ok(), "the client's first request: {first:02X?}");
    let mut server = Server::new();
    let mut carried = 0usize;
    for frame in frames.chunks(8) {
        if let Ok(r) = Request::decode(frame) {
            assert_eq!(Request::decode(&r.encode()), Ok(r), "request re-encoding changed it");
        }
        if let Ok(r) = Response::decode(frame) {
            assert_eq!(Response::decode(&r.encode()), Ok(r), "response re-encoding changed it");
        }
        carried += 7;
        let was_active = client.is_active();
        match client.on_response(frame) {
            Ok(Step::Send(next)) => {
                assert!(Request::decode(&next).is_ok(), "the client sent {next:02X?}");
            }
            Ok(Step::Done) => {
                assert!(was_active);
                if flags & 1 == 0 {
                    assert!(client.data().len() <= carried, "more data than the frames carried");
                }
            }
            Err(e) => {
                if let Some(code) = e.abort_code() {
                    let abort = client.abort(code);
                    assert!(matches!(Request::decode(&abort), Ok(Request::Abort { .. })));
                }
            }
        }
        assert!(client.data().len() <= CAPACITY);
        if let Some(answer) = server.on_request(frame, &mut dict) {
            assert!(Response::decode(&answer).is_ok(), "the server sent {answer:02X?}");
            if let Ok(Response::Abort { .. }) = Response::decode(&answer) {
                assert!(!server.is_active(), "an abort ends the server's transfer");
            }
        }
    }
});
