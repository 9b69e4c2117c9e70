//! The errors a figure can give.

use std::path::PathBuf;

/// Why a figure could not be drawn or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// The figure has no series.
    NoSeries,
    /// A series has no points at all (most likely a caller bug, so it is not drawn silently).
    EmptySeries {
        /// The series's name.
        name: String,
    },
    /// Every point was skipped as undrawable (non-finite, or frequency ≤ 0).
    NoFinitePoints,
    /// The canvas size is outside 200–8000 px per edge, or too small for its panels.
    InvalidSize {
        /// Requested width in px.
        width: u32,
        /// Requested height in px.
        height: u32,
    },
    /// Writing a file (or creating its directory) failed.
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Rasterising or encoding the PNG failed (a bug in this crate if it ever happens).
    Render(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::NoSeries => write!(f, "plot has no series to draw"),
            PlotError::EmptySeries { name } => write!(f, "series \"{name}\" has no points"),
            PlotError::NoFinitePoints => {
                write!(
                    f,
                    "no drawable points: every value is non-finite or off the axis"
                )
            }
            PlotError::InvalidSize { width, height } => write!(
                f,
                "plot size {width}×{height} px is unusable: each edge must be 200–8000 px"
            ),
            PlotError::Io { path, source } => {
                write!(f, "cannot write {}: {source}", path.display())
            }
            PlotError::Render(why) => write!(f, "cannot render PNG: {why}"),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
