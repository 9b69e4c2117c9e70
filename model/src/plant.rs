//! The plants of thesis ch. 3–5 as continuous state-space models with their nonlinearities,
//! coupled to a load, and their linearisation at rest.
//!
//! One state layout serves every kind (unused entries stay zero):
//!
//! | state | meaning | kinds |
//! |---|---|---|
//! | `motor_position` | x_m, m (the piston position x_p for the hydraulic kind) | all |
//! | `motor_velocity` | v_m, m/s | EM (a state); the others' velocity is algebraic |
//! | `valve_flow` | q₁, m³/s: the first-order valve output K_v i/(τ_v s + 1) (eq. 4.1) | hydraulic |
//! | `valve_pair_flow`, `valve_pair_rate` | q₂, q̇₂: the optional second-order pole pair | hydraulic |
//! | `load_position`, `load_velocity` | x_l, v_l | prescribed, masses |
//!
//! The spring deflection is x_s = x_m − x_l and the spring force F_l = f(x_s) (eq. 3.1, or
//! the spring's curve); F_l > 0 compresses the spring, pushes the load towards +x and the
//! motor towards −x.
//!
//! The drive command is the velocity command v_c (m/s) for the velocity source, the valve
//! current i (A) for the hydraulic actuator and the motor force F_m (N) for the EM actuator.
//!
//! Nonlinearities, per kind:
//! - velocity source: v_m = K_m v_c limited by eq. 3.8, v_m ≤ V_sat (1 − F_l/F_sat), and its
//!   mirror image v_m ≥ −V_sat (1 + F_l/F_sat), and |v_m| ≤ V_sat (the no-load speed): the
//!   saturation line of fig. 3-3 bounds the quadrants where the motor does work; where the
//!   spring drives the motor the no-load speed does.
//! - hydraulic: the current is limited to the rated current; the valve's no-load flow q
//!   (q₁, or q₂ with the pole pair) is scaled by the load pressure P_L = F_l/A₁ when
//!   extending (q ≥ 0) and −F_l/A₂ when retracting: linear law (eq. 4.10)
//!   Q = q (1 − P_L/P_s), at full flow Q_o the line K_sat (P_s − P_L); square-root law (eq. 4.9)
//!   Q = q √(1 − P_L/P_s) (signed, so flow reverses past the supply pressure). The piston
//!   moves at Q/A₁ or Q/A₂. Piston friction: overcoming a friction F takes the valve
//!   opening whose blocked-port pressure on the eq. 4.10 line, P_s |q|/Q_o, equals F/A, i.e.
//!   the friction flow q_F = Q_o F/(P_s A). A stuck piston (exactly still) breaks loose when
//!   |q| exceeds the static friction's flow q_s (`static_friction`) and slides with
//!   q − q_c·sign(q) in place of q, q_c the Coulomb friction's flow (`coulomb_friction`); it
//!   sticks again when |q| falls to q_c. With F_c = F_s that is a dead band; with F_c < F_s
//!   the piston jumps when it breaks loose (stick-slip), which a PI controller's integrator
//!   turns into the hunting of fig. 4-13. The optional stroke stops the piston at its ends
//!   (the velocity into a stop is zero; the valve's flow is blocked).
//! - EM: m_m v̇_m = F_m − b_m v_m − F_l − F_f (eq. 5.2). The motor force is the command limited
//!   to the amplifier's ±F_sat and to the back-EMF line of eq. 5.15: in the quadrant where
//!   the motor drives, |F_m| ≤ F_sat (1 − |v_m|/V_sat); the line continues past V_sat as a
//!   brake with the back-EMF damping F_sat/V_sat of eq. 5.16 (a voltage-limited amplifier;
//!   eq. 5.15 sets the force to zero there instead). Friction: Coulomb F_c while sliding; a
//!   stuck motor (v_m exactly 0) stays stuck while |F_m − F_l| ≤ max(F_s, F_c) (eq. 5.26).
//! - loads: fixed (x_l = 0), prescribed (x_l and v_l set by the caller), free mass
//!   m_l v̇_l = F_l + F_ext (eq. 3.29), mass under gravity g acting towards −x with an optional
//!   end stop below which it cannot go (the drop test, §4.4.3).

use crate::params::{
    Actuator, EmParams, FlowSaturation, HydraulicParams, Load, ParamError, Spring,
    VelocitySourceParams,
};
use nalgebra::{Complex, DMatrix, DVector};

/// Number of entries of the internal state vector (see the module table).
pub(crate) const N: usize = 7;
/// Index of x_m in the state vector.
pub(crate) const XM: usize = 0;
/// Index of v_m.
pub(crate) const VM: usize = 1;
/// Index of q₁.
pub(crate) const Q1: usize = 2;
/// Index of q₂.
pub(crate) const Q2: usize = 3;
/// Index of q̇₂.
pub(crate) const Q2D: usize = 4;
/// Index of x_l.
pub(crate) const XL: usize = 5;
/// Index of v_l.
pub(crate) const VL: usize = 6;

/// The internal state vector.
pub(crate) type Vector = [f64; N];

/// What the load boundary does this period, set by the caller with each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadInput {
    /// m: the load position at the start of the period (prescribed load; ignored otherwise).
    pub position: f64,
    /// m/s: the load velocity during the period (prescribed load: the position moves as a
    /// ramp position + velocity·t through the period; ignored otherwise). For a continuous
    /// path give the chord to the next period's position, (x₍ₖ₊₁₎ − xₖ) / period.
    pub velocity: f64,
    /// N: an external force on a mass load towards +x (a hand, a disturbance; ignored by the
    /// fixed and prescribed loads).
    pub force: f64,
}

/// The motion state of a motor or piston with friction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Motion {
    /// Held by static friction: the velocity is exactly zero.
    #[default]
    Stuck,
    /// Sliding (or free to slide) towards +x (Coulomb friction acts towards −x).
    Forward,
    /// Sliding towards −x.
    Backward,
}

/// The simulated plant's state (see the module table; SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// x_m (x_p), m.
    pub motor_position: f64,
    /// v_m, m/s (a state of the EM kind only; zero for the others).
    pub motor_velocity: f64,
    /// q₁, m³/s (hydraulic).
    pub valve_flow: f64,
    /// q₂, m³/s (hydraulic with the second-order pole pair).
    pub valve_pair_flow: f64,
    /// q̇₂, m³/s² (hydraulic with the second-order pole pair).
    pub valve_pair_rate: f64,
    /// x_l, m.
    pub load_position: f64,
    /// v_l, m/s.
    pub load_velocity: f64,
    /// Stick/slip state: the EM motor's mode (when it has friction), or whether the hydraulic
    /// piston is held within its stiction band; `Forward` for a friction-free actuator.
    pub motor_motion: Motion,
    /// The mass load rests on its end stop.
    pub load_on_stop: bool,
}

impl State {
    pub(crate) fn to_vector(self) -> Vector {
        let mut x = [0.0; N];
        x[XM] = self.motor_position;
        x[VM] = self.motor_velocity;
        x[Q1] = self.valve_flow;
        x[Q2] = self.valve_pair_flow;
        x[Q2D] = self.valve_pair_rate;
        x[XL] = self.load_position;
        x[VL] = self.load_velocity;
        x
    }

    pub(crate) fn from_vector(x: &Vector, modes: Modes) -> Self {
        Self {
            motor_position: x[XM],
            motor_velocity: x[VM],
            valve_flow: x[Q1],
            valve_pair_flow: x[Q2],
            valve_pair_rate: x[Q2D],
            load_position: x[XL],
            load_velocity: x[VL],
            motor_motion: modes.motion,
            load_on_stop: modes.on_stop,
        }
    }
}

/// The discrete modes of the hybrid model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Modes {
    pub(crate) motion: Motion,
    pub(crate) on_stop: bool,
}

/// What the plant shows after a step (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// x_s = x_m − x_l, m: what the deflection sensor measures.
    pub spring_deflection: f64,
    /// F_l, N: the force in the spring (on the load, towards +x).
    pub spring_force: f64,
    /// x_m (x_p), m.
    pub motor_position: f64,
    /// v_m, m/s: the motor (piston) velocity.
    pub motor_velocity: f64,
    /// x_l, m.
    pub load_position: f64,
    /// v_l, m/s.
    pub load_velocity: f64,
    /// What the drive delivers with the last command, after its limits: the motor force (EM,
    /// N), the valve flow Q (hydraulic, m³/s), the motor velocity (velocity source, m/s).
    pub drive: f64,
}

/// A linear state-space model ẋ = A x + B u + e, y = C x + D u of a plant at rest.
///
/// Inputs `u = [drive command, load boundary]`: the boundary is the load position x_l for
/// the prescribed load, the external force on the mass for mass loads, and unused (a zero
/// column) for the fixed load. Outputs `y = [spring deflection, spring force, motor position,
/// motor velocity, load position, load velocity]` ([`OUTPUT_NAMES`]); for the prescribed
/// load the load-velocity row is zero (the velocity is the derivative of the input).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// A, n×n.
    pub a: DMatrix<f64>,
    /// B, n×2.
    pub b: DMatrix<f64>,
    /// C, 6×n.
    pub c: DMatrix<f64>,
    /// D, 6×2.
    pub d: DMatrix<f64>,
    /// e, n: the constant term (gravity on a mass load); zero otherwise.
    pub e: DVector<f64>,
    /// Names of the states, in order.
    pub states: Vec<&'static str>,
}

/// Names of the rows of a [`LinearModel`]'s outputs.
pub const OUTPUT_NAMES: [&str; 6] = [
    "spring_deflection",
    "spring_force",
    "motor_position",
    "motor_velocity",
    "load_position",
    "load_velocity",
];

/// Row of the spring force in a [`LinearModel`]'s outputs.
pub const OUTPUT_SPRING_FORCE: usize = 1;
/// Row of the motor velocity in a [`LinearModel`]'s outputs.
pub const OUTPUT_MOTOR_VELOCITY: usize = 3;
/// Row of the load position in a [`LinearModel`]'s outputs.
pub const OUTPUT_LOAD_POSITION: usize = 4;
/// Column of the drive command in a [`LinearModel`]'s inputs.
pub const INPUT_COMMAND: usize = 0;
/// Column of the load boundary in a [`LinearModel`]'s inputs.
pub const INPUT_LOAD: usize = 1;

impl LinearModel {
    /// The frequency response G(jω) = C (jωI − A)⁻¹ B + D from input column `input` to output
    /// row `output` at `omega` rad/s; `None` if an index is out of range or jωI − A is
    /// singular (a pole on the imaginary axis at ω).
    pub fn frequency_response(
        &self,
        input: usize,
        output: usize,
        omega: f64,
    ) -> Option<Complex<f64>> {
        if input >= self.b.ncols() || output >= self.c.nrows() {
            return None;
        }
        let n = self.a.nrows();
        let jw = Complex::new(0.0, omega);
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let diag = if i == j { jw } else { Complex::new(0.0, 0.0) };
            diag - Complex::new(self.a[(i, j)], 0.0)
        });
        let b = DVector::<Complex<f64>>::from_fn(n, |i, _| Complex::new(self.b[(i, input)], 0.0));
        let x = m.lu().solve(&b)?;
        let mut y = Complex::new(self.d[(output, input)], 0.0);
        for i in 0..n {
            y += x[i] * self.c[(output, i)];
        }
        Some(y)
    }
}

/// Cached per-kind constants, so the derivative does no matching on parameters.
#[derive(Debug, Clone, PartialEq)]
enum Kind {
    VelocitySource {
        gain: f64,
        force_limit: f64,
        velocity_limit: f64,
    },
    Hydraulic {
        area_extend: f64,
        area_retract: f64,
        flow_gain: f64,
        time_constant: f64,
        /// ω_v², 2ζ_v ω_v of the pole pair.
        pair: Option<(f64, f64)>,
        supply_pressure: f64,
        max_flow: f64,
        law: FlowSaturation,
        current_limit: f64,
        /// max(F_s, F_c): the breakaway threshold.
        breakaway: f64,
        /// F_c, the friction while sliding.
        coulomb: f64,
        /// (min, max) of the piston's stroke.
        stroke: Option<(f64, f64)>,
    },
    Em {
        mass: f64,
        damping: f64,
        force_limit: f64,
        velocity_limit: f64,
        coulomb: f64,
        /// max(F_s, F_c): the breakaway threshold.
        breakaway: f64,
    },
}

/// Cached load constants.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LoadKind {
    Fixed,
    Prescribed,
    Mass {
        mass: f64,
        gravity: f64,
        stop: Option<(f64, f64)>,
    },
}

/// An actuator (motor or valve, spring) coupled to a load: the continuous hybrid model the
/// simulator integrates.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    actuator: Actuator,
    load: Load,
    kind: Kind,
    load_kind: LoadKind,
}

/// The derivative of the state and the algebraic quantities computed with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Eval {
    pub(crate) dx: Vector,
    pub(crate) spring_force: f64,
    pub(crate) motor_velocity: f64,
    pub(crate) drive: f64,
}

impl Plant {
    /// Couples a validated actuator to a validated load.
    pub fn new(actuator: Actuator, load: Load) -> Result<Self, ParamError> {
        actuator.validate()?;
        load.validate()?;
        let kind = match &actuator {
            Actuator::VelocitySource(p) => velocity_source_kind(p),
            Actuator::Hydraulic(p) => hydraulic_kind(p),
            Actuator::Em(p) => em_kind(p),
        };
        let load_kind = match load {
            Load::Fixed => LoadKind::Fixed,
            Load::Prescribed => LoadKind::Prescribed,
            Load::FreeMass { mass } => LoadKind::Mass {
                mass,
                gravity: 0.0,
                stop: None,
            },
            Load::MassGravity {
                mass,
                gravity,
                end_stop,
            } => LoadKind::Mass {
                mass,
                gravity,
                stop: end_stop.map(|s| (s.position, s.restitution)),
            },
        };
        Ok(Self {
            actuator,
            load,
            kind,
            load_kind,
        })
    }

    /// The actuator's parameters.
    pub fn actuator(&self) -> &Actuator {
        &self.actuator
    }

    /// The load's parameters.
    pub fn load(&self) -> &Load {
        &self.load
    }

    fn spring(&self) -> &Spring {
        self.actuator.spring()
    }

    /// Whether the actuator has friction, so the simulator must track stick/slip.
    pub(crate) fn has_friction(&self) -> bool {
        match self.kind {
            Kind::VelocitySource { .. } => false,
            Kind::Hydraulic { breakaway, .. } => breakaway > 0.0,
            Kind::Em { breakaway, .. } => breakaway > 0.0,
        }
    }

    /// The end stop (position, restitution) of a mass load, if any.
    pub(crate) fn end_stop(&self) -> Option<(f64, f64)> {
        match self.load_kind {
            LoadKind::Mass { stop, .. } => stop,
            _ => None,
        }
    }

    /// Whether the load is prescribed (its position is reset from the input every step).
    pub(crate) fn load_is_prescribed(&self) -> bool {
        self.load_kind == LoadKind::Prescribed
    }

    /// Whether the load is fixed at x_l = 0.
    pub(crate) fn load_is_fixed(&self) -> bool {
        self.load_kind == LoadKind::Fixed
    }

    /// Whether the motor velocity is a state (EM) rather than algebraic.
    pub(crate) fn is_em(&self) -> bool {
        matches!(self.kind, Kind::Em { .. })
    }

    /// The state at rest, everything still, the motor stuck if it has friction: the motor at
    /// x = 0 and the spring relaxed with the load at 0, or on its end stop if the stop is at or
    /// above 0 (a mass load never starts below its stop). A mass under gravity without an end
    /// stop on an actuator that holds still by itself (a closed valve, a velocity source at
    /// zero) hangs from the spring instead, at x_l = −δ(m g) with the spring carrying its
    /// weight (the drop rig of §4.4.3 with the piston at the bottom of its stroke). An EM motor
    /// under a hanging mass is not at rest (its motor falls too): its load starts at 0 as
    /// without gravity.
    pub fn rest_state(&self) -> State {
        let on_stop = self.end_stop().filter(|&(p, _)| p >= 0.0);
        let position = on_stop.map_or(0.0, |(p, _)| p);
        let motor_position = self.clamp_to_stroke(position);
        let hanging = match (self.end_stop(), self.mass_load()) {
            (None, Some((mass, gravity))) if !self.is_em() && gravity != 0.0 => {
                Some(motor_position - self.spring().deflection(mass * gravity))
            }
            _ => None,
        };
        let load_position = hanging.unwrap_or(position);
        let load_on_stop = on_stop.is_some();
        State {
            motor_position,
            load_position,
            motor_motion: if self.has_friction() {
                Motion::Stuck
            } else {
                Motion::Forward
            },
            load_on_stop,
            ..State::default()
        }
    }

    /// The no-load valve flow q the piston sees (q₂ with the pole pair, else q₁).
    fn valve_no_load_flow(&self, x: &Vector) -> f64 {
        match self.kind {
            Kind::Hydraulic { pair: Some(_), .. } => x[Q2],
            _ => x[Q1],
        }
    }

    /// The motor (or amplifier) force the EM drive delivers at velocity `v` for `command`.
    fn em_motor_force(command: f64, v: f64, force_limit: f64, velocity_limit: f64) -> f64 {
        let hi = force_limit.min(force_limit * (1.0 - v / velocity_limit));
        let lo = (-force_limit).max(-force_limit * (1.0 + v / velocity_limit));
        if lo > hi {
            // Past twice the no-load speed the back-EMF alone decides the force.
            if v > 0.0 { hi } else { lo }
        } else {
            command.clamp(lo, hi)
        }
    }

    /// The net force on a stuck EM motor other than friction (amplifier force at v = 0 minus
    /// the spring force), the quantity compared with the static friction (eq. 5.26).
    pub(crate) fn em_net_force_at_rest(&self, x: &Vector, command: f64) -> f64 {
        match self.kind {
            Kind::Em {
                force_limit,
                velocity_limit,
                ..
            } => {
                let fm = Self::em_motor_force(command, 0.0, force_limit, velocity_limit);
                fm - self.spring().force(x[XM] - x[XL])
            }
            _ => 0.0,
        }
    }

    /// The EM breakaway threshold max(F_s, F_c), N (zero for the other kinds).
    pub(crate) fn em_breakaway(&self) -> f64 {
        match self.kind {
            Kind::Em { breakaway, .. } => breakaway,
            _ => 0.0,
        }
    }

    /// The valve flow Q_o F/(P_s A) whose blocked-port force equals the hydraulic piston's
    /// friction `friction`, for the direction of `flow`, m³/s (zero for the other kinds).
    fn hydraulic_friction_flow(&self, flow: f64, friction: f64) -> f64 {
        match self.kind {
            Kind::Hydraulic {
                area_extend,
                area_retract,
                supply_pressure,
                max_flow,
                ..
            } => {
                let area = if flow >= 0.0 {
                    area_extend
                } else {
                    area_retract
                };
                max_flow * friction / (supply_pressure * area)
            }
            _ => 0.0,
        }
    }

    /// The hydraulic piston's (breakaway, sliding) friction forces, N.
    fn hydraulic_frictions(&self) -> (f64, f64) {
        match self.kind {
            Kind::Hydraulic {
                breakaway, coulomb, ..
            } => (breakaway, coulomb),
            _ => (0.0, 0.0),
        }
    }

    /// The hydraulic piston's next stick/slip state from `current`, decided on the valve's
    /// no-load flow q: a stuck piston breaks loose past the static friction's flow; a sliding
    /// one sticks when |q| falls to the Coulomb friction's (or breaks loose the other way).
    pub(crate) fn hydraulic_motion(&self, x: &Vector, current: Motion) -> Motion {
        let q = self.valve_no_load_flow(x);
        let (breakaway, coulomb) = self.hydraulic_frictions();
        let stick = self.hydraulic_friction_flow(q, breakaway);
        let slide = self.hydraulic_friction_flow(q, coulomb);
        let sliding = match current {
            Motion::Forward => q > slide,
            Motion::Backward => q < -slide,
            Motion::Stuck => false,
        };
        if sliding {
            current
        } else if q.abs() > stick {
            if q > 0.0 {
                Motion::Forward
            } else {
                Motion::Backward
            }
        } else {
            Motion::Stuck
        }
    }

    /// The flow left to move the hydraulic piston from the valve's no-load flow `spool` in
    /// `motion`: held within the breakaway flow while stuck (so breaking loose inside a
    /// sub-step is continuous), reduced by the Coulomb friction's flow while sliding (never
    /// reversing: sticking is decided at the next sub-step).
    fn hydraulic_flow_past_friction(&self, spool: f64, motion: Motion) -> f64 {
        if !self.has_friction() {
            return spool;
        }
        let (breakaway, coulomb) = self.hydraulic_frictions();
        match motion {
            Motion::Stuck => {
                let held = self.hydraulic_friction_flow(spool, breakaway);
                if spool.abs() <= held {
                    0.0
                } else {
                    spool - held.copysign(spool)
                }
            }
            Motion::Forward => (spool - self.hydraulic_friction_flow(spool, coulomb)).max(0.0),
            Motion::Backward => (spool + self.hydraulic_friction_flow(spool, coulomb)).min(0.0),
        }
    }

    /// `position` limited to the hydraulic piston's stroke (unchanged without one).
    pub(crate) fn clamp_to_stroke(&self, position: f64) -> f64 {
        match self.kind {
            Kind::Hydraulic {
                stroke: Some((lo, hi)),
                ..
            } => position.clamp(lo, hi),
            _ => position,
        }
    }

    /// The mass load's (m_l, g), if the load is a mass.
    pub(crate) fn mass_load(&self) -> Option<(f64, f64)> {
        match self.load_kind {
            LoadKind::Mass { mass, gravity, .. } => Some((mass, gravity)),
            _ => None,
        }
    }

    /// The spring force at state `x`, N.
    pub(crate) fn spring_force(&self, x: &Vector) -> f64 {
        self.spring().force(x[XM] - x[XL])
    }

    /// The derivative of the state under `modes`, with the algebraic outputs.
    pub(crate) fn eval(&self, x: &Vector, modes: Modes, command: f64, input: &LoadInput) -> Eval {
        let mut dx = [0.0; N];
        let spring_force = self.spring().force(x[XM] - x[XL]);
        let (motor_velocity, drive) = match self.kind {
            Kind::VelocitySource {
                gain,
                force_limit,
                velocity_limit,
            } => {
                let hi = velocity_limit.min(velocity_limit * (1.0 - spring_force / force_limit));
                let lo =
                    (-velocity_limit).max(-velocity_limit * (1.0 + spring_force / force_limit));
                // |F_l| > F_sat pushes the motor back: the bound on its side wins.
                let v = if lo > hi {
                    if spring_force > 0.0 { hi } else { lo }
                } else {
                    (gain * command).clamp(lo, hi)
                };
                dx[XM] = v;
                (v, v)
            }
            Kind::Hydraulic {
                area_extend,
                area_retract,
                flow_gain,
                time_constant,
                pair,
                supply_pressure,
                law,
                current_limit,
                stroke,
                ..
            } => {
                let current = command.clamp(-current_limit, current_limit);
                dx[Q1] = (flow_gain * current - x[Q1]) / time_constant;
                let spool = if let Some((w2, two_zeta_w)) = pair {
                    dx[Q2] = x[Q2D];
                    dx[Q2D] = w2 * (x[Q1] - x[Q2]) - two_zeta_w * x[Q2D];
                    x[Q2]
                } else {
                    x[Q1]
                };
                let q = self.hydraulic_flow_past_friction(spool, modes.motion);
                let (area, load_pressure) = if q >= 0.0 {
                    (area_extend, spring_force / area_extend)
                } else {
                    (area_retract, -spring_force / area_retract)
                };
                let margin = 1.0 - load_pressure / supply_pressure;
                let flow = match law {
                    FlowSaturation::Linear => q * margin,
                    FlowSaturation::Sqrt => q * margin.signum() * margin.abs().sqrt(),
                };
                let (v, flow) = match stroke {
                    // Driven into an end stop: the piston stays, the valve's flow is blocked.
                    Some((lo, hi))
                        if (x[XM] <= lo && flow < 0.0) || (x[XM] >= hi && flow > 0.0) =>
                    {
                        (0.0, 0.0)
                    }
                    _ => (flow / area, flow),
                };
                dx[XM] = v;
                (v, flow)
            }
            Kind::Em {
                mass,
                damping,
                force_limit,
                velocity_limit,
                coulomb,
                ..
            } => {
                let v = x[VM];
                let fm = Self::em_motor_force(command, v, force_limit, velocity_limit);
                if self.has_friction() && modes.motion == Motion::Stuck {
                    dx[XM] = 0.0;
                    dx[VM] = 0.0;
                } else {
                    let friction = match modes.motion {
                        Motion::Forward if self.has_friction() => coulomb,
                        Motion::Backward if self.has_friction() => -coulomb,
                        _ => 0.0,
                    };
                    dx[XM] = v;
                    dx[VM] = (fm - damping * v - spring_force - friction) / mass;
                }
                (v, fm)
            }
        };
        match self.load_kind {
            LoadKind::Fixed => {}
            LoadKind::Prescribed => dx[XL] = x[VL],
            LoadKind::Mass { mass, gravity, .. } => {
                if !modes.on_stop {
                    dx[XL] = x[VL];
                    dx[VL] = (spring_force + input.force) / mass - gravity;
                }
            }
        }
        Eval {
            dx,
            spring_force,
            motor_velocity,
            drive,
        }
    }

    /// The outputs at state `x` with `command` applied.
    pub(crate) fn outputs(
        &self,
        x: &Vector,
        modes: Modes,
        command: f64,
        input: &LoadInput,
    ) -> Outputs {
        let e = self.eval(x, modes, command, input);
        Outputs {
            spring_deflection: x[XM] - x[XL],
            spring_force: e.spring_force,
            motor_position: x[XM],
            motor_velocity: e.motor_velocity,
            load_position: x[XL],
            load_velocity: x[VL],
            drive: e.drive,
        }
    }

    /// The linear drive output (no limits) for the linear simulation: EM motor force, valve
    /// flow at zero load pressure, velocity-source velocity.
    pub(crate) fn linear_drive(&self, x: &Vector, command: f64) -> (f64, f64) {
        match self.kind {
            Kind::VelocitySource { gain, .. } => (gain * command, gain * command),
            Kind::Hydraulic { area_extend, .. } => {
                let q = self.valve_no_load_flow(x);
                (q / area_extend, q)
            }
            Kind::Em { .. } => (x[VM], command),
        }
    }

    /// The plant linearised at rest (zero state and inputs): the spring's stiffness at zero
    /// deflection, no saturation, no friction, the extend-side piston area. The mapping from
    /// the model's states to the simulator's layout is [`Plant::linear_state_layout`].
    pub fn linearise(&self) -> LinearModel {
        let layout = self.linear_state_layout();
        let n = layout.len();
        let pos = |full: usize| layout.iter().position(|&i| i == full);
        let k = self.spring().nominal_stiffness();
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DMatrix::<f64>::zeros(n, 2);
        let mut c = DMatrix::<f64>::zeros(6, n);
        let mut d = DMatrix::<f64>::zeros(6, 2);
        let mut e = DVector::<f64>::zeros(n);
        let xm = pos(XM).unwrap_or(0);
        // Spring deflection x_m − x_l, force k(x_m − x_l): the load part depends on the load.
        c[(0, xm)] = 1.0;
        c[(1, xm)] = k;
        c[(2, xm)] = 1.0;
        let load_states = match self.load_kind {
            LoadKind::Mass { .. } => pos(XL).zip(pos(VL)),
            _ => None,
        };
        match self.load_kind {
            LoadKind::Fixed => {}
            LoadKind::Prescribed => {
                d[(0, INPUT_LOAD)] = -1.0;
                d[(1, INPUT_LOAD)] = -k;
                d[(4, INPUT_LOAD)] = 1.0;
            }
            LoadKind::Mass { mass, gravity, .. } => {
                if let Some((xl, vl)) = load_states {
                    c[(0, xl)] = -1.0;
                    c[(1, xl)] = -k;
                    c[(4, xl)] = 1.0;
                    c[(5, vl)] = 1.0;
                    a[(xl, vl)] = 1.0;
                    a[(vl, xm)] = k / mass;
                    a[(vl, xl)] = -k / mass;
                    b[(vl, INPUT_LOAD)] = 1.0 / mass;
                    e[vl] = -gravity;
                }
            }
        }
        // How the spring force enters the motor's equation: −k (x_m − x_l).
        let spring_terms = |a: &mut DMatrix<f64>, b: &mut DMatrix<f64>, row: usize, scale: f64| {
            a[(row, xm)] -= k * scale;
            match self.load_kind {
                LoadKind::Prescribed => b[(row, INPUT_LOAD)] += k * scale,
                LoadKind::Mass { .. } => {
                    if let Some((xl, _)) = load_states {
                        a[(row, xl)] += k * scale;
                    }
                }
                LoadKind::Fixed => {}
            }
        };
        match self.kind {
            Kind::VelocitySource { gain, .. } => {
                b[(xm, INPUT_COMMAND)] = gain;
                d[(3, INPUT_COMMAND)] = gain;
            }
            Kind::Hydraulic {
                area_extend,
                flow_gain,
                time_constant,
                pair,
                ..
            } => {
                let q1 = pos(Q1).unwrap_or(0);
                a[(q1, q1)] = -1.0 / time_constant;
                b[(q1, INPUT_COMMAND)] = flow_gain / time_constant;
                let q = match (pair, pos(Q2), pos(Q2D)) {
                    (Some((w2, two_zeta_w)), Some(q2), Some(q2d)) => {
                        a[(q2, q2d)] = 1.0;
                        a[(q2d, q1)] = w2;
                        a[(q2d, q2)] = -w2;
                        a[(q2d, q2d)] = -two_zeta_w;
                        q2
                    }
                    _ => q1,
                };
                a[(xm, q)] = 1.0 / area_extend;
                c[(3, q)] = 1.0 / area_extend;
            }
            Kind::Em { mass, damping, .. } => {
                let vm = pos(VM).unwrap_or(0);
                a[(xm, vm)] = 1.0;
                a[(vm, vm)] = -damping / mass;
                b[(vm, INPUT_COMMAND)] = 1.0 / mass;
                spring_terms(&mut a, &mut b, vm, 1.0 / mass);
                c[(3, vm)] = 1.0;
            }
        }
        let names = layout
            .iter()
            .map(|&i| match i {
                XM => "motor_position",
                VM => "motor_velocity",
                Q1 => "valve_flow",
                Q2 => "valve_pair_flow",
                Q2D => "valve_pair_rate",
                XL => "load_position",
                _ => "load_velocity",
            })
            .collect();
        LinearModel {
            a,
            b,
            c,
            d,
            e,
            states: names,
        }
    }

    /// For each state of [`Plant::linearise`]'s model, its index in the simulator's state
    /// vector (the order of the module table).
    pub(crate) fn linear_state_layout(&self) -> Vec<usize> {
        let mut layout = vec![];
        match self.kind {
            Kind::VelocitySource { .. } => layout.push(XM),
            Kind::Hydraulic { pair, .. } => {
                layout.push(Q1);
                if pair.is_some() {
                    layout.extend([Q2, Q2D]);
                }
                layout.push(XM);
            }
            Kind::Em { .. } => layout.extend([XM, VM]),
        }
        if matches!(self.load_kind, LoadKind::Mass { .. }) {
            layout.extend([XL, VL]);
        }
        layout
    }
}

fn velocity_source_kind(p: &VelocitySourceParams) -> Kind {
    Kind::VelocitySource {
        gain: p.motor_gain,
        force_limit: p.force_limit,
        velocity_limit: p.velocity_limit,
    }
}

fn hydraulic_kind(p: &HydraulicParams) -> Kind {
    Kind::Hydraulic {
        area_extend: p.piston_area,
        area_retract: p.piston_area_retract.unwrap_or(p.piston_area),
        flow_gain: p.valve_flow_gain,
        time_constant: p.valve_time_constant,
        pair: p.valve_second_order.map(|v| {
            (
                v.natural_frequency * v.natural_frequency,
                2.0 * v.damping_ratio * v.natural_frequency,
            )
        }),
        supply_pressure: p.supply_pressure,
        max_flow: p.max_flow,
        law: p.flow_saturation,
        current_limit: p.current_limit,
        breakaway: p.static_friction.max(p.coulomb_friction),
        coulomb: p.coulomb_friction,
        stroke: p.stroke.map(|s| (s.min, s.max)),
    }
}

fn em_kind(p: &EmParams) -> Kind {
    Kind::Em {
        mass: p.motor_mass,
        damping: p.damping,
        force_limit: p.force_limit,
        velocity_limit: p.velocity_limit,
        coulomb: p.coulomb_friction,
        breakaway: p.static_friction.max(p.coulomb_friction),
    }
}
