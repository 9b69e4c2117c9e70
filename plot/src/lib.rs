//! # sea-plot
//!
//! **Responsibility:** drawing the plots sead's tools emit (Bode magnitude/phase with
//! overlaid series, time series) to SVG and PNG in pure Rust, with an embedded font so no
//! system font library is needed to build or run.
//!
//! Three figures, each a plain struct with public fields:
//!
//! - [`BodePlot`]: magnitude (dB) over phase (deg) on a shared log-frequency axis (Hz);
//! - [`FrequencyPlot`]: one panel on a log-frequency axis, for magnitude-only curves such as
//!   output impedance (dB re 1 N/m) or the large-force envelope;
//! - [`TimePlot`]: one panel against time (s), for step responses and recorded signals.
//!
//! Each holds named series drawn as a [`Style::Line`], a [`Style::DashedLine`] (e.g. a model
//! prediction, continuous and discrete) or [`Style::Markers`] (measured points), and optional
//! vertical [`Marker`]s with labels (ω_o, ω_c, events). Series take colours in the order given.
//!
//! ```no_run
//! use sea_plot::{BodePlot, BodePoint, BodeSeries, Marker};
//!
//! let model: Vec<BodePoint> = (0..200)
//!     .map(|i| 10f64.powf(i as f64 / 50.0))
//!     .map(|f| BodePoint::from_complex(f, 1.0 / (1.0 - (f / 20.0).powi(2)), 0.5 * f / 20.0))
//!     .collect();
//! let plot = BodePlot {
//!     title: "Closed-loop force response".into(),
//!     series: vec![BodeSeries::line("model", model)],
//!     markers: vec![Marker::new(20.0, "ω_c")],
//!     ..BodePlot::default()
//! };
//! let written = plot.write("results/force_response")?; // force_response.svg and .png
//! assert_eq!(written.skipped_points, 0);
//! # Ok::<(), sea_plot::PlotError>(())
//! ```
//!
//! ## Output
//!
//! The SVG is the description; the PNG is that SVG rasterised (by `resvg`) at the figure's
//! size in px, with text drawn in the embedded DejaVu Sans. The same figure always gives the
//! same SVG bytes and the same PNG bytes. Parent directories of output paths are created.
//!
//! ## Bad data
//!
//! A figure without series, a series without points, or a canvas outside 200–8000 px is an
//! error ([`PlotError`]). Points that cannot be drawn — a non-finite coordinate, or a
//! frequency ≤ 0 on a log axis — are skipped, and lines break there; the count is returned
//! as [`Written::skipped_points`] / [`Rendered::skipped_points`] so callers can report it.
//! If nothing at all is left to draw, that is [`PlotError::NoFinitePoints`].

mod axis;
mod bode;
mod chart;
mod error;
mod font;
mod output;
mod svg;
mod xy;

pub use bode::{BodePlot, BodePoint, BodeSeries, unwrap_phase_deg};
pub use error::PlotError;
pub use output::{Rendered, Written};
pub use xy::{FrequencyPlot, Series, TimePlot};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Style {
    /// A solid line through the points in the order given (a model prediction).
    #[default]
    Line,
    /// A dashed line, to tell a second curve from a solid one (e.g. the discrete-time
    /// prediction beside the continuous one).
    DashedLine,
    /// A marker at each point, unconnected (measured points).
    Markers,
}

/// A labelled vertical line across every panel at `at` (Hz on frequency axes, s on time axes).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Where the line is drawn, in the x axis's unit.
    pub at: f64,
    /// The text written beside the line near the top (may be empty).
    pub label: String,
}

impl Marker {
    /// A marker at `at` with `label`.
    pub fn new(at: f64, label: impl Into<String>) -> Marker {
        Marker {
            at,
            label: label.into(),
        }
    }
}
