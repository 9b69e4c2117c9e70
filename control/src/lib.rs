//! # sea-control
//!
//! **Responsibility:** the arithmetic of one actuator's force loop, as pure functions and
//! small state machines: force estimation from spring deflection (linear or calibrated
//! nonlinear spring, offset/scale calibration, filters), the force-control laws of the
//! thesis (P, PI with anti-windup and dither, PD with filtered derivative and feedforward,
//! impedance setpoints, gain scheduling) and the per-actuator supervisor (limits, timeouts,
//! faults). Time and inputs are passed in; there is no I/O.
//!
//! **Allowed dependencies:** none (`#![no_std]`, no `alloc`). It never depends on
//! `sea-model` or `sea-sim`: the controller is never checked against its own copy of the
//! plant.
//!
//! ## Gains and the thesis's symbols
//!
//! All quantities SI. `e = F_d − F_l` is the force error (eq. 3.3), N.
//!
//! | law | command | gain field | thesis symbol | SI unit | thesis equation |
//! |-----|---------|------------|---------------|---------|-----------------|
//! | [`PLaw`]  | velocity `v_c`, m/s   | `k`  | `K`   | (m/s)/N | `v_c = K f_e` (3.4); `ω_c = k_s K K_m` (3.13) |
//! | [`PiLaw`] | valve current `i`, A  | `k`  | `K`   | A/N     | `i = K(1 + K_i/s) f_e` (4.4); `κ = k_s K K_v/(ω_o A)` (4.14) |
//! |           |                       | `ki` | `K_i` | 1/s     | zero at `ω_i = K_i` |
//! | [`PdLaw`] | motor force `F_m`, N  | `kp` | `K_p` | 1       | `F_m = (K_p + K_d s) f_e` (5.1); `K_p = (ω_c/ω_o)²` (5.22) |
//! |           |                       | `kd` | `K_d` | s       | `K_d = (2ζ_c ω_c m_m − b_m)/k_s` (5.23) |
//!
//! The drive's own gains of the thesis (`K_m` of eq. 3.5, the amplifier `K_a` of ch. 5, the
//! valve's `K_v`) are plant parameters, not controller gains: they are 1 (K_m, K_a) or
//! physical (K_v) and live in `sea-model`. [`GainSchedule`] multiplies every loop gain by
//! `k_nominal / k_local` (§6.1.2; derivation in its module).
//!
//! ## One cycle, as the daemon runs it
//!
//! ```
//! use sea_control::*;
//! # fn main() -> Result<(), ConfigError> {
//! let period = 1e-3;
//! let mut estimator = ForceEstimator::new(
//!     Calibration::new(2048.0, 1e-6)?,          // counts → m
//!     Spring::linear(300_000.0)?,               // N/m
//!     Some(LowPass::from_cutoff(500.0, period)?),
//! );
//! let mut law = ForceLaw::Pd(PdLaw::new(PdConfig {
//!     gains: PdGains { kp: 10.0, kd: 0.01 },
//!     kp_bounds: Interval::new("kp_bounds", 0.0, 50.0)?,
//!     kd_bounds: Interval::new("kd_bounds", 0.0, 0.1)?,
//!     derivative_time_constant: 5e-4,
//!     derivative_source: DerivativeSource::Error,
//!     feedforward: true,
//!     command_limits: Interval::symmetric("command_limits", 2_000.0)?,
//! })?);
//! let mut supervisor = Supervisor::new(SupervisorConfig {
//!     period,
//!     sensor_missing_cycles: 3,
//!     heartbeat_timeout: 0.1,
//!     setpoint_timeout: 0.05,
//!     stale_reaction: Reaction::ZeroForceThenDisable,
//!     limit_reaction: Reaction::ZeroForceThenDisable,
//!     safe_stop_time: 0.2,
//!     limits: Limits {
//!         max_force: 1_500.0,
//!         deflection: Interval::symmetric("deflection", 0.006)?,
//!         motor_position: Interval::new("motor_position", -0.1, 0.1)?,
//!         max_saturated_cycles: None,
//!     },
//! })?;
//! let setpoint = Setpoint::Force(100.0);
//!
//! // Each cycle:
//! let estimate = estimator.step(2100.0);
//! let out = supervisor.step(&CycleInput {
//!     sensor: Some(SensorReading {
//!         force: estimate.force,
//!         deflection: estimate.deflection,
//!         motor_position: 0.0,
//!     }),
//!     heartbeat_age: 0.01,
//!     setpoint_age: 0.001,
//!     drive_fault: false,
//!     bus_ok: true,
//!     emcy: None,
//! });
//! if out.reset_law {
//!     law.reset();
//! }
//! let command = match out.directive {
//!     Directive::Track => {
//!         let f_d = setpoint.desired_force(0.0, 0.0);
//!         law.step(&LawInput::new(f_d, estimate.force, period)).command
//!     }
//!     Directive::ZeroForce => law.step(&LawInput::new(0.0, estimate.force, period)).command,
//!     Directive::Disable => 0.0,
//! };
//! assert_eq!(command, 0.0); // still Off: nothing is commanded
//! # Ok(())
//! # }
//! ```
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
#![deny(missing_docs)]

mod error;
mod estimate;
mod interval;
mod law;
mod math;
mod schedule;
mod setpoint;
mod supervisor;

pub use error::ConfigError;
pub use estimate::{
    Calibration, CurvePoint, FilteredDerivative, ForceEstimate, ForceEstimator, LowPass,
    MAX_CURVE_POINTS, Spring, SpringCurve, SpringState,
};
pub use interval::Interval;
pub use law::{
    AntiWindup, CommandKind, DerivativeSource, Dither, ForceLaw, GainError, Gains, LawInput,
    LawKind, LawOutput, PConfig, PGains, PLaw, PdConfig, PdGains, PdLaw, PiConfig, PiGains, PiLaw,
};
pub use schedule::GainSchedule;
pub use setpoint::{ImpedanceSetpoint, Setpoint, SetpointBounds, load_position};
pub use supervisor::{
    CycleInput, Directive, FaultKind, FaultRecord, FaultSet, Limits, Reaction, SensorReading,
    State, Supervisor, SupervisorConfig, SupervisorOutput, TransitionError,
};
