//! The simulation half of sea-model tied to closed forms and to the thesis's transfer
//! functions: the matrix exponential, the exact ZOH, RK4's order, the simulated plants'
//! frequency responses against eqs. 3.9, 4.5 and 5.6, saturation, stick/slip, the drop test,
//! determinism and the absence of allocation in `step`.

use nalgebra::{Complex, DMatrix};
use sea_model::expm::{ExpmError, expm, ramp_hold, zoh};
use sea_model::params::{
    Actuator, EmParams, EndStop, FlowSaturation, HydraulicParams, Load, Spring, SpringCurve,
    Stroke, ValveSecondOrder, VelocitySourceParams,
};
use sea_model::plant::{
    INPUT_COMMAND, INPUT_LOAD, LoadInput, Motion, OUTPUT_LOAD_POSITION, OUTPUT_MOTOR_VELOCITY,
    OUTPUT_SPRING_FORCE, Outputs, Plant, State,
};
use sea_model::sim::{InputError, Integration, Simulator};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------
// Allocation counting (per thread, so parallel tests do not disturb each other).

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

fn allocations() -> u64 {
    sea_alloc_count::thread_allocations()
}

// ---------------------------------------------------------------------------------------
// Parameter sets.

/// 1 lb/in in N/m, 1 in in m, 1 psi in Pa (the thesis's units, converted once here).
const LB_PER_IN: f64 = 175.126_835_2;
const INCH: f64 = 0.0254;
const PSI: f64 = 6_894.757_293;

/// The EM prototype, table 5.1: m_m = 128 kg, k_s = 286 kN/m, b_m = 2500 N·s/m,
/// F_sat = 1350 N, V_sat = 0.25 m/s; friction as given.
fn em(coulomb: f64, stiction: f64) -> EmParams {
    EmParams {
        spring: Spring::Linear { stiffness: 286e3 },
        motor_mass: 128.0,
        damping: 2500.0,
        force_limit: 1350.0,
        velocity_limit: 0.25,
        coulomb_friction: coulomb,
        static_friction: stiction,
    }
}

/// The hydro-elastic prototype, table 4.2: k_s = 1600 lb/in, Q_o = 12 in³/s,
/// P_s = 3000 psi, A = 0.2 in² (A2 = 0.15 in², fig. 4-10); τ_v from V = 1/(τ_v ω_o) = 4.4
/// with ω_o = 160 rad/s (fig. 4-5); rated current 10 mA (so K_v = Q_o / 10 mA).
fn hydraulic(
    pair: Option<ValveSecondOrder>,
    retract: Option<f64>,
    law: FlowSaturation,
) -> HydraulicParams {
    let max_flow = 12.0 * INCH.powi(3);
    HydraulicParams {
        spring: Spring::Linear {
            stiffness: 1600.0 * LB_PER_IN,
        },
        piston_area: 0.2 * INCH * INCH,
        piston_area_retract: retract,
        valve_flow_gain: max_flow / 0.01,
        valve_time_constant: 1.0 / (4.4 * 160.0),
        valve_second_order: pair,
        supply_pressure: 3000.0 * PSI,
        max_flow,
        flow_saturation: law,
        current_limit: 0.01,
        static_friction: 0.0,
        coulomb_friction: 0.0,
        stroke: None,
    }
}

/// The valve's pole pair near 800 Hz (fig. 4-11).
fn valve_pair() -> ValveSecondOrder {
    ValveSecondOrder {
        natural_frequency: 2.0 * PI * 800.0,
        damping_ratio: 0.3,
    }
}

/// A minimal velocity source (ch. 3): k_s = 286 kN/m, K_m = 1, F_sat = 1000 N, V_sat = 1 m/s.
fn velocity_source() -> VelocitySourceParams {
    VelocitySourceParams::new(Spring::Linear { stiffness: 286e3 }, 1.0, 1000.0, 1.0).unwrap()
}

fn still() -> LoadInput {
    LoadInput::default()
}

// ---------------------------------------------------------------------------------------
// Fitting a sine.

/// Least-squares fit of y ≈ a sin ωt + b cos ωt + c; returns the phasor b + j a... as the
/// complex amplitude Y with y = Im(Y e^{jωt}) + c, i.e. Y = a + j b.
fn fit_sine(ts: &[f64], ys: &[f64], omega: f64) -> Complex<f64> {
    let mut ata = DMatrix::<f64>::zeros(3, 3);
    let mut aty = DMatrix::<f64>::zeros(3, 1);
    for (&t, &y) in ts.iter().zip(ys) {
        let row = [(omega * t).sin(), (omega * t).cos(), 1.0];
        for i in 0..3 {
            for j in 0..3 {
                ata[(i, j)] += row[i] * row[j];
            }
            aty[(i, 0)] += row[i] * y;
        }
    }
    let x = ata.lu().solve(&aty).expect("well-posed fit");
    Complex::new(x[(0, 0)], x[(1, 0)])
}

/// The fundamental of a zero-order-held sine relative to the sine: e^{−jωT/2} sinc(ωT/2).
fn zoh_factor(omega: f64, period: f64) -> Complex<f64> {
    let half = 0.5 * omega * period;
    Complex::from_polar(half.sin() / half, -half)
}

/// Drives `sim` with command amplitude·sin(ωt) sampled at each period's start, lets it settle
/// for `settle` s, fits the spring force over `periods` whole periods of the sine, and
/// returns the measured F_l/command as a complex gain. Cosine input, so that an integrating
/// plant starting at rest has no offset.
fn measured_response(
    sim: &mut Simulator,
    amplitude: f64,
    omega: f64,
    settle: f64,
    periods: usize,
) -> Complex<f64> {
    let period = sim.period();
    let settle_steps = (settle / period).ceil() as usize;
    let fit_steps = (periods as f64 * 2.0 * PI / omega / period).round() as usize;
    let (mut ts, mut ys) = (Vec::new(), Vec::new());
    for k in 0..settle_steps + fit_steps {
        let t = k as f64 * period;
        let out = sim.step(amplitude * (omega * t).cos(), &still()).unwrap();
        if k >= settle_steps {
            ts.push(t + period);
            ys.push(out.spring_force);
        }
    }
    // y = Im(Y e^{jωt}) for an input Re(U e^{jωt})·... : with input cos ωt = Im(j e^{jωt}),
    // the gain is Y / j.
    fit_sine(&ts, &ys, omega) / Complex::new(0.0, amplitude)
}

fn assert_close(measured: Complex<f64>, expected: Complex<f64>, what: &str) {
    let mag_err = (measured.norm() / expected.norm() - 1.0).abs();
    let phase_err = (measured / expected).arg().to_degrees().abs();
    // Tolerance: the must-show of issue 3 is 1 % in magnitude where linear; the phase within
    // 1°. The remaining differences are RK4's error and the aliased images of the staircase
    // input, both far below that at these periods.
    assert!(
        mag_err < 0.01 && phase_err < 1.0,
        "{what}: measured {measured} vs expected {expected} (|·| error {:.4} %, phase {:.3}°)",
        mag_err * 100.0,
        phase_err
    );
}

// ---------------------------------------------------------------------------------------
// The matrix exponential.

#[test]
fn expm_matches_closed_forms() {
    // Rotation: exp([[0, w], [−w, 0]] t) = [[cos wt, sin wt], [−sin wt, cos wt]]; wt = 50
    // needs several squarings.
    for wt in [1e-3, 0.7, 5.0, 50.0] {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, wt, -wt, 0.0]);
        let e = expm(&a).unwrap();
        let want = DMatrix::from_row_slice(2, 2, &[wt.cos(), wt.sin(), -wt.sin(), wt.cos()]);
        // Tolerance: the squarings multiply the rounding of the scaled approximant; 1e-12 is
        // a few hundred ulps at wt = 50.
        assert!((&e - &want).amax() < 1e-12, "rotation {wt}: {e} vs {want}");
    }
    // Jordan block: exp([[λ, 1], [0, λ]]) = e^λ [[1, 1], [0, 1]].
    for lambda in [-30.0f64, -1.0, 0.0, 2.5] {
        let a = DMatrix::from_row_slice(2, 2, &[lambda, 1.0, 0.0, lambda]);
        let e = expm(&a).unwrap();
        let el = lambda.exp();
        let want = DMatrix::from_row_slice(2, 2, &[el, el, 0.0, el]);
        assert!(
            (&e - &want).amax() <= 1e-13 * el.max(1e-300) * 10.0,
            "jordan {lambda}: {e}"
        );
    }
    // Diagonal with spread eigenvalues.
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-100.0, 0.3, 4.0]));
    let e = expm(&a).unwrap();
    for (i, l) in [-100.0f64, 0.3, 4.0].iter().enumerate() {
        assert!((e[(i, i)] / l.exp() - 1.0).abs() < 1e-13, "diag {l}");
    }
    assert_eq!(
        expm(&DMatrix::zeros(3, 3)).unwrap(),
        DMatrix::identity(3, 3)
    );
    assert_eq!(expm(&DMatrix::zeros(2, 3)), Err(ExpmError::NotSquare));
    let mut bad = DMatrix::zeros(2, 2);
    bad[(0, 1)] = f64::NAN;
    assert_eq!(expm(&bad), Err(ExpmError::NotFinite));
}

#[test]
fn ramp_hold_integrals_match_closed_forms() {
    // Scalar ẋ = a x + u: Γ₀ = (e^{ah} − 1)/a, Γ₁ = (e^{ah} − 1 − ah)/a².
    for (a, h) in [(-3.0f64, 0.2f64), (0.5, 1.0), (-200.0, 0.01)] {
        let (phi, g0, g1) = ramp_hold(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, 1.0),
            h,
        )
        .unwrap();
        let e = (a * h).exp();
        assert!((phi[(0, 0)] / e - 1.0).abs() < 1e-13);
        assert!((g0[(0, 0)] / ((e - 1.0) / a) - 1.0).abs() < 1e-12);
        assert!((g1[(0, 0)] / ((e - 1.0 - a * h) / (a * a)) - 1.0).abs() < 1e-10);
    }
    // Double integrator: Γ₀ = [h²/2, h], Γ₁ = [h³/6, h²/2].
    let h = 0.3;
    let (_, g0, g1) = ramp_hold(
        &DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        &DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        h,
    )
    .unwrap();
    assert!((g0[(0, 0)] - h * h / 2.0).abs() < 1e-15 && (g0[(1, 0)] - h).abs() < 1e-15);
    assert!((g1[(0, 0)] - h * h * h / 6.0).abs() < 1e-15);
    assert!((g1[(1, 0)] - h * h / 2.0).abs() < 1e-15);
}

/// The step response of m ẍ + b ẋ + k x = F (underdamped), closed form.
fn msd_step(m: f64, b: f64, k: f64, force: f64, t: f64) -> (f64, f64) {
    let wn = (k / m).sqrt();
    let zeta = b / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let decay = (-zeta * wn * t).exp();
    let x = force / k * (1.0 - decay * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()));
    let v = force / k * decay * (wn * wn / wd) * (wd * t).sin();
    (x, v)
}

#[test]
fn zoh_equals_closed_form_for_a_mass_spring_damper() {
    let (m, b, k, force) = (2.0, 8.0, 800.0, 5.0);
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -b / m]);
    let bm = DMatrix::from_row_slice(2, 1, &[0.0, 1.0 / m]);
    let h = 0.013;
    let (phi, gamma) = zoh(&a, &bm, h).unwrap();
    let mut x = nalgebra::DVector::from_vec(vec![0.0, 0.0]);
    for step in 1..=300 {
        x = &phi * &x + &gamma * force;
        let (xc, vc) = msd_step(m, b, k, force, step as f64 * h);
        // Tolerance: exact discretisation, so only rounding accumulated over 300 steps.
        assert!((x[0] - xc).abs() < 1e-12 * force / k * 100.0, "x at {step}");
        assert!((x[1] - vc).abs() < 1e-12 * force / k * 1e4, "v at {step}");
    }

    // The same through the simulator: the EM plant with the load fixed is this system
    // (m_m, b_m, k_s) with the motor force as input.
    let p = em(0.0, 0.0);
    let mut sim = Simulator::linear(Actuator::Em(p.clone()), Load::Fixed, 0.004).unwrap();
    assert_eq!(sim.integration(), Integration::ExactLinear);
    for step in 1..=500 {
        let out = sim.step(100.0, &still()).unwrap();
        let (xc, vc) = msd_step(p.motor_mass, p.damping, 286e3, 100.0, step as f64 * 0.004);
        assert!((out.motor_position - xc).abs() < 1e-15 + 1e-10 * xc.abs().max(1e-4));
        assert!((out.motor_velocity - vc).abs() < 1e-12);
        assert!((out.spring_force - 286e3 * xc).abs() < 1e-6);
    }
}

#[test]
fn rk4_converges_with_fourth_order() {
    // The EM plant with the load fixed: limits far away (F_sat = 1e6 N, V_sat = 1e3 m/s)
    // so that the plant is linear; the exact discretisation is the reference.
    let p = EmParams {
        force_limit: 1e6,
        velocity_limit: 1e3,
        ..em(0.0, 0.0)
    };
    let period = 0.01;
    let steps = 20;
    let mut reference = Simulator::linear(Actuator::Em(p.clone()), Load::Fixed, period).unwrap();
    let want: Vec<f64> = (0..steps)
        .map(|_| reference.step(500.0, &still()).unwrap().motor_position)
        .collect();
    let errors: Vec<f64> = [1usize, 2, 4, 8]
        .iter()
        .map(|&n| {
            let mut sim = Simulator::new(Actuator::Em(p.clone()), Load::Fixed, period, n).unwrap();
            (0..steps)
                .map(|i| (sim.step(500.0, &still()).unwrap().motor_position - want[i]).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        // Fourth order: halving the step divides the error by 2⁴ = 16; 12–20 allows for the
        // higher-order terms at ω h = 0.47 (one sub-step).
        assert!((12.0..20.0).contains(&ratio), "errors {errors:?}");
    }
}

// ---------------------------------------------------------------------------------------
// Frequency responses against the thesis's open-loop transfer functions.

/// Eq. 5.6: F_l/F_m = 1 / ((m_m/k_s) s² + (b_m/k_s) s + 1).
fn em_open_loop(p: &EmParams, k: f64, omega: f64) -> Complex<f64> {
    let s = Complex::new(0.0, omega);
    Complex::new(1.0, 0.0) / (s * s * (p.motor_mass / k) + s * (p.damping / k) + 1.0)
}

#[test]
fn em_frequency_response_equals_eq_5_6() {
    let p = em(0.0, 0.0);
    let period = 1e-4;
    let model = Plant::new(Actuator::Em(p.clone()), Load::Fixed)
        .unwrap()
        .linearise();
    for hz in [1.0, 3.0, 7.5, 15.0, 40.0, 100.0] {
        let omega = 2.0 * PI * hz;
        let mut sim = Simulator::new(Actuator::Em(p.clone()), Load::Fixed, period, 1).unwrap();
        // 10 N: far inside F_sat (1350 N) and the back-EMF line at these speeds (mm/s).
        let measured = measured_response(&mut sim, 10.0, omega, 1.5, 4);
        let expected = em_open_loop(&p, 286e3, omega) * zoh_factor(omega, period);
        assert_close(measured, expected, &format!("EM at {hz} Hz"));
        // The linearisation is the same transfer function (exact up to rounding).
        let lin = model
            .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, omega)
            .unwrap();
        assert!((lin / em_open_loop(&p, 286e3, omega) - 1.0).norm() < 1e-9);
    }
}

#[test]
fn em_open_loop_agrees_with_the_analysis_half() {
    let p = em(0.0, 0.0);
    let tf = sea_model::analysis::em::open_loop(&p).unwrap();
    let model = Plant::new(Actuator::Em(p), Load::Fixed)
        .unwrap()
        .linearise();
    for omega in [1.0, 47.0, 300.0, 3000.0] {
        let lin = model
            .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, omega)
            .unwrap();
        let theirs = tf.eval(Complex::new(0.0, omega));
        assert!((lin / theirs - 1.0).norm() < 1e-9, "ω = {omega}");
    }
}

/// Eq. 4.5 with X_l = 0: F_l/i = k_s K_v / (A s (τ_v s + 1)), times the pole pair
/// ω_v²/(s² + 2ζ_v ω_v s + ω_v²) of the third-order valve.
fn hydraulic_open_loop(p: &HydraulicParams, omega: f64) -> Complex<f64> {
    let s = Complex::new(0.0, omega);
    let k = p.spring.nominal_stiffness();
    let mut g = Complex::new(k * p.valve_flow_gain, 0.0)
        / (s * p.piston_area * (s * p.valve_time_constant + 1.0));
    if let Some(v) = p.valve_second_order {
        let w = v.natural_frequency;
        g *= w * w / (s * s + s * (2.0 * v.damping_ratio * w) + w * w);
    }
    g
}

#[test]
fn hydraulic_frequency_response_equals_eq_4_5() {
    for pair in [None, Some(valve_pair())] {
        // Equal areas: with A1 ≠ A2 the piston's gain changes with direction and the plant
        // is not linear at any amplitude.
        let p = hydraulic(pair, None, FlowSaturation::Sqrt);
        let period = 1e-4;
        let model = Plant::new(Actuator::Hydraulic(p.clone()), Load::Fixed)
            .unwrap()
            .linearise();
        for hz in [1.0, 5.0, 25.0, 100.0, 400.0, 800.0] {
            let omega = 2.0 * PI * hz;
            let mut sim =
                Simulator::new(Actuator::Hydraulic(p.clone()), Load::Fixed, period, 4).unwrap();
            // 1 µA (0.01 % of rated): a few newtons at 1 Hz, so the load pressure changes the
            // square-root law's flow by < 0.1 %.
            let measured = measured_response(&mut sim, 1e-6, omega, 0.05, 5);
            let expected = hydraulic_open_loop(&p, omega) * zoh_factor(omega, period);
            assert_close(
                measured,
                expected,
                &format!("hydraulic (pair {}) at {hz} Hz", pair.is_some()),
            );
            let lin = model
                .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, omega)
                .unwrap();
            assert!((lin / hydraulic_open_loop(&p, omega) - 1.0).norm() < 1e-9);
        }
    }
}

#[test]
fn velocity_source_frequency_response_equals_eq_3_9() {
    let p = velocity_source();
    let period = 1e-4;
    for hz in [0.5, 2.0, 10.0, 50.0, 200.0] {
        let omega = 2.0 * PI * hz;
        let mut sim =
            Simulator::new(Actuator::VelocitySource(p.clone()), Load::Fixed, period, 1).unwrap();
        // 1 mm/s: ≤ 100 N at 0.5 Hz, far inside the saturation line (F_sat = 1000 N,
        // V_sat = 1 m/s).
        let measured = measured_response(&mut sim, 1e-3, omega, 0.0, 3);
        // Eq. 3.9 with X_l = 0: F_l/V_c = k_s K_m / s.
        let expected = Complex::new(286e3 * p.motor_gain, 0.0) / Complex::new(0.0, omega)
            * zoh_factor(omega, period);
        assert_close(measured, expected, &format!("velocity source at {hz} Hz"));
    }
}

#[test]
fn em_impedance_with_prescribed_motion_equals_eq_5_4() {
    // Eq. 5.4 with F_m = 0: F_l/X_l = −(m_m s² + b_m s)/((m_m/k_s) s² + (b_m/k_s) s + 1).
    let p = em(0.0, 0.0);
    let period = 1e-4;
    for hz in [2.0, 7.5, 30.0] {
        let omega = 2.0 * PI * hz;
        let mut sim = Simulator::new(Actuator::Em(p.clone()), Load::Prescribed, period, 1).unwrap();
        let amp = 1e-4;
        let position = |k: usize| amp * (omega * k as f64 * period).sin();
        let settle = (1.5 / period) as usize;
        let fit = (4.0 * 2.0 * PI / omega / period).round() as usize;
        let (mut ts, mut ys) = (vec![], vec![]);
        for k in 0..settle + fit {
            // The chord to the next sample: the load moves along the piecewise-linear path
            // through the samples.
            let input = LoadInput {
                position: position(k),
                velocity: (position(k + 1) - position(k)) / period,
                force: 0.0,
            };
            let out = sim.step(0.0, &input).unwrap();
            assert!((out.load_position - position(k + 1)).abs() < 1e-18);
            if k >= settle {
                ts.push((k + 1) as f64 * period);
                ys.push(out.spring_force);
            }
        }
        let measured = fit_sine(&ts, &ys, omega) / amp;
        let s = Complex::new(0.0, omega);
        let k = 286e3;
        let z = -(s * s * p.motor_mass + s * p.damping)
            / (s * s * (p.motor_mass / k) + s * (p.damping / k) + 1.0);
        // The piecewise-linear path's fundamental is sinc²(ωT/2) of the sine, no delay.
        let half = 0.5 * omega * period;
        let expected = z * (half.sin() / half).powi(2);
        assert_close(measured, expected, &format!("EM impedance at {hz} Hz"));
    }
}

#[test]
fn linearised_free_mass_models_match_the_thesis() {
    // EM with a free mass: F_l/F_m = k L / (P L + k L + k P), P = m_m s² + b_m s,
    // L = m_l s² (eqs. 5.3 and 3.29 combined).
    let p = em(0.0, 0.0);
    let ml = 18.0;
    let model = Plant::new(Actuator::Em(p.clone()), Load::FreeMass { mass: ml })
        .unwrap()
        .linearise();
    assert_eq!(model.a.nrows(), 4);
    for omega in [3.0, 47.0, 200.0] {
        let s = Complex::new(0.0, omega);
        let k = 286e3;
        let pm = s * s * p.motor_mass + s * p.damping;
        let l = s * s * ml;
        let want = l * k / (pm * l + l * k + pm * k);
        let got = model
            .frequency_response(INPUT_COMMAND, OUTPUT_SPRING_FORCE, omega)
            .unwrap();
        assert!((got / want - 1.0).norm() < 1e-9, "ω = {omega}");
        // The load position responds as F_l/(m_l s²) (eq. 3.29).
        let xl = model
            .frequency_response(INPUT_COMMAND, OUTPUT_LOAD_POSITION, omega)
            .unwrap();
        assert!((xl / (want / l) - 1.0).norm() < 1e-9);
    }
    // The velocity source with a prescribed load: F_l = k_s (K_m V_c/s − X_l) (eq. 3.9).
    let vs = Plant::new(
        Actuator::VelocitySource(velocity_source()),
        Load::Prescribed,
    )
    .unwrap()
    .linearise();
    let g = vs
        .frequency_response(INPUT_LOAD, OUTPUT_SPRING_FORCE, 10.0)
        .unwrap();
    assert!((g - Complex::new(-286e3, 0.0)).norm() < 1e-6);
    let v = vs
        .frequency_response(INPUT_COMMAND, OUTPUT_MOTOR_VELOCITY, 10.0)
        .unwrap();
    assert!((v - Complex::new(1.0, 0.0)).norm() < 1e-12);
}

// ---------------------------------------------------------------------------------------
// Nonlinearities.

#[test]
fn velocity_saturation_bounds_the_motor_velocity() {
    let p = velocity_source();
    let period = 1e-4;
    let mut sim =
        Simulator::new(Actuator::VelocitySource(p.clone()), Load::Fixed, period, 1).unwrap();
    let omega = 2.0 * PI * 2.0;
    let amp = 5.0; // 5 m/s commanded: five times V_sat.
    let mut peak_force: f64 = 0.0;
    let mut saturated_steps = 0;
    for k in 0..20_000 {
        let cmd = amp * (omega * k as f64 * period).cos();
        let before = sim.outputs();
        let out = sim.step(cmd, &still()).unwrap();
        // Eq. 3.8 at the force the motor worked against during the step (it changes by at
        // most k_s V_sat T = 29 N in a step, so test the bound against the end force too).
        let f = out.spring_force.max(before.spring_force);
        let hi = p.velocity_limit * (1.0 - f / p.force_limit).min(1.0);
        assert!(out.motor_velocity <= hi + 1e-12, "step {k}: {out:?}");
        assert!(out.motor_velocity.abs() <= p.velocity_limit + 1e-12);
        if (out.motor_velocity - cmd).abs() > 1e-9 {
            saturated_steps += 1;
        }
        peak_force = peak_force.max(out.spring_force.abs());
    }
    assert!(
        saturated_steps > 10_000,
        "saturated {saturated_steps} steps"
    );
    // The force can never pass F_sat: at F_l = F_sat the motor cannot push further.
    assert!(peak_force <= p.force_limit + 1e-6, "peak {peak_force}");
    // Linear theory would give k_s·5/ω = 114 kN; saturation holds it near F_sat.
    assert!(peak_force > 0.9 * p.force_limit);
}

#[test]
fn em_back_emf_limits_the_speed() {
    // A large motor force into a free 18 kg mass: the motor can only reach the speed where
    // the back-EMF line meets the friction, F_sat (1 − v/V_sat) = b_m v at steady state
    // (the spring carries the load's acceleration, which vanishes as the speed settles).
    let p = EmParams {
        damping: 500.0,
        ..em(0.0, 0.0)
    };
    let mut sim = Simulator::new(
        Actuator::Em(p.clone()),
        Load::FreeMass { mass: 18.0 },
        1e-3,
        2,
    )
    .unwrap();
    let mut out = sim.outputs();
    for _ in 0..3000 {
        out = sim.step(10.0 * p.force_limit, &still()).unwrap();
        assert!(out.motor_velocity <= p.velocity_limit);
        assert!(out.drive <= p.force_limit * (1.0 - out.motor_velocity / p.velocity_limit) + 1e-9);
    }
    let terminal = p.force_limit / (p.damping + p.force_limit / p.velocity_limit);
    // Tolerance: after 3 s the approach (time constant (m_m + m_l)/(b_m + F_sat/V_sat)
    // ≈ 0.03 s) is complete; only the spring oscillation's remnant is left.
    assert!(
        (out.motor_velocity / terminal - 1.0).abs() < 1e-3,
        "{} vs {terminal}",
        out.motor_velocity
    );
    assert!((out.load_velocity / terminal - 1.0).abs() < 1e-3);
}

#[test]
fn em_stiction_holds_exactly_below_breakaway_and_slips_above() {
    let p = em(30.0, 50.0);
    let mut sim = Simulator::new(Actuator::Em(p.clone()), Load::Fixed, 1e-3, 4).unwrap();
    // Below the static friction: not a bit of motion.
    for _ in 0..2000 {
        let out = sim.step(49.0, &still()).unwrap();
        assert_eq!(out.motor_position.to_bits(), 0.0f64.to_bits());
        assert_eq!(out.motor_velocity.to_bits(), 0.0f64.to_bits());
    }
    assert_eq!(sim.state().motor_motion, Motion::Stuck);
    // Above it: breakaway, then the motor slides, overshoots and sticks again where the net
    // force is within the static band, and stays exactly there (no chattering).
    let mut moved = false;
    let mut last = sim.state();
    let mut still_steps = 0;
    for _ in 0..5000 {
        let out = sim.step(60.0, &still()).unwrap();
        moved |= out.motor_position != 0.0;
        let s = sim.state();
        if s.motor_motion == Motion::Stuck {
            assert_eq!(s.motor_velocity, 0.0);
            if s.motor_position == last.motor_position {
                still_steps += 1;
            }
        }
        last = s;
    }
    assert!(moved);
    assert_eq!(last.motor_motion, Motion::Stuck);
    assert!(still_steps > 4000, "stuck for {still_steps} steps");
    let spring = 286e3 * last.motor_position;
    assert!(
        (60.0 - spring).abs() <= 50.0,
        "stuck with net force {}",
        60.0 - spring
    );

    // A slow ramp breaks loose within one step's increment of F_s.
    let mut sim = Simulator::new(Actuator::Em(p), Load::Fixed, 1e-3, 4).unwrap();
    let mut breakaway = None;
    for k in 0..1000 {
        let cmd = 0.1 * k as f64;
        if sim.step(cmd, &still()).unwrap().motor_velocity != 0.0 {
            breakaway = Some(cmd);
            break;
        }
    }
    let cmd = breakaway.expect("broke loose");
    assert!(
        (50.0..=50.1 + 1e-9).contains(&cmd),
        "broke loose at {cmd} N"
    );
}

#[test]
fn hydraulic_stiction_needs_its_breakaway_flow() {
    // F_s = 26.7 N is 1 % of P_s·A: the piston is held while the valve's no-load flow is
    // within 1 % of Q_o (0.1 mA of the 10 mA rated current), and sliding costs that flow.
    // Coulomb friction equal to the static: a dead band, no stick-slip.
    let mut p = hydraulic(None, None, FlowSaturation::Linear);
    p.static_friction = 0.01 * p.supply_pressure * p.piston_area;
    p.coulomb_friction = p.static_friction;
    let breakaway = 0.01 * p.max_flow;
    let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), Load::Fixed, 1e-3, 2).unwrap();
    for _ in 0..500 {
        let out = sim.step(0.9e-4, &still()).unwrap();
        assert_eq!(out.motor_position, 0.0);
        assert_eq!(out.motor_velocity, 0.0);
    }
    assert_eq!(sim.state().motor_motion, Motion::Stuck);
    // Sliding: v = (q − Q_o F_s/(P_s A)) (1 − P_L/P_s) / A, with q = K_v i once the valve
    // has settled (τ_v = 1.4 ms).
    let current = 2e-4;
    let mut out = sim.outputs();
    for _ in 0..50 {
        out = sim.step(current, &still()).unwrap();
    }
    assert_eq!(sim.state().motor_motion, Motion::Forward);
    let q = p.valve_flow_gain * current;
    let load_pressure = out.spring_force / p.piston_area;
    let want = (q - breakaway) * (1.0 - load_pressure / p.supply_pressure) / p.piston_area;
    // Tolerance: the valve lag has decayed to e^(−35); the rest is rounding.
    assert!(
        (out.motor_velocity / want - 1.0).abs() < 1e-9,
        "{} vs {want}",
        out.motor_velocity
    );
}

#[test]
fn hydraulic_piston_sticks_and_slips_when_its_sliding_friction_is_lower() {
    // F_s = 1 % and F_c = 0.5 % of P_s·A: the piston breaks loose when the valve's no-load
    // flow passes 1 % of Q_o (0.1 mA), then slides on the lower friction (q − 0.5 % Q_o) and
    // keeps sliding while the flow stays above 0.5 % (hysteresis); below it, it sticks.
    let mut p = hydraulic(None, None, FlowSaturation::Linear);
    p.spring = Spring::Linear { stiffness: 1000.0 }; // soft: the load pressure stays ≈ 0
    p.static_friction = 0.01 * p.supply_pressure * p.piston_area;
    p.coulomb_friction = 0.005 * p.supply_pressure * p.piston_area;
    let sliding_flow = 0.005 * p.max_flow;
    let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), Load::Fixed, 1e-3, 4).unwrap();
    // Runs `steps` periods at `current` (the valve settles: τ_v = 1.4 ms) and returns the
    // last outputs.
    let mut run = |current: f64, steps: usize| {
        let mut out = Outputs::default();
        for _ in 0..steps {
            out = sim.step(current, &still()).unwrap();
        }
        (out, sim.state().motor_motion)
    };
    let sliding = |out: &Outputs, current: f64| {
        let q = p.valve_flow_gain * current;
        let margin = 1.0 - out.spring_force / p.piston_area / p.supply_pressure;
        (q - sliding_flow) * margin / p.piston_area
    };
    // After 50 periods at `current`: in `want`, stuck exactly still or sliding at the
    // velocity of the flow past the sliding friction. Tolerance: the valve lag has decayed to
    // e^(−35); the rest is rounding.
    let mut expect = |current: f64, want: Motion, why: &str| {
        let (out, motion) = run(current, 50);
        assert_eq!(motion, want, "{why}");
        let velocity = if want == Motion::Stuck {
            0.0
        } else {
            sliding(&out, current)
        };
        assert!(
            (out.motor_velocity - velocity).abs() <= 1e-9 * velocity.abs(),
            "{why}: {} vs {velocity}",
            out.motor_velocity
        );
    };
    expect(
        0.75e-4,
        Motion::Stuck,
        "0.75 % of Q_o does not break it loose",
    );
    expect(1.5e-4, Motion::Forward, "1.5 % of Q_o breaks it loose");
    expect(
        0.75e-4,
        Motion::Forward,
        "back to 0.75 % of Q_o, below the breakaway flow but above the sliding one: hysteresis",
    );
    expect(
        0.25e-4,
        Motion::Stuck,
        "below the sliding friction's flow it sticks",
    );
}

#[test]
fn hydraulic_piston_stops_at_the_ends_of_its_stroke() {
    let mut p = hydraulic(None, None, FlowSaturation::Linear);
    p.stroke = Some(Stroke {
        min: -0.001,
        max: 0.002,
    });
    let k = 1600.0 * LB_PER_IN;
    let mut sim = Simulator::new(Actuator::Hydraulic(p), Load::Fixed, 1e-3, 8).unwrap();
    // Half the rated current retracts at ≈ 30 mm/s: the 1 mm takes ≈ 35 ms; 200 ms is plenty.
    let mut out = Outputs::default();
    for _ in 0..200 {
        out = sim.step(-0.005, &still()).unwrap();
        assert!(
            out.motor_position >= -0.001,
            "past the stop: {}",
            out.motor_position
        );
    }
    assert_eq!(out.motor_position, -0.001);
    assert_eq!(out.motor_velocity, 0.0);
    assert_eq!(out.drive, 0.0, "the valve's flow is blocked");
    assert!((out.spring_force + k * 0.001).abs() < 1e-9 * k);
    for _ in 0..400 {
        out = sim.step(0.005, &still()).unwrap();
        assert!(
            out.motor_position <= 0.002,
            "past the stop: {}",
            out.motor_position
        );
    }
    assert_eq!(out.motor_position, 0.002);
    assert_eq!(out.motor_velocity, 0.0);
}

#[test]
fn a_mass_without_an_end_stop_starts_hanging_from_the_closed_valve() {
    // At rest the piston is held by the closed valve at the bottom of its stroke and the
    // 18 kg mass hangs from the spring, which carries its weight: nothing moves.
    let (m, g) = (18.0, 9.81);
    let k = 1600.0 * LB_PER_IN;
    let mut p = hydraulic(None, None, FlowSaturation::Linear);
    p.stroke = Some(Stroke { min: 0.0, max: 0.1 });
    let load = Load::MassGravity {
        mass: m,
        gravity: g,
        end_stop: None,
    };
    let mut sim = Simulator::new(Actuator::Hydraulic(p), load, 1e-3, 4).unwrap();
    let rest = sim.state();
    assert_eq!(rest.motor_position, 0.0);
    assert!(
        (rest.load_position + m * g / k).abs() < 1e-15,
        "{}",
        rest.load_position
    );
    for _ in 0..100 {
        let out = sim.step(0.0, &still()).unwrap();
        // Rounding only: the spring force equals m g to the last bits.
        assert!((out.load_position - rest.load_position).abs() < 1e-12);
        assert!((out.spring_force - m * g).abs() < 1e-9);
    }
}

#[test]
fn a_mass_falling_onto_the_bottom_of_the_stroke_is_stopped_by_the_spring() {
    // The drop test of §4.4.3: the piston at the bottom of its stroke, the 18 kg mass still
    // falling at v = 0.76 m/s with the spring pulling F₀ = m g / 2 upwards. From then on the
    // mass and spring oscillate about m g: F(t) = m g + (F₀ − m g) cos ωt + v √(k m) sin ωt,
    // ω = √(k/m), so the peak is m g + √((F₀ − m g)² + k m v²) at ωt = atan2(v √(k m), F₀ − m g).
    let (m, g, v) = (18.0, 9.81, 0.76);
    let k = 1600.0 * LB_PER_IN;
    let f0 = 0.5 * m * g;
    let mut p = hydraulic(None, None, FlowSaturation::Linear);
    p.stroke = Some(Stroke { min: 0.0, max: 0.1 });
    let current = -0.002; // the valve keeps pushing the piston into its stop
    let load = Load::MassGravity {
        mass: m,
        gravity: g,
        end_stop: None,
    };
    let period = 1e-5;
    let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), load, period, 4).unwrap();
    sim.set_state(&State {
        motor_position: 0.0,
        valve_flow: p.valve_flow_gain * current,
        load_position: -f0 / k,
        load_velocity: -v,
        ..State::default()
    })
    .unwrap();
    let (mut peak, mut at) = (0.0f64, 0.0);
    for i in 1..=3000 {
        let out = sim.step(current, &still()).unwrap();
        assert_eq!(out.motor_position, 0.0, "the piston stays on its stop");
        if out.spring_force > peak {
            (peak, at) = (out.spring_force, i as f64 * period);
        }
    }
    let w = (k / m).sqrt();
    let want = m * g + ((f0 - m * g).powi(2) + k * m * v * v).sqrt();
    let want_at = (v * (k * m).sqrt()).atan2(f0 - m * g) / w;
    // Tolerances: the peak sampled every 10 µs of a 50 ms period (cos 2π·10⁻⁴ ≈ 1 − 2·10⁻⁷)
    // and RK4's error at 2.5 µs; the time to one sample.
    assert!(
        (peak / want - 1.0).abs() < 1e-6,
        "peak {peak} N vs {want} N"
    );
    assert!(
        (at - want_at).abs() <= period,
        "peak at {at} s vs {want_at} s"
    );
    // About 1.9 kN, 9.6 ms after the piston stopped: the order of fig. 4-20's spike.
    assert!((1800.0..2000.0).contains(&peak), "{peak}");
}

#[test]
fn hydraulic_flow_saturation_follows_eqs_4_9_and_4_10() {
    for law in [FlowSaturation::Linear, FlowSaturation::Sqrt] {
        // Soft spring so that the force hardly changes during the step; A2 = 0.15 in².
        let a2 = 0.15 * INCH * INCH;
        let mut p = hydraulic(None, Some(a2), law);
        p.spring = Spring::Linear { stiffness: 1000.0 };
        let a1 = p.piston_area;
        let force = 0.5 * p.supply_pressure * a1;
        let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), Load::Fixed, 1e-6, 1).unwrap();
        // Valve fully open (q₁ = Q_o), spring holding F = ½ P_s A₁ against extension.
        sim.set_state(&State {
            motor_position: force / 1000.0,
            valve_flow: p.max_flow,
            ..State::default()
        })
        .unwrap();
        let out = sim.step(p.current_limit, &still()).unwrap();
        let factor = match law {
            FlowSaturation::Linear => 0.5, // K_sat (P_s − P_L) = Q_o (1 − ½)
            FlowSaturation::Sqrt => 0.5f64.sqrt(), // C √(P_s − P_L) = Q_o √½
        };
        let want = p.max_flow * factor / a1;
        // Tolerance: the force changes by k_s·v·T ≈ 1e-3 N of 1290 N during the step.
        assert!(
            (out.motor_velocity / want - 1.0).abs() < 1e-5,
            "{law:?}: {out:?}"
        );
        // Retracting at no load: Q_o/A₂ (the smaller area moves faster).
        sim.set_state(&State {
            valve_flow: -p.max_flow,
            ..State::default()
        })
        .unwrap();
        let out = sim.step(-p.current_limit, &still()).unwrap();
        assert!((out.motor_velocity / (-p.max_flow / a2) - 1.0).abs() < 1e-5);
    }
}

#[test]
fn nonlinear_spring_curve_sets_the_force() {
    // A stiffening curve: 100 kN/m up to 5 mm, 300 kN/m beyond; held deflection via a
    // prescribed load.
    let curve = SpringCurve::new(vec![
        (-0.01, -2000.0),
        (0.0, 0.0),
        (0.005, 500.0),
        (0.01, 2000.0),
    ])
    .unwrap();
    let p = EmParams {
        spring: Spring::Curve(curve.clone()),
        ..em(0.0, 0.0)
    };
    let mut sim = Simulator::new(Actuator::Em(p), Load::Prescribed, 1e-3, 1).unwrap();
    for x in [-0.008, 0.003, 0.008] {
        let out = sim
            .step(
                0.0,
                &LoadInput {
                    position: -x,
                    velocity: 0.0,
                    force: 0.0,
                },
            )
            .unwrap();
        assert!((out.spring_force - curve.force(out.spring_deflection)).abs() < 1e-9);
        assert!((out.spring_deflection - (out.motor_position + x)).abs() < 1e-15);
    }
}

// ---------------------------------------------------------------------------------------
// The drop test (§4.4.3).

#[test]
fn drop_test_conserves_energy_to_the_impact_and_rebounds_with_the_restitution() {
    // The velocity source holding still (v_c = 0) with an 18 kg mass hanging on a 10 kN/m
    // spring; the end stop 10 mm below the release point (inside m_l g/k_s = 17.7 mm, so the
    // mass reaches it and finally rests on it).
    let (mass, g, k, h, e) = (18.0, 9.81, 1e4, 0.01, 0.5);
    let p = VelocitySourceParams::new(Spring::Linear { stiffness: k }, 1.0, 1e4, 1.0).unwrap();
    let load = Load::MassGravity {
        mass,
        gravity: g,
        end_stop: Some(EndStop {
            position: -h,
            restitution: e,
        }),
    };
    let period = 1e-3;
    let mut sim = Simulator::new(Actuator::VelocitySource(p), load, period, 10).unwrap();
    // Held by a hand carrying its weight: it does not move.
    let hold = LoadInput {
        force: mass * g,
        ..LoadInput::default()
    };
    for _ in 0..100 {
        let out = sim.step(0.0, &hold).unwrap();
        assert_eq!(out.load_position, 0.0);
        assert_eq!(out.load_velocity, 0.0);
    }
    // Released.
    let energy = |x: f64, v: f64| 0.5 * mass * v * v + 0.5 * k * x * x + mass * g * x;
    let e0 = energy(0.0, 0.0);
    // Eq. 4.31 with the spring's work ∫F dx = ½ k h² for F h: v_l = √(2h (g − k h/(2 m_l))).
    let v_impact = (2.0 * h * (g - k * h / (2.0 * mass))).sqrt();
    let e_after = e0 - 0.5 * mass * v_impact * v_impact * (1.0 - e * e);
    let mut impacts = 0;
    let mut previous_velocity = 0.0;
    let mut max_rebound: f64 = 0.0;
    for _ in 0..3000 {
        let out = sim.step(0.0, &still()).unwrap();
        assert!(out.load_position >= -h, "below the stop: {out:?}");
        if previous_velocity < 0.0 && out.load_velocity > 0.0 {
            impacts += 1;
        }
        let en = energy(out.load_position, out.load_velocity);
        if impacts == 0 {
            // Tolerance: RK4 with 0.1 ms sub-steps on a 3.7 Hz oscillation: ~1e-9 relative.
            assert!(
                (en - e0).abs() < 1e-7 * mass * g * h,
                "before impact: {en} vs {e0}"
            );
        } else if impacts == 1 && out.load_velocity > 0.0 {
            // Between the first and second impacts: the impact took (1 − e²) of the kinetic
            // energy at v_l (eq. 4.31); the event is located to 2⁻⁴⁸ of a sub-step.
            assert!(
                (en - e_after).abs() < 1e-6 * mass * g * h,
                "after impact: {en} vs {e_after}"
            );
            max_rebound = max_rebound.max(out.load_velocity);
        }
        previous_velocity = out.load_velocity;
    }
    assert!(impacts >= 2, "{impacts} impacts");
    // The rebound speed just after the impact is e·v_l; sampled a fraction of a step later,
    // gravity and the spring have slowed it a little (by < a_max·T = 0.01 m/s).
    assert!(max_rebound <= e * v_impact + 1e-9 && max_rebound > e * v_impact - 0.01);
    // The bounces die out and the mass comes to rest on the stop, exactly.
    let s = sim.state();
    assert!(s.load_on_stop);
    assert_eq!(s.load_position, -h);
    assert_eq!(s.load_velocity, 0.0);
}

// ---------------------------------------------------------------------------------------
// Determinism, allocation, API errors.

fn busy_run(sim: &mut Simulator) -> Vec<u64> {
    let mut bits = vec![];
    for k in 0..4000 {
        let t = k as f64 * sim.period();
        let cmd = 400.0 * (2.0 * PI * 3.0 * t).sin() + 100.0;
        let out = sim
            .step(
                cmd,
                &LoadInput {
                    force: 20.0 * (2.0 * PI * 11.0 * t).cos(),
                    ..LoadInput::default()
                },
            )
            .unwrap();
        bits.extend([
            out.spring_force.to_bits(),
            out.motor_position.to_bits(),
            out.motor_velocity.to_bits(),
            out.load_position.to_bits(),
            out.load_velocity.to_bits(),
            out.drive.to_bits(),
        ]);
    }
    bits
}

fn busy_simulator() -> Simulator {
    // Friction, saturation, gravity and an end stop: every event kind.
    let load = Load::MassGravity {
        mass: 18.0,
        gravity: 9.81,
        end_stop: Some(EndStop {
            position: -0.003,
            restitution: 0.3,
        }),
    };
    Simulator::new(Actuator::Em(em(30.0, 50.0)), load, 1e-3, 4).unwrap()
}

#[test]
fn two_runs_are_bit_identical_and_reset_restarts() {
    let mut a = busy_simulator();
    let mut b = busy_simulator();
    let run_a = busy_run(&mut a);
    assert_eq!(run_a, busy_run(&mut b));
    a.reset();
    assert_eq!(a.time(), 0.0);
    assert_eq!(run_a, busy_run(&mut a));
    // Not trivially constant: the run moved.
    assert!(run_a.windows(6).any(|w| w[1] != run_a[1]));
}

#[test]
fn step_does_not_allocate() {
    let mut sims = vec![
        busy_simulator(),
        Simulator::new(
            Actuator::Hydraulic(hydraulic(
                Some(valve_pair()),
                Some(1e-4),
                FlowSaturation::Sqrt,
            )),
            Load::FreeMass { mass: 18.0 },
            1e-3,
            8,
        )
        .unwrap(),
        Simulator::linear(Actuator::Em(em(0.0, 0.0)), Load::Prescribed, 1e-3).unwrap(),
    ];
    let mut coupled = coupled_pair();
    let mut outs = [Outputs::default(); 2];
    let before = allocations();
    for k in 0..500 {
        let f = if k % 2 == 0 { 300.0 } else { -200.0 };
        coupled.step_coupled(&[f, -f], &still(), &mut outs).unwrap();
    }
    assert_eq!(allocations() - before, 0);
    for sim in &mut sims {
        let input = LoadInput {
            position: 1e-3,
            velocity: 0.01,
            force: 5.0,
        };
        let before = allocations();
        for k in 0..500 {
            let _ = sim.step(if k % 2 == 0 { 300.0 } else { -0.005 }, &input);
            let _ = sim.state();
        }
        assert_eq!(allocations() - before, 0);
    }
}

#[test]
fn bad_parameters_and_inputs_are_typed_errors() {
    let e = Simulator::new(Actuator::Em(em(0.0, 0.0)), Load::Fixed, 0.0, 1).unwrap_err();
    assert!(e.to_string().contains("sim.period"), "{e}");
    let e = Simulator::new(Actuator::Em(em(0.0, 0.0)), Load::Fixed, 1e-3, 0).unwrap_err();
    assert!(e.to_string().contains("sim.substeps"), "{e}");
    let e = Simulator::new(
        Actuator::Em(EmParams {
            motor_mass: -1.0,
            ..em(0.0, 0.0)
        }),
        Load::Fixed,
        1e-3,
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("em.motor_mass"), "{e}");
    let stop_load = Load::MassGravity {
        mass: 1.0,
        gravity: 9.81,
        end_stop: Some(EndStop {
            position: -0.1,
            restitution: 0.5,
        }),
    };
    let e = Simulator::linear(Actuator::Em(em(0.0, 0.0)), stop_load, 1e-3).unwrap_err();
    assert!(e.to_string().contains("load.end_stop"), "{e}");

    let mut sim = Simulator::new(Actuator::Em(em(0.0, 0.0)), stop_load, 1e-3, 1).unwrap();
    let before = sim.state();
    let err = sim.step(f64::NAN, &still()).unwrap_err();
    assert!(matches!(
        err,
        InputError::NotFinite {
            input: "command",
            ..
        }
    ));
    let err = sim
        .step(
            0.0,
            &LoadInput {
                force: f64::INFINITY,
                ..LoadInput::default()
            },
        )
        .unwrap_err();
    assert!(matches!(
        err,
        InputError::NotFinite {
            input: "load.force",
            ..
        }
    ));
    let mut outs = [Outputs::default(); 2];
    let err = sim
        .step_coupled(&[0.0, 0.0], &still(), &mut outs)
        .unwrap_err();
    assert_eq!(
        err,
        InputError::WrongCount {
            expected: 1,
            got: 2
        }
    );
    assert_eq!(sim.state(), before);
    assert_eq!(sim.steps(), 0);
    let below = State {
        load_position: -0.2,
        ..State::default()
    };
    assert!(sim.set_state(&below).is_err());
    assert_eq!(sim.state(), before);
}

// ---------------------------------------------------------------------------------------
// Several actuators on one shared load.

fn coupled_pair() -> Simulator {
    let load = Load::MassGravity {
        mass: 18.0,
        gravity: 9.81,
        end_stop: Some(EndStop {
            position: -0.002,
            restitution: 0.4,
        }),
    };
    Simulator::coupled(
        vec![Actuator::Em(em(30.0, 50.0)), Actuator::Em(em(0.0, 0.0))],
        load,
        1e-3,
        4,
    )
    .unwrap()
}

#[test]
fn two_equal_actuators_on_one_mass_act_as_one_on_half_the_mass() {
    // By symmetry each of two identical, identically driven actuators carries half of the
    // mass: the same motion as one actuator on m_l/2.
    let p = em(0.0, 0.0);
    let mut pair = Simulator::coupled(
        vec![Actuator::Em(p.clone()), Actuator::Em(p.clone())],
        Load::FreeMass { mass: 18.0 },
        1e-3,
        4,
    )
    .unwrap();
    let mut single =
        Simulator::new(Actuator::Em(p), Load::FreeMass { mass: 9.0 }, 1e-3, 4).unwrap();
    let mut outs = [Outputs::default(); 2];
    for k in 0..2000 {
        let f = 300.0 * (2.0 * PI * 5.0 * k as f64 * 1e-3).sin();
        let input = LoadInput {
            force: 10.0,
            ..LoadInput::default()
        };
        pair.step_coupled(&[f, f], &input, &mut outs).unwrap();
        let one = single
            .step(
                f,
                &LoadInput {
                    force: 5.0,
                    ..LoadInput::default()
                },
            )
            .unwrap();
        assert_eq!(outs[0], outs[1]);
        // Tolerance: the same ODE written with the sum of two springs over m_l instead of
        // one over m_l/2 differs only by rounding.
        assert!((outs[0].load_position - one.load_position).abs() < 1e-12);
        assert!((outs[0].spring_force - one.spring_force).abs() < 1e-6);
    }
    assert!(outs[0].load_position.abs() > 1e-4, "it moved");
}

#[test]
fn coupled_actuators_share_the_load_and_are_deterministic() {
    let run = || {
        let mut sim = coupled_pair();
        let mut outs = [Outputs::default(); 2];
        let mut trace = vec![];
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let f = 500.0 * (2.0 * PI * 2.0 * t).sin();
            sim.step_coupled(&[f + 80.0, -0.5 * f + 100.0], &still(), &mut outs)
                .unwrap();
            // One load: both actuators see the same position and velocity.
            assert_eq!(outs[0].load_position, outs[1].load_position);
            assert_eq!(outs[0].load_velocity, outs[1].load_velocity);
            assert!(outs[0].load_position >= -0.002);
            trace.push([
                outs[0].spring_force,
                outs[1].spring_force,
                outs[0].load_position,
            ]);
        }
        trace
    };
    let a = run();
    let b = run();
    assert!(
        a.iter()
            .zip(&b)
            .all(|(x, y)| x.map(f64::to_bits) == y.map(f64::to_bits))
    );
    assert!(a.iter().any(|r| r[0] != r[1]), "the two actuators differ");
}

// ---------------------------------------------------------------------------------------
// Closed loops: the simulated plant under the thesis's control laws (computed here, once per
// period, from the outputs of the period before) against the analysis half's closed forms.

/// Runs `law(F_d, Ḟ_d, outputs) -> command` around `sim` with F_d = amplitude·sin ωt and
/// returns the fitted F_l/F_d.
fn closed_loop_response(
    sim: &mut Simulator,
    amplitude: f64,
    omega: f64,
    settle: f64,
    periods: usize,
    mut law: impl FnMut(f64, f64, &Outputs) -> f64,
) -> Complex<f64> {
    let period = sim.period();
    let settle_steps = (settle / period).ceil() as usize;
    let fit_steps = (periods as f64 * 2.0 * PI / omega / period).round() as usize;
    let (mut ts, mut ys) = (Vec::new(), Vec::new());
    let mut out = sim.outputs();
    for k in 0..settle_steps + fit_steps {
        let t = k as f64 * period;
        let fd = amplitude * (omega * t).sin();
        let fd_dot = amplitude * omega * (omega * t).cos();
        let command = law(fd, fd_dot, &out);
        out = sim.step(command, &still()).unwrap();
        if k >= settle_steps {
            ts.push(t + period);
            ys.push(out.spring_force);
        }
    }
    fit_sine(&ts, &ys, omega) / amplitude
}

fn tf_at(tf: &sea_model::tf::Tf, omega: f64) -> Complex<f64> {
    tf.eval(Complex::new(0.0, omega))
}

// Tolerance of the closed loops: the law is sampled every 10 µs, so the loop carries about
// half a period of extra delay (ω_c T/2 ≈ 1e-3 rad at most here), far inside 1 % and 1°.

#[test]
fn em_under_pd_control_follows_eq_5_7() {
    // κ = 4 (K_p = 16, ω_c = 4 ω_o), ζ_c = 0.707 (eq. 5.23).
    let p = em(0.0, 0.0);
    let k = 286e3;
    let kp = 16.0;
    let wc = 4.0 * (k / p.motor_mass).sqrt();
    let kd = (2.0 * 0.707 * wc * p.motor_mass - p.damping) / k;
    let tf = sea_model::analysis::em::closed_loop(&p, kp, kd, false).unwrap();
    for hz in [1.0, 10.0, 30.0, 60.0] {
        let omega = 2.0 * PI * hz;
        let mut sim = Simulator::new(Actuator::Em(p.clone()), Load::Fixed, 1e-5, 1).unwrap();
        // 5 N: the derivative term asks K_d Ḟ_d ≈ 210 N at 60 Hz, inside F_sat = 1350 N
        // (50 N would saturate the amplifier there).
        let measured = closed_loop_response(&mut sim, 5.0, omega, 0.3, 3, |fd, fd_dot, out| {
            // Eq. 5.1 with the error's derivative from the spring's rate k_s v_m.
            kp * (fd - out.spring_force) + kd * (fd_dot - k * out.motor_velocity)
        });
        let expected = tf_at(&tf, omega) * zoh_factor(omega, 1e-5);
        assert_close(measured, expected, &format!("EM PD loop at {hz} Hz"));
    }
}

#[test]
fn hydraulic_under_pi_control_follows_eq_4_7() {
    // Fig. 4-5's groups: κ = 2, I = 0.3 with ω_o = k_s K_sat / A² (eq. 4.13).
    let p = hydraulic(None, None, FlowSaturation::Sqrt);
    let ks = p.spring.nominal_stiffness();
    let omega_o = ks * p.k_sat() / (p.piston_area * p.piston_area);
    let k = 2.0 * omega_o * p.piston_area / (ks * p.valve_flow_gain);
    let ki = 0.3 * omega_o;
    let tf = sea_model::analysis::hydraulic::closed_loop(&p, k, ki).unwrap();
    for hz in [2.0, 10.0, 25.0, 60.0] {
        let omega = 2.0 * PI * hz;
        let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), Load::Fixed, 1e-5, 1).unwrap();
        let mut integral = 0.0;
        // 20 N: the load pressure changes the square-root law's flow by < 0.4 %, and only
        // in the second harmonic.
        let measured = closed_loop_response(&mut sim, 20.0, omega, 0.4, 3, |fd, _, out| {
            let e = fd - out.spring_force;
            integral += e * 1e-5;
            k * (e + ki * integral)
        });
        let expected = tf_at(&tf, omega) * zoh_factor(omega, 1e-5);
        assert_close(measured, expected, &format!("hydraulic PI loop at {hz} Hz"));
    }
}

#[test]
fn velocity_source_under_p_control_follows_eq_3_12() {
    let p = velocity_source();
    // ω_c = k_s K K_m = 4 ω_o, ω_o = k_s V_sat/F_sat (eq. 3.21).
    let k = 4.0 * p.k_sat();
    let tf = sea_model::analysis::minimal::closed_loop(&p, k).unwrap();
    for hz in [5.0, 50.0, 180.0, 400.0] {
        let omega = 2.0 * PI * hz;
        let mut sim =
            Simulator::new(Actuator::VelocitySource(p.clone()), Load::Fixed, 1e-5, 1).unwrap();
        let measured = closed_loop_response(&mut sim, 50.0, omega, 0.02, 3, |fd, _, out| {
            k * (fd - out.spring_force)
        });
        let expected = tf_at(&tf, omega) * zoh_factor(omega, 1e-5);
        assert_close(measured, expected, &format!("minimal P loop at {hz} Hz"));
    }
}

#[test]
fn linear_and_nonlinear_simulations_agree_where_linear() {
    // Prescribed motion (ramp input of the exact discretisation), a mass under gravity (its
    // constant term) and the third-order valve, at amplitudes far inside every limit.
    // (actuator, load, command amplitude, external force on the mass)
    let cases = [
        (Actuator::Em(em(0.0, 0.0)), Load::Prescribed, 20.0, 0.0),
        (
            Actuator::Em(em(0.0, 0.0)),
            Load::MassGravity {
                mass: 18.0,
                gravity: 9.81,
                end_stop: None,
            },
            20.0,
            2.0,
        ),
        // 10 nA: the load pressure's effect on the flow (F_l/(P_s A) ~ 1e-5) stays far
        // below the tolerance.
        (
            Actuator::Hydraulic(hydraulic(Some(valve_pair()), None, FlowSaturation::Linear)),
            Load::FreeMass { mass: 18.0 },
            1e-8,
            0.0,
        ),
    ];
    for (actuator, load, amplitude, force) in cases {
        let period = 1e-3;
        let mut exact = Simulator::linear(actuator.clone(), load, period).unwrap();
        let mut rk4 = Simulator::new(actuator, load, period, 20).unwrap();
        let mut scale: f64 = 0.0;
        let mut worst: f64 = 0.0;
        let mut worst_position: f64 = 0.0;
        for k in 0..1500 {
            let t = k as f64 * period;
            let input = LoadInput {
                position: 1e-5 * (2.0 * PI * 3.0 * t).sin(),
                velocity: 1e-5
                    * ((2.0 * PI * 3.0 * (t + period)).sin() - (2.0 * PI * 3.0 * t).sin())
                    / period,
                force,
            };
            let command = amplitude * (2.0 * PI * 7.0 * t).sin();
            let a = exact.step(command, &input).unwrap();
            let b = rk4.step(command, &input).unwrap();
            scale = scale.max(a.spring_force.abs());
            worst = worst.max((a.spring_force - b.spring_force).abs());
            worst_position = worst_position.max((a.load_position - b.load_position).abs());
        }
        // Tolerance: RK4 with 50 µs sub-steps against the exact discretisation (~1e-9), and
        // the flow law's load-pressure term at 10 nA (~1e-5).
        assert!(worst < 1e-4 * scale, "{load:?}: worst {worst} of {scale}");
        assert!(
            worst_position < 1e-9,
            "{load:?}: load position off by {worst_position}"
        );
        assert!(scale > 0.0);
    }
}

#[test]
fn closed_loop_drop_test_splits_gravity_between_the_load_and_the_equivalent_mass() {
    // Fig. 4-18/4-19: an 18 kg mass hangs from the hydro-elastic actuator under PI control,
    // held (F_d = m_l g), then F_d = 0. The actuator's low-frequency impedance is the
    // equivalent mass m_eq = A/(K K_i K_v) (eq. 4.21), which gravity must accelerate too, so
    // the spring keeps pulling up with F ≈ m_l g · m_eq/(m_l + m_eq) while the mass falls
    // (the thesis: ~20 lb of 40 lb with m_eq ≈ m_l = 20 kg).
    let p = hydraulic(None, None, FlowSaturation::Sqrt);
    let (ml, g, m_eq, ki) = (18.0, 9.81, 20.0, 50.0);
    let k = p.piston_area / (m_eq * ki * p.valve_flow_gain);
    let h = 0.05;
    let load = Load::MassGravity {
        mass: ml,
        gravity: g,
        end_stop: Some(EndStop {
            position: -h,
            restitution: 0.3,
        }),
    };
    let period = 1e-4;
    let mut sim = Simulator::new(Actuator::Hydraulic(p.clone()), load, period, 1).unwrap();
    let ks = p.spring.nominal_stiffness();
    sim.set_state(&State {
        motor_position: ml * g / ks,
        ..State::default()
    })
    .unwrap();
    let mut integral = 0.0;
    let mut out = sim.outputs();
    let mut step = |fd: f64, out: &Outputs, sim: &mut Simulator| {
        let e = fd - out.spring_force;
        integral += e * period;
        sim.step(k * (e + ki * integral), &still()).unwrap()
    };
    for _ in 0..500 {
        out = step(ml * g, &out, &mut sim);
        assert_eq!(out.load_position, 0.0, "held still");
    }
    let (mut t, mut forces, mut impact_velocity) = (0.0, vec![], None);
    for _ in 0..5000 {
        let before = out;
        out = step(0.0, &out, &mut sim);
        t += period;
        if impact_velocity.is_none() && before.load_velocity < 0.0 && out.load_velocity >= 0.0 {
            impact_velocity = Some(-before.load_velocity);
            break;
        }
        forces.push((t, out.spring_force));
    }
    let v_impact = impact_velocity.expect("the mass reached the stop");
    let fall = t;
    let f_eq = ml * g * m_eq / (ml + m_eq);
    // The force in the second half of the fall, after the release transient.
    let late: Vec<f64> = forces
        .iter()
        .filter(|(ti, _)| *ti > 0.5 * fall)
        .map(|&(_, f)| f)
        .collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    // Tolerance 10 %: m_eq is the impedance's low-frequency asymptote; the fall lasts only
    // a few closed-loop time constants, and the integrator is still settling.
    assert!(
        (mean / f_eq - 1.0).abs() < 0.1,
        "mean pull {mean} N vs {f_eq} N"
    );
    // Eq. 4.31 with that force: v_l = √(2h (g − F/m_l)).
    let v_pred = (2.0 * h * (g - f_eq / ml)).sqrt();
    assert!(
        (v_impact / v_pred - 1.0).abs() < 0.1,
        "v {v_impact} vs {v_pred}"
    );
    // The fall time of the split acceleration g m_l/(m_l + m_eq): √(2h/a).
    let t_pred = (2.0 * h * (ml + m_eq) / (ml * g)).sqrt();
    assert!(
        (fall / t_pred - 1.0).abs() < 0.1,
        "fall {fall} s vs {t_pred} s"
    );
}

#[test]
fn a_mass_starts_on_an_end_stop_above_the_origin_and_stays_there() {
    let load = Load::MassGravity {
        mass: 5.0,
        gravity: 9.81,
        end_stop: Some(EndStop {
            position: 0.01,
            restitution: 0.5,
        }),
    };
    let mut sim = Simulator::new(Actuator::Em(em(30.0, 50.0)), load, 1e-3, 2).unwrap();
    let s = sim.state();
    assert!(s.load_on_stop);
    assert_eq!((s.load_position, s.motor_position), (0.01, 0.01));
    for _ in 0..200 {
        let out = sim.step(0.0, &still()).unwrap();
        assert_eq!(out.load_position, 0.01);
        assert_eq!(out.spring_force, 0.0);
    }
    // Lifted by the actuator (100 N against 49 N of weight) it leaves the stop.
    let mut left = false;
    for _ in 0..200 {
        left |= sim.step(100.0, &still()).unwrap().load_position > 0.01;
    }
    assert!(left && !sim.state().load_on_stop);
}
