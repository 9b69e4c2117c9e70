//! P on force error → velocity command: the minimal model's law, eq. 3.4.

use super::{GainError, LawInput, LawOutput, command_limits, gain_bounds};
use crate::error::ConfigError;
use crate::interval::Interval;

/// Gains of [`PLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PGains {
    /// `K` of eq. 3.4, (m/s)/N: velocity command per newton of force error. With the
    /// drive's velocity gain `K_m` (dimensionless in SI, 1 for a drive that tracks its
    /// velocity command) the closed-loop bandwidth is `ω_c = k_s·K·K_m` (eq. 3.13).
    pub k: f64,
}

/// Configuration of [`PLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PConfig {
    /// Initial gains.
    pub gains: PGains,
    /// Allowed range of `k` for runtime changes, (m/s)/N.
    pub k_bounds: Interval,
    /// Velocity command limits, m/s (must contain 0).
    pub command_limits: Interval,
}

/// `v_c = K·(F_d − F_l)` (eq. 3.4), clamped to the command limits.
///
/// On the thesis's velocity-source plant `Ẋ_m = K_m·v_c` against a fixed load, sampled with
/// period `T` and the command held, the force error decays exactly as
/// `F_e,k = F_e,0·(1 − k_s K K_m T)^k` (the discrete image of eq. 3.12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PLaw {
    gains: PGains,
    k_bounds: Interval,
    limits: Interval,
}

impl PLaw {
    /// Validates the configuration (gain within its bounds, bounds ≥ 0, limits contain 0).
    pub fn new(config: PConfig) -> Result<Self, ConfigError> {
        let k_bounds = gain_bounds("k_bounds", config.k_bounds)?;
        k_bounds.check("k", config.gains.k)?;
        let limits = command_limits(config.command_limits)?;
        Ok(Self {
            gains: config.gains,
            k_bounds,
            limits,
        })
    }

    /// Runs one cycle.
    #[inline]
    pub fn step(&mut self, input: &LawInput) -> LawOutput {
        let Some(e) = input.error() else {
            return LawOutput::INVALID;
        };
        LawOutput::limited(input.gain_scale * self.gains.k * e, e, &self.limits)
    }

    /// The current gains.
    pub fn gains(&self) -> PGains {
        self.gains
    }

    /// Replaces the gains if they lie within the configured bounds.
    pub fn set_gains(&mut self, gains: PGains) -> Result<(), GainError> {
        self.k_bounds.check("k", gains.k)?;
        self.gains = gains;
        Ok(())
    }
}
