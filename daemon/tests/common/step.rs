//! Each force law's closed-loop step response, run by the RT core against the emulated
//! drive (lockstep), compared with `sea-model`'s discrete-time prediction of the same loop
//! (`sea_model::discrete`: exact ZOH plant, one period of command delay, the laws'
//! difference equations). Run over the loopback hub by `control.rs` and over vcan by
//! `vcan.rs`: the same loop, the same tolerances.
//!
//! The emulator is not the model: it integrates its plant in 50 µs micro-steps, quantises
//! the deflection sensor (1 µm by default), and its hydraulic valve has the square-root
//! flow law (eq. 4.9) where the prediction is linear (eq. 4.10). The tolerances below say
//! how much each of these is allowed to account for.

use sea_bus::CanBus;
use sea_config::RobotConfig;
use sea_config::to_model::ModelActuator;
use sea_model::discrete::DiscreteLoop;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

use super::{CLIENT, Harness};

/// The predicted F_l[k] for a step of `step` N in F_d at k = 0.
pub fn predicted(config: &RobotConfig, index: usize, step: f64, n: usize) -> Vec<f64> {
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
pub fn measured<B: CanBus>(h: &mut Harness<B>, index: usize, step: f64, n: usize) -> Vec<f64> {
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

/// Asserts that `measured` stays within `tolerance` of `predicted` at every sample.
pub fn compare(name: &str, measured: &[f64], predicted: &[f64], tolerance: f64) {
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

/// The PD step on [`robots::EM`](super::robots::EM) (`h` built from it).
pub fn pd_step<B: CanBus>(mut h: Harness<B>) {
    // 5 N: the first command's derivative kick (1 − e^(−ω_d T))·K_d·e/T ≈ 570 N, plus K_p·e + F_d = 85 N,
    // stays below the 1350 N command limit, so the loop stays linear like the prediction
    // (at 100 N the kick saturates the command).
    //
    // The derivative is filtered at 200 Hz as in the EM prototype; sea_model::discrete
    // predicts sea-control's exact-pole filter (e^(−ω_d T)), so the comparison covers it.
    let step = 5.0;
    let n = 300;
    let p = predicted(&h.config, 0, step, n);
    let m = measured(&mut h, 0, step, n);
    // The first two samples are exactly zero in both: one period of command delay, then the
    // plant's response to the first held command is only visible at the next SYNC.
    assert_eq!(p[0], 0.0);
    assert!(m[0].abs() < 0.3 && m[1].abs() < 0.3, "{:?}", &m[..3]);
    // Tolerance: 3 % of the step for the emulator's micro-step integration + 2 quanta of
    // the TPDO's 0.5 µm deflection resolution (2 · 0.143 N).
    compare("PD", &m, &p, 0.03 * step + 2.0 * 0.143);
    h.assert_no_lost_frames();
}

/// The PI step on [`robots::HYDRO`](super::robots::HYDRO) (`h` built from it).
pub fn pi_step<B: CanBus>(mut h: Harness<B>) {
    // Without dither (the prediction has none), and with equal piston areas both ways: the
    // prototype's retract area (0.97 cm² against 1.29 cm²) makes the plant piecewise linear,
    // and after the first overshoot, when the piston reverses, the response leaves the
    // linear prediction by ≈ 11 % of the step whatever its size. 100 N is 0.78 MPa across
    // the piston, 4 % of the supply pressure: the square-root flow law differs from the
    // linear one by ≈ 2 %.
    let step = 100.0;
    let n = 400;
    let p = predicted(&h.config, 0, step, n);
    let m = measured(&mut h, 0, step, n);
    // Tolerance: 4 % of the step (flow law and integration) + 2 sensor quanta (0.28 N each).
    compare("PI", &m, &p, 0.04 * step + 2.0 * 0.14);
    // The integrator removes the steady-state error (PI, fig. 4-12).
    assert!((m[n - 1] - step).abs() < 0.02 * step);
    h.assert_no_lost_frames();
}

/// The P step on examples/minimal.toml (`h` built from it).
pub fn p_step<B: CanBus>(mut h: Harness<B>) {
    // The velocity source of examples/minimal.toml: K = 2.513e-3 (m/s)/N, k_s = 50 kN/m. A
    // 20 N step asks 0.05 m/s, below the 0.2 m/s velocity limit.
    let step = 20.0;
    let n = 200;
    let p = predicted(&h.config, 0, step, n);
    let m = measured(&mut h, 0, step, n);
    // Tolerance: 2 % + 2 quanta (1 µm · 50 kN/m = 0.05 N each).
    compare("P", &m, &p, 0.02 * step + 2.0 * 0.05);
    h.assert_no_lost_frames();
}
