//! `sea step ACTUATOR AMPLITUDE_N [--duration S] [--settle S] [--csv FILE] [--config
//! ROBOT.toml] [--json]`: claims and enables the actuator, holds 0 N for `--settle`, steps
//! the force setpoint to the amplitude for `--duration`, returns to 0 N, disables and
//! releases; prints the rise time (10–90 %), settling time (2 % band), overshoot, peak and
//! steady-state error measured from the telemetry, and with `--config` the same figures of
//! `sea-model`'s prediction of the sampled loop (`sea_model::discrete`).
//!
//! Telemetry has history 1: a frame the command did not read in time is missing; time is
//! taken from the frames' cycle numbers, so a missed frame is a gap, never a shift, and
//! their count is reported.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use sea_config::RobotConfig;
use sea_config::to_model::ModelActuator;
use sea_model::discrete::DiscreteLoop;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, TelemetryFrame};
use serde::Serialize;
use serde_json::json;

use super::common::{
    CliError, InstanceArgs, StopSignal, actuator_names, fault_names, finish, print_json, resolve,
    secs, state_name,
};
use super::set::{claim_and_enable, duration_arg, let_go};
use crate::Client;

/// Arguments of `sea step`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The instance.
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// The actuator (name or index).
    pub actuator: String,
    /// The step, N (from 0 N).
    #[arg(allow_negative_numbers = true)]
    pub amplitude: f64,
    /// How long to hold the step, s.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    pub duration: f64,
    /// How long to hold 0 N before the step (the baseline), s.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.3)]
    pub settle: f64,
    /// Write every telemetry frame received (time from the step, cycle, desired and measured
    /// force, command, deflection, motor velocity, load position) to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// The daemon's robot file: also print sea-model's prediction of the step.
    #[arg(long, value_name = "ROBOT.toml")]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Figures of a step response (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// The force before the step (mean over the baseline), N.
    pub initial_n: f64,
    /// The force at the end (mean over the last 20 % of the step), N.
    pub final_n: f64,
    /// The force farthest in the step's direction, N.
    pub peak_n: f64,
    /// From 10 % to 90 % of the change from `initial_n` to `final_n`, s.
    pub rise_time_s: Option<f64>,
    /// From the step until the force stays within 2 % of the step size around `final_n`, s.
    pub settling_time_s: Option<f64>,
    /// How far the peak passes `final_n`, % of the change.
    pub overshoot_percent: f64,
    /// The commanded force minus `final_n`, N.
    pub steady_state_error_n: f64,
}

/// The metrics of samples `y` at times `t` (s from the step, increasing, gaps allowed) for
/// a step commanded from `initial` to `commanded`.
pub fn step_metrics(t: &[f64], y: &[f64], initial: f64, commanded: f64) -> StepMetrics {
    let n = t.len().min(y.len());
    let (t, y) = (&t[..n], &y[..n]);
    let t_end = t.last().copied().unwrap_or(0.0);
    let tail: Vec<f64> = t
        .iter()
        .zip(y)
        .filter(|(ti, _)| **ti >= 0.8 * t_end)
        .map(|(_, yi)| *yi)
        .collect();
    let final_n = if tail.is_empty() {
        f64::NAN
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    let span = final_n - initial;
    let dir = if commanded >= initial { 1.0 } else { -1.0 };
    let peak_n = y
        .iter()
        .copied()
        .fold(initial, |p, v| if (v - p) * dir > 0.0 { v } else { p });
    // The first time the normalised response reaches `level` (linear between samples).
    let crossing = |level: f64| -> Option<f64> {
        let norm = |v: f64| (v - initial) / span;
        let mut prev: Option<(f64, f64)> = None;
        for (&ti, &yi) in t.iter().zip(y) {
            let v = norm(yi);
            if v >= level {
                return Some(match prev {
                    Some((tp, vp)) if v > vp => tp + (ti - tp) * (level - vp) / (v - vp),
                    _ => ti,
                });
            }
            prev = Some((ti, v));
        }
        None
    };
    let rise_time_s = if span.abs() > 1e-9 {
        match (crossing(0.1), crossing(0.9)) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        }
    } else {
        None
    };
    let band = 0.02 * (commanded - initial).abs();
    let settling_time_s = match y.iter().rposition(|v| (v - final_n).abs() > band) {
        None => t.first().copied(),
        Some(last_out) if last_out + 1 < n => Some(t[last_out + 1]),
        Some(_) => None,
    };
    let overshoot_percent = if span.abs() > 1e-9 {
        ((peak_n - final_n) / span * 100.0).max(0.0)
    } else {
        0.0
    };
    StepMetrics {
        initial_n: initial,
        final_n,
        peak_n,
        rise_time_s,
        settling_time_s,
        overshoot_percent,
        steady_state_error_n: commanded - final_n,
    }
}

/// sea-model's prediction of the measured force F[k], k = 0..n, for a step of `amplitude`
/// N in the desired force of actuator `index` of `config` at k = 0, from rest: the sampled
/// closed loop the daemon runs (`DiscreteLoop::closed_loop`: plant with hold, one period of
/// command delay, the controller, the sensor and derivative filters).
pub fn predicted_step(
    config: &RobotConfig,
    index: usize,
    amplitude: f64,
    n: usize,
) -> Result<Vec<f64>, String> {
    let m = ModelActuator::from_config(config, index).map_err(|e| e.to_string())?;
    let l = DiscreteLoop::new(&m.actuator, &m.controller, &m.filters, config.rt().period_s)
        .map_err(|e| e.to_string())?;
    let ss = &l.closed_loop;
    let mut x = &ss.b * 0.0;
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        y.push(ss.c.dot(&x) + ss.d * amplitude);
        x = &ss.a * &x + &ss.b * amplitude;
    }
    Ok(y)
}

/// One received frame of the actuator.
#[derive(Debug, Clone, Copy)]
struct Row {
    sequence: u64,
    desired: f64,
    measured: f64,
    command: f64,
    deflection: f64,
    motor_velocity: f64,
    load_position: f64,
}

/// Phases of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Baseline,
    Step,
    Return,
}

fn run_step(
    client: &mut Client,
    index: usize,
    amplitude: f64,
    settle: Duration,
    hold: Duration,
    stop: &StopSignal,
) -> Result<Vec<(Phase, Row)>, CliError> {
    let names = actuator_names(client.info());
    let mut rows = Vec::new();
    let mut phase = Phase::Baseline;
    let mut phase_start = Instant::now();
    // Return to 0 N for a tenth of the step (the drop is in the CSV; not analysed).
    let ret = hold / 10;
    let mut seen_enabled = false;
    loop {
        if stop.raised() {
            return Err(CliError::Failed(
                "interrupted; the actuator was released".into(),
            ));
        }
        let elapsed = phase_start.elapsed();
        let next = match phase {
            Phase::Baseline if elapsed >= settle && seen_enabled => Some(Phase::Step),
            Phase::Step if elapsed >= hold => Some(Phase::Return),
            Phase::Return if elapsed >= ret => break,
            _ => None,
        };
        if let Some(p) = next {
            phase = p;
            phase_start = Instant::now();
        }
        let force = if phase == Phase::Step { amplitude } else { 0.0 };
        client.publish(|frame| {
            frame.set(index, ActuatorSetpoint::force(force));
        })?;
        client.wait_cycle(Duration::from_millis(100))?;
        if let Some(t) = client.telemetry()? {
            let frame: &TelemetryFrame = &t;
            let a = frame.actuators[index];
            let enabled = a.state() == Some(ActuatorState::Enabled);
            seen_enabled |= enabled;
            if a.state() == Some(ActuatorState::Fault) || (seen_enabled && !enabled) {
                return Err(CliError::Failed(format!(
                    "actuator {} left the enabled state during the step: {}, faults: {}; clear with `sea clear {}`",
                    names[index],
                    state_name(a.state),
                    fault_names(a.faults).join(", "),
                    names[index]
                )));
            }
            if enabled {
                rows.push((
                    phase,
                    Row {
                        sequence: frame.sequence,
                        desired: a.desired_force,
                        measured: a.measured_force,
                        command: a.command,
                        deflection: a.deflection,
                        motor_velocity: a.motor_velocity,
                        load_position: a.load_position,
                    },
                ));
            }
        }
    }
    Ok(rows)
}

/// The analysis of a run.
struct Analysis {
    step_sequence: u64,
    metrics: StepMetrics,
    frames: usize,
    missed: u64,
}

fn analyse(rows: &[(Phase, Row)], amplitude: f64, period_s: f64) -> Result<Analysis, CliError> {
    // The step cycle: the first frame whose applied setpoint is the step.
    let step_sequence = rows
        .iter()
        .find(|(_, r)| r.desired == amplitude)
        .map(|(_, r)| r.sequence)
        .ok_or_else(|| {
            CliError::Failed("no telemetry frame showed the step applied: the daemon did not apply the setpoints (see `sea status`: rejected setpoints)".into())
        })?;
    let baseline: Vec<f64> = rows
        .iter()
        .filter(|(p, r)| *p == Phase::Baseline && r.sequence < step_sequence)
        .map(|(_, r)| r.measured)
        .collect();
    let initial = if baseline.is_empty() {
        0.0
    } else {
        baseline.iter().sum::<f64>() / baseline.len() as f64
    };
    let step: Vec<&Row> = rows
        .iter()
        .filter(|(_, r)| r.sequence >= step_sequence && r.desired == amplitude)
        .map(|(_, r)| r)
        .collect();
    let t: Vec<f64> = step
        .iter()
        .map(|r| (r.sequence - step_sequence) as f64 * period_s)
        .collect();
    let y: Vec<f64> = step.iter().map(|r| r.measured).collect();
    let span = step.last().map_or(0, |r| r.sequence - step_sequence + 1);
    Ok(Analysis {
        step_sequence,
        metrics: step_metrics(&t, &y, initial, amplitude),
        frames: step.len(),
        missed: span.saturating_sub(step.len() as u64),
    })
}

fn write_csv(
    path: &PathBuf,
    rows: &[(Phase, Row)],
    step_sequence: u64,
    period_s: f64,
) -> Result<(), CliError> {
    let write = || -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(
            f,
            "t_s,cycle,phase,desired_force_n,measured_force_n,command,deflection_m,motor_velocity_m_s,load_position_m"
        )?;
        for (p, r) in rows {
            let t = (r.sequence as f64 - step_sequence as f64) * period_s;
            let phase = match p {
                Phase::Baseline => "baseline",
                Phase::Step => "step",
                Phase::Return => "return",
            };
            writeln!(
                f,
                "{t:.6},{},{phase},{},{},{},{},{},{}",
                r.sequence,
                r.desired,
                r.measured,
                r.command,
                r.deflection,
                r.motor_velocity,
                r.load_position
            )?;
        }
        f.flush()
    };
    write().map_err(|e| CliError::Failed(format!("cannot write {}: {e}", path.display())))
}

fn fmt_opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("not reached".to_string(), |x| {
        format!("{:.2} {unit}", x * scale)
    })
}

fn metrics_text(m: &StepMetrics) -> String {
    format!(
        "rise (10-90 %) {}, settling (2 %) {}, overshoot {:.1} %, peak {:.2} N, final {:.2} N (error {:.2} N)",
        fmt_opt(m.rise_time_s, 1e3, "ms"),
        fmt_opt(m.settling_time_s, 1e3, "ms"),
        m.overshoot_percent,
        m.peak_n,
        m.final_n,
        m.steady_state_error_n
    )
}

fn step(args: &Args) -> Result<(), CliError> {
    let stop = StopSignal::install()?;
    let settle = duration_arg("--settle", Some(args.settle))?.unwrap_or_default();
    let hold = duration_arg("--duration", Some(args.duration))?.unwrap_or_default();
    if !args.amplitude.is_finite() || args.amplitude == 0.0 {
        return Err(CliError::Failed(format!(
            "amplitude {}: give a non-zero force in N",
            args.amplitude
        )));
    }
    if hold.is_zero() {
        return Err(CliError::Failed("--duration must be > 0 s".into()));
    }
    // The prediction first: a bad robot file fails before the actuator moves.
    let config = match &args.config {
        Some(p) => Some(
            RobotConfig::from_file(p)
                .map_err(|e| CliError::Failed(format!("{}: {e}", p.display())))?,
        ),
        None => None,
    };
    let mut client = args.instance.connect()?;
    let index = resolve(client.info(), &args.actuator)?;
    let name = actuator_names(client.info())[index].clone();
    let period_s = secs(client.info().period_ns);
    let mask = ActuatorMask::single(index).ok_or_else(|| CliError::Failed("index".into()))?;
    claim_and_enable(&mut client, mask)?;
    let rows = run_step(&mut client, index, args.amplitude, settle, hold, &stop);
    let released = let_go(&mut client, mask);
    let rows = rows?;
    released?;
    let a = analyse(&rows, args.amplitude, period_s)?;
    if let Some(path) = &args.csv {
        write_csv(path, &rows, a.step_sequence, period_s)?;
    }
    let predicted = match &config {
        None => None,
        Some(c) => {
            let ci = c
                .actuators()
                .iter()
                .position(|x| x.name == name)
                .ok_or_else(|| {
                    CliError::Failed(format!("the robot file has no actuator {name:?}"))
                })?;
            let n = (args.duration / c.rt().period_s).round() as usize;
            let y = predicted_step(c, ci, args.amplitude, n).map_err(CliError::Failed)?;
            let t: Vec<f64> = (0..n).map(|k| k as f64 * c.rt().period_s).collect();
            Some(step_metrics(&t, &y, 0.0, args.amplitude))
        }
    };
    if args.json {
        print_json(&json!({
            "actuator": name,
            "index": index,
            "amplitude_n": args.amplitude,
            "period_s": period_s,
            "step_cycle": a.step_sequence,
            "frames": a.frames,
            "missed_cycles": a.missed,
            "measured": a.metrics,
            "predicted": predicted,
            "csv": args.csv.as_ref().map(|p| p.display().to_string()),
        }))
    } else {
        println!(
            "{name}: step of {} N at cycle {} ({} frames, {} cycles missed)",
            args.amplitude, a.step_sequence, a.frames, a.missed
        );
        println!("  measured:  {}", metrics_text(&a.metrics));
        if let Some(p) = &predicted {
            println!("  predicted: {}", metrics_text(p));
        }
        if let Some(path) = &args.csv {
            println!("  frames written to {}", path.display());
        }
        Ok(())
    }
}

/// Runs `sea step`.
pub fn run(args: &Args) -> ExitCode {
    finish(step(args), args.json)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_first_order_step() {
        // y = 1 − e^(−t/τ), τ = 10 ms, sampled at 1 ms for 200 ms: rise 10–90 % is
        // τ·ln 9 = 21.97 ms, settling (2 %) τ·ln 50 = 39.1 ms, no overshoot.
        let tau = 0.01;
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|t| 100.0 * (1.0 - (-t / tau).exp())).collect();
        let m = step_metrics(&t, &y, 0.0, 100.0);
        // Linear interpolation between 1 ms samples: within 0.1 ms.
        assert!(
            (m.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 1e-4,
            "{m:?}"
        );
        // Settling is the first sample inside the band: within one sample (1 ms).
        assert!(
            (m.settling_time_s.unwrap() - tau * 50f64.ln()).abs() <= 1e-3 + 1e-9,
            "{m:?}"
        );
        // No overshoot: the peak (last sample) exceeds the tail mean only by the tail's own
        // residue (< 1e-5 % of the step).
        assert!(m.overshoot_percent < 1e-5, "{m:?}");
        // The tail mean (last 20 %: t ≥ 160 ms, e^(−16) residue) is 100 N within 1e-4.
        assert!((m.final_n - 100.0).abs() < 1e-4, "{m:?}");
    }

    #[test]
    fn metrics_of_an_underdamped_negative_step() {
        // A −50 N step with a 20 % overshoot: y = −50 (1 − 1.2 e^(−t/τ)·cos… ) simplified to a
        // single bump: −50 N except −60 N at t = 5 ms.
        let t: Vec<f64> = (0..100).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                if (t - 0.005).abs() < 1e-9 {
                    -60.0
                } else if t < 0.003 {
                    0.0
                } else {
                    -50.0
                }
            })
            .collect();
        let m = step_metrics(&t, &y, 0.0, -50.0);
        // Peak −60 against final −50 over a −50 change: 20 %.
        assert!((m.overshoot_percent - 20.0).abs() < 1e-9, "{m:?}");
        assert_eq!(m.peak_n, -60.0);
        // The last sample outside ±1 N of −50 is the bump at 5 ms: settled at 6 ms.
        assert!((m.settling_time_s.unwrap() - 0.006).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn a_step_that_never_gets_there_has_no_rise_or_settling() {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 1e-3).collect();
        let y = vec![0.0; 50];
        let m = step_metrics(&t, &y, 0.0, 10.0);
        assert_eq!(m.rise_time_s, None);
        assert_eq!(m.steady_state_error_n, 10.0);
    }
}
