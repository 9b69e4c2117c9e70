//! The analysis half of sea-model checked against D. W. Robinson's thesis (MIT, 2000) and
//! its parts checked against each other. Every tolerance carries its reason.

use sea_model::analysis::{
    self, ContinuousLoop, Filters, FrequencyGrid, Verdict, bandwidth_3db, em, hydraulic, minimal,
    stability,
};
use sea_model::design::{
    DesignError, EmRule, ImpedanceLimit, SpringBound, SpringRequirements, Targets, design_em_pd,
    design_gains, design_hydraulic_pi, impedance_with_designed_gains, select_spring,
};
use sea_model::discrete::{DiscreteLoop, RateRequirement, predict, required_loop_rate};
use sea_model::params::{
    Actuator, Controller, EmParams, FlowSaturation, HydraulicParams, Load, Spring,
    VelocitySourceParams,
};
use sea_model::tf::{Complex, FrequencyResponse, Tf};
use std::f64::consts::TAU;

// Unit conversions, used once here (the thesis quotes the hydraulic prototype in lb and in).
const LBF: f64 = 4.448_221_615_260_5; // N
const INCH: f64 = 0.0254; // m
const PSI: f64 = LBF / (INCH * INCH); // Pa

/// The EM prototype of table 5.1.
fn em_prototype() -> EmParams {
    EmParams {
        spring: Spring::Linear { stiffness: 286e3 }, // 286 kN/m
        motor_mass: 128.0,                           // kg, "Dynamic Mass m_m"
        damping: 2500.0,                             // N·s/m, b_m
        force_limit: 1350.0,                         // N, max force
        velocity_limit: 0.25,                        // m/s, max speed
        coulomb_friction: 0.0,
        static_friction: 4.0, // N: the minimum resolvable force of table 5.1
    }
}

/// The hydro-elastic prototype: table 4.2 for the saturation parameters, and K_v, τ_v derived
/// from the dimensionless groups κ, V of fig. 4-5 at frequency `omega_o` with K = `k`.
fn hydro_prototype(kappa: f64, valve: f64, omega_o: f64, k: f64) -> HydraulicParams {
    let ks = 1600.0 * LBF / INCH; // 1600 lb/in (table 4.2) = 280.2 kN/m
    let area = 0.2 * INCH * INCH; // 0.2 in² (table 4.2) = 1.29 cm²
    HydraulicParams {
        spring: Spring::Linear { stiffness: ks },
        piston_area: area,
        piston_area_retract: Some(0.15 * INCH * INCH), // 0.15 in² (fig. 4-10)
        // κ = k_s K K_v / (ω_o A) (eq. 4.14) → K_v = κ ω_o A / (k_s K).
        valve_flow_gain: kappa * omega_o * area / (ks * k),
        // V = 1/(τ_v ω_o) (eq. 4.14) → τ_v = 1/(V ω_o).
        valve_time_constant: 1.0 / (valve * omega_o),
        valve_second_order: None,
        supply_pressure: 3000.0 * PSI,           // 3000 psi (table 4.2)
        max_flow: 12.0 * INCH * INCH * INCH,     // 12 in³/s (table 4.2)
        flow_saturation: FlowSaturation::Linear, // eq. 4.10
        current_limit: 0.01,
        static_friction: 0.0,
        coulomb_friction: 0.0,
        stroke: None,
    }
}

fn minimal_example() -> VelocitySourceParams {
    VelocitySourceParams::new(Spring::Linear { stiffness: 100e3 }, 1.0, 1000.0, 1.0).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

fn grid() -> FrequencyGrid {
    FrequencyGrid::log(0.1, 1e5, 400).unwrap()
}

#[test]
fn em_omega_o_is_7_5_hz_from_table_5_1() {
    let wo = em::large_force_bandwidth(&em_prototype()).unwrap();
    let f = wo / TAU;
    // Table 5.1 gives ω_o = 7.5 Hz to two significant figures: |f − 7.5| ≤ 0.05 Hz.
    assert!((f - 7.5).abs() <= 0.05, "ω_o = {f} Hz");
    // κ = 4 in table 5.1 with ω_c = 30 Hz: K_p = 16 gives ω_c = 4 ω_o (eq. 5.10), which must be
    // 30 Hz to the table's two figures.
    let wc = em::natural_frequency(&em_prototype(), 16.0).unwrap();
    assert!((wc / TAU - 30.0).abs() <= 0.5, "ω_c = {} Hz", wc / TAU);
}

#[test]
fn em_table_5_1_damping_is_consistent_with_b_m_not_with_b_0_1() {
    // Table 5.1 lists b_m = 2500 N·s/m, ζ = 0.2 and B = 0.1. Eq. 5.11 gives
    // B = b_m ω_o / k_s = 0.41 and eq. 5.19 ζ = B/2 = 0.21: b_m and ζ agree (both were
    // measured from the open-loop response, fig. 5-15), B = 0.1 does not — it is the
    // illustrative value of fig. 5-8. We trust b_m and ζ and test those.
    let p = em_prototype();
    let g = em::groups(&p, 16.0, 0.0, None).unwrap();
    assert!((g.damping - 0.413).abs() < 0.001, "B = {}", g.damping);
    // ζ = 0.2 is given to one significant figure: |ζ − 0.2| < 0.05.
    assert!((g.damping / 2.0 - 0.2).abs() < 0.05);
    assert!(
        (g.damping - 0.1).abs() > 0.3,
        "B = 0.1 is not what b_m gives"
    );
    // The open-loop poles of eq. 5.6 have |p| = ω_o and damping B/2 (eq. 5.19), to rounding.
    let poles = em::open_loop(&p).unwrap().poles().unwrap();
    for pole in poles {
        assert!(rel(pole.norm(), g.omega_o) < 1e-12);
        assert!((-pole.re / pole.norm() - g.damping / 2.0).abs() < 1e-12);
    }
}

#[test]
fn hydro_omega_o_is_160_rad_s_from_table_4_2() {
    let p = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let wo = hydraulic::large_force_bandwidth(&p).unwrap();
    // k_s Q_o / (P_s A²) with table 4.2's 1600 lb/in, 12 in³/s, 3000 psi, 0.2 in² is exactly
    // 160 rad/s in any consistent units: the conversions cancel, only float rounding remains.
    assert!(rel(wo, 160.0) < 1e-12, "ω_o = {wo}");
    // "= 25 Hz" (§4.4.3): 25.46 Hz, the thesis rounds to two figures: within 0.5 Hz.
    assert!((wo / TAU - 25.0).abs() < 0.5);
}

#[test]
fn hydro_equivalent_mass_is_20_kg_with_the_fig_4_5_groups() {
    // Fig. 4-5: ω_o = 152 rad/s, κ = 2, I = 0.3, V = 4.4; K = 3 (fig. 4-12). K_v and τ_v follow
    // from κ and V (eq. 4.14), K_i = I ω_o. (Table 4.2's parameters give ω_o = 160 rad/s by
    // eq. 4.13 — the thesis quotes both — so relative to 160 these K_v, τ_v, K_i make κ = 1.9,
    // V = 4.18, I = 0.285; the groups of fig. 4-5 are relative to its own 152 rad/s.)
    let wo = 152.0;
    let p = hydro_prototype(2.0, 4.4, wo, 3.0);
    let ki = 0.3 * wo;
    let meq = hydraulic::equivalent_mass(&p, 3.0, ki).unwrap();
    // §4.4.3: "m_eq = A/(K K_i K_v) = 20 kg". The groups are given to one or two significant
    // figures (κ = 2, I = 0.3), so m_eq = k_s/(κ I ω_o²) is known to ~5 %: allow 5 %.
    assert!(rel(meq, 20.0) < 0.05, "m_eq = {meq} kg");
    // With table 4.2's ω_o = 160 rad/s and fig. 4-12's K_i = 50 instead, m_eq = k_s/(κ ω_o K_i)
    // = 17.5 kg: the thesis quotes ω_o as 150, 152 and 160 rad/s and rounds κ, so 15 %.
    let p160 = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let meq160 = hydraulic::equivalent_mass(&p160, 3.0, 50.0).unwrap();
    assert!(rel(meq160, 20.0) < 0.15, "m_eq = {meq160} kg");
    // And the low-frequency impedance really is m_eq s² (eq. 4.20): at ω = 0.01 ω_o,
    // |Z| / (m_eq ω²) = 1 to O((ω/ω_o)/I) ≈ 3 %.
    let z = hydraulic::impedance(&p, 3.0, ki).unwrap();
    let w = 0.01 * wo;
    assert!(rel(z.at(w).norm() / (meq * w * w), 1.0) < 0.04);
}

#[test]
fn hydro_force_ratio_with_the_18_kg_mass_is_1_over_1_plus_meq_over_ml() {
    // Fig. 4-17: 18 kg load, m_eq = 20 kg; eq. 4.27 at low frequency → 1/(1 + m_eq/m_l).
    let wo = 152.0;
    let p = hydro_prototype(2.0, 4.4, wo, 3.0);
    let ki = 0.3 * wo;
    let full = hydraulic::load_force(&p, 3.0, ki, 18.0).unwrap(); // eq. 4.25, valve included
    let thesis = 1.0 / (1.0 + 20.0 / 18.0); // 0.474 with the thesis's rounded 20 kg and 18 kg
    // Our m_eq is within 2 % of 20 kg (previous test), which moves the ratio by < 1.1 %.
    assert!(
        rel(full.dc_gain(), thesis) < 0.011,
        "ratio {}",
        full.dc_gain()
    );
    // The valve-free form eq. 4.27 has the same steady state exactly (the valve only adds
    // dynamics): same value to rounding.
    let no_valve = hydraulic::load_force_without_valve(&p, 3.0, ki, 18.0).unwrap();
    assert!(rel(no_valve.dc_gain(), full.dc_gain()) < 1e-12);
    // At fig. 4-17's lowest test frequency, 2 Hz, the magnitude is still within 10 % of the
    // steady-state ratio (the response only rises towards the closed-loop bandwidth).
    let at_2hz = full.at(2.0 * TAU).norm();
    assert!(
        rel(at_2hz, full.dc_gain()) < 0.1,
        "|F_l/F_d|(2 Hz) = {at_2hz}"
    );
    // P control alone: the impedance is a damper b_eq = A/(K K_v) at low frequency (eqs. 4.23,
    // 4.29): at ω = 0.01 ω_o, |Z|/(b_eq ω) = 1 to O(ω/ω_c) ≈ 0.5 %: allow 1 %.
    let beq = hydraulic::equivalent_damping(&p, 3.0).unwrap();
    let zp = hydraulic::impedance(&p, 3.0, 0.0).unwrap();
    let w = 0.01 * wo;
    assert!(rel(zp.at(w).norm() / (beq * w), 1.0) < 0.01);
    // And the load force at low frequency vanishes (free zero, eq. 4.28): the thesis's
    // "dramatically decreases low frequency force magnitude".
    let p_only = hydraulic::load_force(&p, 3.0, 0.0, 18.0).unwrap();
    assert!(p_only.dc_gain().abs() < 1e-15);
    assert!(p_only.at(2.0 * TAU).norm() < 0.5 * at_2hz);
}

#[test]
fn routh_stable_iff_v_at_least_i() {
    // Eqs. 4.18–4.19: stable iff V ≥ I, whatever κ. Check both sides and the boundary, and that
    // Routh agrees with the poles of eq. 4.15.
    for kappa in [0.1, 2.0, 100.0] {
        for (v, i, expect) in [
            (4.4, 0.3, Verdict::Stable),
            (0.25, 0.3, Verdict::Unstable(2)),
            (0.3, 0.3, Verdict::Marginal),
        ] {
            let g = hydraulic::HydraulicGroups {
                omega_o: 1.0,
                kappa,
                integral: i,
                valve: v,
                load: None,
            };
            let r = hydraulic::routh_condition(&g).unwrap();
            assert_eq!(r.verdict, expect, "κ={kappa} V={v} I={i}");
            assert_eq!(r.valve_faster_than_zero, v >= i);
            assert_eq!(r.s1_entry > 0.0, v > i);
            let t = hydraulic::closed_loop_dimensionless(&g).unwrap();
            let (_, by_poles) = stability::poles_verdict(t.den()).unwrap();
            if expect == Verdict::Marginal {
                // Poles ±j√(κV) on the axis: the root finder puts them within rounding of it.
                let max_re = t.poles().unwrap().iter().fold(f64::MIN, |m, p| m.max(p.re));
                assert!(max_re.abs() < 1e-9 * (kappa * v).sqrt(), "{max_re}");
            } else {
                assert_eq!(by_poles, expect);
            }
        }
    }
}

#[test]
fn stiction_residual_is_fs_over_kp_plus_1() {
    // Eq. 5.28 F_e = F_s/(K_p + 1); fig. 5-10 and §5.2.4: with K_p = 25 "the apparent stiction
    // is reduced to 5 % of its original value" (1/26 = 3.8 %; the thesis rounds up, so ≤ 5 %),
    // and eq. 5.29 (1/K_p) differs from 5.28 "very little" — by 1/K_p relative, 4 %.
    let fs = 10.0;
    let fe = em::stiction_residual(fs, 25.0).unwrap();
    assert!((fe - fs / 26.0).abs() < 1e-15);
    assert!(fe / fs <= 0.05);
    let approx = em::stiction_residual_approx(fs, 25.0).unwrap();
    assert!(rel(approx, fe) < 0.041);
    // The stuck band (eq. 5.26 with the static PD law): with feedforward centred on F_d, width
    // 2 F_s/(K_p + 1); without, centred on K_p F_d/(K_p + 1).
    let (lo, hi) = em::stiction_band(100.0, fs, 25.0, true).unwrap();
    assert!((lo - (100.0 - fe)).abs() < 1e-12 && (hi - (100.0 + fe)).abs() < 1e-12);
    let (lo, hi) = em::stiction_band(100.0, fs, 25.0, false).unwrap();
    assert!(((lo + hi) / 2.0 - 2500.0 / 26.0).abs() < 1e-12);
    // Inside the band the mass stays stuck: |F_m − F_l| ≤ F_s at both edges (equality).
    let fm = |fl: f64| 25.0 * (100.0 - fl);
    assert!(((fm(lo) - lo).abs() - fs).abs() < 1e-9);
    assert!(((fm(hi) - hi).abs() - fs).abs() < 1e-9);
    assert!(em::stiction_residual(-1.0, 25.0).is_err());
}

fn targets(wc: f64, zeta: f64, rule: EmRule) -> Targets {
    Targets {
        natural_frequency: wc,
        damping_ratio: zeta,
        integral_zero: None,
        feedforward: false,
        em_rule: rule,
    }
}

/// Natural frequency and damping ratio of a pole pair (complex or real):
/// s² + 2ζω_n s + ω_n² = (s − p₁)(s − p₂), so ω_n² = p₁p₂ and 2ζω_n = −(p₁ + p₂).
fn wn_zeta(poles: &[Complex<f64>]) -> (f64, f64) {
    assert_eq!(poles.len(), 2);
    let wn = (poles[0] * poles[1]).re.sqrt();
    (wn, -(poles[0] + poles[1]).re / (2.0 * wn))
}

#[test]
fn designed_em_gains_give_the_requested_omega_c_and_zeta_c() {
    let p = em_prototype();
    let wo = em::large_force_bandwidth(&p).unwrap();
    // §5.4.3: ω_c = 30 Hz, ζ = 0.707; and a lightly damped and an overdamped case.
    for (wc, zeta) in [(30.0 * TAU, 0.707), (30.0 * TAU, 0.3), (100.0, 1.5)] {
        // Thesis rule (eq. 5.22–5.23) is exact for eq. 5.13 (κ² = K_p).
        let d = design_em_pd(&p, &targets(wc, zeta, EmRule::Thesis)).unwrap();
        let Controller::PD { kp, kd, .. } = d.controller else {
            panic!("not PD")
        };
        let g = em::groups(&p, kp, kd, None).unwrap();
        let poles = em::closed_loop_dimensionless(&g).unwrap().poles().unwrap();
        let (wn, z) = wn_zeta(&poles);
        // Roots of a quadratic with O(1–100) coefficients: rounding ~1e-15, allow 1e-9.
        assert!(rel(wn * wo, wc) < 1e-9, "ω_n {} vs {wc}", wn * wo);
        assert!((z - zeta).abs() < 1e-9, "ζ {z} vs {zeta}");
        // The exact rule does the same for the dimensional eq. 5.7 (with its K_p + 1).
        let d = design_em_pd(&p, &targets(wc, zeta, EmRule::Exact)).unwrap();
        let Controller::PD { kp, kd, .. } = d.controller else {
            panic!("not PD")
        };
        let poles = em::closed_loop(&p, kp, kd, false).unwrap().poles().unwrap();
        let (wn, z) = wn_zeta(&poles);
        assert!(rel(wn, wc) < 1e-9 && (z - zeta).abs() < 1e-9, "{wn} {z}");
    }
    // κ = 4 (table 5.1) ⇔ K_p = 16 with the thesis rule at ω_c = 4 ω_o.
    let d = design_em_pd(&p, &targets(4.0 * wo, 0.7, EmRule::Thesis)).unwrap();
    let Controller::PD { kp, .. } = d.controller else {
        panic!("not PD")
    };
    assert!((kp - 16.0).abs() < 1e-12);
    // Too little damping asked for: the motor's own b_m already gives more.
    let e = design_em_pd(&p, &targets(30.0 * TAU, 0.01, EmRule::Thesis)).unwrap_err();
    assert!(matches!(e, DesignError::DampingUnreachable { minimum } if minimum > 0.01));
}

#[test]
fn designed_p_and_pi_gains_give_the_requested_natural_frequency() {
    // Minimal model: eq. 3.13, the pole of eq. 3.12 is at ω_c.
    let vs = minimal_example();
    let d = design_gains(
        &Actuator::VelocitySource(vs.clone()),
        &targets(50.0, 0.7, EmRule::Thesis),
    )
    .unwrap();
    let Controller::P { k } = d.controller else {
        panic!("not P")
    };
    let pole = minimal::closed_loop(&vs, k).unwrap().poles().unwrap()[0];
    assert!(rel(-pole.re, 50.0) < 1e-12);
    // Hydraulic: eq. 4.17's natural frequency ω_o √(κV) is ω_c, its damping 1/(2 ω_c τ_v).
    let hp = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let wc = 300.0;
    let d = design_hydraulic_pi(&hp, &targets(wc, 0.5, EmRule::Thesis)).unwrap();
    let Controller::PI { k, ki } = d.controller else {
        panic!("not PI")
    };
    let g = hydraulic::groups(&hp, k, ki, None).unwrap();
    let (wn, z) = wn_zeta(
        &hydraulic::proportional_dimensionless(&g)
            .unwrap()
            .poles()
            .unwrap(),
    );
    assert!(rel(wn * g.omega_o, wc) < 1e-9);
    assert!((z - 1.0 / (2.0 * wc * hp.valve_time_constant)).abs() < 1e-9);
    assert!(hydraulic::routh_condition(&g).unwrap().verdict.is_stable());
    // The valve cannot damp a loop that fast: ζ = 1/(2 ω_c τ_v) < 0.5 → refused.
    let e = design_hydraulic_pi(&hp, &targets(2000.0, 0.5, EmRule::Thesis)).unwrap_err();
    assert!(matches!(e, DesignError::ValveTooSlow { maximum } if maximum < 2000.0));
}

/// The loop built from its parts equals the thesis's closed forms (filters off).
#[test]
fn assembled_loop_equals_the_closed_forms() {
    let none = Filters::default();
    let check = |a: &Tf, b: &Tf| {
        for &w in grid().omegas().iter().step_by(7) {
            let (x, y) = (a.at(w), b.at(w));
            // Same rational function built two ways: rounding only.
            assert!(
                (x - y).norm() <= 1e-9 * y.norm().max(1e-300),
                "ω={w}: {x} vs {y}"
            );
        }
    };
    let vs = minimal_example();
    let l = ContinuousLoop::new(
        &Actuator::VelocitySource(vs.clone()),
        &Controller::P { k: 1e-3 },
        &none,
    )
    .unwrap();
    check(
        &l.force_response().unwrap(),
        &minimal::closed_loop(&vs, 1e-3).unwrap(),
    ); // eq. 3.12
    check(
        &l.impedance().unwrap(),
        &minimal::impedance(&vs, 1e-3).unwrap(),
    ); // eq. 3.22
    let hp = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    for ki in [0.0, 48.0] {
        let c = Controller::PI { k: 3.0, ki };
        let l = ContinuousLoop::new(&Actuator::Hydraulic(hp.clone()), &c, &none).unwrap();
        check(
            &l.force_response().unwrap(),
            &hydraulic::closed_loop(&hp, 3.0, ki).unwrap(),
        ); // 4.7
        check(
            &l.impedance().unwrap(),
            &hydraulic::impedance(&hp, 3.0, ki).unwrap(),
        ); // 4.8
    }
    let ep = em_prototype();
    for ff in [false, true] {
        let c = Controller::PD {
            kp: 16.0,
            kd: 0.01,
            feedforward: ff,
        };
        let l = ContinuousLoop::new(&Actuator::Em(ep.clone()), &c, &none).unwrap();
        check(
            &l.force_response().unwrap(),
            &em::closed_loop(&ep, 16.0, 0.01, ff).unwrap(),
        ); // 5.7
        check(
            &l.impedance().unwrap(),
            &em::impedance(&ep, 16.0, 0.01).unwrap(),
        ); // 5.8
    }
}

/// The dimensionless forms equal the dimensional ones at s = S ω_o.
#[test]
fn dimensionless_forms_match_the_dimensional_ones() {
    let hp = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let g = hydraulic::groups(&hp, 3.0, 48.0, None).unwrap();
    let (t, td) = (
        hydraulic::closed_loop(&hp, 3.0, 48.0).unwrap(),
        hydraulic::closed_loop_dimensionless(&g).unwrap(),
    );
    let (z, zd) = (
        hydraulic::impedance(&hp, 3.0, 48.0).unwrap(),
        hydraulic::impedance_dimensionless(&g).unwrap(),
    );
    let ks = hp.spring.nominal_stiffness();
    for s in [0.05, 0.5, 1.0, 3.0, 30.0] {
        // Eqs. 4.15–4.16 are exact rewritings of 4.7–4.8: rounding only.
        assert!((t.at(s * g.omega_o) - td.at(s)).norm() < 1e-12);
        assert!((z.at(s * g.omega_o) / ks - zd.at(s)).norm() < 1e-12);
    }
    // EM: eqs. 5.13–5.14 use κ² = K_p for K_p + 1, so they differ from 5.7–5.8 by O(1/K_p).
    let ep = em_prototype();
    let kp = 100.0;
    let g = em::groups(&ep, kp, 0.005, None).unwrap();
    let (t, td) = (
        em::closed_loop(&ep, kp, 0.005, false).unwrap(),
        em::closed_loop_dimensionless(&g).unwrap(),
    );
    for s in [0.05, 0.5, 1.0, 3.0] {
        let (a, b) = (t.at(s * g.omega_o), td.at(s));
        assert!(
            (a - b).norm() < 2.0 / kp * b.norm().max(1.0),
            "S={s}: {a} {b}"
        );
    }
    // Minimal model: eq. 3.38 and 3.41 are exact.
    let vs = minimal_example();
    let g = minimal::groups(&vs, 2e-3, Some(5.0)).unwrap();
    let t = minimal::load_force(&vs, 2e-3, 5.0).unwrap();
    let td = minimal::load_force_dimensionless(&g).unwrap();
    for s in [0.05, 0.5, 1.0, 3.0] {
        assert!((t.at(s * g.omega_o) - td.at(s)).norm() < 1e-12);
    }
    // EM load force: with b_m = 0 the generalised form is eq. 5.31, and eq. 5.32 is its
    // dimensionless form up to K_p + 1 ≃ K_p.
    let mut ep0 = em_prototype();
    ep0.damping = 0.0;
    let g = em::groups(&ep0, kp, 0.005, Some(128.0)).unwrap();
    let t = em::load_force(&ep0, kp, 0.005, false, 128.0).unwrap();
    let td = em::load_force_dimensionless(&g).unwrap();
    for s in [0.05, 0.5, 1.0, 3.0] {
        let (a, b) = (t.at(s * g.omega_o), td.at(s));
        assert!(
            (a - b).norm() < 2.0 / kp * b.norm().max(1.0),
            "S={s}: {a} {b}"
        );
    }
}

#[test]
fn em_closed_loop_bandwidth_near_the_measured_35_hz() {
    // §5.4.3: ω_c = 30 Hz, ζ = 0.707 designed; measured −3 dB at 35 Hz (fig. 5-17), above ω_c
    // because the controller zero K_p/K_d lifts the response ("apparent resonance"). The model
    // (eq. 5.7, thesis rule) agrees that the −3 dB point lies above ω_c but puts it at ~62 Hz:
    // the zero sits at ω_o κ²/Γ ≈ 23 Hz, below ω_c. The measured loop had sensor filters and
    // amplifier dynamics the model lacks, and the thesis does not give its K_d, so only the
    // side of ω_c and an upper bound of twice the measurement are asserted.
    let p = em_prototype();
    let d = design_em_pd(&p, &targets(30.0 * TAU, 0.707, EmRule::Thesis)).unwrap();
    let Controller::PD { kp, kd, .. } = d.controller else {
        panic!("not PD")
    };
    let t = em::closed_loop(&p, kp, kd, false).unwrap();
    let bw = bandwidth_3db(&t, &grid()).unwrap() / TAU;
    assert!(bw > 30.0 && bw < 2.0 * 35.0, "−3 dB at {bw} Hz");
}

fn em_loop() -> (Actuator, Controller, Filters) {
    let p = em_prototype();
    let d = design_em_pd(&p, &targets(30.0 * TAU, 0.707, EmRule::Thesis)).unwrap();
    let f = Filters {
        sensor_lowpass_hz: 500.0,
        derivative_filter_hz: 200.0,
    };
    (Actuator::Em(p), d.controller, f)
}

#[test]
fn discrete_prediction_converges_to_the_continuous_one() {
    let hp = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let cases = [
        em_loop(),
        (
            Actuator::Hydraulic(hp),
            Controller::PI { k: 3.0, ki: 48.0 },
            Filters::default(),
        ),
        (
            Actuator::VelocitySource(minimal_example()),
            Controller::P { k: 2e-3 },
            Filters {
                sensor_lowpass_hz: 300.0,
                derivative_filter_hz: 0.0,
            },
        ),
    ];
    for (a, c, f) in &cases {
        let cont = ContinuousLoop::new(a, c, f)
            .unwrap()
            .force_response()
            .unwrap();
        let w = 10.0 * TAU; // 10 Hz
        let target = cont.at(w);
        let mut last = f64::INFINITY;
        for rate in [1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0, 50_000.0] {
            let d = DiscreteLoop::new(a, c, f, 1.0 / rate).unwrap();
            assert!(
                d.stability().unwrap().is_stable(),
                "{rate} Hz: {:?}",
                d.poles()
            );
            let err = (d.force_response().at(w) - target).norm() / target.norm();
            // The error is the delay and hold plus the backward-Euler filters: O(T), so it must
            // fall at every halving of T (strictly decreasing).
            assert!(err < last, "{rate} Hz: {err} !< {last}");
            last = err;
            if rate == 10_000.0 {
                // At 10 kHz the phase lag at 10 Hz is ~1.5 T ω = 0.5°: below 1 %.
                assert!(err < 0.01, "{rate} Hz: {err}");
            }
        }
        // At DC the sampled loop has the continuous steady-state gain exactly (ZOH is exact at
        // DC and the filters have unit DC gain): rounding only.
        let d = DiscreteLoop::new(a, c, f, 1e-3).unwrap();
        assert!((d.force_response().at(0.0) - cont.at(0.0)).norm() < 1e-9);
    }
}

#[test]
fn em_prototype_design_is_unstable_at_400_hz() {
    // Past the thesis: the 30 Hz, ζ = 0.707 design with a 200 Hz derivative filter needs more
    // than 400 Hz (the boundary lies between 450 and 500 Hz). At 400 Hz the command delay and
    // hold (~1.5 T ≈ 3.75 ms) cost more phase than the loop has at its ~40 Hz crossover; at
    // 1 kHz it is stable.
    let (a, c, f) = em_loop();
    let slow = DiscreteLoop::new(&a, &c, &f, 1.0 / 400.0).unwrap();
    assert!(matches!(slow.stability().unwrap(), Verdict::Unstable(_)));
    let fast = DiscreteLoop::new(&a, &c, &f, 1.0 / 1000.0).unwrap();
    assert!(fast.stability().unwrap().is_stable());
}

#[test]
fn discrete_loop_loses_phase_margin_to_the_delay() {
    let (a, c, f) = em_loop();
    let cont = ContinuousLoop::new(&a, &c, &f).unwrap();
    let mc = analysis::margins(&cont.loop_gain().unwrap(), &grid());
    let pm_c = mc.phase_margin_deg.unwrap();
    let wc = mc.gain_crossover.unwrap();
    let rate = 1000.0;
    let p = predict(&a, &c, &f, 1.0 / rate, &grid()).unwrap();
    let pm_d = p.margins.phase_margin_deg.unwrap();
    // One period of command delay plus the hold's half period cost ≈ 1.5 T ω_gc of phase
    // (the crossover moves a little and the filters are backward Euler): within 30 %.
    let expected = 1.5 / rate * wc * 180.0 / std::f64::consts::PI;
    assert!(
        rel(pm_c - pm_d, expected) < 0.3,
        "lost {} vs {expected}",
        pm_c - pm_d
    );
}

#[test]
fn required_loop_rate_is_the_smallest_that_meets_the_requirement() {
    let (a, c, f) = em_loop();
    let req = RateRequirement {
        max_bandwidth_change: 0.05,
        max_phase_margin_loss_deg: 5.0,
    };
    let advice = required_loop_rate(&a, &c, &f, &req, &grid(), 100_000.0).unwrap();
    let bw_c = advice.continuous_bandwidth;
    let pm_c = advice.continuous_phase_margin_deg.unwrap();
    let meets = |rate: f64| {
        let p = predict(&a, &c, &f, 1.0 / rate, &grid()).unwrap();
        p.stability.is_stable()
            && p.bandwidth_3db.is_some_and(|bw| rel(bw, bw_c) <= 0.05)
            && p.margins
                .phase_margin_deg
                .is_some_and(|pm| pm >= pm_c - 5.0)
    };
    assert!(meets(advice.rate_hz));
    // 1 % below it fails (the search bisects to 0.5 %).
    assert!(!meets(advice.rate_hz * 0.99), "{} Hz", advice.rate_hz);
    // An impossible requirement is a typed error, not a huge number.
    let strict = RateRequirement {
        max_bandwidth_change: 1e-9,
        max_phase_margin_loss_deg: 1e-9,
    };
    assert!(required_loop_rate(&a, &c, &f, &strict, &grid(), 20_000.0).is_err());
}

#[test]
fn spring_selection_bounds_and_recommendation() {
    let p = em_prototype();
    let a = Actuator::Em(p.clone());
    let t = targets(30.0 * TAU, 0.707, EmRule::Exact);
    let w = 10.0 * TAU;
    let wo = 7.0 * TAU;
    // Lower bound from eq. 5.9: k_s ≥ ω_o² m_m.
    let zmax = 50_000.0;
    let req = SpringRequirements {
        large_force_bandwidth: wo,
        max_impedance: Some(ImpedanceLimit {
            frequency: w,
            magnitude: zmax,
        }),
        targets: t,
    };
    match select_spring(&a, &req) {
        Ok(r) => {
            assert!(rel(r.lower, wo * wo * p.motor_mass) < 1e-12);
            let u = r.upper.unwrap();
            assert_eq!(r.upper_bound, Some(SpringBound::Impedance));
            // At the upper bound the impedance is exactly the limit (fixed point converged).
            let z = impedance_with_designed_gains(&a, u, &t, w).unwrap();
            assert!(rel(z, zmax) < 1e-9, "{z}");
            assert!(r.recommended > r.lower && r.recommended < u);
            assert!(rel(r.recommended, (r.lower * u).sqrt()) < 1e-12);
            assert!(r.impedance_at_recommended.unwrap() < zmax);
        }
        Err(e) => panic!("{e}"),
    }
    // Ask for too low an impedance: no spring, and the error says which bounds clash.
    let req = SpringRequirements {
        max_impedance: Some(ImpedanceLimit {
            frequency: w,
            magnitude: 10.0,
        }),
        ..req
    };
    match select_spring(&a, &req) {
        Err(DesignError::NoAdmissibleSpring {
            lower,
            upper,
            upper_bound,
        }) => {
            assert!(lower > upper);
            assert_eq!(upper_bound, SpringBound::Impedance);
        }
        other => panic!("expected no spring, got {other:?}"),
    }
    // Hydraulic, eq. 4.13: k_s ≥ ω_o A²/K_sat; the impedance bound is linear in k_s.
    let hp = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let ha = Actuator::Hydraulic(hp.clone());
    let ht = Targets {
        integral_zero: Some(40.0),
        ..targets(300.0, 0.5, EmRule::Thesis)
    };
    let req = SpringRequirements {
        large_force_bandwidth: 100.0,
        max_impedance: Some(ImpedanceLimit {
            frequency: 20.0,
            magnitude: 20_000.0,
        }),
        targets: ht,
    };
    let r = select_spring(&ha, &req).unwrap();
    assert!(rel(r.lower, 100.0 * hp.piston_area.powi(2) / hp.k_sat()) < 1e-12);
    let z = impedance_with_designed_gains(&ha, r.upper.unwrap(), &ht, 20.0).unwrap();
    assert!(rel(z, 20_000.0) < 1e-9);
}

#[test]
fn analyze_reports_the_em_prototype() {
    let (a, c, f) = em_loop();
    let r = analysis::analyze(&a, &c, &Load::FreeMass { mass: 128.0 }, &f, &grid()).unwrap();
    assert!(r.stability.is_stable());
    // m_eq = m_m/K_p (eq. 5.25) with K_p = (ω_c/ω_o)².
    let Controller::PD { kp, .. } = c else {
        panic!("not PD")
    };
    assert!(rel(r.equivalent_mass.unwrap(), 128.0 / kp) < 1e-12);
    // Residual of table 5.1's 4 N minimum force read as static friction (eq. 5.28).
    assert!(rel(r.stiction_residual.unwrap(), 4.0 / (kp + 1.0)) < 1e-12);
    assert!(r.load_force.is_some() && r.bandwidth_3db.is_some());
    assert!(r.margins.phase_margin_deg.unwrap() > 30.0);
    // Bad input is a typed error naming the field, never a NaN in the report.
    let mut bad = em_prototype();
    bad.motor_mass = -1.0;
    let e = analysis::analyze(&Actuator::Em(bad), &c, &Load::Fixed, &f, &grid()).unwrap_err();
    assert!(e.to_string().contains("motor_mass"), "{e}");
    let e = analysis::analyze(&a, &Controller::P { k: 1.0 }, &Load::Fixed, &f, &grid());
    assert!(e.is_err());
}

// ---- The analysis against the simulation half (sea_model::plant, sea_model::sim) ----

use sea_model::params::ValveSecondOrder;
use sea_model::plant::{INPUT_COMMAND, INPUT_LOAD, OUTPUT_SPRING_FORCE, Plant};
use sea_model::sim::Simulator;

fn all_kinds() -> Vec<(Actuator, Controller)> {
    let mut pair = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    pair.valve_second_order = Some(ValveSecondOrder {
        natural_frequency: 800.0 * TAU,
        damping_ratio: 0.5,
    });
    vec![
        (
            Actuator::VelocitySource(minimal_example()),
            Controller::P { k: 2e-3 },
        ),
        (
            Actuator::Hydraulic(hydro_prototype(2.0, 4.4, 160.0, 3.0)),
            Controller::PI { k: 3.0, ki: 48.0 },
        ),
        (
            Actuator::Hydraulic(pair),
            Controller::PI { k: 3.0, ki: 48.0 },
        ),
        (
            Actuator::Em(em_prototype()),
            Controller::PD {
                kp: 16.0,
                kd: 0.05,
                feedforward: false,
            },
        ),
    ]
}

#[test]
fn simulated_plant_linearisation_equals_the_analysis_plant() {
    // The simulation half builds its plants independently (state space from eqs. 3.5, 4.1–4.2,
    // 5.2); linearised at rest they must be the transfer functions the analysis uses
    // (eqs. 3.9, 4.5, 5.4, 5.6). Same linear system two ways: rounding only, 1e-9.
    for (a, c) in all_kinds() {
        let l = ContinuousLoop::new(&a, &c, &Filters::default()).unwrap();
        let fixed = Plant::new(a.clone(), Load::Fixed).unwrap().linearise();
        let moving = Plant::new(a.clone(), Load::Prescribed).unwrap().linearise();
        let zp = l.plant_impedance().unwrap();
        for &w in grid().omegas().iter().step_by(11) {
            let g = fixed
                .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, w)
                .unwrap();
            let p = l.plant.at(w);
            assert!((g - p).norm() <= 1e-9 * p.norm(), "{a:?} ω={w}: {g} vs {p}");
            // F_l = P u − Z_p x_l: the load column is −Z_p.
            let gz = moving
                .frequency_response(INPUT_LOAD, OUTPUT_SPRING_FORCE, w)
                .unwrap();
            let z = -zp.at(w);
            assert!((gz - z).norm() <= 1e-9 * z.norm(), "ω={w}: {gz} vs {z}");
        }
    }
}

#[test]
fn mass_load_closed_forms_equal_the_simulated_plant_under_the_controller() {
    // Eqs. 3.31, 4.25 and 5.31 (generalised to b_m ≠ 0) against the simulation half's
    // free-mass plant closed around C(s): F_l/F_d = G C / (1 + G C). Rounding only.
    let ml = 18.0;
    for (a, c) in all_kinds() {
        let mut has_pair = false;
        let closed: Tf = match (&a, c) {
            (Actuator::VelocitySource(p), Controller::P { k }) => {
                minimal::load_force(p, k, ml).unwrap()
            }
            (Actuator::Hydraulic(p), Controller::PI { k, ki }) => {
                has_pair = p.valve_second_order.is_some();
                hydraulic::load_force(p, k, ki, ml).unwrap()
            }
            (
                Actuator::Em(p),
                Controller::PD {
                    kp,
                    kd,
                    feedforward,
                },
            ) => em::load_force(p, kp, kd, feedforward, ml).unwrap(),
            _ => unreachable!(),
        };
        if has_pair {
            continue; // eq. 4.25 has the first-order valve only
        }
        let plant = Plant::new(a.clone(), Load::FreeMass { mass: ml })
            .unwrap()
            .linearise();
        let ctrl = ContinuousLoop::new(&a, &c, &Filters::default())
            .unwrap()
            .controller;
        for &w in grid().omegas().iter().step_by(11) {
            let gc = plant
                .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, w)
                .unwrap()
                * ctrl.at(w);
            let sim = gc / (gc + 1.0);
            let thesis = closed.at(w);
            assert!(
                (sim - thesis).norm() <= 1e-8 * thesis.norm(),
                "{a:?} ω={w}: {sim} vs {thesis}"
            );
        }
    }
}

#[test]
fn simulated_sampled_loop_shows_the_discrete_prediction() {
    // Run the simulation half's nonlinear EM plant (RK4, 20 sub-steps, friction off, forces far
    // below the limits so it is linear) in closed loop with the control law exactly as the
    // module doc of `discrete` tells the daemon to implement it — backward-Euler filters, the
    // command applied one period late — and fit a sine to the sampled spring force. It must
    // match DiscreteLoop's prediction: RK4 with 20 sub-steps of 25 µs has a local error of
    // order (ω h)⁵ ≈ 1e-12 for the fastest plant mode here, the fit over whole periods is
    // exact for a sinusoid and the start-up transient has decayed by e^-50 after 4000
    // samples: allow 1e-6 (observed below 1e-10).
    let mut p = em_prototype();
    p.static_friction = 0.0;
    let (_, c, f) = em_loop();
    let Controller::PD { kp, kd, .. } = c else {
        panic!("not PD")
    };
    let a = Actuator::Em(p);
    let rate = 2000.0;
    let t = 1.0 / rate;
    let freq = 20.0; // Hz: 100 samples per period
    let w = freq * TAU;
    let mut sim = Simulator::new(a.clone(), Load::Fixed, t, 20).unwrap();
    let (wf, wd) = (f.sensor_lowpass_hz * TAU, f.derivative_filter_hz * TAU);
    // sea-control's filters (exact first-order poles), as sea_model::discrete documents.
    let alpha = 1.0 - (-wf * t).exp();
    let beta = (-wd * t).exp();
    let (mut yf, mut d, mut e_prev, mut applied) = (0.0, 0.0, 0.0, 0.0);
    let mut y = sim.outputs().spring_force;
    let amplitude = 10.0; // N
    let (settle, fit) = (4000, 2000);
    let (mut ys, mut yc, mut xs) = (0.0, 0.0, 0.0);
    for k in 0..settle + fit {
        let tk = k as f64 * t;
        let fd = amplitude * (w * tk).sin();
        yf += alpha * (y - yf);
        let e = fd - yf;
        d = beta * d + (1.0 - beta) * (e - e_prev) / t;
        e_prev = e;
        let u = kp * e + kd * d;
        if k >= settle {
            ys += y * (w * tk).sin();
            yc += y * (w * tk).cos();
            xs += fd * (w * tk).sin();
        }
        y = sim.step(applied, &Default::default()).unwrap().spring_force;
        applied = u; // computed in cycle k, applied from SYNC k+1
    }
    let measured = Complex::new(ys, yc) / xs;
    let predicted = DiscreteLoop::new(&a, &c, &f, t)
        .unwrap()
        .force_response()
        .at(w);
    assert!(
        (measured - predicted).norm() < 1e-6 * predicted.norm(),
        "simulated {measured} vs predicted {predicted}"
    );
    // And it is not the continuous response: the delay shows (≥ 1 % apart at 20 Hz, 2 kHz).
    let cont = ContinuousLoop::new(&a, &c, &f)
        .unwrap()
        .force_response()
        .unwrap()
        .at(w);
    assert!((measured - cont).norm() > 0.01 * cont.norm());
}

#[test]
fn discrete_impedance_converges_and_matches_the_simulated_prescribed_motion() {
    let (a, c, f) = em_loop();
    let cont = ContinuousLoop::new(&a, &c, &f)
        .unwrap()
        .impedance()
        .unwrap();
    let w = 10.0 * TAU;
    let mut last = f64::INFINITY;
    for rate in [1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0] {
        let d = DiscreteLoop::new(&a, &c, &f, 1.0 / rate).unwrap();
        let err = (d.impedance().at(w) - cont.at(w)).norm() / cont.at(w).norm();
        // O(T) like the force response: strictly decreasing as T halves.
        assert!(err < last, "{rate} Hz: {err}");
        last = err;
    }
    // Simulated: the simulation half's EM plant with a prescribed load moving as the sine,
    // under the daemon's discrete law (F_d = 0), sampled force fitted over whole periods.
    let mut p = em_prototype();
    p.static_friction = 0.0;
    let a = Actuator::Em(p);
    let Controller::PD { kp, kd, .. } = c else {
        panic!("not PD")
    };
    let t = 1.0 / 2000.0;
    let mut sim = Simulator::new(a.clone(), Load::Prescribed, t, 20).unwrap();
    let (wf, wd) = (f.sensor_lowpass_hz * TAU, f.derivative_filter_hz * TAU);
    let (alpha, beta) = (1.0 - (-wf * t).exp(), (-wd * t).exp());
    let (mut yf, mut d, mut e_prev, mut applied) = (0.0, 0.0, 0.0, 0.0);
    let mut y = sim.outputs().spring_force;
    let amp = 1e-4; // m
    let xl = |k: usize| amp * (w * k as f64 * t).sin();
    let (settle, fit) = (4000, 2000); // 200 samples per period, 10 periods fitted
    let (mut ys, mut yc, mut xs) = (0.0, 0.0, 0.0);
    for k in 0..settle + fit {
        yf += alpha * (y - yf);
        let e = -yf;
        d = beta * d + (1.0 - beta) * (e - e_prev) / t;
        e_prev = e;
        let u = kp * e + kd * d;
        if k >= settle {
            let ph = w * k as f64 * t;
            ys += y * ph.sin();
            yc += y * ph.cos();
            xs += xl(k) * ph.sin();
        }
        let input = sea_model::plant::LoadInput {
            position: xl(k),
            velocity: (xl(k + 1) - xl(k)) / t,
            force: 0.0,
        };
        y = sim.step(applied, &input).unwrap().spring_force;
        applied = u;
    }
    let measured = Complex::new(ys, yc) / xs;
    let predicted = DiscreteLoop::new(&a, &c, &f, t).unwrap().impedance().at(w);
    // The emulator moves the load as a ramp between samples, not a sine: the ramp's
    // fundamental is sinc²(ωT/2) ≈ 1 − 8e-5 of the sine's and its images near the sampling
    // rate alias back through the spring (k_s (ωT/2π)² ≈ 15 N/m against |Z| ≈ 30 kN/m):
    // both ≲ 5e-4 (observed 4e-5), allow 5e-4.
    assert!(
        (measured - predicted).norm() < 5e-4 * predicted.norm(),
        "simulated {measured} vs predicted {predicted}"
    );
}

#[test]
fn discrete_free_mass_force_converges_to_eq_4_25() {
    // The hydro-elastic prototype's groups (fig. 4-5: κ = 2, V = 4.4; ω_o = 160 rad/s, K = 3
    // as fig. 4-12) under PI and under P (K_i = 0), pushing the 18 kg mass of fig. 4-16.
    let p = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let k = 3.0;
    for ki in [50.0, 0.0] {
        let a = Actuator::Hydraulic(p.clone());
        let c = Controller::PI { k, ki };
        let cont = hydraulic::load_force(&p, k, ki, 18.0).unwrap();
        for hz in [2.0, 8.0] {
            let w = TAU * hz;
            let mut last = f64::INFINITY;
            for rate in [1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0] {
                let d = DiscreteLoop::new(&a, &c, &Filters::default(), 1.0 / rate).unwrap();
                let got = d.free_mass_force(18.0).unwrap().at(w);
                let err = (got - cont.at(w)).norm() / cont.at(w).norm();
                // The sampled loop's delay is O(T): the error shrinks as T does, and at
                // 20 kHz (0.07 % of a period of delay at 8 Hz) it is under 0.5 %.
                assert!(
                    err < last,
                    "K_i {ki}, {hz} Hz, {rate} Hz: {err} after {last}"
                );
                last = err;
            }
            assert!(last < 5e-3, "K_i {ki}, {hz} Hz: {last}");
        }
    }
    let d = DiscreteLoop::new(
        &Actuator::Hydraulic(p),
        &Controller::PI { k, ki: 50.0 },
        &Filters::default(),
        1e-3,
    )
    .unwrap();
    assert!(d.free_mass_force(0.0).is_err());
}

#[test]
fn p_only_hydraulic_loop_is_stable_without_a_cancelled_integrator_pole() {
    // K_i = 0 is the proportional law of eqs. 4.22–4.23, F_l/F_d = 1/((A/(k_s K K_v)) s
    // (τ_v s + 1) + 1): the valve's lag and the piston's integration, two poles. Its
    // characteristic polynomial must not keep the PI form's root at s = 0, which cancels
    // against the law's zero and would read as marginally stable.
    let p = hydro_prototype(2.0, 4.4, 160.0, 3.0);
    let a = Actuator::Hydraulic(p.clone());
    let cont =
        ContinuousLoop::new(&a, &Controller::PI { k: 3.0, ki: 0.0 }, &Filters::default()).unwrap();
    let (poles, verdict) =
        sea_model::analysis::stability::poles_verdict(&cont.characteristic().unwrap()).unwrap();
    assert_eq!(verdict, Verdict::Stable, "poles {poles:?}");
    assert_eq!(poles.len(), 2, "valve and piston: {poles:?}");
    // Its force response is eq. 4.22's closed form.
    let closed = hydraulic::closed_loop(&p, 3.0, 0.0).unwrap();
    for hz in [1.0, 10.0, 50.0] {
        let w = TAU * hz;
        let got = cont.force_response().unwrap().at(w);
        assert!(
            (got - closed.at(w)).norm() < 1e-9 * closed.at(w).norm(),
            "{hz} Hz"
        );
    }
}
