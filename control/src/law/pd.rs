//! PD → motor force with filtered derivative and optional feedforward (thesis ch. 5,
//! eq. 5.1; feedforward eq. 5.27).

use super::{GainError, LawInput, LawOutput, command_limits, gain_bounds};
use crate::error::{ConfigError, non_negative};
use crate::estimate::FilteredDerivative;
use crate::interval::Interval;

/// Gains of [`PdLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdGains {
    /// `K_p` of eq. 5.1, dimensionless (N of motor force per N of force error; the
    /// amplifier gain `K_a` = 1 is lumped in, as in the thesis). Design rule eq. 5.22:
    /// `K_p = (ω_c/ω_o)²`.
    pub kp: f64,
    /// `K_d` of eq. 5.1, s (N of motor force per N/s of force-error rate). Design rule
    /// eq. 5.23: `K_d = (2ζ_c ω_c m_m − b_m)/k_s`.
    pub kd: f64,
}

/// What the derivative term differentiates.
///
/// Both choices give the same closed-loop poles and the same output impedance (eq. 5.8:
/// the load-motion path reaches the controller only through `F_l`); they differ in the
/// zero of the tracking response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DerivativeSource {
    /// `K_d·d/dt(F_d − F_l)`: exactly eq. 5.1, so the tracking response is eq. 5.7 with its
    /// zero at `−K_p/K_d`, which the thesis's gain design (eqs. 5.22–5.23) and `sea-model`'s
    /// prediction assume. A step in `F_d` gives a derivative kick of total impulse
    /// `K_d·ΔF_d` spread over the filter time constant (and clamped by the command limit).
    /// The default.
    Error,
    /// `−K_d·dF_l/dt`: no kick on setpoint steps (useful when clients send steps), at the
    /// price of losing the zero (tracking `K_p/(…)` instead of `(K_d s + K_p)/(…)`).
    Measurement,
}

/// Configuration of [`PdLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdConfig {
    /// Initial gains.
    pub gains: PdGains,
    /// Allowed range of `kp` for runtime changes.
    pub kp_bounds: Interval,
    /// Allowed range of `kd` for runtime changes, s.
    pub kd_bounds: Interval,
    /// Time constant of the derivative's first-order filter, s (≥ 0; 0 = plain backward
    /// difference).
    pub derivative_time_constant: f64,
    /// What the derivative acts on.
    pub derivative_source: DerivativeSource,
    /// Add `F_d` to the motor force (eq. 5.27 `F_m ≈ K_p F_e + F_d`): the DC gain becomes
    /// 1 instead of `K_p/(K_p + 1)` (eq. 5.7 at s = 0).
    pub feedforward: bool,
    /// Motor force limits, N (must contain 0); typically ±F_sat.
    pub command_limits: Interval,
}

/// `F_m = [F_d] + s_g·(K_p·e + K_d·D_k)` with `D_k` the filtered derivative of the chosen
/// source (see [`crate::FilteredDerivative`]), clamped to the command limits. The
/// derivative filter is rediscretised whenever the period changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdLaw {
    gains: PdGains,
    kp_bounds: Interval,
    kd_bounds: Interval,
    source: DerivativeSource,
    feedforward: bool,
    limits: Interval,
    derivative: FilteredDerivative,
    time_constant: f64,
}

/// The period the derivative filter is built for before the first step.
const INITIAL_PERIOD: f64 = 1e-3;

impl PdLaw {
    /// Validates the configuration.
    pub fn new(config: PdConfig) -> Result<Self, ConfigError> {
        let kp_bounds = gain_bounds("kp_bounds", config.kp_bounds)?;
        let kd_bounds = gain_bounds("kd_bounds", config.kd_bounds)?;
        kp_bounds.check("kp", config.gains.kp)?;
        kd_bounds.check("kd", config.gains.kd)?;
        let limits = command_limits(config.command_limits)?;
        let tau = non_negative("derivative_time_constant", config.derivative_time_constant)?;
        Ok(Self {
            gains: config.gains,
            kp_bounds,
            kd_bounds,
            source: config.derivative_source,
            feedforward: config.feedforward,
            limits,
            derivative: FilteredDerivative::new(tau, INITIAL_PERIOD)?,
            time_constant: tau,
        })
    }

    /// Runs one cycle.
    #[inline]
    pub fn step(&mut self, input: &LawInput) -> LawOutput {
        let Some(e) = input.error() else {
            return LawOutput::INVALID;
        };
        if input.period != self.derivative.period()
            && self.derivative.set_period(input.period).is_err()
        {
            return LawOutput::INVALID;
        }
        let source = match self.source {
            DerivativeSource::Error => e,
            DerivativeSource::Measurement => -input.measured,
        };
        // A rate that overflows (a jump between absurd but finite values) restarts the
        // derivative filter from this sample; this one cycle then commands 0.
        let rate = self.derivative.step(source);
        if !rate.is_finite() {
            return LawOutput::INVALID;
        }
        let s = input.gain_scale;
        let ff = if self.feedforward { input.desired } else { 0.0 };
        LawOutput::limited(
            ff + s * (self.gains.kp * e + self.gains.kd * rate),
            e,
            &self.limits,
        )
    }

    /// Clears the derivative filter.
    pub fn reset(&mut self) {
        self.derivative.reset();
    }

    /// The current gains.
    pub fn gains(&self) -> PdGains {
        self.gains
    }

    /// The derivative filter's time constant, s.
    pub fn derivative_time_constant(&self) -> f64 {
        self.time_constant
    }

    /// Replaces the gains if they lie within the configured bounds.
    pub fn set_gains(&mut self, gains: PdGains) -> Result<(), GainError> {
        self.kp_bounds.check("kp", gains.kp)?;
        self.kd_bounds.check("kd", gains.kd)?;
        self.gains = gains;
        Ok(())
    }
}
