//! Each force law's closed-loop step response, run by the RT core against the emulated
//! drive (lockstep, in-process over the loopback hub), compared with `sea-model`'s
//! discrete-time prediction of the same loop; the steps, their tolerances and why are in
//! `common/step.rs` (`vcan.rs` runs the same over SocketCAN). And the impedance setpoint,
//! dither and design targets.

mod common;

use common::{CLIENT, Harness, robots, step};
use sea_config::RobotConfig;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

#[test]
fn pd_step_matches_the_discrete_prediction() {
    step::pd_step(Harness::parse(robots::EM));
}

#[test]
fn pi_step_matches_the_discrete_prediction() {
    step::pi_step(Harness::parse(robots::HYDRO));
}

#[test]
fn p_step_matches_the_discrete_prediction() {
    step::p_step(Harness::example("minimal.toml"));
}

#[test]
fn impedance_setpoint_is_evaluated_every_cycle_against_the_measurement() {
    let mut h = Harness::parse(robots::EM);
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
