//! The matrix exponential and the exact discretisation of linear systems.
//!
//! [`expm`] is the scaling-and-squaring method with the degree-13 Padé approximant of
//! N. J. Higham, "The scaling and squaring method for the matrix exponential revisited",
//! SIAM J. Matrix Anal. Appl. 26(4), 2005: scale A by 2^−s so that ‖A/2^s‖₁ ≤ θ₁₃, take the
//! [13/13] Padé approximant, square s times. [`zoh`] and [`ramp_hold`] build on it: the exact
//! discrete-time model of ẋ = Ax + Bu over one period when u is held constant (zero-order
//! hold) or follows a ramp u(τ) = u₀ + u̇ τ (the prescribed-motion load), by the exponential of
//! a block matrix (C. Van Loan, "Computing integrals involving the matrix exponential", IEEE
//! TAC 23(3), 1978).

use nalgebra::DMatrix;
use std::fmt;

/// Why a matrix exponential could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExpmError {
    /// The matrix is not square.
    NotSquare,
    /// A matrix entry or the time step is NaN or infinite.
    NotFinite,
    /// The Padé denominator was singular (cannot happen for finite input within θ₁₃, kept so
    /// that a numerical surprise is an error and not a panic).
    Singular,
    /// The input matrices' shapes do not fit together.
    ShapeMismatch,
}

impl fmt::Display for ExpmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotSquare => write!(f, "matrix exponential of a non-square matrix"),
            Self::NotFinite => write!(f, "matrix exponential of a matrix with NaN or infinity"),
            Self::Singular => write!(f, "matrix exponential: singular Padé denominator"),
            Self::ShapeMismatch => write!(f, "state-space matrices of mismatched shapes"),
        }
    }
}

impl std::error::Error for ExpmError {}

/// Coefficients b₀…b₁₃ of the [13/13] Padé approximant of eˣ (Higham 2005, table 2.3 note).
const PADE13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

/// θ₁₃: the largest ‖A‖₁ for which the degree-13 approximant is accurate to unit roundoff
/// (Higham 2005, table 2.3).
const THETA13: f64 = 5.371_920_351_148_152;

/// The 1-norm (largest absolute column sum).
fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// e^A for a square matrix A.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, ExpmError> {
    if !a.is_square() {
        return Err(ExpmError::NotSquare);
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ExpmError::NotFinite);
    }
    let n = a.nrows();
    let norm = norm1(a);
    // s = max(0, ⌈log₂(‖A‖₁/θ₁₃)⌉); computed by halving so that no float-to-int cast can
    // overflow (‖A‖₁ is finite, so the loop ends after at most ~1100 halvings).
    let mut squarings = 0u32;
    let mut scaled_norm = norm;
    while scaled_norm > THETA13 {
        scaled_norm /= 2.0;
        squarings += 1;
    }
    let a = a * 0.5f64.powi(squarings as i32);
    let b = &PADE13;
    let ident = DMatrix::<f64>::identity(n, n);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &ident * b[1];
    let u = &a * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &ident * b[0];
    let numerator = &v + &u;
    let denominator = v - u;
    let mut r = denominator
        .lu()
        .solve(&numerator)
        .ok_or(ExpmError::Singular)?;
    for _ in 0..squarings {
        r = &r * &r;
    }
    if r.iter().any(|v| !v.is_finite()) {
        return Err(ExpmError::NotFinite);
    }
    Ok(r)
}

/// The exact zero-order-hold discretisation of ẋ = Ax + Bu over a period `h`:
/// `x[k+1] = Φ x[k] + Γ u[k]` with Φ = e^{Ah}, Γ = ∫₀ʰ e^{Aσ} dσ B. Returns (Φ, Γ).
pub fn zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    h: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ExpmError> {
    let (phi, gamma0, _) = ramp_hold(a, b, h)?;
    Ok((phi, gamma0))
}

/// The exact discretisation of ẋ = Ax + Bu over a period `h` when the input is a ramp
/// u(τ) = u₀ + u̇ τ: x(h) = Φ x(0) + Γ₀ u₀ + Γ₁ u̇, with Φ = e^{Ah}, Γ₀ = ∫₀ʰ e^{Aσ}dσ B and
/// Γ₁ = ∫₀ʰ e^{Aσ}(h − σ) dσ B. Returns (Φ, Γ₀, Γ₁). With u̇ = 0 it is [`zoh`].
#[allow(clippy::type_complexity)] // three matrices of one discretisation, named in the doc
pub fn ramp_hold(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    h: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>), ExpmError> {
    if !a.is_square() {
        return Err(ExpmError::NotSquare);
    }
    let (n, m) = (a.nrows(), b.ncols());
    if b.nrows() != n {
        return Err(ExpmError::ShapeMismatch);
    }
    if !h.is_finite() {
        return Err(ExpmError::NotFinite);
    }
    // M = [[A, B, 0], [0, 0, I], [0, 0, 0]]·h; e^M = [[Φ, Γ₀, Γ₁], [0, I, hI], [0, 0, I]].
    let size = n + 2 * m;
    let mut big = DMatrix::<f64>::zeros(size, size);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    big.view_mut((0, n), (n, m)).copy_from(&(b * h));
    for j in 0..m {
        big[(n + j, n + m + j)] = h;
    }
    let e = expm(&big)?;
    let phi = e.view((0, 0), (n, n)).into_owned();
    let gamma0 = e.view((0, n), (n, m)).into_owned();
    // The (1,3) block of e^M is ∫₀ʰ e^{Aσ} B (h − σ) dσ (Van Loan 1978, theorem 1), because
    // the (2,3) block's h scales the input derivative by time.
    let gamma1 = e.view((0, n + m), (n, m)).into_owned();
    Ok((phi, gamma0, gamma1))
}
