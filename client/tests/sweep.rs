//! `sea_client::sweep`: the fit on synthetic signals (exact sinusoids, missing samples, held
//! setpoints, the model's own discrete loop driven as a late client would drive it), and
//! end to end against `sead --sim`.

use std::f64::consts::TAU;

use sea_client::sweep::{
    self, Chirp, Excitation, FitError, Sample, Timing, fit_sinusoid, log_frequencies, response_at,
};
use sea_config::RobotConfig;
use sea_config::to_model::ModelActuator;
use sea_model::discrete::DiscreteLoop;
use sea_model::tf::FrequencyResponse;

const SIM_ROBOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sim-robot.toml");

/// xorshift64*: a deterministic pseudo-random sequence (no rand dependency).
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn fit_is_exact_for_a_sinusoid_at_irregular_phases() {
    let mut rng = Rng(7);
    let (amp, ph, off) = (3.5, 0.8, -1.25);
    let samples: Vec<(f64, f64)> = (0..50)
        .map(|_| {
            let phi = rng.next_f64() * 3.0 * TAU;
            (phi, amp * (phi + ph).sin() + off)
        })
        .collect();
    let f = fit_sinusoid(samples.iter().copied()).unwrap();
    // Exact data: only rounding error (1e-12 of the amplitude).
    assert!((f.amplitude - amp).abs() < 1e-12, "{f:?}");
    assert!((f.phase_rad - ph).abs() < 1e-12, "{f:?}");
    assert!((f.offset - off).abs() < 1e-12, "{f:?}");
    assert!(
        f.residual_rms < 1e-12 && (f.r2 - 1.0).abs() < 1e-12,
        "{f:?}"
    );
    assert_eq!(f.samples, 50);
}

#[test]
fn fit_refuses_what_it_cannot_separate() {
    assert_eq!(
        fit_sinusoid([(0.0, 1.0), (1.0, 2.0), (2.0, 0.0)]),
        Err(FitError::TooFewSamples { samples: 3 })
    );
    // Every sample at the same phase: sine, cosine and offset are one column.
    let same: Vec<(f64, f64)> = (0..10).map(|i| (0.3 + TAU * i as f64, 1.0)).collect();
    assert_eq!(fit_sinusoid(same), Err(FitError::Singular));
    assert_eq!(
        fit_sinusoid([(0.0, 1.0), (1.0, f64::NAN), (2.0, 0.0), (3.0, 1.0)]),
        Err(FitError::NotFinite)
    );
    // A desired force that does not oscillate gives no ratio.
    let flat: Vec<Sample> = (0..100)
        .map(|k| Sample {
            cycle: k,
            desired: 5.0,
            measured: (0.1 * k as f64).sin(),
        })
        .collect();
    assert_eq!(
        response_at(&flat, 10.0, 1e-3).map(|p| p.freq_hz),
        Err(FitError::NoExcitation)
    );
}

#[test]
fn excitations_are_continuous_and_validated() {
    let e = Excitation::stepped(
        &log_frequencies(1.0, 40.0, 5),
        20.0,
        5.0,
        1e-3,
        &Timing::default(),
    )
    .unwrap();
    // Whole periods per segment: the force never jumps by more than one cycle's slope at
    // the highest frequency (2π·40 Hz·1 ms·20 N ≈ 5 N), plus rounding to whole cycles.
    let mut prev = e.force_at(0);
    for k in 1..=e.cycles() {
        let f = e.force_at(k);
        assert!((f - prev).abs() < 5.1, "cycle {k}: {prev} → {f}");
        prev = f;
    }
    assert_eq!(e.force_at(e.cycles() + 10), 5.0);
    // Each window: after at least settle_s, at least 2 periods and 0.25 s.
    for w in e.windows() {
        assert!(w.cycles() as f64 * 1e-3 >= 0.25 - 1e-3, "{w:?}");
        assert!(w.cycles() as f64 * 1e-3 * w.freq_hz >= 2.0 - 0.05, "{w:?}");
    }
    assert!(Excitation::stepped(&[600.0], 1.0, 0.0, 1e-3, &Timing::default()).is_err());
    assert!(Excitation::stepped(&[10.0], 0.0, 0.0, 1e-3, &Timing::default()).is_err());
    assert!(Excitation::stepped(&[], 1.0, 0.0, 1e-3, &Timing::default()).is_err());
    let chirp = Chirp {
        from_hz: 40.0,
        to_hz: 1.0,
        duration_s: 5.0,
        settle_s: 0.1,
        points: 5,
        window_periods: 4.0,
    };
    assert!(Excitation::chirp(&chirp, 1.0, 0.0, 1e-3).is_err());
}

/// The em actuator of the sim robot as sea-model's discrete loop.
fn em_loop() -> DiscreteLoop {
    let config = RobotConfig::from_file(SIM_ROBOT).unwrap();
    let (index, _) = config.actuator("em").unwrap();
    let m = ModelActuator::from_config(&config, index).unwrap();
    DiscreteLoop::new(&m.actuator, &m.controller, &m.filters, m.period_s).unwrap()
}

/// Drives the discrete closed loop with the excitation as a client would: `late` is the
/// probability that a cycle's setpoint arrives late (the daemon holds the previous one),
/// `missed` the probability that the client never sees a cycle's telemetry frame. Returns
/// the samples received and how many setpoints were held.
fn drive(
    l: &DiscreteLoop,
    e: &Excitation,
    late: f64,
    missed: f64,
    seed: u64,
) -> (Vec<Sample>, u64) {
    let cl = &l.closed_loop;
    let mut rng = Rng(seed);
    let mut x = cl.b.clone() * 0.0;
    // Start at rest at the offset (steady state of a DC-gain-1 loop is reached in the
    // pre-roll below).
    let mut applied = e.offset_n();
    let mut samples = Vec::new();
    let mut held = 0;
    let preroll = 500u64;
    for k in 0..preroll + e.cycles() {
        let intended = if k < preroll {
            e.offset_n()
        } else {
            e.force_at(k - preroll)
        };
        if rng.next_f64() >= late {
            applied = intended;
        } else if k >= preroll {
            held += 1;
        }
        let y = cl.c.dot(&x) + cl.d * applied;
        x = &cl.a * &x + &cl.b * applied;
        if k >= preroll && rng.next_f64() >= missed {
            samples.push(Sample {
                cycle: k - preroll,
                desired: applied,
                measured: y,
            });
        }
    }
    (samples, held)
}

fn check_against_model(
    l: &DiscreteLoop,
    e: &Excitation,
    samples: &[Sample],
    tol_db: f64,
    tol_deg: f64,
) {
    for (w, p) in e.windows().iter().zip(e.analyse(samples)) {
        let p = p.unwrap();
        let h = l.force_response().at(TAU * w.freq_hz);
        let db = 20.0 * h.norm().log10();
        let deg = h.im.atan2(h.re).to_degrees();
        let dphase = sweep::output::nearest_turn(p.phase_deg, deg) - deg;
        eprintln!(
            "{:7.2} Hz: measured {:8.3} dB {:8.2}° model {:8.3} dB {:8.2}° (coherence {:.4}, n {})",
            w.freq_hz, p.magnitude_db, p.phase_deg, db, deg, p.coherence, p.desired.samples
        );
        assert!(
            (p.magnitude_db - db).abs() < tol_db && dphase.abs() < tol_deg,
            "{} Hz: measured {} dB {}°, model {db} dB {deg}°",
            w.freq_hz,
            p.magnitude_db,
            p.phase_deg
        );
    }
}

#[test]
fn recovers_the_discrete_loop_exactly_from_every_cycle() {
    let l = em_loop();
    let e = Excitation::stepped(
        &log_frequencies(1.0, 200.0, 8),
        50.0,
        100.0,
        1e-3,
        &Timing::default(),
    )
    .unwrap();
    let (samples, held) = drive(&l, &e, 0.0, 0.0, 1);
    assert_eq!(held, 0);
    // Every cycle, no held setpoint: the only error is the transient left after the 0.1 s
    // settle (the slowest closed-loop pole, ~30 Hz critically damped, decays by e^-18 in
    // 0.1 s) and rounding.
    check_against_model(&l, &e, &samples, 1e-4, 1e-3);
}

#[test]
fn recovers_it_with_missed_frames_and_held_setpoints() {
    let l = em_loop();
    let e = Excitation::stepped(
        &log_frequencies(1.0, 100.0, 7),
        50.0,
        0.0,
        1e-3,
        &Timing::default(),
    )
    .unwrap();
    // A badly late client: 10 % of its setpoints arrive a cycle late, 30 % of the frames it
    // never sees.
    let (samples, held) = drive(&l, &e, 0.10, 0.30, 42);
    assert!(
        held > e.cycles() / 20,
        "the scenario holds setpoints ({held})"
    );
    assert!(
        (samples.len() as f64) < 0.75 * e.cycles() as f64,
        "the scenario misses frames"
    );
    // What remains is the response to the random part of the held-setpoint perturbation
    // (zero-mean; its coherent part is in the applied F_d the fit uses): at 100 Hz a held
    // setpoint is off by ~ωT·A/√2 = 0.45·A rms at 10 % of the cycles (0.14·A rms over all),
    // and its projection on the sine over N ≈ 175 received samples is √(2/N)·0.14 ≈ 1.5 %
    // of A: ≈ 0.13 dB and 0.9°. Measured here (seed 42): 0.12 dB, 0.75° at 100 Hz, < 0.01 dB
    // and 0.1° up to 46 Hz. 0.25 dB and 1.5° bound it with a margin of ~2.
    check_against_model(&l, &e, &samples, 0.25, 1.5);
    // The naive estimate — what the client meant to send as F_d — is visibly wrong at the
    // top: the fit must use the applied force.
    let naive: Vec<Sample> = samples
        .iter()
        .map(|s| Sample {
            desired: e.force_at(s.cycle),
            ..*s
        })
        .collect();
    let w = e.windows().last().unwrap();
    let p = e.analyse(&naive).pop().unwrap().unwrap();
    let h = l.force_response().at(TAU * w.freq_hz);
    let err_db = (p.magnitude_db - 20.0 * h.norm().log10()).abs();
    let err_deg = (sweep::output::nearest_turn(p.phase_deg, h.im.atan2(h.re).to_degrees())
        - h.im.atan2(h.re).to_degrees())
    .abs();
    eprintln!(
        "naive estimate at {} Hz: {err_db} dB, {err_deg}° off",
        w.freq_hz
    );
    // The intended sine leads the applied one by the held cycles: ~10 % of a cycle's phase
    // (0.1·36° = 3.6° at 100 Hz) and the matching magnitude loss.
    assert!(
        err_db > 0.3 || err_deg > 2.0,
        "the intended F_d should bias the estimate: {err_db} dB, {err_deg}°"
    );
}

#[test]
fn a_slow_chirp_recovers_the_loop_too() {
    let l = em_loop();
    let chirp = Chirp {
        from_hz: 1.0,
        to_hz: 40.0,
        duration_s: 20.0,
        settle_s: 0.2,
        points: 6,
        window_periods: 4.0,
    };
    let e = Excitation::chirp(&chirp, 50.0, 0.0, 1e-3).unwrap();
    let (samples, _) = drive(&l, &e, 0.0, 0.2, 3);
    // Quasi-stationary error: the log chirp's frequency grows by the factor e^{Δt/L}
    // (L = 20 s / ln 40 ≈ 5.4 s) over a window of 4 periods, Δt = 4/f: 2 % of f across the
    // 1 Hz window, 0.05 % at 40 Hz, and the loop's group delay (~5 ms) lags the sweep by less.
    // Measured: ≤ 0.03 dB and 0.3° at every point. 0.3 dB and 3° bound a response that
    // changes by ≤ 2 % across a window with a margin of ~10.
    check_against_model(&l, &e, &samples, 0.3, 3.0);
}

mod common;

/// `sea sweep em` on the emulated EM actuator of `sead --sim` (load fixed, PD at 1 kHz): the
/// measured points lie on sea-model's discrete prediction, and the CSV and plots are written.
#[test]
fn sea_sweep_on_the_emulated_em_actuator_matches_the_discrete_model() {
    let sim = common::SimDaemon::start();
    let out_dir = sim.env().root.join("sweep-out");
    let out_dir_s = out_dir.display().to_string();
    // 5 frequencies 1–40 Hz, ≥ 2 periods and ≥ 0.1 s each after 0.1 s settling: ~3.6 s.
    // 25 N keeps the loop linear: below the large-force envelope F_max·(ω_o/ω)² (fig. 5-16:
    // 300 N at 16 Hz, 47 N at 40 Hz, where 50 N visibly saturates the motor), 0.1 mm of
    // the 5 mm deflection limit. 40 Hz sits near the loop's resonance (~46 Hz), where a
    // cycle's delay shows most; since `sead --sim` steps its emulated drives one period per
    // cycle on the RT thread, wake-up jitter no longer enters the loop (with the drives on
    // their own threads this point read 5–7 dB against the model's 3.6 dB).
    let out = sim.sea(&[
        "sweep",
        "em",
        "--amplitude",
        "25",
        "--from",
        "1",
        "--to",
        "40",
        "--points",
        "5",
        "--periods",
        "2",
        "--min-time",
        "0.1",
        "--out",
        &out_dir_s,
        "--json",
    ]);
    let doc = common::json(&out);
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    // The robot file came from the daemon's command line (sead --sim → sim-robot.toml).
    assert!(
        doc["config"]
            .as_str()
            .is_some_and(|c| c.ends_with("sim-robot.toml")),
        "{doc:#}"
    );
    let stats = &doc["stats"];
    eprintln!("stats: {stats}");
    let points = doc["points"].as_array().expect("points");
    assert_eq!(points.len(), 5);
    for p in points {
        let f = p["freq_hz"].as_f64().unwrap();
        let m = &p["measured"];
        let q = &p["predicted"];
        assert!(m.is_object(), "{f} Hz: no estimate: {}", p["error"]);
        let (mdb, mdeg) = (
            m["magnitude_db"].as_f64().unwrap(),
            m["phase_deg"].as_f64().unwrap(),
        );
        let (pdb, pdeg) = (
            q["magnitude_db"].as_f64().unwrap(),
            q["phase_deg"].as_f64().unwrap(),
        );
        eprintln!(
            "{f:6.2} Hz: measured {mdb:7.3} dB {mdeg:7.2}°, model {pdb:7.3} dB {pdeg:7.2}°, coherence {}",
            m["coherence"]
        );
        // The emulator is the nonlinear plant (far from saturation here) integrated in its
        // own steps and read through 1-count PDO quantisation; the model is its exact linear
        // discretisation (they agree to half a PDO count in the lockstep tests). In real time
        // on a loaded machine, 3–6 % of the setpoints were held and as many frames missed
        // (the fit tolerates both: tests above). Measured deviations (3 runs): ≤ 0.01 dB and
        // 0.2° at every point, 40 Hz included (3.63 dB, −36.6° against 3.627 dB, −36.63°).
        // 0.5 dB and 3° (6 %, 0.05 rad) is "on the prediction" for a Bode plot and still
        // fails for a wrong loop: a missing derivative filter or a cycle more delay moves the
        // 16 Hz point by > 3°; a wrong K_p by ≥ 1 dB there.
        assert!(
            (mdb - pdb).abs() < 0.5 && (mdeg - pdeg).abs() < 3.0,
            "{f} Hz: measured {mdb} dB {mdeg}°, model {pdb} dB {pdeg}°"
        );
    }
    for file in ["response.csv", "samples.csv", "bode.svg", "bode.png"] {
        let path = out_dir.join("em").join(file);
        let len = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{} is missing or empty", path.display());
    }
}
