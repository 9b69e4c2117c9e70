//! Scenario 5, hydraulic half: PI hunting under piston stiction, removed by valve dither
//! (fig. 4-13, §4.4.3). Two hydro-elastic prototypes (PI, load fixed, symmetric piston) on
//! one CAN FD bus, the piston of each with static friction F_s = 15 N and sliding friction
//! F_c = 3 N; the second with the thesis's dither, 1 % of the rated current at 100 Hz. Both
//! get a 100 N step of desired force.
//!
//! Why it hunts (sea-model `plant`: the piston is held while the valve's no-load flow is
//! within the static friction's flow q_s = Q_o F_s/(P_s A), slides on q − q_c once loose and
//! sticks again when the flow falls to q_c): stuck near the target, the integrator winds the
//! current up until the flow passes q_s; the piston breaks loose, and while it slides the
//! proportional term takes the flow back down to q_c, which moves the force by at least
//! ΔF = (q_s − q_c)/(K_v K) (K the PI's gain in A/N): past the target, where it sticks
//! again, and the integrator winds the other way. With dither the flow crosses q_s every
//! dither cycle, the piston never stays stuck, and the loop acts on the average.
//!
//! Measured, from sead's own recording of every cycle: the force's mean over each run of 10
//! cycles (one dither period at 1 kHz, so the dither's own ripple averages out; the same
//! filter for both actuators) in the last second, its peak-to-peak and its mean error, against sea-model's nonlinear loop
//! (`analysis::predicted_nonlinear`: the law sead builds driving the plant sea-sim runs).

use sea_hil::analysis::{model_of, predicted_nonlinear};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, Sample, SimSpec, all, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_fd};
use sea_model::params::{Actuator, Controller};
use sea_plot::{Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

/// Piston static and sliding friction, N (0.56 % and 0.11 % of P_s A = 2669 N): the
/// dither's flow, 1 % of Q_o cut to 0.75 % by the valve's lag at 100 Hz, is worth 20 N of
/// blocked-port force and breaks the 15 N loose every cycle.
const STATIC: f64 = 15.0;
const SLIDING: f64 = 3.0;
/// The thesis's dither (§4.4.3): 1 % of the 10 mA rated current at 100 Hz.
const DITHER: &str = "dither_amplitude = 1.0e-4, dither_hz = 100.0";
/// The step of desired force, N.
const STEP: f64 = 100.0;
/// Cycles after the step before measuring (the loop settles in ≈ 50 ms; the hunting's
/// period is tens of ms), and the cycles measured.
const SETTLE: u64 = 1000;
const MEASURE: u64 = 1000;
/// The first cycle after the step plotted.
const PLOT_FROM: u64 = 100;
/// Cycles per dither period (100 Hz at 1 kHz): the averaging window.
const WINDOW: u64 = 10;

/// The moving means of `points` (consecutive cycles, value) over [`WINDOW`] cycles from cycle
/// `from` on, as (window's first cycle, mean).
fn window_means(points: &[(u64, f64)], from: u64) -> Vec<(u64, f64)> {
    let pts: Vec<&(u64, f64)> = points.iter().filter(|p| p.0 >= from).collect();
    pts.windows(WINDOW as usize)
        .map(|w| (w[0].0, w.iter().map(|p| p.1).sum::<f64>() / WINDOW as f64))
        .collect()
}

/// Peak-to-peak of the values.
fn peak_to_peak(means: &[(u64, f64)]) -> f64 {
    let hi = means.iter().map(|m| m.1).fold(f64::MIN, f64::max);
    let lo = means.iter().map(|m| m.1).fold(f64::MAX, f64::min);
    hi - lo
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s5_hydraulic_hunting_is_removed_by_dither() {
    let _vcan = exclusive_vcan();
    let mut text = robot::header("hil-s5h", 1000.0, &[BusDef::new("fd", &vcan_fd(), true)]);
    let friction = format!("static_friction = {STATIC:?}, coulomb_friction = {SLIDING:?}");
    for (node, (name, control)) in [
        ("hunting", robot::HYDRO_PI.to_owned()),
        ("dithered", format!("{}, {DITHER}", robot::HYDRO_PI)),
    ]
    .iter()
    .enumerate()
    {
        text += &robot::hydro(
            name,
            "fd",
            node as u8 + 1,
            control,
            "kind = \"fixed\"",
            1.2903e-4,
            &friction,
        );
    }
    let mut rig = Rig::start_recorded("s5_hunting", &text, &[SimSpec::plain("fd")]);
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(2);
    claim_and_enable(&mut client, mask);
    drive(&mut client, 200, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let received = drive(&mut client, SETTLE + MEASURE, |_, _| {
        all(mask, ActuatorSetpoint::force(STEP))
    });
    let config = rig.config().clone();
    drop(client);
    let stopped = rig.stop();
    // The 10-cycle means need every cycle, and the guest's client misses some (a loaded run
    // received a third of them): the analysis reads sead's own recording of every cycle over
    // the cycles the client drove.
    let (first, last) = (
        received.first().expect("frames").cycle,
        received.last().expect("frames").cycle,
    );
    let samples: Vec<Sample> = stopped
        .recorded_samples()
        .into_iter()
        .filter(|s| (first..=last).contains(&s.cycle))
        .collect();
    assert!(
        samples.windows(2).all(|w| w[1].cycle == w[0].cycle + 1),
        "sead's recording has every cycle"
    );

    // The cycle sead first applied the step (the client publishes it every cycle, so every
    // later cycle applies it too, late or not).
    let stepped = |s: &&Sample| s.actuators.iter().all(|a| a.desired_force == STEP);
    let step_cycle = samples
        .iter()
        .find(stepped)
        .expect("the step applied")
        .cycle;
    let from = step_cycle + SETTLE;
    let period = config.rt().period_s;
    let n = samples.last().expect("frames").cycle - step_cycle + 1;

    let mut results = Results::new("s5_hunting");
    let m = model_of(&config, 0);
    let (Actuator::Hydraulic(p), Controller::PI { k, .. }) = (&m.actuator, &m.controller) else {
        panic!("hydraulic PI expected")
    };
    // The force a slip moves (module docs): the flow between the static and sliding friction's
    // flows, over the valve gain and the PI's gain.
    let friction_flow = |f: f64| p.max_flow * f / (p.supply_pressure * p.piston_area);
    let slip = (friction_flow(STATIC) - friction_flow(SLIDING)) / (p.valve_flow_gain * k);
    let mut csv = Vec::new();
    let mut pp = [0.0; 2];
    for (i, (name, stem)) in [
        ("no dither", "no_dither"),
        ("dither 1 % at 100 Hz", "dither"),
    ]
    .into_iter()
    .enumerate()
    {
        let measured: Vec<(u64, f64)> = samples
            .iter()
            .filter(|s| s.cycle >= step_cycle)
            .map(|s| (s.cycle - step_cycle, s.actuators[i].measured_force))
            .collect();
        let means = window_means(&measured, SETTLE);
        // Every window of the measured span (the step was applied a few cycles after the
        // client's first frame, so the span is a little under MEASURE cycles).
        let span = last + 1 - from;
        assert!(
            means.len() as u64 == span + 1 - WINDOW && span >= MEASURE / 2,
            "{name}: {} windows of {WINDOW} cycles in the {span} cycles measured",
            means.len()
        );
        let model: Vec<(u64, f64)> = predicted_nonlinear(&config, i, |_| STEP, n)
            .into_iter()
            .enumerate()
            .map(|(k, y)| (k as u64, y))
            .collect();
        let model_means = window_means(&model, SETTLE);
        pp[i] = peak_to_peak(&means);
        let model_pp = peak_to_peak(&model_means);
        let mean = means.iter().map(|m| m.1).sum::<f64>() / means.len() as f64;
        let model_mean = model_means.iter().map(|m| m.1).sum::<f64>() / model_means.len() as f64;
        eprintln!(
            "s5h: {name}: {}-cycle means from {from}: peak-to-peak {:.3} N (model {model_pp:.3}), \
             mean {mean:.3} N (model {model_mean:.3}); slip ΔF {slip:.2} N; {} windows",
            WINDOW,
            pp[i],
            means.len()
        );
        if i == 0 {
            results.check(
                "fig. 4-13",
                "hunting without dither: peak-to-peak of the 10-cycle mean force (N)",
                &format!("integrator hunts; a slip moves ≥ ΔF = {slip:.1} N"),
                model_pp,
                pp[i],
                // 25 %: the levels the piston sticks at depend on where in a 50 µs
                // sub-step and which 0.14 N sensor quantum the flow crosses q_s (the model
                // has neither the quantisation nor the wire's scaling), and the limit cycle
                // is not strictly periodic (the model's own stick levels wander by ≈ 2 N).
                0.25 * model_pp,
                "25 %: stick levels move with the quantised force and the sub-step",
            );
        } else {
            results.check(
                "fig. 4-13, §4.4.3",
                "with dither: peak-to-peak of the 10-cycle mean force (N)",
                "the hunting disappears",
                model_pp,
                pp[i],
                // 6 sensor quanta (0.5 µm · 280.2 kN/m = 0.14 N each): the mean of 10
                // quantised samples moves by a tenth of a quantum when one of them does,
                // and the moving window starts at every phase of the dither.
                6.0 * 0.14,
                "6 sensor quanta",
            );
            results.check(
                "fig. 4-13, §4.4.3",
                "with dither: mean steady-state force (N)",
                &format!("F_d = {STEP}"),
                model_mean,
                mean,
                // 2 quanta: the quantised force's mean over the measured second.
                2.0 * 0.14,
                "2 sensor quanta",
            );
        }
        // The steady state from 0.1 s on (the step's transient would squash the hunting).
        let t = |c: u64| c as f64 * period;
        let shown = |pts: &[(u64, f64)]| -> Vec<(f64, f64)> {
            pts.iter()
                .filter(|p| p.0 >= PLOT_FROM)
                .map(|&(c, y)| (t(c), y))
                .collect()
        };
        results.time_plot(
            &format!("force_{stem}"),
            &TimePlot {
                title: format!(
                    "PI, {STEP} N step, piston F_s {STATIC} N, F_c {SLIDING} N, {name} (fig. 4-13)"
                ),
                y_label: "F_l (N)".into(),
                series: vec![
                    Series::markers("measured through sead", shown(&measured)),
                    Series::markers(format!("{WINDOW}-cycle mean"), shown(&means)),
                    Series::dashed("sea-model nonlinear loop", shown(&model)),
                ],
                ..TimePlot::default()
            },
        );
        for &(c, y) in &measured {
            csv.push(vec![i as f64, c as f64, y, model[c as usize].1]);
        }
    }
    results.check(
        "fig. 4-13",
        "hunting removed: dithered / undithered peak-to-peak",
        "hunting disappears",
        0.0,
        pp[1] / pp[0],
        // A fifth: what "disappears" is taken to mean against a hunting of several N.
        0.2,
        "below a fifth of the hunting",
    );
    results.csv("trace", &["dither", "k", "measured_n", "model_n"], csv);
    results.finish();
}
