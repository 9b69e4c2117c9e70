//! Segmented SDO (CiA 301 §7.2.4.3): values longer than the four bytes of an expedited
//! transfer (VISIBLE_STRING objects such as 0x1008 device name, DOMAINs, long parameters).
//!
//! The frames: a client → server [`Request`] and a server → client [`Response`] cover every
//! SDO command but block transfer (initiate with expedited data, with a size or without,
//! download and upload segments, abort); and two sans-I/O state machines, stepped one frame
//! at a time with fixed buffers of [`CAPACITY`] bytes, no allocation, no panic and a bounded
//! amount of work per frame: [`Client`] (the daemon's side: upload and download of up to
//! `CAPACITY` bytes) and [`Server`] (the emulated drive's side, over an [`ObjectAccess`]).
//!
//! Byte 0 of a segment is `ccs/scs (3 bits) | t | n (3 bits) | c`: `t` the toggle bit, which
//! starts at 0 and alternates with every segment; `n` the number of the seven data bytes that
//! carry no data; `c` set on the last segment. An initiate with `e = 0` announces a
//! segmented transfer, its size in bytes 4–7 when `s = 1`. Bytes that carry no data must be
//! zero, as in the expedited decoders of [`crate::sdo`]; block transfer commands (5, 6) and 7
//! are [`SdoError::UnsupportedCommand`]. These decoders never return `SdoError::Segmented`.
//!
//! A transfer fails with a typed [`TransferError`]; [`TransferError::abort_code`] is the
//! abort the failing side sends (CiA 301 table 22), [`Client::abort`] its frame. A server
//! answers what it cannot serve with an abort, never with silence (0x0504_0001 for a block
//! transfer or a segment outside a transfer, 0x0503_0000 for a toggle bit not alternated,
//! 0x0607_0010 for segments that do not add up to the size announced).

use crate::sdo::{
    self, ObjectAddr, SDO_LEN, SdoAbortCode, SdoData, SdoError, SdoRequest, SdoResponse,
};

/// The most bytes one transfer carries, either side (a buffer of this size in each state
/// machine). Enough for the identity strings and the vendor parameters of CiA 402 drives.
pub const CAPACITY: usize = 256;

/// Data bytes in one segment.
pub const SEGMENT_LEN: usize = 7;

/// The data of one segment: 0–7 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Segment {
    bytes: [u8; SEGMENT_LEN],
    len: u8,
}

impl Segment {
    /// A segment of 0–7 bytes; `None` for more.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        if bytes.len() > SEGMENT_LEN {
            return None;
        }
        let mut b = [0u8; SEGMENT_LEN];
        for (dst, src) in b.iter_mut().zip(bytes) {
            *dst = *src;
        }
        Some(Self {
            bytes: b,
            len: bytes.len() as u8,
        })
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len as usize).unwrap_or(&[])
    }

    /// Number of data bytes, 0–7.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the segment carries no data (the one segment of an empty value).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What an initiate (a download request, an upload response) says of the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Initiate {
    /// Expedited (`e = 1`): the data itself, 1–4 bytes.
    Expedited(SdoData),
    /// Segmented with the size indicated (`e = 0, s = 1`), in bytes.
    Sized(u32),
    /// Segmented, size not indicated (`e = 0, s = 0`).
    Unsized,
}

/// A client → server SDO frame (0x600 + node).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Request {
    /// Initiate download (ccs 1).
    InitiateDownload {
        /// The object to write.
        addr: ObjectAddr,
        /// Expedited data or the segmented transfer's size.
        data: Initiate,
    },
    /// Download segment (ccs 0).
    DownloadSegment {
        /// The toggle bit.
        toggle: bool,
        /// The data.
        segment: Segment,
        /// `c`: no more segments follow.
        last: bool,
    },
    /// Initiate upload (ccs 2).
    InitiateUpload {
        /// The object to read.
        addr: ObjectAddr,
    },
    /// Upload segment request (ccs 3).
    UploadSegment {
        /// The toggle bit.
        toggle: bool,
    },
    /// Abort transfer (ccs 4).
    Abort {
        /// The object concerned.
        addr: ObjectAddr,
        /// Why.
        code: SdoAbortCode,
    },
}

/// A server → client SDO frame (0x580 + node).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Response {
    /// Initiate upload response (scs 2).
    InitiateUpload {
        /// The object read.
        addr: ObjectAddr,
        /// Expedited data or the segmented transfer's size.
        data: Initiate,
    },
    /// Upload segment response (scs 0).
    UploadSegment {
        /// The toggle bit (that of the request answered).
        toggle: bool,
        /// The data.
        segment: Segment,
        /// `c`: no more segments follow.
        last: bool,
    },
    /// Initiate download response (scs 3).
    InitiateDownload {
        /// The object written.
        addr: ObjectAddr,
    },
    /// Download segment response (scs 1).
    DownloadSegment {
        /// The toggle bit (that of the segment confirmed).
        toggle: bool,
    },
    /// Abort transfer (scs 4).
    Abort {
        /// The object concerned.
        addr: ObjectAddr,
        /// Why.
        code: SdoAbortCode,
    },
}

const ABORT: u8 = 4;

fn initiate_decode(cmd: u8, d: [u8; 4]) -> Result<Initiate, SdoError> {
    let reserved = Err(SdoError::ReservedBitsSet { command: cmd });
    if cmd & 0x10 != 0 {
        return reserved;
    }
    if cmd & 0x02 != 0 {
        return sdo::expedited_data(cmd, d).map(Initiate::Expedited);
    }
    // e = 0: n is not used.
    if cmd & 0x0C != 0 {
        return reserved;
    }
    if cmd & 0x01 != 0 {
        Ok(Initiate::Sized(u32::from_le_bytes(d)))
    } else if d == [0; 4] {
        Ok(Initiate::Unsized)
    } else {
        reserved
    }
}

fn initiate_encode(specifier: u8, addr: ObjectAddr, data: &Initiate) -> [u8; SDO_LEN] {
    match *data {
        Initiate::Expedited(d) => {
            let mut b = [0u8; 4];
            for (dst, src) in b.iter_mut().zip(d.as_bytes()) {
                *dst = *src;
            }
            sdo::frame(sdo::expedited_command(specifier, &d), addr, b)
        }
        Initiate::Sized(size) => sdo::frame((specifier << 5) | 0x01, addr, size.to_le_bytes()),
        Initiate::Unsized => sdo::frame(specifier << 5, addr, [0; 4]),
    }
}

/// A segment frame: toggle, data and last flag from byte 0 (`n` the unused bytes, which must
/// be zero).
fn segment_decode(data: &[u8; SDO_LEN]) -> Result<(bool, Segment, bool), SdoError> {
    let cmd = data[0];
    let n = usize::from((cmd >> 1) & 0x07);
    let (_, payload) = data.split_at(1);
    let (used, unused) = payload.split_at(SEGMENT_LEN - n);
    if unused.iter().any(|&b| b != 0) {
        return Err(SdoError::ReservedBitsSet { command: cmd });
    }
    let segment = Segment::new(used).ok_or(SdoError::ReservedBitsSet { command: cmd })?;
    Ok((cmd & 0x10 != 0, segment, cmd & 0x01 != 0))
}

fn segment_encode(specifier: u8, toggle: bool, segment: &Segment, last: bool) -> [u8; SDO_LEN] {
    let n = (SEGMENT_LEN - segment.len()) as u8;
    let mut out = [0u8; SDO_LEN];
    out[0] = (specifier << 5) | (u8::from(toggle) << 4) | (n << 1) | u8::from(last);
    let (_, rest) = out.split_at_mut(1);
    for (dst, src) in rest.iter_mut().zip(segment.as_bytes()) {
        *dst = *src;
    }
    out
}

/// A frame with only byte 0 meaningful (`ccs/scs | t`, the rest zero), its toggle bit.
fn toggle_only(data: &[u8; SDO_LEN]) -> Result<bool, SdoError> {
    let cmd = data[0];
    if cmd & 0x0F != 0 || data.iter().skip(1).any(|&b| b != 0) {
        return Err(SdoError::ReservedBitsSet { command: cmd });
    }
    Ok(cmd & 0x10 != 0)
}

fn toggle_frame(specifier: u8, toggle: bool) -> [u8; SDO_LEN] {
    let mut out = [0u8; SDO_LEN];
    out[0] = (specifier << 5) | (u8::from(toggle) << 4);
    out
}

fn eight(data: &[u8]) -> Result<&[u8; SDO_LEN], SdoError> {
    data.try_into()
        .map_err(|_| SdoError::WrongLength { len: data.len() })
}

impl Request {
    /// Decodes the payload of a frame with COB-ID 0x600 + node.
    pub fn decode(data: &[u8]) -> Result<Self, SdoError> {
        let bytes = eight(data)?;
        let (cmd, addr, d) = sdo::split(data)?;
        match cmd >> 5 {
            0 => {
                let (toggle, segment, last) = segment_decode(bytes)?;
                Ok(Self::DownloadSegment {
                    toggle,
                    segment,
                    last,
                })
            }
            1 => initiate_decode(cmd, d).map(|data| Self::InitiateDownload { addr, data }),
            2 => match SdoRequest::decode(data)? {
                SdoRequest::Upload { addr } => Ok(Self::InitiateUpload { addr }),
                _ => Err(SdoError::UnsupportedCommand { command: cmd }),
            },
            3 => toggle_only(bytes).map(|toggle| Self::UploadSegment { toggle }),
            ABORT => sdo::abort(cmd, addr, d).map(|(addr, code)| Self::Abort { addr, code }),
            _ => Err(SdoError::UnsupportedCommand { command: cmd }),
        }
    }

    /// The eight payload bytes.
    pub fn encode(&self) -> [u8; SDO_LEN] {
        match *self {
            Self::InitiateDownload { addr, ref data } => initiate_encode(1, addr, data),
            Self::DownloadSegment {
                toggle,
                ref segment,
                last,
            } => segment_encode(0, toggle, segment, last),
            Self::InitiateUpload { addr } => SdoRequest::Upload { addr }.encode(),
            Self::UploadSegment { toggle } => toggle_frame(3, toggle),
            Self::Abort { addr, code } => SdoRequest::Abort { addr, code }.encode(),
        }
    }
}

impl Response {
    /// Decodes the payload of a frame with COB-ID 0x580 + node.
    pub fn decode(data: &[u8]) -> Result<Self, SdoError> {
        let bytes = eight(data)?;
        let (cmd, addr, d) = sdo::split(data)?;
        match cmd >> 5 {
            0 => {
                let (toggle, segment, last) = segment_decode(bytes)?;
                Ok(Self::UploadSegment {
                    toggle,
                    segment,
                    last,
                })
            }
            1 => toggle_only(bytes).map(|toggle| Self::DownloadSegment { toggle }),
            2 => initiate_decode(cmd, d).map(|data| Self::InitiateUpload { addr, data }),
            3 => match SdoResponse::decode(data)? {
                SdoResponse::Download { addr } => Ok(Self::InitiateDownload { addr }),
                _ => Err(SdoError::UnsupportedCommand { command: cmd }),
            },
            ABORT => sdo::abort(cmd, addr, d).map(|(addr, code)| Self::Abort { addr, code }),
            _ => Err(SdoError::UnsupportedCommand { command: cmd }),
        }
    }

    /// The eight payload bytes.
    pub fn encode(&self) -> [u8; SDO_LEN] {
        match *self {
            Self::InitiateUpload { addr, ref data } => initiate_encode(2, addr, data),
            Self::UploadSegment {
                toggle,
                ref segment,
                last,
            } => segment_encode(0, toggle, segment, last),
            Self::InitiateDownload { addr } => SdoResponse::Download { addr }.encode(),
            Self::DownloadSegment { toggle } => toggle_frame(1, toggle),
            Self::Abort { addr, code } => SdoResponse::Abort { addr, code }.encode(),
        }
    }
}

/// The next segment of the value `buf[..len]` from byte `sent`: up to 7 bytes, and where it
/// ends.
fn segment_at(buf: &[u8; CAPACITY], sent: usize, len: usize) -> (Segment, usize) {
    let end = (sent + SEGMENT_LEN).min(len);
    let segment = buf
        .get(sent..end)
        .and_then(Segment::new)
        .unwrap_or(Segment {
            bytes: [0; SEGMENT_LEN],
            len: 0,
        });
    (segment, end)
}

/// Why a transfer failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransferError {
    /// A frame arrived while no transfer is in progress (a late or stray frame).
    NotActive,
    /// The frame does not decode (length, reserved bits, a block or undefined command).
    Frame(SdoError),
    /// The other side aborted the transfer with this code.
    Aborted(SdoAbortCode),
    /// The toggle bit did not alternate.
    ToggleMismatch,
    /// The value is longer than [`CAPACITY`] bytes.
    TooLong {
        /// Its length (announced or reached), bytes.
        size: usize,
    },
    /// The segments do not add up to the size the initiate announced.
    SizeMismatch {
        /// The size announced, bytes.
        indicated: usize,
        /// The bytes received (so far, when more than announced).
        received: usize,
    },
    /// The initiate response names another object than the request.
    WrongObject {
        /// The object it names.
        addr: ObjectAddr,
    },
    /// A valid frame that is not an answer to the transfer's last frame.
    Unexpected {
        /// Its byte 0.
        command: u8,
    },
}

impl TransferError {
    /// The abort code the side that detected the error sends (CiA 301 table 22), `None` when
    /// nothing is sent (the other side aborted, or there was no transfer to abort).
    pub const fn abort_code(&self) -> Option<SdoAbortCode> {
        match *self {
            Self::NotActive | Self::Aborted(_) => None,
            Self::Frame(_) | Self::Unexpected { .. } => Some(SdoAbortCode::InvalidCommand),
            Self::ToggleMismatch => Some(SdoAbortCode::ToggleBitNotAlternated),
            Self::TooLong { .. } => Some(SdoAbortCode::OutOfMemory),
            Self::SizeMismatch { .. } => Some(SdoAbortCode::TypeLengthMismatch),
            Self::WrongObject { .. } => Some(SdoAbortCode::General),
        }
    }
}

/// What the client does next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Send this request (0x600 + node) and wait for its response.
    Send([u8; SDO_LEN]),
    /// The transfer is complete: an upload's value is [`Client::data`].
    Done,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ClientPhase {
    Idle,
    UploadInitiate,
    UploadSegments,
    DownloadInitiate,
    DownloadSegments,
}

/// The client side of one SDO channel: one upload or download at a time, up to [`CAPACITY`]
/// bytes, expedited when the value fits four bytes (a download of 1–4 bytes; an upload the
/// server answers expedited), segmented otherwise. Sans-I/O: the caller sends the frames it
/// returns and feeds it the responses of 0x580 + node; it keeps the time (a transfer that
/// waits too long is ended with [`Client::abort`] and [`SdoAbortCode::Timeout`]). Build it
/// once and reuse it: starting a transfer allocates nothing and each response is O(1) work
/// plus the copy of at most seven bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Client {
    phase: ClientPhase,
    addr: ObjectAddr,
    buf: [u8; CAPACITY],
    /// Upload: bytes received; download: the value's length.
    len: usize,
    /// Download: bytes sent so far.
    sent: usize,
    /// The toggle bit of the segment last requested or sent.
    toggle: bool,
    /// Upload: the size the server announced.
    size: Option<usize>,
}

impl Default for Client {
    fn default() -> Self {
        Self::new()
    }
}

impl Client {
    /// An idle client.
    pub const fn new() -> Self {
        Self {
            phase: ClientPhase::Idle,
            addr: ObjectAddr::new(0, 0),
            buf: [0; CAPACITY],
            len: 0,
            sent: 0,
            toggle: false,
            size: None,
        }
    }

    /// Starts reading `addr` (ending any transfer in progress): the initiate upload request
    /// to send.
    pub fn start_upload(&mut self, addr: ObjectAddr) -> [u8; SDO_LEN] {
        self.begin(ClientPhase::UploadInitiate, addr, 0);
        Request::InitiateUpload { addr }.encode()
    }

    /// Starts writing `data` to `addr` (ending any transfer in progress): the initiate
    /// download request to send, expedited for 1–4 bytes, else segmented with the size
    /// indicated; [`TransferError::TooLong`] for more than [`CAPACITY`] bytes.
    pub fn start_download(
        &mut self,
        addr: ObjectAddr,
        data: &[u8],
    ) -> Result<[u8; SDO_LEN], TransferError> {
        let Some(dst) = self.buf.get_mut(..data.len()) else {
            self.phase = ClientPhase::Idle;
            return Err(TransferError::TooLong { size: data.len() });
        };
        dst.copy_from_slice(data);
        self.begin(ClientPhase::DownloadInitiate, addr, data.len());
        let initiate = match SdoData::new(data) {
            Some(d) => Initiate::Expedited(d),
            None => Initiate::Sized(data.len() as u32),
        };
        Ok(Request::InitiateDownload {
            addr,
            data: initiate,
        }
        .encode())
    }

    fn begin(&mut self, phase: ClientPhase, addr: ObjectAddr, len: usize) {
        self.phase = phase;
        self.addr = addr;
        self.len = len;
        self.sent = 0;
        self.toggle = false;
        self.size = None;
    }

    /// Whether a transfer is in progress (waiting for a response).
    pub fn is_active(&self) -> bool {
        self.phase != ClientPhase::Idle
    }

    /// The object of the current (or last) transfer.
    pub const fn addr(&self) -> ObjectAddr {
        self.addr
    }

    /// The value of the last upload, once [`Step::Done`] (what has arrived before that).
    pub fn data(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// Ends the transfer: the abort request to send for its object (a timeout, the caller
    /// giving up, or the code of a [`TransferError`]).
    pub fn abort(&mut self, code: SdoAbortCode) -> [u8; SDO_LEN] {
        self.phase = ClientPhase::Idle;
        Request::Abort {
            addr: self.addr,
            code,
        }
        .encode()
    }

    fn fail(&mut self, error: TransferError) -> Result<Step, TransferError> {
        self.phase = ClientPhase::Idle;
        Err(error)
    }

    fn done(&mut self) -> Result<Step, TransferError> {
        self.phase = ClientPhase::Idle;
        Ok(Step::Done)
    }

    /// Steps the transfer with a response (the payload of a frame on 0x580 + node): the next
    /// request, done, or why the transfer failed (it has then ended; send
    /// `abort(code)` for the error's [`TransferError::abort_code`]).
    pub fn on_response(&mut self, payload: &[u8]) -> Result<Step, TransferError> {
        if self.phase == ClientPhase::Idle {
            return Err(TransferError::NotActive);
        }
        let response = match Response::decode(payload) {
            Ok(r) => r,
            Err(e) => return self.fail(TransferError::Frame(e)),
        };
        let command = payload.first().copied().unwrap_or(0);
        match (self.phase, response) {
            (_, Response::Abort { code, .. }) => self.fail(TransferError::Aborted(code)),
            (ClientPhase::UploadInitiate, Response::InitiateUpload { addr, data }) => {
                if addr != self.addr {
                    return self.fail(TransferError::WrongObject { addr });
                }
                self.upload_initiated(data)
            }
            (
                ClientPhase::UploadSegments,
                Response::UploadSegment {
                    toggle,
                    segment,
                    last,
                },
            ) => self.upload_segment(toggle, &segment, last),
            (ClientPhase::DownloadInitiate, Response::InitiateDownload { addr }) => {
                if addr != self.addr {
                    return self.fail(TransferError::WrongObject { addr });
                }
                if SdoData::new(self.data()).is_some() {
                    return self.done();
                }
                self.phase = ClientPhase::DownloadSegments;
                Ok(self.next_download_segment())
            }
            (ClientPhase::DownloadSegments, Response::DownloadSegment { toggle }) => {
                if toggle != self.toggle {
                    return self.fail(TransferError::ToggleMismatch);
                }
                if self.sent == self.len {
                    return self.done();
                }
                self.toggle = !self.toggle;
                Ok(self.next_download_segment())
            }
            _ => self.fail(TransferError::Unexpected { command }),
        }
    }

    fn upload_initiated(&mut self, data: Initiate) -> Result<Step, TransferError> {
        match data {
            Initiate::Expedited(d) => {
                let bytes = d.as_bytes();
                if let Some(dst) = self.buf.get_mut(..bytes.len()) {
                    dst.copy_from_slice(bytes);
                }
                self.len = bytes.len();
                self.done()
            }
            Initiate::Sized(size) => {
                let size = usize::try_from(size).unwrap_or(usize::MAX);
                if size > CAPACITY {
                    return self.fail(TransferError::TooLong { size });
                }
                self.size = Some(size);
                self.phase = ClientPhase::UploadSegments;
                Ok(Step::Send(
                    Request::UploadSegment { toggle: false }.encode(),
                ))
            }
            Initiate::Unsized => {
                self.phase = ClientPhase::UploadSegments;
                Ok(Step::Send(
                    Request::UploadSegment { toggle: false }.encode(),
                ))
            }
        }
    }

    fn upload_segment(
        &mut self,
        toggle: bool,
        segment: &Segment,
        last: bool,
    ) -> Result<Step, TransferError> {
        if toggle != self.toggle {
            return self.fail(TransferError::ToggleMismatch);
        }
        let received = self.len + segment.len();
        if let Some(indicated) = self.size
            && (received > indicated || (last && received != indicated))
        {
            return self.fail(TransferError::SizeMismatch {
                indicated,
                received,
            });
        }
        let Some(dst) = self.buf.get_mut(self.len..received) else {
            return self.fail(TransferError::TooLong { size: received });
        };
        dst.copy_from_slice(segment.as_bytes());
        self.len = received;
        if last {
            return self.done();
        }
        self.toggle = !self.toggle;
        Ok(Step::Send(
            Request::UploadSegment {
                toggle: self.toggle,
            }
            .encode(),
        ))
    }

    fn next_download_segment(&mut self) -> Step {
        let (segment, end) = segment_at(&self.buf, self.sent, self.len);
        self.sent = end;
        Step::Send(
            Request::DownloadSegment {
                toggle: self.toggle,
                segment,
                last: end == self.len,
            }
            .encode(),
        )
    }
}

/// The object dictionary behind a [`Server`].
pub trait ObjectAccess {
    /// Reads the value of `addr` into `buf`: its length in bytes, or why not (unknown
    /// object, write-only, …). A value longer than [`CAPACITY`] is aborted with 0x0504_0005.
    fn read(&mut self, addr: ObjectAddr, buf: &mut [u8; CAPACITY]) -> Result<usize, SdoAbortCode>;

    /// Whether a segmented download of `size` bytes (`None`: not indicated) to `addr` may
    /// start: checked at the initiate, before any segment is taken.
    fn check_download(&mut self, addr: ObjectAddr, size: Option<usize>)
    -> Result<(), SdoAbortCode>;

    /// Writes the complete value `data` to `addr` (an expedited download, or the last
    /// segment of a segmented one).
    fn write(&mut self, addr: ObjectAddr, data: &[u8]) -> Result<(), SdoAbortCode>;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ServerPhase {
    Idle,
    Uploading,
    Downloading,
}

/// The server side of one SDO channel (what a drive runs): expedited and segmented upload
/// and download over an [`ObjectAccess`], up to [`CAPACITY`] bytes; block transfer refused
/// (0x0504_0001). An upload reads the whole value at its initiate (so a live value is one
/// sample); a value of 1–4 bytes goes expedited, any other length segmented with its size.
/// A new initiate ends a transfer in progress; an abort from the client ends it silently.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Server {
    phase: ServerPhase,
    addr: ObjectAddr,
    buf: [u8; CAPACITY],
    /// Upload: the value's length; download: bytes received.
    len: usize,
    /// Upload: bytes sent.
    sent: usize,
    /// The toggle bit the next segment must carry.
    toggle: bool,
    /// Download: the size announced.
    size: Option<usize>,
}

impl Default for Server {
    fn default() -> Self {
        Self::new()
    }
}

impl Server {
    /// An idle server.
    pub const fn new() -> Self {
        Self {
            phase: ServerPhase::Idle,
            addr: ObjectAddr::new(0, 0),
            buf: [0; CAPACITY],
            len: 0,
            sent: 0,
            toggle: false,
            size: None,
        }
    }

    /// Whether a segmented transfer is in progress.
    pub fn is_active(&self) -> bool {
        self.phase != ServerPhase::Idle
    }

    fn abort(&mut self, addr: ObjectAddr, code: SdoAbortCode) -> Option<[u8; SDO_LEN]> {
        self.phase = ServerPhase::Idle;
        Some(Response::Abort { addr, code }.encode())
    }

    /// The object an abort of this request names: an initiate's own (its bytes 1–3), else
    /// the transfer's (a segment names none), 0000:00 outside a transfer.
    fn multiplexer(&self, data: &[u8]) -> ObjectAddr {
        let &[cmd, i0, i1, sub, ..] = data else {
            return ObjectAddr::new(0, 0);
        };
        let initiate = match cmd >> 5 {
            1 | 2 => true,
            5 => cmd & 0x03 == 0,
            6 => cmd & 0x01 == 0,
            _ => false,
        };
        if initiate {
            ObjectAddr::new(u16::from_le_bytes([i0, i1]), sub)
        } else {
            self.transfer_addr()
        }
    }

    /// The object of the transfer in progress, 0000:00 outside a transfer.
    fn transfer_addr(&self) -> ObjectAddr {
        if self.is_active() {
            self.addr
        } else {
            ObjectAddr::new(0, 0)
        }
    }

    /// Answers a request (the payload of a frame on 0x600 + node): the response to send, or
    /// `None` for what is not answered (a frame that is not 8 bytes, a client's abort).
    pub fn on_request(
        &mut self,
        payload: &[u8],
        od: &mut impl ObjectAccess,
    ) -> Option<[u8; SDO_LEN]> {
        let request = match Request::decode(payload) {
            Ok(r) => r,
            Err(SdoError::WrongLength { .. }) => return None,
            Err(SdoError::ReservedBitsSet { command }) if command >> 5 == ABORT => return None,
            Err(_) => {
                let addr = self.multiplexer(payload);
                return self.abort(addr, SdoAbortCode::InvalidCommand);
            }
        };
        match request {
            Request::Abort { .. } => {
                self.phase = ServerPhase::Idle;
                None
            }
            Request::InitiateUpload { addr } => self.initiate_upload(addr, od),
            Request::UploadSegment { toggle } => self.upload_segment(toggle),
            Request::InitiateDownload { addr, data } => self.initiate_download(addr, data, od),
            Request::DownloadSegment {
                toggle,
                segment,
                last,
            } => self.download_segment(toggle, &segment, last, od),
        }
    }

    fn initiate_upload(
        &mut self,
        addr: ObjectAddr,
        od: &mut impl ObjectAccess,
    ) -> Option<[u8; SDO_LEN]> {
        self.phase = ServerPhase::Idle;
        let len = match od.read(addr, &mut self.buf) {
            Ok(len) if len > CAPACITY => return self.abort(addr, SdoAbortCode::OutOfMemory),
            Ok(len) => len,
            Err(code) => return self.abort(addr, code),
        };
        let value = self.buf.get(..len).unwrap_or(&[]);
        if let Some(d) = SdoData::new(value) {
            return Some(
                Response::InitiateUpload {
                    addr,
                    data: Initiate::Expedited(d),
                }
                .encode(),
            );
        }
        self.phase = ServerPhase::Uploading;
        self.addr = addr;
        self.len = len;
        self.sent = 0;
        self.toggle = false;
        Some(
            Response::InitiateUpload {
                addr,
                data: Initiate::Sized(len as u32),
            }
            .encode(),
        )
    }

    fn upload_segment(&mut self, toggle: bool) -> Option<[u8; SDO_LEN]> {
        if self.phase != ServerPhase::Uploading {
            let addr = self.transfer_addr();
            return self.abort(addr, SdoAbortCode::InvalidCommand);
        }
        if toggle != self.toggle {
            return self.abort(self.addr, SdoAbortCode::ToggleBitNotAlternated);
        }
        let (segment, end) = segment_at(&self.buf, self.sent, self.len);
        self.sent = end;
        let last = end == self.len;
        if last {
            self.phase = ServerPhase::Idle;
        }
        self.toggle = !toggle;
        Some(
            Response::UploadSegment {
                toggle,
                segment,
                last,
            }
            .encode(),
        )
    }

    fn initiate_download(
        &mut self,
        addr: ObjectAddr,
        data: Initiate,
        od: &mut impl ObjectAccess,
    ) -> Option<[u8; SDO_LEN]> {
        self.phase = ServerPhase::Idle;
        let size = match data {
            Initiate::Expedited(d) => {
                return match od.write(addr, d.as_bytes()) {
                    Ok(()) => Some(Response::InitiateDownload { addr }.encode()),
                    Err(code) => self.abort(addr, code),
                };
            }
            Initiate::Sized(size) => Some(usize::try_from(size).unwrap_or(usize::MAX)),
            Initiate::Unsized => None,
        };
        if let Err(code) = od.check_download(addr, size) {
            return self.abort(addr, code);
        }
        if size.is_some_and(|s| s > CAPACITY) {
            return self.abort(addr, SdoAbortCode::OutOfMemory);
        }
        self.phase = ServerPhase::Downloading;
        self.addr = addr;
        self.len = 0;
        self.toggle = false;
        self.size = size;
        Some(Response::InitiateDownload { addr }.encode())
    }

    fn download_segment(
        &mut self,
        toggle: bool,
        segment: &Segment,
        last: bool,
        od: &mut impl ObjectAccess,
    ) -> Option<[u8; SDO_LEN]> {
        if self.phase != ServerPhase::Downloading {
            let addr = self.transfer_addr();
            return self.abort(addr, SdoAbortCode::InvalidCommand);
        }
        if toggle != self.toggle {
            return self.abort(self.addr, SdoAbortCode::ToggleBitNotAlternated);
        }
        let received = self.len + segment.len();
        let mismatch = self
            .size
            .is_some_and(|s| received > s || (last && received != s));
        if mismatch {
            return self.abort(self.addr, SdoAbortCode::TypeLengthMismatch);
        }
        let Some(dst) = self.buf.get_mut(self.len..received) else {
            return self.abort(self.addr, SdoAbortCode::OutOfMemory);
        };
        dst.copy_from_slice(segment.as_bytes());
        self.len = received;
        self.toggle = !toggle;
        if last {
            self.phase = ServerPhase::Idle;
            let value = self.buf.get(..received).unwrap_or(&[]);
            if let Err(code) = od.write(self.addr, value) {
                return self.abort(self.addr, code);
            }
        }
        Some(Response::DownloadSegment { toggle }.encode())
    }
}

#[cfg(test)]
mod tests;
