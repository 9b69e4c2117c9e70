//! Control laws: step responses against closed forms, limits, anti-windup, dither, gain
//! changes, gain scheduling, impedance setpoints.
//!
//! The plants below are the thesis's linear models, written here in a few lines each; they
//! are test fixtures, not `sea-model` (which `sea-control` never depends on).

use sea_control::*;

fn iv(min: f64, max: f64) -> Interval {
    Interval::new("test", min, max).unwrap()
}

fn p_law(k: f64, limit: f64) -> PLaw {
    PLaw::new(PConfig {
        gains: PGains { k },
        k_bounds: iv(0.0, 1.0),
        command_limits: Interval::symmetric("v", limit).unwrap(),
    })
    .unwrap()
}

fn pi_law(k: f64, ki: f64, limit: f64, anti_windup: AntiWindup, dither: Option<Dither>) -> PiLaw {
    PiLaw::new(PiConfig {
        gains: PiGains { k, ki },
        k_bounds: iv(0.0, 1.0),
        ki_bounds: iv(0.0, 200.0),
        command_limits: Interval::symmetric("i", limit).unwrap(),
        anti_windup,
        dither,
    })
    .unwrap()
}

fn pd_law(kp: f64, kd: f64, tau: f64, source: DerivativeSource, ff: bool, limit: f64) -> PdLaw {
    PdLaw::new(PdConfig {
        gains: PdGains { kp, kd },
        kp_bounds: iv(0.0, 100.0),
        kd_bounds: iv(0.0, 1.0),
        derivative_time_constant: tau,
        derivative_source: source,
        feedforward: ff,
        command_limits: Interval::symmetric("f", limit).unwrap(),
    })
    .unwrap()
}

// Thesis table 5.1 (EM prototype), already SI in the thesis.
const M_M: f64 = 128.0; // kg, dynamic motor mass
const B_M: f64 = 2500.0; // N·s/m
const K_S: f64 = 286_000.0; // N/m
const KP: f64 = 16.0; // κ = 4 → K_p = κ² (eq. 5.22)

/// K_d from eq. 5.23 with ζ_c = 0.2, ω_c = 30 Hz (table 5.1).
fn kd_table_5_1() -> f64 {
    let wc = 2.0 * std::f64::consts::PI * 30.0;
    (2.0 * 0.2 * wc * M_M - B_M) / K_S
}

/// The EM plant of eq. 5.2 with a fixed load (x_l = 0): state (x_m, v_m), input F_m held
/// over `period`, integrated with RK4 in 20 substeps (error ≪ 1e-9 N at these rates).
fn em_plant_step(x: &mut f64, v: &mut f64, f_m: f64, period: f64) {
    let h = period / 20.0;
    let acc = |x: f64, v: f64| (f_m - K_S * x - B_M * v) / M_M;
    for _ in 0..20 {
        let (k1x, k1v) = (*v, acc(*x, *v));
        let (k2x, k2v) = (
            *v + 0.5 * h * k1v,
            acc(*x + 0.5 * h * k1x, *v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            *v + 0.5 * h * k2v,
            acc(*x + 0.5 * h * k2x, *v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (*v + h * k3v, acc(*x + h * k3x, *v + h * k3v));
        *x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        *v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
}

/// Runs a PD law on the EM plant for `n` cycles from rest with a constant F_d; returns the
/// measured force before each cycle.
fn run_pd_on_em(law: &mut PdLaw, f_d: f64, period: f64, n: usize) -> Vec<f64> {
    let (mut x, mut v) = (0.0, 0.0);
    // At rest with F_d = 0 before t = 0, so the derivative sees the step (the first sample
    // after construction only initialises the filter).
    law.step(&LawInput::new(0.0, 0.0, period));
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let f_l = K_S * x;
        out.push(f_l);
        let cmd = law.step(&LawInput::new(f_d, f_l, period));
        assert!(!cmd.invalid_input);
        em_plant_step(&mut x, &mut v, cmd.command, period);
    }
    out
}

#[test]
fn p_law_on_the_velocity_source_matches_the_discrete_closed_form_of_eq_3_12() {
    // Minimal model (ch. 3): Ẋ_m = K_m·v_c, F_l = k_s·X_m, load fixed. With the command held
    // over T the force is F_(k+1) = F_k + k_s K_m T v_k exactly, so the error decays as
    // (1 − k_s K K_m T)^k.
    let (k_s, k_m, k, period, f_d) = (286_000.0, 1.0, 2.0e-4, 1e-3, 250.0);
    let mut law = p_law(k, 10.0);
    let mut f_l = 0.0;
    for step in 0..100 {
        let exact = f_d * (1.0 - (1.0 - k_s * k * k_m * period).powi(step));
        assert!((f_l - exact).abs() < 1e-9, "step {step}: {f_l} vs {exact}");
        let out = law.step(&LawInput::new(f_d, f_l, period));
        assert!(!out.saturated);
        assert_eq!(out.error, f_d - f_l);
        f_l += k_s * k_m * period * out.command;
    }
    // ω_c = k_s K K_m (eq. 3.13) = 57.2 rad/s: after 100 ms it has settled to e^(−5.7).
    assert!((f_l - f_d).abs() < 1e-2 * f_d);
}

#[test]
fn p_law_limits_the_velocity_and_flags_it() {
    let mut law = p_law(1e-3, 0.25);
    let out = law.step(&LawInput::new(1000.0, 0.0, 1e-3));
    assert_eq!(out.command, 0.25);
    assert!(out.saturated);
    let out = law.step(&LawInput::new(-1000.0, 0.0, 1e-3));
    assert_eq!(out.command, -0.25);
    let out = law.step(&LawInput::new(100.0, 0.0, 1e-3));
    assert!((out.command - 0.1).abs() < 1e-15);
    assert!(!out.saturated);
    // Gain scheduling multiplies the gain.
    let out = law.step(&LawInput::new(100.0, 0.0, 1e-3).with_gain_scale(0.5));
    assert!((out.command - 0.05).abs() < 1e-15);
}

/// First-order lag plant y' = (g·u − y)/τ_p (e.g. a valve-driven actuator against a
/// compliant environment), exact ZOH discretisation.
struct LagPlant {
    y: f64,
    a: f64,
    g: f64,
}

impl LagPlant {
    fn new(g: f64, tau: f64, period: f64) -> Self {
        Self {
            y: 0.0,
            a: (-period / tau).exp(),
            g,
        }
    }
    fn step(&mut self, u: f64) {
        self.y = self.a * self.y + (1.0 - self.a) * self.g * u;
    }
}

#[test]
fn p_only_on_a_first_order_plant_leaves_the_k_over_k_plus_one_error() {
    // DC loop gain gK = 3 (the thesis's fig. 4-5 K = 3 read as a loop gain): the steady
    // state is gK/(gK + 1) = 3/4 of F_d, exactly (the ZOH discretisation keeps DC gain).
    let (g, k, period) = (100.0, 0.03, 1e-3);
    let mut law = pi_law(k, 0.0, 100.0, AntiWindup::Clamp, None);
    let mut plant = LagPlant::new(g, 0.05, period);
    for _ in 0..5000 {
        let out = law.step(&LawInput::new(200.0, plant.y, period));
        plant.step(out.command);
    }
    let expected = g * k / (g * k + 1.0) * 200.0;
    assert!(
        (plant.y - expected).abs() < 1e-9,
        "{} vs {expected}",
        plant.y
    );
}

#[test]
fn pi_on_a_first_order_plant_reaches_the_set_force_with_zero_steady_state_error() {
    let (g, k, ki, period) = (100.0, 0.03, 50.0, 1e-3); // K_i = 50 as in fig. 4-5
    let mut law = pi_law(k, ki, 100.0, AntiWindup::Clamp, None);
    let mut plant = LagPlant::new(g, 0.05, period);
    for _ in 0..5000 {
        let out = law.step(&LawInput::new(200.0, plant.y, period));
        plant.step(out.command);
    }
    assert!((plant.y - 200.0).abs() < 1e-9, "{}", plant.y);
    // At steady state the integrator alone holds the command: F_d/g.
    assert!((law.integrator() - 2.0).abs() < 1e-9);
}

#[test]
fn pi_removes_a_valve_null_offset_on_the_integrating_plant() {
    // Ch. 4 with τ_v → 0: Ḟ_l = (k_s K_v/A)·(i + i_0); i_0 is the valve's wandering null.
    let (gain, null, period) = (286_000.0 * 1e-5 / 1.29e-4, 0.002, 1e-3);
    let mut p_only = pi_law(0.01, 0.0, 1.0, AntiWindup::Clamp, None);
    let mut pi = pi_law(0.01, 20.0, 1.0, AntiWindup::Clamp, None);
    let (mut f_p, mut f_pi) = (0.0, 0.0);
    for _ in 0..20_000 {
        let u = p_only.step(&LawInput::new(100.0, f_p, period)).command;
        f_p += gain * period * (u + null);
        let u = pi.step(&LawInput::new(100.0, f_pi, period)).command;
        f_pi += gain * period * (u + null);
    }
    // P alone: the error settles where K·e cancels the offset, e = −i_0/K.
    assert!(((100.0 - f_p) - (-null / 0.01)).abs() < 1e-6, "{f_p}");
    assert!((f_pi - 100.0).abs() < 1e-6, "{f_pi}");
}

#[test]
fn anti_windup_bounds_the_integrator_and_recovers_at_once() {
    for aw in [
        AntiWindup::Clamp,
        AntiWindup::BackCalculation {
            tracking_time: 0.01,
        },
    ] {
        let mut law = pi_law(0.03, 50.0, 1.0, aw, None);
        // Blocked actuator: the force never comes, the command sits at the limit for 10 s.
        for _ in 0..10_000 {
            let out = law.step(&LawInput::new(100.0, 0.0, 1e-3));
            assert_eq!(out.command, 1.0);
            assert!(out.saturated);
            assert!(
                law.integrator().abs() <= 1.0,
                "{aw:?}: {}",
                law.integrator()
            );
        }
        // The force arrives (small overshoot): the command leaves the limit on the first
        // cycle, where a wound-up integrator (50·0.03·100·10 = 1500 A) would hold it for
        // many seconds.
        let out = law.step(&LawInput::new(100.0, 101.0, 1e-3));
        assert!(!out.saturated, "{aw:?}");
        assert!(out.command < 1.0, "{aw:?}: {}", out.command);
    }
}

#[test]
fn dither_has_the_configured_amplitude_frequency_and_deterministic_phase() {
    // K = K_i = 0 isolates the dither: i_k = A·sin(2π f k T).
    let dither = Dither::thesis(0.015); // 1 % of a 15 mA valve: 150 µA at 100 Hz
    assert_eq!(
        dither,
        Dither {
            amplitude: 0.015 * 0.01,
            frequency: 100.0
        }
    );
    let period = 1.0 / 8000.0;
    let mut law = pi_law(0.0, 0.0, 1.0, AntiWindup::Clamp, Some(dither));
    let mut max: f64 = 0.0;
    let mut crossings = 0;
    let mut prev = 0.0;
    for k in 0..8000u32 {
        let out = law.step(&LawInput::new(10.0, 0.0, period));
        let exact =
            dither.amplitude * (2.0 * std::f64::consts::PI * 100.0 * f64::from(k) * period).sin();
        assert!((out.command - exact).abs() < 1e-15, "k={k}");
        max = max.max(out.command.abs());
        if prev < 0.0 && out.command >= 0.0 {
            crossings += 1;
        }
        prev = out.command;
    }
    assert!((max - dither.amplitude).abs() < 1e-12 * dither.amplitude);
    // One second at 100 Hz: 100 upward zero crossings (the first period starts at 0).
    assert_eq!(crossings, 99);
    law.reset();
    assert_eq!(law.step(&LawInput::new(10.0, 0.0, period)).command, 0.0);
    // The dither frequency must stay below Nyquist.
    let law = ForceLaw::Pi(law);
    assert!(law.check_period(1.0 / 8000.0).is_ok());
    assert_eq!(
        law.check_period(1.0 / 200.0),
        Err(ConfigError::AboveNyquist {
            field: "dither.frequency",
            frequency: 100.0,
            nyquist: 100.0
        })
    );
}

#[test]
fn pi_gain_change_is_bumpless_and_validated() {
    let mut law = pi_law(0.03, 50.0, 10.0, AntiWindup::Clamp, None);
    for _ in 0..100 {
        law.step(&LawInput::new(100.0, 90.0, 1e-3));
    }
    let before = law.integrator();
    law.set_gains(PiGains { k: 0.06, ki: 25.0 }).unwrap();
    assert_eq!(law.integrator(), before);
    // At zero error the command is the integrator alone, unchanged by the gain change.
    let out = law.step(&LawInput::new(100.0, 100.0, 1e-3));
    assert_eq!(out.command, before);
    assert_eq!(
        law.set_gains(PiGains { k: 2.0, ki: 25.0 }),
        Err(GainError::Invalid(ConfigError::OutOfRange {
            field: "k",
            value: 2.0,
            min: 0.0,
            max: 1.0
        }))
    );
    assert!(
        law.set_gains(PiGains {
            k: 0.01,
            ki: f64::NAN
        })
        .is_err()
    );
    assert_eq!(law.gains(), PiGains { k: 0.06, ki: 25.0 });
}

#[test]
fn pd_closed_loop_step_matches_eq_5_7() {
    // Continuous closed form of eq. 5.7 (fixed load): F_l/F_d = (K_d s + K_p)/D(s),
    // D(s) = (m/k)s² + ((b + kK_d)/k)s + K_p + 1, underdamped with table 5.1.
    let kd = kd_table_5_1();
    let (period, f_d) = (1e-4, 100.0);
    let mut law = pd_law(KP, kd, 0.0, DerivativeSource::Error, false, 1e9);
    let measured = run_pd_on_em(&mut law, f_d, period, 5000);
    let w2 = K_S * (KP + 1.0) / M_M;
    let sigma = (B_M + K_S * kd) / (2.0 * M_M);
    let wd = (w2 - sigma * sigma).sqrt();
    let closed_form = |t: f64| {
        let decay = (-sigma * t).exp();
        let h1 = (1.0 - decay * ((wd * t).cos() + sigma / wd * (wd * t).sin())) / w2;
        let h2 = decay * (wd * t).sin() / wd;
        f_d * K_S / M_M * (KP * h1 + kd * h2)
    };
    // The sampled loop differs from the continuous one by the hold (≈ T/2 of delay) and
    // the backward-difference derivative: at ω ≈ 195 rad/s, ωT ≈ 0.02, so 3 % of F_d.
    for (k, f_l) in measured.iter().enumerate() {
        let t = k as f64 * period;
        assert!(
            (f_l - closed_form(t)).abs() < 0.03 * f_d,
            "t={t}: {f_l} vs {}",
            closed_form(t)
        );
    }
    // DC gain K_p/(K_p + 1) without feedforward (thesis §5.1.4).
    let last = *measured.last().unwrap();
    assert!((last - f_d * KP / (KP + 1.0)).abs() < 1e-3 * f_d, "{last}");
}

#[test]
fn pd_feedforward_removes_the_static_error_and_p_only_leaves_k_over_k_plus_one() {
    // P only is lightly damped (ζ = b/(2√(m k (K_p+1))) ≈ 0.05, less ≈ ωT/4 for the hold):
    // sample at 10 kHz and wait 3 s, ≥ 30 time constants 1/(ζω).
    let period = 1e-4;
    let mut p_only = pd_law(KP, 0.0, 0.0, DerivativeSource::Error, false, 1e9);
    let last = *run_pd_on_em(&mut p_only, 500.0, period, 30_000)
        .last()
        .unwrap();
    assert!((last - 500.0 * KP / (KP + 1.0)).abs() < 1e-6, "{last}");
    let period = 1e-3;
    let mut with_ff = pd_law(KP, kd_table_5_1(), 1e-3, DerivativeSource::Error, true, 1e9);
    let last = *run_pd_on_em(&mut with_ff, 500.0, period, 4000)
        .last()
        .unwrap();
    assert!((last - 500.0).abs() < 1e-6, "{last}");
}

#[test]
fn pd_derivative_on_measurement_has_no_setpoint_kick() {
    let (kd, period) = (0.025, 1e-3);
    let mut on_error = pd_law(KP, kd, 0.0, DerivativeSource::Error, false, 1e9);
    let mut on_meas = pd_law(KP, kd, 0.0, DerivativeSource::Measurement, false, 1e9);
    on_error.step(&LawInput::new(0.0, 0.0, period));
    on_meas.step(&LawInput::new(0.0, 0.0, period));
    let kick = on_error.step(&LawInput::new(100.0, 0.0, period)).command;
    let none = on_meas.step(&LawInput::new(100.0, 0.0, period)).command;
    assert!((kick - (KP * 100.0 + kd * 100.0 / period)).abs() < 1e-9);
    assert!((none - KP * 100.0).abs() < 1e-9);
    // Both damp the measured force rate the same way.
    let a = on_error.step(&LawInput::new(100.0, 10.0, period)).command;
    let b = on_meas.step(&LawInput::new(100.0, 10.0, period)).command;
    assert!((a - (KP * 90.0 - kd * 10.0 / period)).abs() < 1e-9);
    assert!((b - a).abs() < 1e-9);
}

#[test]
fn pd_saturates_with_a_flag_and_follows_period_changes() {
    let mut law = pd_law(KP, 0.01, 0.0, DerivativeSource::Measurement, false, 1350.0);
    let out = law.step(&LawInput::new(1000.0, 0.0, 1e-3));
    assert_eq!(out.command, 1350.0);
    assert!(out.saturated);
    // With τ = 0 the derivative is the backward difference over the period given.
    law.step(&LawInput::new(0.0, 0.0, 1e-3));
    let out = law.step(&LawInput::new(0.0, -1.0, 2e-3));
    assert!((out.command - (KP * 1.0 + 0.01 * 1.0 / 2e-3)).abs() < 1e-9);
    assert_eq!(law.derivative_time_constant(), 0.0);
}

#[test]
fn force_law_enum_dispatches_and_checks_the_law_of_new_gains() {
    let mut law = ForceLaw::P(p_law(1e-4, 1.0));
    assert_eq!(law.kind(), LawKind::P);
    assert_eq!(law.command_kind(), CommandKind::Velocity);
    assert_eq!(
        law.set_gains(Gains::Pd(PdGains { kp: 1.0, kd: 0.0 })),
        Err(GainError::WrongLaw {
            law: LawKind::P,
            gains: LawKind::Pd
        })
    );
    law.set_gains(Gains::P(PGains { k: 2e-4 })).unwrap();
    assert_eq!(law.gains(), Gains::P(PGains { k: 2e-4 }));
    assert!(law.set_gains(Gains::P(PGains { k: 5.0 })).is_err());
    assert!((law.step(&LawInput::new(100.0, 0.0, 1e-3)).command - 0.02).abs() < 1e-15);
    law.reset();
    assert!(law.check_period(1e-3).is_ok());
    assert!(law.check_period(0.0).is_err());

    let mut law = ForceLaw::Pd(pd_law(KP, 0.01, 0.0, DerivativeSource::Error, true, 1e4));
    assert_eq!(law.command_kind(), CommandKind::MotorForce);
    law.set_gains(Gains::Pd(PdGains { kp: 4.0, kd: 0.0 }))
        .unwrap();
    assert!((law.step(&LawInput::new(10.0, 0.0, 1e-3)).command - 50.0).abs() < 1e-12);
    let law = ForceLaw::Pi(pi_law(0.01, 1.0, 1.0, AntiWindup::Clamp, None));
    assert_eq!(law.command_kind(), CommandKind::ValveCurrent);
    assert_eq!(law.kind(), LawKind::Pi);
}

#[test]
fn law_configurations_are_validated() {
    let bad_limits = PLaw::new(PConfig {
        gains: PGains { k: 0.1 },
        k_bounds: iv(0.0, 1.0),
        command_limits: iv(0.1, 1.0),
    });
    assert_eq!(
        bad_limits,
        Err(ConfigError::OutOfRange {
            field: "command_limits",
            value: 0.0,
            min: 0.1,
            max: 1.0
        })
    );
    let gain_outside = PLaw::new(PConfig {
        gains: PGains { k: 2.0 },
        k_bounds: iv(0.0, 1.0),
        command_limits: iv(-1.0, 1.0),
    });
    assert!(matches!(
        gain_outside,
        Err(ConfigError::OutOfRange { field: "k", .. })
    ));
    let negative_bounds = PLaw::new(PConfig {
        gains: PGains { k: 0.0 },
        k_bounds: iv(-1.0, 1.0),
        command_limits: iv(-1.0, 1.0),
    });
    assert!(matches!(
        negative_bounds,
        Err(ConfigError::Negative {
            field: "k_bounds",
            ..
        })
    ));
    let cfg = PiConfig {
        gains: PiGains { k: 0.1, ki: 1.0 },
        k_bounds: iv(0.0, 1.0),
        ki_bounds: iv(0.0, 100.0),
        command_limits: iv(-1.0, 1.0),
        anti_windup: AntiWindup::BackCalculation { tracking_time: 0.0 },
        dither: None,
    };
    assert!(matches!(
        PiLaw::new(cfg),
        Err(ConfigError::NotPositive {
            field: "tracking_time",
            ..
        })
    ));
    let cfg = PiConfig {
        anti_windup: AntiWindup::Clamp,
        dither: Some(Dither {
            amplitude: -1.0,
            frequency: 100.0,
        }),
        ..cfg
    };
    assert!(matches!(
        PiLaw::new(cfg),
        Err(ConfigError::Negative {
            field: "dither.amplitude",
            ..
        })
    ));
    let pd = PdLaw::new(PdConfig {
        gains: PdGains { kp: 1.0, kd: 0.0 },
        kp_bounds: iv(0.0, 10.0),
        kd_bounds: iv(0.0, 1.0),
        derivative_time_constant: -1.0,
        derivative_source: DerivativeSource::Error,
        feedforward: false,
        command_limits: iv(-1.0, 1.0),
    });
    assert!(matches!(
        pd,
        Err(ConfigError::Negative {
            field: "derivative_time_constant",
            ..
        })
    ));
}

#[test]
fn impedance_setpoint_computes_the_desired_force_from_the_current_load_state() {
    let s = Setpoint::Impedance(ImpedanceSetpoint {
        force_ff: 10.0,
        kp: 2000.0,
        kd: 50.0,
        position: 0.1,
        velocity: 0.2,
    });
    // F_d = 10 + 2000·(0.1 − 0.09) + 50·(0.2 − 0.5) = 10 + 20 − 15.
    assert!((s.desired_force(0.09, 0.5) - 15.0).abs() < 1e-12);
    assert_eq!(Setpoint::Force(-3.0).desired_force(1.0, 1.0), -3.0);
    let bounds = SetpointBounds {
        force: iv(-1000.0, 1000.0),
        kp: iv(0.0, 5000.0),
        kd: iv(0.0, 100.0),
        position: iv(-0.5, 0.5),
        velocity: iv(-1.0, 1.0),
    };
    assert!(s.validate(&bounds).is_ok());
    let Setpoint::Impedance(imp) = s else {
        unreachable!()
    };
    let too_stiff = Setpoint::Impedance(ImpedanceSetpoint { kp: 1e4, ..imp });
    assert!(matches!(
        too_stiff.validate(&bounds),
        Err(ConfigError::OutOfRange { field: "kp", .. })
    ));
    let nan = Setpoint::Impedance(ImpedanceSetpoint {
        velocity: f64::NAN,
        ..imp
    });
    assert_eq!(
        nan.validate(&bounds),
        Err(ConfigError::NotFinite { field: "velocity" })
    );
    assert!(Setpoint::Force(f64::INFINITY).validate(&bounds).is_err());
    assert!(Setpoint::Force(2000.0).validate(&bounds).is_err());
}

#[test]
fn scheduled_pd_keeps_k_local_times_gains_constant_on_a_stiffening_spring() {
    let curve = SpringCurve::new(&[
        CurvePoint {
            deflection: -0.004,
            force: -1000.0,
        },
        CurvePoint {
            deflection: 0.0,
            force: 0.0,
        },
        CurvePoint {
            deflection: 0.002,
            force: 200.0,
        },
        CurvePoint {
            deflection: 0.004,
            force: 1000.0,
        },
    ])
    .unwrap();
    let k_nom = 100_000.0;
    let schedule = GainSchedule::new(k_nom, iv(0.01, 1.0)).unwrap();
    for x in [0.001, 0.003, -0.002] {
        let st = curve.evaluate(x);
        let scale = schedule.scale(st.stiffness);
        let mut law = pd_law(KP, 0.0, 0.0, DerivativeSource::Error, false, 1e9);
        let out = law.step(&LawInput::new(st.force + 1.0, st.force, 1e-3).with_gain_scale(scale));
        // Effective K_p times local stiffness is the nominal product.
        assert!(
            (out.command * st.stiffness - KP * k_nom).abs() < 1e-6 * KP * k_nom,
            "x={x}"
        );
    }
}

#[test]
fn pi_discretisation_is_the_documented_backward_rectangle() {
    // I_k = I_(k−1) + s·K·K_i·T·e_k, i_k = s·K·e_k + I_k (what sea-model must reproduce).
    let (k, ki, period, scale) = (0.02, 30.0, 2e-3, 0.5);
    let mut law = pi_law(k, ki, 100.0, AntiWindup::Clamp, None);
    let errors = [10.0, -4.0, 7.5, 0.0, 3.0];
    let mut integrator = 0.0;
    for e in errors {
        integrator += scale * k * ki * period * e;
        let out = law.step(&LawInput::new(e, 0.0, period).with_gain_scale(scale));
        assert!((out.command - (scale * k * e + integrator)).abs() < 1e-15);
        assert!((law.integrator() - integrator).abs() < 1e-15);
    }
}

#[test]
fn reset_clears_integrator_and_derivative_state() {
    let mut pi = ForceLaw::Pi(pi_law(0.02, 30.0, 100.0, AntiWindup::Clamp, None));
    for _ in 0..10 {
        pi.step(&LawInput::new(10.0, 0.0, 1e-3));
    }
    pi.reset();
    let out = pi.step(&LawInput::new(10.0, 0.0, 1e-3));
    assert!((out.command - (0.02 * 10.0 + 0.02 * 30.0 * 1e-3 * 10.0)).abs() < 1e-15);

    let mut pd = ForceLaw::Pd(pd_law(2.0, 0.1, 0.0, DerivativeSource::Error, false, 1e9));
    pd.step(&LawInput::new(0.0, 0.0, 1e-3));
    pd.reset();
    // After reset the first sample only initialises the derivative: no kick.
    let out = pd.step(&LawInput::new(10.0, 0.0, 1e-3));
    assert!((out.command - 20.0).abs() < 1e-12);
}
