//! Expedited SDO (CiA 301 §7.2.4.3): 8-byte frames, client → server on 0x600 + node and
//! server → client on 0x580 + node. Byte 0 is the command specifier, bytes 1–2 the object
//! index (LE), byte 3 the subindex, bytes 4–7 data (LE) or the abort code.
//!
//! Only expedited transfers (≤ 4 data bytes) are supported; a segmented or block transfer
//! decodes to [`SdoError::Segmented`] or [`SdoError::UnsupportedCommand`].

/// An object dictionary address.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectAddr {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub subindex: u8,
}

impl ObjectAddr {
    /// An address.
    pub const fn new(index: u16, subindex: u8) -> Self {
        Self { index, subindex }
    }
}

/// 1–4 data bytes of an expedited transfer, little-endian as on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SdoData {
    bytes: [u8; 4],
    len: u8,
}

impl SdoData {
    /// Data from 1–4 bytes; `None` for 0 or more than 4.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        if bytes.is_empty() || bytes.len() > 4 {
            return None;
        }
        let mut b = [0u8; 4];
        for (dst, src) in b.iter_mut().zip(bytes) {
            *dst = *src;
        }
        Some(Self {
            bytes: b,
            len: bytes.len() as u8,
        })
    }

    /// A UNSIGNED8 / INTEGER8 value.
    pub const fn u8(v: u8) -> Self {
        Self {
            bytes: [v, 0, 0, 0],
            len: 1,
        }
    }

    /// A UNSIGNED16 / INTEGER16 value.
    pub const fn u16(v: u16) -> Self {
        let b = v.to_le_bytes();
        Self {
            bytes: [b[0], b[1], 0, 0],
            len: 2,
        }
    }

    /// A UNSIGNED32 / INTEGER32 value.
    pub const fn u32(v: u32) -> Self {
        Self {
            bytes: v.to_le_bytes(),
            len: 4,
        }
    }

    /// An INTEGER8 value.
    pub const fn i8(v: i8) -> Self {
        Self::u8(v as u8)
    }

    /// An INTEGER16 value.
    pub const fn i16(v: i16) -> Self {
        Self::u16(v as u16)
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        let (head, _) = self.bytes.split_at(self.len as usize);
        head
    }

    /// Number of data bytes, 1–4.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Always false: expedited data has at least one byte.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The value zero-extended to 32 bits (little-endian).
    pub const fn to_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }
}

/// CiA 301 SDO abort codes (table 22), unknown codes preserved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoAbortCode {
    /// 0x0503_0000: toggle bit not alternated.
    ToggleBitNotAlternated,
    /// 0x0504_0000: SDO protocol timed out.
    Timeout,
    /// 0x0504_0001: client/server command specifier not valid or unknown.
    InvalidCommand,
    /// 0x0504_0002: invalid block size.
    InvalidBlockSize,
    /// 0x0504_0003: invalid sequence number.
    InvalidSequenceNumber,
    /// 0x0504_0004: CRC error.
    CrcError,
    /// 0x0504_0005: out of memory.
    OutOfMemory,
    /// 0x0601_0000: unsupported access to an object.
    UnsupportedAccess,
    /// 0x0601_0001: attempt to read a write-only object.
    WriteOnly,
    /// 0x0601_0002: attempt to write a read-only object.
    ReadOnly,
    /// 0x0602_0000: object does not exist in the object dictionary.
    ObjectDoesNotExist,
    /// 0x0604_0041: object cannot be mapped to the PDO.
    NotMappable,
    /// 0x0604_0042: the number and length of the mapped objects would exceed the PDO length.
    PdoLengthExceeded,
    /// 0x0604_0043: general parameter incompatibility.
    ParameterIncompatible,
    /// 0x0604_0047: general internal incompatibility in the device.
    InternalIncompatibility,
    /// 0x0606_0000: access failed due to a hardware error.
    HardwareError,
    /// 0x0607_0010: data type does not match, length of service parameter does not match.
    TypeLengthMismatch,
    /// 0x0607_0012: data type does not match, length of service parameter too high.
    LengthTooHigh,
    /// 0x0607_0013: data type does not match, length of service parameter too low.
    LengthTooLow,
    /// 0x0609_0011: subindex does not exist.
    SubindexDoesNotExist,
    /// 0x0609_0030: invalid value for parameter (download only).
    InvalidValue,
    /// 0x0609_0031: value of parameter written too high.
    ValueTooHigh,
    /// 0x0609_0032: value of parameter written too low.
    ValueTooLow,
    /// 0x0609_0036: maximum value is less than minimum value.
    MaxLessThanMin,
    /// 0x060A_0023: resource not available: SDO connection.
    ResourceNotAvailable,
    /// 0x0800_0000: general error.
    General,
    /// 0x0800_0020: data cannot be transferred or stored to the application.
    CannotTransfer,
    /// 0x0800_0021: … because of local control.
    CannotTransferLocalControl,
    /// 0x0800_0022: … because of the present device state.
    CannotTransferDeviceState,
    /// 0x0800_0023: object dictionary dynamic generation fails or no object dictionary.
    NoObjectDictionary,
    /// 0x0800_0024: no data available.
    NoDataAvailable,
    /// A code not in CiA 301's table, kept as received.
    Other(u32),
}

/// The defined abort codes, their values and what they mean (CiA 301 table 22).
const ABORT_CODES: [(SdoAbortCode, u32, &str); 31] = [
    (
        SdoAbortCode::ToggleBitNotAlternated,
        0x0503_0000,
        "toggle bit not alternated",
    ),
    (SdoAbortCode::Timeout, 0x0504_0000, "SDO protocol timed out"),
    (
        SdoAbortCode::InvalidCommand,
        0x0504_0001,
        "client/server command specifier not valid or unknown",
    ),
    (
        SdoAbortCode::InvalidBlockSize,
        0x0504_0002,
        "invalid block size",
    ),
    (
        SdoAbortCode::InvalidSequenceNumber,
        0x0504_0003,
        "invalid sequence number",
    ),
    (SdoAbortCode::CrcError, 0x0504_0004, "CRC error"),
    (SdoAbortCode::OutOfMemory, 0x0504_0005, "out of memory"),
    (
        SdoAbortCode::UnsupportedAccess,
        0x0601_0000,
        "unsupported access to an object",
    ),
    (
        SdoAbortCode::WriteOnly,
        0x0601_0001,
        "attempt to read a write-only object",
    ),
    (
        SdoAbortCode::ReadOnly,
        0x0601_0002,
        "attempt to write a read-only object",
    ),
    (
        SdoAbortCode::ObjectDoesNotExist,
        0x0602_0000,
        "object does not exist in the object dictionary",
    ),
    (
        SdoAbortCode::NotMappable,
        0x0604_0041,
        "object cannot be mapped to the PDO",
    ),
    (
        SdoAbortCode::PdoLengthExceeded,
        0x0604_0042,
        "the number and length of the mapped objects would exceed the PDO length",
    ),
    (
        SdoAbortCode::ParameterIncompatible,
        0x0604_0043,
        "general parameter incompatibility",
    ),
    (
        SdoAbortCode::InternalIncompatibility,
        0x0604_0047,
        "general internal incompatibility in the device",
    ),
    (
        SdoAbortCode::HardwareError,
        0x0606_0000,
        "access failed due to a hardware error",
    ),
    (
        SdoAbortCode::TypeLengthMismatch,
        0x0607_0010,
        "data type does not match, length of service parameter does not match",
    ),
    (
        SdoAbortCode::LengthTooHigh,
        0x0607_0012,
        "data type does not match, length of service parameter too high",
    ),
    (
        SdoAbortCode::LengthTooLow,
        0x0607_0013,
        "data type does not match, length of service parameter too low",
    ),
    (
        SdoAbortCode::SubindexDoesNotExist,
        0x0609_0011,
        "subindex does not exist",
    ),
    (
        SdoAbortCode::InvalidValue,
        0x0609_0030,
        "invalid value for parameter (download only)",
    ),
    (
        SdoAbortCode::ValueTooHigh,
        0x0609_0031,
        "value of parameter written too high",
    ),
    (
        SdoAbortCode::ValueTooLow,
        0x0609_0032,
        "value of parameter written too low",
    ),
    (
        SdoAbortCode::MaxLessThanMin,
        0x0609_0036,
        "maximum value is less than minimum value",
    ),
    (
        SdoAbortCode::ResourceNotAvailable,
        0x060A_0023,
        "resource not available: SDO connection",
    ),
    (SdoAbortCode::General, 0x0800_0000, "general error"),
    (
        SdoAbortCode::CannotTransfer,
        0x0800_0020,
        "data cannot be transferred or stored to the application",
    ),
    (
        SdoAbortCode::CannotTransferLocalControl,
        0x0800_0021,
        "… because of local control",
    ),
    (
        SdoAbortCode::CannotTransferDeviceState,
        0x0800_0022,
        "… because of the present device state",
    ),
    (
        SdoAbortCode::NoObjectDictionary,
        0x0800_0023,
        "object dictionary dynamic generation fails or no object dictionary",
    ),
    (
        SdoAbortCode::NoDataAvailable,
        0x0800_0024,
        "no data available",
    ),
];

impl SdoAbortCode {
    /// The code for a raw value; undefined values become [`SdoAbortCode::Other`].
    pub fn from_raw(raw: u32) -> Self {
        ABORT_CODES
            .iter()
            .find(|(_, r, _)| *r == raw)
            .map_or(Self::Other(raw), |(c, _, _)| *c)
    }

    /// The raw 32-bit value.
    pub fn raw(self) -> u32 {
        if let Self::Other(raw) = self {
            return raw;
        }
        ABORT_CODES
            .iter()
            .find(|(c, _, _)| *c == self)
            .map_or(0, |(_, r, _)| *r)
    }

    /// What the code means, in CiA 301's words (for people: a bring-up that fails names it).
    pub fn meaning(self) -> &'static str {
        ABORT_CODES.iter().find(|(c, _, _)| *c == self).map_or(
            "an abort code CiA 301 does not define (see the drive's manual)",
            |(_, _, m)| *m,
        )
    }
}

/// A client → server (daemon → drive) expedited SDO request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Read an object (initiate upload, byte 0 = 0x40).
    Upload {
        /// The object to read.
        addr: ObjectAddr,
    },
    /// Write an object (initiate download, expedited, byte 0 = 0x23/0x27/0x2B/0x2F for
    /// 4/3/2/1 bytes).
    Download {
        /// The object to write.
        addr: ObjectAddr,
        /// The value.
        data: SdoData,
    },
    /// Abort the transfer (byte 0 = 0x80).
    Abort {
        /// The object concerned.
        addr: ObjectAddr,
        /// Why.
        code: SdoAbortCode,
    },
}

/// A server → client (drive → daemon) expedited SDO response.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// The value read (initiate upload response, expedited, byte 0 = 0x43/0x47/0x4B/0x4F).
    Upload {
        /// The object read.
        addr: ObjectAddr,
        /// Its value.
        data: SdoData,
    },
    /// The write was accepted (initiate download response, byte 0 = 0x60).
    Download {
        /// The object written.
        addr: ObjectAddr,
    },
    /// The transfer failed (byte 0 = 0x80).
    Abort {
        /// The object concerned.
        addr: ObjectAddr,
        /// Why.
        code: SdoAbortCode,
    },
}

/// Why an SDO frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoError {
    /// SDO frames carry exactly 8 bytes.
    WrongLength {
        /// The length received.
        len: usize,
    },
    /// A normal (segmented) initiate: expedited bit `e` is 0. Not supported.
    Segmented {
        /// Byte 0 received.
        command: u8,
    },
    /// A command specifier this subset does not speak (download/upload segment, block
    /// transfer, or undefined), for this direction.
    UnsupportedCommand {
        /// Byte 0 received.
        command: u8,
    },
    /// Reserved bits of byte 0 are set, or bytes that carry no data are not zero.
    ReservedBitsSet {
        /// Byte 0 received.
        command: u8,
    },
}

/// Length of every SDO frame.
pub const SDO_LEN: usize = 8;

const CS_ABORT: u8 = 0x80;
const CCS_DOWNLOAD: u8 = 1;
const CCS_UPLOAD: u8 = 2;
const SCS_UPLOAD: u8 = 2;
const SCS_DOWNLOAD: u8 = 3;
const CS_ABORT_SPECIFIER: u8 = 4;

fn split(data: &[u8]) -> Result<(u8, ObjectAddr, [u8; 4]), SdoError> {
    let &[cmd, i0, i1, sub, d0, d1, d2, d3] = data else {
        return Err(SdoError::WrongLength { len: data.len() });
    };
    Ok((
        cmd,
        ObjectAddr::new(u16::from_le_bytes([i0, i1]), sub),
        [d0, d1, d2, d3],
    ))
}

fn frame(cmd: u8, addr: ObjectAddr, data: [u8; 4]) -> [u8; SDO_LEN] {
    let i = addr.index.to_le_bytes();
    [
        cmd,
        i[0],
        i[1],
        addr.subindex,
        data[0],
        data[1],
        data[2],
        data[3],
    ]
}

/// Decodes expedited data from an initiate frame's command byte (bits 3–2 = n, bit 1 = e,
/// bit 0 = s) and its data bytes. Bytes that carry no data must be zero.
fn expedited_data(cmd: u8, data: [u8; 4]) -> Result<SdoData, SdoError> {
    let expedited = cmd & 0x02 != 0;
    let size_indicated = cmd & 0x01 != 0;
    if !expedited {
        return Err(SdoError::Segmented { command: cmd });
    }
    // e = 1, s = 0: an unspecified number of bytes; take all four.
    let len = if size_indicated {
        4 - ((cmd >> 2) & 0x3) as usize
    } else {
        4
    };
    if !size_indicated && cmd & 0x0C != 0 {
        return Err(SdoError::ReservedBitsSet { command: cmd });
    }
    let (used, unused) = data.split_at(len);
    if unused.iter().any(|&b| b != 0) {
        return Err(SdoError::ReservedBitsSet { command: cmd });
    }
    SdoData::new(used).ok_or(SdoError::ReservedBitsSet { command: cmd })
}

fn abort(cmd: u8, addr: ObjectAddr, data: [u8; 4]) -> Result<(ObjectAddr, SdoAbortCode), SdoError> {
    if cmd != CS_ABORT {
        return Err(SdoError::ReservedBitsSet { command: cmd });
    }
    Ok((addr, SdoAbortCode::from_raw(u32::from_le_bytes(data))))
}

fn expedited_command(specifier: u8, data: &SdoData) -> u8 {
    // n = number of bytes in 4..8 that do not contain data; e = 1; s = 1.
    let n = (4 - data.len() as u8) & 0x3;
    (specifier << 5) | (n << 2) | 0x03
}

impl SdoRequest {
    /// Decodes the payload of a frame with COB-ID 0x600 + node.
    pub fn decode(data: &[u8]) -> Result<Self, SdoError> {
        let (cmd, addr, d) = split(data)?;
        match cmd >> 5 {
            CCS_DOWNLOAD => {
                if cmd & 0x10 != 0 {
                    return Err(SdoError::ReservedBitsSet { command: cmd });
                }
                let data = expedited_data(cmd, d)?;
                Ok(Self::Download { addr, data })
            }
            CCS_UPLOAD => {
                if cmd != CCS_UPLOAD << 5 || d != [0; 4] {
                    return Err(SdoError::ReservedBitsSet { command: cmd });
                }
                Ok(Self::Upload { addr })
            }
            CS_ABORT_SPECIFIER => {
                abort(cmd, addr, d).map(|(addr, code)| Self::Abort { addr, code })
            }
            _ => Err(SdoError::UnsupportedCommand { command: cmd }),
        }
    }

    /// The eight payload bytes.
    pub fn encode(&self) -> [u8; SDO_LEN] {
        match *self {
            Self::Upload { addr } => frame(CCS_UPLOAD << 5, addr, [0; 4]),
            Self::Download { addr, data } => {
                frame(expedited_command(CCS_DOWNLOAD, &data), addr, data.bytes)
            }
            Self::Abort { addr, code } => frame(CS_ABORT, addr, code.raw().to_le_bytes()),
        }
    }

    /// The object this request concerns.
    pub const fn addr(&self) -> ObjectAddr {
        match *self {
            Self::Upload { addr } | Self::Download { addr, .. } | Self::Abort { addr, .. } => addr,
        }
    }
}

impl SdoResponse {
    /// Decodes the payload of a frame with COB-ID 0x580 + node.
    pub fn decode(data: &[u8]) -> Result<Self, SdoError> {
        let (cmd, addr, d) = split(data)?;
        match cmd >> 5 {
            SCS_UPLOAD => {
                if cmd & 0x10 != 0 {
                    return Err(SdoError::ReservedBitsSet { command: cmd });
                }
                let data = expedited_data(cmd, d)?;
                Ok(Self::Upload { addr, data })
            }
            SCS_DOWNLOAD => {
                if cmd != SCS_DOWNLOAD << 5 || d != [0; 4] {
                    return Err(SdoError::ReservedBitsSet { command: cmd });
                }
                Ok(Self::Download { addr })
            }
            CS_ABORT_SPECIFIER => {
                abort(cmd, addr, d).map(|(addr, code)| Self::Abort { addr, code })
            }
            _ => Err(SdoError::UnsupportedCommand { command: cmd }),
        }
    }

    /// The eight payload bytes.
    pub fn encode(&self) -> [u8; SDO_LEN] {
        match *self {
            Self::Upload { addr, data } => {
                frame(expedited_command(SCS_UPLOAD, &data), addr, data.bytes)
            }
            Self::Download { addr } => frame(SCS_DOWNLOAD << 5, addr, [0; 4]),
            Self::Abort { addr, code } => frame(CS_ABORT, addr, code.raw().to_le_bytes()),
        }
    }

    /// The object this response concerns.
    pub const fn addr(&self) -> ObjectAddr {
        match *self {
            Self::Upload { addr, .. } | Self::Download { addr } | Self::Abort { addr, .. } => addr,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODE: ObjectAddr = ObjectAddr::new(0x6060, 0);

    #[test]
    fn download_of_one_byte_is_2f() {
        let req = SdoRequest::Download {
            addr: MODE,
            data: SdoData::i8(10),
        };
        assert_eq!(req.encode(), [0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0]);
        assert_eq!(SdoRequest::decode(&req.encode()), Ok(req));
    }

    #[test]
    fn command_bytes_for_each_size() {
        let addr = ObjectAddr::new(0x1017, 0);
        for (data, req_cmd, resp_cmd) in [
            (SdoData::u32(0x0102_0304), 0x23, 0x43),
            (SdoData::new(&[1, 2, 3]).unwrap(), 0x27, 0x47),
            (SdoData::u16(100), 0x2B, 0x4B),
            (SdoData::u8(1), 0x2F, 0x4F),
        ] {
            let req = SdoRequest::Download { addr, data };
            assert_eq!(req.encode()[0], req_cmd);
            assert_eq!(SdoRequest::decode(&req.encode()), Ok(req));
            let resp = SdoResponse::Upload { addr, data };
            assert_eq!(resp.encode()[0], resp_cmd);
            assert_eq!(SdoResponse::decode(&resp.encode()), Ok(resp));
        }
    }

    #[test]
    fn upload_request_and_download_response() {
        let addr = ObjectAddr::new(0x1018, 1);
        let up = SdoRequest::Upload { addr };
        assert_eq!(up.encode(), [0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0]);
        assert_eq!(SdoRequest::decode(&up.encode()), Ok(up));
        let ack = SdoResponse::Download { addr };
        assert_eq!(ack.encode(), [0x60, 0x18, 0x10, 0x01, 0, 0, 0, 0]);
        assert_eq!(SdoResponse::decode(&ack.encode()), Ok(ack));
    }

    #[test]
    fn abort_codes_round_trip_and_unknown_are_kept() {
        for (code, raw, meaning) in ABORT_CODES {
            assert_eq!(SdoAbortCode::from_raw(raw), code);
            assert_eq!(code.raw(), raw);
            assert_eq!(code.meaning(), meaning);
        }
        assert_eq!(
            SdoAbortCode::NotMappable.meaning(),
            "object cannot be mapped to the PDO"
        );
        assert!(SdoAbortCode::Other(1).meaning().contains("does not define"));
        assert_eq!(
            SdoAbortCode::from_raw(0x1234_5678),
            SdoAbortCode::Other(0x1234_5678)
        );
        assert_eq!(SdoAbortCode::Other(0x1234_5678).raw(), 0x1234_5678);
        let abort = SdoResponse::Abort {
            addr: MODE,
            code: SdoAbortCode::ObjectDoesNotExist,
        };
        assert_eq!(
            abort.encode(),
            [0x80, 0x60, 0x60, 0x00, 0x00, 0x00, 0x02, 0x06]
        );
        assert_eq!(SdoResponse::decode(&abort.encode()), Ok(abort));
    }

    #[test]
    fn segmented_and_unsupported_commands_are_typed_errors() {
        // Initiate download, e = 0, s = 1: segmented.
        assert_eq!(
            SdoRequest::decode(&[0x21, 0x08, 0x10, 0, 10, 0, 0, 0]),
            Err(SdoError::Segmented { command: 0x21 })
        );
        // Initiate upload response, e = 0: segmented.
        assert_eq!(
            SdoResponse::decode(&[0x41, 0x08, 0x10, 0, 10, 0, 0, 0]),
            Err(SdoError::Segmented { command: 0x41 })
        );
        // Download segment (ccs 0), upload segment (ccs 3), block (5, 6), 7.
        for cmd in [0x00u8, 0x60, 0xA0, 0xC0, 0xE0] {
            assert_eq!(
                SdoRequest::decode(&[cmd, 0, 0, 0, 0, 0, 0, 0]),
                Err(SdoError::UnsupportedCommand { command: cmd })
            );
        }
        assert_eq!(
            SdoRequest::decode(&[0x40; 7]),
            Err(SdoError::WrongLength { len: 7 })
        );
    }

    #[test]
    fn reserved_bits_and_stray_bytes_are_rejected() {
        // Bit 4 of an initiate download.
        assert_eq!(
            SdoRequest::decode(&[0x3F, 0x60, 0x60, 0, 10, 0, 0, 0]),
            Err(SdoError::ReservedBitsSet { command: 0x3F })
        );
        // One data byte announced, a second non-zero byte present.
        assert_eq!(
            SdoRequest::decode(&[0x2F, 0x60, 0x60, 0, 10, 9, 0, 0]),
            Err(SdoError::ReservedBitsSet { command: 0x2F })
        );
        // Upload request with data.
        assert_eq!(
            SdoRequest::decode(&[0x40, 0x60, 0x60, 0, 1, 0, 0, 0]),
            Err(SdoError::ReservedBitsSet { command: 0x40 })
        );
        // Abort with low bits set.
        assert_eq!(
            SdoResponse::decode(&[0x81, 0, 0, 0, 0, 0, 0, 0]),
            Err(SdoError::ReservedBitsSet { command: 0x81 })
        );
    }

    #[test]
    fn unspecified_size_expedited_takes_four_bytes() {
        let r = SdoRequest::decode(&[0x22, 0x17, 0x10, 0, 0x64, 0, 0, 0]).unwrap();
        let SdoRequest::Download { data, .. } = r else {
            panic!("{r:?}")
        };
        assert_eq!(data.len(), 4);
        assert_eq!(data.to_u32(), 100);
    }
}
