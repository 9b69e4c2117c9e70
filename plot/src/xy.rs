//! Single-panel plots: y against log frequency, or against time.

use crate::chart::{Figure, Panel, Trace, YTicks};
use crate::output::figure_outputs;
use crate::{Marker, Style};

/// A named series of (x, y) points for a [`FrequencyPlot`] (x in Hz) or a [`TimePlot`]
/// (x in s).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend text.
    pub name: String,
    /// Line, dashed line or markers.
    pub style: Style,
    /// The points, in the order lines are drawn through them.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series drawn as a solid line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            style: Style::Line,
            points,
        }
    }

    /// A series drawn as a dashed line.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            style: Style::DashedLine,
            points,
        }
    }

    /// A series drawn as markers.
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            style: Style::Markers,
            points,
        }
    }
}

fn single_panel<'a>(
    title: &'a str,
    (width, height): (u32, u32),
    x_log: bool,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
    markers: &'a [Marker],
) -> Figure<'a> {
    let traces = series
        .iter()
        .map(|s| Trace {
            name: &s.name,
            style: s.style,
            points: s.points.clone(),
        })
        .collect();
    Figure {
        title,
        width,
        height,
        x_log,
        x_label,
        panels: vec![Panel {
            y_label,
            y_ticks: YTicks::Decimal,
            traces,
        }],
        markers,
    }
}

/// One panel against frequency in Hz on a log axis spanning whole decades: magnitude-only
/// curves such as output impedance (dB re 1 N/m) or the large-force envelope.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyPlot {
    /// Written above the plot (may be empty).
    pub title: String,
    /// The y axis label with its unit, e.g. `Impedance (dB re 1 N/m)`.
    pub y_label: String,
    /// The series, coloured in this order; x is frequency in Hz.
    pub series: Vec<Series>,
    /// Vertical lines at frequencies in Hz.
    pub markers: Vec<Marker>,
    /// Canvas width in px (200–8000); default 960.
    pub width: u32,
    /// Canvas height in px (200–8000); default 560.
    pub height: u32,
}

impl Default for FrequencyPlot {
    fn default() -> FrequencyPlot {
        FrequencyPlot {
            title: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            markers: Vec::new(),
            width: 960,
            height: 560,
        }
    }
}

impl FrequencyPlot {
    fn figure(&self) -> Figure<'_> {
        let size = (self.width, self.height);
        single_panel(
            &self.title,
            size,
            true,
            "Frequency (Hz)",
            &self.y_label,
            &self.series,
            &self.markers,
        )
    }
}

figure_outputs!(FrequencyPlot);

/// One panel against time in s on a linear axis: step responses, recorded signals.
#[derive(Debug, Clone, PartialEq)]
pub struct TimePlot {
    /// Written above the plot (may be empty).
    pub title: String,
    /// The y axis label with its unit, e.g. `Force (N)`.
    pub y_label: String,
    /// The series, coloured in this order; x is time in s.
    pub series: Vec<Series>,
    /// Vertical lines at times in s (events).
    pub markers: Vec<Marker>,
    /// Canvas width in px (200–8000); default 960.
    pub width: u32,
    /// Canvas height in px (200–8000); default 560.
    pub height: u32,
}

impl Default for TimePlot {
    fn default() -> TimePlot {
        TimePlot {
            title: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            markers: Vec::new(),
            width: 960,
            height: 560,
        }
    }
}

impl TimePlot {
    fn figure(&self) -> Figure<'_> {
        let size = (self.width, self.height);
        single_panel(
            &self.title,
            size,
            false,
            "Time (s)",
            &self.y_label,
            &self.series,
            &self.markers,
        )
    }
}

figure_outputs!(TimePlot);
