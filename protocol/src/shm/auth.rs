//! Who may command a claimed actuator (issue 13 finding 2): the claim key and the MACs keyed
//! with it.
//!
//! Shared memory is no secret channel: every subscriber of `setpoints` maps every
//! publisher's data segment, every client of `control` maps the daemon's response segment,
//! and each segment is a named shared-memory object that anyone with read access to it can
//! map outright (iceoryx2's files carry the group's permissions for the group's clients), so
//! a request's bytes are readable by the group as well, long after it was answered. A key
//! that crossed shared memory in clear would be everyone's.
//!
//! So no key does: when a client claims without holding a claim yet, it sends an X25519
//! public key in its [`Claim`](super::control::ControlRequestKind::Claim) request, the
//! daemon answers with one of its own
//! ([`ControlResponse::public_key`](super::control::ControlResponse::public_key)), and each
//! side computes the X25519 shared secret from its own secret and the other's public key
//! (outside this crate, which has no dependencies) and turns it into the 128-bit
//! [`ClaimKey`] with [`ClaimKey::derive`]. Readers of the segments see two public keys.
//!
//! With that key the claim holder signs every setpoint frame
//! ([`SetpointFrame`](super::setpoint::SetpointFrame)) and every later request
//! ([`ControlRequest`](super::control::ControlRequest)); the daemon signs its answers to them
//! ([`ControlResponse`](super::control::ControlResponse)); all three are [`Signed`]. The
//! MAC is SipHash-2-4 (Aumasson and Bernstein, "SipHash: a fast short-input PRF", 2012):
//! a 64-bit tag under a 128-bit key, allocation-free and a few hundred nanoseconds for a
//! full frame, so the RT loop can check every frame. Frames and requests also carry a
//! strictly increasing number (`sequence`, `request_id`): a copy of an earlier one verifies
//! but is not newer, and is refused.

/// A 128-bit claim key: the two SipHash key words. `Debug` does not show it; nothing in the
/// contract carries it.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ClaimKey {
    k0: u64,
    k1: u64,
}

impl core::fmt::Debug for ClaimKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("ClaimKey(..)")
    }
}

/// Domain separation: the first word of every MAC input says what is signed, so a tag of
/// one kind is never valid for another.
const fn label(s: &[u8; 8]) -> u64 {
    u64::from_le_bytes(*s)
}

/// First word of a setpoint frame's MAC input.
pub(crate) const SETPOINT_LABEL: u64 = label(b"sea-setp");
/// First word of a control request's MAC input.
pub(crate) const REQUEST_LABEL: u64 = label(b"sea-creq");
/// First word of a control response's MAC input.
pub(crate) const RESPONSE_LABEL: u64 = label(b"sea-cres");
const KDF_LABEL_0: u64 = label(b"sea-kdf0");
const KDF_LABEL_1: u64 = label(b"sea-kdf1");

impl ClaimKey {
    /// The key of two SipHash key words (`k0` from the first 8 key bytes, little endian).
    pub const fn from_words(k0: u64, k1: u64) -> Self {
        Self { k0, k1 }
    }

    /// The two key words, for storing the key where it is kept (the daemon's ownership
    /// table). Never for telemetry, logs or answers.
    pub const fn words(&self) -> (u64, u64) {
        (self.k0, self.k1)
    }

    /// The claim key of an X25519 exchange: `shared` the X25519 output, `client_public` and
    /// `daemon_public` the two public keys as sent. The first 16 bytes of the shared secret
    /// key SipHash-2-4 (a PRF); under it, two labelled hashes of the other 16 bytes and both
    /// public keys give the two key words, so the key depends on the whole secret and is
    /// bound to this exchange's public keys.
    pub fn derive(shared: &[u8; 32], client_public: &[u8; 32], daemon_public: &[u8; 32]) -> Self {
        let word = |at: usize| {
            let mut w = [0u8; 8];
            for (d, s) in w.iter_mut().zip(shared.iter().skip(at)) {
                *d = *s;
            }
            u64::from_le_bytes(w)
        };
        let prk = Self::from_words(word(0), word(8));
        let (_, rest) = shared.split_at(16);
        let half = |l: u64| {
            let mut h = SipHasher24::new(&prk);
            h.write_u64(l);
            h.write(rest);
            h.write(client_public);
            h.write(daemon_public);
            h.finish()
        };
        Self::from_words(half(KDF_LABEL_0), half(KDF_LABEL_1))
    }
}

/// A contract type that carries a MAC under a claim key (setpoint frames, control requests
/// and responses): [`sign`](Self::sign) it when every other field is final,
/// [`verify`](Self::verify) it on receipt.
pub trait Signed {
    /// This value's MAC under `key`: SipHash-2-4 of the fields it covers (never of the
    /// stored MAC itself).
    fn mac_with(&self, key: &ClaimKey) -> u64;
    /// The stored MAC.
    fn mac(&self) -> u64;
    /// The stored MAC, to set.
    fn mac_mut(&mut self) -> &mut u64;

    /// Stores the MAC under `key`.
    fn sign(&mut self, key: &ClaimKey) {
        let mac = self.mac_with(key);
        *self.mac_mut() = mac;
    }

    /// Whether the stored MAC is this value's MAC under `key`.
    fn verify(&self, key: &ClaimKey) -> bool {
        self.mac_with(key) == self.mac()
    }
}

/// SipHash-2-4, incremental: [`write_u64`](Self::write_u64) takes a whole little-endian word
/// (the contract's fields; one compression each), [`write`](Self::write) any bytes.
#[derive(Clone, Copy)]
pub struct SipHasher24 {
    v0: u64,
    v1: u64,
    v2: u64,
    v3: u64,
    /// Bytes written but not yet compressed (fewer than 8), little endian.
    tail: u64,
    ntail: u32,
    /// Bytes written in all (only its low byte enters the last block).
    length: u64,
}

impl core::fmt::Debug for SipHasher24 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("SipHasher24(..)")
    }
}

impl SipHasher24 {
    /// A hasher keyed with `key`.
    pub const fn new(key: &ClaimKey) -> Self {
        Self {
            v0: key.k0 ^ 0x736f_6d65_7073_6575,
            v1: key.k1 ^ 0x646f_7261_6e64_6f6d,
            v2: key.k0 ^ 0x6c79_6765_6e65_7261,
            v3: key.k1 ^ 0x7465_6462_7974_6573,
            tail: 0,
            ntail: 0,
            length: 0,
        }
    }

    #[inline(always)]
    fn round(&mut self) {
        self.v0 = self.v0.wrapping_add(self.v1);
        self.v1 = self.v1.rotate_left(13) ^ self.v0;
        self.v0 = self.v0.rotate_left(32);
        self.v2 = self.v2.wrapping_add(self.v3);
        self.v3 = self.v3.rotate_left(16) ^ self.v2;
        self.v0 = self.v0.wrapping_add(self.v3);
        self.v3 = self.v3.rotate_left(21) ^ self.v0;
        self.v2 = self.v2.wrapping_add(self.v1);
        self.v1 = self.v1.rotate_left(17) ^ self.v2;
        self.v2 = self.v2.rotate_left(32);
    }

    #[inline(always)]
    fn compress(&mut self, m: u64) {
        self.v3 ^= m;
        self.round();
        self.round();
        self.v0 ^= m;
    }

    /// Writes the 8 bytes of `word`, little endian.
    #[inline]
    pub fn write_u64(&mut self, word: u64) {
        if self.ntail == 0 {
            self.compress(word);
            self.length = self.length.wrapping_add(8);
        } else {
            self.write(&word.to_le_bytes());
        }
    }

    /// Writes `bytes`.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.tail |= u64::from(b) << (8 * self.ntail);
            self.ntail += 1;
            self.length = self.length.wrapping_add(1);
            if self.ntail == 8 {
                self.compress(self.tail);
                self.tail = 0;
                self.ntail = 0;
            }
        }
    }

    /// The 64-bit tag of everything written.
    pub fn finish(mut self) -> u64 {
        let last = ((self.length & 0xff) << 56) | self.tail;
        self.compress(last);
        self.v2 ^= 0xff;
        for _ in 0..4 {
            self.round();
        }
        self.v0 ^ self.v1 ^ self.v2 ^ self.v3
    }
}

/// Which side of a claim's key agreement a [`KeyPair`] is (the key derivation orders the
/// two public keys client first).
#[cfg(any(test, feature = "key-agreement"))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The claiming client.
    Client,
    /// The daemon.
    Daemon,
}

/// Why a key agreement failed.
#[cfg(any(test, feature = "key-agreement"))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyAgreementError {
    /// The operating system gave no random bytes (getrandom(2) failed).
    NoRandomness,
    /// The other side's public key is a low-order point (the shared secret would not depend
    /// on our secret): refused.
    NotContributory,
}

/// One side's X25519 key pair for one claim: [`generate`](Self::generate) it, send
/// [`public_key`](Self::public_key), then [`claim_key`](Self::claim_key) with the other
/// side's public key (which consumes the secret: it is used once). `Debug` shows no secret.
#[cfg(any(test, feature = "key-agreement"))]
pub struct KeyPair {
    secret: x25519_dalek::StaticSecret,
    public: [u8; 32],
}

#[cfg(any(test, feature = "key-agreement"))]
impl core::fmt::Debug for KeyPair {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("KeyPair")
            .field("public", &self.public)
            .finish_non_exhaustive()
    }
}

#[cfg(any(test, feature = "key-agreement"))]
impl KeyPair {
    /// A fresh key pair from the operating system's random bytes.
    pub fn generate() -> Result<Self, KeyAgreementError> {
        let mut secret = [0u8; 32];
        getrandom::fill(&mut secret).map_err(|_| KeyAgreementError::NoRandomness)?;
        Ok(Self::from_secret(secret))
    }

    fn from_secret(secret: [u8; 32]) -> Self {
        let secret = x25519_dalek::StaticSecret::from(secret);
        let public = x25519_dalek::PublicKey::from(&secret).to_bytes();
        Self { secret, public }
    }

    /// The public key to send.
    pub const fn public_key(&self) -> [u8; 32] {
        self.public
    }

    /// The claim key agreed with the side whose public key is `theirs`, this side being
    /// `role`.
    pub fn claim_key(self, theirs: &[u8; 32], role: Role) -> Result<ClaimKey, KeyAgreementError> {
        let shared = self
            .secret
            .diffie_hellman(&x25519_dalek::PublicKey::from(*theirs));
        if !shared.was_contributory() {
            return Err(KeyAgreementError::NotContributory);
        }
        Ok(match role {
            Role::Client => ClaimKey::derive(shared.as_bytes(), &self.public, theirs),
            Role::Daemon => ClaimKey::derive(shared.as_bytes(), theirs, &self.public),
        })
    }

    /// The raw X25519 shared secret with `theirs` (for the RFC 7748 test vector).
    #[cfg(test)]
    fn shared_secret(&self, theirs: &[u8; 32]) -> [u8; 32] {
        self.secret
            .diffie_hellman(&x25519_dalek::PublicKey::from(*theirs))
            .to_bytes()
    }
}

/// Two `u32` fields as one MAC input word: `low` | `high` << 32.
pub(crate) const fn pair(low: u32, high: u32) -> u64 {
    low as u64 | ((high as u64) << 32)
}

/// SipHash-2-4 under `key` of `words` (little endian), then `bytes`.
pub(crate) fn mac_of(key: &ClaimKey, words: &[u64], bytes: &[u8]) -> u64 {
    let mut h = SipHasher24::new(key);
    for &w in words {
        h.write_u64(w);
    }
    h.write(bytes);
    h.finish()
}

/// SipHash-2-4 of `bytes` under `key`.
pub fn siphash24(key: &ClaimKey, bytes: &[u8]) -> u64 {
    let mut h = SipHasher24::new(key);
    h.write(bytes);
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    /// The key of the paper's and the reference implementation's test vectors: bytes
    /// 00 01 … 0f.
    const REFERENCE_KEY: ClaimKey =
        ClaimKey::from_words(0x0706_0504_0302_0100, 0x0f0e_0d0c_0b0a_0908);

    /// `vectors_sip64` of the reference implementation (github.com/veorq/SipHash,
    /// vectors.h): SipHash-2-4 with [`REFERENCE_KEY`] of the messages 00, 00 01, …, 00 … 3e
    /// (lengths 0 to 63), each tag as its 8 output bytes.
    const VECTORS: [[u8; 8]; 64] = [
        [0x31, 0x0e, 0x0e, 0xdd, 0x47, 0xdb, 0x6f, 0x72],
        [0xfd, 0x67, 0xdc, 0x93, 0xc5, 0x39, 0xf8, 0x74],
        [0x5a, 0x4f, 0xa9, 0xd9, 0x09, 0x80, 0x6c, 0x0d],
        [0x2d, 0x7e, 0xfb, 0xd7, 0x96, 0x66, 0x67, 0x85],
        [0xb7, 0x87, 0x71, 0x27, 0xe0, 0x94, 0x27, 0xcf],
        [0x8d, 0xa6, 0x99, 0xcd, 0x64, 0x55, 0x76, 0x18],
        [0xce, 0xe3, 0xfe, 0x58, 0x6e, 0x46, 0xc9, 0xcb],
        [0x37, 0xd1, 0x01, 0x8b, 0xf5, 0x00, 0x02, 0xab],
        [0x62, 0x24, 0x93, 0x9a, 0x79, 0xf5, 0xf5, 0x93],
        [0xb0, 0xe4, 0xa9, 0x0b, 0xdf, 0x82, 0x00, 0x9e],
        [0xf3, 0xb9, 0xdd, 0x94, 0xc5, 0xbb, 0x5d, 0x7a],
        [0xa7, 0xad, 0x6b, 0x22, 0x46, 0x2f, 0xb3, 0xf4],
        [0xfb, 0xe5, 0x0e, 0x86, 0xbc, 0x8f, 0x1e, 0x75],
        [0x90, 0x3d, 0x84, 0xc0, 0x27, 0x56, 0xea, 0x14],
        [0xee, 0xf2, 0x7a, 0x8e, 0x90, 0xca, 0x23, 0xf7],
        [0xe5, 0x45, 0xbe, 0x49, 0x61, 0xca, 0x29, 0xa1],
        [0xdb, 0x9b, 0xc2, 0x57, 0x7f, 0xcc, 0x2a, 0x3f],
        [0x94, 0x47, 0xbe, 0x2c, 0xf5, 0xe9, 0x9a, 0x69],
        [0x9c, 0xd3, 0x8d, 0x96, 0xf0, 0xb3, 0xc1, 0x4b],
        [0xbd, 0x61, 0x79, 0xa7, 0x1d, 0xc9, 0x6d, 0xbb],
        [0x98, 0xee, 0xa2, 0x1a, 0xf2, 0x5c, 0xd6, 0xbe],
        [0xc7, 0x67, 0x3b, 0x2e, 0xb0, 0xcb, 0xf2, 0xd0],
        [0x88, 0x3e, 0xa3, 0xe3, 0x95, 0x67, 0x53, 0x93],
        [0xc8, 0xce, 0x5c, 0xcd, 0x8c, 0x03, 0x0c, 0xa8],
        [0x94, 0xaf, 0x49, 0xf6, 0xc6, 0x50, 0xad, 0xb8],
        [0xea, 0xb8, 0x85, 0x8a, 0xde, 0x92, 0xe1, 0xbc],
        [0xf3, 0x15, 0xbb, 0x5b, 0xb8, 0x35, 0xd8, 0x17],
        [0xad, 0xcf, 0x6b, 0x07, 0x63, 0x61, 0x2e, 0x2f],
        [0xa5, 0xc9, 0x1d, 0xa7, 0xac, 0xaa, 0x4d, 0xde],
        [0x71, 0x65, 0x95, 0x87, 0x66, 0x50, 0xa2, 0xa6],
        [0x28, 0xef, 0x49, 0x5c, 0x53, 0xa3, 0x87, 0xad],
        [0x42, 0xc3, 0x41, 0xd8, 0xfa, 0x92, 0xd8, 0x32],
        [0xce, 0x7c, 0xf2, 0x72, 0x2f, 0x51, 0x27, 0x71],
        [0xe3, 0x78, 0x59, 0xf9, 0x46, 0x23, 0xf3, 0xa7],
        [0x38, 0x12, 0x05, 0xbb, 0x1a, 0xb0, 0xe0, 0x12],
        [0xae, 0x97, 0xa1, 0x0f, 0xd4, 0x34, 0xe0, 0x15],
        [0xb4, 0xa3, 0x15, 0x08, 0xbe, 0xff, 0x4d, 0x31],
        [0x81, 0x39, 0x62, 0x29, 0xf0, 0x90, 0x79, 0x02],
        [0x4d, 0x0c, 0xf4, 0x9e, 0xe5, 0xd4, 0xdc, 0xca],
        [0x5c, 0x73, 0x33, 0x6a, 0x76, 0xd8, 0xbf, 0x9a],
        [0xd0, 0xa7, 0x04, 0x53, 0x6b, 0xa9, 0x3e, 0x0e],
        [0x92, 0x59, 0x58, 0xfc, 0xd6, 0x42, 0x0c, 0xad],
        [0xa9, 0x15, 0xc2, 0x9b, 0xc8, 0x06, 0x73, 0x18],
        [0x95, 0x2b, 0x79, 0xf3, 0xbc, 0x0a, 0xa6, 0xd4],
        [0xf2, 0x1d, 0xf2, 0xe4, 0x1d, 0x45, 0x35, 0xf9],
        [0x87, 0x57, 0x75, 0x19, 0x04, 0x8f, 0x53, 0xa9],
        [0x10, 0xa5, 0x6c, 0xf5, 0xdf, 0xcd, 0x9a, 0xdb],
        [0xeb, 0x75, 0x09, 0x5c, 0xcd, 0x98, 0x6c, 0xd0],
        [0x51, 0xa9, 0xcb, 0x9e, 0xcb, 0xa3, 0x12, 0xe6],
        [0x96, 0xaf, 0xad, 0xfc, 0x2c, 0xe6, 0x66, 0xc7],
        [0x72, 0xfe, 0x52, 0x97, 0x5a, 0x43, 0x64, 0xee],
        [0x5a, 0x16, 0x45, 0xb2, 0x76, 0xd5, 0x92, 0xa1],
        [0xb2, 0x74, 0xcb, 0x8e, 0xbf, 0x87, 0x87, 0x0a],
        [0x6f, 0x9b, 0xb4, 0x20, 0x3d, 0xe7, 0xb3, 0x81],
        [0xea, 0xec, 0xb2, 0xa3, 0x0b, 0x22, 0xa8, 0x7f],
        [0x99, 0x24, 0xa4, 0x3c, 0xc1, 0x31, 0x57, 0x24],
        [0xbd, 0x83, 0x8d, 0x3a, 0xaf, 0xbf, 0x8d, 0xb7],
        [0x0b, 0x1a, 0x2a, 0x32, 0x65, 0xd5, 0x1a, 0xea],
        [0x13, 0x50, 0x79, 0xa3, 0x23, 0x1c, 0xe6, 0x60],
        [0x93, 0x2b, 0x28, 0x46, 0xe4, 0xd7, 0x06, 0x66],
        [0xe1, 0x91, 0x5f, 0x5c, 0xb1, 0xec, 0xa4, 0x6c],
        [0xf3, 0x25, 0x96, 0x5c, 0xa1, 0x6d, 0x62, 0x9f],
        [0x57, 0x5f, 0xf2, 0x8e, 0x60, 0x38, 0x1b, 0xe5],
        [0x72, 0x45, 0x06, 0xeb, 0x4c, 0x32, 0x8a, 0x95],
    ];

    #[test]
    fn siphash_2_4_matches_the_reference_vectors() {
        // The paper's appendix A: key 00 … 0f, message 00 … 0e (15 bytes).
        let message: Vec<u8> = (0..15).collect();
        assert_eq!(siphash24(&REFERENCE_KEY, &message), 0xa129_ca61_49be_45e5);
        for (len, tag) in VECTORS.iter().enumerate() {
            let message: Vec<u8> = (0..len as u8).collect();
            let expected = u64::from_le_bytes(*tag);
            assert_eq!(
                siphash24(&REFERENCE_KEY, &message),
                expected,
                "length {len}"
            );
            // Incrementally, in words where whole, then the rest byte by byte: the same.
            let mut h = SipHasher24::new(&REFERENCE_KEY);
            let words = message.chunks_exact(8);
            let rest = words.remainder();
            for w in words {
                h.write_u64(u64::from_le_bytes(w.try_into().unwrap()));
            }
            h.write(rest);
            assert_eq!(h.finish(), expected, "length {len}, by words");
        }
        // A word after an odd number of bytes goes through the byte path.
        let mut h = SipHasher24::new(&REFERENCE_KEY);
        h.write(&[0, 1, 2]);
        h.write_u64(u64::from_le_bytes([3, 4, 5, 6, 7, 8, 9, 10]));
        let message: Vec<u8> = (0..11).collect();
        assert_eq!(h.finish(), siphash24(&REFERENCE_KEY, &message));
    }

    #[test]
    fn derived_keys_depend_on_every_input_and_are_not_shown() {
        let shared = [7u8; 32];
        let (c, d) = ([1u8; 32], [2u8; 32]);
        let k = ClaimKey::derive(&shared, &c, &d);
        assert_eq!(k, ClaimKey::derive(&shared, &c, &d), "deterministic");
        for i in 0..32 {
            let mut s = shared;
            s[i] ^= 1;
            assert_ne!(k, ClaimKey::derive(&s, &c, &d), "shared byte {i}");
            let mut c2 = c;
            c2[i] ^= 1;
            assert_ne!(k, ClaimKey::derive(&shared, &c2, &d), "client byte {i}");
            let mut d2 = d;
            d2[i] ^= 1;
            assert_ne!(k, ClaimKey::derive(&shared, &c, &d2), "daemon byte {i}");
        }
        assert_ne!(
            k,
            ClaimKey::derive(&shared, &d, &c),
            "the roles are not symmetric"
        );
        let (k0, k1) = k.words();
        assert_ne!(k0, k1);
        assert_eq!(std::format!("{k:?}"), "ClaimKey(..)");
        assert!(!std::format!("{k:?}").contains(&std::format!("{k0:x}")));
    }

    fn hex32(s: &str) -> [u8; 32] {
        let mut b = [0u8; 32];
        for (i, byte) in b.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap();
        }
        b
    }

    /// RFC 7748 section 6.1: Alice's and Bob's key pairs and their shared secret; then both
    /// roles of a fresh exchange agree on one claim key, and a low-order point is refused.
    #[test]
    fn x25519_agreement_matches_rfc_7748_and_both_sides_get_one_key() {
        let alice = KeyPair::from_secret(hex32(
            "77076d0a7318a57d3c16c17251b26645df4c2f87ebc0992ab177fba51db92c2a",
        ));
        let bob = KeyPair::from_secret(hex32(
            "5dab087e624a8a4b79e17f8b83800ee66f3bb1292618b6fd1c2f8b27ff88e0eb",
        ));
        assert_eq!(
            alice.public_key(),
            hex32("8520f0098930a754748b7ddcb43ef75a0dbf3a0d26381af4eba4a98eaa9b4e6a")
        );
        assert_eq!(
            bob.public_key(),
            hex32("de9edb7d7b7dc1b4d35b61c2ece435373f8343c85b78674dadfc7e146f882b4f")
        );
        let shared = hex32("4a5d9d5ba4ce2de1728e3bf480350f25e07e21c947d19e3376f09b3c1e161742");
        assert_eq!(alice.shared_secret(&bob.public_key()), shared);
        assert_eq!(bob.shared_secret(&alice.public_key()), shared);

        let client = KeyPair::generate().unwrap();
        let daemon = KeyPair::generate().unwrap();
        let (c, d) = (client.public_key(), daemon.public_key());
        assert_ne!(c, d, "fresh random secrets");
        let kc = client.claim_key(&d, Role::Client).unwrap();
        let kd = daemon.claim_key(&c, Role::Daemon).unwrap();
        assert_eq!(kc, kd);
        // The identity (all zero) is a low-order point: the result would be known to all.
        let victim = KeyPair::generate().unwrap();
        assert_eq!(
            victim.claim_key(&[0; 32], Role::Daemon),
            Err(KeyAgreementError::NotContributory)
        );
        assert!(!std::format!("{:?}", KeyPair::generate().unwrap()).contains("secret"));
    }

    /// Against an independent implementation (the `siphasher` crate) on pseudo-random keys
    /// and messages of every length up to 200 bytes, written in random pieces.
    #[test]
    fn siphash_2_4_agrees_with_the_siphasher_crate() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            // xorshift64*
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            state.wrapping_mul(0x2545_f491_4f6c_dd1d)
        };
        for len in 0..=200usize {
            let (k0, k1) = (next(), next());
            let message: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            let oracle = siphasher::sip::SipHasher24::new_with_keys(k0, k1).hash(&message);
            let key = ClaimKey::from_words(k0, k1);
            assert_eq!(siphash24(&key, &message), oracle, "length {len}");
            let mut h = SipHasher24::new(&key);
            let mut rest = &message[..];
            while !rest.is_empty() {
                let (piece, tail) = rest.split_at((next() as usize % 12).min(rest.len()));
                if piece.len() == 8 {
                    h.write_u64(u64::from_le_bytes(piece.try_into().unwrap()));
                } else {
                    h.write(piece);
                }
                rest = tail;
            }
            assert_eq!(h.finish(), oracle, "length {len}, in pieces");
        }
    }
}
