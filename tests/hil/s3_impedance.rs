//! Scenario 3: output impedance with the load moved (thesis case 2): the EM prototype under
//! PD commanded to zero force while `sea-sim` moves its output sinusoidally (`prescribed`
//! load, x_l = a sin(2π f t), one actuator per frequency on one classic bus). |F_l/x_l| from
//! the frames received (the measured force fitted by `sea_client::sweep::fit_sinusoid` at
//! the motion's phase) against sea-model's sampled impedance (`DiscreteLoop::impedance`)
//! and, at the lowest frequency, the continuous eq. 5.8/5.14 (`analysis::em::impedance`).
//!
//! Magnitudes only: the motion's phase is the emulator's time (its SYNC count × T), which
//! may sit a cycle off the daemon's cycle index the fit uses (10.8° at 30 Hz); the
//! magnitude does not depend on it.

use std::f64::consts::TAU;

use sea_client::sweep::fit_sinusoid;
use sea_hil::analysis::{discrete_loop, model_of};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, all, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_classic};
use sea_model::analysis::em::impedance;
use sea_model::params::{Actuator, Controller};
use sea_model::tf::FrequencyResponse;
use sea_plot::{FrequencyPlot, Series};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

/// (frequency Hz, amplitude m), each small enough that the motor, following the load to
/// hold zero force, stays inside its force limit: it needs about m_m ω² a + b_m ω a of motor
/// force (F_sat = 1350 N), 142 N at 7.5 Hz with 0.5 mm and 480 N at 30 Hz with 0.1 mm (a
/// guest run with 0.5 mm at 30 Hz needed 2300 N: the command clamped, the motor lagged the
/// load and |Z| came out 3.95e5 N/m, above k_s, against the linear model's 1.66e5). The
/// motion runs from the emulator's start, also while the drive is not yet enabled: the
/// passive actuator then resonates at ω_o = 7.5 Hz (open-loop ζ = 0.2, ×2.5), so 7.5 Hz
/// gets 0.5 mm (a guest run with 2 mm latched the 5 mm deflection limit before enabling).
const MOTIONS: [(f64, f64); 3] = [(1.0, 0.01), (7.5, 0.0005), (30.0, 0.0001)];

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s3_output_impedance_matches_the_model() {
    let _vcan = exclusive_vcan();
    let mut text = robot::header(
        "hil-s3",
        1000.0,
        &[BusDef::new("b", &vcan_classic(), false)],
    );
    for (i, (f, a)) in MOTIONS.iter().enumerate() {
        text += &robot::em(
            &format!("em{i}"),
            "b",
            (i + 1) as u8,
            robot::EM_PD,
            &format!("kind = \"prescribed\", amplitude = {a:?}, frequency_hz = {f:?}"),
            "",
        );
    }
    let mut rig = Rig::start(
        "s3_impedance",
        &text,
        &[SimSpec {
            bus: "b".into(),
            faults: vec![],
        }],
    );
    let period = rig.config().rt().period_s;
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(MOTIONS.len());
    claim_and_enable(&mut client, mask);
    // 0.5 s for the loop to settle on the motion, then 2 s (two periods at 1 Hz) measured.
    drive(&mut client, 500, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let samples = drive(&mut client, 2000, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let config = rig.config().clone();
    drop(client);
    rig.stop();

    let mut results = Results::new("s3_impedance");
    let mut measured = Vec::new();
    let mut csv = Vec::new();
    let dl = discrete_loop(&config, 0);
    let m = model_of(&config, 0);
    let (Actuator::Em(p), Controller::PD { kp, kd, .. }) = (&m.actuator, &m.controller) else {
        panic!("EM PD expected")
    };
    let cont = impedance(p, *kp, *kd).expect("eq. 5.8");
    for (i, (f, a)) in MOTIONS.iter().enumerate() {
        let fit = fit_sinusoid(samples.iter().map(|s| {
            (
                TAU * f * s.cycle as f64 * period,
                s.actuators[i].measured_force,
            )
        }))
        .expect("fit");
        let z = fit.amplitude / a;
        let model = dl.impedance().at(TAU * f).norm();
        // Relative standard error of the amplitude from the residual (white): √(2/N)·σ/A.
        let sigma = (2.0 / fit.samples as f64).sqrt() * fit.residual_rms / fit.amplitude;
        eprintln!(
            "s3: {f} Hz: |Z| {z:.1} N/m (model {model:.1}), {} frames, r² {:.4}",
            fit.samples, fit.r2
        );
        results.check(
            "eqs. 5.8/5.14, fig. 5-8",
            &format!("|Z| at {f} Hz (N/m)"),
            "—",
            model,
            z,
            // 5 % of the model: the emulator's RK4 micro-steps and its prescribed motion
            // sampled per micro-step against the model's exact plant response (sead's
            // in-process tests agree to 3 %), plus 2 % for the motor's back-EMF line
            // (0.1 of V_sat: F_sat/V_sat·v against b_m), plus 3 σ of the fit.
            0.05 * model + 3.0 * sigma * z,
            "5 % (integration, back-EMF at 0.1 V_sat) + 3 σ of the fit",
        );
        if i == 0 {
            let c = cont.at(TAU * f).norm();
            results.check(
                "eq. 5.8, fig. 1-5",
                &format!("|Z| at {f} Hz vs the continuous model (N/m)"),
                "mass + damper at low frequency",
                c,
                z,
                0.05 * c + 3.0 * sigma * z,
                "as above; sampling is negligible at 1 Hz",
            );
        }
        measured.push((*f, 20.0 * z.log10()));
        csv.push(vec![*f, *a, z, model, fit.r2, fit.samples as f64]);
    }
    let grid: Vec<f64> = (0..100)
        .map(|j| 0.5 * 400f64.powf(j as f64 / 99.0))
        .collect();
    let plot = FrequencyPlot {
        title: "EM prototype output impedance, F_d = 0 (fig. 5-8)".into(),
        y_label: "|F_l/x_l| (dB re 1 N/m)".into(),
        series: vec![
            Series::line(
                "sea-model discrete",
                grid.iter()
                    .map(|&f| (f, 20.0 * dl.impedance().at(TAU * f).norm().log10()))
                    .collect(),
            ),
            Series::dashed(
                "continuous eq. 5.8",
                grid.iter()
                    .map(|&f| (f, 20.0 * cont.at(TAU * f).norm().log10()))
                    .collect(),
            ),
            Series::markers("measured through sead", measured),
        ],
        ..FrequencyPlot::default()
    };
    results.frequency_plot("impedance", &plot);
    results.csv(
        "impedance",
        &[
            "freq_hz",
            "amplitude_m",
            "z_n_per_m",
            "model_n_per_m",
            "r2",
            "samples",
        ],
        csv,
    );
    results.finish();
}
