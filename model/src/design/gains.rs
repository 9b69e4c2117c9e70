//! Gains from closed-loop targets: the thesis's PD rule (eqs. 5.22–5.23) and the P and PI
//! equivalents derived from the closed forms of ch. 3 and ch. 4.

use super::DesignError;
use crate::params::{
    Actuator, Controller, EmParams, HydraulicParams, VelocitySourceParams, positive,
};

/// How the EM proportional gain is chosen from ω_c.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EmRule {
    /// K_p = (ω_c/ω_o)² (eq. 5.22): exact for the dimensionless eq. 5.13 (κ² = K_p, which
    /// drops the +1 of eq. 5.7); the poles of eq. 5.7 then sit at √(ω_c² + ω_o²).
    #[default]
    Thesis,
    /// K_p = (ω_c/ω_o)² − 1: past the thesis, places the poles of the exact eq. 5.7 at ω_c
    /// (needs ω_c > ω_o).
    Exact,
}

/// What the closed loop should do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Targets {
    /// ω_c, rad/s: the closed-loop natural frequency (the pole of the first-order minimal
    /// model, eq. 3.13).
    pub natural_frequency: f64,
    /// ζ_c: the closed-loop damping ratio — set exactly for EM (eq. 5.23); for the hydraulic
    /// actuator a floor the valve must allow (see [`design_hydraulic_pi`]); unused by the
    /// first-order minimal model.
    pub damping_ratio: f64,
    /// ω_i = K_i, rad/s: the hydraulic PI zero; `None` places it a decade below ω_c (the
    /// prototype's K_i = 50 rad/s sat about a decade below its loop, fig. 4-12).
    pub integral_zero: Option<f64>,
    /// EM: add F_d to the motor force.
    pub feedforward: bool,
    /// EM: which K_p rule.
    pub em_rule: EmRule,
}

impl Targets {
    /// Targets as the robot description file gives them (`design = { bandwidth_hz,
    /// damping_ratio }`): ω_c = 2π·`natural_frequency_hz` (the thesis's controlled natural
    /// frequency, eqs. 3.13, 5.10, 5.22 — not the −3 dB bandwidth, which the analysis reports
    /// separately), the thesis's PD rule, no feedforward, the default PI zero.
    pub fn from_hz(natural_frequency_hz: f64, damping_ratio: f64) -> Self {
        Self {
            natural_frequency: natural_frequency_hz * std::f64::consts::TAU,
            damping_ratio,
            integral_zero: None,
            feedforward: false,
            em_rule: EmRule::Thesis,
        }
    }
}

/// Designed gains and what they achieve in the model the rule is exact for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainDesign {
    /// The controller.
    pub controller: Controller,
    /// ω_c achieved, rad/s.
    pub natural_frequency: f64,
    /// ζ_c achieved (`None` for the first-order minimal model).
    pub damping_ratio: Option<f64>,
}

/// Designs gains for the actuator's kind.
pub fn design_gains(actuator: &Actuator, targets: &Targets) -> Result<GainDesign, DesignError> {
    match actuator {
        Actuator::VelocitySource(p) => design_velocity_p(p, targets.natural_frequency),
        Actuator::Hydraulic(p) => design_hydraulic_pi(p, targets),
        Actuator::Em(p) => design_em_pd(p, targets),
    }
}

/// Minimal model, P control: K = ω_c / (k_s K_m), from ω_c = k_s K K_m (eq. 3.13). The loop is
/// first order, so ω_c is also the −3 dB bandwidth.
pub fn design_velocity_p(
    p: &VelocitySourceParams,
    natural_frequency: f64,
) -> Result<GainDesign, DesignError> {
    p.validate()?;
    let wc = positive("design.bandwidth_hz", natural_frequency, "> 0")?;
    let k = wc / (p.spring.nominal_stiffness() * p.motor_gain);
    Ok(GainDesign {
        controller: Controller::P { k },
        natural_frequency: wc,
        damping_ratio: None,
    })
}

/// EM, PD control (eqs. 5.22–5.23): K_p = (ω_c/ω_o)² ([`EmRule::Thesis`]) or (ω_c/ω_o)² − 1
/// ([`EmRule::Exact`]); K_d = (2 ζ_c ω_c m_m − b_m)/k_s (eq. 5.23: 2ζ_cκ = B + Γ).
/// Refuses a ζ_c below what the motor's own friction gives (K_d would be negative) and, for
/// the exact rule, ω_c ≤ ω_o.
pub fn design_em_pd(p: &EmParams, targets: &Targets) -> Result<GainDesign, DesignError> {
    p.validate()?;
    let wc = positive("design.bandwidth_hz", targets.natural_frequency, "> 0")?;
    let zeta = positive("design.damping_ratio", targets.damping_ratio, "> 0")?;
    let ks = p.spring.nominal_stiffness();
    let wo2 = ks / p.motor_mass;
    let kp = match targets.em_rule {
        EmRule::Thesis => wc * wc / wo2,
        EmRule::Exact => {
            if wc * wc <= wo2 {
                return Err(DesignError::NaturalFrequencyTooLow {
                    minimum: wo2.sqrt(),
                });
            }
            wc * wc / wo2 - 1.0
        }
    };
    let kd = (2.0 * zeta * wc * p.motor_mass - p.damping) / ks;
    if kd < 0.0 {
        return Err(DesignError::DampingUnreachable {
            minimum: p.damping / (2.0 * wc * p.motor_mass),
        });
    }
    Ok(GainDesign {
        controller: Controller::PD {
            kp,
            kd,
            feedforward: targets.feedforward,
        },
        natural_frequency: wc,
        damping_ratio: Some(zeta),
    })
}

/// Hydraulic, PI control. Rule (derived from the closed forms of ch. 4):
/// - K from ω_c: with the integral zero well below the loop, eq. 4.15 tends to eq. 4.17,
///   whose natural frequency is ω_o √(κV), i.e. ω_c² = k_s K K_v / (A τ_v), so
///   K = ω_c² A τ_v / (k_s K_v);
/// - the damping of eq. 4.17 is then fixed by the valve, ζ = ½ √(V/κ) = 1/(2 ω_c τ_v): the
///   requested ζ_c is a floor, and ω_c above 1/(2 ζ_c τ_v) is refused
///   ([`DesignError::ValveTooSlow`]);
/// - K_i = ω_i (the controller zero, eq. 4.4), which Routh's condition (eqs. 4.18–4.19)
///   requires below the valve bandwidth 1/τ_v.
pub fn design_hydraulic_pi(
    p: &HydraulicParams,
    targets: &Targets,
) -> Result<GainDesign, DesignError> {
    p.validate()?;
    let wc = positive("design.bandwidth_hz", targets.natural_frequency, "> 0")?;
    let zeta_min = positive("design.damping_ratio", targets.damping_ratio, "> 0")?;
    let tau = p.valve_time_constant;
    let zeta = 1.0 / (2.0 * wc * tau);
    if zeta < zeta_min {
        return Err(DesignError::ValveTooSlow {
            maximum: 1.0 / (2.0 * zeta_min * tau),
        });
    }
    let ki = match targets.integral_zero {
        Some(wi) => crate::params::non_negative("design.integral_zero", wi, ">= 0 rad/s")?,
        None => wc / 10.0,
    };
    if ki >= 1.0 / tau {
        return Err(DesignError::IntegralZeroTooHigh { maximum: 1.0 / tau });
    }
    let k = wc * wc * p.piston_area * tau / (p.spring.nominal_stiffness() * p.valve_flow_gain);
    Ok(GainDesign {
        controller: Controller::PI { k, ki },
        natural_frequency: wc,
        damping_ratio: Some(zeta),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{FlowSaturation, Spring};

    fn valve() -> HydraulicParams {
        HydraulicParams {
            spring: Spring::Linear { stiffness: 280e3 },
            piston_area: 1.29e-4,
            piston_area_retract: None,
            valve_flow_gain: 1e-5,
            valve_time_constant: 1.0 / 700.0,
            valve_second_order: None,
            supply_pressure: 2.07e7,
            max_flow: 1.97e-4,
            flow_saturation: FlowSaturation::Linear,
            current_limit: 0.01,
            static_friction: 0.0,
            coulomb_friction: 0.0,
            stroke: None,
        }
    }

    #[test]
    fn the_pi_zero_must_stay_below_the_valve() {
        let t = Targets {
            integral_zero: Some(800.0),
            ..Targets::from_hz(20.0, 0.5)
        };
        let e = design_hydraulic_pi(&valve(), &t).unwrap_err();
        assert!(
            matches!(e, DesignError::IntegralZeroTooHigh { maximum } if (maximum - 700.0).abs() < 1e-9)
        );
        // The default zero, a decade below ω_c, is fine.
        let d = design_hydraulic_pi(&valve(), &Targets::from_hz(20.0, 0.5)).unwrap();
        let Controller::PI { ki, .. } = d.controller else {
            panic!("not PI")
        };
        assert!((ki - 20.0 * std::f64::consts::TAU / 10.0).abs() < 1e-12);
    }

    #[test]
    fn the_exact_pd_rule_needs_omega_c_above_omega_o() {
        let p = EmParams {
            spring: Spring::Linear { stiffness: 286e3 },
            motor_mass: 128.0,
            damping: 0.0,
            force_limit: 1350.0,
            velocity_limit: 0.25,
            coulomb_friction: 0.0,
            static_friction: 0.0,
        };
        let t = Targets {
            em_rule: EmRule::Exact,
            ..Targets::from_hz(5.0, 0.7)
        };
        let e = design_em_pd(&p, &t).unwrap_err();
        assert!(
            matches!(e, DesignError::NaturalFrequencyTooLow { minimum } if minimum > 5.0 * std::f64::consts::TAU)
        );
        // The thesis rule has no such limit (it assumes K_p ≫ 1 instead).
        assert!(design_em_pd(&p, &Targets::from_hz(5.0, 0.7)).is_ok());
        // Bad targets name the field.
        let e = design_em_pd(&p, &Targets::from_hz(f64::NAN, 0.7)).unwrap_err();
        assert!(e.to_string().contains("bandwidth_hz"), "{e}");
    }
}
