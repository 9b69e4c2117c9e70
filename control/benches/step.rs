//! Time per step of each law, the estimator, the supervisor, and one cycle of 64
//! actuators (estimator + supervisor + law). Plain `std::time`; prints numbers, asserts
//! nothing. Run: `cargo bench -p sea-control --bench step`.

use sea_control::*;
use std::hint::black_box;
use std::time::Instant;

fn iv(min: f64, max: f64) -> Interval {
    Interval::new("bench", min, max).expect("valid bench interval")
}

fn p_law() -> ForceLaw {
    ForceLaw::P(
        PLaw::new(PConfig {
            gains: PGains { k: 2e-4 },
            k_bounds: iv(0.0, 1.0),
            command_limits: iv(-0.25, 0.25),
        })
        .expect("valid P"),
    )
}

fn pi_law() -> ForceLaw {
    ForceLaw::Pi(
        PiLaw::new(PiConfig {
            gains: PiGains { k: 0.03, ki: 50.0 },
            k_bounds: iv(0.0, 1.0),
            ki_bounds: iv(0.0, 100.0),
            command_limits: iv(-0.015, 0.015),
            anti_windup: AntiWindup::BackCalculation {
                tracking_time: 0.01,
            },
            dither: Some(Dither::thesis(0.015)),
        })
        .expect("valid PI"),
    )
}

fn pd_law() -> ForceLaw {
    ForceLaw::Pd(
        PdLaw::new(PdConfig {
            gains: PdGains {
                kp: 16.0,
                kd: 0.025,
            },
            kp_bounds: iv(0.0, 100.0),
            kd_bounds: iv(0.0, 1.0),
            derivative_time_constant: 5e-4,
            derivative_source: DerivativeSource::Error,
            feedforward: true,
            command_limits: iv(-1350.0, 1350.0),
        })
        .expect("valid PD"),
    )
}

fn curve_estimator() -> ForceEstimator {
    let pts: Vec<CurvePoint> = (-7..=7)
        .map(|i| {
            let x = f64::from(i) * 1e-3;
            CurvePoint {
                deflection: x,
                force: 1e5 * x + 3e7 * x * x * x,
            }
        })
        .collect();
    ForceEstimator::new(
        Calibration::new(2048.0, 1e-6).expect("valid calibration"),
        Spring::Curve(SpringCurve::new(&pts).expect("valid curve")),
        Some(LowPass::from_cutoff(500.0, 1e-3).expect("valid filter")),
    )
}

fn supervisor() -> Supervisor {
    let mut s = Supervisor::new(SupervisorConfig {
        period: 1e-3,
        sensor_missing_cycles: 3,
        heartbeat_timeout: 0.1,
        setpoint_timeout: 0.05,
        stale_reaction: Reaction::ZeroForceThenDisable,
        limit_reaction: Reaction::ZeroForceThenDisable,
        safe_stop_time: 0.2,
        limits: Limits {
            max_force: 1e6,
            deflection: iv(-1.0, 1.0),
            motor_position: iv(-1.0, 1.0),
            max_saturated_cycles: None,
        },
    })
    .expect("valid supervisor");
    let healthy = healthy(0.0);
    s.step(&healthy);
    s.begin_bring_up().expect("off → bringing up");
    s.step(&healthy);
    s.bring_up_complete().expect("bringing up → ready");
    s.step(&healthy);
    s.enable().expect("ready → enabled");
    s
}

fn healthy(force: f64) -> CycleInput {
    CycleInput {
        sensor: Some(SensorReading {
            force,
            deflection: 1e-3,
            motor_position: 0.0,
        }),
        heartbeat_age: 0.01,
        setpoint_age: 0.001,
        drive_fault: false,
        bus_ok: true,
        emcy: None,
    }
}

/// Runs `f` `n` times after a warm-up, returns ns per call (best of 5 runs).
fn time(n: u32, mut f: impl FnMut(u32)) -> f64 {
    for i in 0..n / 10 {
        f(i);
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        for i in 0..n {
            f(i);
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / f64::from(n));
    }
    best
}

fn main() {
    const N: u32 = 2_000_000;
    println!("sea-control step times (best of 5 × {N} calls, ns per call)");
    for (name, mut law) in [
        ("P → velocity", p_law()),
        ("PI → valve current (dither, back-calc)", pi_law()),
        ("PD → motor force (filtered D, ff)", pd_law()),
    ] {
        let ns = time(N, |i| {
            let measured = f64::from(i % 1000) * 0.1;
            let out = law.step(black_box(&LawInput::new(50.0, measured, 1e-3)));
            black_box(out);
        });
        println!("  {name:<40} {ns:8.2}");
    }
    let schedule = GainSchedule::new(1e5, iv(0.05, 1.0)).expect("valid schedule");
    let mut est = curve_estimator();
    let ns = time(N, |i| {
        let e = est.step(black_box(2048.0 + f64::from(i % 4000)));
        black_box(schedule.scale(e.stiffness));
    });
    println!(
        "  {:<40} {ns:8.2}",
        "estimator (15-pt curve + LP) + schedule"
    );
    let mut sup = supervisor();
    let ns = time(N, |i| {
        black_box(sup.step(black_box(&healthy(f64::from(i % 100)))));
    });
    println!("  {:<40} {ns:8.2}", "supervisor");

    // One cycle for 64 actuators: estimate → supervisor → law, mixed laws.
    let mut actuators: Vec<(ForceEstimator, Supervisor, ForceLaw)> = (0..64)
        .map(|i| {
            let law = match i % 3 {
                0 => p_law(),
                1 => pi_law(),
                _ => pd_law(),
            };
            (curve_estimator(), supervisor(), law)
        })
        .collect();
    let cycles = N / 64;
    let ns = time(cycles, |c| {
        for (i, (est, sup, law)) in actuators.iter_mut().enumerate() {
            let raw = 2048.0 + f64::from((c + i as u32) % 4000);
            let e = est.step(black_box(raw));
            let out = sup.step(&healthy(e.force));
            let desired = match out.directive {
                Directive::Track => 50.0,
                Directive::ZeroForce => 0.0,
                Directive::Disable => continue,
            };
            let input =
                LawInput::new(desired, e.force, 1e-3).with_gain_scale(schedule.scale(e.stiffness));
            black_box(law.step(&input));
        }
    });
    println!(
        "  {:<40} {ns:8.1}  ({:.2} per actuator)",
        "64 actuators: estimate+supervise+law",
        ns / 64.0
    );
}
