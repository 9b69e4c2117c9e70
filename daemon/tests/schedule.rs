//! Gain scheduling for a nonlinear spring (thesis §6.1.2), run by the RT core against the
//! emulated drive (lockstep, in-process): a small force step at a stiff operating point
//! rings like the same step at the soft one when the gains are scheduled with the local
//! stiffness, and clearly faster when they are not.
//!
//! The spring stiffens fourfold at 2 mm: k = 143 kN/m within ±2 mm, 572 kN/m beyond. The
//! EM actuator of table 5.1 (m_m = 128 kg, b_m = 2500 N·s/m) under PD, K_p = 16,
//! K_d = 0.08 s, no feedforward. Each measured first-peak time is compared with
//! `sea_model::discrete`'s prediction for the loop linearised at the operating point: a
//! linear spring of the local stiffness with the gains the daemon runs there (× 143/572
//! when scheduled). The scheduled stiff loop is not exactly the soft one: the `+1` of
//! `K_p + 1` (eq. 5.5) is not scaled.

mod common;

use common::step::predicted;
use common::{CLIENT, Harness};
use sea_config::RobotConfig;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

fn robot(gain_scheduling: bool) -> String {
    format!(
        r#"
[instance]
name = "schedule"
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
spring = {{ curve = [[-0.008, -3718.0], [-0.002, -286.0], [0.0, 0.0], [0.002, 286.0], [0.008, 3718.0]] }}
em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }}
limits = {{ force = 1350.0, deflection = 0.0075, command = 1350.0 }}
control = {{ law = "pd", kp = 16.0, kd = 0.08, feedforward = false, derivative_filter_hz = 200.0, gain_scheduling = {gain_scheduling} }}
load = {{ kind = "fixed" }}
"#
    )
}

/// The cycle of the first peak of an underdamped step response: the middle of the run of
/// samples equal to the largest (the quantised sensor makes the top of a peak flat for a
/// few cycles).
fn peak_index(y: &[f64]) -> f64 {
    let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let first = y.iter().position(|&v| v == max).unwrap_or(0);
    let last = first + y[first..].iter().take_while(|&&v| v == max).count() - 1;
    (first + last) as f64 / 2.0
}

/// Holds `bias` N until settled, steps to `bias + 20` N and returns the cycle (0 = the first
/// cycle after the step was sent, as `step::predicted` counts) of the measured first peak.
fn first_peak_after_step(h: &mut Harness, bias: f64) -> f64 {
    let hold = |h: &mut Harness, f: f64, n: usize| -> Vec<f64> {
        (0..n)
            .map(|k| {
                h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(f))]);
                h.cycle();
                let t = h.tele(0);
                assert_eq!(
                    t.state(),
                    Some(ActuatorState::Enabled),
                    "cycle {k} at {f} N"
                );
                t.measured_force
            })
            .collect()
    };
    // ζω ≥ 50 1/s in every case below: 600 ms is 30 time constants of the ringing.
    hold(h, bias, 600);
    peak_index(&hold(h, bias + 20.0, 60))
}

/// The predicted first-peak cycle of the loop linearised at stiffness `k` with gains
/// `kp`, `kd`.
fn predicted_peak(k: f64, kp: f64, kd: f64) -> f64 {
    let text = robot(false)
        .replace(
            "spring = { curve = [[-0.008, -3718.0], [-0.002, -286.0], [0.0, 0.0], [0.002, 286.0], [0.008, 3718.0]] }",
            &format!("spring = {{ stiffness = {k} }}"),
        )
        .replace("kp = 16.0, kd = 0.08", &format!("kp = {kp}, kd = {kd}"));
    let config = RobotConfig::parse(&text, "linearised.toml").unwrap_or_else(|e| panic!("{e}"));
    peak_index(&predicted(&config, 0, 20.0, 60))
}

fn peaks(gain_scheduling: bool) -> (f64, f64) {
    let mut h = Harness::parse(&robot(gain_scheduling));
    h.bring_up();
    h.enable(0);
    // Soft point: F_d = 100 N holds F_l = 16/17·100 = 94 N, 0.66 mm of deflection. Stiff
    // point: F_d = 450 N holds 424 N, 2.24 mm, with the step's overshoot still above 2 mm.
    // Not higher: the unscheduled law's command at the step (K_p·e ≈ 424 N held, +320 N for
    // the step, +400 N of derivative kick) must stay under the 1350 N clamp, or saturation
    // and not stiffness would set the response.
    let soft = first_peak_after_step(&mut h, 100.0);
    let stiff = first_peak_after_step(&mut h, 450.0);
    (soft, stiff)
}

/// Runs [`peaks`] and checks both first peaks against the linearised model (the stiff point
/// with gains `stiff_gains` = (K_p, K_d) as the law applies them there); returns stiff/soft.
fn peak_ratio_against_the_model(scheduled: bool, stiff_gains: (f64, f64)) -> f64 {
    let (soft, stiff) = peaks(scheduled);
    let (p_soft, p_stiff) = (
        predicted_peak(143_000.0, 16.0, 0.08),
        predicted_peak(572_000.0, stiff_gains.0, stiff_gains.1),
    );
    println!(
        "scheduled {scheduled}: first peak at cycle {soft} soft (model {p_soft}), {stiff} stiff \
         (model {p_stiff})"
    );
    // ±1 cycle: the top of the peak is flat for a few cycles, and where the sensor's 1 µm
    // steps (0.14 N soft, 0.57 N stiff) cut it moves its middle by up to one.
    assert!(
        (soft - p_soft).abs() <= 1.0,
        "soft: {soft} vs model {p_soft}"
    );
    assert!(
        (stiff - p_stiff).abs() <= 1.0,
        "stiff: {stiff} vs model {p_stiff}"
    );
    stiff / soft
}

#[test]
fn scheduled_gains_keep_the_loop_s_speed_at_a_stiffer_operating_point() {
    // Scheduled, the stiff point runs K_p and K_d scaled by 143/572.
    let ratio = peak_ratio_against_the_model(true, (4.0, 0.02));
    // The point of scheduling: within 15 % of the soft loop's speed (the unscaled +1).
    assert!((0.85..=1.15).contains(&ratio), "ratio {ratio}");
}

#[test]
fn without_scheduling_the_stiffer_point_rings_twice_as_fast() {
    let ratio = peak_ratio_against_the_model(false, (16.0, 0.08));
    // And the difference scheduling removes is large: well outside the 15 % above.
    assert!(ratio < 0.7, "ratio {ratio}");
}
