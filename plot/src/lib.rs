//! # sea-plot
//!
//! **Responsibility:** drawing the plots sead's tools emit (Bode magnitude/phase with
//! overlaid series, time series) to SVG and PNG in pure Rust, with an embedded font so no
//! system font library is needed to build or run.
