//! The minimal series elastic actuator of thesis ch. 3: a velocity source (eq. 3.5) behind a
//! spring under proportional force control (eq. 3.4).

use super::AnalysisError;
use crate::params::{VelocitySourceParams, non_negative, positive};
use crate::tf::Tf;

/// The dimensionless groups of eq. 3.37.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinimalGroups {
    /// ω_o = k_s K_sat, rad/s (eq. 3.21): the frequency that normalises S = s/ω_o.
    pub omega_o: f64,
    /// κ = k_s K K_m / ω_o (eq. 3.37): the closed-loop break above ω_o.
    pub kappa: f64,
    /// L = ω_l / ω_o with ω_l = √(k_s/m_l) (eqs. 3.32, 3.37); `None` without a load mass.
    pub load: Option<f64>,
}

fn checked(p: &VelocitySourceParams, k: f64) -> Result<f64, AnalysisError> {
    p.validate()?;
    positive("control.kp", k, "> 0 m/(s·N)")?;
    Ok(p.spring.nominal_stiffness())
}

/// ω_o = k_s K_sat with K_sat = V_sat/F_sat (eq. 3.21), rad/s.
pub fn large_force_bandwidth(p: &VelocitySourceParams) -> Result<f64, AnalysisError> {
    p.validate()?;
    Ok(p.spring.nominal_stiffness() * p.k_sat())
}

/// ω_c = k_s K K_m (eq. 3.13), rad/s: the closed-loop bandwidth (the first-order pole).
pub fn natural_frequency(p: &VelocitySourceParams, k: f64) -> Result<f64, AnalysisError> {
    let ks = checked(p, k)?;
    Ok(ks * k * p.motor_gain)
}

/// b_eq = 1/(K K_m) (eq. 3.25), N·s/m: the low-frequency damper the impedance looks like.
pub fn equivalent_damping(p: &VelocitySourceParams, k: f64) -> Result<f64, AnalysisError> {
    checked(p, k)?;
    Ok(1.0 / (k * p.motor_gain))
}

/// The groups of eq. 3.37 for gain `k` and an optional load mass `m_l` (kg).
pub fn groups(
    p: &VelocitySourceParams,
    k: f64,
    load_mass: Option<f64>,
) -> Result<MinimalGroups, AnalysisError> {
    let ks = checked(p, k)?;
    let omega_o = ks * p.k_sat();
    let load = match load_mass {
        Some(m) => Some((ks / positive("load.mass", m, "> 0 kg")?).sqrt() / omega_o),
        None => None,
    };
    Ok(MinimalGroups {
        omega_o,
        kappa: ks * k * p.motor_gain / omega_o,
        load,
    })
}

/// F_l/F_d = k_s K K_m / (s + k_s K K_m) (eq. 3.12), load fixed.
pub fn closed_loop(p: &VelocitySourceParams, k: f64) -> Result<Tf, AnalysisError> {
    let wc = natural_frequency(p, k)?;
    Ok(Tf::from_coeffs(&[wc], &[wc, 1.0])?)
}

/// Z = F_l/x_l = −k_s s / (s + k_s K K_m) (eq. 3.22), N/m, desired force fixed.
pub fn impedance(p: &VelocitySourceParams, k: f64) -> Result<Tf, AnalysisError> {
    let wc = natural_frequency(p, k)?;
    let ks = p.spring.nominal_stiffness();
    Ok(Tf::from_coeffs(&[0.0, -ks], &[wc, 1.0])?)
}

/// F_l/v_l = k_s / (s + k_s K K_m) (eq. 3.27), N·s/m: the force per load velocity of an
/// impact with F_d = 0; the impact power is v_l² times this (eq. 3.28).
pub fn impact_force_per_velocity(p: &VelocitySourceParams, k: f64) -> Result<Tf, AnalysisError> {
    let wc = natural_frequency(p, k)?;
    Ok(Tf::from_coeffs(
        &[p.spring.nominal_stiffness()],
        &[wc, 1.0],
    )?)
}

/// f_l/x_n = k_s / (1 + k_s K) (eq. 3.14): the zero-order sensitivity of the output force to a
/// motor position error x_n (backlash), N/m.
pub fn motion_error_sensitivity(p: &VelocitySourceParams, k: f64) -> Result<f64, AnalysisError> {
    let ks = checked(p, k)?;
    Ok(ks / (1.0 + ks * k))
}

/// F_l,max/F_sat = ω_o / (s + ω_o) (eq. 3.20; its magnitude is eq. 3.19): the largest force
/// amplitude the saturated motor can oscillate at each frequency, load fixed.
pub fn envelope(p: &VelocitySourceParams) -> Result<Tf, AnalysisError> {
    let wo = large_force_bandwidth(p)?;
    Ok(Tf::from_coeffs(&[wo], &[wo, 1.0])?)
}

/// F_l/F_d = k_s K K_m s / (s² + k_s K K_m s + k_s/m_l) (eq. 3.31): a free load mass `m_l`.
pub fn load_force(p: &VelocitySourceParams, k: f64, load_mass: f64) -> Result<Tf, AnalysisError> {
    let wc = natural_frequency(p, k)?;
    let ml = positive("load.mass", load_mass, "> 0 kg")?;
    let wl2 = p.spring.nominal_stiffness() / ml;
    Ok(Tf::from_coeffs(&[0.0, wc], &[wl2, wc, 1.0])?)
}

/// x_l/F_d = (1/(m_l s²)) · eq. 3.31 (eq. 3.33), m/N: the load mass's motion.
pub fn load_motion(p: &VelocitySourceParams, k: f64, load_mass: f64) -> Result<Tf, AnalysisError> {
    let f = load_force(p, k, load_mass)?;
    Ok(f.series(&Tf::from_coeffs(&[1.0], &[0.0, 0.0, load_mass])?)?)
}

/// G(S) = κ / (S + κ) (eq. 3.38), S = s/ω_o.
pub fn closed_loop_dimensionless(g: &MinimalGroups) -> Result<Tf, AnalysisError> {
    let kappa = positive("kappa", g.kappa, "> 0")?;
    Ok(Tf::from_coeffs(&[kappa], &[kappa, 1.0])?)
}

/// F_l/(k_s X_l) = S / (S + κ) (eq. 3.39, the magnitude of eq. 3.22 normalised to k_s).
pub fn impedance_dimensionless(g: &MinimalGroups) -> Result<Tf, AnalysisError> {
    let kappa = positive("kappa", g.kappa, "> 0")?;
    Ok(Tf::from_coeffs(&[0.0, 1.0], &[kappa, 1.0])?)
}

/// F_l,max/F_sat = 1 / (S + 1) (eq. 3.40).
pub fn envelope_dimensionless() -> Result<Tf, AnalysisError> {
    Ok(Tf::from_coeffs(&[1.0], &[1.0, 1.0])?)
}

/// F_l/F_d = κ S / (S² + κ S + L²) (eq. 3.41).
pub fn load_force_dimensionless(g: &MinimalGroups) -> Result<Tf, AnalysisError> {
    let kappa = positive("kappa", g.kappa, "> 0")?;
    let l = non_negative("L", g.load.unwrap_or(0.0), ">= 0")?;
    Ok(Tf::from_coeffs(&[0.0, kappa], &[l * l, kappa, 1.0])?)
}
