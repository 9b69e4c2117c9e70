//! The per-actuator supervisor: limits, timeouts, drive faults, latched fault codes, and
//! the directive that tells the daemon what to command.
//!
//! States: `Off → BringingUp → Ready → Enabled`, any active state `→ Fault` on a fault,
//! `Fault → BringingUp` via [`Supervisor::clear`] once every latched cause is gone (the
//! fault reaction has disabled the drive, so it must be brought up again).
//!
//! Every fault of an actuator lives here, also those the daemon detects itself (a bus that
//! went bus-off or down, a failed bring-up, a lost client, a drive that rebooted): the
//! daemon reports those events through [`Supervisor::report`], so there is one latch, one
//! clear and one answer to "what does the clear wait for" ([`Supervisor::waiting_for`]).
//!
//! Clear conditions: a fault clears once its condition is absent in the last evaluated
//! cycle. A condition that only means something while the loop tracks a setpoint (a stale
//! setpoint) never holds a clear back: after the fault nothing is
//! tracked, and enabling again needs a fresh setpoint anyway. Events (bring-up failed,
//! client lost, drive restarted) have no lasting condition: a clear always takes them (a
//! bring-up that fails again latches again).
//!
//! What is watched in which state:
//!
//! | condition                         | BringingUp | Ready | Enabled |
//! |-----------------------------------|:----------:|:-----:|:-------:|
//! | drive fault (statusword), EMCY    | ✓          | ✓     | ✓       |
//! | sensor frame missing N cycles     |            | ✓     | ✓       |
//! | sensor values non-finite          |            | ✓     | ✓       |
//! | drive heartbeat older than timeout|            | ✓     | ✓       |
//! | bus off or down                   | ✓          | ✓     | ✓       |
//! | force / deflection / motor limits |            | ✓     | ✓       |
//! | setpoint older than timeout       |            |       | ✓       |
//!
//! Fault reactions (directive while in `Fault`): sensor, heartbeat, drive-fault, EMCY, bus,
//! bring-up and drive-restart faults disable the drive at once (without a trustworthy force or a listening drive a
//! closed-loop zero force is impossible); a stale setpoint and limit violations follow their
//! configured [`Reaction`] (a lost client that of a stale setpoint), by default [`Reaction::ZeroForceThenDisable`]: closed-loop zero
//! force (the SEA's backdrivable safe state, thesis eqs. 3.14/5.8) for the configured safe
//! stop time, then disable. Zero force is only commanded if the fault struck in `Enabled`
//! (otherwise the drive is not enabled) and as long as every latched fault allows it.
//!
//! There is no shared state: each actuator owns its `Supervisor` by value.

use crate::error::{ConfigError, non_negative, positive};
use crate::interval::Interval;
use core::fmt;

/// What can go wrong with an actuator. The discriminant is the fault's stable code and its
/// bit position in a [`FaultSet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FaultKind {
    /// No sensor frame for `sensor_missing_cycles` consecutive cycles.
    SensorMissing = 0,
    /// A sensor frame with a non-finite force, deflection or motor position.
    SensorInvalid = 1,
    /// Drive heartbeat older than the timeout.
    HeartbeatLost = 2,
    /// Setpoint older than the timeout while enabled.
    SetpointStale = 3,
    /// The drive's statusword reports a fault.
    DriveFault = 4,
    /// The drive sent an EMCY with a non-zero error code.
    Emcy = 5,
    /// |spring force| above the limit.
    ForceLimit = 6,
    /// Spring deflection outside its range (bottoming).
    DeflectionLimit = 7,
    /// Motor position outside its range.
    MotorPositionLimit = 8,
    /// The law's command sat clamped at the command limit for the configured number of
    /// consecutive cycles ([`Limits::max_saturated_cycles`]).
    CommandSaturated = 9,
    /// The actuator's bus went bus-off or its interface down (nothing can be sent).
    BusError = 10,
    /// Bringing the drive up failed after its retries (reported by the daemon).
    BringUpFailed = 11,
    /// The client that owned the actuator died (reported by the daemon).
    ClientLost = 12,
    /// The drive rebooted or lost its set-up and was configured again (reported by the
    /// daemon).
    DriveRestarted = 13,
}

impl FaultKind {
    /// All kinds, in code order.
    pub const ALL: [Self; 14] = [
        Self::SensorMissing,
        Self::SensorInvalid,
        Self::HeartbeatLost,
        Self::SetpointStale,
        Self::DriveFault,
        Self::Emcy,
        Self::ForceLimit,
        Self::DeflectionLimit,
        Self::MotorPositionLimit,
        Self::CommandSaturated,
        Self::BusError,
        Self::BringUpFailed,
        Self::ClientLost,
        Self::DriveRestarted,
    ];

    /// The stable numeric code (also the bit index in [`FaultSet`]).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The kind with that code.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }
}

/// A set of [`FaultKind`]s as bits (`1 << code`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultSet(u16);

impl FaultSet {
    /// The empty set.
    pub const EMPTY: Self = Self(0);

    /// The set with one kind.
    #[inline]
    pub fn of(kind: FaultKind) -> Self {
        Self(1 << kind.code())
    }

    /// The raw bits.
    #[inline]
    pub fn bits(self) -> u16 {
        self.0
    }

    /// True if `kind` is in the set.
    #[inline]
    pub fn contains(self, kind: FaultKind) -> bool {
        self.0 & (1 << kind.code()) != 0
    }

    /// True if no kind is in the set.
    #[inline]
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Adds `kind`.
    #[inline]
    pub fn insert(&mut self, kind: FaultKind) {
        self.0 |= 1 << kind.code();
    }

    /// Union.
    #[inline]
    pub fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Intersection.
    #[inline]
    pub fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// The lowest-coded kind in the set.
    pub fn first(self) -> Option<FaultKind> {
        FaultKind::ALL.into_iter().find(|k| self.contains(*k))
    }
}

/// Latched faults: everything seen since the last clear, which came first, and the first
/// EMCY error code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultRecord {
    /// Every fault latched since the last clear.
    pub latched: FaultSet,
    /// The first fault (of several in the same cycle: the lowest code).
    pub first: Option<FaultKind>,
    /// The first non-zero EMCY error code (CiA 301), if an EMCY was latched.
    pub emcy_code: Option<u16>,
}

/// Supervisor states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Not talking to the drive.
    Off,
    /// The daemon is bringing the drive up (NMT, SDO, CiA 402).
    BringingUp,
    /// Drive up and monitored, not commanded (drive disabled).
    Ready,
    /// The force loop runs.
    Enabled,
    /// A fault is latched.
    Fault,
}

/// What the daemon commands this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Directive {
    /// Run the law with the setpoint's `F_d` and send its command.
    Track,
    /// Run the law with `F_d = 0` and send its command (closed-loop zero force).
    ZeroForce,
    /// Command zero and disable the drive (CiA 402 disable operation).
    Disable,
}

/// How a fault class is reacted to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reaction {
    /// Closed-loop zero force for the safe stop time, then disable.
    #[default]
    ZeroForceThenDisable,
    /// Disable at once.
    Disable,
}

/// Force, deflection, motor-position and command-saturation limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest allowed |spring force|, N.
    pub max_force: f64,
    /// Allowed spring deflection (short of bottoming), m.
    pub deflection: Interval,
    /// Allowed motor position, m.
    pub motor_position: Interval,
    /// Consecutive cycles the command may sit clamped at the command limit before that is a
    /// fault ([`FaultKind::CommandSaturated`]); `None`: never (saturation is the normal
    /// large-force regime of thesis §5.3, so it is opt-in). ≥ 1.
    pub max_saturated_cycles: Option<u32>,
}

impl Limits {
    /// The limit violations of one reading (empty for in-range values; NaN violates).
    #[inline]
    pub fn violations(&self, reading: &SensorReading) -> FaultSet {
        let mut set = FaultSet::EMPTY;
        if reading.force.is_nan() || reading.force.abs() > self.max_force {
            set.insert(FaultKind::ForceLimit);
        }
        if !self.deflection.contains(reading.deflection) {
            set.insert(FaultKind::DeflectionLimit);
        }
        if !self.motor_position.contains(reading.motor_position) {
            set.insert(FaultKind::MotorPositionLimit);
        }
        set
    }
}

/// Configuration of a [`Supervisor`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    /// Loop period, s (to turn the safe stop time into cycles).
    pub period: f64,
    /// Consecutive missing sensor frames that make a fault (≥ 1).
    pub sensor_missing_cycles: u32,
    /// Largest allowed drive heartbeat age, s.
    pub heartbeat_timeout: f64,
    /// Largest allowed setpoint age while enabled, s.
    pub setpoint_timeout: f64,
    /// Reaction to a stale setpoint.
    pub stale_reaction: Reaction,
    /// Reaction to a force, deflection or motor-position limit violation.
    pub limit_reaction: Reaction,
    /// Duration of the zero-force phase before disabling, s (rounded to whole cycles).
    pub safe_stop_time: f64,
    /// The limits.
    pub limits: Limits,
}

/// One spring/motor sensor frame, already estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Spring force `F_l`, N.
    pub force: f64,
    /// Spring deflection, m.
    pub deflection: f64,
    /// Motor position, m.
    pub motor_position: f64,
}

impl SensorReading {
    fn is_finite(&self) -> bool {
        self.force.is_finite() && self.deflection.is_finite() && self.motor_position.is_finite()
    }
}

/// Everything the supervisor needs to know about one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInput {
    /// This cycle's sensor frame, `None` when it did not arrive in the sync window.
    pub sensor: Option<SensorReading>,
    /// Time since the drive's last heartbeat, s (`f64::INFINITY` if none yet).
    pub heartbeat_age: f64,
    /// Time since the newest accepted setpoint, s (`f64::INFINITY` if none yet).
    pub setpoint_age: f64,
    /// The statusword's fault bit.
    pub drive_fault: bool,
    /// Whether the actuator's bus carries frames (false: bus-off or interface down).
    pub bus_ok: bool,
    /// The error code of an EMCY received this cycle (CiA 301; 0x0000 = error reset).
    pub emcy: Option<u16>,
}

/// The supervisor's answer for one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SupervisorOutput {
    /// State after this cycle.
    pub state: State,
    /// What to command.
    pub directive: Directive,
    /// The latched faults.
    pub faults: FaultRecord,
    /// The conditions present this cycle (whether or not watched in this state).
    pub active: FaultSet,
    /// True on the cycle the directive leaves `Disable`: reset the law first.
    pub reset_law: bool,
}

/// A request the state machine refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransitionError {
    /// The request does not apply in this state.
    WrongState {
        /// The state the supervisor is in.
        state: State,
    },
    /// Enable refused: these conditions are present now.
    ConditionsPresent(FaultSet),
    /// Clear refused: the causes of these latched faults persist.
    CausePersists(FaultSet),
}

impl TransitionError {
    /// The fault conditions the request waits for (empty for a wrong state).
    pub fn waiting_for(&self) -> FaultSet {
        match *self {
            Self::WrongState { .. } => FaultSet::EMPTY,
            Self::ConditionsPresent(set) | Self::CausePersists(set) => set,
        }
    }
}

impl fmt::Display for TransitionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WrongState { state } => write!(f, "request not valid in state {state:?}"),
            Self::ConditionsPresent(s) => {
                write!(
                    f,
                    "enable refused: fault conditions present (bits {:#06x})",
                    s.bits()
                )
            }
            Self::CausePersists(s) => {
                write!(f, "clear refused: causes persist (bits {:#06x})", s.bits())
            }
        }
    }
}

/// The per-actuator supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor {
    config: SupervisorConfig,
    safe_stop_cycles: u32,
    state: State,
    record: FaultRecord,
    missing: u32,
    saturated: u32,
    emcy_active: bool,
    emcy_code: u16,
    active: FaultSet,
    zero_force_left: u32,
    last_directive: Directive,
}

/// Faults whose reaction is always an immediate disable.
const DISABLE_AT_ONCE: u16 = (1 << FaultKind::SensorMissing as u8)
    | (1 << FaultKind::SensorInvalid as u8)
    | (1 << FaultKind::HeartbeatLost as u8)
    | (1 << FaultKind::DriveFault as u8)
    | (1 << FaultKind::Emcy as u8)
    | (1 << FaultKind::BusError as u8)
    | (1 << FaultKind::BringUpFailed as u8)
    | (1 << FaultKind::DriveRestarted as u8);
const LIMITS: u16 = (1 << FaultKind::ForceLimit as u8)
    | (1 << FaultKind::DeflectionLimit as u8)
    | (1 << FaultKind::MotorPositionLimit as u8)
    | (1 << FaultKind::CommandSaturated as u8);
/// Watched while bringing up: the drive's own reports and the bus.
const BRING_UP: u16 = (1 << FaultKind::DriveFault as u8)
    | (1 << FaultKind::Emcy as u8)
    | (1 << FaultKind::BusError as u8);
const STALE: u16 = 1 << FaultKind::SetpointStale as u8;
/// Faults with the stale setpoint's reaction: nobody commands the actuator any more.
const UNCOMMANDED: u16 = STALE | (1 << FaultKind::ClientLost as u8);
/// Conditions that only mean something while a setpoint is tracked: they never hold a clear
/// back. (A saturated command does: the zero-force phase runs the law too, and a loop that
/// cannot hold zero force is a cause worth waiting for; once disabled it is not saturated.)
const TRACKING_ONLY: u16 = STALE;

impl Supervisor {
    /// Validates the configuration; starts in `Off`.
    pub fn new(config: SupervisorConfig) -> Result<Self, ConfigError> {
        let period = positive("period", config.period)?;
        if config.sensor_missing_cycles == 0 {
            return Err(ConfigError::NotPositive {
                field: "sensor_missing_cycles",
                value: 0.0,
            });
        }
        positive("heartbeat_timeout", config.heartbeat_timeout)?;
        positive("setpoint_timeout", config.setpoint_timeout)?;
        let stop = non_negative("safe_stop_time", config.safe_stop_time)?;
        positive("max_force", config.limits.max_force)?;
        if config.limits.max_saturated_cycles == Some(0) {
            return Err(ConfigError::NotPositive {
                field: "max_saturated_cycles",
                value: 0.0,
            });
        }
        let cycles = stop / period + 0.5;
        if cycles >= f64::from(u32::MAX) {
            return Err(ConfigError::OutOfRange {
                field: "safe_stop_time",
                value: stop,
                min: 0.0,
                max: f64::from(u32::MAX) * period,
            });
        }
        Ok(Self {
            config,
            safe_stop_cycles: cycles as u32,
            state: State::Off,
            record: FaultRecord::default(),
            missing: 0,
            saturated: 0,
            emcy_active: false,
            emcy_code: 0,
            active: FaultSet::EMPTY,
            zero_force_left: 0,
            last_directive: Directive::Disable,
        })
    }

    /// The safe stop time in whole cycles.
    pub fn safe_stop_cycles(&self) -> u32 {
        self.safe_stop_cycles
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The latched faults.
    pub fn faults(&self) -> FaultRecord {
        self.record
    }

    /// Evaluates one cycle.
    pub fn step(&mut self, input: &CycleInput) -> SupervisorOutput {
        self.active = self.conditions(input);
        let watched = match self.state {
            State::Off => FaultSet::EMPTY,
            State::BringingUp => FaultSet(BRING_UP),
            State::Ready => FaultSet(!STALE),
            State::Enabled => FaultSet(u16::MAX),
            // Staleness does not matter once faulted (nothing is tracked).
            State::Fault => FaultSet(!STALE),
        };
        let new = self.active.intersection(watched);
        if !new.is_empty() {
            self.latch(new);
        }
        let directive = self.directive();
        let reset_law =
            directive != Directive::Disable && self.last_directive == Directive::Disable;
        self.last_directive = directive;
        SupervisorOutput {
            state: self.state,
            directive,
            faults: self.record,
            active: self.active,
            reset_law,
        }
    }

    /// Reports whether the command the daemon computed after the last [`step`](Self::step)
    /// was clamped at the command limit; consecutive clamped cycles are counted into the next
    /// step's conditions. Report `false` for cycles without a law step.
    pub fn note_command(&mut self, saturated: bool) {
        self.saturated = if saturated {
            self.saturated.saturating_add(1)
        } else {
            0
        };
    }

    /// The fault conditions present in this input (independent of the state).
    fn conditions(&mut self, input: &CycleInput) -> FaultSet {
        let mut set = FaultSet::EMPTY;
        match &input.sensor {
            None => {
                self.missing = self.missing.saturating_add(1);
            }
            Some(reading) => {
                self.missing = 0;
                if reading.is_finite() {
                    set = set.union(self.config.limits.violations(reading));
                } else {
                    set.insert(FaultKind::SensorInvalid);
                }
            }
        }
        if self.missing >= self.config.sensor_missing_cycles {
            set.insert(FaultKind::SensorMissing);
        }
        if self
            .config
            .limits
            .max_saturated_cycles
            .is_some_and(|max| self.saturated >= max)
        {
            set.insert(FaultKind::CommandSaturated);
        }
        if input.heartbeat_age.is_nan() || input.heartbeat_age > self.config.heartbeat_timeout {
            set.insert(FaultKind::HeartbeatLost);
        }
        if input.setpoint_age.is_nan() || input.setpoint_age > self.config.setpoint_timeout {
            set.insert(FaultKind::SetpointStale);
        }
        if input.drive_fault {
            set.insert(FaultKind::DriveFault);
        }
        if !input.bus_ok {
            set.insert(FaultKind::BusError);
        }
        match input.emcy {
            Some(0) => self.emcy_active = false,
            Some(code) => {
                self.emcy_active = true;
                self.emcy_code = code;
            }
            None => {}
        }
        if self.emcy_active {
            set.insert(FaultKind::Emcy);
        }
        set
    }

    /// Latches `new` faults; the first transition into `Fault` arms the zero-force phase.
    fn latch(&mut self, new: FaultSet) {
        if self.record.first.is_none() {
            self.record.first = new.first();
        }
        if new.contains(FaultKind::Emcy) && self.record.emcy_code.is_none() {
            self.record.emcy_code = Some(self.emcy_code);
        }
        self.record.latched = self.record.latched.union(new);
        if self.state != State::Fault {
            self.zero_force_left = if self.state == State::Enabled {
                self.safe_stop_cycles
            } else {
                0
            };
            self.state = State::Fault;
        }
    }

    /// The directive for the current state and record; counts the zero-force phase down.
    fn directive(&mut self) -> Directive {
        match self.state {
            State::Off | State::BringingUp | State::Ready => Directive::Disable,
            State::Enabled => Directive::Track,
            State::Fault => {
                if self.zero_force_left > 0 && self.zero_force_allowed() {
                    self.zero_force_left -= 1;
                    Directive::ZeroForce
                } else {
                    self.zero_force_left = 0;
                    Directive::Disable
                }
            }
        }
    }

    /// True if every latched fault's reaction allows the zero-force phase.
    fn zero_force_allowed(&self) -> bool {
        let latched = self.record.latched.bits();
        let c = &self.config;
        latched & DISABLE_AT_ONCE == 0
            && (latched & UNCOMMANDED == 0 || c.stale_reaction == Reaction::ZeroForceThenDisable)
            && (latched & LIMITS == 0 || c.limit_reaction == Reaction::ZeroForceThenDisable)
    }

    /// Latches a fault the daemon detected itself ([`FaultKind::BringUpFailed`],
    /// [`FaultKind::ClientLost`], [`FaultKind::DriveRestarted`]; any kind is accepted) in
    /// any state but `Off`; its reaction starts with the next [`step`](Self::step).
    pub fn report(&mut self, kind: FaultKind) {
        if self.state != State::Off {
            self.latch(FaultSet::of(kind));
        }
    }

    /// The latched faults whose conditions were present in the last evaluated cycle: what a
    /// [`clear`](Self::clear) waits for (empty: a clear would succeed).
    pub fn waiting_for(&self) -> FaultSet {
        FaultSet(self.active.bits() & self.record.latched.bits() & !TRACKING_ONLY)
    }

    /// `Off → BringingUp`: the daemon starts bringing the drive up.
    pub fn begin_bring_up(&mut self) -> Result<(), TransitionError> {
        self.transition(State::Off, State::BringingUp)
    }

    /// `BringingUp → Ready`: the drive is up and its frames flow. The missing-frame count
    /// restarts here, so frames that were absent during bring-up do not count.
    pub fn bring_up_complete(&mut self) -> Result<(), TransitionError> {
        self.transition(State::BringingUp, State::Ready)?;
        self.missing = 0;
        Ok(())
    }

    /// `Ready → Enabled`, refused while any fault condition was present in the last cycle
    /// (including a stale setpoint: enable only with a fresh setpoint).
    pub fn enable(&mut self) -> Result<(), TransitionError> {
        if self.state != State::Ready {
            return Err(TransitionError::WrongState { state: self.state });
        }
        if !self.active.is_empty() {
            return Err(TransitionError::ConditionsPresent(self.active));
        }
        self.state = State::Enabled;
        Ok(())
    }

    /// `Enabled → Ready` (also accepted in `Ready`).
    pub fn disable(&mut self) -> Result<(), TransitionError> {
        match self.state {
            State::Enabled | State::Ready => {
                self.state = State::Ready;
                Ok(())
            }
            state => Err(TransitionError::WrongState { state }),
        }
    }

    /// Any state but `Fault` → `Off` (the daemon stops talking to the drive). A latched
    /// fault stays latched (and the state `Fault`) until cleared.
    pub fn shut_down(&mut self) {
        if self.state != State::Fault {
            self.state = State::Off;
        }
    }

    /// `Fault → BringingUp`, accepted only when the causes of all latched faults are gone
    /// in the last evaluated cycle ([`waiting_for`](Self::waiting_for) is empty). Clears the
    /// record.
    ///
    /// A drive fault persists until the drive accepts a CiA 402 fault reset, and an EMCY
    /// until the drive sends EMCY 0x0000 (error reset, CiA 301): the daemon sends the fault
    /// reset on a clear request and retries `clear` when the statusword shows it worked.
    pub fn clear(&mut self) -> Result<(), TransitionError> {
        if self.state != State::Fault {
            return Err(TransitionError::WrongState { state: self.state });
        }
        let persisting = self.waiting_for();
        if !persisting.is_empty() {
            return Err(TransitionError::CausePersists(persisting));
        }
        self.record = FaultRecord::default();
        self.zero_force_left = 0;
        self.state = State::BringingUp;
        Ok(())
    }

    fn transition(&mut self, from: State, to: State) -> Result<(), TransitionError> {
        if self.state == from {
            self.state = to;
            Ok(())
        } else {
            Err(TransitionError::WrongState { state: self.state })
        }
    }
}
