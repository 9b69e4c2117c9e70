//! The electro-magnetic actuator of thesis ch. 5: reflected motor mass and viscous friction
//! (eq. 5.2) driving the spring under PD force control (eq. 5.1).
//!
//! The dimensional forms keep the exact K_p + 1 of eqs. 5.5–5.8; the dimensionless forms
//! (eqs. 5.12–5.14) use the thesis's κ² = K_p, which assumes K_p + 1 ≃ K_p.
//! `feedforward` adds F_d to the motor force (the thesis leaves it out): the numerator of the
//! force response becomes K_d s + K_p + 1 and the steady-state gain exactly 1.

use super::AnalysisError;
use crate::params::{EmParams, non_negative, positive};
use crate::tf::{Poly, Tf};

/// The dimensionless groups of eq. 5.11 (with eq. 5.20 and L).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmGroups {
    /// ω_o = ω_n = √(k_s/m_m) (eqs. 5.9–5.10), rad/s.
    pub omega_o: f64,
    /// κ = ω_c/ω_o = √K_p (eq. 5.11).
    pub kappa: f64,
    /// B = b_m ω_o / k_s (eq. 5.11): the scaled viscous friction (open-loop ζ = B/2, eq. 5.19).
    pub damping: f64,
    /// Γ = K_d ω_o (eq. 5.11): the scaled derivative gain.
    pub derivative: f64,
    /// B with the back-EMF damping F_sat/V_sat added, (b_m + F_sat/V_sat) ω_o / k_s
    /// (eqs. 5.17, 5.20): the B of the large-force envelope eq. 5.18. (Eq. 5.17 as printed
    /// multiplies only the back-EMF term by ω_o, which is not dimensionally consistent;
    /// eq. 5.20 is, and is used.)
    pub saturation_damping: f64,
    /// L = ω_l/ω_o = √(m_m/m_l) (eq. 5.32); `None` without a load mass.
    pub load: Option<f64>,
}

fn checked(p: &EmParams, kp: f64, kd: f64) -> Result<f64, AnalysisError> {
    p.validate()?;
    positive("control.kp", kp, "> 0")?;
    non_negative("control.kd", kd, ">= 0 s")?;
    Ok(p.spring.nominal_stiffness())
}

/// ω_o = √(k_s/m_m) (eq. 5.9), rad/s: the motor-mass/spring resonance that bounds the
/// large-force bandwidth.
pub fn large_force_bandwidth(p: &EmParams) -> Result<f64, AnalysisError> {
    p.validate()?;
    Ok((p.spring.nominal_stiffness() / p.motor_mass).sqrt())
}

/// ω_c = √(k_s K_p / m_m) (eq. 5.10), rad/s: the controlled natural frequency.
pub fn natural_frequency(p: &EmParams, kp: f64) -> Result<f64, AnalysisError> {
    let ks = checked(p, kp, 0.0)?;
    Ok((ks * kp / p.motor_mass).sqrt())
}

/// The groups of eq. 5.11 for the PD gains `kp` and `kd` (s).
pub fn groups(
    p: &EmParams,
    kp: f64,
    kd: f64,
    load_mass: Option<f64>,
) -> Result<EmGroups, AnalysisError> {
    let ks = checked(p, kp, kd)?;
    let wo = (ks / p.motor_mass).sqrt();
    let load = match load_mass {
        Some(m) => Some((p.motor_mass / positive("load.mass", m, "> 0 kg")?).sqrt()),
        None => None,
    };
    Ok(EmGroups {
        omega_o: wo,
        kappa: kp.sqrt(),
        damping: p.damping * wo / ks,
        derivative: kd * wo,
        saturation_damping: (p.damping + p.back_emf_damping()) * wo / ks,
        load,
    })
}

/// (m_m/k_s) s² + ((b_m + k_s K_d)/k_s) s + (K_p + 1), the denominator of eqs. 5.5, 5.7, 5.8.
fn closed_loop_den(p: &EmParams, ks: f64, kp: f64, kd: f64) -> Poly {
    Poly::new(&[kp + 1.0, (p.damping + ks * kd) / ks, p.motor_mass / ks])
}

fn forward_num(kp: f64, kd: f64, feedforward: bool) -> Poly {
    Poly::new(&[kp + if feedforward { 1.0 } else { 0.0 }, kd])
}

/// F_l/F_m = 1 / ((m_m/k_s) s² + (b_m/k_s) s + 1) (eq. 5.6): the open-loop plant, load fixed.
pub fn open_loop(p: &EmParams) -> Result<Tf, AnalysisError> {
    p.validate()?;
    let ks = p.spring.nominal_stiffness();
    Ok(Tf::from_coeffs(
        &[1.0],
        &[1.0, p.damping / ks, p.motor_mass / ks],
    )?)
}

/// F_l/F_d = (K_d s + K_p) / ((m_m/k_s) s² + ((b_m + k_s K_d)/k_s) s + (K_p + 1)) (eq. 5.7),
/// load fixed (numerator K_d s + K_p + 1 with feedforward).
pub fn closed_loop(p: &EmParams, kp: f64, kd: f64, feedforward: bool) -> Result<Tf, AnalysisError> {
    let ks = checked(p, kp, kd)?;
    Ok(Tf::new(
        forward_num(kp, kd, feedforward),
        closed_loop_den(p, ks, kp, kd),
    )?)
}

/// Z = F_l/X_l = −(m_m s² + b_m s) / (denominator of eq. 5.7) (eq. 5.8), N/m. Feedforward of
/// F_d does not change it.
pub fn impedance(p: &EmParams, kp: f64, kd: f64) -> Result<Tf, AnalysisError> {
    let ks = checked(p, kp, kd)?;
    Ok(Tf::new(
        Poly::new(&[0.0, -p.damping, -p.motor_mass]),
        closed_loop_den(p, ks, kp, kd),
    )?)
}

/// G_ol(S) = 1 / (S² + BS + 1) (eq. 5.12).
pub fn open_loop_dimensionless(g: &EmGroups) -> Result<Tf, AnalysisError> {
    let b = non_negative("B", g.damping, ">= 0")?;
    Ok(Tf::from_coeffs(&[1.0], &[1.0, b, 1.0])?)
}

fn char_dimensionless(g: &EmGroups) -> Result<Poly, AnalysisError> {
    let kappa = positive("kappa", g.kappa, "> 0")?;
    let b = non_negative("B", g.damping, ">= 0")?;
    let gamma = non_negative("Gamma", g.derivative, ">= 0")?;
    Ok(Poly::new(&[kappa * kappa, gamma + b, 1.0]))
}

/// G_cl(S) = (ΓS + κ²) / (S² + (Γ + B)S + κ²) (eq. 5.13; characteristic equation eq. 5.21).
pub fn closed_loop_dimensionless(g: &EmGroups) -> Result<Tf, AnalysisError> {
    let den = char_dimensionless(g)?;
    Ok(Tf::new(Poly::new(&[g.kappa * g.kappa, g.derivative]), den)?)
}

/// Z_cl(S) = F_l/(k_s x_l) = −S(S + B) / (S² + (Γ + B)S + κ²) (eq. 5.14).
pub fn impedance_dimensionless(g: &EmGroups) -> Result<Tf, AnalysisError> {
    let den = char_dimensionless(g)?;
    Ok(Tf::new(Poly::new(&[0.0, -g.damping, -1.0]), den)?)
}

/// F_l,max/F_sat = 1 / ((m_m/k_s) s² + ((b_m + F_sat/V_sat)/k_s) s + 1): eq. 5.18,
/// 1/(S² + BS + 1), with B of eq. 5.20 (viscous friction plus back-EMF), in s.
pub fn envelope(p: &EmParams) -> Result<Tf, AnalysisError> {
    p.validate()?;
    let ks = p.spring.nominal_stiffness();
    let b = (p.damping + p.back_emf_damping()) / ks;
    Ok(Tf::from_coeffs(&[1.0], &[1.0, b, p.motor_mass / ks])?)
}

/// F_l,max/F_sat = 1/(S² + BS + 1) (eq. 5.18) with B = `saturation_damping` (eq. 5.20).
pub fn envelope_dimensionless(g: &EmGroups) -> Result<Tf, AnalysisError> {
    let b = non_negative("B", g.saturation_damping, ">= 0")?;
    Ok(Tf::from_coeffs(&[1.0], &[1.0, b, 1.0])?)
}

/// m_eq = m_m / K_p = m_m/κ² (eq. 5.25), kg: the low-frequency mass of the impedance.
pub fn equivalent_mass(p: &EmParams, kp: f64) -> Result<f64, AnalysisError> {
    checked(p, kp, 0.0)?;
    Ok(p.motor_mass / kp)
}

/// F_e ≈ F_s / (K_p + 1) (eq. 5.28), N: the force error static friction F_s leaves. Eq. 5.28
/// assumes the motor force F_m ≈ K_p F_e + F_d (eq. 5.27), i.e. feedforward of F_d.
pub fn stiction_residual(static_friction: f64, kp: f64) -> Result<f64, AnalysisError> {
    let fs = non_negative("em.static_friction", static_friction, ">= 0 N")?;
    let kp = positive("control.kp", kp, "> 0")?;
    Ok(fs / (kp + 1.0))
}

/// F_e ≈ F_s / κ² (eq. 5.29), N: eq. 5.28 with K_p + 1 ≃ K_p.
pub fn stiction_residual_approx(static_friction: f64, kp: f64) -> Result<f64, AnalysisError> {
    let fs = non_negative("em.static_friction", static_friction, ">= 0 N")?;
    let kp = positive("control.kp", kp, "> 0")?;
    Ok(fs / kp)
}

/// The band of spring forces F_l at which static friction F_s holds the motor mass still for
/// desired force F_d (the stuck condition |F_m − F_l| ≤ F_s of eq. 5.26 with the static
/// PD law F_m = K_p (F_d − F_l) [+ F_d]). Returns `(low, high)` N. With feedforward the band is
/// F_d ± F_s/(K_p + 1) (eq. 5.28); without it the band is centred on K_p F_d/(K_p + 1), the
/// thesis's K_p/(K_p + 1) steady-state gain.
pub fn stiction_band(
    desired_force: f64,
    static_friction: f64,
    kp: f64,
    feedforward: bool,
) -> Result<(f64, f64), AnalysisError> {
    let half = stiction_residual(static_friction, kp)?;
    let fd = crate::params::finite("desired_force", desired_force, "finite N")?;
    let centre = if feedforward {
        fd
    } else {
        kp * fd / (kp + 1.0)
    };
    Ok((centre - half, centre + half))
}

/// F_l/F_d with a free load mass `m_l` (eq. 5.31 generalised to b_m ≠ 0):
/// s(K_d s + K_p) / ((m_m/k_s) s³ + ((b_m + k_s K_d)/k_s) s² + (K_p + 1 + m_m/m_l) s + b_m/m_l).
/// With b_m = 0 the common s cancels and this is eq. 5.31 exactly (the thesis drops b_m "for
/// clarity").
pub fn load_force(
    p: &EmParams,
    kp: f64,
    kd: f64,
    feedforward: bool,
    load_mass: f64,
) -> Result<Tf, AnalysisError> {
    let ks = checked(p, kp, kd)?;
    let ml = positive("load.mass", load_mass, "> 0 kg")?;
    let num = forward_num(kp, kd, feedforward).mul(&Poly::s());
    let den = Poly::new(&[
        p.damping / ml,
        kp + 1.0 + p.motor_mass / ml,
        (p.damping + ks * kd) / ks,
        p.motor_mass / ks,
    ]);
    Ok(Tf::new(num, den)?)
}

/// F_l/F_d = (ΓS + κ²) / (S² + (Γ + B)S + κ² + L²) (eq. 5.32).
pub fn load_force_dimensionless(g: &EmGroups) -> Result<Tf, AnalysisError> {
    let l = non_negative("L", g.load.unwrap_or(0.0), ">= 0")?;
    let den = char_dimensionless(g)?.add(&Poly::constant(l * l));
    Ok(Tf::new(Poly::new(&[g.kappa * g.kappa, g.derivative]), den)?)
}

/// x_l/F_d = (1/(m_l s²)) · eq. 5.31 (eq. 5.33), m/N.
pub fn load_motion(
    p: &EmParams,
    kp: f64,
    kd: f64,
    feedforward: bool,
    load_mass: f64,
) -> Result<Tf, AnalysisError> {
    let f = load_force(p, kp, kd, feedforward, load_mass)?;
    Ok(f.series(&Tf::from_coeffs(&[1.0], &[0.0, 0.0, load_mass])?)?)
}
