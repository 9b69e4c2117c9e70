//! Emergency (COB-ID 0x080 + node, CiA 301 §7.2.7): 8 bytes — error code (u16 LE), error
//! register (object 0x1001), 5 manufacturer-specific bytes.

/// EMCY 0x8130: life guard or heartbeat error (the drive lost its master's heartbeat,
/// CiA 301 table 21).
pub const HEARTBEAT_ERROR: u16 = 0x8130;
/// EMCY 0x8250: RPDO timeout (the RPDO event timer 0x1400:05 expired, CiA 301 table 21).
pub const RPDO_TIMEOUT: u16 = 0x8250;

/// Bits of the error register (object 0x1001, byte 2 of an EMCY).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct ErrorRegister(u8);

impl ErrorRegister {
    /// Bit 0: generic error (set whenever any error is present).
    pub const GENERIC: u8 = 1 << 0;
    /// Bit 1: current.
    pub const CURRENT: u8 = 1 << 1;
    /// Bit 2: voltage.
    pub const VOLTAGE: u8 = 1 << 2;
    /// Bit 3: temperature.
    pub const TEMPERATURE: u8 = 1 << 3;
    /// Bit 4: communication error (overrun, error state).
    pub const COMMUNICATION: u8 = 1 << 4;
    /// Bit 5: device-profile specific.
    pub const PROFILE: u8 = 1 << 5;
    /// Bit 6: reserved, always 0.
    pub const RESERVED: u8 = 1 << 6;
    /// Bit 7: manufacturer specific.
    pub const MANUFACTURER: u8 = 1 << 7;

    /// A register value; `None` when the reserved bit 6 is set.
    pub const fn new(raw: u8) -> Option<Self> {
        if raw & Self::RESERVED != 0 {
            None
        } else {
            Some(Self(raw))
        }
    }

    /// The raw byte.
    pub const fn raw(self) -> u8 {
        self.0
    }

    /// Whether every bit of `mask` is set.
    pub const fn contains(self, mask: u8) -> bool {
        self.0 & mask == mask
    }
}

/// The class of an EMCY error code (its high byte, CiA 301 table 21).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorClass {
    /// 0x00xx: error reset or no error.
    NoError,
    /// 0x10xx: generic error.
    Generic,
    /// 0x2xxx: current.
    Current,
    /// 0x3xxx: voltage.
    Voltage,
    /// 0x4xxx: temperature.
    Temperature,
    /// 0x50xx: device hardware.
    Hardware,
    /// 0x6xxx: device software.
    Software,
    /// 0x70xx: additional modules.
    AdditionalModules,
    /// 0x8xxx: monitoring (communication, protocol).
    Monitoring,
    /// 0x90xx: external error.
    External,
    /// 0xF0xx: additional functions.
    AdditionalFunctions,
    /// 0xFFxx: device specific.
    DeviceSpecific,
    /// Any other high byte (not defined by CiA 301).
    Undefined,
}

/// An emergency message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Emcy {
    /// The error code (0x0000 = error reset: the producer has no error any more).
    pub error_code: u16,
    /// The error register at the time of the error.
    pub error_register: ErrorRegister,
    /// Manufacturer-specific error field.
    pub vendor: [u8; 5],
}

/// Why an EMCY frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmcyError {
    /// An EMCY carries exactly 8 bytes.
    WrongLength {
        /// The length received.
        len: usize,
    },
    /// Bit 6 of the error register (reserved) is set.
    ReservedBitSet {
        /// The error register byte received.
        raw: u8,
    },
}

/// Length of an EMCY frame.
pub const EMCY_LEN: usize = 8;

impl Emcy {
    /// Decodes the payload of a frame with COB-ID 0x080 + node.
    pub fn decode(data: &[u8]) -> Result<Self, EmcyError> {
        let &[c0, c1, reg, v0, v1, v2, v3, v4] = data else {
            return Err(EmcyError::WrongLength { len: data.len() });
        };
        let error_register =
            ErrorRegister::new(reg).ok_or(EmcyError::ReservedBitSet { raw: reg })?;
        Ok(Self {
            error_code: u16::from_le_bytes([c0, c1]),
            error_register,
            vendor: [v0, v1, v2, v3, v4],
        })
    }

    /// The eight payload bytes.
    pub const fn encode(self) -> [u8; EMCY_LEN] {
        let c = self.error_code.to_le_bytes();
        let v = self.vendor;
        [
            c[0],
            c[1],
            self.error_register.raw(),
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
        ]
    }

    /// Whether this is an "error reset / no error" message (error code 0x0000).
    pub const fn is_reset(self) -> bool {
        self.error_code == 0
    }

    /// The class of the error code.
    pub const fn class(self) -> ErrorClass {
        let hi = (self.error_code >> 8) as u8;
        match hi {
            0x00 => ErrorClass::NoError,
            0x10 => ErrorClass::Generic,
            0x20..=0x2F => ErrorClass::Current,
            0x30..=0x3F => ErrorClass::Voltage,
            0x40..=0x4F => ErrorClass::Temperature,
            0x50 => ErrorClass::Hardware,
            0x60..=0x6F => ErrorClass::Software,
            0x70 => ErrorClass::AdditionalModules,
            0x80..=0x8F => ErrorClass::Monitoring,
            0x90 => ErrorClass::External,
            0xF0 => ErrorClass::AdditionalFunctions,
            0xFF => ErrorClass::DeviceSpecific,
            _ => ErrorClass::Undefined,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overcurrent_emcy_byte_layout() {
        // 0x2310: continuous over-current; register: generic + current.
        let e = Emcy {
            error_code: 0x2310,
            error_register: ErrorRegister::new(0x03).unwrap(),
            vendor: [1, 2, 3, 4, 5],
        };
        let bytes = e.encode();
        assert_eq!(bytes, [0x10, 0x23, 0x03, 1, 2, 3, 4, 5]);
        assert_eq!(Emcy::decode(&bytes), Ok(e));
        assert_eq!(e.class(), ErrorClass::Current);
        assert!(e.error_register.contains(ErrorRegister::CURRENT));
        assert!(!e.is_reset());
    }

    #[test]
    fn error_classes_follow_the_high_byte() {
        let class = |code| {
            Emcy {
                error_code: code,
                error_register: ErrorRegister::default(),
                vendor: [0; 5],
            }
            .class()
        };
        assert_eq!(class(0x0000), ErrorClass::NoError);
        assert_eq!(class(0x4210), ErrorClass::Temperature);
        assert_eq!(class(0x8130), ErrorClass::Monitoring);
        assert_eq!(class(0xFF01), ErrorClass::DeviceSpecific);
        assert_eq!(class(0xA000), ErrorClass::Undefined);
    }

    #[test]
    fn bad_emcy_is_rejected() {
        assert_eq!(
            Emcy::decode(&[0; 7]),
            Err(EmcyError::WrongLength { len: 7 })
        );
        assert_eq!(
            Emcy::decode(&[0, 0, 0x41, 0, 0, 0, 0, 0]),
            Err(EmcyError::ReservedBitSet { raw: 0x41 })
        );
    }
}
