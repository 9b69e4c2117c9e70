//! Each force law's closed-loop step response, run by the RT core against the emulated
//! drive (lockstep, in-process), compared with `sea-model`'s discrete-time prediction of
//! the same loop (`sea_model::discrete`: exact ZOH plant, one period of command delay, the
//! laws' difference equations).
//!
//! The emulator is not the model: it integrates its plant in 50 µs micro-steps, quantises
//! the deflection sensor (1 µm by default), and its hydraulic valve has the square-root
//! flow law (eq. 4.9) where the prediction is linear (eq. 4.10). The tolerances below say
//! how much each of these is allowed to account for.

mod common;

use common::{CLIENT, Harness};
use sea_config::RobotConfig;
use sea_config::to_model::ModelActuator;
use sea_model::discrete::DiscreteLoop;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

/// The predicted F_l[k] for a step of `step` N in F_d at k = 0.
fn predicted(config: &RobotConfig, index: usize, step: f64, n: usize) -> Vec<f64> {
    let m = ModelActuator::from_config(config, index).unwrap_or_else(|e| panic!("{e}"));
    let l = DiscreteLoop::new(&m.actuator, &m.controller, &m.filters, config.rt().period_s)
        .unwrap_or_else(|e| panic!("{e}"));
    let ss = &l.closed_loop;
    let mut x = nalgebra::DVector::<f64>::zeros(ss.a.nrows());
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        y.push(ss.c.dot(&x) + ss.d * step);
        x = &ss.a * &x + &ss.b * step;
    }
    y
}

/// Runs the step on actuator `index` and returns the measured force per cycle from the
/// cycle the step was applied.
fn measured(h: &mut Harness, index: usize, step: f64, n: usize) -> Vec<f64> {
    h.bring_up();
    h.enable(index);
    for _ in 0..50 {
        h.send_setpoints(CLIENT, &[(index, ActuatorSetpoint::force(0.0))]);
        h.cycle();
    }
    let mut y = Vec::with_capacity(n);
    for k in 0..n {
        h.send_setpoints(CLIENT, &[(index, ActuatorSetpoint::force(step))]);
        h.cycle();
        let t = h.tele(index);
        assert_eq!(t.state(), Some(ActuatorState::Enabled), "cycle {k}");
        assert_eq!(t.desired_force, step);
        y.push(t.measured_force);
    }
    y
}

fn compare(name: &str, measured: &[f64], predicted: &[f64], tolerance: f64) {
    let (k, worst) = measured
        .iter()
        .zip(predicted)
        .map(|(m, p)| (m - p).abs())
        .enumerate()
        .fold(
            (0, 0.0f64),
            |(bk, b), (k, d)| if d > b { (k, d) } else { (bk, b) },
        );
    eprintln!(
        "{name}: worst |measured − predicted| = {worst:.3} N at k = {k} (tolerance {tolerance:.3} N); \
         final measured {:.2} N, predicted {:.2} N",
        measured.last().unwrap(),
        predicted.last().unwrap()
    );
    assert!(
        worst <= tolerance,
        "{name}: at k = {k} measured {:.3} N, predicted {:.3} N",
        measured[k],
        predicted[k]
    );
}

const EM: &str = r#"
[instance]
name = "pd"
[rt]
rate_hz = 1000.0
[[bus]]
name = "b"
interface = "vcan0"
[[actuator]]
name = "em"
bus = "b"
node_id = 1
kind = "em"
spring = { stiffness = 286000.0 }
em = { motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }
limits = { force = 1350.0, deflection = 0.005, command = 1350.0 }
control = { law = "pd", kp = 16.0, kd = 0.16, feedforward = true, derivative_filter_hz = 200.0 }
load = { kind = "fixed" }
sim = { sensor_resolution = 0.5e-6 }
"#;

#[test]
fn pd_step_matches_the_discrete_prediction() {
    // 5 N: the first command's derivative kick (1 − e^(−ω_d T))·K_d·e/T ≈ 570 N, plus K_p·e + F_d = 85 N,
    // stays below the 1350 N command limit, so the loop stays linear like the prediction
    // (at 100 N the kick saturates the command).
    //
    // The derivative is filtered at 200 Hz as in the EM prototype; sea_model::discrete
    // predicts sea-control's exact-pole filter (e^(−ω_d T)), so the comparison covers it.
    let step = 5.0;
    let n = 300;
    let config = RobotConfig::parse(EM, "pd.toml").unwrap();
    let p = predicted(&config, 0, step, n);
    let mut h = Harness::new(config);
    let m = measured(&mut h, 0, step, n);
    // The first two samples are exactly zero in both: one period of command delay, then the
    // plant's response to the first held command is only visible at the next SYNC.
    assert_eq!(p[0], 0.0);
    assert!(m[0].abs() < 0.3 && m[1].abs() < 0.3, "{:?}", &m[..3]);
    // Tolerance: 3 % of the step for the emulator's micro-step integration + 2 quanta of
    // the TPDO's 0.5 µm deflection resolution (2 · 0.143 N).
    compare("PD", &m, &p, 0.03 * step + 2.0 * 0.143);
}

const HYDRO: &str = r#"
[instance]
name = "pi"
[rt]
rate_hz = 1000.0
[[bus]]
name = "b"
interface = "vcan0"
fd = true
data_bitrate = 5000000
[[actuator]]
name = "hydro"
bus = "b"
node_id = 1
kind = "hydraulic"
spring = { stiffness = 280200.0 }
hydraulic = { piston_area = 1.2903e-4, piston_area_retract = 1.2903e-4, valve_flow_gain = 1.9664e-2, valve_time_constant = 1.420e-3, supply_pressure = 2.0684e7, max_flow = 1.9664e-4, current_limit = 0.010 }
limits = { force = 2500.0, deflection = 0.0094, command = 0.010 }
control = { law = "pi", kp = 7.494e-6, ki = 50.0 }
load = { kind = "fixed" }
sim = { sensor_resolution = 0.5e-6 }
"#;

#[test]
fn pi_step_matches_the_discrete_prediction() {
    // Without dither (the prediction has none), and with equal piston areas both ways: the
    // prototype's retract area (0.97 cm² against 1.29 cm²) makes the plant piecewise linear,
    // and after the first overshoot, when the piston reverses, the response leaves the
    // linear prediction by ≈ 11 % of the step whatever its size. 100 N is 0.78 MPa across
    // the piston, 4 % of the supply pressure: the square-root flow law differs from the
    // linear one by ≈ 2 %.
    let step = 100.0;
    let n = 400;
    let config = RobotConfig::parse(HYDRO, "pi.toml").unwrap();
    let p = predicted(&config, 0, step, n);
    let mut h = Harness::new(config);
    let m = measured(&mut h, 0, step, n);
    // Tolerance: 4 % of the step (flow law and integration) + 2 sensor quanta (0.28 N each).
    compare("PI", &m, &p, 0.04 * step + 2.0 * 0.14);
    // The integrator removes the steady-state error (PI, fig. 4-12).
    assert!((m[n - 1] - step).abs() < 0.02 * step);
}

#[test]
fn p_step_matches_the_discrete_prediction() {
    // The velocity source of examples/minimal.toml: K = 2.513e-3 (m/s)/N, k_s = 50 kN/m. A
    // 20 N step asks 0.05 m/s, below the 0.2 m/s velocity limit.
    let step = 20.0;
    let n = 200;
    let config = RobotConfig::from_file(common::example_path("minimal.toml")).unwrap();
    let p = predicted(&config, 0, step, n);
    let mut h = Harness::new(config);
    let m = measured(&mut h, 0, step, n);
    // Tolerance: 2 % + 2 quanta (1 µm · 50 kN/m = 0.05 N each).
    compare("P", &m, &p, 0.02 * step + 2.0 * 0.05);
}

#[test]
fn impedance_setpoint_is_evaluated_every_cycle_against_the_measurement() {
    let config = RobotConfig::parse(EM, "pd.toml").unwrap();
    let mut h = Harness::new(config);
    h.bring_up();
    h.enable(0);
    // F_d = force_ff + kp·(position − x) + kd·(velocity − v), x and v the load's (fixed: 0).
    for _ in 0..50 {
        h.send_setpoints(
            CLIENT,
            &[(
                0,
                ActuatorSetpoint::impedance(10.0, 20_000.0, 100.0, 0.002, 0.01),
            )],
        );
        h.cycle();
    }
    let t = h.tele(0);
    let x = t.load_position;
    let v = t.load_velocity;
    let expected = 10.0 + 20_000.0 * (0.002 - x) + 100.0 * (0.01 - v);
    assert!(
        (t.desired_force - expected).abs() < 1e-9,
        "{} vs {expected}",
        t.desired_force
    );
    assert!(
        (t.desired_force - 51.0).abs() < 0.5,
        "fixed load: x ≈ 0, v ≈ 0"
    );
    assert_eq!(t.mode, 2, "impedance mode in telemetry");
}

#[test]
fn pi_dither_shows_in_the_command() {
    // sim-robot's hydraulic actuator dithers at 100 Hz with 0.1 mA (1 % of rated current).
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(1);
    let mut peak: f64 = 0.0;
    for _ in 0..20 {
        h.send_setpoints(CLIENT, &[(1, ActuatorSetpoint::force(0.0))]);
        h.cycle();
        peak = peak.max(h.tele(1).command.abs());
    }
    // Error ≈ 0 at zero force, so the command is the dither (± the small PI term).
    assert!(peak > 0.8e-4 && peak < 0.5e-3, "peak command {peak} A");
}

#[test]
fn design_targets_become_gains() {
    // examples/em-prototype.toml designs its PD from a 30 Hz bandwidth: K_p ≈ 15.9 (eq. 5.22).
    let config = RobotConfig::from_file(common::example_path("em-prototype.toml")).unwrap();
    let plan = sead::rtconfig::RtPlan::from_config(&config).unwrap_or_else(|e| panic!("{e}"));
    let sea_control::Gains::Pd(g) = plan.actuators[0].law.gains() else {
        panic!("PD expected")
    };
    assert!((g.kp - 15.9).abs() < 0.05, "K_p = {}", g.kp);
}
