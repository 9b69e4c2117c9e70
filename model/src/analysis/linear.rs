//! The continuous force loop assembled from its parts — plant, sensor low-pass, controller
//! with filtered derivative, feedforward — rather than from a closed form. With the filters
//! off it reproduces the thesis's closed forms (eqs. 3.12, 3.22, 4.7, 4.8, 5.7, 5.8: tested in
//! `tests/thesis.rs`); with them on it is the continuous reference the discrete prediction
//! ([`crate::discrete`]) converges to. It also carries what the closed forms leave out: the
//! hydraulic valve's optional second-order pole pair.

use super::AnalysisError;
use crate::params::{Actuator, Controller, ParamError, ParamProblem, non_negative};
use crate::tf::{Poly, Tf};

/// The signal filters of the loop, as the daemon configures them (0 Hz = off).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Filters {
    /// First-order low-pass on the force estimate, cutoff in Hz (`sensor.lowpass_hz`); 0 = off.
    pub sensor_lowpass_hz: f64,
    /// First-order roll-off of the PD derivative, Hz (`control.derivative_filter_hz`):
    /// K_d s becomes K_d s ω_d/(s + ω_d); 0 = an unfiltered derivative.
    pub derivative_filter_hz: f64,
}

impl Filters {
    /// Checks both cutoffs (finite, ≥ 0).
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative(
            "sensor.lowpass_hz",
            self.sensor_lowpass_hz,
            ">= 0 Hz (0 = off)",
        )?;
        non_negative(
            "control.derivative_filter_hz",
            self.derivative_filter_hz,
            ">= 0 Hz (0 = off)",
        )?;
        Ok(())
    }
}

/// The pieces of the continuous loop and the transfer functions they make.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousLoop {
    /// P(s) = F_l/u, load fixed: u is the velocity command (m/s), valve current (A) or motor
    /// force (N) (eqs. 3.9, 4.5, 5.6).
    pub plant: Tf,
    /// The numerator of Z_p(s) = num / den(P): the plant's open-loop force per load motion,
    /// F_l = P u − Z_p x_l, N/m (k_s for the velocity source and the piston, eq. 5.4 for EM).
    pub plant_impedance_num: Poly,
    /// C(s) on the force error (eqs. 3.4, 4.4, 5.1, with the derivative filter).
    pub controller: Tf,
    /// H(s): the sensor low-pass (1 when off).
    pub sensor: Tf,
    /// The feedforward gain on F_d (1 for PD with feedforward, else 0).
    pub feedforward: f64,
}

impl ContinuousLoop {
    /// Builds the loop for an actuator, its controller and the filters.
    pub fn new(
        actuator: &Actuator,
        controller: &Controller,
        filters: &Filters,
    ) -> Result<Self, AnalysisError> {
        actuator.validate()?;
        controller.validate_for(actuator)?;
        filters.validate()?;
        let ks = actuator.spring().nominal_stiffness();
        let (plant, plant_impedance_num) = match actuator {
            Actuator::VelocitySource(p) => (
                Tf::from_coeffs(&[ks * p.motor_gain], &[0.0, 1.0])?,
                Poly::new(&[0.0, ks]),
            ),
            Actuator::Hydraulic(p) => {
                let mut den =
                    Poly::new(&[0.0, p.piston_area, p.piston_area * p.valve_time_constant]);
                let mut num = Poly::constant(ks * p.valve_flow_gain);
                if let Some(v) = p.valve_second_order {
                    let w = v.natural_frequency;
                    den = den.mul(&Poly::new(&[w * w, 2.0 * v.damping_ratio * w, 1.0]));
                    num = num.scale(w * w);
                }
                let zp = den.scale(ks);
                (Tf::new(num, den)?, zp)
            }
            Actuator::Em(p) => {
                let den = Poly::new(&[1.0, p.damping / ks, p.motor_mass / ks]);
                (
                    Tf::new(Poly::constant(1.0), den)?,
                    Poly::new(&[0.0, p.damping, p.motor_mass]),
                )
            }
        };
        let wd = filters.derivative_filter_hz * std::f64::consts::TAU;
        let (controller, feedforward) = match *controller {
            Controller::P { k } => (Tf::gain(k), 0.0),
            // K_i = 0 is the P-only law (eqs. 4.22–4.23): no integrator pole to cancel.
            Controller::PI { k, ki: 0.0 } => (Tf::from_coeffs(&[k], &[1.0])?, 0.0),
            Controller::PI { k, ki } => (Tf::from_coeffs(&[k * ki, k], &[0.0, 1.0])?, 0.0),
            Controller::PD {
                kp,
                kd,
                feedforward,
            } => {
                let c = if wd > 0.0 {
                    // K_p + K_d ω_d s/(s + ω_d) = (K_p ω_d + (K_p + K_d ω_d) s)/(s + ω_d).
                    Tf::from_coeffs(&[kp * wd, kp + kd * wd], &[wd, 1.0])?
                } else {
                    Tf::from_coeffs(&[kp, kd], &[1.0])?
                };
                (c, if feedforward { 1.0 } else { 0.0 })
            }
        };
        let wf = filters.sensor_lowpass_hz * std::f64::consts::TAU;
        let sensor = if wf > 0.0 {
            Tf::from_coeffs(&[wf], &[wf, 1.0])?
        } else {
            Tf::gain(1.0)
        };
        Ok(Self {
            plant,
            plant_impedance_num,
            controller,
            sensor,
            feedforward,
        })
    }

    /// L(s) = C(s) H(s) P(s): the loop transfer function whose margins are the loop's.
    pub fn loop_gain(&self) -> Result<Tf, AnalysisError> {
        Ok(self.controller.series(&self.sensor)?.series(&self.plant)?)
    }

    /// F_l/F_d = P (C + ff) / (1 + C H P), load fixed:
    /// (n_C + ff d_C) n_P d_H / (d_C d_H d_P + n_C n_H n_P).
    pub fn force_response(&self) -> Result<Tf, AnalysisError> {
        let (c, h, p) = (&self.controller, &self.sensor, &self.plant);
        let num = c
            .num()
            .add(&c.den().scale(self.feedforward))
            .mul(p.num())
            .mul(h.den());
        Ok(Tf::new(num, self.characteristic()?)?)
    }

    /// F_l/x_l = −Z_p / (1 + C H P), desired force fixed: the output impedance, N/m,
    /// −n_Z d_C d_H / (d_C d_H d_P + n_C n_H n_P).
    pub fn impedance(&self) -> Result<Tf, AnalysisError> {
        let (c, h) = (&self.controller, &self.sensor);
        let num = self
            .plant_impedance_num
            .mul(c.den())
            .mul(h.den())
            .scale(-1.0);
        Ok(Tf::new(num, self.characteristic()?)?)
    }

    /// Z_p(s) = F_l/x_l of the open-loop plant (no control), N/m.
    pub fn plant_impedance(&self) -> Result<Tf, AnalysisError> {
        Ok(Tf::new(
            self.plant_impedance_num.clone(),
            self.plant.den().clone(),
        )?)
    }

    /// The closed-loop characteristic polynomial d_C d_H d_P + n_C n_H n_P.
    pub fn characteristic(&self) -> Result<Poly, AnalysisError> {
        let (c, h, pl) = (&self.controller, &self.sensor, &self.plant);
        let p = c
            .den()
            .mul(h.den())
            .mul(pl.den())
            .add(&c.num().mul(h.num()).mul(pl.num()));
        if p.is_zero() {
            return Err(ParamError {
                field: "control",
                problem: ParamProblem::Inconsistent,
                valid: "gains that leave a closed loop",
            }
            .into());
        }
        Ok(p)
    }
}
