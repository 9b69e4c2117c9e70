//! The force-control laws of the thesis and the enum the daemon holds per actuator.
//!
//! Every law is a small `Copy` struct with `step(&LawInput) -> LawOutput` and `reset()`.
//! Common contract:
//! - the force error is `F_e = F_d − F_l` (eq. 3.3), N;
//! - `LawInput::gain_scale` multiplies the loop gains (gain scheduling, see
//!   [`crate::GainSchedule`]); 1 for a linear spring;
//! - the command is clamped to the configured command limits (which always contain 0) and
//!   [`LawOutput::saturated`] says when the clamp acted;
//! - any non-finite input, a period ≤ 0 or a gain scale ≤ 0 gives command 0 with
//!   [`LawOutput::invalid_input`] set and leaves the law's state untouched; finite inputs so
//!   absurd that the arithmetic overflows to NaN are treated the same way (a PD derivative
//!   then restarts from that sample). No input makes a law panic or return a non-finite
//!   command.
//!
//! Discretisation (what `sea-model` must reproduce to predict the closed loop): the
//! command computed from the sample at `t_k` is meant to be held over one period (ZOH);
//! integrals use the backward rectangle `I_k = I_(k−1) + T·(…)_k`; derivatives use
//! [`crate::FilteredDerivative`].

mod p;
mod pd;
mod pi;

pub use p::{PConfig, PGains, PLaw};
pub use pd::{DerivativeSource, PdConfig, PdGains, PdLaw};
pub use pi::{AntiWindup, Dither, PiConfig, PiGains, PiLaw};

use crate::error::ConfigError;
use crate::interval::Interval;
use core::fmt;

/// One cycle's input to a force law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawInput {
    /// Desired force `F_d`, N.
    pub desired: f64,
    /// Measured (spring) force `F_l`, N.
    pub measured: f64,
    /// Loop period `T` of this cycle, s.
    pub period: f64,
    /// Multiplier on the loop gains (gain scheduling); 1 when not scheduling.
    pub gain_scale: f64,
}

impl LawInput {
    /// Input without gain scheduling (`gain_scale = 1`).
    #[inline]
    pub fn new(desired: f64, measured: f64, period: f64) -> Self {
        Self {
            desired,
            measured,
            period,
            gain_scale: 1.0,
        }
    }

    /// The same input with a gain scale.
    #[inline]
    pub fn with_gain_scale(self, gain_scale: f64) -> Self {
        Self { gain_scale, ..self }
    }

    /// The force error `F_d − F_l`, or `None` when the input is unusable.
    #[inline]
    pub(crate) fn error(&self) -> Option<f64> {
        let e = self.desired - self.measured;
        let ok = e.is_finite()
            && self.desired.is_finite()
            && self.period.is_finite()
            && self.period > 0.0
            && self.gain_scale.is_finite()
            && self.gain_scale > 0.0;
        if ok { Some(e) } else { None }
    }
}

/// One cycle's output of a force law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// The drive command, in the law's unit (see [`CommandKind`]); always finite.
    pub command: f64,
    /// The force error `F_d − F_l` used, N (0 when the input was invalid).
    pub error: f64,
    /// True when the command limit clamped the command this cycle.
    pub saturated: bool,
    /// True when the input was unusable; the command is then 0.
    pub invalid_input: bool,
}

impl LawOutput {
    /// The output for an unusable input.
    pub(crate) const INVALID: Self = Self {
        command: 0.0,
        error: 0.0,
        saturated: false,
        invalid_input: true,
    };

    /// Clamps `raw` into `limits`; NaN gives the invalid output.
    #[inline]
    pub(crate) fn limited(raw: f64, error: f64, limits: &Interval) -> Self {
        if raw.is_nan() {
            return Self::INVALID;
        }
        let command = limits.clamp(raw);
        Self {
            command,
            error,
            saturated: command != raw,
            invalid_input: false,
        }
    }
}

/// What a law's command means to the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandKind {
    /// Actuator velocity, m/s (CiA 402 cyclic synchronous velocity; thesis ch. 3).
    Velocity,
    /// Servo-valve current, A (manufacturer mode; thesis ch. 4).
    ValveCurrent,
    /// Motor force at the spring, N (cyclic synchronous torque after the transmission
    /// ratio; thesis ch. 5).
    MotorForce,
}

/// Which law a [`ForceLaw`] or a [`Gains`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// [`PLaw`].
    P,
    /// [`PiLaw`].
    Pi,
    /// [`PdLaw`].
    Pd,
}

/// A runtime gain change was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainError {
    /// A gain is NaN/∞ or outside its configured bounds.
    Invalid(ConfigError),
    /// The gains are for another law than the actuator runs.
    WrongLaw {
        /// The law the actuator runs.
        law: LawKind,
        /// The law the gains were for.
        gains: LawKind,
    },
}

impl fmt::Display for GainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(e) => write!(f, "gain refused: {e}"),
            Self::WrongLaw { law, gains } => {
                write!(
                    f,
                    "gains for law {gains:?} sent to an actuator running law {law:?}"
                )
            }
        }
    }
}

impl From<ConfigError> for GainError {
    fn from(e: ConfigError) -> Self {
        Self::Invalid(e)
    }
}

/// Validates gain bounds: finite, `0 <= min <= max`.
pub(crate) fn gain_bounds(field: &'static str, b: Interval) -> Result<Interval, ConfigError> {
    if b.min() < 0.0 {
        return Err(ConfigError::Negative {
            field,
            value: b.min(),
        });
    }
    Ok(b)
}

/// Validates command limits: they must contain 0 (the fault reaction commands 0).
pub(crate) fn command_limits(limits: Interval) -> Result<Interval, ConfigError> {
    if limits.contains(0.0) {
        Ok(limits)
    } else {
        Err(ConfigError::OutOfRange {
            field: "command_limits",
            value: 0.0,
            min: limits.min(),
            max: limits.max(),
        })
    }
}

/// Gains of any law, as a client sends them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gains {
    /// For [`PLaw`].
    P(PGains),
    /// For [`PiLaw`].
    Pi(PiGains),
    /// For [`PdLaw`].
    Pd(PdGains),
}

impl Gains {
    /// Which law these gains are for.
    pub fn kind(&self) -> LawKind {
        match self {
            Self::P(_) => LawKind::P,
            Self::Pi(_) => LawKind::Pi,
            Self::Pd(_) => LawKind::Pd,
        }
    }
}

/// One actuator's force law, held by value (no allocation, no dynamic dispatch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForceLaw {
    /// P on force error → velocity (ch. 3).
    P(PLaw),
    /// PI → valve current (ch. 4).
    Pi(PiLaw),
    /// PD → motor force (ch. 5).
    Pd(PdLaw),
}

impl ForceLaw {
    /// Runs one cycle.
    #[inline]
    pub fn step(&mut self, input: &LawInput) -> LawOutput {
        match self {
            Self::P(l) => l.step(input),
            Self::Pi(l) => l.step(input),
            Self::Pd(l) => l.step(input),
        }
    }

    /// Clears the law's state (integrator, derivative filter, dither phase).
    pub fn reset(&mut self) {
        match self {
            Self::P(_) => {}
            Self::Pi(l) => l.reset(),
            Self::Pd(l) => l.reset(),
        }
    }

    /// Which law this is.
    pub fn kind(&self) -> LawKind {
        match self {
            Self::P(_) => LawKind::P,
            Self::Pi(_) => LawKind::Pi,
            Self::Pd(_) => LawKind::Pd,
        }
    }

    /// What the command means.
    pub fn command_kind(&self) -> CommandKind {
        match self {
            Self::P(_) => CommandKind::Velocity,
            Self::Pi(_) => CommandKind::ValveCurrent,
            Self::Pd(_) => CommandKind::MotorForce,
        }
    }

    /// The current gains.
    pub fn gains(&self) -> Gains {
        match self {
            Self::P(l) => Gains::P(l.gains()),
            Self::Pi(l) => Gains::Pi(l.gains()),
            Self::Pd(l) => Gains::Pd(l.gains()),
        }
    }

    /// Replaces the gains after checking them against the configured bounds; on error
    /// nothing changes.
    pub fn set_gains(&mut self, gains: Gains) -> Result<(), GainError> {
        match (self, gains) {
            (Self::P(l), Gains::P(g)) => l.set_gains(g),
            (Self::Pi(l), Gains::Pi(g)) => l.set_gains(g),
            (Self::Pd(l), Gains::Pd(g)) => l.set_gains(g),
            (law, g) => Err(GainError::WrongLaw {
                law: law.kind(),
                gains: g.kind(),
            }),
        }
    }

    /// Checks that the law can run at `period` (the dither must lie below the Nyquist
    /// frequency). The daemon calls it once with its configured rate.
    pub fn check_period(&self, period: f64) -> Result<(), ConfigError> {
        crate::error::positive("period", period)?;
        match self {
            Self::Pi(l) => l.check_period(period),
            Self::P(_) | Self::Pd(_) => Ok(()),
        }
    }
}
