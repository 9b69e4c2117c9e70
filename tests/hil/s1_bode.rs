//! Scenario 1: the small-force closed-loop frequency response with the load end fixed
//! (thesis case 1), the EM prototype under PD (fig. 5-17) and the hydro-elastic prototype
//! under PI (fig. 4-12), both in one run (classic and CAN FD bus, a `sea-sim` each). Stepped
//! sines of desired force, small enough that nothing saturates; F_l/F_d from the frames the
//! client received (`sea_client::sweep`'s offline fits) against sea-model's discrete
//! prediction of the loop sead runs (`DiscreteLoop::force_response`: ZOH plant, one period
//! of command delay, the laws' difference equations), and at the lowest frequency against
//! the thesis's continuous model (`ContinuousLoop::force_response`).

use std::f64::consts::TAU;

use sea_client::sweep::{Excitation, Timing};
use sea_hil::analysis::{discrete_loop, model_of};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, run_excitations, sweep_samples};
use sea_hil::robot;
use sea_hil::{exclusive_vcan, vcan_classic, vcan_fd};
use sea_model::analysis::ContinuousLoop;
use sea_model::tf::FrequencyResponse;
use sea_plot::{BodePlot, BodePoint, BodeSeries};

/// Swept frequencies, Hz (EM ω_c = 30 Hz, hydro ≈ 35–40 Hz; Nyquist 500 Hz).
const FREQS: [f64; 8] = [2.0, 5.0, 10.0, 20.0, 30.0, 50.0, 80.0, 120.0];
/// Amplitudes, N: EM 5 N (the filtered derivative's kick K_d·ω·A stays below the 1350 N
/// command limit up to 120 Hz: 0.16·754·5 = 600 N); hydro 20 N (0.16 MPa across the
/// piston, under 1 % of P_s: the flow law is linear to 0.4 %).
const AMPLITUDE: [f64; 2] = [5.0, 20.0];

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s1_small_force_bode_matches_the_discrete_prediction() {
    let _vcan = exclusive_vcan();
    let text = robot::em_and_hydro("hil-s1", &vcan_classic(), &vcan_fd());
    let sims = robot::EM_AND_HYDRO_BUSES.map(SimSpec::plain);
    let rig = Rig::start("s1_bode", &text, &sims);
    let period = rig.config().rt().period_s;
    let timing = Timing {
        settle_s: 0.15,
        measure_periods: 3,
        measure_min_s: 0.3,
    };
    let ex: Vec<Excitation> = AMPLITUDE
        .iter()
        .map(|a| Excitation::stepped(&FREQS, *a, 0.0, period, &timing).expect("excitation"))
        .collect();
    let (samples, config) = run_excitations(rig, &[&ex[0], &ex[1]]);
    let c0 = samples[0].cycle;

    let mut results = Results::new("s1_bode");
    let mut csv = Vec::new();
    for (i, (name, figure)) in [("EM PD", "fig. 5-17"), ("hydro PI", "fig. 4-12")]
        .iter()
        .enumerate()
    {
        let dl = discrete_loop(&config, i);
        let m = model_of(&config, i);
        let cont = ContinuousLoop::new(&m.actuator, &m.controller, &m.filters)
            .and_then(|c| c.force_response())
            .expect("continuous loop");
        let ours = sweep_samples(&samples, i, c0);
        let mut measured_pts = Vec::new();
        for (j, (w, r)) in ex[i].windows().iter().zip(ex[i].analyse(&ours)).enumerate() {
            let r = r.unwrap_or_else(|e| panic!("{name} at {} Hz: {e}", w.freq_hz));
            let p = dl.force_response().at(TAU * w.freq_hz);
            let sigma = r.relative_std_error;
            measured_pts.push(BodePoint::from_complex(w.freq_hz, r.re, r.im));
            csv.push(vec![
                i as f64,
                w.freq_hz,
                r.magnitude(),
                r.phase_deg,
                p.norm(),
                p.arg().to_degrees(),
                r.coherence,
                r.desired.samples as f64,
            ]);
            // 3 % of the model: the emulator integrates its plant in 50 µs RK4 steps where
            // the model is the exact ZOH (sead's in-process step tests: ≤ 3 %), and quantises
            // the deflection (0.5 µm).
            results.check_response(
                figure,
                name,
                "—",
                p,
                &r,
                "emulator integration vs exact ZOH",
            );
            if j == 0 {
                let c = cont.at(TAU * w.freq_hz);
                results.check(
                    figure,
                    &format!("{name}: |F_l/F_d| at {} Hz vs continuous model", w.freq_hz),
                    "≈ 1 (0 dB) at low frequency",
                    c.norm(),
                    r.magnitude(),
                    0.03 * c.norm() + 3.0 * sigma * r.magnitude(),
                    "3 % (sampling is negligible at 2 Hz) + 3 σ of the fit",
                );
            }
        }
        let grid: Vec<f64> = (0..120)
            .map(|j| 1.0 * 400f64.powf(j as f64 / 119.0))
            .collect();
        let mut model = Vec::new();
        model.push(BodeSeries::line(
            format!("{name}: sea-model discrete"),
            grid.iter()
                .map(|&f| {
                    let v = dl.force_response().at(TAU * f);
                    BodePoint::from_complex(f, v.re, v.im)
                })
                .collect(),
        ));
        model.push(BodeSeries::dashed(
            format!("{name}: continuous"),
            grid.iter()
                .map(|&f| {
                    let v = cont.at(TAU * f);
                    BodePoint::from_complex(f, v.re, v.im)
                })
                .collect(),
        ));
        model.push(BodeSeries::markers(
            format!("{name}: measured"),
            measured_pts,
        ));
        let plot = BodePlot {
            title: format!("{name}: closed-loop F_l/F_d, load fixed ({figure})"),
            series: model,
            ..BodePlot::default()
        };
        results.bode_plot(
            &format!("bode_{}", if i == 0 { "em" } else { "hydro" }),
            &plot,
        );
    }
    results.csv(
        "response",
        &[
            "actuator_0em_1hydro",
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
    results.finish();
}
