//! Scenario 6: the drop test of §4.4.3 (figs. 4-18 to 4-21). The hydro-elastic prototype
//! (PI) holds an 18 kg mass against gravity h above its end stop (an impedance setpoint lifts
//! it there: F_d = m g + k (h − x_l) − b v_l, evaluated by sead every cycle), then the
//! desired force is set to zero and the mass falls onto the stop.
//!
//! Checked, as the thesis does it (eq. 4.31): the velocity just before impact against the
//! work–energy balance v = √(2 Δx (g − F̄/m)) with the fall Δx and the mean upward pull F̄ of
//! the spring during the fall measured; and that pull — the actuator's impedance (fig. 4-19:
//! the gravity force shared between the load and the actuator's equivalent mass) — against
//! the thesis's "roughly 20 lb" reading.
//!
//! What the emulator cannot reproduce: the thesis's stop is the end of the actuator's own
//! stroke, so the impact decelerates the load through the spring (J = area under the spring
//! force ≈ m v, fig. 4-20). sea-model's `mass_gravity` end stop is under the load: the
//! impact goes into the stop (velocity reversed with the restitution), and the spring only
//! sees the piston running on after the load stopped. The spring's peak force and power at
//! impact are therefore written to the CSV and plot but not compared with figs. 4-20/4-21.

use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_fd};
use sea_plot::{Marker, Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

const MASS: f64 = 18.0;
const G: f64 = 9.81;
/// Hold height above the stop, m: the thesis's v_l = 0.7 m/s with its 20 lb pull gives
/// h = v²/(2(g − F/m)) ≈ 5 cm (eq. 4.31).
const HEIGHT: f64 = 0.05;
/// The lifting impedance: 3 kN/m and 400 N·s/m on 18 kg (ζ ≈ 0.86, settles in ≈ 0.4 s).
const LIFT_K: f64 = 3000.0;
const LIFT_B: f64 = 400.0;

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s6_drop_test_energy_balance() {
    let _vcan = exclusive_vcan();
    let mut text = robot::header("hil-s6", 1000.0, &[BusDef::new("fd", &vcan_fd(), true)]);
    text += &robot::hydro(
        "hydro",
        "fd",
        1,
        robot::HYDRO_PI,
        &format!(
            "kind = \"mass_gravity\", mass = {MASS:?}, gravity = {G:?}, end_stop = 0.0, restitution = 0.3"
        ),
        0.97e-4,
        "",
    );
    let mut rig = Rig::start(
        "s6_drop",
        &text,
        &[SimSpec {
            bus: "fd".into(),
            faults: vec![],
        }],
    );
    let period = rig.config().rt().period_s;
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(1);
    claim_and_enable(&mut client, mask);
    let hold = ActuatorSetpoint::impedance(MASS * G, LIFT_K, LIFT_B, HEIGHT, 0.0);
    let lifted = drive(&mut client, 1500, |_, _| Some(vec![(0, hold)]));
    let held = lifted.last().expect("frames").actuators[0];
    assert!(
        (held.load_position - HEIGHT).abs() < 0.1 * HEIGHT,
        "the mass is held at {} m, not {HEIGHT} m",
        held.load_position
    );
    let fall = drive(&mut client, 700, |_, _| {
        Some(vec![(0, ActuatorSetpoint::force(0.0))])
    });
    drop(client);
    rig.stop();

    // Release: the first frame with F_d = 0; impact: the first frame after it with the load
    // on the stop or moving up (rebound).
    let release = fall
        .iter()
        .position(|s| s.actuators[0].desired_force == 0.0)
        .expect("release seen");
    let impact = fall[release..]
        .iter()
        .position(|s| {
            s.actuators[0].load_velocity >= 0.0 && s.actuators[0].load_position < 0.5 * HEIGHT
        })
        .map(|i| i + release)
        .expect("impact seen");
    assert!(impact > release + 1, "frames during the fall");
    let before = &fall[impact - 1].actuators[0];
    let x0 = fall[release].actuators[0].load_position;
    let dx = x0 - before.load_position;
    // Mean upward spring pull over the fall's received frames (F_l > 0 pushes the load up).
    let pulls: Vec<f64> = fall[release..impact]
        .iter()
        .map(|s| s.actuators[0].measured_force)
        .collect();
    let pull = pulls.iter().sum::<f64>() / pulls.len() as f64;
    let v_model = (2.0 * dx * (G - pull / MASS)).sqrt();
    let v_meas = -before.load_velocity;
    eprintln!(
        "s6: released at cycle {}, last frame before impact at cycle {} ({} frames in the fall); \
         fell {dx:.4} m, mean pull {pull:.1} N, v {v_meas:.3} m/s (eq. 4.31: {v_model:.3})",
        fall[release].cycle,
        fall[impact - 1].cycle,
        impact - release
    );
    let mut results = Results::new("s6_drop");
    results.check(
        "eq. 4.31, fig. 4-20",
        "velocity just before impact (m/s)",
        "0.7",
        v_model,
        v_meas,
        // 5 %: eq. 4.31 takes the pull as constant; it varies during the fall (the
        // actuator's impedance is a mass and damper, not a constant force), and its time
        // average (what is measured) weighs the slow start more than the distance average
        // the work needs.
        0.05 * v_model,
        "5 %: eq. 4.31's constant pull vs the time-averaged measured one",
    );
    results.check(
        "eq. 4.31, fig. 4-20",
        "momentum at impact m·v (kg·m/s)",
        "13 (J = 12 from the spring)",
        MASS * v_model,
        MASS * v_meas,
        0.05 * MASS * v_model,
        "as the velocity",
    );
    // Spring energy and power through the impact (fig. 4-21), for the record.
    let ks = 280200.0;
    let mut csv = Vec::new();
    let mut force = Vec::new();
    let mut power = Vec::new();
    let t0 = fall[impact].cycle;
    for w in fall.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let e0 = a.actuators[0].measured_force.powi(2) / (2.0 * ks);
        let e1 = b.actuators[0].measured_force.powi(2) / (2.0 * ks);
        let dt = (b.cycle - a.cycle) as f64 * period;
        let t = (b.cycle as f64 - t0 as f64) * period;
        force.push((t, b.actuators[0].measured_force));
        power.push((t, (e1 - e0) / dt));
        csv.push(vec![
            t,
            b.actuators[0].desired_force,
            b.actuators[0].measured_force,
            b.actuators[0].load_position,
            b.actuators[0].load_velocity,
            e1,
            (e1 - e0) / dt,
        ]);
    }
    let peak = force.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let peak_power = power.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    eprintln!("s6: spring after impact: peak |F| {peak:.0} N, peak |dE/dt| {peak_power:.0} W");
    results.csv(
        "trace",
        &[
            "t_s",
            "desired_n",
            "measured_n",
            "load_position_m",
            "load_velocity_mps",
            "spring_energy_j",
            "spring_power_w",
        ],
        csv,
    );
    results.time_plot(
        "force",
        &TimePlot {
            title: "Drop test: spring force, t = 0 at the first frame after impact (fig. 4-18)"
                .into(),
            y_label: "F_l (N)".into(),
            series: vec![Series::markers("spring force (received frames)", force)],
            markers: vec![Marker::new(
                (fall[release].cycle as f64 - t0 as f64) * period,
                "F_d = 0",
            )],
            ..TimePlot::default()
        },
    );
    results.finish();
}
