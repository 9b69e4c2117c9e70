//! Scenario 3: output impedance with the load moved (thesis case 2), both prototypes
//! commanded to zero force while `sea-sim` moves their outputs sinusoidally (`prescribed`
//! load, one actuator per frequency): the EM prototype under PD on a classic bus, the
//! hydro-elastic prototype under PI on the CAN FD bus. The emulator starts each motion when
//! its drive enters Operation Enabled and fades it in over its first period (sim/README.md);
//! the frames are measured after the slowest one's ramp.
//!
//! Z = F_l/x_l from the frames received: the measured force and the load position of the same
//! frames (the hydraulic FD TPDO carries x_l; on the classic bus sead reports x_m − x_s) are
//! fitted by `sea_client::sweep::fit_sinusoid` at the motion's frequency, so magnitude and
//! phase are those of the samples x_l(kT), F_l[k] that sea-model's sampled impedance
//! (`DiscreteLoop::impedance`) predicts. At the lowest frequency |Z| is also compared with the
//! continuous models — eq. 5.8/5.14 (`analysis::em::impedance`) and eq. 4.16 in dimensional
//! form (eq. 4.8, `analysis::hydraulic::impedance`) — and the hydro-elastic |Z|/ω² with its
//! equivalent mass m_eq = A/(K K_i K_v) (eqs. 4.20–4.21, fig. 4-6). Two more hydro-elastic
//! actuators (on a classic bus of their own) move at amplitudes where the flow law is not
//! linear: checked against sea-model's nonlinear loop moved the same way, and the linear
//! model's error against the flow factor's describing function.

use std::f64::consts::TAU;

use sea_client::sweep::{SineFit, fit_sinusoid};
use sea_config::RobotConfig;
use sea_hil::analysis::{discrete_loop, model_of, predicted_nonlinear_moved};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, Sample, SimSpec, all, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{ALL_VCAN, exclusive_vcan, vcan_classic, vcan_fd};
use sea_model::analysis::{em, hydraulic};
use sea_model::params::{Actuator, Controller};
use sea_model::tf::{Complex, FrequencyResponse};
use sea_plot::{FrequencyPlot, Marker, Series};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorTelemetry;

/// The EM prototype's motions (frequency Hz, amplitude m), each small enough that the motor,
/// following the load to hold zero force, stays inside its force limit: it needs about
/// |m_m ω² + j b_m ω|·a of motor force (the inertial and damping terms in quadrature),
/// against F_sat = 1350 N reduced by the back-EMF line F_sat (1 − v/V_sat) (V_sat = 0.25 m/s):
/// 165 N of 1010 N at 1 Hz with 1 cm (v = 63 mm/s), 308 N of 1100 N at 7.5 Hz with 1 mm
/// (47 mm/s), 457 N of 1250 N at 30 Hz with 0.1 mm (19 mm/s) — a guest run with 0.5 mm at
/// 30 Hz needed 2300 N: the command clamped, the motor lagged the load and |Z| came out
/// 3.95e5 N/m, above k_s, against the linear model's 1.66e5. The spring deflects |Z|·a/k_s,
/// at most 0.06 mm of the 5 mm limit (at 30 Hz). (Before the motion started on enable,
/// 7.5 Hz had to stay at 0.5 mm: the passive actuator resonated there while not yet
/// enabled.)
const EM_MOTIONS: [(f64, f64); 3] = [(1.0, 0.01), (7.5, 0.001), (30.0, 0.0001)];

/// The hydro-elastic prototype's motions (frequency Hz, amplitude m): 1 Hz, where |Z| ≈
/// m_eq ω²; 25 Hz ≈ ω_o = k_s K_sat/A² = 160 rad/s; 60 Hz, where the sampled loop's |Z| is
/// 6.9e5 N/m = 2.4 k_s (eq. 4.8's continuous one: 3.4e5; the period's delay erodes the loop's
/// phase there). The amplitudes keep the force |Z|·a near 7 N, 35 N and 34 N: the spring
/// deflects at most 0.12 mm of its 9.4 mm limit, the valve current |K (1 + K_i/jω) Z|·a is
/// 0.41, 0.27 and 0.26 mA of the 10 mA rating (the valve's flow limit Q_o = K_v · 10 mA), and
/// the load pressure |F_l|/A stays within 1.3 % of P_s. That last bound matters: the
/// emulator's flow law Q = q (1 − P_L/P_s) takes P_L = ±F_l/A by the sign of the flow, so the
/// factor is 1 − |q|·F_l/(q A P_s), whose describing function changes the valve gain by up to
/// 8/(3π)·|F_l|/(A P_s) at the motion's own frequency — ≤ 1.1 % here. A guest run with 1 mm
/// at 25 Hz and 0.5 mm at 60 Hz (164 N and 324 N: 6 % and 12 % of P_s A) measured |Z| 5.3 %
/// and 5.6 % below the sampled model and ∠Z 5.4° off at 60 Hz (an 11 % complex error), as
/// that predicts (5 % and 10 %); at these amplitudes the guest measured 1.1 % and 0.6 %.
/// A symmetric piston (A₂ = A), as eq. 4.16 assumes: with the prototype's A₂ = 0.75 A the
/// piston's speed per flow would differ by direction, another non-linearity at the motion's
/// frequency.
const HYDRO_MOTIONS: [(f64, f64); 3] = [(1.0, 0.01), (25.0, 0.0002), (60.0, 0.00005)];

/// The hydro-elastic motions large enough for the flow law to show (the amplitudes of the
/// first guest run, 6 % and 12 % of P_s A): checked against sea-model's nonlinear loop moved
/// the same way (`analysis::predicted_nonlinear_moved`), and the linear model's error at them
/// against the describing function of the flow factor above, 8/(3π)·|F_l|/(A P_s).
const HYDRO_LARGE_MOTIONS: [(f64, f64); 2] = [(25.0, 0.001), (60.0, 0.0005)];

/// Cycles of zero force between the drives' enable and the measurement: the emulator's start
/// ramp of the slowest motion (its first period, 1 s at 1 Hz), then 0.3 s for the loops'
/// transients (the slowest closed-loop pole, the hydro-elastic PI's near S = −0.37 ω_o =
/// −60 rad/s of eq. 4.15's characteristic polynomial, decays 18 time constants in it).
const SETTLE_CYCLES: u64 = 1300;

/// Cycles measured: two periods at 1 Hz.
const MEASURED_CYCLES: u64 = 2000;

/// One actuator's fits over the measured frames.
struct Measured {
    force: SineFit,
    motion: SineFit,
    /// F_l/x_l as a complex ratio of the two fits' phasors, N/m.
    z: Complex<f64>,
    /// Relative standard error of z (of |z| as a fraction, of ∠z in rad), the residuals taken
    /// as white: √(2/N)·√((σ_F/A_F)² + (σ_x/A_x)²).
    sigma: f64,
}

fn measure(samples: &[Sample], index: usize, freq_hz: f64, period: f64) -> Measured {
    let fit = |value: fn(&ActuatorTelemetry) -> f64| {
        fit_sinusoid(samples.iter().map(|s| {
            (
                TAU * freq_hz * s.cycle as f64 * period,
                value(&s.actuators[index]),
            )
        }))
        .expect("fit")
    };
    let force = fit(|a| a.measured_force);
    let motion = fit(|a| a.load_position);
    // y = a sin φ + b cos φ is Im((a + j b) e^{jφ}): the phasor is a + j b.
    let phasor = |f: &SineFit| Complex::new(f.sin, f.cos);
    let z = phasor(&force) / phasor(&motion);
    let sigma = (2.0 / force.samples as f64).sqrt()
        * ((force.residual_rms / force.amplitude).powi(2)
            + (motion.residual_rms / motion.amplitude).powi(2))
        .sqrt();
    Measured {
        force,
        motion,
        z,
        sigma,
    }
}

/// An angle in [−180°, 180°).
fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s3_output_impedance_matches_the_model() {
    let _vcan = exclusive_vcan();
    let mut text = robot::header(
        "hil-s3",
        1000.0,
        &[
            BusDef::new("em", &vcan_classic(), false),
            BusDef::new("hydro", &vcan_fd(), true),
            // The large motions on a bus of their own: with them the FD bus's SYNC and five
            // TPDOs would not fit the 0.5 ms sync window (sead refuses it).
            BusDef::new("hydro-large", ALL_VCAN[1].0, false),
        ],
    );
    let load = |(f, a): (f64, f64)| {
        format!("kind = \"prescribed\", amplitude = {a:?}, frequency_hz = {f:?}")
    };
    for (i, &m) in EM_MOTIONS.iter().enumerate() {
        text += &robot::em(
            &format!("em{i}"),
            "em",
            (i + 1) as u8,
            robot::EM_PD,
            &load(m),
            "",
        );
    }
    for (bus, motions) in [
        ("hydro", &HYDRO_MOTIONS[..]),
        ("hydro-large", &HYDRO_LARGE_MOTIONS[..]),
    ] {
        for (i, &m) in motions.iter().enumerate() {
            text += &robot::hydro(
                &format!("{bus}{i}"),
                bus,
                (i + 1) as u8,
                robot::HYDRO_PI,
                &load(m),
                1.2903e-4,
                "",
            );
        }
    }
    let mut rig = Rig::start(
        "s3_impedance",
        &text,
        &[
            SimSpec::plain("em"),
            SimSpec::plain("hydro"),
            SimSpec::plain("hydro-large"),
        ],
    );
    let period = rig.config().rt().period_s;
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let n = EM_MOTIONS.len() + HYDRO_MOTIONS.len() + HYDRO_LARGE_MOTIONS.len();
    let mask = ActuatorMask::first(n);
    claim_and_enable(&mut client, mask);
    drive(&mut client, SETTLE_CYCLES, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let samples = drive(&mut client, MEASURED_CYCLES, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let config = rig.config().clone();
    drop(client);
    rig.stop();

    let mut results = Results::new("s3_impedance");
    let halves = [
        ("EM", 0, &EM_MOTIONS[..]),
        ("hydro-elastic", EM_MOTIONS.len(), &HYDRO_MOTIONS[..]),
    ];
    for (name, first, motions) in halves {
        let dl = discrete_loop(&config, first);
        let m = model_of(&config, first);
        // The continuous model, the equivalent mass (hydraulic), the thesis's figure and what
        // it says of the low-frequency impedance.
        let (cont, m_eq, figure, low) = match (&m.actuator, &m.controller) {
            (Actuator::Em(p), Controller::PD { kp, kd, .. }) => (
                em::impedance(p, *kp, *kd).expect("eq. 5.8"),
                None,
                "eqs. 5.8/5.14, fig. 5-8",
                "mass + damper at low frequency",
            ),
            (Actuator::Hydraulic(p), Controller::PI { k, ki, .. }) => (
                hydraulic::impedance(p, *k, *ki).expect("eq. 4.8"),
                Some(hydraulic::equivalent_mass(p, *k, *ki).expect("eq. 4.21")),
                "eqs. 4.8/4.16, fig. 4-6",
                "a mass at low frequency (40 dB/dec)",
            ),
            other => panic!("EM PD or hydraulic PI expected, got {other:?}"),
        };
        let mut points = Vec::new();
        let mut csv = Vec::new();
        for (j, &(f, a)) in motions.iter().enumerate() {
            let i = first + j;
            let w = TAU * f;
            let r = measure(&samples, i, f, period);
            let model = dl.impedance().at(w);
            let c = cont.at(w);
            let z = r.z.norm();
            eprintln!(
                "s3: {name} {f} Hz: |Z| {z:.1} N/m ∠{:.2}° (sampled model {:.1} ∠{:.2}°, \
                 continuous {:.1} ∠{:.2}°); x_l {:.4} mm of {:.4}; {} frames, r² F {:.5} x {:.6}",
                r.z.arg().to_degrees(),
                model.norm(),
                model.arg().to_degrees(),
                c.norm(),
                c.arg().to_degrees(),
                r.motion.amplitude * 1e3,
                a * 1e3,
                r.force.samples,
                r.force.r2,
                r.motion.r2,
            );
            results.check(
                figure,
                &format!("{name}: x_l amplitude at {f} Hz, from the frames (mm)"),
                "—",
                a * 1e3,
                r.motion.amplitude * 1e3,
                // The frames sample the path itself (the chord input ends on it each period),
                // up to the PDO's counts (0.1 µm of position, 0.5 µm of deflection on the
                // classic bus's x_m − x_s); a window reaching into the start ramp would see
                // the amplitude reduced.
                (0.01 * a + 3.0 * (2.0 / r.motion.samples as f64).sqrt() * r.motion.residual_rms)
                    * 1e3,
                "1 % + 3 σ of the fit: the path's samples, PDO counts",
            );
            results.check(
                figure,
                &format!("{name}: |Z| at {f} Hz (N/m)"),
                "—",
                model.norm(),
                z,
                // 5 % of the model: the emulator's RK4 micro-steps against the model's exact
                // plant response (sead's in-process tests agree to 3 %), plus 2 % for what
                // the linear model leaves out: the EM's back-EMF line (far from binding) and
                // the valve's flow factor (≤ 1.1 %; see the amplitudes), plus 3 σ of the fits.
                0.05 * model.norm() + 3.0 * r.sigma * z,
                "5 % (integration 3 %, back-EMF and flow-law factor 2 %) + 3 σ of the fits",
            );
            let dphase = wrap_deg(r.z.arg().to_degrees() - model.arg().to_degrees());
            results.check(
                figure,
                &format!("{name}: ∠Z − sampled model at {f} Hz (deg)"),
                "—",
                0.0,
                dphase,
                // x_l and F_l come from the same frames, so no timing between the emulator
                // and sead enters; 3° is the 5 % magnitude allowance as an angle
                // (atan 0.05 = 2.9°): a complex error of 5 % may turn the ratio that far.
                3.0 + 3.0 * r.sigma.to_degrees(),
                "3° (the 5 % above as an angle) + 3 σ of the fits",
            );
            if j == 0 {
                results.check(
                    figure,
                    &format!("{name}: |Z| at {f} Hz vs the continuous model (N/m)"),
                    low,
                    c.norm(),
                    z,
                    // The sampled and continuous models differ by the period's delay and
                    // hold, ~1.5 ωT = 0.5° at 1 Hz: negligible in magnitude.
                    0.05 * c.norm() + 3.0 * r.sigma * z,
                    "as above; sampling is negligible at 1 Hz",
                );
                if let Some(m_eq) = m_eq {
                    eprintln!(
                        "s3: {name} {f} Hz: continuous |Z|/(m_eq ω²) = {:.4} (m_eq {m_eq:.2} kg)",
                        c.norm() / (m_eq * w * w)
                    );
                    results.check(
                        "eqs. 4.20–4.21, figs. 4-6, 4-7",
                        &format!("{name}: equivalent mass |Z|/ω² at {f} Hz (kg)"),
                        "20 kg (§4.4.1, with its K; 17.5 kg with fig. 4-5's K)",
                        m_eq,
                        z / (w * w),
                        // m_eq ω² is eq. 4.16's low-frequency limit; at 1 Hz eq. 4.8 lies
                        // 0.5 % below it (the valve lag and the integral zero, printed above).
                        0.05 * m_eq + 3.0 * r.sigma * z / (w * w),
                        "5 % (integration; eq. 4.16 is 0.5 % below m_eq ω² at 1 Hz) + 3 σ",
                    );
                }
            }
            points.push((f, 20.0 * z.log10()));
            csv.push(vec![
                f,
                a,
                r.motion.amplitude,
                z,
                r.z.arg().to_degrees(),
                model.norm(),
                model.arg().to_degrees(),
                c.norm(),
                r.force.r2,
                r.motion.r2,
                r.force.samples as f64,
            ]);
        }
        let stem = if m_eq.is_some() {
            "impedance_hydro"
        } else {
            "impedance_em"
        };
        let grid: Vec<f64> = (0..100)
            .map(|j| 0.5 * 400f64.powf(j as f64 / 99.0))
            .collect();
        let db = |z: Complex<f64>| 20.0 * z.norm().log10();
        let mut series = vec![
            Series::line(
                "sea-model sampled",
                grid.iter()
                    .map(|&f| (f, db(dl.impedance().at(TAU * f))))
                    .collect(),
            ),
            Series::dashed(
                "continuous",
                grid.iter().map(|&f| (f, db(cont.at(TAU * f)))).collect(),
            ),
        ];
        let mut markers = Vec::new();
        if let (Some(m_eq), Actuator::Hydraulic(p)) = (m_eq, &m.actuator) {
            series.push(Series::dashed(
                "m_eq ω² (eq. 4.20)",
                grid.iter()
                    .filter(|&&f| f <= 20.0)
                    .map(|&f| (f, 20.0 * (m_eq * (TAU * f).powi(2)).log10()))
                    .collect(),
            ));
            let wo = hydraulic::large_force_bandwidth(p).expect("eq. 4.13");
            markers.push(Marker::new(wo / TAU, "ω_o"));
        }
        series.push(Series::markers("measured through sead", points));
        let plot = FrequencyPlot {
            title: format!("{name} prototype output impedance, F_d = 0 ({figure})"),
            y_label: "|F_l/x_l| (dB re 1 N/m)".into(),
            series,
            markers,
            ..FrequencyPlot::default()
        };
        results.frequency_plot(stem, &plot);
        results.csv(
            stem,
            &[
                "freq_hz",
                "amplitude_m",
                "x_l_fitted_m",
                "z_n_per_m",
                "z_phase_deg",
                "model_n_per_m",
                "model_phase_deg",
                "continuous_n_per_m",
                "r2_force",
                "r2_motion",
                "samples",
            ],
            csv,
        );
    }
    large_hydro_motions(&mut results, &config, &samples, period);
    results.finish();
}

/// The hydro-elastic prototype at [`HYDRO_LARGE_MOTIONS`]: Z through sead against sea-model's
/// nonlinear loop moved the same way, fitted the same way over the same number of cycles after
/// the same settling (the offline path starts at full amplitude without the emulator's ramp;
/// both are in their periodic steady state by then), and the linear sampled model's shortfall
/// against the flow factor's describing function.
fn large_hydro_motions(
    results: &mut Results,
    config: &RobotConfig,
    samples: &[Sample],
    period: f64,
) {
    let first = EM_MOTIONS.len() + HYDRO_MOTIONS.len();
    let Actuator::Hydraulic(p) = model_of(config, first).actuator else {
        panic!("hydraulic expected")
    };
    let figure = "eqs. 4.8/4.9–4.10, fig. 4-6";
    let mut csv = Vec::new();
    for (j, &(f, a)) in HYDRO_LARGE_MOTIONS.iter().enumerate() {
        let i = first + j;
        let w = TAU * f;
        let r = measure(samples, i, f, period);
        let n = SETTLE_CYCLES + MEASURED_CYCLES;
        let offline =
            predicted_nonlinear_moved(config, i, |k| a * (w * k as f64 * period).sin(), n);
        let tail: Vec<Sample> = offline
            .iter()
            .enumerate()
            .skip(SETTLE_CYCLES as usize)
            .map(|(k, &(force, x))| Sample {
                cycle: k as u64,
                actuators: vec![ActuatorTelemetry {
                    measured_force: force,
                    load_position: x,
                    ..ActuatorTelemetry::EMPTY
                }],
            })
            .collect();
        let model = measure(&tail, 0, f, period);
        let linear = discrete_loop(config, i).impedance().at(w);
        // The flow factor's describing function at the measured force amplitude.
        let flow_factor = 8.0 / (3.0 * std::f64::consts::PI) * r.force.amplitude
            / (p.piston_area * p.supply_pressure);
        eprintln!(
            "s3: hydro-elastic large {f} Hz, {:.2} mm: |Z| {:.4e} ∠{:.2}° (nonlinear model {:.4e} \
             ∠{:.2}°, linear {:.4e}: |Z| {:.1} % high; describing function {:.1} %)",
            a * 1e3,
            r.z.norm(),
            r.z.arg().to_degrees(),
            model.z.norm(),
            model.z.arg().to_degrees(),
            linear.norm(),
            100.0 * (linear.norm() / r.z.norm() - 1.0),
            100.0 * flow_factor,
        );
        results.check(
            figure,
            &format!(
                "hydro-elastic, {} mm: |Z| at {f} Hz vs the nonlinear loop (N/m)",
                a * 1e3
            ),
            &format!(
                "{:.0} % of P_s A",
                100.0 * r.force.amplitude / (p.piston_area * p.supply_pressure)
            ),
            model.z.norm(),
            r.z.norm(),
            // 2 %: the same plant and law offline (sea-sim's RK4 and sead's law); what is left
            // is the sensor's 0.5 µm and the PDO's counts, plus 3 σ of the fits.
            0.02 * model.z.norm() + 3.0 * r.sigma * r.z.norm(),
            "2 % (same plant and law offline; quantisation) + 3 σ of the fits",
        );
        results.check(
            figure,
            &format!(
                "hydro-elastic, {} mm: ∠Z − nonlinear loop at {f} Hz (deg)",
                a * 1e3
            ),
            "—",
            0.0,
            wrap_deg(r.z.arg().to_degrees() - model.z.arg().to_degrees()),
            // 1.2°: the 2 % above as an angle, plus 3 σ of the fits.
            1.2 + 3.0 * r.sigma.to_degrees(),
            "the 2 % as an angle + 3 σ of the fits",
        );
        // The linear model's complex error |Z_lin − Z|/|Z|: the flow factor scales the valve's
        // gain at the motion's frequency by its describing function.
        let linear_error = (linear - r.z).norm() / r.z.norm();
        results.check(
            figure,
            &format!(
                "hydro-elastic, {} mm: linear model's error |Z_lin − Z|/|Z| at {f} Hz (%)",
                a * 1e3
            ),
            "flow falls with load pressure (eqs. 4.9–4.10)",
            100.0 * flow_factor,
            100.0 * linear_error,
            // 30 % of it: the describing function is the flow factor's first harmonic alone;
            // how the loop turns a valve-gain change into an impedance change is left out.
            30.0 * flow_factor,
            "30 %: the flow factor's first harmonic, the loop's response left out",
        );
        csv.push(vec![
            f,
            a,
            r.force.amplitude,
            r.z.norm(),
            r.z.arg().to_degrees(),
            model.z.norm(),
            model.z.arg().to_degrees(),
            linear.norm(),
            linear.arg().to_degrees(),
            flow_factor,
        ]);
    }
    results.csv(
        "impedance_hydro_large",
        &[
            "freq_hz",
            "amplitude_m",
            "force_amplitude_n",
            "z_n_per_m",
            "z_phase_deg",
            "nonlinear_n_per_m",
            "nonlinear_phase_deg",
            "linear_n_per_m",
            "linear_phase_deg",
            "flow_factor_describing_function",
        ],
        csv,
    );
}
