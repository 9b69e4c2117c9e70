//! The emulated spring-deflection sensor: offset, Gaussian noise from a seeded generator,
//! quantisation to the sensor's resolution.

use crate::rng::Rng;

/// What the emulated sensor adds to the true deflection (`[actuator.sim]` of the robot
/// file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Quantisation step, m (> 0).
    pub resolution: f64,
    /// Offset added to the true deflection, m.
    pub offset: f64,
    /// Standard deviation of the Gaussian noise, m (≥ 0).
    pub noise: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

/// A deflection sensor: `measured = round((x + offset + noise·N(0,1)) / resolution) ·
/// resolution`. One noise sample is drawn per measurement when `noise > 0` (none otherwise),
/// so the sequence depends only on the seed and the number of measurements.
#[derive(Debug, Clone)]
pub struct Sensor {
    params: SensorParams,
    rng: Rng,
}

impl Sensor {
    /// A sensor with its generator seeded from `params.seed`.
    pub fn new(params: SensorParams) -> Self {
        Self {
            params,
            rng: Rng::new(params.seed),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// One measurement of the true deflection `x` (m).
    pub fn measure(&mut self, x: f64) -> f64 {
        let noise = if self.params.noise > 0.0 {
            self.params.noise * self.rng.normal()
        } else {
            0.0
        };
        quantise(x + self.params.offset + noise, self.params.resolution)
    }
}

/// `value` rounded to the nearest multiple of `step` (halves away from zero).
pub fn quantise(value: f64, step: f64) -> f64 {
    (value / step).round() * step
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(noise: f64) -> SensorParams {
        SensorParams {
            resolution: 1e-6,
            offset: 2e-6,
            noise,
            seed: 9,
        }
    }

    #[test]
    fn noiseless_sensor_quantises_and_offsets() {
        let mut s = Sensor::new(params(0.0));
        assert!((s.measure(10.4e-6) - 12e-6).abs() < 1e-15);
        assert!((s.measure(10.6e-6) - 13e-6).abs() < 1e-15);
        assert!((s.measure(-3.2e-6) + 1e-6).abs() < 1e-15);
    }

    #[test]
    fn noise_has_the_configured_spread_and_the_seed_fixes_it() {
        let mut a = Sensor::new(params(5e-6));
        let mut b = Sensor::new(params(5e-6));
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| a.measure(0.0)).collect();
        let ys: Vec<f64> = (0..n).map(|_| b.measure(0.0)).collect();
        assert_eq!(xs, ys, "same seed, same samples");
        let mean = xs.iter().sum::<f64>() / n as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        // Mean = offset 2 µm (standard error 5 µm/√n = 0.035 µm); the spread is the noise's
        // 5 µm plus the quantiser's 1/√12 µm in quadrature (5.008 µm); 3 % bounds.
        assert!((mean - 2e-6).abs() < 0.2e-6, "mean {mean}");
        let expected = (25e-12 + 1e-12 / 12.0f64).sqrt();
        assert!((sd - expected).abs() < 0.03 * expected, "sd {sd}");
    }
}
