//! Scenario 6: the drop test of §4.4.3 (figs. 4-18 to 4-21). The hydro-elastic prototype
//! (PI) with an 18 kg mass hanging from its spring: at rest the piston sits at the bottom of
//! its stroke (`stroke_min = 0`) and the mass hangs below it. An impedance setpoint lifts the
//! mass h above that (F_d = m g + k (h − x_l) − b v_l, evaluated by sead every cycle), then
//! the desired force is set to zero: mass and piston fall, the piston reaches the bottom of
//! its stroke and stops, and the mass is stopped by the spring (the thesis's rig: "the
//! actuator drops to the bottom of the actuator stroke exerting a sharp impulse load").
//!
//! Checked, as the thesis does it: the velocity at impact against the work–energy balance
//! v = √(2 Δx (g − F̄/m)) of eq. 4.31 with the fall Δx and the mean upward pull F̄ of the spring
//! during the fall measured; the impulse that stops the mass, ∫(F_l − m g) dt from the
//! impact to the force peak (where the mass is still), against its momentum m v (fig. 4-20);
//! and, with the piston held at its stop (the PI keeps commanding retraction while F_l > 0),
//! the impact as the spring–mass oscillation it is: F_l = m g + v √(k_s m) sin ω t from the
//! instant F_l = m g (the mass at its fastest), ω = √(k_s/m), so the peak force, the quarter
//! period to it, and the peak spring power d/dt(F_l²/2k_s) (fig. 4-21).
//!
//! The stiff load cell (the thesis's closing comparison, Transducer Techniques LBO-500,
//! 500,000 lb/in, table 3.1) in place of the spring stops the mass in ≈ 0.7 ms: sead's 1 kHz
//! frames cannot sample that, so it runs offline on sea-model's plant (the emulator's own
//! physics) from the impact state measured through the stack, against the same closed form.
//!
//! After the first impact the mass keeps bouncing on the spring: the PI, wound up against
//! the stop while F_l > F_d = 0, keeps the piston pinned, and the emulator's spring and mass
//! are lossless (the thesis's bounces die out in a few cycles, fig. 4-18). Only the first
//! impact is compared.

use sea_hil::analysis::model_of;
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_fd};
use sea_model::params::{Actuator, Load, Spring};
use sea_model::plant::{LoadInput, State};
use sea_model::sim::Simulator;
use sea_plot::{Marker, Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

const MASS: f64 = 18.0;
const G: f64 = 9.81;
/// Hold height above the rest position, m: the thesis's v_l = 0.7 m/s with its 20 lb pull
/// gives h = v²/(2(g − F/m)) ≈ 5 cm (eq. 4.31).
const HEIGHT: f64 = 0.05;
/// The lifting impedance: 3 kN/m and 400 N·s/m on 18 kg (ζ ≈ 0.86, settles in ≈ 0.4 s).
const LIFT_K: f64 = 3000.0;
const LIFT_B: f64 = 400.0;
/// The LBO-500 load cell: 500,000 lb/in (table 3.1) = 8.756e7 N/m.
const LOAD_CELL: f64 = 500_000.0 * 175.126_835;

/// The peak of d/dt(F²/2k) for F = m g + A sin ωt over the rising quarter, W.
fn peak_power(a: f64, omega: f64, k: f64) -> f64 {
    (0..=10_000)
        .map(|i| {
            let th = i as f64 / 10_000.0 * std::f64::consts::FRAC_PI_2;
            (MASS * G + a * th.sin()) * a * omega * th.cos() / k
        })
        .fold(0.0, f64::max)
}

/// The vertex (t, F) of the parabola through three equally spaced samples at t − h, t, t + h.
fn vertex(t: f64, h: f64, y: [f64; 3]) -> (f64, f64) {
    let curvature = y[0] - 2.0 * y[1] + y[2];
    let dt = 0.5 * h * (y[0] - y[2]) / curvature;
    (t + dt, y[1] - 0.125 * (y[0] - y[2]).powi(2) / curvature)
}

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
        &format!("kind = \"mass_gravity\", mass = {MASS:?}, gravity = {G:?}"),
        0.97e-4,
        "stroke_min = 0.0, stroke_max = 0.1",
    );
    let mut rig = Rig::start_recorded("s6_drop", &text, &[SimSpec::plain("fd")]);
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
    let released = drive(&mut client, 700, |_, _| {
        Some(vec![(0, ActuatorSetpoint::force(0.0))])
    });
    let config = rig.config().clone();
    drop(client);
    let stopped = rig.stop();
    // The impact lasts ≈ 25 ms and the client on the guest can miss several cycles in a row:
    // the analysis reads sead's own recording of every cycle from the release on.
    let first = released.first().expect("frames").cycle;
    let fall: Vec<_> = stopped
        .recorded_samples()
        .into_iter()
        .filter(|s| s.cycle >= first)
        .collect();
    assert!(
        fall.windows(2).all(|w| w[1].cycle == w[0].cycle + 1),
        "sead's recording has every cycle"
    );

    let m = model_of(&config, 0);
    let Actuator::Hydraulic(params) = &m.actuator else {
        panic!("hydraulic expected")
    };
    let ks = params.spring.nominal_stiffness();
    let weight = MASS * G;
    // Release: the first frame with F_d = 0. Impact: the spring force passes m g again (the
    // mass then decelerates; it was at its fastest there), located between the frames that
    // bracket it.
    let a = |i: usize| &fall[i].actuators[0];
    let t = |i: usize| fall[i].cycle as f64 * period;
    let release = (0..fall.len())
        .find(|&i| a(i).desired_force == 0.0)
        .expect("release seen");
    // Held, the spring carries ≈ m g; released, it lets go (the fall), then the impact.
    let falling = (release..fall.len())
        .find(|&i| a(i).measured_force < 0.9 * weight)
        .expect("the spring lets go at release");
    let after = (falling..fall.len())
        .find(|&i| a(i).measured_force > weight)
        .expect("impact seen");
    let before = after - 1;
    let (f0, f1) = (a(before).measured_force, a(after).measured_force);
    let t_impact = t(before) + (weight - f0) / (f1 - f0) * (t(after) - t(before));
    // The mass's speed at impact: the frames' load velocity at that instant (interpolated).
    let (v0, v1) = (a(before).load_velocity, a(after).load_velocity);
    let v_meas = -(v0 + (t_impact - t(before)) / (t(after) - t(before)) * (v1 - v0));
    // The fall: from release to impact, and the mean upward pull of the spring meanwhile.
    let x0 = a(release).load_position;
    let dx = x0 - a(before).load_position;
    let pulls: Vec<f64> = (release..after).map(|i| a(i).measured_force).collect();
    let pull = pulls.iter().sum::<f64>() / pulls.len() as f64;
    let v_model = (2.0 * dx * (G - pull / MASS)).sqrt();
    // The first force peak after impact and its vertex between the frames around it.
    let pulse_end = (after..fall.len())
        .find(|&i| a(i).measured_force < weight)
        .expect("the spring lets go of the mass");
    let top = (after..pulse_end)
        .max_by(|&i, &j| a(i).measured_force.total_cmp(&a(j).measured_force))
        .expect("pulse frames");
    let (t_peak, peak) = vertex(
        t(top),
        period,
        [top - 1, top, top + 1].map(|i| a(i).measured_force),
    );
    for s in &fall[after..pulse_end] {
        assert!(
            s.actuators[0].motor_position.abs() < 1e-5,
            "the piston left its stop during the impact: {} m at cycle {}",
            s.actuators[0].motor_position,
            s.cycle
        );
    }
    // The impulse that stops the mass, ∫(F_l − m g) dt from impact to the peak: trapezoids
    // over the cycles, the ends at the interpolated instants.
    let mut pts: Vec<(f64, f64)> = vec![(t_impact, 0.0)];
    pts.extend((after..=top).map(|i| (t(i), a(i).measured_force - weight)));
    pts.push((t_peak, peak - weight));
    let impulse: f64 = pts
        .windows(2)
        .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
        .sum();
    let omega = (ks / MASS).sqrt();
    let amplitude = v_meas * (ks * MASS).sqrt();
    eprintln!(
        "s6: released at cycle {}, impact at {t_impact:.4} s; fell {dx:.4} m, mean pull \
         {pull:.1} N, v {v_meas:.3} m/s (eq. 4.31: {v_model:.3}); peak {peak:.0} N at \
         {:.2} ms; J {impulse:.2} N·s vs m v {:.2}",
        fall[release].cycle,
        (t_peak - t_impact) * 1e3,
        MASS * v_meas
    );

    let mut results = Results::new("s6_drop");
    results.check(
        "eq. 4.31, fig. 4-20",
        "velocity at impact (m/s)",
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
        "fig. 4-20",
        "impulse stopping the mass ∫(F_l − m g) dt vs its momentum m v (N·s)",
        "J = 12 vs m v = 13",
        MASS * v_meas,
        impulse,
        // 3 %: trapezoids at 1 ms on a 50 ms oscillation (0.2 %), the peak's instant from
        // the parabola through three cycles, v at impact interpolated between cycles.
        0.03 * MASS * v_meas,
        "3 %: trapezoids over 1 ms frames, the peak's instant",
    );
    let want_peak = weight + amplitude;
    results.check(
        "fig. 4-20",
        "peak spring force at impact (N)",
        "spike at t = 0",
        want_peak,
        peak,
        // 2 %: the velocity at impact interpolated between frames and the peak from a
        // parabola through three 1 ms frames (the oscillation's period is 50 ms).
        0.02 * want_peak,
        "2 %: v at impact and the peak between 1 ms frames",
    );
    let quarter = std::f64::consts::FRAC_PI_2 / omega;
    results.check(
        "fig. 4-20",
        "impact to peak force (ms)",
        "peak power 8–10 ms after impact",
        quarter * 1e3,
        (t_peak - t_impact) * 1e3,
        // 1 ms: one frame, for the two interpolated instants.
        1.0,
        "one frame",
    );
    // Spring power (fig. 4-21) as the thesis estimates it: ΔE/Δt of E = F²/2k between
    // consecutive frames.
    let mut force = Vec::new();
    let mut power = Vec::new();
    let mut csv = Vec::new();
    for w in fall.windows(2) {
        let (p, q) = (&w[0].actuators[0], &w[1].actuators[0]);
        let e0 = p.measured_force.powi(2) / (2.0 * ks);
        let e1 = q.measured_force.powi(2) / (2.0 * ks);
        let dt = (w[1].cycle - w[0].cycle) as f64 * period;
        let tq = w[1].cycle as f64 * period - t_impact;
        force.push((tq, q.measured_force));
        power.push((tq - 0.5 * period, (e1 - e0) / dt));
        csv.push(vec![
            tq,
            q.desired_force,
            q.measured_force,
            q.motor_position,
            q.load_position,
            q.load_velocity,
            e1,
        ]);
    }
    let measured_power = power
        .iter()
        .filter(|p| p.0 >= 0.0 && p.0 <= quarter)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    let want_power = peak_power(amplitude, omega, ks);
    results.check(
        "fig. 4-21",
        "peak spring power d/dt(F²/2k) at impact (W)",
        "well within the actuator's power",
        want_power,
        measured_power,
        // 5 %: ΔE/Δt over 1 ms is the mean over the interval, up to 0.5 ms off the
        // maximum (−1 %), and v at impact interpolated as above.
        0.05 * want_power,
        "5 %: ΔE/Δt over 1 ms frames",
    );

    // The stiff load cell, offline from the impact state: the piston at its stop, the mass
    // moving down at v with the cell carrying m g, the valve commanding retraction as the PI
    // does during the impact.
    let mut stiff = params.clone();
    stiff.spring = Spring::Linear {
        stiffness: LOAD_CELL,
    };
    let step = 2e-6;
    let load = Load::MassGravity {
        mass: MASS,
        gravity: G,
        end_stop: None,
    };
    let mut sim = Simulator::new(Actuator::Hydraulic(stiff.clone()), load, step, 2)
        .unwrap_or_else(|e| panic!("stiff simulator: {e}"));
    let current = -stiff.current_limit;
    sim.set_state(&State {
        valve_flow: stiff.valve_flow_gain * current,
        load_position: -weight / LOAD_CELL,
        load_velocity: -v_meas,
        ..State::default()
    })
    .unwrap_or_else(|e| panic!("stiff state: {e}"));
    let (mut stiff_peak, mut stiff_at, mut stiff_power) = (0.0f64, 0.0, 0.0f64);
    let mut last = weight;
    let mut stiff_trace = Vec::new();
    for i in 1..=2000 {
        let out = sim
            .step(current, &LoadInput::default())
            .unwrap_or_else(|e| panic!("stiff step: {e}"));
        let f = out.spring_force;
        stiff_power = stiff_power.max((f * f - last * last) / (2.0 * LOAD_CELL * step));
        if f > stiff_peak {
            (stiff_peak, stiff_at) = (f, i as f64 * step);
        }
        last = f;
        if i % 10 == 0 {
            stiff_trace.push((i as f64 * step, f));
        }
    }
    let stiff_omega = (LOAD_CELL / MASS).sqrt();
    let stiff_amplitude = v_meas * (LOAD_CELL * MASS).sqrt();
    let stiff_want = weight + stiff_amplitude;
    eprintln!(
        "s6: stiff load cell: peak {stiff_peak:.0} N ({:.1}× the spring's) at {:.3} ms, peak \
         power {stiff_power:.0} W ({:.1}× the spring's {measured_power:.0} W)",
        stiff_peak / peak,
        stiff_at * 1e3,
        stiff_power / measured_power
    );
    results.check(
        "§4.4.3, table 3.1",
        "stiff load cell: peak force, emulator's plant offline (N)",
        "F_ave = J/Δt = 4000 (2 ms impact)",
        stiff_want,
        stiff_peak,
        // 1 %: the plant at 2 µs steps against the closed form (the valve's flow is blocked
        // by the stop, as for the spring).
        0.01 * stiff_want,
        "1 %: the plant at 2 µs against the spring–mass closed form",
    );
    results.check(
        "§4.4.3, table 3.1",
        "stiff load cell: impact to peak force (ms)",
        "a few ms",
        std::f64::consts::FRAC_PI_2 / stiff_omega * 1e3,
        stiff_at * 1e3,
        0.01,
        "5 steps of 2 µs",
    );
    results.check(
        "fig. 4-21, §4.4.3",
        "stiff load cell: peak power / the spring's measured peak power",
        "the spring spreads the impact",
        peak_power(stiff_amplitude, stiff_omega, LOAD_CELL) / measured_power,
        stiff_power / measured_power,
        // 5 % of the ratio: the spring's measured power's tolerance above.
        0.05 * peak_power(stiff_amplitude, stiff_omega, LOAD_CELL) / measured_power,
        "the spring's power's 5 %",
    );
    results.csv(
        "trace",
        &[
            "t_s",
            "desired_n",
            "measured_n",
            "piston_position_m",
            "load_position_m",
            "load_velocity_mps",
            "spring_energy_j",
        ],
        csv,
    );
    let release_t = t(release) - t_impact;
    let close_up = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter()
            .filter(|p| (-0.005..=0.04).contains(&p.0))
            .copied()
            .collect()
    };
    results.time_plot(
        "force",
        &TimePlot {
            title: "Drop test: spring force, t = 0 at impact (fig. 4-18)".into(),
            y_label: "F_l (N)".into(),
            series: vec![Series::markers("spring (sead's recording)", force.clone())],
            markers: vec![Marker::new(release_t, "F_d = 0")],
            ..TimePlot::default()
        },
    );
    results.time_plot(
        "impact",
        &TimePlot {
            title: "Drop test: the first impact, spring against a stiff load cell (fig. 4-20)"
                .into(),
            y_label: "F_l (N)".into(),
            series: vec![
                Series::markers("spring (sead's recording)", close_up(&force)),
                Series::line("stiff load cell (sea-model plant)", stiff_trace),
            ],
            ..TimePlot::default()
        },
    );
    results.time_plot(
        "power",
        &TimePlot {
            title: "Drop test: spring power ΔE/Δt, E = F²/2k, t = 0 at impact (fig. 4-21)".into(),
            y_label: "P (W)".into(),
            series: vec![Series::markers("spring (sead's recording)", power)],
            markers: vec![Marker::new(release_t, "F_d = 0")],
            ..TimePlot::default()
        },
    );
    results.finish();
}
