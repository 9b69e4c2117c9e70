//! Scenario 2: large-force bandwidth (figs. 4-14, 5-16). Load fixed, both prototypes in one
//! run (EM under PD on a classic bus, hydro-elastic under PI on CAN FD, a `sea-sim` each),
//! commanded to oscillate at their maximum force at frequencies from ω_o/4 to 4 ω_o. Above
//! ω_o the drive saturates and the amplitude it reaches falls off with the open-loop power
//! domain, independent of the controller (eqs. 4.12, 5.18).
//!
//! Two comparisons:
//! - the stack against sea-model's nonlinear prediction (`analysis::predicted_nonlinear`:
//!   the law sead builds from the file on sea-model's nonlinear plant, which sea-sim also
//!   runs), driven by the F_d sead applied and fitted exactly as the measurement is: the
//!   stack must reproduce the saturated loop, harmonics and all.
//! - the thesis's experiment, run on the same model with the clean sine (the client in the
//!   guest can be late with a setpoint, sead then holds the previous one, and a saturated
//!   loop does not let that be divided out), against the thesis's profile: below ω_o the
//!   actuator delivers the commanded maximum; above it the amplitude falls like the
//!   envelope, F_sat/|S² + BS + 1| for the EM prototype (eq. 5.18, back-EMF in B, eq. 5.17)
//!   and P_s A/|s/ω_o + 1| for the hydro-elastic one (eq. 4.12) — times the servo valve's
//!   first-order lag, which the thesis names as the cause of its measured extra roll-off
//!   (fig. 4-14) and which our valve has. The envelope is the amplitude under a sinusoidal
//!   drive at the limit; saturated, the drive is bang-bang and the fundamental of its square
//!   wave is 4/π of that. Checked: the amplitude at 2 ω_o and 4 ω_o against 4/π × the
//!   profile, and the fall from 2 ω_o to 4 ω_o against the profile's (the 4/π cancels in it).

use std::f64::consts::{PI, TAU};

use sea_client::sweep::{Excitation, Sample as SweepSample, Timing};
use sea_hil::analysis::{applied_desired, model_of, nonlinear_samples};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, run_excitations, sweep_samples};
use sea_hil::robot;
use sea_hil::{exclusive_vcan, vcan_classic, vcan_fd};
use sea_model::analysis::{em, hydraulic};
use sea_model::params::Actuator;
use sea_model::tf::FrequencyResponse;
use sea_plot::{FrequencyPlot, Marker, Series};

/// Per actuator: frequencies (ω_o/4 … 4 ω_o, ω_o = 7.5 and 25 Hz, table 5.1 and table 4.1)
/// and the commanded amplitude. EM: F_sat = 1350 N, as the thesis commands (§5.3). Hydro:
/// 2000 N, 75 % of P_s A = 2669 N: the flow law gives P_s A only at zero flow (eq. 4.10), so
/// that maximum is never reached, and table 4.1's force limit is 2500 N.
const EM_FREQS: [f64; 5] = [1.875, 3.75, 7.5, 15.0, 30.0];
const HYDRO_FREQS: [f64; 5] = [6.25, 12.5, 25.0, 50.0, 100.0];
const AMPLITUDE: [f64; 2] = [1350.0, 2000.0];

/// The EM block's limits, raised from the prototype's (force 1350 N, deflection 5 mm) so a
/// loop tracking F_sat with its small overshoot near ω_o does not latch FORCE_LIMIT; the
/// command limit stays F_sat.
const EM_LIMITS: (&str, &str) = (
    "limits = { force = 1350.0, deflection = 0.005, command = 1350.0 }",
    "limits = { force = 1800.0, deflection = 0.0065, command = 1350.0 }",
);

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s2_large_force_amplitude_breaks_at_omega_o() {
    let _vcan = exclusive_vcan();
    let text = robot::em_and_hydro("hil-s2", &vcan_classic(), &vcan_fd());
    assert!(text.contains(EM_LIMITS.0), "robot::em's limits changed");
    let text = text.replacen(EM_LIMITS.0, EM_LIMITS.1, 1);
    let sims = robot::EM_AND_HYDRO_BUSES.map(SimSpec::plain);
    let rig = Rig::start("s2_large_force", &text, &sims);
    let period = rig.config().rt().period_s;
    // 0.4 s for each saturated transient to die out before a window (the slowest is the
    // EM loop at ω_c = 30 Hz, ζ_c = 1), then 3 periods or 0.3 s.
    let timing = Timing {
        settle_s: 0.4,
        measure_periods: 3,
        measure_min_s: 0.3,
    };
    let ex = [
        Excitation::stepped(&EM_FREQS, AMPLITUDE[0], 0.0, period, &timing),
        Excitation::stepped(&HYDRO_FREQS, AMPLITUDE[1], 0.0, period, &timing),
    ]
    .map(|e| e.expect("excitation"));
    let (samples, config) = run_excitations(rig, &[&ex[0], &ex[1]]);
    let c0 = samples[0].cycle;

    let mut results = Results::new("s2_large_force");
    let mut csv = Vec::new();
    let names = [("EM PD", "fig. 5-16"), ("hydro PI", "fig. 4-14")];
    for (i, (name, figure)) in names.iter().enumerate() {
        let freqs: &[f64] = if i == 0 { &EM_FREQS } else { &HYDRO_FREQS };
        let e = &ex[i];
        // The thesis's profile (amplitude, N) and its ω_o.
        let m = model_of(&config, i);
        let (profile, wo): (Box<dyn Fn(f64) -> f64>, f64) = match &m.actuator {
            Actuator::Em(p) => {
                let env = em::envelope(p).expect("eq. 5.18");
                let fsat = p.force_limit;
                (
                    Box::new(move |w| fsat * env.at(w).norm()),
                    em::large_force_bandwidth(p).expect("eq. 5.9"),
                )
            }
            Actuator::Hydraulic(p) => {
                let env = hydraulic::envelope(p).expect("eq. 4.12");
                let (fmax, tau) = (p.supply_pressure * p.piston_area, p.valve_time_constant);
                (
                    Box::new(move |w| fmax * env.at(w).norm() / (1.0 + (w * tau).powi(2)).sqrt()),
                    hydraulic::large_force_bandwidth(p).expect("eq. 4.13"),
                )
            }
            other => panic!("unexpected actuator {other:?}"),
        };
        let ours: Vec<SweepSample> = sweep_samples(&samples, i, c0)
            .into_iter()
            .filter(|s| s.cycle <= e.cycles())
            .collect();
        // The nonlinear model, every cycle, fitted as the measurement is, run twice. Driven by
        // the F_d sead applied, it is what the stack must reproduce: saturated, the loop is
        // not linear, so a setpoint the client published late (sead then holds the previous
        // one; under load up to half of them) cannot be divided out as in the small-force
        // scenarios. Each received frame carries the applied F_d; for a cycle whose frame
        // was missed, the excitation's value. Driven by the clean sine, it is the thesis's
        // experiment, checked against the thesis's profile below.
        let (applied, held) = applied_desired(&ours, e);
        let clean: Vec<f64> = (0..=e.cycles()).map(|k| e.force_at(k)).collect();
        let as_applied = nonlinear_samples(&config, i, &applied);
        let as_commanded = nonlinear_samples(&config, i, &clean);
        eprintln!(
            "s2: {name}: {} of {} frames received, {held} of them with a held setpoint",
            ours.len(),
            applied.len()
        );
        // (Hz, measured, model as applied, model with the clean sine, thesis profile), N.
        let mut amplitudes = Vec::new();
        let fits = e
            .analyse(&ours)
            .into_iter()
            .zip(e.analyse(&as_applied))
            .zip(e.analyse(&as_commanded));
        for (w, ((r, p), q)) in e.windows().iter().zip(fits) {
            let hz = w.freq_hz;
            let r = r.unwrap_or_else(|err| panic!("{name} measured at {hz} Hz: {err}"));
            let p = p.unwrap_or_else(|err| panic!("{name} model at {hz} Hz: {err}"));
            let q = q.unwrap_or_else(|err| panic!("{name} clean model at {hz} Hz: {err}"));
            let (measured, model, ideal) = (
                r.measured.amplitude,
                p.measured.amplitude,
                q.measured.amplitude,
            );
            let sigma = r.relative_std_error;
            let thesis = profile(TAU * w.freq_hz);
            eprintln!(
                "s2: {name} at {} Hz: {measured:.1} N (nonlinear model {model:.1} N; with the \
                 clean sine {ideal:.1} N; thesis profile {thesis:.1} N, ×4/π {:.1} N), \
                 coherence {:.3}",
                w.freq_hz,
                thesis * 4.0 / PI,
                r.coherence
            );
            results.check(
                figure,
                &format!("{name}: force amplitude at {} Hz (N)", w.freq_hz),
                &format!("profile {thesis:.0}"),
                model,
                measured,
                // 3 % of the model: the same plant and law, but the emulator quantises the
                // deflection (0.5 µm) and the saturated loop's harmonics make the fit
                // sensitive to any difference in the switching instants; plus 3 σ.
                0.03 * model + 3.0 * sigma * measured,
                "3 % (same plant and law offline; quantisation, switching) + 3 σ of the fit",
            );
            amplitudes.push((w.freq_hz, measured, model, ideal, thesis));
            csv.push(vec![
                i as f64,
                w.freq_hz,
                measured,
                model,
                ideal,
                thesis,
                r.coherence,
            ]);
        }
        // The thesis's experiment, on the model run with the clean sine (the stack is shown
        // equal to the model above). Below ω_o: the commanded maximum is delivered.
        for &(f, _, _, ideal, _) in amplitudes.iter().filter(|a| TAU * a.0 < 0.6 * wo) {
            results.check(
                figure,
                &format!("{name}: amplitude / commanded at {f} Hz (below ω_o), clean sine"),
                "1: the maximum force below ω_o",
                1.0,
                ideal / AMPLITUDE[i],
                // 5 %: the closed loop's own response at ω_o/2 (EM PD: |F_l/F_d| = 1.02 at
                // 5 Hz, scenario 1) and the back-EMF's toll near the velocity limit.
                0.05,
                "5 % (closed-loop response below ω_c, back-EMF)",
            );
        }
        // Above ω_o: the level and the fall from 2 ω_o to 4 ω_o against the profile's.
        let at = |ratio: f64| {
            amplitudes
                .iter()
                .find(|a| ((TAU * a.0 / wo) / ratio - 1.0).abs() < 0.1)
                .copied()
                .unwrap_or_else(|| panic!("{name}: no window near {ratio} ω_o"))
        };
        let (two, four) = (at(2.0), at(4.0));
        // The level: fully saturated, the fundamental of the bang-bang drive is 4/π of the
        // envelope (a square wave of F_sat through the EM plant; for the valve a square wave
        // of the rated flow, the piston's force a triangle whose fundamental is 8/π² of its
        // peak, (π/2)(ω_o/ω) P_s A).
        for (ratio, (f, _, _, ideal, thesis)) in [(2.0, two), (4.0, four)] {
            results.check(
                figure,
                &format!("{name}: amplitude at {f} Hz = {ratio} ω_o, clean sine (N)"),
                &format!("profile {thesis:.0} × 4/π (saturated drive)"),
                thesis * 4.0 / PI,
                ideal,
                // 10 %: partial saturation (the loop leaves the limit near the zero
                // crossings) and, for the EM motor, eq. 5.15's force-speed line in the
                // quadrant where force opposes speed both lower the fundamental.
                0.1 * thesis * 4.0 / PI,
                "10 % (bang-bang describing function: partial saturation, eq. 5.15)",
            );
        }
        results.check(
            figure,
            &format!(
                "{name}: A({} Hz)/A({} Hz), saturated, clean sine",
                four.0, two.0
            ),
            if i == 0 {
                "second order above ω_o (eq. 5.18)"
            } else {
                "first order above ω_o (eq. 4.12) and the valve"
            },
            four.4 / two.4,
            four.3 / two.3,
            // 15 %: the drive is bang-bang at both points but the describing function of a
            // saturated loop is not exactly the envelope's: for the EM motor eq. 5.15's
            // force-speed line is a damper only while force and speed have the same sign.
            0.15 * four.4 / two.4,
            "15 % (describing function vs the linear envelope)",
        );
        let mut plot = FrequencyPlot {
            title: format!("{name}: large-force amplitude, load fixed ({figure})"),
            y_label: "force amplitude (dB re 1 N)".into(),
            series: vec![
                Series::line(
                    "thesis profile",
                    (0..80)
                        .map(|j| freqs[0] / 2.0 * 64f64.powf(j as f64 / 79.0))
                        .map(|f| (f, 20.0 * profile(TAU * f).log10()))
                        .collect(),
                ),
                Series::dashed(
                    "thesis profile × 4/π (bang-bang drive)",
                    (0..80)
                        .map(|j| freqs[0] / 2.0 * 64f64.powf(j as f64 / 79.0))
                        .map(|f| (f, 20.0 * (4.0 / PI * profile(TAU * f)).log10()))
                        .collect(),
                ),
                Series::markers(
                    "sea-model nonlinear",
                    amplitudes
                        .iter()
                        .map(|a| (a.0, 20.0 * a.2.log10()))
                        .collect(),
                ),
                Series::markers(
                    "measured through sead",
                    amplitudes
                        .iter()
                        .map(|a| (a.0, 20.0 * a.1.log10()))
                        .collect(),
                ),
            ],
            ..FrequencyPlot::default()
        };
        plot.markers.push(Marker::new(wo / TAU, "ω_o"));
        results.frequency_plot(if i == 0 { "em" } else { "hydro" }, &plot);
    }
    results.csv(
        "amplitude",
        &[
            "actuator_0em_1hydro",
            "freq_hz",
            "measured_n",
            "model_as_applied_n",
            "model_clean_sine_n",
            "thesis_profile_n",
            "coherence",
        ],
        csv,
    );
    results.finish();
}
