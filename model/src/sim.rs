//! Fixed-period simulation of plants: what the actuator emulator runs once per SYNC.
//!
//! A [`Simulator`] advances one actuator and its load ([`Simulator::new`]), or several
//! actuators pushing one shared load ([`Simulator::coupled`]: each spring acts on the load
//! towards +x; a fixed or prescribed load simply leaves them independent), by one period
//! per [`Simulator::step`] / [`Simulator::step_coupled`].
//!
//! Two integrators, chosen at construction:
//! - [`Simulator::new`] / [`Simulator::coupled`]: the full nonlinear hybrid model, classical
//!   fourth-order Runge–Kutta with a fixed number of sub-steps per period. Events are located
//!   inside a sub-step by bisection on the Runge–Kutta step length (a fixed 48 halvings, so
//!   the crossing is known to 2⁻⁴⁸ of a sub-step): an EM motor's velocity reaching zero while
//!   it slides (it then sticks exactly, v_m = 0, or reverses), and a mass load reaching its
//!   end stop (its velocity is reversed and scaled by the restitution; a rebound too slow to
//!   leave the stop for a whole sub-step leaves the load resting on it). Breakaway from
//!   sticking and a resting load leaving its stop are decided at the start of each sub-step
//!   (so is the hydraulic piston's sticking and breaking loose, decided on its valve flow; its
//!   stroke's ends cut its velocity and clamp its position after each sub-step).
//! - [`Simulator::linear`]: one plant linearised at rest ([`Plant::linearise`]),
//!   discretised exactly ([`crate::expm::ramp_hold`]): exact for the linear plant whatever
//!   the period, with the command held over the period and a prescribed load moving as a
//!   ramp.
//!
//! Both are deterministic (the same inputs give bit-identical outputs: no randomness, no
//! clock, a fixed operation order) and allocate nothing in a step. The command is held
//! constant through each period (zero-order hold, as a drive applies a cyclic setpoint).

use crate::expm::{ExpmError, ramp_hold};
use crate::params::{Actuator, Load, ParamError, ParamProblem, positive};
use crate::plant::{LoadInput, Modes, Motion, N, Outputs, Plant, State, VL, VM, Vector, XL, XM};
use nalgebra::DMatrix;
use std::fmt;

/// Halvings used to locate an event inside a sub-step.
const BISECTIONS: u32 = 48;
/// Most events handled inside one sub-step (bounds the work of a step; a sub-step needing more
/// ends with the load clamped to its stop).
const MAX_EVENTS: u32 = 16;
/// Largest number of sub-steps per period accepted.
pub const MAX_SUBSTEPS: usize = 100_000;
/// Largest number of actuators on one shared load.
pub const MAX_COUPLED: usize = 16;

/// Why a simulator could not be built or its state set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimError {
    /// A parameter (of an actuator, the load or the simulation) is wrong.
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

/// A step input that was refused; the state is left unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InputError {
    /// An input is NaN or infinite.
    NotFinite {
        /// Which input: `"command"`, `"load.position"`, `"load.velocity"` or `"load.force"`.
        input: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The number of commands (or output slots) is not the number of actuators.
    WrongCount {
        /// The number of actuators.
        expected: usize,
        /// The number given.
        got: usize,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { input, value } => {
                write!(f, "simulation input {input} = {value} is not finite")
            }
            Self::WrongCount { expected, got } => {
                write!(f, "{got} commands or outputs for {expected} actuators")
            }
        }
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

/// Preallocated buffers of the Runge–Kutta steps, one vector per actuator each.
#[derive(Debug, Clone)]
struct Work {
    k: [Vec<Vector>; 4],
    stage: Vec<Vector>,
    x0: Vec<Vector>,
    x1: Vec<Vector>,
    trial: Vec<Vector>,
}

impl Work {
    fn new(n: usize) -> Self {
        let v = || vec![[0.0; N]; n];
        Self {
            k: [v(), v(), v(), v()],
            stage: v(),
            x0: v(),
            x1: v(),
            trial: v(),
        }
    }
}

/// The hybrid model: the plants, their discrete modes, and the shared load's.
#[derive(Debug, Clone)]
struct Model {
    plants: Vec<Plant>,
    motion: Vec<Motion>,
    on_stop: bool,
}

/// An event that can end a piece of a sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Event {
    /// Actuator `i`'s sliding EM motor reaches zero velocity.
    MotorStops(usize),
    /// The mass load reaches its end stop.
    Impact,
}

impl Model {
    fn modes(&self, i: usize) -> Modes {
        Modes {
            motion: self.motion[i],
            on_stop: self.on_stop,
        }
    }

    /// Every actuator's derivative; a mass load's derivative is the sum of all springs' pull.
    fn derivative(&self, x: &[Vector], commands: &[f64], input: &LoadInput, dx: &mut [Vector]) {
        let mut spring_sum = 0.0;
        for (i, plant) in self.plants.iter().enumerate() {
            let e = plant.eval(&x[i], self.modes(i), commands[i], input);
            dx[i] = e.dx;
            spring_sum += e.spring_force;
        }
        if let Some((mass, gravity)) = self.plants[0].mass_load() {
            let (dxl, dvl) = if self.on_stop {
                (0.0, 0.0)
            } else {
                (x[0][VL], (spring_sum + input.force) / mass - gravity)
            };
            for d in dx.iter_mut() {
                d[XL] = dxl;
                d[VL] = dvl;
            }
        }
    }

    /// One classical RK4 step of length `h` from `x0` into `out` under the current modes.
    fn rk4(
        &self,
        x0: &[Vector],
        h: f64,
        commands: &[f64],
        input: &LoadInput,
        work: &mut Work,
        out: &mut [Vector],
    ) {
        let [k1, k2, k3, k4] = &mut work.k;
        let stage = &mut work.stage;
        self.derivative(x0, commands, input, k1);
        axpy(stage, x0, 0.5 * h, k1);
        self.derivative(stage, commands, input, k2);
        axpy(stage, x0, 0.5 * h, k2);
        self.derivative(stage, commands, input, k3);
        axpy(stage, x0, h, k3);
        self.derivative(stage, commands, input, k4);
        for (i, o) in out.iter_mut().enumerate() {
            for j in 0..N {
                o[j] = x0[i][j] + h / 6.0 * (k1[i][j] + 2.0 * k2[i][j] + 2.0 * k3[i][j] + k4[i][j]);
            }
        }
    }

    /// The net force on the shared mass load (springs, external, gravity), N.
    fn load_net_force(&self, x: &[Vector], input: &LoadInput) -> f64 {
        match self.plants[0].mass_load() {
            Some((mass, gravity)) => {
                let springs: f64 = self
                    .plants
                    .iter()
                    .zip(x)
                    .map(|(p, xi)| p.spring_force(xi))
                    .sum();
                springs + input.force - mass * gravity
            }
            None => 0.0,
        }
    }

    /// The hydraulic pistons' stick/slip transitions, decided on the valve flow (the EM
    /// motors' are events of their own).
    fn refresh_hydraulic_motion(&mut self, x: &[Vector]) {
        for (i, plant) in self.plants.iter().enumerate() {
            if plant.has_friction() && !plant.is_em() {
                self.motion[i] = plant.hydraulic_motion(&x[i], self.motion[i]);
            }
        }
    }

    /// Keeps the hydraulic pistons inside their strokes (a sub-step may carry one a little
    /// past its end before its velocity is cut).
    fn clamp_to_strokes(&self, x: &mut [Vector]) {
        for (plant, xi) in self.plants.iter().zip(x.iter_mut()) {
            xi[XM] = plant.clamp_to_stroke(xi[XM]);
        }
    }

    /// Mode transitions decided at the start of a sub-step.
    fn update_modes(&mut self, x: &[Vector], commands: &[f64], input: &LoadInput) {
        for (i, plant) in self.plants.iter().enumerate() {
            if plant.has_friction() && plant.is_em() && self.motion[i] == Motion::Stuck {
                let net = plant.em_net_force_at_rest(&x[i], commands[i]);
                if net.abs() > plant.em_breakaway() {
                    self.motion[i] = direction(net);
                }
            }
        }
        self.refresh_hydraulic_motion(x);
        if self.on_stop && self.load_net_force(x, input) > 0.0 {
            self.on_stop = false;
        }
    }

    /// The event function g (the event happens where g reaches zero from above).
    fn event_value(&self, event: Event, x: &[Vector]) -> f64 {
        match event {
            Event::MotorStops(i) => match self.motion[i] {
                Motion::Forward => x[i][VM],
                Motion::Backward => -x[i][VM],
                Motion::Stuck => 1.0,
            },
            Event::Impact => match self.plants[0].end_stop() {
                Some((stop, _)) if !self.on_stop => x[0][XL] - stop,
                _ => 1.0,
            },
        }
    }

    /// Whether `event` happens during the step from `x0` to `x1`.
    fn happens(&self, event: Event, x0: &[Vector], x1: &[Vector]) -> bool {
        let (g0, g1) = (self.event_value(event, x0), self.event_value(event, x1));
        match event {
            Event::MotorStops(i) => {
                self.plants[i].has_friction()
                    && self.plants[i].is_em()
                    && self.motion[i] != Motion::Stuck
                    && g0 >= 0.0
                    && g1 <= 0.0
                    && !(g0 == 0.0 && g1 == 0.0)
            }
            Event::Impact => g1 < 0.0,
        }
    }

    /// The fraction θ ∈ (0, 1] of a step of length `h` from `x0` at which `event` happens:
    /// the smallest θ found with g ≤ 0.
    fn locate(
        &self,
        event: Event,
        x0: &[Vector],
        h: f64,
        commands: &[f64],
        input: &LoadInput,
        work: &mut Work,
    ) -> f64 {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut trial = std::mem::take(&mut work.trial);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            self.rk4(x0, mid * h, commands, input, work, &mut trial);
            if self.event_value(event, &trial) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        work.trial = trial;
        hi
    }

    /// Actuator `i`'s EM motor has reached zero velocity: stick if the net force cannot break
    /// it loose, else slide the way the net force pushes.
    fn motor_stops(&mut self, i: usize, x: &mut [Vector], command: f64) {
        x[i][VM] = 0.0;
        let plant = &self.plants[i];
        let net = plant.em_net_force_at_rest(&x[i], command);
        self.motion[i] = if net.abs() <= plant.em_breakaway() {
            Motion::Stuck
        } else {
            direction(net)
        };
    }

    /// The load has reached its stop: rebound with the restitution, or come to rest if the
    /// rebound cannot carry it off the stop for a whole sub-step of length `h`.
    fn impact(&mut self, x: &mut [Vector], h: f64, input: &LoadInput) {
        let (Some((stop, restitution)), Some((mass, _))) =
            (self.plants[0].end_stop(), self.plants[0].mass_load())
        else {
            return;
        };
        let rebound = -restitution * x[0][VL].min(0.0);
        for xi in x.iter_mut() {
            xi[XL] = stop;
        }
        let pull_in = (-self.load_net_force(x, input) / mass).max(0.0);
        let (velocity, rests) = if rebound <= pull_in * h {
            (0.0, pull_in > 0.0)
        } else {
            (rebound, false)
        };
        for xi in x.iter_mut() {
            xi[VL] = velocity;
        }
        self.on_stop = rests;
    }

    /// Keeps a mass load at or above its stop if a sub-step ran out of events.
    fn clamp_to_stop(&self, x: &mut [Vector]) {
        if let Some((stop, _)) = self.plants[0].end_stop()
            && x[0][XL] < stop
        {
            for xi in x.iter_mut() {
                xi[XL] = stop;
                xi[VL] = xi[VL].max(0.0);
            }
        }
    }

    /// One sub-step of length `h` with events.
    fn substep(
        &mut self,
        x: &mut [Vector],
        h: f64,
        commands: &[f64],
        input: &LoadInput,
        work: &mut Work,
    ) {
        self.update_modes(x, commands, input);
        let mut remaining = h;
        let mut events = 0;
        let mut x0 = std::mem::take(&mut work.x0);
        let mut x1 = std::mem::take(&mut work.x1);
        loop {
            x0.copy_from_slice(x);
            self.rk4(&x0, remaining, commands, input, work, &mut x1);
            let mut first: Option<(f64, Event)> = None;
            if events < MAX_EVENTS {
                let candidates = (0..self.plants.len())
                    .map(Event::MotorStops)
                    .chain(std::iter::once(Event::Impact));
                for event in candidates {
                    if self.happens(event, &x0, &x1) {
                        let theta = self.locate(event, &x0, remaining, commands, input, work);
                        if first.is_none_or(|(t, _)| theta < t) {
                            first = Some((theta, event));
                        }
                    }
                }
            }
            let Some((theta, event)) = first else {
                x.copy_from_slice(&x1);
                break;
            };
            self.rk4(&x0, theta * remaining, commands, input, work, x);
            match event {
                Event::Impact => self.impact(x, h, input),
                Event::MotorStops(i) => self.motor_stops(i, x, commands[i]),
            }
            remaining -= theta * remaining;
            events += 1;
            if remaining <= 0.0 {
                break;
            }
        }
        work.x0 = x0;
        work.x1 = x1;
        self.clamp_to_stop(x);
        self.clamp_to_strokes(x);
    }
}

/// One or more plants sharing a load, simulated with a fixed period.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Model,
    period: f64,
    integration: Integration,
    x: Vec<Vector>,
    work: Work,
    steps: u64,
    last_commands: Vec<f64>,
    last_input: LoadInput,
    linear: Option<LinearStepper>,
}

fn check_period(period: f64) -> Result<f64, ParamError> {
    positive("sim.period", period, "> 0 s, finite")
}

fn check_substeps(substeps: usize) -> Result<usize, ParamError> {
    if substeps == 0 || substeps > MAX_SUBSTEPS {
        return Err(ParamError {
            field: "sim.substeps",
            problem: ParamProblem::OutOfRange(substeps as f64),
            valid: "1 to 100000",
        });
    }
    Ok(substeps)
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
        Self::coupled(vec![actuator], load, period, substeps)
    }

    /// Several actuators (1 to [`MAX_COUPLED`]) on one shared `load`, each through its own
    /// spring pushing the load towards +x, advanced with [`Simulator::step_coupled`]; the
    /// nonlinear model with `substeps` RK4 sub-steps per `period`. Actuator `i`'s outputs
    /// and state are indexed by its position in `actuators`.
    pub fn coupled(
        actuators: Vec<Actuator>,
        load: Load,
        period: f64,
        substeps: usize,
    ) -> Result<Self, SimError> {
        if actuators.is_empty() || actuators.len() > MAX_COUPLED {
            return Err(SimError::Param(ParamError {
                field: "sim.actuators",
                problem: ParamProblem::OutOfRange(actuators.len() as f64),
                valid: "1 to 16 actuators on one load",
            }));
        }
        let plants = actuators
            .into_iter()
            .map(|a| Plant::new(a, load))
            .collect::<Result<Vec<_>, _>>()?;
        check_period(period)?;
        check_substeps(substeps)?;
        Ok(Self::with(
            plants,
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
            vec![plant],
            period,
            Integration::ExactLinear,
            Some(stepper),
        ))
    }

    fn with(
        plants: Vec<Plant>,
        period: f64,
        integration: Integration,
        linear: Option<LinearStepper>,
    ) -> Self {
        let n = plants.len();
        let mut sim = Self {
            model: Model {
                motion: vec![Motion::Forward; n],
                on_stop: false,
                plants,
            },
            period,
            integration,
            x: vec![[0.0; N]; n],
            work: Work::new(n),
            steps: 0,
            last_commands: vec![0.0; n],
            last_input: LoadInput::default(),
            linear,
        };
        sim.reset();
        sim
    }

    /// The (first) plant being simulated.
    pub fn plant(&self) -> &Plant {
        &self.model.plants[0]
    }

    /// All plants, in the order given to [`Simulator::coupled`].
    pub fn plants(&self) -> &[Plant] {
        &self.model.plants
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

    /// The (first) actuator's state with the load's.
    pub fn state(&self) -> State {
        State::from_vector(&self.x[0], self.model.modes(0))
    }

    /// Actuator `i`'s state with the shared load's; `None` past the last actuator.
    pub fn state_of(&self, i: usize) -> Option<State> {
        let x = self.x.get(i)?;
        Some(State::from_vector(x, self.model.modes(i)))
    }

    /// Sets the (first) actuator's state and the load's: [`Simulator::set_state_of`] for 0.
    pub fn set_state(&mut self, state: &State) -> Result<(), SimError> {
        self.set_state_of(0, state)
    }

    /// Sets actuator `i`'s state and the shared load's (initial conditions). Refused, leaving
    /// the state unchanged, if `i` is past the last actuator, a value is not finite or a
    /// mass load would start below its end stop. A fixed load stays at zero; the motion flag
    /// is taken only for an EM motor with friction (a stuck one gets zero velocity): a
    /// hydraulic piston's follows from its valve flow, a friction-free actuator has none.
    pub fn set_state_of(&mut self, i: usize, state: &State) -> Result<(), SimError> {
        if i >= self.x.len() {
            return Err(SimError::Param(ParamError {
                field: "sim.actuator",
                problem: ParamProblem::OutOfRange(i as f64),
                valid: "an index below the number of actuators",
            }));
        }
        let mut x = state.to_vector();
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(SimError::Param(ParamError {
                field: "sim.state",
                problem: ParamProblem::NotFinite(*v),
                valid: "finite values",
            }));
        }
        let plant = &self.model.plants[i];
        let stop = plant.end_stop();
        if let Some((stop, _)) = stop
            && x[XL] < stop
        {
            return Err(SimError::Param(ParamError {
                field: "sim.state.load_position",
                problem: ParamProblem::OutOfRange(x[XL]),
                valid: "at or above the end stop",
            }));
        }
        if plant.load_is_fixed() {
            x[XL] = 0.0;
            x[VL] = 0.0;
        }
        let motion = if plant.has_friction() {
            state.motor_motion
        } else {
            Motion::Forward
        };
        if plant.has_friction() && plant.is_em() && motion == Motion::Stuck {
            x[VM] = 0.0;
        }
        let on_stop = state.load_on_stop && stop.is_some();
        if on_stop {
            x[VL] = 0.0;
        }
        self.x[i] = x;
        self.model.motion[i] = motion;
        self.model.on_stop = on_stop;
        for xj in self.x.iter_mut() {
            xj[XL] = x[XL];
            xj[VL] = x[VL];
        }
        self.model.refresh_hydraulic_motion(&self.x);
        Ok(())
    }

    /// Back to rest ([`Plant::rest_state`]) at time zero.
    pub fn reset(&mut self) {
        for (i, plant) in self.model.plants.iter().enumerate() {
            let rest = plant.rest_state();
            self.x[i] = rest.to_vector();
            self.model.motion[i] = rest.motor_motion;
            self.model.on_stop = rest.load_on_stop;
        }
        self.steps = 0;
        self.last_commands.fill(0.0);
        self.last_input = LoadInput::default();
    }

    /// The (first) actuator's outputs at the current state with the last command (zero
    /// before the first step).
    pub fn outputs(&self) -> Outputs {
        self.outputs_of(0).unwrap_or_default()
    }

    /// Actuator `i`'s outputs at the current state with its last command; `None` past the
    /// last actuator.
    pub fn outputs_of(&self, i: usize) -> Option<Outputs> {
        let x = self.x.get(i)?;
        let command = self.last_commands[i];
        Some(match &self.linear {
            None => self.model.plants[i].outputs(x, self.model.modes(i), command, &self.last_input),
            Some(lin) => {
                let (motor_velocity, drive) = self.model.plants[i].linear_drive(x, command);
                let deflection = x[XM] - x[XL];
                Outputs {
                    spring_deflection: deflection,
                    spring_force: lin.stiffness * deflection,
                    motor_position: x[XM],
                    motor_velocity,
                    load_position: x[XL],
                    load_velocity: x[VL],
                    drive,
                }
            }
        })
    }

    /// Advances one period with the drive `command` (velocity command m/s, valve current A
    /// or motor force N, by kind) held constant and the load boundary `input`, and returns the
    /// outputs at the end of the period. A non-finite input, or a simulator of several
    /// actuators (use [`Simulator::step_coupled`]), is refused and changes nothing.
    pub fn step(&mut self, command: f64, input: &LoadInput) -> Result<Outputs, InputError> {
        let mut out = [Outputs::default()];
        self.step_coupled(&[command], input, &mut out)?;
        Ok(out[0])
    }

    /// Advances one period with one command per actuator held constant and the load
    /// boundary `input`, writing each actuator's outputs at the end of the period into
    /// `outputs`. Refused, changing nothing, if an input is not finite or `commands` or
    /// `outputs` do not have one entry per actuator.
    pub fn step_coupled(
        &mut self,
        commands: &[f64],
        input: &LoadInput,
        outputs: &mut [Outputs],
    ) -> Result<(), InputError> {
        let n = self.x.len();
        for got in [commands.len(), outputs.len()] {
            if got != n {
                return Err(InputError::WrongCount { expected: n, got });
            }
        }
        let named = [
            ("load.position", input.position),
            ("load.velocity", input.velocity),
            ("load.force", input.force),
        ];
        let all = commands.iter().map(|&c| ("command", c)).chain(named);
        for (name, value) in all {
            if !value.is_finite() {
                return Err(InputError::NotFinite { input: name, value });
            }
        }
        if self.model.plants[0].load_is_prescribed() {
            for xi in self.x.iter_mut() {
                xi[XL] = input.position;
                xi[VL] = input.velocity;
            }
        }
        match self.integration {
            Integration::ExactLinear => self.step_linear(commands[0], input),
            Integration::Rk4 { substeps } => {
                let h = self.period / substeps as f64;
                for _ in 0..substeps {
                    self.model
                        .substep(&mut self.x, h, commands, input, &mut self.work);
                }
            }
        }
        self.model.refresh_hydraulic_motion(&self.x);
        self.steps += 1;
        self.last_commands.copy_from_slice(commands);
        self.last_input = *input;
        for (i, out) in outputs.iter_mut().enumerate() {
            *out = self.outputs_of(i).unwrap_or_default();
        }
        Ok(())
    }

    fn step_linear(&mut self, command: f64, input: &LoadInput) {
        let prescribed = self.model.plants[0].load_is_prescribed();
        let Some(lin) = self.linear.as_mut() else {
            return;
        };
        let x = &mut self.x[0];
        let boundary = if prescribed {
            input.position
        } else {
            input.force
        };
        let u = [command, boundary, 1.0];
        let rate = [0.0, if prescribed { input.velocity } else { 0.0 }, 0.0];
        for (zi, &full) in lin.z.iter_mut().zip(&lin.layout) {
            *zi = x[full];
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
            x[full] = v;
        }
        if prescribed {
            x[XL] = input.position + input.velocity * self.period;
            x[VL] = input.velocity;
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

/// out = x + a·y, for every actuator.
fn axpy(out: &mut [Vector], x: &[Vector], a: f64, y: &[Vector]) {
    for ((o, xi), yi) in out.iter_mut().zip(x).zip(y) {
        for j in 0..N {
            o[j] = xi[j] + a * yi[j];
        }
    }
}
