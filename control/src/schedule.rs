//! Gain scheduling for nonlinear springs (thesis §6.1.2).
//!
//! In every model of the thesis the spring stiffness multiplies the controller gain in the
//! loop: `ω_c = k_s·K·K_m` (eq. 3.13, velocity source + P); `κ = k_s·K·K_v/(ω_o·A)`
//! (eq. 4.14, valve + PI); and for the EM actuator the characteristic polynomial of eq. 5.5
//! times `k_s` is `m_m s² + (b_m + k_s K_d) s + k_s (K_p + 1)`, so with `K_p + 1 ≈ K_p`
//! (the thesis's own approximation) the poles depend on `k_s K_p` and `k_s K_d` only. For a
//! spring whose local stiffness is `k_local = dF/dx` the small-signal loop is the same with
//! `k_s → k_local`. Scaling every loop gain by `k_nominal / k_local` therefore keeps
//! `k_local · gain = k_nominal · gain_nominal`, i.e. the loop gain and bandwidth of the
//! nominal design — "as the spring stiffness increases, the control gain decreases
//! proportionally" (§6.1.2). (For the PD law the `+1` of `K_p + 1`, the spring's own
//! open-loop DC path, is not scaled, so the bandwidth holds to within the `K_p + 1 ≈ K_p`
//! approximation.)

use crate::error::{ConfigError, positive};
use crate::interval::Interval;

/// Maps the local spring stiffness to the gain scale passed in
/// [`crate::LawInput::gain_scale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainSchedule {
    nominal_stiffness: f64,
    scale_bounds: Interval,
}

impl GainSchedule {
    /// `nominal_stiffness` (N/m, > 0) is the stiffness the gains were designed for;
    /// `scale_bounds` (> 0) bound the scale (e.g. [0.05, 1] for a stiffening spring whose
    /// gains were designed at the soft end).
    pub fn new(nominal_stiffness: f64, scale_bounds: Interval) -> Result<Self, ConfigError> {
        positive("nominal_stiffness", nominal_stiffness)?;
        positive("scale_bounds.min", scale_bounds.min())?;
        Ok(Self {
            nominal_stiffness,
            scale_bounds,
        })
    }

    /// `k_nominal / k_local`, clamped to the scale bounds. A non-finite or non-positive
    /// stiffness (no usable estimate) gives the smallest scale: the safe side for stability.
    #[inline]
    pub fn scale(&self, local_stiffness: f64) -> f64 {
        if !(local_stiffness.is_finite() && local_stiffness > 0.0) {
            return self.scale_bounds.min();
        }
        self.scale_bounds
            .clamp(self.nominal_stiffness / local_stiffness)
    }

    /// The nominal stiffness, N/m.
    pub fn nominal_stiffness(&self) -> f64 {
        self.nominal_stiffness
    }
}
