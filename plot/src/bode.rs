//! Bode plots: magnitude over phase on a shared log-frequency axis.

use crate::chart::{Figure, Panel, Trace, YTicks};
use crate::output::figure_outputs;
use crate::{Marker, Style};

/// One point of a frequency response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodePoint {
    /// Frequency in Hz.
    pub freq_hz: f64,
    /// Magnitude in dB (20·log10 of the gain).
    pub magnitude_db: f64,
    /// Phase in degrees, drawn as given (see [`unwrap_phase_deg`]).
    pub phase_deg: f64,
}

impl BodePoint {
    /// A point from its frequency (Hz), magnitude (dB) and phase (deg).
    pub fn new(freq_hz: f64, magnitude_db: f64, phase_deg: f64) -> BodePoint {
        BodePoint {
            freq_hz,
            magnitude_db,
            phase_deg,
        }
    }

    /// A point from a complex gain `re + j·im` at `freq_hz`; the phase is in (−180°, 180°].
    pub fn from_complex(freq_hz: f64, re: f64, im: f64) -> BodePoint {
        BodePoint {
            freq_hz,
            magnitude_db: 20.0 * re.hypot(im).log10(),
            phase_deg: im.atan2(re).to_degrees(),
        }
    }
}

/// A named frequency response in a [`BodePlot`].
#[derive(Debug, Clone, PartialEq)]
pub struct BodeSeries {
    /// The legend text.
    pub name: String,
    /// Line, dashed line or markers.
    pub style: Style,
    /// The response, in the order lines are drawn through it.
    pub points: Vec<BodePoint>,
}

impl BodeSeries {
    /// A series drawn as a solid line.
    pub fn line(name: impl Into<String>, points: Vec<BodePoint>) -> BodeSeries {
        BodeSeries {
            name: name.into(),
            style: Style::Line,
            points,
        }
    }

    /// A series drawn as a dashed line.
    pub fn dashed(name: impl Into<String>, points: Vec<BodePoint>) -> BodeSeries {
        BodeSeries {
            name: name.into(),
            style: Style::DashedLine,
            points,
        }
    }

    /// A series drawn as markers.
    pub fn markers(name: impl Into<String>, points: Vec<BodePoint>) -> BodeSeries {
        BodeSeries {
            name: name.into(),
            style: Style::Markers,
            points,
        }
    }
}

/// A Bode plot: magnitude (dB) panel over phase (deg) panel, frequency in Hz on a shared
/// log axis spanning whole decades, one legend for both.
///
/// A point whose magnitude cannot be drawn is skipped in the magnitude panel only, and
/// likewise for phase; each skipped coordinate pair counts once in `skipped_points`.
#[derive(Debug, Clone, PartialEq)]
pub struct BodePlot {
    /// Written above the plot (may be empty).
    pub title: String,
    /// The responses, coloured in this order.
    pub series: Vec<BodeSeries>,
    /// Vertical lines at frequencies in Hz (e.g. ω_o/2π, ω_c/2π).
    pub markers: Vec<Marker>,
    /// The magnitude axis label; default `Magnitude (dB)`.
    pub magnitude_label: String,
    /// The phase axis label; default `Phase (deg)`.
    pub phase_label: String,
    /// Canvas width in px (200–8000); default 960.
    pub width: u32,
    /// Canvas height in px (200–8000); default 760.
    pub height: u32,
}

impl Default for BodePlot {
    fn default() -> BodePlot {
        BodePlot {
            title: String::new(),
            series: Vec::new(),
            markers: Vec::new(),
            magnitude_label: "Magnitude (dB)".to_owned(),
            phase_label: "Phase (deg)".to_owned(),
            width: 960,
            height: 760,
        }
    }
}

impl BodePlot {
    fn figure(&self) -> Figure<'_> {
        let panel = |pick: fn(&BodePoint) -> f64, y_label, y_ticks| Panel {
            y_label,
            y_ticks,
            traces: self
                .series
                .iter()
                .map(|s| Trace {
                    name: &s.name,
                    style: s.style,
                    points: s.points.iter().map(|p| (p.freq_hz, pick(p))).collect(),
                })
                .collect(),
        };
        Figure {
            title: &self.title,
            width: self.width,
            height: self.height,
            x_log: true,
            x_label: "Frequency (Hz)",
            panels: vec![
                panel(|p| p.magnitude_db, &self.magnitude_label, YTicks::Decimal),
                panel(|p| p.phase_deg, &self.phase_label, YTicks::Degrees),
            ],
            markers: &self.markers,
        }
    }
}

figure_outputs!(BodePlot);

/// Removes 360° jumps from a phase sequence in place, so each value differs from the one before
/// by at most 180° (as a measured phase from `atan2` needs before it is drawn as a line).
/// Non-finite values are left as they are and do not break the unwrapping of the rest.
pub fn unwrap_phase_deg(phase_deg: &mut [f64]) {
    let mut previous: Option<f64> = None;
    for value in phase_deg.iter_mut().filter(|v| v.is_finite()) {
        if let Some(prev) = previous {
            *value -= 360.0 * ((*value - prev) / 360.0).round();
        }
        previous = Some(*value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complex_gain_gives_decibels_and_degrees() {
        let p = BodePoint::from_complex(3.0, 0.0, -10.0);
        assert!((p.magnitude_db - 20.0).abs() < 1e-12);
        assert!((p.phase_deg + 90.0).abs() < 1e-12);
    }

    #[test]
    fn unwrapping_removes_wraps_and_keeps_gaps() {
        let mut phase = [-170.0, 175.0, f64::NAN, 160.0, -10.0];
        unwrap_phase_deg(&mut phase);
        assert_eq!(phase[0], -170.0);
        assert_eq!(phase[1], -185.0);
        assert!(phase[2].is_nan());
        assert_eq!(phase[3], -200.0);
        // -10 is 190° above -200: taken as -370.
        assert_eq!(phase[4], -370.0);
    }
}
