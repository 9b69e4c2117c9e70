//! Writes sample figures to the directory given as the first argument (default
//! `target/sea-plot-samples`): a second-order force response as a Bode plot (continuous model
//! line, discrete model dashed, measured markers), an impedance magnitude plot and a step
//! response.
//!
//! `cargo run -p sea-plot --example sample_plots -- /tmp/plots`

use std::f64::consts::PI;
use std::path::PathBuf;

use sea_plot::{
    BodePlot, BodePoint, BodeSeries, FrequencyPlot, Marker, PlotError, Series, TimePlot,
    unwrap_phase_deg,
};

/// Natural frequency of the sample system, Hz.
const F_N: f64 = 20.0;
/// Damping ratio of the sample system.
const ZETA: f64 = 0.3;

/// The gain of ω_n² / (s² + 2ζω_n s + ω_n²) at `f` Hz, as (re, im).
fn second_order(f: f64) -> (f64, f64) {
    let r = f / F_N;
    let (re, im) = (1.0 - r * r, 2.0 * ZETA * r);
    let d = re * re + im * im;
    (re / d, -im / d)
}

/// The same with one sample period `t` s of delay.
fn delayed(f: f64, t: f64) -> (f64, f64) {
    let (re, im) = second_order(f);
    let (c, s) = ((2.0 * PI * f * t).cos(), -(2.0 * PI * f * t).sin());
    (re * c - im * s, re * s + im * c)
}

fn log_grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
}

fn response(points: impl Iterator<Item = (f64, (f64, f64))>) -> Vec<BodePoint> {
    let mut points: Vec<BodePoint> = points
        .map(|(f, (re, im))| BodePoint::from_complex(f, re, im))
        .collect();
    let mut phase: Vec<f64> = points.iter().map(|p| p.phase_deg).collect();
    unwrap_phase_deg(&mut phase);
    for (p, phase) in points.iter_mut().zip(phase) {
        p.phase_deg = phase;
    }
    points
}

fn main() -> Result<(), PlotError> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "target/sea-plot-samples".to_owned()),
    );
    let period = 1e-3;
    let continuous = response(log_grid(0.5, 300.0, 400).map(|f| (f, second_order(f))));
    let discrete = response(log_grid(0.5, 300.0, 400).map(|f| (f, delayed(f, period))));
    // "Measured": the discrete model at a few sweep frequencies, slightly perturbed.
    let measured = response(log_grid(1.0, 200.0, 14).enumerate().map(|(i, f)| {
        let (re, im) = delayed(f, period);
        let wobble = 1.0 + 0.03 * if i % 2 == 0 { 1.0 } else { -1.0 };
        (f, (re * wobble, im * wobble))
    }));
    let bode = BodePlot {
        title: "Closed-loop force response F/F_d (ω_n = 2π·20 Hz, ζ = 0.3)".into(),
        series: vec![
            BodeSeries::line("model, continuous", continuous),
            BodeSeries::dashed("model, discrete (T = 1 ms)", discrete),
            BodeSeries::markers("measured", measured),
        ],
        markers: vec![Marker::new(F_N, "ω_n"), Marker::new(F_N * 1.3, "ω_c")],
        ..BodePlot::default()
    };
    let written = bode.write(dir.join("bode"))?;
    println!("{:?}", written.files);

    // A spring k_s behind a force loop: the impedance rises as a mass at low frequency and
    // levels off at the spring stiffness above the closed-loop natural frequency.
    let stiffness = 2.0e5; // N/m
    let impedance: Vec<(f64, f64)> = log_grid(0.1, 300.0, 300)
        .map(|f| {
            let r = f / F_N;
            let gain = r * r / ((1.0 - r * r).powi(2) + (2.0 * ZETA * r).powi(2)).sqrt();
            (f, 20.0 * (stiffness * gain).log10())
        })
        .collect();
    let freq = FrequencyPlot {
        title: "Output impedance".into(),
        y_label: "Impedance (dB re 1 N/m)".into(),
        series: vec![Series::line("model", impedance)],
        markers: vec![Marker::new(F_N, "ω_o")],
        ..FrequencyPlot::default()
    };
    println!("{:?}", freq.write(dir.join("impedance"))?.files);

    let wn = 2.0 * PI * F_N;
    let wd = wn * (1.0 - ZETA * ZETA).sqrt();
    let desired: Vec<(f64, f64)> = (0..=300)
        .map(|i| i as f64 * 1e-3)
        .map(|t| (t, if t < 0.05 { 0.0 } else { 100.0 }))
        .collect();
    let measured: Vec<(f64, f64)> = desired
        .iter()
        .map(|&(t, _)| {
            let tau = t - 0.05;
            let y = if tau < 0.0 {
                0.0
            } else {
                100.0
                    * (1.0
                        - (-ZETA * wn * tau).exp()
                            * ((wd * tau).cos() + ZETA * wn / wd * (wd * tau).sin()))
            };
            (t, y)
        })
        .collect();
    let step = TimePlot {
        title: "Step response".into(),
        y_label: "Force (N)".into(),
        series: vec![
            Series::line("desired", desired),
            Series::line("measured", measured),
        ],
        markers: vec![Marker::new(0.05, "step")],
        ..TimePlot::default()
    };
    println!("{:?}", step.write(dir.join("step"))?.files);
    Ok(())
}
