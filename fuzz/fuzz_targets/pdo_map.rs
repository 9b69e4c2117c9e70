//! PDO maps as data: every default map of the reference node, and maps built from arbitrary
//! entries, decode arbitrary payloads and encode arbitrary values without a panic; what
//! decodes re-encodes to the same bytes, what encodes decodes to within half a count.
//!
//! Input layout: byte 0 selects the part. Even: a default map (byte 1: kind, direction and
//! format), then the payload. Odd: an arbitrary map (byte 1: format bit 0, entry count in
//! bits 1–5; byte 2: length selector; then 13 bytes per entry: index u16 LE, subindex,
//! offset, width selector, signed bit, scale f64 LE), then the payload. The rest of the
//! input is also read as f64 values to encode.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_protocol::frame::FD_LENGTHS;
use sea_protocol::pdo_map::{MAX_PDO_ENTRIES, PdoEntry, PdoFormat, PdoMap, Width};
use sea_protocol::reference_node::DriveKind;
use sea_protocol::sdo::ObjectAddr;

/// Scales inside which raw → SI → raw is exact (|raw| < 2³², the products and quotients stay
/// normal floats with a relative error of 2⁻⁵², far below half a count).
fn roundtrip_scale(scale: f64) -> bool {
    (2f64.powi(-60)..=2f64.powi(60)).contains(&scale)
}

fn default_map(sel: u8) -> PdoMap {
    let kind = DriveKind::ALL[usize::from(sel) % DriveKind::ALL.len()];
    let format = if sel & 0x10 != 0 {
        PdoFormat::Fd
    } else {
        PdoFormat::Classic
    };
    if sel & 0x20 != 0 {
        kind.tpdo(format)
    } else {
        kind.rpdo(format)
    }
}

/// Builds a map from the input; returns it (if valid) and the rest of the input.
fn arbitrary_map(
    data: &[u8],
) -> Option<(Result<PdoMap, sea_protocol::pdo_map::PdoMapError>, &[u8])> {
    let (&head, rest) = data.split_first()?;
    let (&len_sel, mut rest) = rest.split_first()?;
    let format = if head & 1 != 0 {
        PdoFormat::Fd
    } else {
        PdoFormat::Classic
    };
    // Up to MAX_PDO_ENTRIES + 1 entries, so the "too many" error is reachable too.
    let count = usize::from(head >> 1) % (MAX_PDO_ENTRIES + 2);
    let len = match format {
        PdoFormat::Classic => len_sel % 10, // 9 is one too long, on purpose
        PdoFormat::Fd if len_sel & 0x80 != 0 => len_sel & 0x7F, // any length, most invalid
        PdoFormat::Fd => FD_LENGTHS[usize::from(len_sel) % FD_LENGTHS.len()],
    };
    let mut entries =
        [PdoEntry::new(ObjectAddr::new(0, 0), 0, Width::Bits8, false, 1.0); MAX_PDO_ENTRIES + 1];
    for e in entries.iter_mut().take(count) {
        let (b, r) = rest.split_at_checked(13)?;
        rest = r;
        let width = match b[4] % 3 {
            0 => Width::Bits8,
            1 => Width::Bits16,
            _ => Width::Bits32,
        };
        let scale = f64::from_le_bytes(b[5..13].try_into().ok()?);
        *e = PdoEntry::new(
            ObjectAddr::new(u16::from_le_bytes([b[0], b[1]]), b[2]),
            b[3],
            width,
            b[4] & 0x80 != 0,
            scale,
        );
    }
    Some((PdoMap::new(format, len, &entries[..count]), rest))
}

/// What a valid map promises: entries inside the frame, disjoint, distinct objects, scales
/// finite and positive, a length valid for the format.
fn check_invariants(map: &PdoMap) {
    let len = map.len();
    match map.format() {
        PdoFormat::Classic => assert!(len <= 8),
        PdoFormat::Fd => assert!(FD_LENGTHS.contains(&(len as u8))),
    }
    let entries = map.entries();
    assert!(!entries.is_empty() && entries.len() <= MAX_PDO_ENTRIES);
    for (i, e) in entries.iter().enumerate() {
        assert!(e.end() <= len, "entry {i} past the frame");
        assert!(e.scale.is_finite() && e.scale > 0.0);
        for other in &entries[..i] {
            let disjoint =
                e.end() <= usize::from(other.offset) || other.end() <= usize::from(e.offset);
            assert!(disjoint, "entries share bytes");
            assert_ne!(e.object, other.object, "object mapped twice");
        }
        assert_eq!(map.position(e.object), Some(i));
    }
}

fn exercise(map: &PdoMap, payload: &[u8], values: &[f64]) {
    // Decode exactly the map's length (zero-filled if the input is short), and the raw tail.
    let mut bytes = [0u8; 64];
    for (d, s) in bytes.iter_mut().zip(payload) {
        *d = *s;
    }
    let exact = &bytes[..map.len()];
    for data in [exact, payload] {
        let Ok(decoded) = map.decode(data) else {
            continue;
        };
        assert_eq!(data.len(), map.len());
        assert_eq!(decoded.len(), map.entries().len());
        for (e, &raw) in map.entries().iter().zip(decoded.raw()) {
            let (lo, hi) = e.raw_range();
            assert!(lo <= raw && raw <= hi, "raw {raw} outside {lo}..={hi}");
        }
        if map.entries().iter().all(|e| roundtrip_scale(e.scale)) {
            let again = map.encode(decoded.si()).expect("decoded values re-encode");
            assert_eq!(again.as_bytes(), data, "decode → encode changed the bytes");
        }
    }
    // Encode arbitrary values (one per entry, taken cyclically from the input).
    let n = map.entries().len();
    let mut wanted = [0f64; MAX_PDO_ENTRIES];
    if !values.is_empty() {
        for (i, w) in wanted.iter_mut().take(n).enumerate() {
            *w = values[i % values.len()];
        }
    }
    let _ = map.encode(&wanted[..n.saturating_sub(1)]); // wrong count: an error, no panic
    if let Ok(payload) = map.encode(&wanted[..n]) {
        let decoded = map
            .decode(payload.as_bytes())
            .expect("encoded payload decodes");
        for ((e, &v), &si) in map.entries().iter().zip(&wanted[..n]).zip(decoded.si()) {
            assert!(v.is_finite());
            if roundtrip_scale(e.scale) {
                // Rounded to the nearest count: within half a count (plus float error).
                let tol = 0.5 * e.scale * (1.0 + 1e-9) + v.abs() * 1e-15;
                assert!(
                    (si - v).abs() <= tol,
                    "encoded {v}, decoded {si}, scale {}",
                    e.scale
                );
            }
        }
    }
}

fn values_of(data: &[u8]) -> ([f64; MAX_PDO_ENTRIES], usize) {
    let mut out = [0f64; MAX_PDO_ENTRIES];
    let mut n = 0;
    for (o, chunk) in out.iter_mut().zip(data.chunks_exact(8)) {
        *o = f64::from_le_bytes(chunk.try_into().unwrap_or([0; 8]));
        n += 1;
    }
    (out, n)
}

fuzz_target!(|data: &[u8]| {
    let Some((&part, rest)) = data.split_first() else {
        return;
    };
    if part & 1 == 0 {
        let Some((&sel, payload)) = rest.split_first() else {
            return;
        };
        let map = default_map(sel);
        check_invariants(&map);
        let (values, n) = values_of(payload);
        exercise(&map, payload, &values[..n]);
    } else if let Some((built, payload)) = arbitrary_map(rest) {
        if let Ok(map) = built {
            check_invariants(&map);
            let (values, n) = values_of(payload);
            exercise(&map, payload, &values[..n]);
        }
    }
});
