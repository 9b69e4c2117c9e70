//! Past the thesis: the force loop as sead runs it, in discrete time.
//!
//! Once per period T the daemon samples the spring force at SYNC, filters it, computes the
//! control law and sends the command; the drive applies that command at the **next** SYNC
//! (CiA 402 cyclic synchronous modes) and holds it for one period. So the loop is
//!
//! ```text
//! F_d ─▶(+)─▶ C(z) ─▶(+ ff·F_d)─▶ z⁻¹ ─▶ P_zoh(z) ─┬─▶ F_l[k]
//!        ▲−                                        │
//!        └──────────────── H(z) ◀──────────────────┘
//! ```
//!
//! with P_zoh the exact zero-order-hold discretisation of the linear plant (matrix
//! exponential, [`crate::expm::zoh`]), z⁻¹ the one-period command delay, H the sensor
//! low-pass and C the control law. Its frequency response at z = e^{jωT} (ω < π/T) predicts
//! the −3 dB bandwidth, peak and margins the real loop will show.
//!
//! # The discretisation the daemon must implement
//!
//! The filters are sea-control's: first-order lags discretised exactly for the period (pole
//! a = e^{−T/τ}, the continuous filter's response to an input held over the period; exact in
//! the limit T → 0 and stable for every T). With e[k] = F_d[k] − y_f[k]:
//!
//! - sensor low-pass, cutoff ω_f = 2π·`lowpass_hz`: a = e^{−ω_f T}, α = 1 − a,
//!   y_f[k] = y_f[k−1] + α (F_l[k] − y_f[k−1]). H(z) = α / (1 − a z⁻¹).
//! - P (velocity source): u[k] = K e[k].
//! - PI (hydraulic): I[k] = I[k−1] + T e[k]; u[k] = K (e[k] + K_i I[k]).
//!   C(z) = K (1 + K_i T / (1 − z⁻¹)).
//! - PD (EM), derivative of the error (eq. 5.1) filtered at ω_d = 2π·`derivative_filter_hz`:
//!   a = e^{−ω_d T}, d[k] = a d[k−1] + (1 − a)(e[k] − e[k−1]) / T, u[k] = K_p e[k] + K_d d[k]
//!   [+ F_d[k] with feedforward]. With the filter off (0 Hz): d[k] = (e[k] − e[k−1]) / T.
//!
//! The command u[k] computed in cycle k is applied from SYNC k+1 to SYNC k+2.

use crate::analysis::stability::discrete_verdict;
use crate::analysis::{
    AnalysisError, ContinuousLoop, Filters, FrequencyGrid, Margins, Peak, Verdict, bandwidth_3db,
    margins, resonance_peak,
};
use crate::expm::{ExpmError, zoh};
use crate::params::{Actuator, Controller, ParamError, in_range, positive};
use crate::tf::{Complex, FrequencyResponse, Tf, eigenvalues};
use nalgebra::{DMatrix, DVector};
use std::fmt;

/// Why a discrete prediction has no answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DiscreteError {
    /// The continuous analysis failed (bad parameters, …).
    Analysis(AnalysisError),
    /// The matrix exponential failed.
    Expm(ExpmError),
    /// The closed-loop eigenvalue iteration did not converge.
    EigenDidNotConverge,
    /// No loop rate up to the given limit (Hz) meets the requirement.
    NoRateMeetsRequirement {
        /// The largest rate tried, Hz.
        max_rate_hz: f64,
    },
    /// The continuous design itself has no −3 dB bandwidth on the grid to compare against.
    NoContinuousBandwidth,
}

impl fmt::Display for DiscreteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Analysis(e) => write!(f, "{e}"),
            Self::Expm(e) => write!(f, "{e}"),
            Self::EigenDidNotConverge => write!(f, "closed-loop eigenvalues did not converge"),
            Self::NoRateMeetsRequirement { max_rate_hz } => {
                write!(
                    f,
                    "no loop rate up to {max_rate_hz} Hz meets the requirement"
                )
            }
            Self::NoContinuousBandwidth => {
                write!(
                    f,
                    "the continuous design has no -3 dB bandwidth on the grid"
                )
            }
        }
    }
}

impl std::error::Error for DiscreteError {}

impl From<AnalysisError> for DiscreteError {
    fn from(e: AnalysisError) -> Self {
        Self::Analysis(e)
    }
}

impl From<ParamError> for DiscreteError {
    fn from(e: ParamError) -> Self {
        Self::Analysis(AnalysisError::Param(e))
    }
}

impl From<ExpmError> for DiscreteError {
    fn from(e: ExpmError) -> Self {
        Self::Expm(e)
    }
}

/// A single-input single-output discrete state-space system
/// x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k].
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteSs {
    /// A (n × n).
    pub a: DMatrix<f64>,
    /// B (n).
    pub b: DVector<f64>,
    /// C (n).
    pub c: DVector<f64>,
    /// D.
    pub d: f64,
}

impl DiscreteSs {
    /// A static gain (no states).
    pub fn gain(d: f64) -> Self {
        Self {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d,
        }
    }

    /// The number of states.
    pub fn order(&self) -> usize {
        self.b.len()
    }

    /// C (zI − A)⁻¹ B + D; infinite at a pole.
    pub fn eval(&self, z: Complex<f64>) -> Complex<f64> {
        let n = self.order();
        if n == 0 {
            return Complex::new(self.d, 0.0);
        }
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let diag = if i == j { z } else { Complex::new(0.0, 0.0) };
            diag - Complex::new(self.a[(i, j)], 0.0)
        });
        let rhs = DVector::<Complex<f64>>::from_fn(n, |i, _| Complex::new(self.b[i], 0.0));
        match m.lu().solve(&rhs) {
            Some(x) => {
                let mut y = Complex::new(self.d, 0.0);
                for i in 0..n {
                    y += x[i] * self.c[i];
                }
                y
            }
            None => Complex::new(f64::INFINITY, 0.0),
        }
    }
}

/// The continuous linear plant ẋ = A x + B u, F_l = C x with the load fixed, per kind (the
/// same plant as [`ContinuousLoop`]'s P(s): eqs. 3.9, 4.5 (+ the optional valve pair), 5.6).
fn plant_state_space(actuator: &Actuator) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let ks = actuator.spring().nominal_stiffness();
    match actuator {
        Actuator::VelocitySource(p) => (
            DMatrix::zeros(1, 1),
            DVector::from_element(1, p.motor_gain),
            DVector::from_element(1, ks),
        ),
        Actuator::Hydraulic(p) => {
            // x = [x_p, q] (+ [w, ẇ] of the valve pair driven by i).
            let n = if p.valve_second_order.is_some() { 4 } else { 2 };
            let mut a = DMatrix::zeros(n, n);
            let mut b = DVector::zeros(n);
            let tau = p.valve_time_constant;
            a[(0, 1)] = 1.0 / p.piston_area;
            a[(1, 1)] = -1.0 / tau;
            if let Some(v) = p.valve_second_order {
                let w = v.natural_frequency;
                a[(1, 2)] = p.valve_flow_gain / tau;
                a[(2, 3)] = 1.0;
                a[(3, 2)] = -w * w;
                a[(3, 3)] = -2.0 * v.damping_ratio * w;
                b[3] = w * w;
            } else {
                b[1] = p.valve_flow_gain / tau;
            }
            let mut c = DVector::zeros(n);
            c[0] = ks;
            (a, b, c)
        }
        Actuator::Em(p) => {
            let a = DMatrix::from_row_slice(
                2,
                2,
                &[0.0, 1.0, -ks / p.motor_mass, -p.damping / p.motor_mass],
            );
            let b = DVector::from_column_slice(&[0.0, 1.0 / p.motor_mass]);
            let c = DVector::from_column_slice(&[ks, 0.0]);
            (a, b, c)
        }
    }
}

/// The daemon's control law and filters in discrete time (see the module documentation).
fn controller_state_space(controller: &Controller, filters: &Filters, period: f64) -> DiscreteSs {
    let t = period;
    match *controller {
        Controller::P { k } => DiscreteSs::gain(k),
        Controller::PI { k, ki } => {
            if ki == 0.0 {
                DiscreteSs::gain(k)
            } else {
                DiscreteSs {
                    a: DMatrix::from_element(1, 1, 1.0),
                    b: DVector::from_element(1, t),
                    c: DVector::from_element(1, k * ki),
                    d: k * (1.0 + ki * t),
                }
            }
        }
        Controller::PD { kp, kd, .. } => {
            let wd = filters.derivative_filter_hz * std::f64::consts::TAU;
            if wd > 0.0 {
                // sea-control's FilteredDerivative: pole e^(−ω_d T), gain (1 − pole)/T.
                let beta = (-wd * t).exp();
                let g = (1.0 - beta) / t;
                DiscreteSs {
                    a: DMatrix::from_row_slice(2, 2, &[beta, -g, 0.0, 0.0]),
                    b: DVector::from_column_slice(&[g, 1.0]),
                    c: DVector::from_column_slice(&[kd * beta, -kd * g]),
                    d: kp + kd * g,
                }
            } else {
                DiscreteSs {
                    a: DMatrix::zeros(1, 1),
                    b: DVector::from_element(1, 1.0),
                    c: DVector::from_element(1, -kd / t),
                    d: kp + kd / t,
                }
            }
        }
    }
}

fn sensor_state_space(filters: &Filters, period: f64) -> DiscreteSs {
    let wf = filters.sensor_lowpass_hz * std::f64::consts::TAU;
    if wf > 0.0 {
        // sea-control's LowPass: pole e^(−ω_f T).
        let alpha = 1.0 - (-wf * period).exp();
        DiscreteSs {
            a: DMatrix::from_element(1, 1, 1.0 - alpha),
            b: DVector::from_element(1, alpha),
            c: DVector::from_element(1, 1.0 - alpha),
            d: alpha,
        }
    } else {
        DiscreteSs::gain(1.0)
    }
}

/// The sampled force loop of one actuator at one period.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteLoop {
    /// T, s.
    pub period: f64,
    /// P_zoh: held command → sampled spring force.
    pub plant: DiscreteSs,
    /// H: the sensor low-pass.
    pub sensor: DiscreteSs,
    /// C: the control law on the force error.
    pub controller: DiscreteSs,
    /// The feedforward gain on F_d.
    pub feedforward: f64,
    /// F_d → F_l, the closed loop assembled in one state space (plant, delay, controller,
    /// sensor), for the force response and the poles.
    pub closed_loop: DiscreteSs,
    /// Z_p(s), the continuous plant's open-loop force per load motion (N/m), for the sampled
    /// output impedance.
    pub plant_impedance: Tf,
}

impl DiscreteLoop {
    /// Discretises the loop at period `period` (s, 1e-6 to 1).
    pub fn new(
        actuator: &Actuator,
        controller: &Controller,
        filters: &Filters,
        period: f64,
    ) -> Result<Self, DiscreteError> {
        // Validates actuator, controller pairing and filters.
        let cont = ContinuousLoop::new(actuator, controller, filters)?;
        in_range(
            "rt.period",
            period,
            1e-6,
            1.0,
            "1 µs to 1 s (1 Hz to 1 MHz)",
        )?;
        let (a, b, c) = plant_state_space(actuator);
        let bm = DMatrix::from_column_slice(b.len(), 1, b.as_slice());
        let (phi, gamma) = zoh(&a, &bm, period)?;
        let plant = DiscreteSs {
            a: phi,
            b: gamma.column(0).into_owned(),
            c,
            d: 0.0,
        };
        let ctrl = controller_state_space(controller, filters, period);
        let sensor = sensor_state_space(filters, period);
        let closed_loop = assemble(&plant, &ctrl, &sensor, cont.feedforward);
        Ok(Self {
            period,
            plant,
            sensor,
            controller: ctrl,
            feedforward: cont.feedforward,
            closed_loop,
            plant_impedance: cont.plant_impedance()?,
        })
    }

    /// z = e^{jωT}.
    fn z(&self, w: f64) -> Complex<f64> {
        Complex::from_polar(1.0, w * self.period)
    }

    /// The Nyquist frequency π/T, rad/s.
    pub fn nyquist(&self) -> f64 {
        std::f64::consts::PI / self.period
    }

    /// The closed-loop poles (eigenvalues of the assembled state matrix).
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, DiscreteError> {
        eigenvalues(self.closed_loop.a.clone()).map_err(|_| DiscreteError::EigenDidNotConverge)
    }

    /// Stable when every pole is inside the unit circle.
    pub fn stability(&self) -> Result<Verdict, DiscreteError> {
        Ok(discrete_verdict(&self.poles()?, 1e-12))
    }

    /// The sampled force response F_l/F_d at z = e^{jωT}.
    pub fn force_response(&self) -> DiscreteForce<'_> {
        DiscreteForce(self)
    }

    /// The loop transfer function L = C H z⁻¹ P at z = e^{jωT}.
    pub fn loop_gain(&self) -> DiscreteLoopGain<'_> {
        DiscreteLoopGain(self)
    }

    /// The sampled output impedance F_l[k]/x_l(kT) for a sinusoidal load motion x_l(t) at ω:
    /// Z_d(ω) = −Z_p(jω) / (1 + L(e^{jωT})). (With the command held, the sampled steady state
    /// of the plant's response to x_l is exactly the continuous −Z_p(jω) x_l(kT); the loop then
    /// acts on the samples.)
    pub fn impedance(&self) -> DiscreteImpedance<'_> {
        DiscreteImpedance(self)
    }

    /// The sampled force response F_l/F_d with a free mass `mass` (kg, > 0) as the load:
    /// F_l = G F_d + Z_d x_l ([`Self::force_response`], [`Self::impedance`]) with the mass
    /// pushed by the spring force, m_l s² x_l = F_l (Z_d's x_l is positive the way F_l pushes:
    /// at low frequency Z_d ≈ −m_eq s² = +m_eq ω², the load dragging the equivalent mass),
    /// so F_l/F_d = G / (1 + Z_d/(m_l ω²)): the thesis's case 3 (eqs. 4.24–4.27, 5.30) as the
    /// sampled loop runs it. Steady-state sinusoids; the mass's response to the hold's
    /// ripple (images near multiples of 1/T, filtered by spring and mass) is neglected.
    pub fn free_mass_force(&self, mass: f64) -> Result<DiscreteFreeMassForce<'_>, ParamError> {
        Ok(DiscreteFreeMassForce {
            lp: self,
            mass: positive("load.mass", mass, "> 0 kg")?,
        })
    }
}

/// The sampled output impedance as a [`FrequencyResponse`] (ω in rad/s, N/m).
#[derive(Debug, Clone, Copy)]
pub struct DiscreteImpedance<'a>(&'a DiscreteLoop);

impl FrequencyResponse for DiscreteImpedance<'_> {
    fn at(&self, w: f64) -> Complex<f64> {
        let l = self.0.loop_gain().at(w);
        -self.0.plant_impedance.at(w) / (l + 1.0)
    }
}

/// The sampled force response with a free-mass load as a [`FrequencyResponse`] (ω in rad/s,
/// ω > 0; see [`DiscreteLoop::free_mass_force`]).
#[derive(Debug, Clone, Copy)]
pub struct DiscreteFreeMassForce<'a> {
    lp: &'a DiscreteLoop,
    mass: f64,
}

impl FrequencyResponse for DiscreteFreeMassForce<'_> {
    fn at(&self, w: f64) -> Complex<f64> {
        let g = self.lp.force_response().at(w);
        let z = self.lp.impedance().at(w);
        g / (1.0 + z / (self.mass * w * w))
    }
}

/// The discrete closed-loop force response as a [`FrequencyResponse`] (ω in rad/s).
#[derive(Debug, Clone, Copy)]
pub struct DiscreteForce<'a>(&'a DiscreteLoop);

impl FrequencyResponse for DiscreteForce<'_> {
    fn at(&self, w: f64) -> Complex<f64> {
        self.0.closed_loop.eval(self.0.z(w))
    }
}

/// The discrete loop transfer function as a [`FrequencyResponse`] (ω in rad/s).
#[derive(Debug, Clone, Copy)]
pub struct DiscreteLoopGain<'a>(&'a DiscreteLoop);

impl FrequencyResponse for DiscreteLoopGain<'_> {
    fn at(&self, w: f64) -> Complex<f64> {
        let l = self.0;
        let z = l.z(w);
        l.controller.eval(z) * l.sensor.eval(z) * l.plant.eval(z) / z
    }
}

/// The closed loop of the module diagram in one state space:
/// X = [x_p, d, x_c, x_h], y = C_p x_p, d the command applied in the current period.
fn assemble(p: &DiscreteSs, c: &DiscreteSs, h: &DiscreteSs, ff: f64) -> DiscreteSs {
    let (np, nc, nh) = (p.order(), c.order(), h.order());
    let n = np + 1 + nc + nh;
    let (id, ic, ih) = (np, np + 1, np + 1 + nc);
    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    let mut cc = DVector::zeros(n);
    for i in 0..np {
        for j in 0..np {
            a[(i, j)] = p.a[(i, j)];
        }
        a[(i, id)] = p.b[i];
        cc[i] = p.c[i];
    }
    // d' = C_c x_c + D_c (r − C_h x_h − D_h C_p x_p) + ff r.
    for j in 0..np {
        a[(id, j)] = -c.d * h.d * p.c[j];
    }
    for j in 0..nc {
        a[(id, ic + j)] = c.c[j];
    }
    for j in 0..nh {
        a[(id, ih + j)] = -c.d * h.c[j];
    }
    b[id] = c.d + ff;
    // x_c' = A_c x_c + B_c (r − C_h x_h − D_h C_p x_p).
    for i in 0..nc {
        for j in 0..np {
            a[(ic + i, j)] = -c.b[i] * h.d * p.c[j];
        }
        for j in 0..nc {
            a[(ic + i, ic + j)] = c.a[(i, j)];
        }
        for j in 0..nh {
            a[(ic + i, ih + j)] = -c.b[i] * h.c[j];
        }
        b[ic + i] = c.b[i];
    }
    // x_h' = A_h x_h + B_h C_p x_p.
    for i in 0..nh {
        for j in 0..np {
            a[(ih + i, j)] = h.b[i] * p.c[j];
        }
        for j in 0..nh {
            a[(ih + i, ih + j)] = h.a[(i, j)];
        }
    }
    DiscreteSs {
        a,
        b,
        c: cc,
        d: 0.0,
    }
}

/// What the discrete loop is predicted to show.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscretePrediction {
    /// T, s.
    pub period: f64,
    /// −3 dB bandwidth of the sampled force response, rad/s (below Nyquist).
    pub bandwidth_3db: Option<f64>,
    /// Its resonance peak.
    pub peak: Option<Peak>,
    /// Margins of the discrete loop gain (delay and hold included).
    pub margins: Margins,
    /// Closed-loop stability.
    pub stability: Verdict,
}

/// Predicts the sampled loop's bandwidth, peak, margins and stability at `period` on the part
/// of `grid` below the Nyquist frequency.
pub fn predict(
    actuator: &Actuator,
    controller: &Controller,
    filters: &Filters,
    period: f64,
    grid: &FrequencyGrid,
) -> Result<DiscretePrediction, DiscreteError> {
    let l = DiscreteLoop::new(actuator, controller, filters, period)?;
    let g = grid.below(l.nyquist());
    let stability = l.stability()?;
    let (bw, peak, m) = if g.omegas().len() >= 2 {
        (
            bandwidth_3db(&l.force_response(), &g),
            resonance_peak(&l.force_response(), &g),
            margins(&l.loop_gain(), &g),
        )
    } else {
        (None, None, margins(&l.loop_gain(), &g))
    };
    Ok(DiscretePrediction {
        period,
        bandwidth_3db: bw,
        peak,
        margins: m,
        stability,
    })
}

/// How close the sampled loop must stay to the continuous design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateRequirement {
    /// Largest relative change of the −3 dB bandwidth, e.g. 0.05 for 5 %.
    pub max_bandwidth_change: f64,
    /// Largest loss of phase margin against the continuous design, degrees.
    pub max_phase_margin_loss_deg: f64,
}

/// The loop rate a requirement needs, with the predictions at that rate.
#[derive(Debug, Clone, PartialEq)]
pub struct RateAdvice {
    /// The smallest loop rate found that meets the requirement, Hz (to 0.5 %).
    pub rate_hz: f64,
    /// The continuous design's −3 dB bandwidth, rad/s.
    pub continuous_bandwidth: f64,
    /// The continuous design's phase margin, degrees (`None` without a gain crossover).
    pub continuous_phase_margin_deg: Option<f64>,
    /// The discrete prediction at `rate_hz`.
    pub prediction: DiscretePrediction,
}

/// The smallest loop rate (Hz, up to `max_rate_hz`) at which the discrete loop is stable, keeps
/// its −3 dB bandwidth within `max_bandwidth_change` of the continuous design's and loses at
/// most `max_phase_margin_loss_deg` of phase margin. Search: doubling from 10 Hz until the
/// requirement is met, then bisection in log(rate) between the last failing and the first
/// passing rate (so it assumes that a rate that passes is not followed by a higher one that
/// fails, which holds when the loss is dominated by the delay and hold, ~1.5 T of phase lag).
pub fn required_loop_rate(
    actuator: &Actuator,
    controller: &Controller,
    filters: &Filters,
    requirement: &RateRequirement,
    grid: &FrequencyGrid,
    max_rate_hz: f64,
) -> Result<RateAdvice, DiscreteError> {
    positive(
        "max_bandwidth_change",
        requirement.max_bandwidth_change,
        "> 0 (a fraction)",
    )?;
    positive(
        "max_phase_margin_loss_deg",
        requirement.max_phase_margin_loss_deg,
        "> 0 degrees",
    )?;
    positive("max_rate_hz", max_rate_hz, "> 0 Hz")?;
    let cont = ContinuousLoop::new(actuator, controller, filters)?;
    let bw_c =
        bandwidth_3db(&cont.force_response()?, grid).ok_or(DiscreteError::NoContinuousBandwidth)?;
    let pm_c = margins(&cont.loop_gain()?, grid).phase_margin_deg;
    let passes = |rate: f64| -> Result<Option<DiscretePrediction>, DiscreteError> {
        let p = predict(actuator, controller, filters, 1.0 / rate, grid)?;
        let bw_ok = p
            .bandwidth_3db
            .is_some_and(|bw| ((bw - bw_c) / bw_c).abs() <= requirement.max_bandwidth_change);
        let pm_ok = match (pm_c, p.margins.phase_margin_deg) {
            (Some(c), Some(d)) => d >= c - requirement.max_phase_margin_loss_deg,
            (Some(_), None) => false,
            (None, _) => true,
        };
        Ok((p.stability.is_stable() && bw_ok && pm_ok).then_some(p))
    };
    let mut low = 10.0_f64;
    let mut found = passes(low)?.map(|p| (low, p));
    let mut high = low;
    while found.is_none() {
        low = high;
        high *= 2.0;
        if high > max_rate_hz * 2.0 {
            return Err(DiscreteError::NoRateMeetsRequirement { max_rate_hz });
        }
        let rate = high.min(max_rate_hz);
        found = passes(rate)?.map(|p| (rate, p));
        if found.is_none() && rate >= max_rate_hz {
            return Err(DiscreteError::NoRateMeetsRequirement { max_rate_hz });
        }
        high = rate;
    }
    let (mut best, mut best_pred) =
        found.ok_or(DiscreteError::NoRateMeetsRequirement { max_rate_hz })?;
    if best > 10.0 {
        while best / low > 1.005 {
            let mid = (low * best).sqrt();
            match passes(mid)? {
                Some(p) => {
                    best = mid;
                    best_pred = p;
                }
                None => low = mid,
            }
        }
    }
    Ok(RateAdvice {
        rate_hz: best,
        continuous_bandwidth: bw_c,
        continuous_phase_margin_deg: pm_c,
        prediction: best_pred,
    })
}
