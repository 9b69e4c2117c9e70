//! The model's predictions for a scenario's robot file (sea-config's `to_model` into
//! sea-model) and the step-response measures compared against them.

use sea_client::sweep::{Excitation, Sample as SweepSample};
use sea_config::RobotConfig;
use sea_config::to_model::ModelActuator;
use sea_control::LawInput;
use sea_model::discrete::DiscreteLoop;
use sea_model::plant::LoadInput;
use sea_model::sim::Simulator;
use sead::rtconfig::RtPlan;

/// `actuator[index]` of `config` in sea-model's terms (panics with the config error).
pub fn model_of(config: &RobotConfig, index: usize) -> ModelActuator {
    ModelActuator::from_config(config, index).unwrap_or_else(|e| panic!("to_model: {e}"))
}

/// The sampled loop the daemon runs for `actuator[index]` (sea-model's discrete prediction:
/// exact ZOH plant, one period of command delay, the laws' difference equations).
pub fn discrete_loop(config: &RobotConfig, index: usize) -> DiscreteLoop {
    let m = model_of(config, index);
    DiscreteLoop::new(&m.actuator, &m.controller, &m.filters, config.rt().period_s)
        .unwrap_or_else(|e| panic!("discrete loop: {e}"))
}

/// The predicted F_l[k], k = 0..n, for a step of `step` N in F_d taken at cycle k = 0.
pub fn predicted_step(config: &RobotConfig, index: usize, step: f64, n: usize) -> Vec<f64> {
    let l = discrete_loop(config, index);
    let ss = &l.closed_loop;
    let mut x = nalgebra::DVector::<f64>::zeros(ss.a.nrows());
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        y.push(ss.c.dot(&x) + ss.d * step);
        x = &ss.a * &x + &ss.b * step;
    }
    y
}

/// sea-model's nonlinear prediction of the loop for `actuator[index]`: the force law sead
/// builds from the file (`RtPlan`: gains, command limits, anti-windup) driving sea-model's
/// nonlinear plant (the `Simulator` sea-sim runs, with its 50 µs RK4 sub-steps: saturation,
/// back-EMF, the flow law), the command applied one period after the sample it answers as on
/// the wire. F_l[k] for F_d[k] = `desired(k)`, k = 0..n. Sensor quantisation and the wire's
/// scaling are left out (≤ 0.5 µm of deflection).
pub fn predicted_nonlinear(
    config: &RobotConfig,
    index: usize,
    desired: impl Fn(u64) -> f64,
    n: u64,
) -> Vec<f64> {
    nonlinear_loop(config, index, desired, |_| 0.0, n)
        .into_iter()
        .map(|(force, _)| force)
        .collect()
}

/// [`predicted_nonlinear`] at F_d = 0 with the load of a `prescribed` actuator moved along
/// `path` (x_l[k] in m, k = 0..n; linear between the samples, as sea-sim moves it): (F_l[k],
/// x_l[k]) for the impedance.
pub fn predicted_nonlinear_moved(
    config: &RobotConfig,
    index: usize,
    path: impl Fn(u64) -> f64,
    n: u64,
) -> Vec<(f64, f64)> {
    nonlinear_loop(config, index, |_| 0.0, path, n)
}

/// The loop of [`predicted_nonlinear`] with a prescribed load's `path` (ignored by the other
/// loads): (F_l[k], x_l[k]).
fn nonlinear_loop(
    config: &RobotConfig,
    index: usize,
    desired: impl Fn(u64) -> f64,
    path: impl Fn(u64) -> f64,
    n: u64,
) -> Vec<(f64, f64)> {
    let plan = RtPlan::from_config(config).unwrap_or_else(|e| panic!("RtPlan: {e}"));
    let mut law = plan.actuators[index].law;
    let m = model_of(config, index);
    let period = config.rt().period_s;
    let substeps = ((period / 50e-6).ceil() as usize).max(1);
    let mut sim = Simulator::new(m.actuator.clone(), m.load, period, substeps)
        .unwrap_or_else(|e| panic!("simulator: {e}"));
    let mut applied = 0.0;
    let mut out = Vec::with_capacity(n as usize);
    for k in 0..n {
        let now = sim.outputs();
        out.push((now.spring_force, now.load_position));
        let u = law
            .step(&LawInput::new(desired(k), now.spring_force, period))
            .command;
        let input = LoadInput {
            position: path(k),
            velocity: (path(k + 1) - path(k)) / period,
            force: 0.0,
        };
        sim.step(applied, &input)
            .unwrap_or_else(|e| panic!("simulator step {k}: {e}"));
        applied = u;
    }
    out
}

/// The F_d sead applied in each cycle 0..=`e.cycles()` of an excitation played through
/// [`crate::rig::run_excitations`]: what the frames received carry (a setpoint the client
/// published late was held by sead, and the frame shows it), the excitation's own value for
/// a cycle whose frame was missed. Also returns how many received frames show a held value.
pub fn applied_desired(received: &[SweepSample], e: &Excitation) -> (Vec<f64>, usize) {
    let mut applied: Vec<f64> = (0..=e.cycles()).map(|k| e.force_at(k)).collect();
    let mut held = 0;
    for s in received {
        if let Some(a) = applied.get_mut(s.cycle as usize) {
            held += usize::from((s.desired - *a).abs() > 1e-3);
            *a = s.desired;
        }
    }
    (applied, held)
}

/// [`predicted_nonlinear`] driven by `desired` (N, one per cycle from 0), as sweep samples
/// of every cycle, to be fitted exactly as the frames received are.
pub fn nonlinear_samples(config: &RobotConfig, index: usize, desired: &[f64]) -> Vec<SweepSample> {
    let n = desired.len() as u64;
    predicted_nonlinear(config, index, |k| desired[k as usize], n)
        .into_iter()
        .zip(desired)
        .enumerate()
        .map(|(k, (y, &d))| SweepSample {
            cycle: k as u64,
            desired: d,
            measured: y,
        })
        .collect()
}

/// Measures of a step response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepMeasures {
    /// 10 %–90 % rise time, s.
    pub rise_s: f64,
    /// The time after which the response stays within the settling band of the step, s.
    pub settling_s: f64,
    /// Peak overshoot above the step, as a fraction of it.
    pub overshoot: f64,
    /// The longest interval between consecutive samples around the 10 %, 90 % crossings
    /// and the settling instant, s: how precisely those instants are known.
    pub resolution_s: f64,
}

/// The settling band: ±5 % of the step (the thesis's "settled in 50 ms", fig. 4-13, gives
/// no band; 5 % is the usual one).
pub const SETTLING_BAND: f64 = 0.05;

/// Measures `points` (time s since the step, response), sorted by time with possibly
/// uneven spacing (the client's received frames), for a step of `step`. Crossings are
/// linearly interpolated between the samples that bracket them.
pub fn step_measures(points: &[(f64, f64)], step: f64) -> StepMeasures {
    let crossing = |level: f64| -> (f64, f64) {
        let target = level * step;
        for w in points.windows(2) {
            let ((t0, y0), (t1, y1)) = (w[0], w[1]);
            if (y0 - target) * step.signum() < 0.0 && (y1 - target) * step.signum() >= 0.0 {
                let t = t0 + (target - y0) / (y1 - y0) * (t1 - t0);
                return (t, t1 - t0);
            }
        }
        (f64::NAN, f64::NAN)
    };
    let (t10, g10) = crossing(0.1);
    let (t90, g90) = crossing(0.9);
    let outside = |y: f64| ((y - step) / step).abs() > SETTLING_BAND;
    let last_out = points.iter().rposition(|&(_, y)| outside(y));
    let (settling_s, gs) = match last_out {
        None => (points.first().map_or(f64::NAN, |p| p.0), 0.0),
        Some(i) if i + 1 < points.len() => (points[i + 1].0, points[i + 1].0 - points[i].0),
        Some(_) => (f64::NAN, f64::NAN),
    };
    let peak = points.iter().map(|p| p.1 / step).fold(f64::MIN, f64::max);
    StepMeasures {
        rise_s: t90 - t10,
        settling_s,
        overshoot: (peak - 1.0).max(0.0),
        resolution_s: g10.max(g90).max(gs),
    }
}
