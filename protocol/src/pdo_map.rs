//! PDO maps described as data: which object sits at which byte offset, how wide, signed or
//! not, and the scale from the raw integer to SI (`raw × scale = SI value`).
//!
//! A map is validated once, when it is built ([`PdoMap::new`] is a `const fn`, so a map
//! written as a constant is checked at compile time); decoding and encoding through a valid
//! map are total: a value or a typed error, never a panic, no allocation. Values go to and
//! come from fixed-capacity arrays ([`PdoValues`], `&[f64]`) in map order.

use crate::cob::{NodeId, PdoChannel};
use crate::frame::{CLASSIC_MAX_LEN, FD_LENGTHS, FD_MAX_LEN, FrameKind};
use crate::pdo::{Pdo, PdoPayload};
use crate::sdo::ObjectAddr;

/// Most entries a map can hold (CiA 301 allows 64 per PDO; 16 covers every map of sead with
/// room to spare and keeps [`PdoMap`] and [`PdoValues`] small enough to copy).
pub const MAX_PDO_ENTRIES: usize = 16;

/// Width of a mapped value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Width {
    /// 8 bits (UNSIGNED8 / INTEGER8).
    Bits8,
    /// 16 bits (UNSIGNED16 / INTEGER16).
    Bits16,
    /// 32 bits (UNSIGNED32 / INTEGER32).
    Bits32,
}

impl Width {
    /// Bytes on the wire.
    pub const fn bytes(self) -> usize {
        match self {
            Self::Bits8 => 1,
            Self::Bits16 => 2,
            Self::Bits32 => 4,
        }
    }

    /// Bits on the wire.
    pub const fn bits(self) -> u8 {
        (self.bytes() * 8) as u8
    }
}

/// Classic CAN (≤ 8 bytes) or CAN FD (a valid FD length ≤ 64 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PdoFormat {
    /// Sent as classic CAN frames.
    Classic,
    /// Sent as CAN FD frames.
    Fd,
}

/// One mapped object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdoEntry {
    /// Which object (index, subindex).
    pub object: ObjectAddr,
    /// Byte offset in the PDO payload.
    pub offset: u8,
    /// Width on the wire (little-endian).
    pub width: Width,
    /// Two's-complement signed (INTEGERn) or unsigned (UNSIGNEDn).
    pub signed: bool,
    /// SI units per raw count: `SI = raw × scale`. Finite and positive.
    pub scale: f64,
}

impl PdoEntry {
    /// An entry.
    pub const fn new(
        object: ObjectAddr,
        offset: u8,
        width: Width,
        signed: bool,
        scale: f64,
    ) -> Self {
        Self {
            object,
            offset,
            width,
            signed,
            scale,
        }
    }

    /// One past the last byte this entry occupies.
    pub const fn end(&self) -> usize {
        self.offset as usize + self.width.bytes()
    }

    /// Smallest and largest raw value.
    pub const fn raw_range(&self) -> (i64, i64) {
        let bits = self.width.bits() as u32;
        if self.signed {
            (-(1i64 << (bits - 1)), (1i64 << (bits - 1)) - 1)
        } else {
            (0, (1i64 << bits) - 1)
        }
    }

    /// Smallest and largest SI value this entry can carry.
    pub fn si_range(&self) -> (f64, f64) {
        let (lo, hi) = self.raw_range();
        (lo as f64 * self.scale, hi as f64 * self.scale)
    }

    /// The CiA 301 mapping-parameter value of this entry (for objects 0x1600/0x1A00…):
    /// `index << 16 | subindex << 8 | bit length`.
    pub const fn mapping_value(&self) -> u32 {
        ((self.object.index as u32) << 16)
            | ((self.object.subindex as u32) << 8)
            | self.width.bits() as u32
    }
}

/// Why a map is not valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PdoMapError {
    /// A map with no entries.
    Empty,
    /// More than [`MAX_PDO_ENTRIES`] entries.
    TooManyEntries {
        /// How many were given.
        count: usize,
    },
    /// A classic map longer than 8 bytes.
    ClassicTooLong {
        /// The length given.
        len: u8,
    },
    /// An FD map whose length is not one of the FD lengths (0–8, 12, 16, 20, 24, 32, 48, 64).
    InvalidFdLength {
        /// The length given.
        len: u8,
    },
    /// An entry reaching past the map's length.
    EntryOutOfFrame {
        /// The entry's position in the map.
        entry: u8,
    },
    /// Two entries sharing bytes.
    Overlap {
        /// The earlier entry.
        first: u8,
        /// The later entry.
        second: u8,
    },
    /// The same object mapped twice.
    DuplicateObject {
        /// The earlier entry.
        first: u8,
        /// The later entry.
        second: u8,
    },
    /// A scale that is zero, negative, NaN or infinite.
    InvalidScale {
        /// The entry's position in the map.
        entry: u8,
    },
}

/// Why a payload could not be decoded through a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PdoDecodeError {
    /// The payload is not the map's length.
    WrongLength {
        /// Length received.
        len: usize,
        /// The map's length.
        expected: usize,
    },
    /// A classic frame for an FD map or the other way round.
    WrongFormat {
        /// The map's format.
        expected: PdoFormat,
    },
    /// A byte not covered by any entry is not zero.
    NonZeroPadding {
        /// Its offset.
        offset: u8,
    },
}

/// Why values could not be encoded through a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PdoEncodeError {
    /// Not exactly one value per entry.
    WrongValueCount {
        /// Values given.
        given: usize,
        /// Entries in the map.
        expected: usize,
    },
    /// A NaN or infinite value.
    NotFinite {
        /// The entry's position in the map.
        entry: u8,
    },
    /// A value that, rounded to the entry's resolution, does not fit its width.
    OutOfRange {
        /// The entry's position in the map.
        entry: u8,
    },
}

const PLACEHOLDER: PdoEntry = PdoEntry::new(ObjectAddr::new(0, 0), 0, Width::Bits8, false, 1.0);

/// A validated PDO map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdoMap {
    format: PdoFormat,
    len: u8,
    count: u8,
    /// Bit `i` set: byte `i` belongs to an entry.
    covered: u64,
    entries: [PdoEntry; MAX_PDO_ENTRIES],
}

const fn is_fd_length(len: u8) -> bool {
    let mut i = 0;
    while i < FD_LENGTHS.len() {
        if FD_LENGTHS[i] == len {
            return true;
        }
        i += 1;
    }
    false
}

const fn byte_mask(entry: &PdoEntry) -> u64 {
    // Caller has checked entry.end() <= 64.
    let width = entry.width.bytes() as u32;
    let bits = if width >= 64 {
        u64::MAX
    } else {
        (1u64 << width) - 1
    };
    bits << entry.offset
}

impl PdoMap {
    /// Validates and builds a map of `len` payload bytes: entries inside the frame, no two
    /// sharing a byte or an object, scales finite and positive, lengths valid for the format.
    pub const fn new(
        format: PdoFormat,
        len: u8,
        entries: &[PdoEntry],
    ) -> Result<Self, PdoMapError> {
        match format {
            PdoFormat::Classic if len as usize > CLASSIC_MAX_LEN => {
                return Err(PdoMapError::ClassicTooLong { len });
            }
            PdoFormat::Fd if len as usize > FD_MAX_LEN || !is_fd_length(len) => {
                return Err(PdoMapError::InvalidFdLength { len });
            }
            _ => {}
        }
        if entries.is_empty() {
            return Err(PdoMapError::Empty);
        }
        if entries.len() > MAX_PDO_ENTRIES {
            return Err(PdoMapError::TooManyEntries {
                count: entries.len(),
            });
        }
        let mut stored = [PLACEHOLDER; MAX_PDO_ENTRIES];
        let mut covered = 0u64;
        let mut i = 0;
        while i < entries.len() {
            let e = entries[i];
            if e.end() > len as usize {
                return Err(PdoMapError::EntryOutOfFrame { entry: i as u8 });
            }
            if !(e.scale.is_finite() && e.scale > 0.0) {
                return Err(PdoMapError::InvalidScale { entry: i as u8 });
            }
            let mask = byte_mask(&e);
            let mut j = 0;
            while j < i {
                let other = entries[j];
                if byte_mask(&other) & mask != 0 {
                    return Err(PdoMapError::Overlap {
                        first: j as u8,
                        second: i as u8,
                    });
                }
                if other.object.index == e.object.index
                    && other.object.subindex == e.object.subindex
                {
                    return Err(PdoMapError::DuplicateObject {
                        first: j as u8,
                        second: i as u8,
                    });
                }
                j += 1;
            }
            covered |= mask;
            stored[i] = e;
            i += 1;
        }
        Ok(Self {
            format,
            len,
            count: entries.len() as u8,
            covered,
            entries: stored,
        })
    }

    /// Classic or FD.
    pub const fn format(&self) -> PdoFormat {
        self.format
    }

    /// Payload length in bytes.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Always false: a valid map has at least one entry.
    pub const fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The entries, in map order (the order of values in [`PdoValues`] and of `encode`'s
    /// input).
    pub fn entries(&self) -> &[PdoEntry] {
        let (head, _) = self.entries.split_at(self.count as usize);
        head
    }

    /// Position of `object` in the map.
    pub fn position(&self, object: ObjectAddr) -> Option<usize> {
        self.entries().iter().position(|e| e.object == object)
    }

    /// Whether the entries, in map order, pack the payload from byte 0 without gaps (what a
    /// CANopen mapping object 0x1600/0x1A00 expresses without dummy entries).
    pub fn is_contiguous(&self) -> bool {
        let mut next = 0usize;
        for e in self.entries() {
            if e.offset as usize != next {
                return false;
            }
            next = e.end();
        }
        true
    }

    /// Decodes a payload into raw and SI values, strictly: exact length, padding zero.
    pub fn decode(&self, data: &[u8]) -> Result<PdoValues, PdoDecodeError> {
        if data.len() != self.len() {
            return Err(PdoDecodeError::WrongLength {
                len: data.len(),
                expected: self.len(),
            });
        }
        for (offset, &b) in data.iter().enumerate() {
            if b != 0 && self.covered & (1u64 << offset) == 0 {
                return Err(PdoDecodeError::NonZeroPadding {
                    offset: offset as u8,
                });
            }
        }
        let mut values = PdoValues::EMPTY;
        for (i, e) in self.entries().iter().enumerate() {
            let raw = read(data, e);
            values.raw[i] = raw;
            values.si[i] = raw as f64 * e.scale;
        }
        values.count = self.count;
        Ok(values)
    }

    /// Decodes a received PDO, checking its frame format against the map's.
    pub fn decode_pdo(&self, pdo: &Pdo) -> Result<PdoValues, PdoDecodeError> {
        let fd = matches!(pdo.kind(), FrameKind::Fd { .. });
        if fd != matches!(self.format, PdoFormat::Fd) {
            return Err(PdoDecodeError::WrongFormat {
                expected: self.format,
            });
        }
        self.decode(pdo.payload().as_bytes())
    }

    /// Encodes one SI value per entry, in map order: rounds to the nearest raw count (half
    /// away from zero) and range-checks against the entry's width.
    pub fn encode(&self, values: &[f64]) -> Result<PdoPayload, PdoEncodeError> {
        if values.len() != self.count as usize {
            return Err(PdoEncodeError::WrongValueCount {
                given: values.len(),
                expected: self.count as usize,
            });
        }
        let mut payload = PdoPayload::zeroed(self.len);
        for (i, (e, &v)) in self.entries().iter().zip(values).enumerate() {
            let raw = to_raw(e, v, i as u8)?;
            write(payload.raw_mut(), e, raw);
        }
        Ok(payload)
    }

    /// Encodes values into a ready-to-send PDO (classic, or FD with the given bit-rate switch).
    pub fn encode_pdo(
        &self,
        channel: PdoChannel,
        node: NodeId,
        brs: bool,
        values: &[f64],
    ) -> Result<Pdo, PdoEncodeError> {
        let payload = self.encode(values)?;
        let kind = match self.format {
            PdoFormat::Classic => FrameKind::Classic,
            PdoFormat::Fd => FrameKind::Fd { brs },
        };
        // A valid map's length always fits its format (checked in `new`).
        Ok(Pdo::from_checked_parts(channel, node, kind, payload))
    }
}

/// Converts an SI value to the entry's raw count, or says why it cannot.
fn to_raw(e: &PdoEntry, v: f64, entry: u8) -> Result<i64, PdoEncodeError> {
    if !v.is_finite() {
        return Err(PdoEncodeError::NotFinite { entry });
    }
    let q = v / e.scale;
    let (lo, hi) = e.raw_range();
    // Reject far-out values before rounding so the float → integer cast stays exact.
    if !(q > lo as f64 - 1.0 && q < hi as f64 + 1.0) {
        return Err(PdoEncodeError::OutOfRange { entry });
    }
    let raw = round_half_away(q);
    if raw < lo || raw > hi {
        return Err(PdoEncodeError::OutOfRange { entry });
    }
    Ok(raw)
}

/// Rounds to the nearest integer, halves away from zero (core has no `f64::round`). Only
/// called with |q| < 2³³, where the cast is exact.
fn round_half_away(q: f64) -> i64 {
    let t = q as i64;
    let frac = q - t as f64;
    if frac >= 0.5 {
        t.saturating_add(1)
    } else if frac <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

fn read(data: &[u8], e: &PdoEntry) -> i64 {
    let mut buf = [0u8; 4];
    let bytes = data.get(e.offset as usize..e.end()).unwrap_or(&[]);
    for (dst, src) in buf.iter_mut().zip(bytes) {
        *dst = *src;
    }
    let u = u32::from_le_bytes(buf);
    match (e.width, e.signed) {
        (Width::Bits8, true) => (u as u8 as i8) as i64,
        (Width::Bits16, true) => (u as u16 as i16) as i64,
        (Width::Bits32, true) => (u as i32) as i64,
        (_, false) => u as i64,
    }
}

fn write(buf: &mut [u8; FD_MAX_LEN], e: &PdoEntry, raw: i64) {
    let bytes = (raw as u32).to_le_bytes();
    if let Some(dst) = buf.get_mut(e.offset as usize..e.end()) {
        for (d, s) in dst.iter_mut().zip(bytes) {
            *d = s;
        }
    }
}

/// Decoded values of one PDO, in map order, stored inline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdoValues {
    count: u8,
    raw: [i64; MAX_PDO_ENTRIES],
    si: [f64; MAX_PDO_ENTRIES],
}

impl PdoValues {
    const EMPTY: Self = Self {
        count: 0,
        raw: [0; MAX_PDO_ENTRIES],
        si: [0.0; MAX_PDO_ENTRIES],
    };

    /// Number of values.
    pub const fn len(&self) -> usize {
        self.count as usize
    }

    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The raw integers, in map order.
    pub fn raw(&self) -> &[i64] {
        let (head, _) = self.raw.split_at(self.len());
        head
    }

    /// The SI values (`raw × scale`), in map order.
    pub fn si(&self) -> &[f64] {
        let (head, _) = self.si.split_at(self.len());
        head
    }

    /// The raw value of `object`, if `map` (the map these values came from) carries it.
    pub fn raw_of(&self, map: &PdoMap, object: ObjectAddr) -> Option<i64> {
        map.position(object)
            .and_then(|i| self.raw().get(i).copied())
    }

    /// The SI value of `object`, if `map` (the map these values came from) carries it.
    pub fn si_of(&self, map: &PdoMap, object: ObjectAddr) -> Option<f64> {
        map.position(object).and_then(|i| self.si().get(i).copied())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: ObjectAddr = ObjectAddr::new(0x6041, 0);
    const B: ObjectAddr = ObjectAddr::new(0x2000, 0);
    const C: ObjectAddr = ObjectAddr::new(0x6064, 0);

    fn map3() -> PdoMap {
        PdoMap::new(
            PdoFormat::Classic,
            8,
            &[
                PdoEntry::new(A, 0, Width::Bits16, false, 1.0),
                PdoEntry::new(B, 2, Width::Bits16, true, 0.5e-6),
                PdoEntry::new(C, 4, Width::Bits32, true, 1e-7),
            ],
        )
        .unwrap()
    }

    #[test]
    fn decodes_little_endian_signed_and_scaled() {
        let m = map3();
        let v = m
            .decode(&[0x37, 0x06, 0x18, 0xFC, 0x40, 0x42, 0x0F, 0x00])
            .unwrap();
        assert_eq!(v.raw(), &[0x0637, -1000, 1_000_000]);
        assert_eq!(v.si()[0], 1591.0);
        assert!((v.si()[1] - -0.5e-3).abs() < 1e-15);
        assert!((v.si()[2] - 0.1).abs() < 1e-12);
        assert_eq!(v.raw_of(&m, B), Some(-1000));
        assert_eq!(v.si_of(&m, ObjectAddr::new(0x1234, 0)), None);
        assert!(m.is_contiguous());
    }

    #[test]
    fn encode_rounds_half_away_from_zero() {
        let m = map3();
        // 0.75 µm = 1.5 counts → 2; −0.75 µm → −2; 1.2e-7 m = 1.2 counts → 1.
        let p = m.encode(&[6.0, 0.75e-6, 1.2e-7]).unwrap();
        assert_eq!(m.decode(p.as_bytes()).unwrap().raw(), &[6, 2, 1]);
        let p = m.encode(&[6.0, -0.75e-6, -1.2e-7]).unwrap();
        assert_eq!(m.decode(p.as_bytes()).unwrap().raw(), &[6, -2, -1]);
    }

    #[test]
    fn encode_range_checks_and_rejects_non_finite() {
        let m = map3();
        let max_defl = 32767.0 * 0.5e-6;
        assert!(m.encode(&[0.0, max_defl, 0.0]).is_ok());
        assert_eq!(
            m.encode(&[0.0, max_defl + 0.5e-6, 0.0]),
            Err(PdoEncodeError::OutOfRange { entry: 1 })
        );
        assert_eq!(
            m.encode(&[-1.0, 0.0, 0.0]),
            Err(PdoEncodeError::OutOfRange { entry: 0 })
        );
        assert_eq!(
            m.encode(&[65536.0, 0.0, 0.0]),
            Err(PdoEncodeError::OutOfRange { entry: 0 })
        );
        assert_eq!(
            m.encode(&[0.0, f64::NAN, 0.0]),
            Err(PdoEncodeError::NotFinite { entry: 1 })
        );
        assert_eq!(
            m.encode(&[0.0, 0.0, f64::NEG_INFINITY]),
            Err(PdoEncodeError::NotFinite { entry: 2 })
        );
        assert_eq!(
            m.encode(&[1e300, 0.0, 0.0]),
            Err(PdoEncodeError::OutOfRange { entry: 0 })
        );
        assert_eq!(
            m.encode(&[0.0, 0.0]),
            Err(PdoEncodeError::WrongValueCount {
                given: 2,
                expected: 3
            })
        );
    }

    #[test]
    fn strict_decode() {
        let m = map3();
        assert_eq!(
            m.decode(&[0; 7]),
            Err(PdoDecodeError::WrongLength {
                len: 7,
                expected: 8
            })
        );
        let padded = PdoMap::new(
            PdoFormat::Fd,
            12,
            &[PdoEntry::new(A, 0, Width::Bits16, false, 1.0)],
        )
        .unwrap();
        let mut data = [0u8; 12];
        assert!(padded.decode(&data).is_ok());
        data[11] = 1;
        assert_eq!(
            padded.decode(&data),
            Err(PdoDecodeError::NonZeroPadding { offset: 11 })
        );
        assert!(padded.is_contiguous());
    }

    #[test]
    fn map_validation() {
        let e = |obj, off, w| PdoEntry::new(obj, off, w, false, 1.0);
        assert_eq!(
            PdoMap::new(PdoFormat::Classic, 8, &[]),
            Err(PdoMapError::Empty)
        );
        assert_eq!(
            PdoMap::new(PdoFormat::Classic, 9, &[e(A, 0, Width::Bits8)]),
            Err(PdoMapError::ClassicTooLong { len: 9 })
        );
        assert_eq!(
            PdoMap::new(PdoFormat::Fd, 10, &[e(A, 0, Width::Bits8)]),
            Err(PdoMapError::InvalidFdLength { len: 10 })
        );
        assert_eq!(
            PdoMap::new(PdoFormat::Fd, 72, &[e(A, 0, Width::Bits8)]),
            Err(PdoMapError::InvalidFdLength { len: 72 })
        );
        assert_eq!(
            PdoMap::new(PdoFormat::Classic, 8, &[e(A, 6, Width::Bits32)]),
            Err(PdoMapError::EntryOutOfFrame { entry: 0 })
        );
        assert_eq!(
            PdoMap::new(
                PdoFormat::Classic,
                8,
                &[e(A, 0, Width::Bits32), e(B, 3, Width::Bits8)]
            ),
            Err(PdoMapError::Overlap {
                first: 0,
                second: 1
            })
        );
        assert_eq!(
            PdoMap::new(
                PdoFormat::Classic,
                8,
                &[e(A, 0, Width::Bits8), e(A, 1, Width::Bits8)]
            ),
            Err(PdoMapError::DuplicateObject {
                first: 0,
                second: 1
            })
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(
                PdoMap::new(
                    PdoFormat::Classic,
                    8,
                    &[PdoEntry::new(A, 0, Width::Bits8, true, bad)]
                ),
                Err(PdoMapError::InvalidScale { entry: 0 })
            );
        }
        let many = [e(A, 0, Width::Bits8); MAX_PDO_ENTRIES + 1];
        assert_eq!(
            PdoMap::new(PdoFormat::Fd, 64, &many),
            Err(PdoMapError::TooManyEntries { count: 17 })
        );
    }

    #[test]
    fn a_full_64_byte_map_is_valid() {
        let mut entries = [PLACEHOLDER; MAX_PDO_ENTRIES];
        for (i, e) in entries.iter_mut().enumerate() {
            *e = PdoEntry::new(
                ObjectAddr::new(0x2000 + i as u16, 0),
                (i * 4) as u8,
                Width::Bits32,
                true,
                1.0,
            );
        }
        let m = PdoMap::new(PdoFormat::Fd, 64, &entries).unwrap();
        let values: [f64; MAX_PDO_ENTRIES] = core::array::from_fn(|i| i as f64 - 8.0);
        let p = m.encode(&values).unwrap();
        assert_eq!(p.len(), 64);
        assert_eq!(m.decode(p.as_bytes()).unwrap().si(), &values);
    }

    #[test]
    fn mapping_value_follows_cia_301() {
        let e = PdoEntry::new(ObjectAddr::new(0x6041, 0), 0, Width::Bits16, false, 1.0);
        assert_eq!(e.mapping_value(), 0x6041_0010);
        let e = PdoEntry::new(ObjectAddr::new(0x6064, 0), 4, Width::Bits32, true, 1.0);
        assert_eq!(e.mapping_value(), 0x6064_0020);
        assert_eq!(e.raw_range(), (i32::MIN as i64, i32::MAX as i64));
    }
}
