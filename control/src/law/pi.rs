//! PI → servo-valve current with anti-windup and optional dither (thesis ch. 4, eq. 4.4,
//! dither §4.4.3).

use super::{GainError, LawInput, LawOutput, command_limits, gain_bounds};
use crate::error::{ConfigError, non_negative, positive};
use crate::interval::Interval;
use crate::math;

/// Gains of [`PiLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiGains {
    /// `K` of eq. 4.4 in SI form, A/N: valve current per newton of force error. The
    /// thesis leaves the units open ("K and K_i have the proper units to take voltage
    /// signals F_d and F_l … to control current"), and its K = 3 (fig. 4-12) is in the lab's
    /// sensor-volt/valve-drive units, so it is not 3 A/N: convert it with the sensor's V/N
    /// and the valve amplifier's A/V, or design from the dimensionless loop gain of
    /// eq. 4.14, `κ = k_s·K·K_v/(ω_o·A)` (K_v in (m³/s)/A, A in m²), which is unit-free
    /// exactly when K is in A/N.
    pub k: f64,
    /// `K_i` of eq. 4.4, 1/s: the controller zero sits at `ω_i = K_i` rad/s.
    pub ki: f64,
}

/// How the integrator is kept from winding up while the command saturates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AntiWindup {
    /// Conditional integration: the integrator does not move further in the direction that
    /// deepens the saturation.
    Clamp,
    /// Back-calculation: the integrator is pulled toward the value that just unsaturates
    /// the command, `İ += (u_sat − u)/T_t`, with tracking time `T_t` (s, > 0; the step uses
    /// `min(T/T_t, 1)` so it never overshoots).
    BackCalculation {
        /// Tracking time constant `T_t`, s.
        tracking_time: f64,
    },
}

/// Sinusoidal dither added to the valve current (thesis §4.4.3: 1 % of rated current at
/// 100 Hz removed the stiction hunting of the integrator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dither {
    /// Amplitude, A (≥ 0).
    pub amplitude: f64,
    /// Frequency, Hz (> 0, below the loop's Nyquist frequency).
    pub frequency: f64,
}

impl Dither {
    /// The thesis's choice: 1 % of the valve's rated current at 100 Hz.
    pub fn thesis(rated_current: f64) -> Self {
        Self {
            amplitude: 0.01 * rated_current,
            frequency: 100.0,
        }
    }
}

/// Configuration of [`PiLaw`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiConfig {
    /// Initial gains.
    pub gains: PiGains,
    /// Allowed range of `k` for runtime changes, A/N.
    pub k_bounds: Interval,
    /// Allowed range of `ki` for runtime changes, 1/s.
    pub ki_bounds: Interval,
    /// Valve current limits, A (must contain 0).
    pub command_limits: Interval,
    /// Anti-windup method.
    pub anti_windup: AntiWindup,
    /// Optional dither.
    pub dither: Option<Dither>,
}

/// `i = K·(1 + K_i/s)·(F_d − F_l)` (eq. 4.4), discretised as
/// `I_k = I_(k−1) + s_g·K·K_i·T·e_k`, `i_k = s_g·K·e_k + I_k + d_k`, clamped to the limits
/// (`s_g` the gain scale, `d_k` the dither).
///
/// The integrator holds amperes, not newton-seconds, so a gain change or a scheduled gain
/// does not make the command jump (bumpless); it is additionally bounded to the command
/// limits. The dither phase is deterministic: it starts at 0 after construction or
/// [`reset`](Self::reset) and advances by `f·T` each cycle, so at a fixed period
/// `d_k = A·sin(2π·f·k·T)` with `k` the cycle count since reset. Anti-windup decisions use
/// the command without dither.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiLaw {
    gains: PiGains,
    k_bounds: Interval,
    ki_bounds: Interval,
    limits: Interval,
    anti_windup: AntiWindup,
    dither: Option<Dither>,
    integrator: f64,
    phase: f64,
}

impl PiLaw {
    /// Validates the configuration.
    pub fn new(config: PiConfig) -> Result<Self, ConfigError> {
        let k_bounds = gain_bounds("k_bounds", config.k_bounds)?;
        let ki_bounds = gain_bounds("ki_bounds", config.ki_bounds)?;
        k_bounds.check("k", config.gains.k)?;
        ki_bounds.check("ki", config.gains.ki)?;
        let limits = command_limits(config.command_limits)?;
        if let AntiWindup::BackCalculation { tracking_time } = config.anti_windup {
            positive("tracking_time", tracking_time)?;
        }
        if let Some(d) = config.dither {
            non_negative("dither.amplitude", d.amplitude)?;
            positive("dither.frequency", d.frequency)?;
        }
        Ok(Self {
            gains: config.gains,
            k_bounds,
            ki_bounds,
            limits,
            anti_windup: config.anti_windup,
            dither: config.dither,
            integrator: 0.0,
            phase: 0.0,
        })
    }

    /// Runs one cycle.
    #[inline]
    pub fn step(&mut self, input: &LawInput) -> LawOutput {
        let Some(e) = input.error() else {
            return LawOutput::INVALID;
        };
        let k = input.gain_scale * self.gains.k;
        let proportional = k * e;
        let increment = k * self.gains.ki * input.period * e;
        if proportional.is_nan() || increment.is_nan() {
            return LawOutput::INVALID;
        }
        let candidate = self.integrator + increment;
        let unsaturated = proportional + candidate;
        let integrator = match self.anti_windup {
            AntiWindup::Clamp => {
                let deeper = (unsaturated > self.limits.max() && increment > 0.0)
                    || (unsaturated < self.limits.min() && increment < 0.0);
                if deeper { self.integrator } else { candidate }
            }
            AntiWindup::BackCalculation { tracking_time } => {
                let gain = (input.period / tracking_time).min(1.0);
                candidate + gain * (self.limits.clamp(unsaturated) - unsaturated)
            }
        };
        // Infinite intermediate values (huge but finite inputs) can only produce NaN here;
        // then the state stays as it was.
        if integrator.is_nan() {
            return LawOutput::INVALID;
        }
        let dither = self.dither_sample(input.period);
        self.integrator = self.limits.clamp(integrator);
        LawOutput::limited(proportional + self.integrator + dither, e, &self.limits)
    }

    /// This cycle's dither value; advances the phase.
    #[inline]
    fn dither_sample(&mut self, period: f64) -> f64 {
        let Some(d) = self.dither else { return 0.0 };
        let value = d.amplitude * math::sin_turns(self.phase);
        let next = self.phase + d.frequency * period;
        // Keep the phase in [0, 1). `next` is ≥ 0; beyond 2^52 (an absurd period) or for
        // non-finite values the fraction is meaningless and the phase restarts at 0.
        self.phase = if next < 4_503_599_627_370_496.0 {
            next - (next as u64) as f64
        } else {
            0.0
        };
        value
    }

    /// Clears the integrator and the dither phase.
    pub fn reset(&mut self) {
        self.integrator = 0.0;
        self.phase = 0.0;
    }

    /// The integrator's contribution to the command, A.
    pub fn integrator(&self) -> f64 {
        self.integrator
    }

    /// The current gains.
    pub fn gains(&self) -> PiGains {
        self.gains
    }

    /// Replaces the gains if they lie within the configured bounds (bumpless: the
    /// integrator keeps its value in amperes).
    pub fn set_gains(&mut self, gains: PiGains) -> Result<(), GainError> {
        self.k_bounds.check("k", gains.k)?;
        self.ki_bounds.check("ki", gains.ki)?;
        self.gains = gains;
        Ok(())
    }

    /// Checks the dither frequency against the Nyquist frequency `1/(2T)` of `period`.
    pub fn check_period(&self, period: f64) -> Result<(), ConfigError> {
        let period = positive("period", period)?;
        let nyquist = 0.5 / period;
        match self.dither {
            Some(d) if d.frequency >= nyquist => Err(ConfigError::AboveNyquist {
                field: "dither.frequency",
                frequency: d.frequency,
                nyquist,
            }),
            _ => Ok(()),
        }
    }
}
