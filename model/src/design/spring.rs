//! Spring selection, the thesis's guidelines (§4.4.2, §5.4.2) made computable.
//!
//! 1. The required large-force bandwidth ω_o gives a lower bound on k_s, because ω_o grows
//!    with k_s: k_s ≥ ω_o / K_sat (eq. 3.21), k_s ≥ ω_o A² / K_sat (eq. 4.13),
//!    k_s ≥ ω_o² m_m (eq. 5.9).
//! 2. A maximum output impedance |Z(jω)| at a frequency gives an upper bound. The gains are
//!    re-designed for every candidate k_s so that the closed loop keeps the same targets — the
//!    thesis's "take the gain out of the spring and put it into the control system" (§3.3.1):
//!    then |Z(jω)| grows in proportion to k_s (exactly so for the P, PI and exact-PD rules:
//!    Z/k_s depends only on the targets), and the bound is where it reaches the limit. It is
//!    found by fixed-point iteration k ← k · Z_max/|Z(jω; k)|, which is exact in one step when
//!    Z ∝ k_s and converges quickly for the thesis PD rule.
//! 3. With the exact PD rule, K_p = (ω_c/ω_o)² − 1 > 0 also needs k_s < m_m ω_c².
//! 4. Recommendation: the geometric mean √(lower · upper), which leaves the same ratio of
//!    margin to both bounds; with no upper bound, the lower bound itself (softer is better for
//!    impedance, stiction rejection and shock tolerance once ω_o is met).
//!
//! A spring curve is replaced by a linear spring of the candidate stiffness: the selection is
//! about the small-signal stiffness.

use super::DesignError;
use super::gains::{EmRule, Targets, design_gains};
use crate::analysis::{em, hydraulic, minimal};
use crate::params::{Actuator, Controller, ParamError, ParamProblem, Spring, positive};
use crate::tf::{FrequencyResponse, Tf};

/// A limit on the output impedance magnitude at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceLimit {
    /// ω, rad/s.
    pub frequency: f64,
    /// The largest admissible |F_l/x_l| there, N/m.
    pub magnitude: f64,
}

/// What the spring must allow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringRequirements {
    /// The required large-force bandwidth ω_o, rad/s.
    pub large_force_bandwidth: f64,
    /// The optional output-impedance limit.
    pub max_impedance: Option<ImpedanceLimit>,
    /// The closed-loop targets the gains are designed for at each candidate k_s.
    pub targets: Targets,
}

/// Which requirement sets a bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpringBound {
    /// The large-force bandwidth (eqs. 3.21, 4.13, 5.9).
    LargeForceBandwidth,
    /// The impedance limit.
    Impedance,
    /// The exact PD rule needs ω_c > ω_o, i.e. k_s < m_m ω_c².
    ProportionalGain,
}

/// The admissible stiffness interval and a recommendation, N/m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringRange {
    /// The smallest admissible k_s.
    pub lower: f64,
    /// The largest admissible k_s (`None`: no upper bound was asked for).
    pub upper: Option<f64>,
    /// Which requirement sets the upper bound.
    pub upper_bound: Option<SpringBound>,
    /// The recommended k_s.
    pub recommended: f64,
    /// |Z(jω)| at the recommended k_s, N/m, if an impedance limit was given.
    pub impedance_at_recommended: Option<f64>,
}

/// The actuator with a linear spring of stiffness `ks`.
fn with_stiffness(actuator: &Actuator, ks: f64) -> Actuator {
    let mut a = actuator.clone();
    let spring = Spring::Linear { stiffness: ks };
    match &mut a {
        Actuator::VelocitySource(p) => p.spring = spring,
        Actuator::Hydraulic(p) => p.spring = spring,
        Actuator::Em(p) => p.spring = spring,
    }
    a
}

/// The lower bound on k_s from the required ω_o.
fn lower_bound(actuator: &Actuator, wo: f64) -> f64 {
    match actuator {
        Actuator::VelocitySource(p) => wo / p.k_sat(),
        Actuator::Hydraulic(p) => wo * p.piston_area * p.piston_area / p.k_sat(),
        Actuator::Em(p) => wo * wo * p.motor_mass,
    }
}

/// The closed-form output impedance of `actuator` under `controller` (eqs. 3.22, 4.8, 5.8).
fn impedance_tf(actuator: &Actuator, controller: &Controller) -> Result<Tf, DesignError> {
    Ok(match (actuator, *controller) {
        (Actuator::VelocitySource(p), Controller::P { k }) => minimal::impedance(p, k)?,
        (Actuator::Hydraulic(p), Controller::PI { k, ki }) => hydraulic::impedance(p, k, ki)?,
        (Actuator::Em(p), Controller::PD { kp, kd, .. }) => em::impedance(p, kp, kd)?,
        _ => {
            return Err(DesignError::Analysis(
                ParamError {
                    field: "control.law",
                    problem: ParamProblem::Inconsistent,
                    valid: "\"p\" for velocity_source, \"pi\" for hydraulic, \"pd\" for em",
                }
                .into(),
            ));
        }
    })
}

/// |Z(jω)| with gains designed for `targets` at stiffness `ks`.
pub fn impedance_with_designed_gains(
    actuator: &Actuator,
    ks: f64,
    targets: &Targets,
    frequency: f64,
) -> Result<f64, DesignError> {
    let a = with_stiffness(actuator, ks);
    let design = design_gains(&a, targets)?;
    Ok(impedance_tf(&a, &design.controller)?.at(frequency).norm())
}

/// The admissible k_s range for the requirements, or why there is none.
pub fn select_spring(
    actuator: &Actuator,
    req: &SpringRequirements,
) -> Result<SpringRange, DesignError> {
    actuator.validate()?;
    let wo = positive(
        "design.large_force_bandwidth_hz",
        req.large_force_bandwidth,
        "> 0",
    )?;
    let lower = lower_bound(actuator, wo);
    let mut upper: Option<(f64, SpringBound)> = None;
    if let (Actuator::Em(p), EmRule::Exact) = (actuator, req.targets.em_rule) {
        let wc = positive("design.bandwidth_hz", req.targets.natural_frequency, "> 0")?;
        upper = Some((p.motor_mass * wc * wc, SpringBound::ProportionalGain));
    }
    if let Some(limit) = req.max_impedance {
        let w = positive("design.max_impedance.frequency_hz", limit.frequency, "> 0")?;
        let zmax = positive(
            "design.max_impedance.newtons_per_metre",
            limit.magnitude,
            "> 0",
        )?;
        // Start where the gains can be designed: below any gain bound.
        let mut k = match upper {
            Some((ku, _)) => lower.min(ku * 0.5),
            None => lower,
        };
        for _ in 0..50 {
            let z = impedance_with_designed_gains(actuator, k, &req.targets, w)?;
            let next = k * zmax / z;
            if !next.is_finite() || next <= 0.0 {
                break;
            }
            let next = match upper {
                Some((ku, _)) if next >= ku => {
                    k = ku;
                    break;
                }
                _ => next,
            };
            let done = ((next - k) / k).abs() < 1e-12;
            k = next;
            if done {
                break;
            }
        }
        if upper.is_none_or(|(ku, _)| k < ku) {
            upper = Some((k, SpringBound::Impedance));
        }
    }
    if let Some((u, bound)) = upper
        && u < lower
    {
        return Err(DesignError::NoAdmissibleSpring {
            lower,
            upper: u,
            upper_bound: bound,
        });
    }
    let recommended = match upper {
        Some((u, _)) => (lower * u).sqrt(),
        None => lower,
    };
    let impedance_at_recommended = match req.max_impedance {
        Some(limit) => Some(impedance_with_designed_gains(
            actuator,
            recommended,
            &req.targets,
            limit.frequency,
        )?),
        None => None,
    };
    Ok(SpringRange {
        lower,
        upper: upper.map(|u| u.0),
        upper_bound: upper.map(|u| u.1),
        recommended,
        impedance_at_recommended,
    })
}
