//! Scenario 4: the inertial load of fig. 4-17 — the hydro-elastic prototype pushing an
//! 18 kg free mass, under PI (K = 7.494e-6 A/N, K_i = 50 1/s) and under P (K_i = 0), both
//! on the CAN FD bus in one run. Stepped sines of desired force at low frequency; the force
//! ratio |F_l/F_d| of the frames received against eq. 4.25 with the valve (sea-model
//! `analysis::hydraulic::load_force`): under PI it tends to 1/(1 + m_eq/m_l) at low
//! frequency (m_eq = A/(K K_i K_v) = 17.5 kg here, eq. 4.21; the thesis's 20 kg with its
//! K), under P it rises at 20 dB/decade like a damper (b_eq = A/(K K_v), eq. 4.23).
//!
//! The fits are `sea_client::sweep`'s offline API (`Excitation::stepped` and `analyse`):
//! least squares over exactly the frames received, each at its cycle index, with the F_d the
//! daemon applied in that frame.
//!
//! Each point is checked twice: the stack against sea-model's nonlinear loop (sead's law on
//! sea-model's plant with the mass, offline) driven by the F_d sead applied, and the same
//! model driven by the clean sine — the thesis's experiment — against the sampled loop with
//! the free mass (`DiscreteLoop::free_mass_force`: the fixed-load force response and the
//! sampled output impedance closed through the mass), at every swept frequency, and at
//! 2 Hz against the continuous eq. 4.25, where sampling is negligible. (A first
//! version compared eq. 4.25 up to 8 Hz: P at 8 Hz came out 3.5 % below it, the 1.5 T of
//! delay of the hold and the command's period, 4.3° at 8 Hz, acting on the P loop's damper
//! impedance.)
//!
//! Symmetric piston (A2 = A): the model has one area.

use sea_client::sweep::{Excitation, Timing};
use sea_hil::analysis::{applied_desired, discrete_loop, model_of, nonlinear_samples};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, run_excitations, sweep_samples};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_fd};
use sea_model::analysis::hydraulic::load_force;
use sea_model::params::{Actuator, Controller};
use sea_model::tf::{Complex, FrequencyResponse};
use sea_plot::{BodePlot, BodePoint, BodeSeries};

/// Load mass, kg (fig. 4-16).
const MASS: f64 = 18.0;
/// Sine amplitude, N: the mass moves ±F/(m ω²) = ±1.8 cm at 2 Hz.
const AMPLITUDE: f64 = 50.0;
/// Swept frequencies, Hz (thesis: 2–100 Hz).
const FREQS: [f64; 6] = [2.0, 3.0, 5.0, 8.0, 16.0, 32.0];

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s4_inertial_load_pi_against_p() {
    let _vcan = exclusive_vcan();
    let mut text = robot::header("hil-s4", 1000.0, &[BusDef::new("fd", &vcan_fd(), true)]);
    let load = format!("kind = \"free_mass\", mass = {MASS:?}");
    text += &robot::hydro("pi", "fd", 1, robot::HYDRO_PI, &load, 1.2903e-4, "");
    text += &robot::hydro(
        "p",
        "fd",
        2,
        "law = \"pi\", kp = 7.494e-6, ki = 0.0",
        &load,
        1.2903e-4,
        "",
    );
    let rig = Rig::start(
        "s4_inertial",
        &text,
        &[SimSpec {
            bus: "fd".into(),
            faults: vec![],
        }],
    );
    let period = rig.config().rt().period_s;
    let timing = Timing {
        settle_s: 0.5,
        measure_periods: 3,
        measure_min_s: 0.5,
    };
    let ex = Excitation::stepped(&FREQS, AMPLITUDE, 0.0, period, &timing).expect("excitation");
    let (samples, config) = run_excitations(rig, &[&ex, &ex]);
    let c0 = samples[0].cycle;

    let mut results = Results::new("s4_inertial");
    let mut bode = BodePlot {
        title: format!("F_l/F_d with an {MASS} kg free mass, hydro-elastic actuator (fig. 4-17)"),
        ..BodePlot::default()
    };
    let mut csv = Vec::new();
    for (i, name) in ["PI", "P"].iter().enumerate() {
        // Each actuator through to_model (the P one is the PI law with K_i = 0).
        let m = model_of(&config, i);
        let (Actuator::Hydraulic(p), Controller::PI { k, ki }) = (&m.actuator, &m.controller)
        else {
            panic!("hydraulic PI expected")
        };
        let tf = load_force(p, *k, *ki, MASS).expect("eq. 4.25");
        let dl = discrete_loop(&config, i);
        let sampled = dl.free_mass_force(MASS).expect("free mass");
        let ours = sweep_samples(&samples, i, c0);
        // The stack against sea-model's nonlinear loop driven by the F_d sead applied (the
        // mass remembers: a setpoint the client published late, which sead held, bends the
        // response for cycles; under load, up to half of them were, and the ratio of the fits
        // no longer divided it out: −8° at 2 Hz under P). The thesis's experiment, the clean
        // sine, on the same model against the sampled loop with the mass and eq. 4.25.
        let (applied, held) = applied_desired(&ours, &ex);
        eprintln!(
            "s4: {name}: {} of {} frames received, {held} of them with a held setpoint",
            ours.len(),
            applied.len()
        );
        let clean: Vec<f64> = (0..=ex.cycles()).map(|k| ex.force_at(k)).collect();
        let fits = ex
            .analyse(&ours)
            .into_iter()
            .zip(ex.analyse(&nonlinear_samples(&config, i, &applied)))
            .zip(ex.analyse(&nonlinear_samples(&config, i, &clean)));
        let mut measured_pts = Vec::new();
        for (j, (w, ((r, p), q))) in ex.windows().iter().zip(fits).enumerate() {
            let hz = w.freq_hz;
            let r = r.unwrap_or_else(|e| panic!("{name} at {hz} Hz: {e}"));
            let p = p.unwrap_or_else(|e| panic!("{name} model at {hz} Hz: {e}"));
            let q = q.unwrap_or_else(|e| panic!("{name} clean model at {hz} Hz: {e}"));
            let wr = std::f64::consts::TAU * hz;
            let model: Complex<f64> = sampled.at(wr);
            measured_pts.push(BodePoint::from_complex(hz, r.re, r.im));
            csv.push(vec![
                i as f64,
                hz,
                r.magnitude(),
                r.phase_deg,
                model.norm(),
                model.arg().to_degrees(),
                r.coherence,
                r.desired.samples as f64,
            ]);
            // 3 % of the model: the same plant and law, but the emulator quantises the
            // deflection (0.5 µm) and the wire scales the command.
            results.check_response(
                "fig. 4-17",
                &format!("{name} through sead vs the nonlinear model as applied"),
                "—",
                Complex::new(p.re, p.im),
                &r,
                "same plant and law offline; quantisation",
            );
            let thesis = if i == 1 && hz <= 8.0 {
                "rises 20 dB/dec"
            } else {
                "—"
            };
            // 3 % of the model: the nonlinear plant integrated in RK4 steps against the
            // sampled linear loop's exact ZOH (which neglects the mass's response to the
            // hold's ripple), and the flow law (50 N is 0.4 MPa, 2 % of P_s).
            results.check_response(
                "fig. 4-17",
                &format!("{name}, clean sine (model) vs the sampled loop with the mass"),
                thesis,
                model,
                &q,
                "integration, flow law",
            );
            if j == 0 {
                let c = tf.at(wr).norm();
                eprintln!(
                    "s4: {name} at {hz} Hz: sampled model {:.4}, continuous eq. 4.25 {c:.4} ({:+.2} %)",
                    model.norm(),
                    100.0 * (model.norm() / c - 1.0)
                );
                results.check(
                    "fig. 4-17, eq. 4.25",
                    &format!("{name}: |F_l/F_d| at {hz} Hz, clean sine, vs continuous eq. 4.25"),
                    if i == 0 {
                        "≈ 1/(1+20/18) = 0.47 (DC)"
                    } else {
                        "→ 0 at DC (free zero, eq. 4.28)"
                    },
                    c,
                    q.magnitude(),
                    // 3 % as above; at 2 Hz the sampled and continuous models differ by well
                    // under 1 % (printed above).
                    0.03 * c,
                    "3 % (sampling is negligible at 2 Hz)",
                );
            }
        }
        let model_pts: Vec<BodePoint> = (0..80)
            .map(|j| 1.0 * 64f64.powf(j as f64 / 79.0))
            .map(|f| {
                let v = sampled.at(std::f64::consts::TAU * f);
                BodePoint::from_complex(f, v.re, v.im)
            })
            .collect();
        bode.series.push(BodeSeries::line(
            format!("{name}: sea-model, sampled loop with the mass"),
            model_pts,
        ));
        bode.series.push(BodeSeries::markers(
            format!("{name}: measured"),
            measured_pts,
        ));
    }
    results.csv(
        "response",
        &[
            "law_0pi_1p",
            "freq_hz",
            "magnitude",
            "phase_deg",
            "model_magnitude",
            "model_phase_deg",
            "coherence",
            "samples",
        ],
        csv,
    );
    results.bode_plot("bode", &bode);
    results.finish();
}
