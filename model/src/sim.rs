//! Fixed-period simulation of a [`Plant`]: what the actuator emulator runs once per SYNC.
//!
//! Two integrators, chosen at construction:
//! - [`Simulator::new`]: the full nonlinear hybrid model, classical fourth-order Runge–Kutta
//!   with a fixed number of sub-steps per period. Events are located inside a sub-step by
//!   bisection on the Runge–Kutta step length (a fixed 48 halvings, so the crossing is known
//!   to 2⁻⁴⁸ of a sub-step): the EM motor's velocity reaching zero while it slides (it then
//!   sticks exactly, v_m = 0, or reverses), and a mass load reaching its end stop (its
//!   velocity is reversed and scaled by the restitution; a rebound too slow to leave the stop
//!   within one sub-step leaves the load resting on it). Breakaway from sticking, the
//!   hydraulic piston's stick/slip, and a resting load leaving its stop are decided at the
//!   start of each sub-step.
//! - [`Simulator::linear`]: the plant linearised at rest ([`Plant::linearise`]), discretised
//!   exactly ([`crate::expm::ramp_hold`]): exact for the linear plant whatever the period,
//!   with the command held over the period and a prescribed load moving as a ramp.
//!
//! Both are deterministic (the same inputs give bit-identical outputs: no randomness, no
//! clock, a fixed operation order) and allocate nothing in [`Simulator::step`]. The command
//! is held constant through each period (zero-order hold, as a drive applies a cyclic
//! setpoint).

use crate::expm::{ExpmError, ramp_hold};
use crate::params::{Actuator, Load, ParamError, ParamProblem, positive};
use crate::plant::{
    Eval, LoadInput, Modes, Motion, N, Outputs, Plant, State, VL, VM, Vector, XL, XM,
};
use nalgebra::DMatrix;
use std::fmt;

/// Halvings used to locate an event inside a sub-step.
const BISECTIONS: u32 = 48;
/// Most events handled inside one sub-step (bounds the work of a step; a sub-step needing more
/// ends with the load clamped to its stop).
const MAX_EVENTS: u32 = 16;
/// Largest number of sub-steps per period accepted.
pub const MAX_SUBSTEPS: usize = 100_000;

/// Why a simulator could not be built or its state set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimError {
    /// A parameter (of the actuator, the load or the simulation) is wrong.
    Param(ParamError),
    /// The exact discretisation failed.
    Discretisation(ExpmError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Param(e) => write!(f, "{e}"),
            Self::Discretisation(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<ParamError> for SimError {
    fn from(e: ParamError) -> Self {
        Self::Param(e)
    }
}

impl From<ExpmError> for SimError {
    fn from(e: ExpmError) -> Self {
        Self::Discretisation(e)
    }
}

/// A step input that is NaN or infinite; the state is left unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputError {
    /// Which input: `"command"`, `"load.position"`, `"load.velocity"` or `"load.force"`.
    pub input: &'static str,
    /// The offending value.
    pub value: f64,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "simulation input {} = {} is not finite",
            self.input, self.value
        )
    }
}

impl std::error::Error for InputError {}

/// Which integrator a simulator uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// Nonlinear model, RK4 with this many sub-steps per period.
    Rk4 {
        /// Sub-steps per period (≥ 1).
        substeps: usize,
    },
    /// Linearised model, exact discretisation.
    ExactLinear,
}

/// The exact discrete-time model of the linearisation, with preallocated scratch.
#[derive(Debug, Clone)]
struct LinearStepper {
    /// For each linear state, its index in the full state vector.
    layout: Vec<usize>,
    phi: DMatrix<f64>,
    /// Γ₀ for the inputs [command, load boundary, 1 (the constant term)].
    gamma0: DMatrix<f64>,
    /// Γ₁ for the same inputs' rates.
    gamma1: DMatrix<f64>,
    /// The spring's nominal stiffness, for the outputs.
    stiffness: f64,
    z: Vec<f64>,
    next: Vec<f64>,
}

/// A plant simulated with a fixed period.
#[derive(Debug, Clone)]
pub struct Simulator {
    plant: Plant,
    period: f64,
    integration: Integration,
    x: Vector,
    modes: Modes,
    steps: u64,
    last_command: f64,
    last_input: LoadInput,
    linear: Option<LinearStepper>,
}

fn check_period(period: f64) -> Result<f64, ParamError> {
    positive("sim.period", period, "> 0 s, finite")
}

impl Simulator {
    /// The nonlinear plant of `actuator` and `load`, advanced by `period` seconds per
    /// [`Simulator::step`] with `substeps` RK4 sub-steps (1 to [`MAX_SUBSTEPS`]). Starts at
    /// rest ([`Plant::rest_state`]).
    pub fn new(
        actuator: Actuator,
        load: Load,
        period: f64,
        substeps: usize,
    ) -> Result<Self, SimError> {
        let plant = Plant::new(actuator, load)?;
        check_period(period)?;
        if substeps == 0 || substeps > MAX_SUBSTEPS {
            return Err(SimError::Param(ParamError {
                field: "sim.substeps",
                problem: ParamProblem::OutOfRange(substeps as f64),
                valid: "1 to 100000",
            }));
        }
        Ok(Self::with(
            plant,
            period,
            Integration::Rk4 { substeps },
            None,
        ))
    }

    /// The plant of `actuator` and `load` linearised at rest ([`Plant::linearise`]: nominal
    /// stiffness, no saturation, no friction), discretised exactly for `period` seconds. A
    /// load with an end stop is refused (an impact is not linear).
    pub fn linear(actuator: Actuator, load: Load, period: f64) -> Result<Self, SimError> {
        let plant = Plant::new(actuator, load)?;
        check_period(period)?;
        if plant.end_stop().is_some() {
            return Err(SimError::Param(ParamError {
                field: "load.end_stop",
                problem: ParamProblem::Inconsistent,
                valid: "the linear simulation has no end stop: use Simulator::new",
            }));
        }
        let model = plant.linearise();
        let n = model.a.nrows();
        let mut b = DMatrix::<f64>::zeros(n, 3);
        b.view_mut((0, 0), (n, 2)).copy_from(&model.b);
        b.set_column(2, &model.e);
        let (phi, gamma0, gamma1) = ramp_hold(&model.a, &b, period)?;
        let stepper = LinearStepper {
            layout: plant.linear_state_layout(),
            phi,
            gamma0,
            gamma1,
            stiffness: plant.actuator().spring().nominal_stiffness(),
            z: vec![0.0; n],
            next: vec![0.0; n],
        };
        Ok(Self::with(
            plant,
            period,
            Integration::ExactLinear,
            Some(stepper),
        ))
    }

    fn with(
        plant: Plant,
        period: f64,
        integration: Integration,
        linear: Option<LinearStepper>,
    ) -> Self {
        let rest = plant.rest_state();
        Self {
            x: rest.to_vector(),
            modes: Modes {
                motion: rest.motor_motion,
                on_stop: rest.load_on_stop,
            },
            plant,
            period,
            integration,
            steps: 0,
            last_command: 0.0,
            last_input: LoadInput::default(),
            linear,
        }
    }

    /// The plant being simulated.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The integrator.
    pub fn integration(&self) -> Integration {
        self.integration
    }

    /// Simulated time since the start or the last [`Simulator::reset`], s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.period
    }

    /// Steps taken since the start or the last [`Simulator::reset`].
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The current state.
    pub fn state(&self) -> State {
        State::from_vector(&self.x, self.modes)
    }

    /// Sets the state (initial conditions). Refused, leaving the state unchanged, if a value is
    /// not finite or a mass load would start below its end stop. The load position of a fixed
    /// load is kept at zero; for a friction-free actuator the motion flag is ignored.
    pub fn set_state(&mut self, state: &State) -> Result<(), SimError> {
        let x = state.to_vector();
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(SimError::Param(ParamError {
                field: "sim.state",
                problem: ParamProblem::NotFinite(*v),
                valid: "finite values",
            }));
        }
        if let Some((stop, _)) = self.plant.end_stop()
            && x[XL] < stop
        {
            return Err(SimError::Param(ParamError {
                field: "sim.state.load_position",
                problem: ParamProblem::OutOfRange(x[XL]),
                valid: "at or above the end stop",
            }));
        }
        self.x = x;
        if self.plant.load_is_fixed() {
            self.x[XL] = 0.0;
            self.x[VL] = 0.0;
        }
        self.modes = Modes {
            motion: if self.plant.has_friction() {
                state.motor_motion
            } else {
                Motion::Forward
            },
            on_stop: state.load_on_stop && self.plant.end_stop().is_some(),
        };
        if self.plant.has_friction() && self.modes.motion == Motion::Stuck {
            self.x[VM] = 0.0;
        }
        if self.modes.on_stop {
            self.x[VL] = 0.0;
        }
        Ok(())
    }

    /// Back to rest ([`Plant::rest_state`]) at time zero.
    pub fn reset(&mut self) {
        let rest = self.plant.rest_state();
        self.x = rest.to_vector();
        self.modes = Modes {
            motion: rest.motor_motion,
            on_stop: rest.load_on_stop,
        };
        self.steps = 0;
        self.last_command = 0.0;
        self.last_input = LoadInput::default();
    }

    /// The outputs at the current state with the last command (zero before the first step).
    pub fn outputs(&self) -> Outputs {
        self.outputs_for(self.last_command, &self.last_input)
    }

    fn outputs_for(&self, command: f64, input: &LoadInput) -> Outputs {
        match &self.linear {
            None => self.plant.outputs(&self.x, self.modes, command, input),
            Some(lin) => {
                let (motor_velocity, drive) = self.plant.linear_drive(&self.x, command);
                let deflection = self.x[XM] - self.x[XL];
                Outputs {
                    spring_deflection: deflection,
                    spring_force: lin.stiffness * deflection,
                    motor_position: self.x[XM],
                    motor_velocity,
                    load_position: self.x[XL],
                    load_velocity: self.x[VL],
                    drive,
                }
            }
        }
    }

    /// Advances one period with the drive `command` (velocity command m/s, valve current A
    /// or motor force N, by kind) held constant and the load boundary `input`, and returns the
    /// outputs at the end of the period. A non-finite input is refused and changes nothing.
    pub fn step(&mut self, command: f64, input: &LoadInput) -> Result<Outputs, InputError> {
        for (name, value) in [
            ("command", command),
            ("load.position", input.position),
            ("load.velocity", input.velocity),
            ("load.force", input.force),
        ] {
            if !value.is_finite() {
                return Err(InputError { input: name, value });
            }
        }
        if self.plant.load_is_prescribed() {
            self.x[XL] = input.position;
            self.x[VL] = input.velocity;
        }
        match self.integration {
            Integration::ExactLinear => self.step_linear(command, input),
            Integration::Rk4 { substeps } => {
                let h = self.period / substeps as f64;
                for _ in 0..substeps {
                    self.substep(h, command, input);
                }
            }
        }
        self.steps += 1;
        self.last_command = command;
        self.last_input = *input;
        Ok(self.outputs_for(command, input))
    }

    fn step_linear(&mut self, command: f64, input: &LoadInput) {
        let prescribed = self.plant.load_is_prescribed();
        let Some(lin) = self.linear.as_mut() else {
            return;
        };
        let boundary = if prescribed {
            input.position
        } else {
            input.force
        };
        let u = [command, boundary, 1.0];
        let rate = [0.0, if prescribed { input.velocity } else { 0.0 }, 0.0];
        for (zi, &full) in lin.z.iter_mut().zip(&lin.layout) {
            *zi = self.x[full];
        }
        let n = lin.z.len();
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                acc += lin.phi[(i, j)] * lin.z[j];
            }
            for k in 0..3 {
                acc += lin.gamma0[(i, k)] * u[k] + lin.gamma1[(i, k)] * rate[k];
            }
            lin.next[i] = acc;
        }
        for (&v, &full) in lin.next.iter().zip(&lin.layout) {
            self.x[full] = v;
        }
        if prescribed {
            self.x[XL] = input.position + input.velocity * self.period;
            self.x[VL] = input.velocity;
        }
    }

    fn eval(&self, x: &Vector, command: f64, input: &LoadInput) -> Eval {
        self.plant.eval(x, self.modes, command, input)
    }

    /// One classical RK4 step of length `h` from `x0` under the current modes.
    fn rk4(&self, x0: &Vector, h: f64, command: f64, input: &LoadInput) -> Vector {
        let k1 = self.eval(x0, command, input).dx;
        let x2 = axpy(x0, 0.5 * h, &k1);
        let k2 = self.eval(&x2, command, input).dx;
        let x3 = axpy(x0, 0.5 * h, &k2);
        let k3 = self.eval(&x3, command, input).dx;
        let x4 = axpy(x0, h, &k3);
        let k4 = self.eval(&x4, command, input).dx;
        let mut x = *x0;
        for i in 0..N {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        x
    }

    /// Mode transitions decided at the start of a sub-step.
    fn update_modes(&mut self, command: f64, input: &LoadInput) {
        if self.plant.has_friction() {
            if self.plant.is_em() {
                if self.modes.motion == Motion::Stuck {
                    let net = self.plant.em_net_force_at_rest(&self.x, command);
                    if net.abs() > self.plant.em_breakaway() {
                        self.modes.motion = direction(net);
                    }
                }
            } else {
                self.modes.motion = self.plant.hydraulic_motion(&self.x, self.modes.motion);
            }
        }
        if self.modes.on_stop && self.plant.load_net_force(&self.x, input) > 0.0 {
            self.modes.on_stop = false;
        }
    }

    /// Whether the EM motor, sliding, has reached zero velocity: g = v·direction ≤ 0.
    fn motor_event(&self, x: &Vector) -> f64 {
        match self.modes.motion {
            Motion::Forward => x[VM],
            Motion::Backward => -x[VM],
            Motion::Stuck => 1.0,
        }
    }

    /// Height of the load above its stop (g ≤ 0: reached).
    fn stop_event(&self, x: &Vector) -> f64 {
        match self.plant.end_stop() {
            Some((stop, _)) if !self.modes.on_stop => x[XL] - stop,
            _ => 1.0,
        }
    }

    /// The fraction θ ∈ (0, 1] of a step of length `h` from `x0` at which `g` first reaches
    /// zero, given g(x0) ≥ 0 and g ≤ 0 at the step's end: the smallest θ found with g ≤ 0.
    fn locate(
        &self,
        g: impl Fn(&Self, &Vector) -> f64,
        x0: &Vector,
        h: f64,
        command: f64,
        input: &LoadInput,
    ) -> f64 {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            let x = self.rk4(x0, mid * h, command, input);
            if g(self, &x) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    fn substep(&mut self, h: f64, command: f64, input: &LoadInput) {
        self.update_modes(command, input);
        let track_motor = self.plant.has_friction() && self.plant.is_em();
        let mut remaining = h;
        let mut events = 0;
        loop {
            let x0 = self.x;
            let x1 = self.rk4(&x0, remaining, command, input);
            let motor_hit = track_motor
                && self.modes.motion != Motion::Stuck
                && self.motor_event(&x1) <= 0.0
                && self.motor_event(&x0) >= 0.0
                && !(self.motor_event(&x0) == 0.0 && self.motor_event(&x1) == 0.0);
            let stop_hit = self.stop_event(&x1) < 0.0;
            if events >= MAX_EVENTS || !(motor_hit || stop_hit) {
                self.x = x1;
                break;
            }
            let theta_motor = if motor_hit {
                self.locate(Self::motor_event, &x0, remaining, command, input)
            } else {
                f64::INFINITY
            };
            let theta_stop = if stop_hit {
                self.locate(Self::stop_event, &x0, remaining, command, input)
            } else {
                f64::INFINITY
            };
            let theta = theta_motor.min(theta_stop);
            self.x = self.rk4(&x0, theta * remaining, command, input);
            if theta_stop <= theta_motor {
                self.impact(h, input);
            } else {
                self.motor_stops(command);
            }
            remaining -= theta * remaining;
            events += 1;
            if remaining <= 0.0 {
                break;
            }
        }
        self.clamp_to_stop();
    }

    /// The EM motor's velocity has reached zero: stick if the net force cannot break it
    /// loose, else slide the way the net force pushes.
    fn motor_stops(&mut self, command: f64) {
        self.x[VM] = 0.0;
        let net = self.plant.em_net_force_at_rest(&self.x, command);
        self.modes.motion = if net.abs() <= self.plant.em_breakaway() {
            Motion::Stuck
        } else {
            direction(net)
        };
    }

    /// The load has reached its stop: rebound with the restitution, or come to rest if the
    /// rebound cannot carry it off the stop for a whole sub-step of length `h`.
    fn impact(&mut self, h: f64, input: &LoadInput) {
        let Some((stop, restitution)) = self.plant.end_stop() else {
            return;
        };
        self.x[XL] = stop;
        let rebound = -restitution * self.x[VL].min(0.0);
        let net = self.plant.load_net_force(&self.x, input);
        let pull_in = (-net / self.plant.load_mass()).max(0.0);
        if rebound <= pull_in * h {
            self.x[VL] = 0.0;
            self.modes.on_stop = pull_in > 0.0;
        } else {
            self.x[VL] = rebound;
        }
    }

    /// Keeps a mass load at or above its stop if a sub-step ran out of events.
    fn clamp_to_stop(&mut self) {
        if let Some((stop, _)) = self.plant.end_stop()
            && self.x[XL] < stop
        {
            self.x[XL] = stop;
            self.x[VL] = self.x[VL].max(0.0);
        }
    }
}

fn direction(force: f64) -> Motion {
    if force > 0.0 {
        Motion::Forward
    } else {
        Motion::Backward
    }
}

fn axpy(x: &Vector, a: f64, y: &Vector) -> Vector {
    let mut r = *x;
    for i in 0..N {
        r[i] += a * y[i];
    }
    r
}
