//! Stability verdicts: Routh's criterion on a characteristic polynomial (the thesis's tool,
//! eq. 4.18) and, in general, the real parts of the poles.

use crate::tf::{Complex, Poly, TfError};

/// The verdict on a characteristic polynomial or a set of poles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Every root has a negative real part (continuous) or lies inside the unit circle
    /// (discrete).
    Stable,
    /// Roots on the boundary (imaginary axis or unit circle), none outside.
    Marginal,
    /// At least one root in the right half-plane (or outside the unit circle); the count.
    Unstable(usize),
}

impl Verdict {
    /// Whether the verdict is [`Verdict::Stable`].
    pub fn is_stable(self) -> bool {
        self == Self::Stable
    }
}

/// The first column of Routh's array for `p` (ascending coefficients, as [`Poly`]) and the
/// verdict it gives: the number of sign changes in the first column is the number of
/// right-half-plane roots. A zero in the first column (a root on the imaginary axis or a
/// symmetric pair) gives [`Verdict::Marginal`] unless sign changes already show instability;
/// a non-positive leading/constant coefficient is handled by the sign-change count.
pub fn routh(p: &Poly) -> (Vec<f64>, Verdict) {
    let n = p.degree();
    // Descending coefficients a_n … a_0.
    let a: Vec<f64> = p.coeffs().iter().rev().copied().collect();
    let width = n / 2 + 1;
    let row = |start: usize| -> Vec<f64> {
        (0..width)
            .map(|j| a.get(start + 2 * j).copied().unwrap_or(0.0))
            .collect()
    };
    let mut rows = vec![row(0), row(1)];
    let scale = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let tiny = 1e-12 * scale.max(f64::MIN_POSITIVE);
    let mut marginal = false;
    for _ in 2..=n {
        let (r0, r1) = (&rows[rows.len() - 2], &rows[rows.len() - 1]);
        let mut pivot = r1[0];
        if pivot.abs() <= tiny {
            marginal = true;
            pivot = tiny;
        }
        let next: Vec<f64> = (0..width)
            .map(|j| {
                let a2 = r0.get(j + 1).copied().unwrap_or(0.0);
                let b2 = r1.get(j + 1).copied().unwrap_or(0.0);
                (pivot * a2 - r0[0] * b2) / pivot
            })
            .collect();
        rows.push(next);
    }
    rows.truncate(n + 1);
    let first: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    if first.iter().any(|x| x.abs() <= tiny) {
        marginal = true;
    }
    let signs: Vec<bool> = first
        .iter()
        .filter(|x| x.abs() > tiny)
        .map(|&x| x > 0.0)
        .collect();
    let changes = signs.windows(2).filter(|w| w[0] != w[1]).count();
    let verdict = if changes > 0 {
        Verdict::Unstable(changes)
    } else if marginal {
        Verdict::Marginal
    } else {
        Verdict::Stable
    };
    (first, verdict)
}

/// The verdict from continuous-time poles: the right-half-plane count, with `tol` the real
/// part (rad/s) within which a pole counts as on the imaginary axis.
pub fn continuous_verdict(poles: &[Complex<f64>], tol: f64) -> Verdict {
    let unstable = poles.iter().filter(|p| p.re > tol).count();
    if unstable > 0 {
        Verdict::Unstable(unstable)
    } else if poles.iter().any(|p| p.re.abs() <= tol) {
        Verdict::Marginal
    } else {
        Verdict::Stable
    }
}

/// The verdict from discrete-time poles: |z| > 1 + tol unstable, within `tol` marginal.
pub fn discrete_verdict(poles: &[Complex<f64>], tol: f64) -> Verdict {
    let unstable = poles.iter().filter(|p| p.norm() > 1.0 + tol).count();
    if unstable > 0 {
        Verdict::Unstable(unstable)
    } else if poles.iter().any(|p| (p.norm() - 1.0).abs() <= tol) {
        Verdict::Marginal
    } else {
        Verdict::Stable
    }
}

/// The poles of a characteristic polynomial and their verdict.
pub fn poles_verdict(characteristic: &Poly) -> Result<(Vec<Complex<f64>>, Verdict), TfError> {
    let poles = characteristic.roots()?;
    let scale = poles
        .iter()
        .fold(0.0_f64, |m, p| m.max(p.norm()))
        .max(1e-300);
    let v = continuous_verdict(&poles, 1e-9 * scale);
    Ok((poles, v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routh_counts_right_half_plane_roots() {
        // (s − 1)(s + 2)(s + 3) = s³ + 4s² + s − 6: one RHP root.
        let p = Poly::new(&[-6.0, 1.0, 4.0, 1.0]);
        assert_eq!(routh(&p).1, Verdict::Unstable(1));
        // (s + 1)(s + 2)(s + 3) = s³ + 6s² + 11s + 6: stable.
        assert_eq!(routh(&Poly::new(&[6.0, 11.0, 6.0, 1.0])).1, Verdict::Stable);
        // (s + 1)(s² + 4): roots on the imaginary axis.
        assert_eq!(
            routh(&Poly::new(&[4.0, 4.0, 1.0, 1.0])).1,
            Verdict::Marginal
        );
    }
}
