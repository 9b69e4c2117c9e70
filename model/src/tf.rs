//! Rational transfer functions in the Laplace variable s (or the thesis's scaled S = s/ω_o):
//! real polynomials, their products, sums and feedback connections, evaluation at s = jω, and
//! poles and zeros as companion-matrix eigenvalues.

use nalgebra::{DMatrix, Schur};
use std::fmt;

pub use nalgebra::Complex;

/// Why a transfer-function operation has no answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TfError {
    /// The denominator is the zero polynomial.
    ZeroDenominator,
    /// A coefficient is NaN or infinite.
    NotFinite,
    /// The eigenvalue iteration for the roots did not converge.
    RootsDidNotConverge,
}

impl fmt::Display for TfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ZeroDenominator => write!(f, "the transfer function's denominator is zero"),
            Self::NotFinite => write!(f, "a polynomial coefficient is not a finite number"),
            Self::RootsDidNotConverge => {
                write!(f, "the polynomial root iteration did not converge")
            }
        }
    }
}

impl std::error::Error for TfError {}

/// A polynomial with real coefficients, stored in ascending powers: `c[0] + c[1] s + c[2] s² …`.
/// Trailing zero coefficients are dropped, so the last stored coefficient is the leading one
/// (the zero polynomial is `[0]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    c: Vec<f64>,
}

impl Poly {
    /// The polynomial with ascending coefficients `c` (`c[0]` is the constant term).
    pub fn new(c: &[f64]) -> Self {
        let mut c = c.to_vec();
        while c.len() > 1 && c.last() == Some(&0.0) {
            c.pop();
        }
        if c.is_empty() {
            c.push(0.0);
        }
        Self { c }
    }

    /// The constant polynomial `k`.
    pub fn constant(k: f64) -> Self {
        Self::new(&[k])
    }

    /// The polynomial `s`.
    pub fn s() -> Self {
        Self::new(&[0.0, 1.0])
    }

    /// The ascending coefficients.
    pub fn coeffs(&self) -> &[f64] {
        &self.c
    }

    /// The degree (0 for constants, including the zero polynomial).
    pub fn degree(&self) -> usize {
        self.c.len() - 1
    }

    /// Whether this is the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.c.iter().all(|&x| x == 0.0)
    }

    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|x| x.is_finite())
    }

    /// Value at a complex point (Horner's rule).
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        self.c
            .iter()
            .rev()
            .fold(Complex::new(0.0, 0.0), |acc, &k| acc * s + k)
    }

    /// Value at a real point.
    pub fn eval_real(&self, x: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
    }

    /// The product of two polynomials.
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut c = vec![0.0; self.c.len() + other.c.len() - 1];
        for (i, &a) in self.c.iter().enumerate() {
            for (j, &b) in other.c.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        Poly::new(&c)
    }

    /// The sum of two polynomials.
    pub fn add(&self, other: &Poly) -> Poly {
        let n = self.c.len().max(other.c.len());
        let c: Vec<f64> = (0..n)
            .map(|i| self.c.get(i).copied().unwrap_or(0.0) + other.c.get(i).copied().unwrap_or(0.0))
            .collect();
        Poly::new(&c)
    }

    /// The polynomial times a constant.
    pub fn scale(&self, k: f64) -> Poly {
        let c: Vec<f64> = self.c.iter().map(|x| x * k).collect();
        Poly::new(&c)
    }

    /// How many times `s` divides the polynomial exactly (the roots at the origin).
    pub fn origin_multiplicity(&self) -> usize {
        if self.is_zero() {
            return 0;
        }
        self.c.iter().take_while(|&&x| x == 0.0).count()
    }

    /// The polynomial divided by `s^k` (`k` at most [`Self::origin_multiplicity`]).
    fn shift_down(&self, k: usize) -> Poly {
        Poly::new(&self.c[k.min(self.degree())..])
    }

    /// The complex roots, as eigenvalues of the companion matrix of the polynomial with s
    /// rescaled so that the roots are of order one (this balances the companion matrix).
    /// Roots at the origin are returned exactly.
    pub fn roots(&self) -> Result<Vec<Complex<f64>>, TfError> {
        if !self.is_finite() {
            return Err(TfError::NotFinite);
        }
        if self.is_zero() {
            return Ok(Vec::new());
        }
        let k0 = self.origin_multiplicity();
        let mut roots = vec![Complex::new(0.0, 0.0); k0];
        let p = self.shift_down(k0);
        let n = p.degree();
        if n == 0 {
            return Ok(roots);
        }
        // Scale s = σ w with σ = |c0/cn|^(1/n), the geometric mean of the root magnitudes.
        let lead = p.c[n];
        let sigma = (p.c[0] / lead).abs().powf(1.0 / n as f64);
        let sigma = if sigma.is_finite() && sigma > 0.0 {
            sigma
        } else {
            1.0
        };
        // Monic polynomial in w: w^n + a_{n-1} w^{n-1} + … + a_0, a_i = c_i σ^i / (c_n σ^n).
        let a: Vec<f64> = (0..n)
            .map(|i| p.c[i] * sigma.powi(i as i32 - n as i32) / lead)
            .collect();
        if n == 1 {
            roots.push(Complex::new(-a[0] * sigma, 0.0));
            return Ok(roots);
        }
        let mut m = DMatrix::<f64>::zeros(n, n);
        for i in 1..n {
            m[(i, i - 1)] = 1.0;
        }
        for i in 0..n {
            m[(i, n - 1)] = -a[i];
        }
        roots.extend(eigenvalues(m)?.iter().map(|w| w * sigma));
        Ok(roots)
    }
}

/// The eigenvalues of a real square matrix: balancing (Parlett–Reinsch: a diagonal similarity
/// by powers of two that equalises row and column norms, so the QR iteration sees entries of
/// comparable size) followed by the real Schur decomposition.
pub fn eigenvalues(mut m: DMatrix<f64>) -> Result<Vec<Complex<f64>>, TfError> {
    if m.iter().any(|x| !x.is_finite()) {
        return Err(TfError::NotFinite);
    }
    let n = m.nrows();
    if n == 0 || m.ncols() != n {
        return Ok(Vec::new());
    }
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let s = c + r;
            while c < r / 2.0 {
                c *= 2.0;
                r /= 2.0;
                f *= 2.0;
            }
            while c >= r * 2.0 {
                c /= 2.0;
                r *= 2.0;
                f /= 2.0;
            }
            if (c + r) < 0.95 * s {
                converged = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    let schur = Schur::try_new(m, f64::EPSILON, 100_000).ok_or(TfError::RootsDidNotConverge)?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

/// Anything with a frequency response: a value at each angular frequency ω (rad/s, or
/// dimensionless for the thesis's scaled forms).
pub trait FrequencyResponse {
    /// The complex response at angular frequency `w`.
    fn at(&self, w: f64) -> Complex<f64>;
}

/// A rational transfer function num(s)/den(s) with real coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Tf {
    num: Poly,
    den: Poly,
}

impl Tf {
    /// num/den, refusing a zero or non-finite denominator. Common factors of `s` are cancelled
    /// exactly (they arise when a free zero meets an integrator).
    pub fn new(num: Poly, den: Poly) -> Result<Self, TfError> {
        if !num.is_finite() || !den.is_finite() {
            return Err(TfError::NotFinite);
        }
        if den.is_zero() {
            return Err(TfError::ZeroDenominator);
        }
        let k = num.origin_multiplicity().min(den.origin_multiplicity());
        let k = if num.is_zero() {
            den.origin_multiplicity()
        } else {
            k
        };
        Ok(Self {
            num: num.shift_down(k),
            den: den.shift_down(k),
        })
    }

    /// From ascending coefficient slices.
    pub fn from_coeffs(num: &[f64], den: &[f64]) -> Result<Self, TfError> {
        Self::new(Poly::new(num), Poly::new(den))
    }

    /// The constant transfer function `k`.
    pub fn gain(k: f64) -> Self {
        Self {
            num: Poly::constant(k),
            den: Poly::constant(1.0),
        }
    }

    /// The numerator.
    pub fn num(&self) -> &Poly {
        &self.num
    }

    /// The denominator.
    pub fn den(&self) -> &Poly {
        &self.den
    }

    /// Value at complex `s`.
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        self.num.eval(s) / self.den.eval(s)
    }

    /// The series connection `self · other`.
    pub fn series(&self, other: &Tf) -> Result<Tf, TfError> {
        Tf::new(self.num.mul(&other.num), self.den.mul(&other.den))
    }

    /// The parallel connection `self + other`.
    pub fn parallel(&self, other: &Tf) -> Result<Tf, TfError> {
        Tf::new(
            self.num.mul(&other.den).add(&other.num.mul(&self.den)),
            self.den.mul(&other.den),
        )
    }

    /// The transfer function times a constant.
    pub fn scale(&self, k: f64) -> Result<Tf, TfError> {
        Tf::new(self.num.scale(k), self.den.clone())
    }

    /// The negative-feedback loop `self / (1 + self · feedback)`.
    pub fn feedback(&self, feedback: &Tf) -> Result<Tf, TfError> {
        Tf::new(
            self.num.mul(&feedback.den),
            self.den
                .mul(&feedback.den)
                .add(&self.num.mul(&feedback.num)),
        )
    }

    /// The poles (roots of the denominator).
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, TfError> {
        self.den.roots()
    }

    /// The zeros (roots of the numerator).
    pub fn zeros(&self) -> Result<Vec<Complex<f64>>, TfError> {
        self.num.roots()
    }

    /// The steady-state gain num(0)/den(0); infinite with a pole at the origin.
    pub fn dc_gain(&self) -> f64 {
        let n = self.num.eval_real(0.0);
        let d = self.den.eval_real(0.0);
        if d == 0.0 {
            f64::INFINITY.copysign(n)
        } else {
            n / d
        }
    }
}

impl FrequencyResponse for Tf {
    fn at(&self, w: f64) -> Complex<f64> {
        self.eval(Complex::new(0.0, w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_a_cubic_with_a_root_at_the_origin() {
        // s (s + 2)(s² + 2s + 5): roots 0, −2, −1 ± 2j.
        let p = Poly::new(&[0.0, 2.0])
            .mul(&Poly::new(&[0.0, 1.0]).add(&Poly::constant(2.0)))
            .mul(&Poly::new(&[5.0, 2.0, 1.0]));
        let p = p.scale(0.5).mul(&Poly::new(&[0.0, 1.0])); // one more root at 0
        let mut r = p.roots().unwrap();
        r.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        assert_eq!(r.len(), 5);
        assert!((r[0] - Complex::new(-2.0, 0.0)).norm() < 1e-12);
        assert!((r[1] - Complex::new(-1.0, -2.0)).norm() < 1e-12);
        assert!((r[2] - Complex::new(-1.0, 2.0)).norm() < 1e-12);
        assert_eq!(r[3], Complex::new(0.0, 0.0));
    }

    #[test]
    fn feedback_of_an_integrator_is_a_first_order_lag() {
        let g = Tf::from_coeffs(&[3.0], &[0.0, 1.0]).unwrap();
        let t = g.feedback(&Tf::gain(1.0)).unwrap();
        assert_eq!(t.dc_gain(), 1.0);
        assert!((t.at(3.0).norm() - 0.5_f64.sqrt()).abs() < 1e-15);
        assert_eq!(g.dc_gain(), f64::INFINITY);
    }

    #[test]
    fn common_integrators_cancel_and_bad_input_is_refused() {
        let t = Tf::from_coeffs(&[0.0, 0.0, 1.0], &[0.0, 1.0, 1.0]).unwrap();
        assert_eq!(t.den().coeffs(), &[1.0, 1.0]);
        assert_eq!(t.num().coeffs(), &[0.0, 1.0]);
        assert_eq!(
            Tf::from_coeffs(&[1.0], &[0.0]),
            Err(TfError::ZeroDenominator)
        );
        assert_eq!(
            Tf::from_coeffs(&[f64::NAN], &[1.0]),
            Err(TfError::NotFinite)
        );
    }
}
