//! The two transcendental functions the crate needs, because `core` has no float math
//! without `std`. Both are plain range reduction plus a truncated Taylor series whose
//! remainder is below 1e-16 relative on the reduced range; no tables, no loops but the
//! fixed-length polynomial evaluation.

/// ln 2 split in a high part exact in 32 bits and a low correction (Cody–Waite reduction).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
const LOG2_E: f64 = core::f64::consts::LOG2_E;

/// `e^x` for `x ≤ 0` (the only range the crate uses: `exp(−T/τ)`), also correct for
/// moderate positive `x` (up to 709). Returns 0 below −708 (subnormal results are flushed)
/// and NaN for NaN.
pub(crate) fn exp(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < -708.0 {
        return 0.0;
    }
    if x > 709.0 {
        return f64::INFINITY;
    }
    // x = k·ln2 + r with |r| ≤ ln2/2.
    let kf = x * LOG2_E;
    let k = if kf >= 0.0 {
        (kf + 0.5) as i64
    } else {
        (kf - 0.5) as i64
    };
    let kd = k as f64;
    let r = (x - kd * LN2_HI) - kd * LN2_LO;
    // Taylor series of e^r to r^14/14! (remainder < 3e-18 for |r| ≤ 0.3466), Horner form.
    let mut p = 1.0 / 87_178_291_200.0; // 1/14!
    let inv = [
        1.0 / 6_227_020_800.0, // 1/13!
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
        1.0,
    ];
    for c in inv {
        p = p * r + c;
    }
    // Scale by 2^k; k ∈ [−1022, 1023] here because −708 ≤ x ≤ 709.
    let bits = ((k + 1023) as u64) << 52;
    p * f64::from_bits(bits)
}

/// `sin(2π·turns)` for any finite `turns` in [0, 1) (the dither phase); other finite values
/// are reduced by whole turns first. NaN and ±∞ give NaN.
pub(crate) fn sin_turns(turns: f64) -> f64 {
    if !turns.is_finite() {
        return f64::NAN;
    }
    // From 2^52 on every f64 is a whole number of turns.
    if turns.abs() >= 4_503_599_627_370_496.0 {
        return 0.0;
    }
    // Reduce to [−0.5, 0.5) turns. Whole-turn removal without floor: the integer cast
    // truncates exactly for |turns| < 2^52.
    let mut t = turns - (turns as i64) as f64;
    if t >= 0.5 {
        t -= 1.0;
    } else if t < -0.5 {
        t += 1.0;
    }
    // sin(π − θ) = sin θ: fold to [−0.25, 0.25] turns = [−π/2, π/2].
    if t > 0.25 {
        t = 0.5 - t;
    } else if t < -0.25 {
        t = -0.5 - t;
    }
    let theta = t * core::f64::consts::TAU;
    let x2 = theta * theta;
    // Taylor series to θ^23/23! (remainder < 1e-18 at π/2), Horner form in θ²:
    // sin θ = θ·Σ (−1)^n θ^(2n)/(2n+1)!.
    let coeffs = [
        1.0 / 51_090_942_171_709_440_000.0, // +1/21!
        -1.0 / 121_645_100_408_832_000.0,   // −1/19!
        1.0 / 355_687_428_096_000.0,        // +1/17!
        -1.0 / 1_307_674_368_000.0,         // −1/15!
        1.0 / 6_227_020_800.0,              // +1/13!
        -1.0 / 39_916_800.0,                // −1/11!
        1.0 / 362_880.0,                    // +1/9!
        -1.0 / 5_040.0,                     // −1/7!
        1.0 / 120.0,                        // +1/5!
        -1.0 / 6.0,                         // −1/3!
        1.0,
    ];
    let mut p = -1.0 / 25_852_016_738_884_976_640_000.0; // −1/23!
    for c in coeffs {
        p = p * x2 + c;
    }
    p * theta
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn exp_matches_std_over_the_used_range() {
        for i in 0..=20_000 {
            let x = -50.0 + f64::from(i) * 0.0025 + 0.0001;
            let want = std::primitive::f64::exp(x);
            let got = exp(x);
            // Tolerance: a few ulps; the series remainder is < 3e-18 relative.
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "x={x}: {got} vs {want}"
            );
        }
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-1000.0), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn sin_turns_matches_std() {
        for i in 0..10_000 {
            let t = f64::from(i) / 10_000.0;
            let want = std::primitive::f64::sin(t * core::f64::consts::TAU);
            let got = sin_turns(t);
            // Tolerance 1e-15 absolute: the reduction by 2π·t adds ~1 ulp of π.
            assert!((got - want).abs() <= 1e-15, "t={t}: {got} vs {want}");
        }
        assert!((sin_turns(0.25) - 1.0).abs() < 1e-16);
        assert!(sin_turns(f64::INFINITY).is_nan());
        assert!((sin_turns(3.25) - 1.0).abs() < 1e-15);
    }
}
