//! A small deterministic pseudo-random generator for sensor noise and garbage frames.
//!
//! SplitMix64 (Steele, Lea & Flood, 2014): a 64-bit state advanced by a Weyl increment and
//! mixed by two multiply-xorshift rounds. It passes BigCrush, needs no dependency, and a
//! seed fixes the whole sequence, which is what lockstep determinism needs. Gaussian samples
//! come from the Box–Muller transform (both values of each pair are used).

/// A seeded generator; the same seed gives the same sequence on every machine.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    spare_normal: Option<f64>,
}

impl Rng {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare_normal: None,
        }
    }

    /// The next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform sample in the open interval (0, 1) (never exactly 0, so `ln` is finite).
    pub fn uniform(&mut self) -> f64 {
        // 53 random bits, offset by half a step: (k + 0.5) / 2^53.
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A uniform integer in `0..bound` (`bound` > 0; 0 gives 0).
    pub fn below(&mut self, bound: u64) -> u64 {
        if bound == 0 {
            return 0;
        }
        // Multiply-shift (Lemire) without the rejection step: the bias is below 2^-32 for
        // the small bounds used here (identifiers, lengths, bytes).
        ((u128::from(self.next_u64()) * u128::from(bound)) >> 64) as u64
    }

    /// A standard normal sample (mean 0, standard deviation 1).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let theta = 2.0 * std::f64::consts::PI * self.uniform();
        self.spare_normal = Some(r * theta.sin());
        r * theta.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_sequence_other_seed_other_sequence() {
        let a: Vec<u64> = (0..8).map(|_| Rng::new(7).next_u64()).collect();
        let mut r = Rng::new(7);
        let b: Vec<u64> = (0..8).map(|_| r.next_u64()).collect();
        let mut s = Rng::new(8);
        let c: Vec<u64> = (0..8).map(|_| s.next_u64()).collect();
        assert!(a.iter().all(|&x| x == a[0]), "a fresh generator restarts");
        assert_eq!(b[0], a[0]);
        assert_ne!(b, c);
    }

    #[test]
    fn splitmix64_reference_value() {
        // First output of SplitMix64 seeded with 0 (the published reference sequence).
        assert_eq!(Rng::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn normal_samples_have_unit_variance() {
        let mut r = Rng::new(42);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: mean 1/√n = 0.0022, variance √(2/n) = 0.0032; 5 σ bounds.
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
    }

    #[test]
    fn below_stays_below() {
        let mut r = Rng::new(3);
        let mut seen = [false; 5];
        for _ in 0..1000 {
            let v = r.below(5) as usize;
            seen[v] = true;
        }
        assert!(
            seen.iter().all(|&s| s),
            "every value of 0..5 appears in 1000 draws"
        );
        assert_eq!(r.below(0), 0);
    }
}
