//! Frequency responses on a grid and the numbers read off them: −3 dB bandwidth, resonance
//! peak, gain and phase margins. Crossings are located on the grid and then refined by
//! bisection on the response itself, so the results do not depend on the grid spacing beyond
//! the first bracketing.

use super::AnalysisError;
use crate::tf::{Complex, FrequencyResponse};

/// A logarithmically spaced set of angular frequencies (rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyGrid {
    w: Vec<f64>,
}

impl FrequencyGrid {
    /// `n ≥ 2` points from `w_min` to `w_max` (rad/s, `0 < w_min < w_max`), equally spaced in
    /// log ω.
    pub fn log(w_min: f64, w_max: f64, n: usize) -> Result<Self, AnalysisError> {
        if !(w_min.is_finite() && w_max.is_finite() && w_min > 0.0 && w_max > w_min) {
            return Err(AnalysisError::BadGrid);
        }
        if n < 2 {
            return Err(AnalysisError::BadGrid);
        }
        let (a, b) = (w_min.ln(), w_max.ln());
        let w = (0..n)
            .map(|i| (a + (b - a) * i as f64 / (n - 1) as f64).exp())
            .collect();
        Ok(Self { w })
    }

    /// The same grid in hertz: `n` points from `f_min` to `f_max` Hz.
    pub fn log_hz(f_min: f64, f_max: f64, n: usize) -> Result<Self, AnalysisError> {
        Self::log(
            f_min * std::f64::consts::TAU,
            f_max * std::f64::consts::TAU,
            n,
        )
    }

    /// The grid without the frequencies at or above `w_limit` (e.g. the Nyquist frequency).
    pub fn below(&self, w_limit: f64) -> Self {
        Self {
            w: self.w.iter().copied().filter(|&w| w < w_limit).collect(),
        }
    }

    /// The angular frequencies, rad/s.
    pub fn omegas(&self) -> &[f64] {
        &self.w
    }
}

/// A Bode diagram: magnitude in dB and phase in degrees, unwrapped along the grid (the phase
/// at the first point is the principal value in (−180°, 180°]).
#[derive(Debug, Clone, PartialEq)]
pub struct Bode {
    /// Angular frequencies, rad/s.
    pub omega: Vec<f64>,
    /// 20 log10 |H(jω)|.
    pub magnitude_db: Vec<f64>,
    /// ∠H(jω) in degrees, unwrapped.
    pub phase_deg: Vec<f64>,
}

/// Evaluates a response on a grid.
pub fn bode(h: &impl FrequencyResponse, grid: &FrequencyGrid) -> Bode {
    let values: Vec<Complex<f64>> = grid.omegas().iter().map(|&w| h.at(w)).collect();
    Bode {
        omega: grid.omegas().to_vec(),
        magnitude_db: values.iter().map(|v| 20.0 * v.norm().log10()).collect(),
        phase_deg: unwrap_deg(values.iter().map(|v| v.arg().to_degrees())),
    }
}

/// Unwraps a sequence of principal-value phases so that consecutive values differ by < 180°.
fn unwrap_deg(phases: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for p in phases {
        let q = match out.last() {
            Some(&prev) => p + 360.0 * ((prev - p) / 360.0).round(),
            None => p,
        };
        out.push(q);
    }
    out
}

/// Bisection for a sign change of `f` between `a` (where `f(a)` has sign `fa`) and `b`.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = (a * b).sqrt();
        if m <= a || m >= b {
            break;
        }
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
        if (b - a) <= 1e-13 * b {
            break;
        }
    }
    (a * b).sqrt()
}

/// The −3 dB bandwidth: the lowest frequency at which |H(jω)| falls below 1/√2 of its
/// steady-state value |H(0)|. `None` when |H(0)| is zero or infinite (a free zero or an
/// integrator) or the response never falls that far on the grid.
pub fn bandwidth_3db(h: &impl FrequencyResponse, grid: &FrequencyGrid) -> Option<f64> {
    let dc = h.at(0.0).norm();
    if !(dc.is_finite() && dc > 0.0) {
        return None;
    }
    let level = dc / std::f64::consts::SQRT_2;
    let f = |w: f64| h.at(w).norm() - level;
    let w = grid.omegas();
    let first = *w.first()?;
    if f(first) < 0.0 {
        return Some(first);
    }
    w.windows(2)
        .find(|p| f(p[1]) < 0.0)
        .map(|p| bisect(f, p[0], p[1]))
}

/// A resonance peak of a response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Where the magnitude is largest, rad/s.
    pub omega: f64,
    /// The largest magnitude, dB (absolute).
    pub magnitude_db: f64,
    /// The largest magnitude relative to the steady-state gain |H(0)|, dB (the resonance
    /// peak M_r); NaN when |H(0)| is zero or infinite.
    pub above_dc_db: f64,
}

/// The largest magnitude on the grid, refined by golden-section search between the
/// neighbouring grid points. `None` when the largest value is at either end of the grid (no
/// interior resonance).
pub fn resonance_peak(h: &impl FrequencyResponse, grid: &FrequencyGrid) -> Option<Peak> {
    let w = grid.omegas();
    let mags: Vec<f64> = w.iter().map(|&x| h.at(x).norm()).collect();
    let (i, _) = mags
        .iter()
        .enumerate()
        .filter(|(_, m)| m.is_finite())
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    if i == 0 || i + 1 == w.len() {
        return None;
    }
    // Golden-section search for the maximum of |H| over log ω in [w[i-1], w[i+1]].
    let g = |x: f64| h.at(x.exp()).norm();
    let (mut a, mut b) = (w[i - 1].ln(), w[i + 1].ln());
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    for _ in 0..100 {
        if g(c) > g(d) {
            b = d;
        } else {
            a = c;
        }
        c = b - r * (b - a);
        d = a + r * (b - a);
    }
    let omega = ((a + b) / 2.0).exp();
    let m = h.at(omega).norm().max(mags[i]);
    let dc = h.at(0.0).norm();
    let above = if dc.is_finite() && dc > 0.0 {
        20.0 * (m / dc).log10()
    } else {
        f64::NAN
    };
    Some(Peak {
        omega,
        magnitude_db: 20.0 * m.log10(),
        above_dc_db: above,
    })
}

/// Stability margins of a loop transfer function L(jω) (negative feedback, 1 + L = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// The smallest phase margin over all gain crossovers |L| = 1, degrees; `None` if |L| does
    /// not cross 1 on the grid.
    pub phase_margin_deg: Option<f64>,
    /// The gain crossover of that margin, rad/s.
    pub gain_crossover: Option<f64>,
    /// The smallest gain margin over all phase crossovers ∠L = −180° (mod 360°), dB; `None` if
    /// the phase does not cross −180° on the grid (an infinite gain margin).
    pub gain_margin_db: Option<f64>,
    /// The phase crossover of that margin, rad/s.
    pub phase_crossover: Option<f64>,
}

/// Gain and phase margins of the loop transfer function `l` on `grid`.
pub fn margins(l: &impl FrequencyResponse, grid: &FrequencyGrid) -> Margins {
    let b = bode(l, grid);
    let w = &b.omega;
    let mut out = Margins {
        phase_margin_deg: None,
        gain_crossover: None,
        gain_margin_db: None,
        phase_crossover: None,
    };
    // Unwrapped phase as a continuous function of ω near a grid interval, anchored at the
    // interval's left end.
    let phase_near = |x: f64, anchor: f64| {
        let p = l.at(x).arg().to_degrees();
        p + 360.0 * ((anchor - p) / 360.0).round()
    };
    for i in 0..w.len().saturating_sub(1) {
        let (m0, m1) = (b.magnitude_db[i], b.magnitude_db[i + 1]);
        if m0.is_finite() && m1.is_finite() && (m0 > 0.0) != (m1 > 0.0) {
            let wc = bisect(|x| 20.0 * l.at(x).norm().log10(), w[i], w[i + 1]);
            let pm = 180.0 + phase_near(wc, b.phase_deg[i]);
            let pm = pm - 360.0 * ((pm - 0.0) / 360.0).round();
            if out.phase_margin_deg.is_none_or(|old| pm < old) {
                out.phase_margin_deg = Some(pm);
                out.gain_crossover = Some(wc);
            }
        }
        let (p0, p1) = (b.phase_deg[i], b.phase_deg[i + 1]);
        // Phase crossings of −180° + k·360°.
        let k0 = ((p0 + 180.0) / 360.0).floor();
        let k1 = ((p1 + 180.0) / 360.0).floor();
        if k0 != k1 && (p1 - p0).abs() < 180.0 {
            let level = -180.0 + 360.0 * k0.max(k1);
            let anchor = b.phase_deg[i];
            let wp = bisect(|x| phase_near(x, anchor) - level, w[i], w[i + 1]);
            let gm = -20.0 * l.at(wp).norm().log10();
            if gm.is_finite() && out.gain_margin_db.is_none_or(|old| gm < old) {
                out.gain_margin_db = Some(gm);
                out.phase_crossover = Some(wp);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::Tf;

    #[test]
    fn first_order_lag_bandwidth_is_its_pole() {
        let t = Tf::from_coeffs(&[5.0], &[5.0, 1.0]).unwrap();
        let g = FrequencyGrid::log(0.01, 1000.0, 50).unwrap();
        let bw = bandwidth_3db(&t, &g).unwrap();
        assert!((bw - 5.0).abs() < 1e-9, "{bw}");
        assert!(resonance_peak(&t, &g).is_none());
    }

    #[test]
    fn second_order_peak_matches_the_textbook() {
        // ω_n = 10, ζ = 0.2: peak at ω_n √(1 − 2ζ²), M_r = 1 / (2ζ √(1 − ζ²)).
        let (wn, z) = (10.0_f64, 0.2_f64);
        let t = Tf::from_coeffs(&[wn * wn], &[wn * wn, 2.0 * z * wn, 1.0]).unwrap();
        let g = FrequencyGrid::log(0.1, 1000.0, 40).unwrap();
        let p = resonance_peak(&t, &g).unwrap();
        assert!((p.omega - wn * (1.0 - 2.0 * z * z).sqrt()).abs() < 1e-5);
        let mr = 1.0 / (2.0 * z * (1.0 - z * z).sqrt());
        assert!((p.above_dc_db - 20.0 * mr.log10()).abs() < 1e-9);
    }

    #[test]
    fn margins_of_a_triple_lag() {
        // L = 8 / (s + 1)³: phase −180° at ω = √3, |L| = 8/8 = 1 there → GM 0 dB;
        // with gain 4: GM = 20 log10 2.
        let l = Tf::from_coeffs(&[4.0], &[1.0, 3.0, 3.0, 1.0]).unwrap();
        let g = FrequencyGrid::log(0.01, 100.0, 60).unwrap();
        let m = margins(&l, &g);
        assert!((m.phase_crossover.unwrap() - 3f64.sqrt()).abs() < 1e-9);
        assert!((m.gain_margin_db.unwrap() - 20.0 * 2f64.log10()).abs() < 1e-9);
        // Gain crossover: (1 + ω²)^(3/2) = 4.
        let wc = (4f64.powf(2.0 / 3.0) - 1.0).sqrt();
        assert!((m.gain_crossover.unwrap() - wc).abs() < 1e-9);
        let pm = 180.0 - 3.0 * wc.atan().to_degrees();
        assert!((m.phase_margin_deg.unwrap() - pm).abs() < 1e-7);
    }
}
