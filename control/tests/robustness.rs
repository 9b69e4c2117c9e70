//! Property tests: no input (NaN, ±∞, huge, tiny, any period) makes a step panic or return
//! a non-finite command; unusable input gives command 0 with the invalid flag, and a NaN
//! sensor value faults the supervisor.

use proptest::prelude::*;
use sea_control::*;

/// Any f64 worth trying: ordinary values, huge and tiny ones, and the non-finite ones.
fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -2000.0..2000.0f64,
        1 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => Just(f64::MIN_POSITIVE),
        1 => Just(0.0),
    ]
}

fn any_period() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 1e-4..1e-2f64,
        1 => any_value(),
    ]
}

fn any_input() -> impl Strategy<Value = LawInput> {
    (
        any_value(),
        any_value(),
        any_period(),
        prop_oneof![3 => Just(1.0), 1 => any_value()],
    )
        .prop_map(|(desired, measured, period, gain_scale)| LawInput {
            desired,
            measured,
            period,
            gain_scale,
        })
}

fn iv(min: f64, max: f64) -> Interval {
    Interval::new("test", min, max).unwrap()
}

fn laws() -> [ForceLaw; 5] {
    let p = PLaw::new(PConfig {
        gains: PGains { k: 2e-4 },
        k_bounds: iv(0.0, 1.0),
        command_limits: iv(-0.25, 0.25),
    })
    .unwrap();
    let pi = |anti_windup| {
        PiLaw::new(PiConfig {
            gains: PiGains { k: 0.03, ki: 50.0 },
            k_bounds: iv(0.0, 1.0),
            ki_bounds: iv(0.0, 100.0),
            command_limits: iv(-0.015, 0.015),
            anti_windup,
            dither: Some(Dither::thesis(0.015)),
        })
        .unwrap()
    };
    let pd = |derivative_source, derivative_time_constant| {
        PdLaw::new(PdConfig {
            gains: PdGains {
                kp: 16.0,
                kd: 0.025,
            },
            kp_bounds: iv(0.0, 100.0),
            kd_bounds: iv(0.0, 1.0),
            derivative_time_constant,
            derivative_source,
            feedforward: true,
            command_limits: iv(-1350.0, 1350.0),
        })
        .unwrap()
    };
    [
        ForceLaw::P(p),
        ForceLaw::Pi(pi(AntiWindup::Clamp)),
        ForceLaw::Pi(pi(AntiWindup::BackCalculation {
            tracking_time: 0.01,
        })),
        ForceLaw::Pd(pd(DerivativeSource::Error, 1e-3)),
        ForceLaw::Pd(pd(DerivativeSource::Measurement, 0.0)),
    ]
}

fn usable(i: &LawInput) -> bool {
    i.desired.is_finite()
        && i.measured.is_finite()
        && (i.desired - i.measured).is_finite()
        && i.period.is_finite()
        && i.period > 0.0
        && i.gain_scale.is_finite()
        && i.gain_scale > 0.0
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn law_commands_are_always_finite_and_within_limits(
        inputs in proptest::collection::vec(any_input(), 1..40)
    ) {
        for mut law in laws() {
            for input in &inputs {
                let out = law.step(input);
                prop_assert!(out.command.is_finite(), "{law:?} {input:?} → {out:?}");
                prop_assert!(out.error.is_finite());
                let limit = match law.command_kind() {
                    CommandKind::Velocity => 0.25,
                    CommandKind::ValveCurrent => 0.015,
                    CommandKind::MotorForce => 1350.0,
                };
                prop_assert!(out.command.abs() <= limit);
                if !usable(input) {
                    prop_assert!(out.invalid_input);
                    prop_assert_eq!(out.command, 0.0);
                }
            }
            // After any history, ordinary input gives an ordinary answer again: at once, or
            // after one cycle when a PD derivative must restart after an absurd jump.
            let ordinary = LawInput::new(100.0, 90.0, 1e-3);
            let first = law.step(&ordinary);
            let second = law.step(&ordinary);
            prop_assert!(!second.invalid_input && second.command.is_finite());
            if first.invalid_input {
                prop_assert_eq!(law.kind(), LawKind::Pd);
            }
        }
    }

    #[test]
    fn invalid_input_leaves_the_state_untouched(
        good in proptest::collection::vec((-1000.0..1000.0f64, -1000.0..1000.0f64), 1..20),
        bad in any_input().prop_filter("unusable", |i| !usable(i)),
    ) {
        for law in laws() {
            let (mut a, mut b) = (law, law);
            for (i, (fd, fl)) in good.iter().enumerate() {
                let input = LawInput::new(*fd, *fl, 1e-3);
                let out_a = a.step(&input);
                if i == good.len() / 2 {
                    prop_assert!(b.step(&bad).invalid_input);
                }
                let out_b = b.step(&input);
                // The dither phase advances only on valid cycles, so b is one valid cycle
                // behind a only if the bad input was accepted: it must not have been.
                prop_assert_eq!(out_a, out_b);
            }
        }
    }

    #[test]
    fn estimation_and_filters_never_panic(raw in any_value(), period in any_period(), tau in any_value()) {
        let curve = SpringCurve::new(&[
            CurvePoint { deflection: -0.004, force: -1000.0 },
            CurvePoint { deflection: 0.0, force: 0.0 },
            CurvePoint { deflection: 0.004, force: 1000.0 },
        ]).unwrap();
        let mut est = ForceEstimator::new(
            Calibration::new(2048.0, 1e-6).unwrap(),
            Spring::Curve(curve),
            LowPass::new(0.002, 1e-3).ok(),
        );
        let e = est.step(raw);
        if raw.is_finite() && raw.abs() < 1e300 {
            prop_assert!(e.force.is_finite());
        }
        prop_assert!(est.step(2048.0).force.is_finite() || !raw.is_finite() || raw.abs() >= 1e300);
        if let (Ok(mut lp), Ok(mut d)) = (LowPass::new(tau, period), FilteredDerivative::new(tau, period)) {
            for x in [raw, 1.0, -raw, 2.0] {
                let y = lp.step(x);
                prop_assert!(y.is_finite() || !x.is_finite());
                let _ = d.step(x);
            }
            prop_assert!(lp.step(1.0).is_finite());
        }
        let schedule = GainSchedule::new(1e5, iv(0.01, 1.0)).unwrap();
        let s = schedule.scale(raw);
        prop_assert!((0.01..=1.0).contains(&s));
    }

    #[test]
    fn supervisor_never_panics_and_faults_on_nan(
        steps in proptest::collection::vec(
            (any_value(), any_value(), any_value(), any_value(), any_value(),
             any::<bool>(), proptest::option::of(any::<u16>()), any::<bool>(), 0u8..8,
             any::<bool>()),
            1..60)
    ) {
        let cfg = SupervisorConfig {
            period: 1e-3,
            sensor_missing_cycles: 3,
            heartbeat_timeout: 0.1,
            setpoint_timeout: 0.05,
            stale_reaction: Reaction::ZeroForceThenDisable,
            limit_reaction: Reaction::ZeroForceThenDisable,
            safe_stop_time: 0.01,
            limits: Limits {
                max_force: 1500.0,
                deflection: iv(-0.006, 0.006),
                motor_position: iv(-0.1, 0.1),
                max_saturated_cycles: None,
            },
        };
        let mut s = Supervisor::new(cfg).unwrap();
        for (force, deflection, motor, hb, sp, drive_fault, emcy, present, request, bus_ok) in steps {
            let was_watching = matches!(s.state(), State::Ready | State::Enabled);
            let sensor = present.then_some(SensorReading { force, deflection, motor_position: motor });
            let out = s.step(&CycleInput {
                sensor, heartbeat_age: hb, setpoint_age: sp, drive_fault, bus_ok, emcy,
            });
            if was_watching && present && force.is_nan() {
                prop_assert_eq!(out.state, State::Fault);
                prop_assert!(out.faults.latched.contains(FaultKind::SensorInvalid));
                prop_assert_eq!(out.directive, Directive::Disable);
            }
            if out.directive != Directive::Disable {
                // Only a healthy enabled actuator tracks; zero force only while faulted.
                match out.directive {
                    Directive::Track => prop_assert_eq!(out.state, State::Enabled),
                    _ => prop_assert_eq!(out.state, State::Fault),
                }
            }
            let _ = match request {
                0 => s.begin_bring_up(),
                1 => s.bring_up_complete(),
                2 => s.enable(),
                3 => s.disable(),
                4 => s.clear(),
                5 => { s.shut_down(); Ok(()) }
                6 => { s.report(FaultKind::ClientLost); Ok(()) }
                _ => { s.report(FaultKind::DriveRestarted); Ok(()) }
            };
        }
        // Every fault can be cleared once its cause is gone (issue 13 finding 3): one cycle
        // with every condition absent — but no setpoint at all, as after a release — and
        // the clear succeeds, whatever happened before.
        let healthy = CycleInput {
            sensor: Some(SensorReading { force: 0.0, deflection: 0.0, motor_position: 0.0 }),
            heartbeat_age: 0.0,
            setpoint_age: f64::INFINITY,
            drive_fault: false,
            bus_ok: true,
            emcy: Some(0),
        };
        s.step(&healthy);
        prop_assert!(s.waiting_for().is_empty());
        if s.state() == State::Fault {
            prop_assert_eq!(s.clear(), Ok(()));
            prop_assert_eq!(s.state(), State::BringingUp);
        }
    }
}
