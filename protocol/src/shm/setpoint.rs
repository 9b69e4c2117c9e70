//! `sea/<instance>/setpoints` (publish-subscribe, client → daemon): one fixed-size frame with
//! a mask and, per actuator, a mode and the impedance-law fields, so that in the RT loop
//!
//! `F_d = force_ff + kp·(position − x) + kd·(velocity − v)`
//!
//! is computed against the newest measurement, without transport delay. SI units, in the
//! actuator's motion ([`DaemonInfo::actuator_motions`], [`Motion::units`]): N, N/m, N·s/m,
//! m, m/s for a linear actuator; N·m, N·m/rad, N·m·s/rad, rad, rad/s for a rotary one (the
//! same law with torque and angle). Timestamps are CLOCK_MONOTONIC nanoseconds.
//!
//! [`DaemonInfo::actuator_motions`]: super::control::DaemonInfo::actuator_motions
//! [`Motion::units`]: crate::motion::Motion::units

#[cfg(feature = "iceoryx2")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use super::auth::{ClaimKey, SETPOINT_LABEL, Signed, SipHasher24, pair};
use super::{ActuatorMask, CONTRACT_VERSION, MAX_ACTUATORS};

/// What an actuator's setpoint asks for (stored as `u32` in [`ActuatorSetpoint::mode`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetpointMode {
    /// 0: no command from this client (the actuator holds its safe state: zero force).
    Off = 0,
    /// 1: force: `F_d = force_ff`; the other fields are ignored.
    Force = 1,
    /// 2: impedance: the full law above.
    Impedance = 2,
}

impl SetpointMode {
    /// The mode for a stored value, or `None`.
    pub const fn from_raw(raw: u32) -> Option<Self> {
        match raw {
            0 => Some(Self::Off),
            1 => Some(Self::Force),
            2 => Some(Self::Impedance),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u32 {
        self as u32
    }
}

/// One actuator's setpoint as it sits in shared memory (48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ActuatorSetpoint {
    /// Feed-forward force or torque, N or N·m (the actuator's motion, `DaemonInfo`).
    pub force_ff: f64,
    /// Stiffness, N/m or N·m/rad (≥ 0).
    pub kp: f64,
    /// Damping, N·s/m or N·m·s/rad (≥ 0).
    pub kd: f64,
    /// Position the stiffness pulls towards, m or rad (load position).
    pub position: f64,
    /// Velocity the damping pulls towards, m/s or rad/s.
    pub velocity: f64,
    /// [`SetpointMode`] as `u32`.
    pub mode: u32,
    /// Zero.
    pub reserved: u32,
}

/// The setpoint frame (3 120 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct SetpointFrame {
    /// [`CONTRACT_VERSION`] of the writer.
    pub version: u32,
    /// Zero.
    pub reserved: u32,
    /// The writing client's id (the one it claimed its actuators with; non-zero).
    pub client_id: u64,
    /// Incremented by the client for every frame it publishes (from 1): the daemon applies a
    /// frame only if its sequence is above every one it accepted under the same claim key.
    pub sequence: u64,
    /// When the client wrote the frame, CLOCK_MONOTONIC ns.
    pub timestamp_ns: u64,
    /// Which entries of `actuators` this frame sets; the others are not touched.
    pub mask: ActuatorMask,
    /// SipHash-2-4 under the writer's claim key of the header and the entries the mask
    /// names ([`Signed::sign`]); the daemon applies nothing for an owned actuator unless
    /// it verifies with the owner's key (issue 13 finding 2, [`super::auth`]).
    pub mac: u64,
    /// Per actuator index (the daemon's configuration order).
    pub actuators: [ActuatorSetpoint; MAX_ACTUATORS],
}

/// A validated setpoint, ready for the control law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setpoint {
    /// No command.
    Off,
    /// A force or torque, N or N·m (the actuator's motion, `DaemonInfo`).
    Force {
        /// The desired force or torque, N or N·m.
        force: f64,
    },
    /// An impedance.
    Impedance {
        /// Feed-forward force or torque, N or N·m.
        force_ff: f64,
        /// Stiffness, N/m or N·m/rad.
        kp: f64,
        /// Damping, N·s/m or N·m·s/rad.
        kd: f64,
        /// Target position, m or rad.
        position: f64,
        /// Target velocity, m/s or rad/s.
        velocity: f64,
    },
}

impl Setpoint {
    /// The desired force (torque) for load position `x` (m or rad) and velocity `v` (m/s or
    /// rad/s); `None` when off.
    pub fn desired_force(&self, x: f64, v: f64) -> Option<f64> {
        match *self {
            Self::Off => None,
            Self::Force { force } => Some(force),
            Self::Impedance {
                force_ff,
                kp,
                kd,
                position,
                velocity,
            } => Some(force_ff + kp * (position - x) + kd * (velocity - v)),
        }
    }
}

/// Limits a setpoint must respect (from the actuator's configuration).
// repr(C): the C API (sea-client-c) takes it as it is.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointBounds {
    /// |force_ff| limit, N or N·m (the actuator's motion, `DaemonInfo`).
    pub force_max: f64,
    /// kp limit, N/m or N·m/rad.
    pub kp_max: f64,
    /// kd limit, N·s/m or N·m·s/rad.
    pub kd_max: f64,
    /// Lowest target position, m or rad.
    pub position_min: f64,
    /// Highest target position, m or rad.
    pub position_max: f64,
    /// |velocity| limit, m/s or rad/s.
    pub velocity_max: f64,
}

/// A field of [`ActuatorSetpoint`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetpointField {
    /// `force_ff`.
    ForceFf,
    /// `kp`.
    Kp,
    /// `kd`.
    Kd,
    /// `position`.
    Position,
    /// `velocity`.
    Velocity,
}

/// Why one actuator's setpoint was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetpointRejection {
    /// `mode` is not a [`SetpointMode`].
    UnknownMode {
        /// The stored value.
        raw: u32,
    },
    /// `reserved` is not zero.
    ReservedNotZero,
    /// NaN or ±∞.
    NotFinite(SetpointField),
    /// Outside [`SetpointBounds`] (or a negative gain).
    OutOfRange(SetpointField),
}

/// Why a whole frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetpointFrameError {
    /// Written against another contract version.
    VersionMismatch {
        /// The frame's version.
        got: u32,
    },
    /// The header's `reserved` is not zero.
    ReservedNotZero,
    /// `client_id` is zero.
    NoClientId,
    /// The mask names an actuator the daemon does not have.
    NoSuchActuator {
        /// The lowest such index.
        index: u8,
    },
}

impl ActuatorSetpoint {
    /// An off setpoint.
    pub const OFF: Self = Self {
        force_ff: 0.0,
        kp: 0.0,
        kd: 0.0,
        position: 0.0,
        velocity: 0.0,
        mode: SetpointMode::Off as u32,
        reserved: 0,
    };

    /// A force (torque) setpoint, N (N·m).
    pub const fn force(force: f64) -> Self {
        Self {
            force_ff: force,
            mode: SetpointMode::Force as u32,
            ..Self::OFF
        }
    }

    /// An impedance setpoint.
    pub const fn impedance(force_ff: f64, kp: f64, kd: f64, position: f64, velocity: f64) -> Self {
        Self {
            force_ff,
            kp,
            kd,
            position,
            velocity,
            mode: SetpointMode::Impedance as u32,
            reserved: 0,
        }
    }

    /// Validates against `bounds`: known mode, reserved zero, the fields the mode uses
    /// finite and in range (an off setpoint's fields are not looked at; a force setpoint
    /// uses `force_ff` only).
    pub fn validate(&self, bounds: &SetpointBounds) -> Result<Setpoint, SetpointRejection> {
        use SetpointField as F;
        let mode = SetpointMode::from_raw(self.mode)
            .ok_or(SetpointRejection::UnknownMode { raw: self.mode })?;
        if self.reserved != 0 {
            return Err(SetpointRejection::ReservedNotZero);
        }
        let check = |field, v: f64, lo: f64, hi: f64| {
            if !v.is_finite() {
                Err(SetpointRejection::NotFinite(field))
            } else if v < lo || v > hi {
                Err(SetpointRejection::OutOfRange(field))
            } else {
                Ok(v)
            }
        };
        match mode {
            SetpointMode::Off => Ok(Setpoint::Off),
            SetpointMode::Force => Ok(Setpoint::Force {
                force: check(
                    F::ForceFf,
                    self.force_ff,
                    -bounds.force_max,
                    bounds.force_max,
                )?,
            }),
            SetpointMode::Impedance => Ok(Setpoint::Impedance {
                force_ff: check(
                    F::ForceFf,
                    self.force_ff,
                    -bounds.force_max,
                    bounds.force_max,
                )?,
                kp: check(F::Kp, self.kp, 0.0, bounds.kp_max)?,
                kd: check(F::Kd, self.kd, 0.0, bounds.kd_max)?,
                position: check(
                    F::Position,
                    self.position,
                    bounds.position_min,
                    bounds.position_max,
                )?,
                velocity: check(
                    F::Velocity,
                    self.velocity,
                    -bounds.velocity_max,
                    bounds.velocity_max,
                )?,
            }),
        }
    }
}

impl SetpointFrame {
    /// An empty frame (mask empty, every entry off) of `client_id`, current version.
    pub const fn new(client_id: u64) -> Self {
        Self {
            version: CONTRACT_VERSION,
            reserved: 0,
            client_id,
            sequence: 0,
            timestamp_ns: 0,
            mask: ActuatorMask::EMPTY,
            mac: 0,
            actuators: [ActuatorSetpoint::OFF; MAX_ACTUATORS],
        }
    }

    /// Sets actuator `index`'s entry and adds it to the mask; false for an index ≥ 64.
    pub fn set(&mut self, index: usize, setpoint: ActuatorSetpoint) -> bool {
        match self.actuators.get_mut(index) {
            Some(slot) if self.mask.insert(index) => {
                *slot = setpoint;
                true
            }
            _ => false,
        }
    }

    /// Checks the header for a daemon serving `actuator_count` actuators: version,
    /// reserved, client id, mask. Entries are validated one by one with
    /// [`ActuatorSetpoint::validate`] (one bad entry does not reject the others).
    pub fn check_header(&self, actuator_count: usize) -> Result<(), SetpointFrameError> {
        if self.version != CONTRACT_VERSION {
            return Err(SetpointFrameError::VersionMismatch { got: self.version });
        }
        if self.reserved != 0 {
            return Err(SetpointFrameError::ReservedNotZero);
        }
        if self.client_id == 0 {
            return Err(SetpointFrameError::NoClientId);
        }
        match self.mask.first_beyond(actuator_count) {
            Some(index) => Err(SetpointFrameError::NoSuchActuator { index: index as u8 }),
            None => Ok(()),
        }
    }
}

impl Signed for SetpointFrame {
    /// The MAC of this frame under `key`: SipHash-2-4 of a label, the header words
    /// (`version` | `reserved` << 32, `client_id`, `sequence`, `timestamp_ns`, `mask`) and,
    /// in index order, the six words of each entry the mask names (`force_ff`, `kp`, `kd`,
    /// `position`, `velocity` as IEEE 754 bits, `mode` | `reserved` << 32). Entries outside
    /// the mask are not covered (the daemon does not read them). RT-safe: no allocation, at
    /// most 6 + 6·64 words.
    fn mac_with(&self, key: &ClaimKey) -> u64 {
        let mut h = SipHasher24::new(key);
        h.write_u64(SETPOINT_LABEL);
        h.write_u64(pair(self.version, self.reserved));
        h.write_u64(self.client_id);
        h.write_u64(self.sequence);
        h.write_u64(self.timestamp_ns);
        h.write_u64(self.mask.bits);
        let mut bits = self.mask.bits;
        for _ in 0..MAX_ACTUATORS {
            if bits == 0 {
                break;
            }
            let i = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            if let Some(a) = self.actuators.get(i) {
                h.write_u64(a.force_ff.to_bits());
                h.write_u64(a.kp.to_bits());
                h.write_u64(a.kd.to_bits());
                h.write_u64(a.position.to_bits());
                h.write_u64(a.velocity.to_bits());
                h.write_u64(pair(a.mode, a.reserved));
            }
        }
        h.finish()
    }

    fn mac(&self) -> u64 {
        self.mac
    }

    fn mac_mut(&mut self) -> &mut u64 {
        &mut self.mac
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOUNDS: SetpointBounds = SetpointBounds {
        force_max: 1350.0,
        kp_max: 100e3,
        kd_max: 5e3,
        position_min: -0.1,
        position_max: 0.1,
        velocity_max: 0.25,
    };

    #[test]
    fn valid_setpoints() {
        assert_eq!(ActuatorSetpoint::OFF.validate(&BOUNDS), Ok(Setpoint::Off));
        let f = ActuatorSetpoint::force(100.0).validate(&BOUNDS).unwrap();
        assert_eq!(f.desired_force(1.0, 1.0), Some(100.0));
        let imp = ActuatorSetpoint::impedance(10.0, 1000.0, 50.0, 0.05, 0.0)
            .validate(&BOUNDS)
            .unwrap();
        // 10 + 1000·(0.05 − 0.04) + 50·(0 − 0.1) = 10 + 10 − 5 = 15 N.
        let fd = imp.desired_force(0.04, 0.1).unwrap();
        assert!((fd - 15.0).abs() < 1e-9);
        assert_eq!(Setpoint::Off.desired_force(0.0, 0.0), None);
    }

    #[test]
    fn bad_setpoints_have_typed_reasons() {
        use SetpointField as F;
        use SetpointRejection as R;
        let imp = ActuatorSetpoint::impedance(0.0, 0.0, 0.0, 0.0, 0.0);
        let cases = [
            (
                ActuatorSetpoint { mode: 3, ..imp },
                R::UnknownMode { raw: 3 },
            ),
            (ActuatorSetpoint { reserved: 1, ..imp }, R::ReservedNotZero),
            (
                ActuatorSetpoint {
                    force_ff: f64::NAN,
                    ..imp
                },
                R::NotFinite(F::ForceFf),
            ),
            (
                ActuatorSetpoint {
                    kp: f64::INFINITY,
                    ..imp
                },
                R::NotFinite(F::Kp),
            ),
            (ActuatorSetpoint { kp: -1.0, ..imp }, R::OutOfRange(F::Kp)),
            (
                ActuatorSetpoint {
                    kd: 5e3 + 1.0,
                    ..imp
                },
                R::OutOfRange(F::Kd),
            ),
            (
                ActuatorSetpoint {
                    position: 0.2,
                    ..imp
                },
                R::OutOfRange(F::Position),
            ),
            (
                ActuatorSetpoint {
                    velocity: f64::NEG_INFINITY,
                    ..imp
                },
                R::NotFinite(F::Velocity),
            ),
            (ActuatorSetpoint::force(-1351.0), R::OutOfRange(F::ForceFf)),
        ];
        for (sp, reason) in cases {
            assert_eq!(sp.validate(&BOUNDS), Err(reason), "{sp:?}");
        }
        // A force setpoint ignores the impedance fields; off ignores everything.
        let f = ActuatorSetpoint {
            kp: f64::NAN,
            ..ActuatorSetpoint::force(1.0)
        };
        assert!(f.validate(&BOUNDS).is_ok());
        let off = ActuatorSetpoint {
            force_ff: f64::NAN,
            ..ActuatorSetpoint::OFF
        };
        assert_eq!(off.validate(&BOUNDS), Ok(Setpoint::Off));
    }

    #[test]
    fn frame_header_checks() {
        let mut f = SetpointFrame::new(42);
        assert!(f.set(3, ActuatorSetpoint::force(1.0)));
        assert!(!f.set(64, ActuatorSetpoint::OFF));
        assert!(f.mask.contains(3));
        assert_eq!(f.check_header(4), Ok(()));
        assert_eq!(
            f.check_header(3),
            Err(SetpointFrameError::NoSuchActuator { index: 3 })
        );
        assert_eq!(
            SetpointFrame {
                version: CONTRACT_VERSION + 1,
                ..f
            }
            .check_header(4),
            Err(SetpointFrameError::VersionMismatch {
                got: CONTRACT_VERSION + 1
            })
        );
        assert_eq!(
            SetpointFrame { reserved: 9, ..f }.check_header(4),
            Err(SetpointFrameError::ReservedNotZero)
        );
        assert_eq!(
            SetpointFrame { client_id: 0, ..f }.check_header(4),
            Err(SetpointFrameError::NoClientId)
        );
    }

    #[test]
    fn the_mac_covers_the_header_and_the_entries_set() {
        let key = ClaimKey::from_words(1, 2);
        let mut f = SetpointFrame::new(42);
        f.sequence = 5;
        f.timestamp_ns = 1_000;
        assert!(f.set(0, ActuatorSetpoint::force(100.0)));
        assert!(f.set(63, ActuatorSetpoint::impedance(1.0, 2.0, 3.0, 0.01, -0.02)));
        f.sign(&key);
        assert!(f.verify(&key));
        assert!(!f.verify(&ClaimKey::from_words(1, 3)), "another key");
        // Every covered field, changed alone, breaks the MAC.
        let changed: [(&str, SetpointFrame); 12] = [
            ("version", SetpointFrame { version: 9, ..f }),
            ("reserved", SetpointFrame { reserved: 1, ..f }),
            ("client_id", SetpointFrame { client_id: 43, ..f }),
            ("sequence", SetpointFrame { sequence: 6, ..f }),
            (
                "timestamp",
                SetpointFrame {
                    timestamp_ns: 1_001,
                    ..f
                },
            ),
            (
                "mask",
                SetpointFrame {
                    mask: ActuatorMask::single(0).unwrap(),
                    ..f
                },
            ),
            (
                "mac",
                SetpointFrame {
                    mac: f.mac ^ 1,
                    ..f
                },
            ),
            ("force", {
                let mut g = f;
                g.actuators[0].force_ff = 600.0;
                g
            }),
            ("kp", {
                let mut g = f;
                g.actuators[63].kp = 2.5;
                g
            }),
            ("velocity", {
                let mut g = f;
                g.actuators[63].velocity = 0.0;
                g
            }),
            ("mode", {
                let mut g = f;
                g.actuators[0].mode = SetpointMode::Off.raw();
                g
            }),
            ("entry reserved", {
                let mut g = f;
                g.actuators[63].reserved = 1;
                g
            }),
        ];
        for (what, g) in changed {
            assert!(!g.verify(&key), "{what} changed, the MAC still verifies");
        }
        // An entry outside the mask is not read by the daemon and not covered.
        let mut g = f;
        g.actuators[5] = ActuatorSetpoint::force(1.0);
        assert!(g.verify(&key));
    }
}
