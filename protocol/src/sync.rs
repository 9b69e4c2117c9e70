//! SYNC (COB-ID 0x080, CiA 301 §7.2.5): either empty or one counter byte 1–240.

/// Largest SYNC counter value (CiA 301: the counter runs 1..=240 and wraps to 1).
pub const SYNC_COUNTER_MAX: u8 = 240;

/// A SYNC counter value, 1–240 (validated).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SyncCounter(u8);

impl SyncCounter {
    /// The first counter value.
    pub const FIRST: Self = Self(1);

    /// A counter value; `None` outside 1–240.
    pub const fn new(raw: u8) -> Option<Self> {
        if raw == 0 || raw > SYNC_COUNTER_MAX {
            None
        } else {
            Some(Self(raw))
        }
    }

    /// The numeric value, 1–240.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// The following counter value (240 wraps to 1).
    pub const fn next(self) -> Self {
        if self.0 >= SYNC_COUNTER_MAX {
            Self(1)
        } else {
            Self(self.0 + 1)
        }
    }
}

/// A SYNC message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Sync {
    /// The counter, when the producer's synchronous counter overflow value (0x1019) is set;
    /// `None` sends an empty frame.
    pub counter: Option<SyncCounter>,
}

/// Why a SYNC frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SyncError {
    /// SYNC carries 0 or 1 byte.
    WrongLength {
        /// The length received.
        len: usize,
    },
    /// The counter byte is 0 or above 240.
    CounterOutOfRange {
        /// The byte received.
        raw: u8,
    },
}

impl Sync {
    /// Decodes the payload of a frame with COB-ID 0x080.
    pub fn decode(data: &[u8]) -> Result<Self, SyncError> {
        match *data {
            [] => Ok(Self { counter: None }),
            [raw] => SyncCounter::new(raw)
                .map(|c| Self { counter: Some(c) })
                .ok_or(SyncError::CounterOutOfRange { raw }),
            _ => Err(SyncError::WrongLength { len: data.len() }),
        }
    }

    /// The payload: 0 or 1 byte (the returned length says which).
    pub const fn encode(self) -> ([u8; 1], usize) {
        match self.counter {
            None => ([0], 0),
            Some(c) => ([c.get()], 1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_counted_sync() {
        assert_eq!(Sync::decode(&[]), Ok(Sync { counter: None }));
        assert_eq!(
            Sync::decode(&[240]).map(|s| s.counter.map(SyncCounter::get)),
            Ok(Some(240))
        );
        assert_eq!(
            Sync {
                counter: SyncCounter::new(7)
            }
            .encode(),
            ([7], 1)
        );
        assert_eq!(Sync { counter: None }.encode().1, 0);
    }

    #[test]
    fn counter_outside_1_to_240_is_rejected() {
        assert_eq!(
            Sync::decode(&[0]),
            Err(SyncError::CounterOutOfRange { raw: 0 })
        );
        assert_eq!(
            Sync::decode(&[241]),
            Err(SyncError::CounterOutOfRange { raw: 241 })
        );
        assert_eq!(
            Sync::decode(&[1, 2]),
            Err(SyncError::WrongLength { len: 2 })
        );
    }

    #[test]
    fn counter_wraps_after_240() {
        let mut c = SyncCounter::FIRST;
        for expected in 2..=240 {
            c = c.next();
            assert_eq!(c.get(), expected);
        }
        assert_eq!(c.next(), SyncCounter::FIRST);
    }
}
