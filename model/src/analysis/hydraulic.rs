//! The hydro-elastic actuator of thesis ch. 4: first-order servo valve (eq. 4.1), piston
//! (eq. 4.2) and spring under PI force control (eq. 4.4). The closed forms use the extend-side
//! area A and the first-order valve, as the thesis does; the optional second-order valve pair
//! enters only the general loop model ([`super::linear`]).
//!
//! Every closed-loop form here is the thesis's equation multiplied through by K_i, so that
//! K_i = 0 gives the proportional-only forms (eqs. 4.22, 4.28) without a division by zero.

use super::AnalysisError;
use super::stability::{Verdict, routh};
use crate::params::{HydraulicParams, non_negative, positive};
use crate::tf::{Poly, Tf};

/// The dimensionless groups of eq. 4.14 (and L = ω_l/ω_o for a load mass, as eq. 3.37).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicGroups {
    /// ω_o = k_s K_sat / A² (eq. 4.13), rad/s.
    pub omega_o: f64,
    /// κ = k_s K K_v / (ω_o A): the scaled loop gain.
    pub kappa: f64,
    /// I = K_i / ω_o: the scaled controller zero.
    pub integral: f64,
    /// V = 1 / (τ_v ω_o): the scaled valve bandwidth.
    pub valve: f64,
    /// L = √(k_s/m_l) / ω_o; `None` without a load mass.
    pub load: Option<f64>,
}

fn checked(p: &HydraulicParams, k: f64, ki: f64) -> Result<f64, AnalysisError> {
    p.validate()?;
    positive("control.kp", k, "> 0 A/N")?;
    non_negative("control.ki", ki, ">= 0 1/s")?;
    Ok(p.spring.nominal_stiffness())
}

/// ω_o = k_s K_sat / A² (eq. 4.13), rad/s, with K_sat = Q_o/P_s (eq. 4.10).
pub fn large_force_bandwidth(p: &HydraulicParams) -> Result<f64, AnalysisError> {
    p.validate()?;
    Ok(p.spring.nominal_stiffness() * p.k_sat() / (p.piston_area * p.piston_area))
}

/// The groups S, I, V, κ of eq. 4.14 for the PI gains `k` (A/N) and `ki` (1/s).
pub fn groups(
    p: &HydraulicParams,
    k: f64,
    ki: f64,
    load_mass: Option<f64>,
) -> Result<HydraulicGroups, AnalysisError> {
    let ks = checked(p, k, ki)?;
    let wo = large_force_bandwidth(p)?;
    let load = match load_mass {
        Some(m) => Some((ks / positive("load.mass", m, "> 0 kg")?).sqrt() / wo),
        None => None,
    };
    Ok(HydraulicGroups {
        omega_o: wo,
        kappa: ks * k * p.valve_flow_gain / (wo * p.piston_area),
        integral: ki / wo,
        valve: 1.0 / (p.valve_time_constant * wo),
        load,
    })
}

/// The common denominator of eqs. 4.7/4.8 times K_i:
/// (A/(k_s K K_v)) s² (τ_v s + 1) + s + K_i.
fn closed_loop_den(p: &HydraulicParams, ks: f64, k: f64, ki: f64) -> Poly {
    let a = p.piston_area / (ks * k * p.valve_flow_gain);
    let tau = p.valve_time_constant;
    Poly::new(&[ki, 1.0, a, a * tau])
}

/// F_l/F_d = (s/K_i + 1) / ((A/(k_s K K_i K_v)) s² (τ_v s + 1) + s/K_i + 1) (eq. 4.7), load
/// fixed; with `ki = 0` it is the P-only form of eq. 4.22.
pub fn closed_loop(p: &HydraulicParams, k: f64, ki: f64) -> Result<Tf, AnalysisError> {
    let ks = checked(p, k, ki)?;
    Ok(Tf::new(
        Poly::new(&[ki, 1.0]),
        closed_loop_den(p, ks, k, ki),
    )?)
}

/// Z = F_l/x_l = −(A/(K K_i K_v)) s² (τ_v s + 1) / (same denominator as eq. 4.7) (eq. 4.8), N/m;
/// with `ki = 0` the P-only impedance of eq. 4.22.
pub fn impedance(p: &HydraulicParams, k: f64, ki: f64) -> Result<Tf, AnalysisError> {
    let ks = checked(p, k, ki)?;
    let b = p.piston_area / (k * p.valve_flow_gain);
    let tau = p.valve_time_constant;
    Ok(Tf::new(
        Poly::new(&[0.0, 0.0, -b, -b * tau]),
        closed_loop_den(p, ks, k, ki),
    )?)
}

/// F_l/F_d = κV(S + I) / ((S + V)S² + κVS + κIV) (eq. 4.15).
pub fn closed_loop_dimensionless(g: &HydraulicGroups) -> Result<Tf, AnalysisError> {
    let (kappa, i, v) = dimensionless(g)?;
    Ok(Tf::new(
        Poly::new(&[kappa * v * i, kappa * v]),
        characteristic(kappa, i, v),
    )?)
}

/// F_l/(k_s x_l) = −(S + V)S² / ((S + V)S² + κVS + κIV) (eq. 4.16).
pub fn impedance_dimensionless(g: &HydraulicGroups) -> Result<Tf, AnalysisError> {
    let (kappa, i, v) = dimensionless(g)?;
    Ok(Tf::new(
        Poly::new(&[0.0, 0.0, -v, -1.0]),
        characteristic(kappa, i, v),
    )?)
}

/// F_l/F_d = 1 / (S²/(κV) + S/κ + 1) (eq. 4.17): P control (I = 0), first-order valve.
pub fn proportional_dimensionless(g: &HydraulicGroups) -> Result<Tf, AnalysisError> {
    let (kappa, _, v) = dimensionless(g)?;
    Ok(Tf::from_coeffs(
        &[1.0],
        &[1.0, 1.0 / kappa, 1.0 / (kappa * v)],
    )?)
}

fn dimensionless(g: &HydraulicGroups) -> Result<(f64, f64, f64), AnalysisError> {
    Ok((
        positive("kappa", g.kappa, "> 0")?,
        non_negative("I", g.integral, ">= 0")?,
        positive("V", g.valve, "> 0")?,
    ))
}

/// S³ + V S² + κV S + κIV, the characteristic polynomial of eq. 4.15 (ascending).
fn characteristic(kappa: f64, i: f64, v: f64) -> Poly {
    Poly::new(&[kappa * i * v, kappa * v, v, 1.0])
}

/// Routh's test of eq. 4.15 (eqs. 4.18–4.19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouthCondition {
    /// The S¹ entry of the array, (κV² − κIV)/V (eq. 4.18); the other entries (1, V, κIV) are
    /// positive.
    pub s1_entry: f64,
    /// V ≥ I, i.e. 1/τ_v ≥ K_i (eq. 4.19), independent of the loop gain κ.
    pub valve_faster_than_zero: bool,
    /// The verdict of the full array: stable when V > I, marginal at V = I (a pole pair on the
    /// imaginary axis: the thesis's "≥" includes this boundary), unstable when V < I.
    pub verdict: Verdict,
}

/// Routh's criterion on eq. 4.15: stable iff V > I (eqs. 4.18–4.19).
pub fn routh_condition(g: &HydraulicGroups) -> Result<RouthCondition, AnalysisError> {
    let (kappa, i, v) = dimensionless(g)?;
    let (_, verdict) = routh(&characteristic(kappa, i, v));
    Ok(RouthCondition {
        s1_entry: (kappa * v * v - kappa * i * v) / v,
        valve_faster_than_zero: v >= i,
        verdict,
    })
}

/// m_eq = A / (K K_i K_v) (eq. 4.21), kg: the mass the impedance looks like at low
/// frequency. Needs an integral term (`ki > 0`); with P control the impedance is a damper.
pub fn equivalent_mass(p: &HydraulicParams, k: f64, ki: f64) -> Result<f64, AnalysisError> {
    checked(p, k, ki)?;
    positive("control.ki", ki, "> 0 1/s (m_eq needs an integral term)")?;
    Ok(p.piston_area / (k * ki * p.valve_flow_gain))
}

/// b_eq = A / (K K_v) (eqs. 4.23, 4.29), N·s/m: the damper of the P-only impedance.
pub fn equivalent_damping(p: &HydraulicParams, k: f64) -> Result<f64, AnalysisError> {
    checked(p, k, 0.0)?;
    Ok(p.piston_area / (k * p.valve_flow_gain))
}

/// F_l,max/(P_s A) = 1 / ((A²/(k_s K_sat)) s + 1) (eq. 4.12), load fixed, linear flow
/// saturation (eq. 4.10).
pub fn envelope(p: &HydraulicParams) -> Result<Tf, AnalysisError> {
    let wo = large_force_bandwidth(p)?;
    Ok(Tf::from_coeffs(&[1.0], &[1.0, 1.0 / wo])?)
}

/// F_l/F_d with a free load mass `m_l`, valve included (eq. 4.25, times K_i):
/// (s + K_i) / ((A/(k_s K K_v)) s²(τ_v s + 1) + s + K_i + (A/(m_l K K_v))(τ_v s + 1)).
/// With `ki = 0` and τ_v → 0 it is eq. 4.28.
pub fn load_force(
    p: &HydraulicParams,
    k: f64,
    ki: f64,
    load_mass: f64,
) -> Result<Tf, AnalysisError> {
    let ks = checked(p, k, ki)?;
    let ml = positive("load.mass", load_mass, "> 0 kg")?;
    let c = p.piston_area / (ml * k * p.valve_flow_gain);
    let tau = p.valve_time_constant;
    let den = closed_loop_den(p, ks, k, ki).add(&Poly::new(&[c, c * tau]));
    Ok(Tf::new(Poly::new(&[ki, 1.0]), den)?)
}

/// F_l/F_d = (s/K_i + 1) / ((m_eq/k_s) s² + s/K_i + (1 + m_eq/m_l)) (eqs. 4.26–4.27): the
/// load-mass force with the valve neglected, in terms of m_eq (eq. 4.21). Needs `ki > 0`.
pub fn load_force_without_valve(
    p: &HydraulicParams,
    k: f64,
    ki: f64,
    load_mass: f64,
) -> Result<Tf, AnalysisError> {
    let meq = equivalent_mass(p, k, ki)?;
    let ml = positive("load.mass", load_mass, "> 0 kg")?;
    let ks = p.spring.nominal_stiffness();
    Ok(Tf::from_coeffs(
        &[1.0, 1.0 / ki],
        &[1.0 + meq / ml, 1.0 / ki, meq / ks],
    )?)
}

/// x_l/F_d = (1/(m_l s²)) · eq. 4.27 (eq. 4.30), m/N.
pub fn load_motion(
    p: &HydraulicParams,
    k: f64,
    ki: f64,
    load_mass: f64,
) -> Result<Tf, AnalysisError> {
    let f = load_force_without_valve(p, k, ki, load_mass)?;
    Ok(f.series(&Tf::from_coeffs(&[1.0], &[0.0, 0.0, load_mass])?)?)
}
