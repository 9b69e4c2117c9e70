//! What the model says the sweep should measure: `sea-model`'s discrete closed-loop force
//! response F_l/F_d of the actuator as the robot file configures it (the loop the daemon runs:
//! sampled at the file's rate, one period of command delay, its filters), at the swept
//! frequencies, plus the design report's curves for the plot (`crate::design`).

use std::f64::consts::TAU;

use sea_config::to_model::ModelActuator;
use sea_config::{ConfigError, RobotConfig};
use sea_model::discrete::DiscreteLoop;
use sea_model::params::Load;
use sea_model::tf::FrequencyResponse;
use serde::Serialize;

use crate::design::{self, Options, report::Curve};

/// The model's response at one frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PredictedPoint {
    /// Hz.
    pub freq_hz: f64,
    /// Re of F_l/F_d.
    pub re: f64,
    /// Im of F_l/F_d.
    pub im: f64,
    /// |F_l/F_d|, dB.
    pub magnitude_db: f64,
    /// ∠F_l/F_d, deg, in (−180°, 180°].
    pub phase_deg: f64,
}

/// The prediction for one actuator of a robot file.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The actuator's name.
    pub actuator: String,
    /// The loop period the file configures, s.
    pub period_s: f64,
    /// Whether the file's load is fixed: the model's F_l/F_d is the load-fixed response
    /// (thesis case 1, figs. 4-12 and 5-17); with another load the measurement differs from
    /// it at low frequencies (fig. 4-17).
    pub load_fixed: bool,
    /// The discrete response at the requested frequencies.
    pub points: Vec<PredictedPoint>,
    /// The discrete response on the design's grid (below Nyquist), for the plot.
    pub discrete_curve: Curve,
    /// The continuous response (with filters) on the design's grid, for the plot.
    pub continuous_curve: Curve,
}

/// The model's discrete F_l/F_d at `frequencies_hz` for actuator `name` of `config`, and
/// the design report's curves. Errors name the file, line and field, as `sea design` does.
pub fn predict(
    config: &RobotConfig,
    name: &str,
    frequencies_hz: &[f64],
) -> Result<Prediction, ConfigError> {
    let designs = design::design_config(
        config,
        &Options {
            actuator: Some(name.to_owned()),
            frequencies_hz: Vec::new(),
        },
    )
    .map_err(|e| {
        e.errors()
            .first()
            .cloned()
            .unwrap_or_else(|| config.error_at("actuator", "the design failed"))
    })?;
    let Some(d) = designs.into_iter().next() else {
        return Err(config.error_at("actuator", format!("no actuator named \"{name}\"")));
    };
    let m = ModelActuator::from_config(config, d.report.index)?;
    let dl =
        DiscreteLoop::new(&m.actuator, &m.controller, &m.filters, m.period_s).map_err(|e| {
            config.error_at(
                &format!("actuator[{}]", m.index),
                format!("the discrete model cannot analyse this actuator: {e}"),
            )
        })?;
    let h = dl.force_response();
    let points = frequencies_hz
        .iter()
        .map(|&f| {
            let v = h.at(TAU * f);
            PredictedPoint {
                freq_hz: f,
                re: v.re,
                im: v.im,
                magnitude_db: 20.0 * v.norm().log10(),
                phase_deg: v.im.atan2(v.re).to_degrees(),
            }
        })
        .collect();
    Ok(Prediction {
        actuator: d.report.actuator,
        period_s: m.period_s,
        load_fixed: matches!(m.load, Load::Fixed),
        points,
        discrete_curve: d.curves.force_discrete,
        continuous_curve: d.curves.force_continuous,
    })
}
