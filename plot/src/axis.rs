//! Axis scales and their ticks: decades for log-frequency axes, round steps for linear ones.

/// How data values map onto an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Scale {
    /// Linear from `min` to `max` (`min < max`).
    Linear { min: f64, max: f64 },
    /// Base-10 logarithmic from `10^min_exp` to `10^max_exp` (`min_exp < max_exp`).
    Log10 { min_exp: i32, max_exp: i32 },
}

impl Scale {
    /// The position of `v` as a fraction of the axis (0 at the start, 1 at the end), or `None`
    /// when `v` cannot be placed on this scale (non-finite, or not positive on a log axis).
    /// Values outside the range give fractions outside 0..=1; the plot area clips them.
    pub(crate) fn fraction(&self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        match *self {
            Scale::Linear { min, max } => Some((v - min) / (max - min)),
            Scale::Log10 { min_exp, max_exp } => {
                if v <= 0.0 {
                    return None;
                }
                Some((v.log10() - f64::from(min_exp)) / f64::from(max_exp - min_exp))
            }
        }
    }

    /// Whether `v` can be placed on this kind of scale at all.
    pub(crate) fn accepts(log: bool, v: f64) -> bool {
        v.is_finite() && (!log || v > 0.0)
    }
}

/// One tick on an axis.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tick {
    /// The data value at the tick.
    pub value: f64,
    /// The text written beside the tick, if it is labelled.
    pub label: Option<String>,
    /// Major ticks get a darker grid line than minor ones.
    pub major: bool,
}

/// A scale together with its ticks.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub scale: Scale,
    pub ticks: Vec<Tick>,
}

impl Axis {
    /// A log axis spanning whole decades that contain `min..=max` (both positive), with labelled
    /// decades and unlabelled minor ticks at 2..9 (also labelled at 2 and 5 when the axis spans
    /// a single decade).
    pub(crate) fn log_decades(min: f64, max: f64) -> Axis {
        let mut min_exp = (min.log10() + 1e-9).floor() as i32;
        let mut max_exp = (max.log10() - 1e-9).ceil() as i32;
        if max_exp <= min_exp {
            // A single value, or a range inside one decade: show that decade.
            max_exp = min_exp + 1;
        }
        // Keep the exponent arithmetic far from overflow for absurd inputs.
        min_exp = min_exp.clamp(-300, 299);
        max_exp = max_exp.clamp(min_exp + 1, 300);
        let single_decade = max_exp - min_exp == 1;
        let mut ticks = Vec::new();
        for e in min_exp..=max_exp {
            let decade = 10f64.powi(e);
            ticks.push(Tick {
                value: decade,
                label: Some(format_decade(e)),
                major: true,
            });
            if e == max_exp {
                break;
            }
            for m in 2..=9 {
                let label = (single_decade && (m == 2 || m == 5))
                    .then(|| format_fixed(f64::from(m) * decade, (-e).max(0) as usize));
                ticks.push(Tick {
                    value: f64::from(m) * decade,
                    label,
                    major: false,
                });
            }
        }
        Axis {
            scale: Scale::Log10 { min_exp, max_exp },
            ticks,
        }
    }

    /// A linear axis from `min..=max` widened outwards to round ticks (1, 2 or 5 × 10ⁿ steps),
    /// with about `target` intervals.
    pub(crate) fn linear(min: f64, max: f64, target: usize) -> Axis {
        let (min, max) = widen_degenerate(min, max);
        let step = nice_step(min, max, target);
        Self::linear_with_step(min, max, step)
    }

    /// A linear axis for angles in degrees: steps of 15, 45, 90 or 180° when the range
    /// allows it (at most 8 intervals), round decimal steps for narrow ranges.
    pub(crate) fn degrees(min: f64, max: f64) -> Axis {
        let (min, max) = widen_degenerate(min, max);
        let span = max - min;
        const STEPS: [f64; 4] = [15.0, 45.0, 90.0, 180.0];
        if span >= 30.0 {
            for step in STEPS {
                let lo = (min / step + 1e-9).floor();
                let hi = (max / step - 1e-9).ceil();
                if hi - lo <= 8.0 {
                    return Self::linear_with_step(min, max, step);
                }
            }
        }
        // Narrower than 30°, or wider than any angle step allows: round decimal steps.
        Self::linear(min, max, 6)
    }

    fn linear_with_step(min: f64, max: f64, step: f64) -> Axis {
        let lo = (min / step + 1e-9).floor();
        let hi = (max / step - 1e-9).ceil().max(lo + 1.0);
        let decimals = decimals_for(step);
        let ticks = (0..=((hi - lo) as i64))
            .map(|i| {
                let mut value = (lo + i as f64) * step;
                if value.abs() < step * 1e-9 {
                    value = 0.0;
                }
                Tick {
                    value,
                    label: Some(format_fixed(value, decimals)),
                    major: true,
                }
            })
            .collect();
        Axis {
            scale: Scale::Linear {
                min: lo * step,
                max: hi * step,
            },
            ticks,
        }
    }
}

/// Gives a zero-width range some width so it can be drawn.
fn widen_degenerate(min: f64, max: f64) -> (f64, f64) {
    if max > min {
        return (min, max);
    }
    let pad = if min == 0.0 { 1.0 } else { min.abs() * 0.1 };
    (min - pad, max + pad)
}

/// The 1, 2 or 5 × 10ⁿ step that divides `min..=max` (widened to its multiples) into the
/// number of intervals closest to `target`; on a tie, the larger step.
fn nice_step(min: f64, max: f64, target: usize) -> f64 {
    let target = target.max(1) as f64;
    let raw = (max - min) / target;
    let raw = if raw.is_finite() && raw > 0.0 {
        raw
    } else {
        1.0
    };
    let magnitude = 10f64.powf(raw.log10().floor());
    let mut best = (f64::INFINITY, magnitude);
    for factor in [1.0, 2.0, 5.0, 10.0] {
        let step = factor * magnitude;
        let intervals = (max / step - 1e-9).ceil() - (min / step + 1e-9).floor();
        let miss = (intervals - target).abs();
        if miss <= best.0 {
            best = (miss, step);
        }
    }
    best.1
}

/// Decimal places needed to write multiples of `step` exactly.
fn decimals_for(step: f64) -> usize {
    let mut decimals = 0;
    while decimals < 12 && (step * 10f64.powi(decimals as i32)).fract().abs() > 1e-6 {
        decimals += 1;
    }
    decimals
}

/// Writes `10^e`: as a plain number (0.001 … 100000) where that is short, else as `1e<e>`.
fn format_decade(e: i32) -> String {
    match e {
        0..=5 => format!("1{}", "0".repeat(e as usize)),
        -4..=-1 => format!("0.{}1", "0".repeat((-e - 1) as usize)),
        _ => format!("1e{e}"),
    }
}

/// Writes `v` with `decimals` places and a typographic minus sign.
pub(crate) fn format_fixed(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().any(|c| c != '0' && c != '.') => format!("\u{2212}{rest}"),
        Some(rest) => rest.to_owned(),
        None => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(axis: &Axis) -> Vec<String> {
        axis.ticks.iter().filter_map(|t| t.label.clone()).collect()
    }

    #[test]
    fn log_axis_labels_whole_decades() {
        let axis = Axis::log_decades(0.3, 250.0);
        assert_eq!(
            axis.scale,
            Scale::Log10 {
                min_exp: -1,
                max_exp: 3
            }
        );
        assert_eq!(labels(&axis), ["0.1", "1", "10", "100", "1000"]);
        // 8 minor ticks in each of the 4 decades.
        assert_eq!(axis.ticks.iter().filter(|t| !t.major).count(), 32);
    }

    #[test]
    fn log_axis_within_one_decade_labels_two_and_five() {
        let axis = Axis::log_decades(12.0, 80.0);
        assert_eq!(labels(&axis), ["10", "20", "50", "100"]);
    }

    #[test]
    fn log_axis_exact_decade_bounds_are_not_widened() {
        let axis = Axis::log_decades(1.0, 100.0);
        assert_eq!(
            axis.scale,
            Scale::Log10 {
                min_exp: 0,
                max_exp: 2
            }
        );
    }

    #[test]
    fn linear_axis_rounds_outwards_to_round_steps() {
        let axis = Axis::linear(-37.2, 4.1, 5);
        assert_eq!(
            labels(&axis),
            [
                "\u{2212}40",
                "\u{2212}30",
                "\u{2212}20",
                "\u{2212}10",
                "0",
                "10"
            ]
        );
        assert_eq!(
            axis.scale,
            Scale::Linear {
                min: -40.0,
                max: 10.0
            }
        );
    }

    #[test]
    fn linear_axis_small_steps_get_decimals() {
        let axis = Axis::linear(0.0, 0.23, 5);
        assert_eq!(
            labels(&axis),
            ["0.00", "0.05", "0.10", "0.15", "0.20", "0.25"]
        );
    }

    #[test]
    fn linear_axis_prefers_the_interval_count_nearest_the_target() {
        // 0..137 in about 6 intervals: steps of 20 (7 intervals), not 50 (3).
        let axis = Axis::linear(0.0, 137.0, 6);
        assert_eq!(
            axis.scale,
            Scale::Linear {
                min: 0.0,
                max: 140.0
            }
        );
        assert_eq!(axis.ticks.len(), 8);
    }

    #[test]
    fn degree_axis_uses_angle_steps() {
        let axis = Axis::degrees(-175.0, 2.0);
        assert_eq!(
            labels(&axis),
            [
                "\u{2212}180",
                "\u{2212}135",
                "\u{2212}90",
                "\u{2212}45",
                "0",
                "45"
            ]
        );
        let wide = Axis::degrees(-270.0, 0.0);
        assert_eq!(
            labels(&wide),
            [
                "\u{2212}270",
                "\u{2212}225",
                "\u{2212}180",
                "\u{2212}135",
                "\u{2212}90",
                "\u{2212}45",
                "0"
            ]
        );
    }

    #[test]
    fn degenerate_range_is_widened() {
        let axis = Axis::linear(3.0, 3.0, 5);
        match axis.scale {
            Scale::Linear { min, max } => assert!(min < 3.0 && max > 3.0),
            Scale::Log10 { .. } => panic!("linear axis expected"),
        }
    }

    #[test]
    fn fraction_rejects_values_off_the_scale() {
        let log = Scale::Log10 {
            min_exp: 0,
            max_exp: 2,
        };
        assert_eq!(log.fraction(10.0), Some(0.5));
        assert_eq!(log.fraction(0.0), None);
        assert_eq!(log.fraction(f64::NAN), None);
        let lin = Scale::Linear { min: 0.0, max: 4.0 };
        assert_eq!(lin.fraction(1.0), Some(0.25));
    }

    #[test]
    fn negative_zero_is_written_as_zero() {
        assert_eq!(format_fixed(-0.0001, 2), "0.00");
        assert_eq!(format_fixed(-1.5, 1), "\u{2212}1.5");
    }
}
