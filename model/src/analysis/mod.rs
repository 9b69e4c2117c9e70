//! Linear analysis: the thesis's closed forms per actuator kind ([`minimal`], [`hydraulic`],
//! [`em`]), the loop assembled from its parts ([`linear`]), frequency-response metrics
//! ([`response`]) and stability ([`stability`]); [`analyze`] puts them together for one
//! actuator the way the design tool reports it.

pub mod em;
pub mod hydraulic;
pub mod linear;
pub mod minimal;
pub mod response;
pub mod stability;

use crate::params::{Actuator, Controller, Load, ParamError};
use crate::tf::{Complex, Tf, TfError};
use std::fmt;

pub use linear::{ContinuousLoop, Filters};
pub use response::{
    Bode, FrequencyGrid, Margins, Peak, bandwidth_3db, bode, margins, resonance_peak,
};
pub use stability::Verdict;

/// Why an analysis has no answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnalysisError {
    /// A parameter is missing, meaningless or out of range.
    Param(ParamError),
    /// A transfer-function operation failed.
    Tf(TfError),
    /// A frequency grid needs 0 < ω_min < ω_max, finite, and at least two points.
    BadGrid,
}

impl fmt::Display for AnalysisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Param(e) => write!(f, "{e}"),
            Self::Tf(e) => write!(f, "{e}"),
            Self::BadGrid => write!(f, "frequency grid needs 0 < min < max, finite, >= 2 points"),
        }
    }
}

impl std::error::Error for AnalysisError {}

impl From<ParamError> for AnalysisError {
    fn from(e: ParamError) -> Self {
        Self::Param(e)
    }
}

impl From<TfError> for AnalysisError {
    fn from(e: TfError) -> Self {
        Self::Tf(e)
    }
}

/// The dimensionless groups of the actuator's kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Groups {
    /// S, κ, L (eq. 3.37).
    VelocitySource(minimal::MinimalGroups),
    /// S, I, V, κ (eq. 4.14) and L.
    Hydraulic(hydraulic::HydraulicGroups),
    /// S, κ, B, Γ (eq. 5.11), B with back-EMF (eq. 5.20) and L.
    Em(em::EmGroups),
}

/// Everything the linear analysis says about one actuator with its controller and load.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// The dimensionless groups.
    pub groups: Groups,
    /// ω_o, rad/s: the large-force (saturation) bandwidth (eqs. 3.21, 4.13, 5.9).
    pub large_force_bandwidth: f64,
    /// ω_c, rad/s: the controlled natural frequency — k_s K K_m (eq. 3.13); ω_o √(κV) for the
    /// hydraulic P-part (eq. 4.17); √(k_s K_p/m_m) (eq. 5.10).
    pub natural_frequency: f64,
    /// m_eq, kg, where the impedance looks like a mass (eqs. 4.21, 5.25).
    pub equivalent_mass: Option<f64>,
    /// b_eq, N·s/m, where it looks like a damper (eqs. 3.25, 4.29).
    pub equivalent_damping: Option<f64>,
    /// The force error the configured static friction leaves, N (eq. 5.28; EM only).
    pub stiction_residual: Option<f64>,
    /// Routh's test of eq. 4.15 (eqs. 4.18–4.19; hydraulic only).
    pub routh: Option<hydraulic::RouthCondition>,
    /// Routh's criterion on the denominator of the thesis's closed form [`Analysis::force`].
    pub closed_form_routh: Verdict,
    /// The thesis's closed-loop force response, load fixed (eqs. 3.12, 4.7, 5.7).
    pub force: Tf,
    /// The thesis's output impedance F_l/x_l, N/m (eqs. 3.22, 4.8, 5.8).
    pub impedance: Tf,
    /// The large-force envelope F_l,max/F_max (eqs. 3.20, 4.12, 5.18).
    pub envelope: Tf,
    /// F_l/F_d with the configured load mass (eqs. 3.31, 4.25, 5.31), if there is one.
    pub load_force: Option<Tf>,
    /// x_l/F_d with the configured load mass (eqs. 3.33, 4.30, 5.33), if there is one.
    pub load_motion: Option<Tf>,
    /// The loop assembled from its parts with the configured filters.
    pub continuous: ContinuousLoop,
    /// −3 dB bandwidth of the filtered continuous force response, rad/s.
    pub bandwidth_3db: Option<f64>,
    /// Its resonance peak.
    pub peak: Option<Peak>,
    /// Margins of the filtered continuous loop gain.
    pub margins: Margins,
    /// Closed-loop poles of the filtered continuous loop.
    pub poles: Vec<Complex<f64>>,
    /// Their verdict.
    pub stability: Verdict,
}

/// Analyses one actuator: closed forms, groups and the metrics of the filtered continuous
/// loop on `grid`.
pub fn analyze(
    actuator: &Actuator,
    controller: &Controller,
    load: &Load,
    filters: &Filters,
    grid: &FrequencyGrid,
) -> Result<Analysis, AnalysisError> {
    load.validate()?;
    let continuous = ContinuousLoop::new(actuator, controller, filters)?;
    let ml = load.mass();
    let mut out = match (actuator, *controller) {
        (Actuator::VelocitySource(p), Controller::P { k }) => {
            let g = minimal::groups(p, k, ml)?;
            Partial {
                groups: Groups::VelocitySource(g),
                large_force_bandwidth: g.omega_o,
                natural_frequency: minimal::natural_frequency(p, k)?,
                equivalent_mass: None,
                equivalent_damping: Some(minimal::equivalent_damping(p, k)?),
                stiction_residual: None,
                routh: None,
                force: minimal::closed_loop(p, k)?,
                impedance: minimal::impedance(p, k)?,
                envelope: minimal::envelope(p)?,
                load_force: ml.map(|m| minimal::load_force(p, k, m)).transpose()?,
                load_motion: ml.map(|m| minimal::load_motion(p, k, m)).transpose()?,
            }
        }
        (Actuator::Hydraulic(p), Controller::PI { k, ki }) => {
            let g = hydraulic::groups(p, k, ki, ml)?;
            Partial {
                groups: Groups::Hydraulic(g),
                large_force_bandwidth: g.omega_o,
                natural_frequency: g.omega_o * (g.kappa * g.valve).sqrt(),
                equivalent_mass: if ki > 0.0 {
                    Some(hydraulic::equivalent_mass(p, k, ki)?)
                } else {
                    None
                },
                equivalent_damping: if ki > 0.0 {
                    None
                } else {
                    Some(hydraulic::equivalent_damping(p, k)?)
                },
                stiction_residual: None,
                routh: Some(hydraulic::routh_condition(&g)?),
                force: hydraulic::closed_loop(p, k, ki)?,
                impedance: hydraulic::impedance(p, k, ki)?,
                envelope: hydraulic::envelope(p)?,
                load_force: ml.map(|m| hydraulic::load_force(p, k, ki, m)).transpose()?,
                load_motion: if ki > 0.0 {
                    ml.map(|m| hydraulic::load_motion(p, k, ki, m))
                        .transpose()?
                } else {
                    None
                },
            }
        }
        (
            Actuator::Em(p),
            Controller::PD {
                kp,
                kd,
                feedforward,
            },
        ) => {
            let g = em::groups(p, kp, kd, ml)?;
            Partial {
                groups: Groups::Em(g),
                large_force_bandwidth: g.omega_o,
                natural_frequency: em::natural_frequency(p, kp)?,
                equivalent_mass: Some(em::equivalent_mass(p, kp)?),
                equivalent_damping: None,
                stiction_residual: Some(em::stiction_residual(p.static_friction, kp)?),
                routh: None,
                force: em::closed_loop(p, kp, kd, feedforward)?,
                impedance: em::impedance(p, kp, kd)?,
                envelope: em::envelope(p)?,
                load_force: ml
                    .map(|m| em::load_force(p, kp, kd, feedforward, m))
                    .transpose()?,
                load_motion: ml
                    .map(|m| em::load_motion(p, kp, kd, feedforward, m))
                    .transpose()?,
            }
        }
        // validate_for in ContinuousLoop::new has refused every other pairing.
        _ => {
            return Err(controller
                .validate_for(actuator)
                .err()
                .map_or(BAD_PAIR, Into::into));
        }
    };
    let force = continuous.force_response()?;
    let (poles, stability) = stability::poles_verdict(&continuous.characteristic()?)?;
    let loop_gain = continuous.loop_gain()?;
    let result = Analysis {
        groups: out.groups,
        large_force_bandwidth: out.large_force_bandwidth,
        natural_frequency: out.natural_frequency,
        equivalent_mass: out.equivalent_mass,
        equivalent_damping: out.equivalent_damping,
        stiction_residual: out.stiction_residual,
        routh: out.routh.take(),
        closed_form_routh: stability::routh(out.force.den()).1,
        force: out.force,
        impedance: out.impedance,
        envelope: out.envelope,
        load_force: out.load_force,
        load_motion: out.load_motion,
        bandwidth_3db: bandwidth_3db(&force, grid),
        peak: resonance_peak(&force, grid),
        margins: margins(&loop_gain, grid),
        continuous,
        poles,
        stability,
    };
    Ok(result)
}

const BAD_PAIR: AnalysisError = AnalysisError::Param(ParamError {
    field: "control.law",
    problem: crate::params::ParamProblem::Inconsistent,
    valid: "\"p\" for velocity_source, \"pi\" for hydraulic, \"pd\" for em",
});

/// The kind-specific part of [`Analysis`].
struct Partial {
    groups: Groups,
    large_force_bandwidth: f64,
    natural_frequency: f64,
    equivalent_mass: Option<f64>,
    equivalent_damping: Option<f64>,
    stiction_residual: Option<f64>,
    routh: Option<hydraulic::RouthCondition>,
    force: Tf,
    impedance: Tf,
    envelope: Tf,
    load_force: Option<Tf>,
    load_motion: Option<Tf>,
}
