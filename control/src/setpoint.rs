//! Setpoints: a plain force, or the impedance mode of DESIGN.md §4 evaluated every cycle
//! from the newest setpoint and the current load state (no transport delay).

use crate::error::ConfigError;
use crate::interval::Interval;

/// The impedance setpoint: `F_d = force_ff + kp·(position − x) + kd·(velocity − v)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceSetpoint {
    /// Feedforward force, N.
    pub force_ff: f64,
    /// Stiffness, N/m.
    pub kp: f64,
    /// Damping, N·s/m.
    pub kd: f64,
    /// Desired load position, m.
    pub position: f64,
    /// Desired load velocity, m/s.
    pub velocity: f64,
}

/// What a client asks an actuator to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Track a force, N.
    Force(f64),
    /// Behave as a spring–damper around a trajectory.
    Impedance(ImpedanceSetpoint),
}

/// The ranges a setpoint must respect (per actuator, from the configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointBounds {
    /// Allowed force or feedforward force, N.
    pub force: Interval,
    /// Allowed impedance stiffness `kp`, N/m.
    pub kp: Interval,
    /// Allowed impedance damping `kd`, N·s/m.
    pub kd: Interval,
    /// Allowed desired position, m.
    pub position: Interval,
    /// Allowed desired velocity, m/s.
    pub velocity: Interval,
}

impl Setpoint {
    /// Checks every field for finiteness and range; a refused setpoint is never applied.
    pub fn validate(&self, bounds: &SetpointBounds) -> Result<(), ConfigError> {
        match self {
            Self::Force(f) => bounds.force.check("force", *f).map(|_| ()),
            Self::Impedance(s) => {
                bounds.force.check("force_ff", s.force_ff)?;
                bounds.kp.check("kp", s.kp)?;
                bounds.kd.check("kd", s.kd)?;
                bounds.position.check("position", s.position)?;
                bounds.velocity.check("velocity", s.velocity)?;
                Ok(())
            }
        }
    }

    /// The desired force `F_d` for the load at `position` (m) moving at `velocity` (m/s).
    #[inline]
    pub fn desired_force(&self, position: f64, velocity: f64) -> f64 {
        match self {
            Self::Force(f) => *f,
            Self::Impedance(s) => {
                s.force_ff + s.kp * (s.position - position) + s.kd * (s.velocity - velocity)
            }
        }
    }
}

/// The load position from the motor position and the spring deflection, eq. 3.2
/// (`x_s = x_a − x_l`, so `x_l = x_a − x_s`), m; the impedance mode's `x`.
#[inline]
pub fn load_position(motor_position: f64, deflection: f64) -> f64 {
    motor_position - deflection
}
