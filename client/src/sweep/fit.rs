//! The estimate: least-squares fits of `a·sin φ + b·cos φ + c` at a known phase φ, and the
//! response F_l/F_d they give. Pure functions of the samples (no [`Client`](crate::Client)):
//! the HIL suite and offline analyses of recordings call them directly.

use std::f64::consts::TAU;

use serde::Serialize;

/// One cycle's telemetry of the swept actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// The cycle, counted from the start of the excitation (cycle 0 is its first sample).
    /// Taken from the telemetry's own cycle index (`TelemetryFrame::sequence`), so a frame the
    /// client missed is a missing index, never a shifted time.
    pub cycle: u64,
    /// The desired force the daemon applied in that cycle (telemetry `desired_force`), N.
    pub desired: f64,
    /// The force it measured in that cycle (telemetry `measured_force`), N.
    pub measured: f64,
}

/// Why a fit has no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitError {
    /// Fewer samples than the 4 a three-parameter fit with a residual needs.
    TooFewSamples {
        /// How many there were.
        samples: usize,
    },
    /// The samples do not separate sine, cosine and offset (they cover too little of a
    /// period, or all sit at the same phase).
    Singular,
    /// The desired force has no component at this frequency (amplitude zero, or not finite):
    /// no ratio can be formed.
    NoExcitation,
    /// A sample is NaN or infinite.
    NotFinite,
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewSamples { samples } => {
                write!(f, "{samples} samples: a sine fit needs at least 4")
            }
            Self::Singular => write!(
                f,
                "the samples do not separate sine, cosine and offset (too short a window)"
            ),
            Self::NoExcitation => write!(f, "the desired force has no component at this frequency"),
            Self::NotFinite => write!(f, "a sample is not finite"),
        }
    }
}

impl std::error::Error for FitError {}

/// The least-squares fit `y ≈ a·sin φ + b·cos φ + c` of one signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SineFit {
    /// a, the sine coefficient.
    pub sin: f64,
    /// b, the cosine coefficient.
    pub cos: f64,
    /// c, the offset.
    pub offset: f64,
    /// √(a² + b²), the amplitude.
    pub amplitude: f64,
    /// atan2(b, a), rad: y ≈ amplitude·sin(φ + phase) + offset.
    pub phase_rad: f64,
    /// RMS of the residual `y − fit`, in the signal's unit.
    pub residual_rms: f64,
    /// The fraction of the signal's variance (about its mean) the fit explains, 0–1 (1 when
    /// the signal is constant and fitted exactly).
    pub r2: f64,
    /// Number of samples fitted.
    pub samples: usize,
}

impl SineFit {
    /// The complex amplitude `a + j·b` (y = Im{(a + j·b)·e^{jφ}} + c).
    pub fn phasor(&self) -> (f64, f64) {
        (self.sin, self.cos)
    }
}

/// Fits `y ≈ a·sin φ + b·cos φ + c` to `(φ, y)` pairs by least squares (normal equations,
/// solved by Gaussian elimination with partial pivoting on the 3×3 system).
///
/// The phases may be irregular and have gaps: the fit uses exactly the samples given. It is
/// exact (zero residual) for a pure sinusoid plus offset at that phase.
pub fn fit_sinusoid(
    samples: impl IntoIterator<Item = (f64, f64)> + Clone,
) -> Result<SineFit, FitError> {
    // Normal equations M·[a b c]ᵀ = v over the columns s = sin φ, k = cos φ, 1.
    let mut m = [[0.0_f64; 3]; 3];
    let mut v = [0.0_f64; 3];
    let mut n = 0usize;
    let mut sum_y = 0.0;
    for (phi, y) in samples.clone() {
        if !(phi.is_finite() && y.is_finite()) {
            return Err(FitError::NotFinite);
        }
        let row = [phi.sin(), phi.cos(), 1.0];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            v[i] += row[i] * y;
        }
        n += 1;
        sum_y += y;
    }
    if n < 4 {
        return Err(FitError::TooFewSamples { samples: n });
    }
    let [a, b, c] = solve3(m, v).ok_or(FitError::Singular)?;
    let mean = sum_y / n as f64;
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for (phi, y) in samples {
        let r = y - (a * phi.sin() + b * phi.cos() + c);
        ss_res += r * r;
        ss_tot += (y - mean) * (y - mean);
    }
    let r2 = if ss_tot > 0.0 {
        (1.0 - ss_res / ss_tot).clamp(0.0, 1.0)
    } else {
        1.0
    };
    Ok(SineFit {
        sin: a,
        cos: b,
        offset: c,
        amplitude: a.hypot(b),
        phase_rad: b.atan2(a),
        residual_rms: (ss_res / n as f64).sqrt(),
        r2,
        samples: n,
    })
}

/// Solves a 3×3 system; `None` when (numerically) singular.
fn solve3(mut m: [[f64; 3]; 3], mut v: [f64; 3]) -> Option<[f64; 3]> {
    let scale = m
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0_f64, |acc, x| acc.max(x.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    for col in 0..3 {
        let pivot = (col..3).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        // A pivot this small relative to the matrix means the columns are (nearly) dependent.
        if m[pivot][col].abs() <= scale * 1e-10 {
            return None;
        }
        m.swap(col, pivot);
        v.swap(col, pivot);
        let pivot_row = m[col];
        let pivot_v = v[col];
        for row in col + 1..3 {
            let f = m[row][col] / pivot_row[col];
            for (x, p) in m[row].iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
            v[row] -= f * pivot_v;
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let mut s = v[row];
        for k in row + 1..3 {
            s -= m[row][k] * x[k];
        }
        x[row] = s / m[row][row];
    }
    x.iter().all(|x| x.is_finite()).then_some(x)
}

/// The measured response at one frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResponsePoint {
    /// The frequency, Hz.
    pub freq_hz: f64,
    /// Re of F_l/F_d.
    pub re: f64,
    /// Im of F_l/F_d.
    pub im: f64,
    /// |F_l/F_d| in dB.
    pub magnitude_db: f64,
    /// ∠F_l/F_d in degrees, in (−180°, 180°] (unwrap along a sweep with
    /// [`unwrap_phases`]).
    pub phase_deg: f64,
    /// A single-frequency coherence: the product of the two fits' [`SineFit::r2`], the
    /// fraction of each signal's variance the sinusoid at this frequency explains. Near 1 for
    /// a linear response with little noise; low when the output carries other frequencies
    /// (noise, quantisation, non-linearity, transients).
    pub coherence: f64,
    /// An estimate of the relative standard error of the ratio (≈ the standard error of the
    /// magnitude as a fraction, and of the phase in rad), from the residuals as if they were
    /// white: √(2/N)·√((σ_l/A_l)² + (σ_d/A_d)²).
    pub relative_std_error: f64,
    /// The fit of the applied desired force.
    pub desired: SineFit,
    /// The fit of the measured force.
    pub measured: SineFit,
}

impl ResponsePoint {
    /// |F_l/F_d| as a ratio.
    pub fn magnitude(&self) -> f64 {
        self.re.hypot(self.im)
    }

    /// The response from the two fits of the same samples at the same phase.
    pub fn from_fits(
        freq_hz: f64,
        desired: SineFit,
        measured: SineFit,
    ) -> Result<ResponsePoint, FitError> {
        let (dr, di) = desired.phasor();
        let (lr, li) = measured.phasor();
        let d2 = dr * dr + di * di;
        // An amplitude at the rounding level of the signal is no excitation.
        let floor = 1e-9 * (desired.offset.abs() + desired.residual_rms + desired.amplitude);
        if !(d2.is_finite() && desired.amplitude > floor && d2 > 0.0) {
            return Err(FitError::NoExcitation);
        }
        // (lr + j·li) / (dr + j·di).
        let re = (lr * dr + li * di) / d2;
        let im = (li * dr - lr * di) / d2;
        let n = desired.samples.min(measured.samples).max(1) as f64;
        let rel = |f: &SineFit| {
            if f.amplitude > 0.0 {
                f.residual_rms / f.amplitude
            } else {
                f64::INFINITY
            }
        };
        Ok(ResponsePoint {
            freq_hz,
            re,
            im,
            magnitude_db: 20.0 * re.hypot(im).log10(),
            phase_deg: im.atan2(re).to_degrees(),
            coherence: desired.r2 * measured.r2,
            relative_std_error: (2.0 / n).sqrt() * rel(&desired).hypot(rel(&measured)),
            desired,
            measured,
        })
    }
}

/// The response F_l/F_d at `freq_hz` from samples of a sine at that frequency, the loop
/// running at `period_s`: both the applied desired force and the measured force are fitted
/// with φ = 2π·f·cycle·T over exactly the samples given, and the ratio of their complex
/// amplitudes is the response.
///
/// Why this is right when the client missed frames or the daemon repeated a setpoint: the
/// fit never assumes a sample per cycle (each sample carries its own cycle index), and it
/// never uses what the client *meant* to send, only the F_d the daemon *applied* in the
/// very cycles whose F_l it measured. A missed telemetry frame removes one (F_d, F_l) pair
/// from both fits; for a steady sinusoidal response the remaining pairs still lie exactly
/// on the two sinusoids, so both fits (and their ratio) are unchanged, only a little less
/// averaged. A late setpoint makes the daemon hold the previous one for a cycle: the applied
/// F_d then deviates from a pure sine at that cycle. That deviation is seen in the F_d fit
/// (its residual and its coherence) exactly as the plant sees it in F_l; its projection on
/// the sine at f is small and enters numerator and denominator consistently, so the ratio
/// stays the loop's response to the applied input. The fits' residuals and
/// [`ResponsePoint::coherence`] report how far either signal is from a sinusoid.
///
/// Samples should come after the excitation's transient has settled (see
/// [`Excitation`](super::Excitation)'s settle periods).
pub fn response_at(
    samples: &[Sample],
    freq_hz: f64,
    period_s: f64,
) -> Result<ResponsePoint, FitError> {
    let w = TAU * freq_hz * period_s;
    response_with_phase(samples, freq_hz, |cycle| w * cycle as f64)
}

/// As [`response_at`], with the excitation's phase at each cycle given by `phase` (rad), for
/// excitations whose frequency varies (a chirp): `freq_hz` is only reported.
pub fn response_with_phase(
    samples: &[Sample],
    freq_hz: f64,
    phase: impl Fn(u64) -> f64,
) -> Result<ResponsePoint, FitError> {
    let desired = fit_sinusoid(samples.iter().map(|s| (phase(s.cycle), s.desired)))?;
    let measured = fit_sinusoid(samples.iter().map(|s| (phase(s.cycle), s.measured)))?;
    ResponsePoint::from_fits(freq_hz, desired, measured)
}

/// Unwraps phases (deg) along a sweep in place: adds multiples of 360° so consecutive phases
/// differ by at most 180°.
pub fn unwrap_phases(points: &mut [ResponsePoint]) {
    let mut phases: Vec<f64> = points.iter().map(|p| p.phase_deg).collect();
    sea_plot::unwrap_phase_deg(&mut phases);
    for (p, ph) in points.iter_mut().zip(phases) {
        p.phase_deg = ph;
    }
}
