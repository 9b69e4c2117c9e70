//! `sea/<instance>/control` (request-response, client → daemon → client): claim and
//! release actuators (one owner each), enable, disable, clear faults, set gains, get info.

#[cfg(feature = "iceoryx2")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use super::{ActuatorMask, CONTRACT_VERSION, FixedName, FixedPath, MAX_ACTUATORS};

/// What a request asks (stored as `u32` in [`ControlRequest::kind`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlRequestKind {
    /// 1: become the owner of the actuators in the mask.
    Claim = 1,
    /// 2: give them up (they go to their safe state).
    Release = 2,
    /// 3: enable the force loop of owned actuators.
    Enable = 3,
    /// 4: disable it (zero force, then drive disabled).
    Disable = 4,
    /// 5: clear latched faults of owned actuators.
    ClearFaults = 5,
    /// 6: set the force-loop gains of owned actuators (within configured bounds).
    SetGains = 6,
    /// 7: describe the daemon (mask ignored).
    GetInfo = 7,
}

impl ControlRequestKind {
    /// All kinds.
    pub const ALL: [Self; 7] = [
        Self::Claim,
        Self::Release,
        Self::Enable,
        Self::Disable,
        Self::ClearFaults,
        Self::SetGains,
        Self::GetInfo,
    ];

    /// The kind for a stored value, or `None`.
    pub const fn from_raw(raw: u32) -> Option<Self> {
        match raw {
            1 => Some(Self::Claim),
            2 => Some(Self::Release),
            3 => Some(Self::Enable),
            4 => Some(Self::Disable),
            5 => Some(Self::ClearFaults),
            6 => Some(Self::SetGains),
            7 => Some(Self::GetInfo),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u32 {
        self as u32
    }
}

/// Force-loop gains (32 bytes). Units depend on the actuator's control law: P → velocity
/// (m/(s·N)), PI → valve current (A/N, A/(N·s)), PD → motor force (dimensionless K_p, K_d in
/// s; thesis eqs. 5.22–5.23); `feedforward` is the weight of F_d fed forward (0–1).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Gains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain.
    pub kd: f64,
    /// Feed-forward weight.
    pub feedforward: f64,
}

/// Upper bounds on gains (from the actuator's configuration); every gain must be ≥ 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GainBounds {
    /// kp limit.
    pub kp_max: f64,
    /// ki limit.
    pub ki_max: f64,
    /// kd limit.
    pub kd_max: f64,
    /// feedforward limit.
    pub feedforward_max: f64,
}

/// A field of [`Gains`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GainField {
    /// `kp`.
    Kp = 0,
    /// `ki`.
    Ki = 1,
    /// `kd`.
    Kd = 2,
    /// `feedforward`.
    Feedforward = 3,
}

/// Why gains were rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GainsRejection {
    /// NaN or ±∞.
    NotFinite(GainField),
    /// Below zero.
    Negative(GainField),
    /// Above its bound.
    AboveMax(GainField),
}

impl GainsRejection {
    /// The value for [`ControlResponse::detail`]: reason (1 not finite, 2 negative, 3 above
    /// max) × 256 + field (0 kp, 1 ki, 2 kd, 3 feedforward).
    pub const fn detail(self) -> u32 {
        match self {
            Self::NotFinite(f) => 0x100 | f as u32,
            Self::Negative(f) => 0x200 | f as u32,
            Self::AboveMax(f) => 0x300 | f as u32,
        }
    }

    /// The rejection a [`ControlResponse::detail`] value describes, or `None`.
    pub const fn from_detail(detail: u32) -> Option<Self> {
        let field = match detail & 0xFF {
            0 => GainField::Kp,
            1 => GainField::Ki,
            2 => GainField::Kd,
            3 => GainField::Feedforward,
            _ => return None,
        };
        match detail >> 8 {
            1 => Some(Self::NotFinite(field)),
            2 => Some(Self::Negative(field)),
            3 => Some(Self::AboveMax(field)),
            _ => None,
        }
    }
}

impl Gains {
    /// Validates: every gain finite, ≥ 0 and within `bounds`.
    pub fn validate(&self, bounds: &GainBounds) -> Result<(), GainsRejection> {
        let fields = [
            (GainField::Kp, self.kp, bounds.kp_max),
            (GainField::Ki, self.ki, bounds.ki_max),
            (GainField::Kd, self.kd, bounds.kd_max),
            (
                GainField::Feedforward,
                self.feedforward,
                bounds.feedforward_max,
            ),
        ];
        for (field, v, max) in fields {
            if !v.is_finite() {
                return Err(GainsRejection::NotFinite(field));
            }
            if v < 0.0 {
                return Err(GainsRejection::Negative(field));
            }
            if v > max {
                return Err(GainsRejection::AboveMax(field));
            }
        }
        Ok(())
    }
}

/// A control request (72 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ControlRequest {
    /// [`CONTRACT_VERSION`] of the client.
    pub version: u32,
    /// [`ControlRequestKind`] as `u32`.
    pub kind: u32,
    /// The client's id (non-zero; the same it writes into its setpoint frames).
    pub client_id: u64,
    /// Chosen by the client, echoed in the response.
    pub request_id: u64,
    /// The actuators concerned.
    pub actuators: ActuatorMask,
    /// The client's process id (to say who owns an actuator).
    pub client_pid: u32,
    /// Zero.
    pub reserved: u32,
    /// The gains for [`ControlRequestKind::SetGains`] (zero otherwise).
    pub gains: Gains,
}

/// The result of a request (stored as `u32` in [`ControlResponse::result`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlResult {
    /// 0: done.
    Ok = 0,
    /// 1: the request's contract version differs (`detail` = the daemon's version).
    VersionMismatch = 1,
    /// 2: `kind` is not a [`ControlRequestKind`].
    UnknownRequest = 2,
    /// 3: the mask names an actuator the daemon does not have (`actuator` = its index).
    NoSuchActuator = 3,
    /// 4: owned by another client (`actuator`, `owner_client_id`, `owner_pid` say which).
    OwnedByOtherClient = 4,
    /// 5: the requester does not own the actuator (`actuator`).
    NotOwner = 5,
    /// 6: gains out of bounds (`detail` = [`GainsRejection::detail`], `actuator`).
    InvalidGains = 6,
    /// 7: refused for faults (`actuator`; `detail` = the
    /// [`FaultFlags`](super::telemetry::FaultFlags) bits it waits for): an enable while a
    /// fault is latched or a fault condition is present, a clear while a latched fault's
    /// cause persists.
    Faulted = 7,
    /// 8: the daemon is still starting (drives bringing up).
    NotReady = 8,
    /// 9: the request needs a non-empty mask.
    EmptyMask = 9,
    /// 10: a reserved field is not zero.
    ReservedNotZero = 10,
    /// 11: `client_id` is zero.
    NoClientId = 11,
    /// 12: enable refused: no fresh setpoint from the owner yet (`actuator`); send one, then
    /// enable.
    NoFreshSetpoint = 12,
}

impl ControlResult {
    /// The result for a stored value, or `None`.
    pub const fn from_raw(raw: u32) -> Option<Self> {
        match raw {
            0 => Some(Self::Ok),
            1 => Some(Self::VersionMismatch),
            2 => Some(Self::UnknownRequest),
            3 => Some(Self::NoSuchActuator),
            4 => Some(Self::OwnedByOtherClient),
            5 => Some(Self::NotOwner),
            6 => Some(Self::InvalidGains),
            7 => Some(Self::Faulted),
            8 => Some(Self::NotReady),
            9 => Some(Self::EmptyMask),
            10 => Some(Self::ReservedNotZero),
            11 => Some(Self::NoClientId),
            12 => Some(Self::NoFreshSetpoint),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u32 {
        self as u32
    }
}

/// What the daemon is (3 200 bytes): filled for every response, complete for
/// [`ControlRequestKind::GetInfo`].
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct DaemonInfo {
    /// The daemon's [`CONTRACT_VERSION`].
    pub contract_version: u32,
    /// Number of configured actuators.
    pub actuator_count: u32,
    /// Loop period, ns.
    pub period_ns: u64,
    /// This run of the daemon (as [`TelemetryFrame::daemon_epoch`](super::telemetry::TelemetryFrame::daemon_epoch)).
    pub daemon_epoch: u64,
    /// The daemon's process id.
    pub daemon_pid: u32,
    /// [`DegradedFlags`](super::telemetry::DegradedFlags) bits.
    pub degraded: u32,
    /// The instance name.
    pub instance: FixedName,
    /// Per actuator, its [`DriveKind`](crate::reference_node::DriveKind) as `u8` (0 unused).
    pub actuator_kinds: [u8; MAX_ACTUATORS],
    /// Per actuator, its name.
    pub actuator_names: [FixedName; MAX_ACTUATORS],
    /// Per actuator, its owner's client id (0: unowned).
    pub owners: [u64; MAX_ACTUATORS],
    /// Per actuator, its owner's process id (0: unowned or unknown).
    pub owner_pids: [u32; MAX_ACTUATORS],
    /// The robot file the daemon runs (empty: its built-in simulated robot).
    pub robot_file: FixedPath,
}

/// A control response (3 240 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ControlResponse {
    /// [`CONTRACT_VERSION`] of the daemon.
    pub version: u32,
    /// [`ControlResult`] as `u32`.
    pub result: u32,
    /// The request's `request_id`.
    pub request_id: u64,
    /// For [`ControlResult::OwnedByOtherClient`]: the owner's client id.
    pub owner_client_id: u64,
    /// For [`ControlResult::OwnedByOtherClient`]: the owner's process id.
    pub owner_pid: u32,
    /// The actuator the result refers to ([`NO_ACTUATOR`] if none).
    pub actuator: u32,
    /// Result-specific detail (see [`ControlResult`]).
    pub detail: u32,
    /// Zero.
    pub reserved: u32,
    /// The daemon.
    pub info: DaemonInfo,
}

/// [`ControlResponse::actuator`] when the result concerns no single actuator.
pub const NO_ACTUATOR: u32 = u32::MAX;

impl ControlRequest {
    /// A request of `kind` for `actuators`, current version, gains zero.
    pub const fn new(
        kind: ControlRequestKind,
        client_id: u64,
        request_id: u64,
        actuators: ActuatorMask,
    ) -> Self {
        Self {
            version: CONTRACT_VERSION,
            kind: kind as u32,
            client_id,
            request_id,
            actuators,
            client_pid: 0,
            reserved: 0,
            gains: Gains {
                kp: 0.0,
                ki: 0.0,
                kd: 0.0,
                feedforward: 0.0,
            },
        }
    }

    /// Checks what does not depend on the daemon's state, for a daemon serving
    /// `actuator_count` actuators: version, kind, reserved, client id, mask. Returns the
    /// kind, or the failing result and the actuator it concerns.
    pub fn check(&self, actuator_count: usize) -> Result<ControlRequestKind, (ControlResult, u32)> {
        if self.version != CONTRACT_VERSION {
            return Err((ControlResult::VersionMismatch, NO_ACTUATOR));
        }
        let kind = ControlRequestKind::from_raw(self.kind)
            .ok_or((ControlResult::UnknownRequest, NO_ACTUATOR))?;
        if self.reserved != 0 {
            return Err((ControlResult::ReservedNotZero, NO_ACTUATOR));
        }
        if self.client_id == 0 {
            return Err((ControlResult::NoClientId, NO_ACTUATOR));
        }
        if kind == ControlRequestKind::GetInfo {
            return Ok(kind);
        }
        if self.actuators.is_empty() {
            return Err((ControlResult::EmptyMask, NO_ACTUATOR));
        }
        match self.actuators.first_beyond(actuator_count) {
            Some(i) => Err((ControlResult::NoSuchActuator, i as u32)),
            None => Ok(kind),
        }
    }
}

impl DaemonInfo {
    /// An empty description, current version.
    pub const EMPTY: Self = Self {
        contract_version: CONTRACT_VERSION,
        actuator_count: 0,
        period_ns: 0,
        daemon_epoch: 0,
        daemon_pid: 0,
        degraded: 0,
        instance: FixedName::EMPTY,
        actuator_kinds: [0; MAX_ACTUATORS],
        actuator_names: [FixedName::EMPTY; MAX_ACTUATORS],
        owners: [0; MAX_ACTUATORS],
        owner_pids: [0; MAX_ACTUATORS],
        robot_file: FixedPath::EMPTY,
    };
}

impl ControlResponse {
    /// A response to `request` with `result`, no actuator, no detail.
    pub const fn new(request: &ControlRequest, result: ControlResult, info: DaemonInfo) -> Self {
        Self {
            version: CONTRACT_VERSION,
            result: result as u32,
            request_id: request.request_id,
            owner_client_id: 0,
            owner_pid: 0,
            actuator: NO_ACTUATOR,
            detail: if matches!(result, ControlResult::VersionMismatch) {
                CONTRACT_VERSION
            } else {
                0
            },
            reserved: 0,
            info,
        }
    }

    /// The result, if the stored value is valid.
    pub const fn result(&self) -> Option<ControlResult> {
        ControlResult::from_raw(self.result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOUNDS: GainBounds = GainBounds {
        kp_max: 16.0,
        ki_max: 100.0,
        kd_max: 0.1,
        feedforward_max: 1.0,
    };

    #[test]
    fn gains_are_bounded() {
        let g = Gains {
            kp: 16.0,
            ki: 50.0,
            kd: 0.01,
            feedforward: 1.0,
        };
        assert_eq!(g.validate(&BOUNDS), Ok(()));
        let cases = [
            (
                Gains { kp: f64::NAN, ..g },
                GainsRejection::NotFinite(GainField::Kp),
            ),
            (
                Gains { ki: -1.0, ..g },
                GainsRejection::Negative(GainField::Ki),
            ),
            (
                Gains { kd: 0.2, ..g },
                GainsRejection::AboveMax(GainField::Kd),
            ),
            (
                Gains {
                    feedforward: f64::INFINITY,
                    ..g
                },
                GainsRejection::NotFinite(GainField::Feedforward),
            ),
        ];
        for (gains, why) in cases {
            assert_eq!(gains.validate(&BOUNDS), Err(why));
            assert_eq!(GainsRejection::from_detail(why.detail()), Some(why));
        }
        assert_eq!(GainsRejection::from_detail(0x104), None);
        assert_eq!(GainsRejection::from_detail(0x400), None);
    }

    #[test]
    fn request_checks() {
        let mask = ActuatorMask::single(2).unwrap();
        let r = ControlRequest::new(ControlRequestKind::Claim, 7, 1, mask);
        assert_eq!(r.check(3), Ok(ControlRequestKind::Claim));
        assert_eq!(r.check(2), Err((ControlResult::NoSuchActuator, 2)));
        assert_eq!(
            ControlRequest { version: 0, ..r }.check(3),
            Err((ControlResult::VersionMismatch, NO_ACTUATOR))
        );
        assert_eq!(
            ControlRequest { kind: 99, ..r }.check(3),
            Err((ControlResult::UnknownRequest, NO_ACTUATOR))
        );
        assert_eq!(
            ControlRequest { reserved: 1, ..r }.check(3),
            Err((ControlResult::ReservedNotZero, NO_ACTUATOR))
        );
        assert_eq!(
            ControlRequest { client_id: 0, ..r }.check(3),
            Err((ControlResult::NoClientId, NO_ACTUATOR))
        );
        assert_eq!(
            ControlRequest {
                actuators: ActuatorMask::EMPTY,
                ..r
            }
            .check(3),
            Err((ControlResult::EmptyMask, NO_ACTUATOR))
        );
        let info = ControlRequest::new(ControlRequestKind::GetInfo, 7, 2, ActuatorMask::EMPTY);
        assert_eq!(info.check(0), Ok(ControlRequestKind::GetInfo));
    }

    #[test]
    fn stored_codes_are_checked() {
        for k in ControlRequestKind::ALL {
            assert_eq!(ControlRequestKind::from_raw(k.raw()), Some(k));
        }
        assert_eq!(ControlRequestKind::from_raw(0), None);
        for raw in 0..=11 {
            assert_eq!(
                ControlResult::from_raw(raw).map(ControlResult::raw),
                Some(raw)
            );
        }
        assert_eq!(ControlResult::from_raw(12), None);
        let req = ControlRequest::new(ControlRequestKind::Claim, 7, 99, ActuatorMask::first(1));
        let resp = ControlResponse::new(&req, ControlResult::VersionMismatch, DaemonInfo::EMPTY);
        assert_eq!(resp.request_id, 99);
        assert_eq!(resp.detail, CONTRACT_VERSION);
        assert_eq!(resp.result(), Some(ControlResult::VersionMismatch));
    }
}
