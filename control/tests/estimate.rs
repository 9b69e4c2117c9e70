//! Force estimation: calibration, spring models, filters, gain schedule.

use sea_control::*;

#[test]
fn calibration_maps_raw_to_metres_and_refuses_bad_parameters() {
    let c = Calibration::new(2048.0, -2.5e-6).unwrap();
    assert_eq!(c.deflection(2048.0), 0.0);
    assert_eq!(c.deflection(3048.0), -2.5e-3);
    assert_eq!(Calibration::IDENTITY.deflection(0.125), 0.125);
    assert_eq!(
        Calibration::new(0.0, 0.0),
        Err(ConfigError::Zero { field: "scale" })
    );
    assert_eq!(
        Calibration::new(f64::NAN, 1.0),
        Err(ConfigError::NotFinite { field: "offset" })
    );
    assert_eq!(
        Calibration::new(0.0, f64::INFINITY),
        Err(ConfigError::NotFinite { field: "scale" })
    );
}

fn p(deflection: f64, force: f64) -> CurvePoint {
    CurvePoint { deflection, force }
}

/// A stiffening spring: 100 kN/m near zero, 400 kN/m beyond ±2 mm.
fn stiffening() -> SpringCurve {
    SpringCurve::new(&[
        p(-0.004, -1000.0),
        p(-0.002, -200.0),
        p(0.0, 0.0),
        p(0.002, 200.0),
        p(0.004, 1000.0),
    ])
    .unwrap()
}

#[test]
fn spring_curve_interpolates_piecewise_linearly_with_local_stiffness() {
    let c = stiffening();
    let s = c.evaluate(0.001);
    assert!((s.force - 100.0).abs() < 1e-9);
    assert!((s.stiffness - 100_000.0).abs() < 1e-6);
    assert!(s.in_table);
    let s = c.evaluate(0.003);
    assert!((s.force - 600.0).abs() < 1e-9);
    assert!((s.stiffness - 400_000.0).abs() < 1e-6);
    let s = c.evaluate(-0.003);
    assert!((s.force + 600.0).abs() < 1e-9);
    assert!((s.stiffness - 400_000.0).abs() < 1e-6);
    // Continuous at a breakpoint; the segment to the right gives the slope there.
    let at = c.evaluate(0.002);
    assert!((at.force - 200.0).abs() < 1e-9);
    assert!((at.stiffness - 400_000.0).abs() < 1e-6);
    // Beyond the table: extrapolated with the end slope and flagged.
    let s = c.evaluate(0.005);
    assert!((s.force - 1400.0).abs() < 1e-9);
    assert!(!s.in_table);
    assert!(!c.evaluate(-0.0041).in_table);
    assert_eq!(c.points().len(), 5);
    assert!(c.evaluate(f64::NAN).force.is_nan());
}

#[test]
fn spring_curve_validation_names_the_problem() {
    assert_eq!(
        SpringCurve::new(&[p(0.0, 0.0)]),
        Err(ConfigError::CurvePointCount { len: 1 })
    );
    let many: [CurvePoint; MAX_CURVE_POINTS + 1] =
        core::array::from_fn(|i| p(i as f64 * 1e-3, i as f64));
    assert_eq!(
        SpringCurve::new(&many),
        Err(ConfigError::CurvePointCount {
            len: MAX_CURVE_POINTS + 1
        })
    );
    assert!(SpringCurve::new(&many[..MAX_CURVE_POINTS]).is_ok());
    assert_eq!(
        SpringCurve::new(&[p(0.0, 0.0), p(0.001, 10.0), p(0.001, 20.0)]),
        Err(ConfigError::CurveNotMonotonic { index: 2 })
    );
    assert_eq!(
        SpringCurve::new(&[p(0.0, 0.0), p(0.001, 10.0), p(0.002, 10.0)]),
        Err(ConfigError::CurveNotMonotonic { index: 2 })
    );
    assert_eq!(
        SpringCurve::new(&[p(0.0, 0.0), p(-0.001, -10.0)]),
        Err(ConfigError::CurveNotMonotonic { index: 1 })
    );
    assert_eq!(
        SpringCurve::new(&[p(0.001, 1.0), p(0.002, 10.0)]),
        Err(ConfigError::CurveWithoutOrigin)
    );
    assert_eq!(
        SpringCurve::new(&[p(0.0, 0.0), p(f64::NAN, 10.0)]),
        Err(ConfigError::NotFinite {
            field: "curve.deflection"
        })
    );
    assert_eq!(
        Spring::linear(-1.0),
        Err(ConfigError::NotPositive {
            field: "stiffness",
            value: -1.0
        })
    );
}

#[test]
fn linear_spring_is_hookes_law() {
    let s = Spring::linear(286_000.0).unwrap();
    let st = s.evaluate(0.002);
    assert!((st.force - 572.0).abs() < 1e-9);
    assert_eq!(st.stiffness, 286_000.0);
    assert_eq!(s.stiffness_at_zero(), 286_000.0);
    assert_eq!(Spring::Curve(stiffening()).stiffness_at_zero(), 100_000.0);
}

#[test]
fn low_pass_step_response_is_the_exact_discretisation() {
    let (tau, period) = (0.01, 0.001);
    let mut f = LowPass::new(tau, period).unwrap();
    assert_eq!(f.step(0.0), 0.0); // initialises
    for k in 0..200 {
        let y = f.step(1.0);
        let exact = 1.0 - (-((k + 1) as f64) * period / tau).exp();
        assert!((y - exact).abs() < 1e-14, "k={k}: {y} vs {exact}");
    }
    assert!((f.pole() - (-period / tau).exp()).abs() < 1e-16);
}

#[test]
fn low_pass_from_cutoff_initialises_on_first_sample_and_survives_nan() {
    let mut f = LowPass::from_cutoff(50.0, 1e-3).unwrap();
    let tau = 1.0 / (2.0 * std::f64::consts::PI * 50.0);
    assert!((f.pole() - (-1e-3 / tau).exp()).abs() < 1e-15);
    assert_eq!(f.step(7.0), 7.0);
    assert!(f.step(f64::NAN).is_nan());
    assert_eq!(f.step(7.0), 7.0); // state untouched by the NaN
    f.reset();
    assert_eq!(f.step(-3.0), -3.0);
    let mut pass = LowPass::new(0.0, 1e-3).unwrap();
    pass.step(1.0);
    assert_eq!(pass.step(5.0), 5.0);
    assert!(LowPass::new(-1.0, 1e-3).is_err());
    assert!(LowPass::new(0.1, 0.0).is_err());
    assert!(LowPass::from_cutoff(0.0, 1e-3).is_err());
}

#[test]
fn filtered_derivative_of_a_ramp_is_exact() {
    let (tau, period, rate) = (0.004, 0.001, 250.0);
    let mut d = FilteredDerivative::new(tau, period).unwrap();
    assert_eq!(d.step(0.0), 0.0);
    for k in 1..100 {
        let y = d.step(rate * k as f64 * period);
        let exact = rate * (1.0 - (-(k as f64) * period / tau).exp());
        assert!((y - exact).abs() < 1e-10, "k={k}: {y} vs {exact}");
    }
}

#[test]
fn filtered_derivative_of_a_step_preserves_the_impulse_area() {
    let (tau, period, height) = (0.002, 0.0005, 3.0);
    let mut d = FilteredDerivative::new(tau, period).unwrap();
    d.step(0.0);
    let mut area = 0.0;
    for _ in 0..2000 {
        area += d.step(height) * period;
    }
    // The tail after 2000 samples is e^(−500) of the area: nothing.
    assert!((area - height).abs() < 1e-12, "area {area}");
}

#[test]
fn filtered_derivative_without_filter_is_the_backward_difference_and_follows_the_period() {
    let mut d = FilteredDerivative::new(0.0, 0.01).unwrap();
    d.step(1.0);
    assert!((d.step(1.5) - 50.0).abs() < 1e-12);
    d.set_period(0.02).unwrap();
    assert_eq!(d.period(), 0.02);
    assert!((d.step(2.5) - 50.0).abs() < 1e-12);
    assert!(d.step(f64::INFINITY).is_nan());
    assert!((d.step(3.5) - 50.0).abs() < 1e-12); // state untouched by ∞
    d.reset();
    assert_eq!(d.step(100.0), 0.0);
    assert!(d.set_period(-1.0).is_err());
    assert!(FilteredDerivative::new(f64::NAN, 0.01).is_err());
}

#[test]
fn force_estimator_calibrates_filters_then_maps_the_spring() {
    let cal = Calibration::new(100.0, 1e-5).unwrap();
    let mut est = ForceEstimator::new(cal, Spring::Curve(stiffening()), None);
    let e = est.step(400.0); // 3 mm
    assert!((e.deflection - 0.003).abs() < 1e-15);
    assert!((e.force - 600.0).abs() < 1e-9);
    assert!((e.stiffness - 400_000.0).abs() < 1e-6);
    assert!(e.in_table);

    let lp = LowPass::new(0.01, 0.001).unwrap();
    let mut est = ForceEstimator::new(cal, Spring::linear(1e5).unwrap(), Some(lp));
    est.step(100.0);
    let e = est.step(200.0); // 1 mm step, filtered
    let a = (-0.1f64).exp();
    assert!((e.deflection - (1.0 - a) * 0.001).abs() < 1e-15);
    assert!((e.force - 1e5 * (1.0 - a) * 0.001).abs() < 1e-9);
    est.reset();
    assert!((est.step(200.0).force - 100.0).abs() < 1e-9);
    assert_eq!(est.spring(), &Spring::linear(1e5).unwrap());
}

#[test]
fn gain_schedule_keeps_local_stiffness_times_gain_constant() {
    let curve = stiffening();
    let k_nominal = curve.evaluate(0.0).stiffness;
    let schedule =
        GainSchedule::new(k_nominal, Interval::new("scale_bounds", 0.01, 1.0).unwrap()).unwrap();
    let kp = 16.0;
    for i in -40..=40 {
        let x = f64::from(i) * 1e-4;
        let k_local = curve.evaluate(x).stiffness;
        let loop_gain = k_local * schedule.scale(k_local) * kp;
        assert!(
            (loop_gain - k_nominal * kp).abs() < 1e-6 * k_nominal * kp,
            "x={x}"
        );
    }
    // The bounds clamp; an unusable stiffness gives the smallest (safe) scale.
    assert_eq!(schedule.scale(k_nominal / 1000.0), 1.0);
    assert_eq!(schedule.scale(k_nominal * 1000.0), 0.01);
    assert_eq!(schedule.scale(f64::NAN), 0.01);
    assert_eq!(schedule.scale(-5.0), 0.01);
    assert_eq!(schedule.nominal_stiffness(), k_nominal);
    assert!(GainSchedule::new(1e5, Interval::new("s", 0.0, 1.0).unwrap()).is_err());
    assert!(GainSchedule::new(0.0, Interval::new("s", 0.1, 1.0).unwrap()).is_err());
}

#[test]
fn interval_checks_and_clamps() {
    let i = Interval::new("x", -1.0, 2.0).unwrap();
    assert!(i.contains(2.0) && !i.contains(2.1) && !i.contains(f64::NAN));
    assert_eq!(i.clamp(5.0), 2.0);
    assert_eq!(
        i.check("x", 3.0),
        Err(ConfigError::OutOfRange {
            field: "x",
            value: 3.0,
            min: -1.0,
            max: 2.0
        })
    );
    assert_eq!(
        Interval::new("y", 1.0, 0.0),
        Err(ConfigError::EmptyRange {
            field: "y",
            min: 1.0,
            max: 0.0
        })
    );
    assert_eq!(
        Interval::symmetric("z", f64::NAN),
        Err(ConfigError::NotFinite { field: "z" })
    );
}

#[test]
fn config_errors_display_the_field() {
    let text = std::format!(
        "{}",
        ConfigError::NotPositive {
            field: "stiffness",
            value: -1.0
        }
    );
    assert_eq!(text, "stiffness must be > 0 (got -1)");
    let text = std::format!("{}", ConfigError::CurvePointCount { len: 20 });
    assert!(text.contains("2 to 16"), "{text}");
}
