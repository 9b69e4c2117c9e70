//! Scenario 5: internal force-error rejection (fig. 5-10, eq. 5.28). The EM prototype with
//! static friction F_s on the motor, load fixed, under PD with feedforward at five gains K_p
//! (five actuators on two classic buses, each bus a `sea-sim` process): after a
//! step of desired force the motor stops where the friction holds it, and the steady-state
//! force error is F_e ≈ F_s/(K_p + 1) (eq. 5.28; F_m ≈ K_p F_e + F_d, eq. 5.27, is the PD with
//! feedforward at rest). K_d per gain from eq. 5.23 with ζ_c = 1.
//!
//! The emulator's friction (sea-model `plant`): Coulomb F_c while sliding, stuck while
//! |F_m − F_l| ≤ max(F_s, F_c). Eq. 5.28 is the edge of the band the motor can stick in:
//! with the PD at rest, |F_e| ≤ F_s/(K_p + 1). A well-damped loop slides towards its rest
//! with the friction opposing and sticks at the band's edge: the error equals F_s/(K_p + 1).
//! A loop near the edge of stability oscillates until the friction stops it, anywhere inside
//! the band, so there only the bound is asserted. Which is which comes from sea-model: the
//! least-damped pole of the sampled loop without friction (`DiscreteLoop::poles`), ζ ≥ 0.1
//! for the edge. At 1 kHz with the 200 Hz derivative filter the ζ_c = 1 designs keep
//! ζ = 0.89, 0.49, 0.27, 0.13 at K_p = 4, 9, 16, 25, but only 0.019 at K_p = 36 (a guest run:
//! 0.42 N of error against the edge's 2.70 N), and K_p = 49 (κ = 7) is unstable when sampled:
//! sead refuses it (daemon/BAD_CONFIGS.md), so the thesis's fig. 5-10 range stops at κ = 6.
//! The 0.1 threshold lies between the gains whose guest runs reached the edge (ζ ≥ 0.125) and
//! the one that did not (0.019); the classification is the model's, made before the run.
//!
//! The hydraulic half (PI hunting under piston stiction, removed by dither, fig. 4-13) is
//! `s5_hunting`.

use sea_hil::analysis::{discrete_loop, model_of};
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, all, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{exclusive_vcan, vcan_classic};
use sea_model::analysis::em::stiction_residual;
use sea_model::params::{Actuator, Controller};
use sea_plot::{Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

/// F_s = F_c, N.
const FRICTION: f64 = 100.0;
/// The gains K_p (κ² with κ = 2…6).
const KP: [f64; 5] = [4.0, 9.0, 16.0, 25.0, 36.0];
/// The least pole damping ratio of the sampled loop for which the error is asserted at the
/// band's edge (see the module docs).
const WELL_DAMPED: f64 = 0.1;
/// The step of desired force, N.
const STEP: f64 = 300.0;
/// Cycles after the step before the error is read, and the cycles averaged.
const SETTLE: u64 = 800;
const AVERAGE: u64 = 200;

/// K_d = (2 ζ_c ω_c m_m − b_m)/k_s with ω_c = √K_p ω_o, ζ_c = 1 (eq. 5.23).
fn kd(kp: f64) -> f64 {
    let (ks, mm, bm): (f64, f64, f64) = (286000.0, 128.0, 2500.0);
    let wc = kp.sqrt() * (ks / mm).sqrt();
    (2.0 * wc * mm - bm) / ks
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s5_stiction_error_is_fs_over_kp_plus_1() {
    let _vcan = exclusive_vcan();
    let second = std::env::var("SEA_VCAN_CLASSIC2").unwrap_or_else(|_| "vcan1".into());
    let mut text = robot::header(
        "hil-s5",
        1000.0,
        &[
            BusDef::new("b0", &vcan_classic(), false),
            BusDef::new("b1", &second, false),
        ],
    );
    for (i, kp) in KP.iter().enumerate() {
        let control = format!(
            "law = \"pd\", kp = {kp:?}, kd = {:.5}, feedforward = true, derivative_filter_hz = 200.0",
            kd(*kp)
        );
        text += &robot::em(
            &format!("em{i}"),
            if i < 3 { "b0" } else { "b1" },
            (i % 3 + 1) as u8,
            &control,
            "kind = \"fixed\"",
            &format!("static_friction = {FRICTION:?}, coulomb_friction = {FRICTION:?}"),
        );
    }
    let sims = ["b0", "b1"].map(|b| SimSpec {
        bus: b.into(),
        faults: vec![],
    });
    let mut rig = Rig::start("s5_stiction", &text, &sims);
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(KP.len());
    claim_and_enable(&mut client, mask);
    drive(&mut client, 200, |_, _| {
        all(mask, ActuatorSetpoint::force(0.0))
    });
    let samples = drive(&mut client, SETTLE + AVERAGE, |_, _| {
        all(mask, ActuatorSetpoint::force(STEP))
    });
    let config = rig.config().clone();
    drop(client);
    rig.stop();

    let mut results = Results::new("s5_stiction");
    let start = samples[0].cycle;
    let mut model_pts = Vec::new();
    let mut csv = Vec::new();
    for (i, _) in KP.iter().enumerate() {
        // The model's parameters and gains of this actuator, through to_model.
        let m = model_of(&config, i);
        let (Actuator::Em(p), Controller::PD { kp, .. }) = (&m.actuator, &m.controller) else {
            panic!("EM with PD expected");
        };
        // sea-model's eq. 5.28 with the friction that holds the motor, max(F_s, F_c).
        let predicted =
            stiction_residual(p.static_friction.max(p.coulomb_friction), *kp).expect("eq. 5.28");
        let window: Vec<f64> = samples
            .iter()
            .filter(|s| s.cycle >= start + SETTLE)
            .map(|s| s.actuators[i].desired_force - s.actuators[i].measured_force)
            .collect();
        assert!(window.len() >= 10, "received {} frames", window.len());
        let measured = window.iter().sum::<f64>() / window.len() as f64;
        // The regime, from the friction-free sampled loop's least-damped pole (z = e^{sT}).
        let zeta = discrete_loop(&config, i)
            .poles()
            .expect("poles")
            .iter()
            .filter(|z| z.im.abs() > 1e-9)
            .map(|z| {
                let s = z.ln();
                -s.re / s.norm()
            })
            .fold(1.0, f64::min);
        let at_edge = zeta >= WELL_DAMPED;
        eprintln!(
            "s5: K_p {kp}: error {measured:.3} N, edge {predicted:.3} N, sampled loop ζ {zeta:.3} ({})",
            if at_edge {
                "well damped: at the edge"
            } else {
                "barely damped: inside the band"
            }
        );
        // 5 % of the prediction for the approach not being quite over after 0.8 s (the
        // slowest loop, K_p = 4, has ω_c = 95 rad/s) and the emulator's stick detection,
        // plus 2 sensor quanta (0.5 µm · 286 kN/m = 0.143 N each).
        let tolerance = 0.05 * predicted + 2.0 * 0.143;
        if at_edge {
            results.check(
                "fig. 5-10, eq. 5.28",
                &format!("steady-state force error at K_p = {kp} (N)"),
                &format!("F_s/(K_p+1) = {:.2}", FRICTION / (kp + 1.0)),
                predicted,
                measured,
                tolerance,
                "5 % (approach, stick detection) + 2 sensor quanta",
            );
        } else {
            // Inside the band: |F_e| ≤ edge, checked as the distance from the band's middle
            // (0) against its half-width.
            results.check(
                "fig. 5-10, eq. 5.28",
                &format!("|steady-state force error| at K_p = {kp}, ζ = {zeta:.3} (N)"),
                &format!("≤ F_s/(K_p+1) = {:.2}", FRICTION / (kp + 1.0)),
                0.0,
                measured,
                predicted + tolerance,
                "inside the stick band (barely damped loop: eq. 5.28 bounds) + the tolerance above",
            );
        }
        model_pts.push((*kp, predicted));
        for s in &samples {
            csv.push(vec![
                *kp,
                (s.cycle - start) as f64,
                s.actuators[i].desired_force,
                s.actuators[i].measured_force,
            ]);
        }
    }
    results.csv("trace", &["kp", "k", "desired_n", "measured_n"], csv);
    // F_d − F_l against time per gain, with each prediction as a dashed level.
    let period = config.rt().period_s;
    let mut series = Vec::new();
    for (i, kp) in KP.iter().enumerate() {
        series.push(Series::markers(
            format!("K_p = {kp}: measured"),
            samples
                .iter()
                .map(|s| {
                    let a = &s.actuators[i];
                    (
                        (s.cycle - start) as f64 * period,
                        a.desired_force - a.measured_force,
                    )
                })
                .collect(),
        ));
        let t_end = (SETTLE + AVERAGE) as f64 * period;
        series.push(Series::dashed(
            format!("K_p = {kp}: F_s/(K_p+1)"),
            vec![(0.0, model_pts[i].1), (t_end, model_pts[i].1)],
        ));
    }
    let plot = TimePlot {
        title: format!(
            "Force error with stiction F_s = {FRICTION} N after a {STEP} N step (fig. 5-10)"
        ),
        y_label: "F_d − F_l (N)".into(),
        series,
        ..TimePlot::default()
    };
    results.time_plot("error", &plot);
    results.finish();
}
