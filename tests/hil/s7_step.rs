//! Scenario 7: the step response (fig. 4-13: the hydro-elastic prototype under PI, load end
//! fixed, "rise time ≈ 10 msec … settled in 50 msec"), through the whole stack: a client
//! publishes one step of desired force, sead runs the PI on the SocketCAN TPDOs of the
//! `sea-sim` process, and the client's received telemetry is compared cycle by cycle with
//! sea-model's discrete prediction of the same loop, and its rise and settling time with the
//! prediction's. The EM prototype's PD step runs beside it on a classic bus.
//!
//! The step's cycle is exact although frames are missed: the client publishes the step once
//! and then nothing, so every later frame's setpoint age (core time in lockstep, cycles × T)
//! says in which cycle the daemon took it.
//!
//! Without dither and stiction (the prediction has neither; scenario 5 covers stiction),
//! with the hydraulic piston symmetric (A2 = A): the prototype's 0.97 cm² retract area
//! makes the plant piecewise linear after the first overshoot (sead's in-process PI test
//! measures ≈ 11 % of the step from it).

use sea_hil::analysis::{SETTLING_BAND, predicted_step, step_measures};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, Sample, SimSpec, all, claim_and_enable, drive};
use sea_hil::robot;
use sea_hil::{exclusive_vcan, vcan_classic, vcan_fd};
use sea_plot::{Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

/// Cycles recorded after the step (0.4 s: the PI settles in ≈ 50 ms, fig. 4-13; below the
/// 0.5 s setpoint-stale timeout, so the single published step stays fresh).
const N: usize = 400;

/// The steps, N: EM (index 0), hydro (index 1). The PD's first command kicks by
/// (1 − e^(−ω_d T))·K_d·e/T ≈ 114·e: 5 N stays below the 1350 N command limit (linear, as
/// the prediction). 100 N is 0.78 MPa across the piston, 4 % of the supply pressure: the
/// emulator's square-root flow law (eq. 4.9) differs from the prediction's linear one
/// (eq. 4.10) by ≈ 2 %.
const STEP: [f64; 2] = [5.0, 100.0];

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s7_step_response_matches_the_discrete_prediction() {
    let _vcan = exclusive_vcan();
    let text = robot::em_and_hydro("hil-s7", &vcan_classic(), &vcan_fd());
    let sims = robot::EM_AND_HYDRO_BUSES.map(SimSpec::plain);
    let mut rig = Rig::start("s7_step", &text, &sims);
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(2);
    claim_and_enable(&mut client, mask);
    drive(&mut client, 100, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let mut sent = false;
    let samples = drive(&mut client, N as u64 + 5, |_, _| {
        if sent {
            return None;
        }
        sent = true;
        Some(vec![
            (0, ActuatorSetpoint::force(STEP[0])),
            (1, ActuatorSetpoint::force(STEP[1])),
        ])
    });
    let config = rig.config().clone();
    let period = config.rt().period_s;
    drop(client);
    rig.stop();

    let mut results = Results::new("s7_step");
    let mut plot = TimePlot {
        title: "Step response through sead + sea-sim on vcan (lockstep, 1 kHz)".into(),
        y_label: "F_l / step".into(),
        ..TimePlot::default()
    };
    let mut csv = Vec::new();
    for (i, name) in ["EM PD", "hydro PI"].iter().enumerate() {
        let step = STEP[i];
        let (k0, points) = aligned(&samples, i, step, period);
        let p = predicted_step(&config, i, step, N);
        let received = points.len();
        // Cycle by cycle against the prediction, over the samples received.
        let (mut worst, mut at) = (0.0f64, 0usize);
        for &(k, y) in &points {
            let d = (y - p[k]).abs();
            if d > worst {
                (worst, at) = (d, k);
            }
        }
        let (tol, why) = if i == 0 {
            (
                0.03 * step + 2.0 * 0.143,
                "3 % of the step (emulator RK4 micro-steps vs exact ZOH) + 2 sensor quanta (0.5 µm · k_s)",
            )
        } else {
            (
                0.04 * step + 2.0 * 0.14,
                "4 % of the step (square-root vs linear flow law, integration) + 2 sensor quanta",
            )
        };
        eprintln!(
            "s7 {name}: step taken at cycle {k0}; {received} of {N} frames received; worst \
             |measured − predicted| {worst:.3} N at k = {at}"
        );
        results.check(
            "fig. 4-13 / §5",
            &format!("{name}: worst |F_l − predicted| over the step (N)"),
            "—",
            0.0,
            worst,
            tol,
            why,
        );
        let t_pred: Vec<(f64, f64)> = p
            .iter()
            .enumerate()
            .map(|(k, &y)| (k as f64 * period, y))
            .collect();
        let t_meas: Vec<(f64, f64)> = points
            .iter()
            .map(|&(k, y)| (k as f64 * period, y))
            .collect();
        let mp = step_measures(&t_pred, step);
        let mm = step_measures(&t_meas, step);
        // Tolerances of the instants: the spacing of the received samples around them (the
        // crossing is interpolated between them) + one period (the response's own shape
        // between samples) + 5 % for the emulator's physics against the linear ZOH model.
        let tol_rise = mm.resolution_s + period + 0.05 * mp.rise_s;
        let tol_settle = mm.resolution_s + period + 0.05 * mp.settling_s;
        let thesis = if i == 1 {
            ("≈ 10 ms", "50 ms")
        } else {
            ("—", "—")
        };
        results.check(
            "fig. 4-13",
            &format!("{name}: 10–90 % rise time (ms)"),
            thesis.0,
            mp.rise_s * 1e3,
            mm.rise_s * 1e3,
            tol_rise * 1e3,
            "spacing of received samples + 1 T + 5 % (emulator physics vs ZOH model)",
        );
        results.check(
            "fig. 4-13",
            &format!(
                "{name}: settling time, ±{:.0} % band (ms)",
                SETTLING_BAND * 100.0
            ),
            thesis.1,
            mp.settling_s * 1e3,
            mm.settling_s * 1e3,
            tol_settle * 1e3,
            "spacing of received samples + 1 T + 5 % (emulator physics vs ZOH model)",
        );
        plot.series.push(Series::line(
            format!("{name}: sea-model discrete"),
            t_pred.iter().map(|&(t, y)| (t, y / step)).collect(),
        ));
        plot.series.push(Series::markers(
            format!("{name}: measured (received frames)"),
            t_meas.iter().map(|&(t, y)| (t, y / step)).collect(),
        ));
        for &(k, y) in &points {
            csv.push(vec![i as f64, k as f64, k as f64 * period, step, y, p[k]]);
        }
    }
    results.csv(
        "trace",
        &[
            "actuator",
            "k",
            "t_s",
            "desired_n",
            "measured_n",
            "predicted_n",
        ],
        csv,
    );
    results.time_plot("step", &plot);
    results.finish();
}

/// The received samples of actuator `i` as (k, F_l) with k the cycles since the daemon took
/// the step (from each frame's setpoint age), and that cycle. Asserts every frame after the
/// step agrees on it and shows the step as F_d with the actuator Enabled.
fn aligned(samples: &[Sample], i: usize, step: f64, period: f64) -> (u64, Vec<(usize, f64)>) {
    let mut k0 = None;
    let mut points = Vec::new();
    for s in samples {
        let a = &s.actuators[i];
        if a.desired_force != step {
            continue;
        }
        assert_eq!(a.state(), Some(ActuatorState::Enabled), "cycle {}", s.cycle);
        let age_cycles = (a.setpoint_age_ns as f64 * 1e-9 / period).round() as u64;
        let taken = s.cycle - age_cycles;
        assert_eq!(
            *k0.get_or_insert(taken),
            taken,
            "every frame dates the one step to the same cycle"
        );
        let k = (s.cycle - taken) as usize;
        if k < N {
            points.push((k, a.measured_force));
        }
    }
    let k0 = k0.expect("frames after the step");
    assert!(
        points.len() > N / 4,
        "received {} of {N} frames",
        points.len()
    );
    (k0, points)
}
