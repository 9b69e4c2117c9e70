//! Force estimation from the directly measured spring deflection (thesis §3.1.1, eq. 3.1:
//! `f_l = k_s·x_s`; §6.1.2 for stiffening springs): sensor calibration, the spring model,
//! and the two discrete filters of the loop (a first-order low-pass for the measurement and
//! the filtered derivative of the PD law).

use crate::error::{ConfigError, finite, non_negative, positive};
use crate::math;

/// Largest number of points a [`SpringCurve`] holds (fixed capacity, no allocation).
pub const MAX_CURVE_POINTS: usize = 16;

/// Raw sensor reading → spring deflection in metres: `x_s = scale·(raw − offset)`.
///
/// `raw` is whatever the drive reports (encoder counts, ADC counts, volts); `offset` is the
/// raw reading at zero spring force, `scale` is metres per raw unit (negative if the sensor
/// counts the other way).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    offset: f64,
    scale: f64,
}

impl Calibration {
    /// Validates `offset` (finite) and `scale` (finite, non-zero), m per raw unit.
    pub fn new(offset: f64, scale: f64) -> Result<Self, ConfigError> {
        finite("offset", offset)?;
        finite("scale", scale)?;
        if scale == 0.0 {
            return Err(ConfigError::Zero { field: "scale" });
        }
        Ok(Self { offset, scale })
    }

    /// The identity calibration (the drive already reports metres).
    pub const IDENTITY: Self = Self {
        offset: 0.0,
        scale: 1.0,
    };

    /// Deflection in metres for a raw reading.
    #[inline]
    pub fn deflection(&self, raw: f64) -> f64 {
        self.scale * (raw - self.offset)
    }
}

/// One point of a force–deflection curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Spring deflection, m.
    pub deflection: f64,
    /// Spring force at that deflection, N.
    pub force: f64,
}

/// A calibrated, monotonic force–deflection curve (e.g. a stiffening spring, thesis §6.1.2),
/// interpolated piecewise-linearly; beyond the end points it extrapolates with the end
/// segments' slopes (the deflection limit of [`crate::Limits`] is what catches bottoming).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringCurve {
    points: [CurvePoint; MAX_CURVE_POINTS],
    /// `slopes[i]`: stiffness of the segment `points[i]..points[i + 1]`, N/m.
    slopes: [f64; MAX_CURVE_POINTS - 1],
    len: usize,
}

/// Force and local stiffness of a spring at one deflection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringState {
    /// Spring force, N.
    pub force: f64,
    /// Local stiffness dF/dx, N/m (the slope of the segment containing the deflection).
    pub stiffness: f64,
    /// False when the deflection lies outside the curve's table (extrapolated).
    pub in_table: bool,
}

impl SpringCurve {
    /// Validates and copies `points`: 2 to [`MAX_CURVE_POINTS`] finite points, strictly
    /// rising in both deflection and force (positive stiffness everywhere, which the gain
    /// schedule divides by), containing (0, 0) exactly.
    pub fn new(points: &[CurvePoint]) -> Result<Self, ConfigError> {
        if points.len() < 2 || points.len() > MAX_CURVE_POINTS {
            return Err(ConfigError::CurvePointCount { len: points.len() });
        }
        let mut table = [CurvePoint {
            deflection: 0.0,
            force: 0.0,
        }; MAX_CURVE_POINTS];
        let mut has_origin = false;
        for (i, p) in points.iter().enumerate() {
            finite("curve.deflection", p.deflection)?;
            finite("curve.force", p.force)?;
            if i > 0 {
                let prev = points[i - 1];
                if p.deflection <= prev.deflection || p.force <= prev.force {
                    return Err(ConfigError::CurveNotMonotonic { index: i });
                }
            }
            has_origin |= p.deflection == 0.0 && p.force == 0.0;
            table[i] = *p;
        }
        if !has_origin {
            return Err(ConfigError::CurveWithoutOrigin);
        }
        let mut slopes = [0.0; MAX_CURVE_POINTS - 1];
        for (i, pair) in points.windows(2).enumerate() {
            let slope = (pair[1].force - pair[0].force) / (pair[1].deflection - pair[0].deflection);
            // Finite points can still give an infinite slope (e.g. 1e308 N over 1e-300 m).
            slopes[i] = positive("curve.stiffness", slope)?;
        }
        Ok(Self {
            points: table,
            slopes,
            len: points.len(),
        })
    }

    /// The stored points.
    pub fn points(&self) -> &[CurvePoint] {
        &self.points[..self.len]
    }

    /// Force and local stiffness at `deflection` (m). NaN in gives NaN force out.
    #[inline]
    pub fn evaluate(&self, deflection: f64) -> SpringState {
        // Binary search for the segment i (points[i]..points[i+1]) containing the
        // deflection; the segment to the right wins at a breakpoint, the end segments
        // extend beyond the table. At most log2(MAX_CURVE_POINTS) = 4 iterations.
        let last = self.len - 1;
        let (mut lo, mut hi) = (0, last);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if deflection >= self.points[mid].deflection {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let a = self.points[lo];
        let stiffness = self.slopes[lo];
        SpringState {
            force: a.force + stiffness * (deflection - a.deflection),
            stiffness,
            in_table: deflection >= self.points[0].deflection
                && deflection <= self.points[last].deflection,
        }
    }
}

/// The spring between motor and load.
#[allow(
    clippy::large_enum_variant,
    reason = "held by value per actuator without allocation; the curve's fixed table is the point"
)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spring {
    /// Hooke's law, eq. 3.1: `F = k_s·x`, `k_s` in N/m.
    Linear {
        /// Stiffness, N/m.
        stiffness: f64,
    },
    /// A calibrated nonlinear curve.
    Curve(SpringCurve),
}

impl Spring {
    /// A validated linear spring (`stiffness` finite, > 0, N/m).
    pub fn linear(stiffness: f64) -> Result<Self, ConfigError> {
        Ok(Self::Linear {
            stiffness: positive("stiffness", stiffness)?,
        })
    }

    /// Force and local stiffness at `deflection` (m).
    #[inline]
    pub fn evaluate(&self, deflection: f64) -> SpringState {
        match self {
            Self::Linear { stiffness } => SpringState {
                force: stiffness * deflection,
                stiffness: *stiffness,
                in_table: true,
            },
            Self::Curve(curve) => curve.evaluate(deflection),
        }
    }

    /// The stiffness at zero deflection (the natural nominal stiffness for gain scheduling).
    pub fn stiffness_at_zero(&self) -> f64 {
        self.evaluate(0.0).stiffness
    }
}

/// `a = e^(−T/τ)`, the pole of a first-order lag sampled with period `T`.
fn pole(time_constant: f64, period: f64) -> f64 {
    if time_constant == 0.0 {
        0.0
    } else {
        math::exp(-period / time_constant)
    }
}

/// First-order low-pass `1/(τs + 1)`, discretised exactly for the period:
/// `y_k = a·y_(k−1) + (1 − a)·u_k` with `a = e^(−T/τ)`, which is the continuous filter's
/// response at `t_k` to an input held at `u_k` over `(t_(k−1), t_k]` (so a unit step gives
/// `y_k = 1 − e^(−(k+1)T/τ)` exactly). The first sample after construction or
/// [`reset`](Self::reset) initialises the state (no start-up transient from zero).
/// `τ = 0` passes the input through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    a: f64,
    state: Option<f64>,
}

impl LowPass {
    /// `time_constant` τ ≥ 0 s, `period` T > 0 s.
    pub fn new(time_constant: f64, period: f64) -> Result<Self, ConfigError> {
        let tau = non_negative("time_constant", time_constant)?;
        let period = positive("period", period)?;
        Ok(Self {
            a: pole(tau, period),
            state: None,
        })
    }

    /// A low-pass given by its −3 dB cutoff `f_c` (Hz): τ = 1/(2π f_c).
    pub fn from_cutoff(cutoff: f64, period: f64) -> Result<Self, ConfigError> {
        let fc = positive("cutoff", cutoff)?;
        Self::new(1.0 / (core::f64::consts::TAU * fc), period)
    }

    /// Filters one sample. A non-finite sample is returned as is and leaves the state
    /// untouched (the supervisor faults on it; the filter is not poisoned).
    #[inline]
    pub fn step(&mut self, input: f64) -> f64 {
        if !input.is_finite() {
            return input;
        }
        let y = match self.state {
            None => input,
            Some(prev) => self.a * prev + (1.0 - self.a) * input,
        };
        self.state = Some(y);
        y
    }

    /// Forgets the state; the next sample re-initialises it.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The discrete pole `a = e^(−T/τ)`.
    pub fn pole(&self) -> f64 {
        self.a
    }
}

/// Filtered derivative `s/(τs + 1)`, discretised exactly for inputs that are linear between
/// samples: the slope `(u_k − u_(k−1))/T` over the last period drives the exact discrete
/// low-pass, `y_k = a·y_(k−1) + (1 − a)·(u_k − u_(k−1))/T`, `a = e^(−T/τ)`. A ramp of slope
/// `r` from rest therefore gives `y_k = r·(1 − e^(−kT/τ))` exactly, and a step of height `h`
/// gives output whose sum times `T` is `h` (impulse area preserved, unlike sampling
/// `e^(−t/τ)/τ`). `τ = 0` is the plain backward difference. The first sample after
/// construction or [`reset`](Self::reset) only initialises (output 0, no start-up kick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredDerivative {
    time_constant: f64,
    period: f64,
    a: f64,
    previous_input: Option<f64>,
    output: f64,
}

impl FilteredDerivative {
    /// `time_constant` τ ≥ 0 s, `period` T > 0 s.
    pub fn new(time_constant: f64, period: f64) -> Result<Self, ConfigError> {
        let tau = non_negative("derivative_time_constant", time_constant)?;
        let period = positive("period", period)?;
        Ok(Self {
            time_constant: tau,
            period,
            a: pole(tau, period),
            previous_input: None,
            output: 0.0,
        })
    }

    /// Changes the period (recomputing the pole), keeping the state.
    pub fn set_period(&mut self, period: f64) -> Result<(), ConfigError> {
        let period = positive("period", period)?;
        self.period = period;
        self.a = pole(self.time_constant, period);
        Ok(())
    }

    /// The period the coefficients are computed for, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Differentiates one sample (units of input per second). A non-finite sample returns
    /// NaN and leaves the state untouched; a jump whose rate overflows returns NaN and
    /// restarts the filter from that sample.
    #[inline]
    pub fn step(&mut self, input: f64) -> f64 {
        if !input.is_finite() {
            return f64::NAN;
        }
        if let Some(prev) = self.previous_input {
            let slope = (input - prev) / self.period;
            let output = self.a * self.output + (1.0 - self.a) * slope;
            if !output.is_finite() {
                // A jump too large to represent: restart from this sample.
                self.previous_input = Some(input);
                self.output = 0.0;
                return f64::NAN;
            }
            self.output = output;
        }
        self.previous_input = Some(input);
        self.output
    }

    /// Forgets the state; the next sample re-initialises it.
    pub fn reset(&mut self) {
        self.previous_input = None;
        self.output = 0.0;
    }
}

/// One force estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceEstimate {
    /// Spring deflection after calibration and filtering, m.
    pub deflection: f64,
    /// Spring (load) force `F_l`, N.
    pub force: f64,
    /// Local stiffness dF/dx at that deflection, N/m (for [`crate::GainSchedule`]).
    pub stiffness: f64,
    /// False when a curve spring was extrapolated beyond its table.
    pub in_table: bool,
}

/// Raw deflection → calibrated deflection → optional low-pass → spring model → force.
/// The filter acts on the deflection (where the sensor noise is), before the nonlinear
/// spring map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceEstimator {
    calibration: Calibration,
    spring: Spring,
    filter: Option<LowPass>,
}

impl ForceEstimator {
    /// Composes the validated parts.
    pub fn new(calibration: Calibration, spring: Spring, filter: Option<LowPass>) -> Self {
        Self {
            calibration,
            spring,
            filter,
        }
    }

    /// Estimates the force from one raw reading. Non-finite input gives a non-finite
    /// estimate (the supervisor faults on it) without poisoning the filter.
    #[inline]
    pub fn step(&mut self, raw: f64) -> ForceEstimate {
        let mut x = self.calibration.deflection(raw);
        if let Some(f) = self.filter.as_mut() {
            x = f.step(x);
        }
        let s = self.spring.evaluate(x);
        ForceEstimate {
            deflection: x,
            force: s.force,
            stiffness: s.stiffness,
            in_table: s.in_table,
        }
    }

    /// Forgets the filter state.
    pub fn reset(&mut self) {
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
    }

    /// The spring model.
    pub fn spring(&self) -> &Spring {
        &self.spring
    }
}
