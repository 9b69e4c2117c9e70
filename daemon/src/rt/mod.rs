//! The RT core: the cycle of DESIGN.md §2 over one or more buses.
//!
//! [`RtCore::new`] (not RT: it allocates) turns an [`RtPlan`] into fixed per-bus and
//! per-actuator state; after that nothing here allocates, locks (but inside the loopback
//! bus of `--sim` and tests), logs or panics, and every loop is bounded. One cycle:
//!
//! 1. wait for the deadline ([`RtCore::run`]: `clock_nanosleep` to an absolute CLOCK_MONOTONIC
//!    deadline in realtime pacing; at once in lockstep pacing);
//! 2. [`RtCore::begin_cycle`]: take the newest setpoints ([`SetpointSource::drain`]; header,
//!    ownership and bounds checked, rejections counted per actuator); send SYNC on every bus;
//! 3. [`RtCore::collect`]: receive until every started drive's TPDO1 arrived or the sync
//!    window closes (a missing TPDO is counted, never waited for past the window); heartbeats,
//!    EMCYs and SDO responses are taken on the way, and what is already queued after the
//!    last TPDO too;
//! 4. [`RtCore::end_cycle`]: per actuator decode → force estimate → supervisor → law →
//!    command (with the bring-up step of [`drive`] while the drive is not up); 5. send the
//!    RPDOs; 6. publish telemetry and notify the cycle event ([`TelemetrySink`]); 7. account
//!    timing; 8. apply the queued [`RtCommand`]s, one [`RtReply`] each.
//!
//! Tests and the benchmark drive the three phases themselves (with the emulator polled in
//! between, so a run is deterministic); [`RtCore::run`] is the loop the daemon's RT thread
//! runs. [`RtCore::request_shutdown`] starts the shutdown sequence of issue 5 item 6: zero
//! force on enabled actuators, then CiA 402 disable voltage, then NMT stop, each on the wire.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod clock;
pub mod drive;
pub mod events;

use std::time::{Duration, Instant};

use sea_bus::{BusError, BusState, CanBus};
use sea_config::Pacing;
use sea_config::profile::MAX_TPDOS;
use sea_control::{
    CycleInput, Directive, FaultKind, FaultSet, ForceEstimator, ForceLaw, GainSchedule, LawInput,
    LawKind, PGains, PdGains, PiGains, SensorReading, State, Supervisor, load_position,
};
use sea_protocol::cia402::{ControlCommand, Controlword, DriveState, Goal, next_step};
use sea_protocol::cob::{Cob, NodeId, PdoChannel, PdoDirection, PdoNumber};
use sea_protocol::frame::{CanId, Frame, FrameKind};
use sea_protocol::heartbeat::NmtState;
use sea_protocol::message::{Message, decode, encode};
use sea_protocol::nmt::{NmtCommand, NmtCommandSpecifier, NmtTarget};
use sea_protocol::pdo::Pdo;
use sea_protocol::pdo_map::PdoMap;
use sea_protocol::reference_node::{Command, Feedback, FeedbackParts};
use sea_protocol::shm::MAX_ACTUATORS;
use sea_protocol::shm::control::{ControlResult, Gains};
use sea_protocol::shm::setpoint::{
    ActuatorSetpoint, Setpoint, SetpointBounds, SetpointFrame, SetpointMode,
};
use sea_protocol::shm::telemetry::{
    ActuatorState, ActuatorTelemetry, BringUpPhase, BusHealth, DRIVE_STATE_UNKNOWN, FaultFlags,
    TelemetryFrame,
};
use sea_protocol::signal::SignalMap;
use sea_protocol::sync::Sync;

use crate::ports::{
    COMMAND_QUEUE_CAPACITY, ReleaseReason, RtCommand, RtPorts, RtReply, SetpointSource,
    TelemetrySink,
};
use crate::rtconfig::RtPlan;

use drive::{BringUp, BringUpError, Event, Observed, Phase, ready_controlword};
use events::{EventDetector, EventSender, Refusal};

/// Consecutive cycles a bus must look bus-off (nothing received, and the controller reported
/// bus-off or the SYNC could not be queued) before it counts as bus-off: one full transmit
/// queue is no bus-off.
pub const BUS_OFF_CYCLES: u32 = 3;

/// Frames received per bus per cycle at most (a flood cannot keep the loop busy past it).
pub const MAX_FRAMES_PER_BUS_PER_CYCLE: usize = 512;

/// How long a lockstep cycle waits for the drives' TPDOs (wall time): lockstep starts the
/// next cycle when the emulator has answered, whatever the machine's load; a drive that
/// does not answer within this bound is counted missing as in realtime pacing.
pub const LOCKSTEP_COLLECT_TIMEOUT: Duration = Duration::from_millis(100);

/// Cycles the shutdown sequence holds closed-loop zero force on enabled actuators.
pub const SHUTDOWN_ZERO_FORCE_S: f64 = 0.05;

/// Cycles the shutdown sequence sends *disable voltage* before NMT stop, at most.
pub const SHUTDOWN_DISABLE_CYCLES: u32 = 10;

/// How long a clear-faults request keeps retrying the drive's fault reset, s.
pub const CLEAR_RETRY_S: f64 = 0.5;

/// How long after a failed automatic bring-up (bus back, drive rebooted) the next one
/// starts, s.
pub const RECOVERY_RETRY_S: f64 = 1.0;

/// Automatic bring-ups of a drive per recovery at most; after the last one fails the drive
/// waits for a clear (BRING_UP_FAILED).
pub const MAX_RECOVERY_ATTEMPTS: u8 = 5;

/// Options of the core that are not in the plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CoreOptions {
    /// Identifies this run (telemetry's `daemon_epoch`; never 0).
    pub daemon_epoch: u64,
    /// [`DegradedFlags`](sea_protocol::shm::telemetry::DegradedFlags) bits of the RT
    /// bring-up, shown in every telemetry frame.
    pub degraded: u32,
}

/// Why the core could not be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BuildError {
    /// The number of bus endpoints differs from the plan's buses.
    BusCount {
        /// The plan's buses.
        expected: usize,
        /// The endpoints given.
        given: usize,
    },
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BusCount { expected, given } => write!(
                f,
                "the plan has {expected} buses but {given} bus endpoints were given"
            ),
        }
    }
}

impl std::error::Error for BuildError {}

/// Per-bus counters (not in the contract's telemetry; for status and tests).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusCounters {
    /// Frames received.
    pub received: u64,
    /// Frames sent.
    pub sent: u64,
    /// Sends that failed (queue full, bus-off, interface down).
    pub send_errors: u64,
    /// Frames no actuator of this bus could be charged with (undecodable, unknown node).
    pub rejected: u64,
    /// Cycles that stopped receiving at [`MAX_FRAMES_PER_BUS_PER_CYCLE`].
    pub receive_limit_hits: u64,
    /// Times the bus went bad (bus-off or down) and came back.
    pub recoveries: u64,
}

const NO_ACTUATOR: u8 = u8::MAX;

struct BusRt<B> {
    bus: B,
    /// Actuator index by node id (0–127), [`NO_ACTUATOR`] if none.
    by_node: [u8; 128],
    /// This bus's actuators.
    actuators: [u8; MAX_ACTUATORS],
    count: usize,
    counters: BusCounters,
    /// The bus as the daemon judges it, from what it can send and receive (see
    /// [`BusRt::judge`]).
    health: BusHealth,
    /// The interface reported down, and nothing was sent or received since.
    down: bool,
    /// This cycle's SYNC could not be sent for bus-off or a full transmit queue.
    blocked: bool,
    /// Frames received this cycle.
    received: usize,
    /// Consecutive cycles that looked bus-off.
    off_cycles: u32,
    /// The controller's bus-off reports (`BusStatus::bus_off_events`) at the last judge.
    off_reports: u64,
    /// The bus-off reports that frames received after them contradict: a controller that
    /// receives is on the bus.
    off_reports_contradicted: u64,
    /// When sead's heartbeat last went out on this bus, core time (s).
    heartbeat_sent: Option<f64>,
}

impl<B: CanBus> BusRt<B> {
    /// Notes a send's outcome for the bus's health.
    fn note_send(&mut self, result: Result<(), BusError>) {
        match result {
            Ok(()) => {
                self.counters.sent = self.counters.sent.saturating_add(1);
                self.down = false;
            }
            Err(e) => {
                self.counters.send_errors = self.counters.send_errors.saturating_add(1);
                match e {
                    BusError::InterfaceDown => self.down = true,
                    BusError::BusOff | BusError::TxQueueFull => self.blocked = true,
                    _ => {}
                }
            }
        }
    }

    /// The bus's health after this cycle's sends and receives. Evidence first: a bus that
    /// takes our frames and delivers others' is on the bus, whatever an error frame claimed
    /// (an error frame can be forged by any local process with a raw socket, and a real
    /// bus-off controller receives nothing). Bus-off: for [`BUS_OFF_CYCLES`] cycles in a
    /// row the SYNC could not be queued, or the controller said bus-off and nothing
    /// arrived. Down: the kernel said so and nothing got through since. Error-warning or
    /// -passive (or a bus-off report contradicted by arriving frames) is degraded: frames
    /// flow, the timeouts watch for losses.
    fn judge(&mut self) -> BusHealth {
        if self.received > 0 {
            self.down = false;
        }
        let status = self.bus.status();
        let state = status.state;
        // Frames received in a cycle after the last bus-off report contradict it for good
        // (the state stays bus-off until a restart report, which a forged report never
        // gets): a quiet cycle later, a drive rebooting, is no evidence of it.
        if self.received > 0 && status.bus_off_events == self.off_reports {
            self.off_reports_contradicted = status.bus_off_events;
        }
        self.off_reports = status.bus_off_events;
        // Nothing gets out (the SYNC was refused), or the controller says bus-off, nothing
        // came in since it said so, and nothing comes in: either, for BUS_OFF_CYCLES in a
        // row.
        let silent_off = state == BusState::BusOff
            && status.bus_off_events != self.off_reports_contradicted
            && self.received == 0;
        self.off_cycles = if self.blocked || silent_off {
            self.off_cycles.saturating_add(1)
        } else {
            0
        };
        self.health = if self.down {
            BusHealth::Down
        } else if self.off_cycles >= BUS_OFF_CYCLES {
            BusHealth::BusOff
        } else if state != BusState::ErrorActive {
            BusHealth::Degraded
        } else {
            BusHealth::Ok
        };
        self.health
    }
}

/// Whether frames flow on a bus of this health.
/// Whether `frame` is an SDO server's answer (0x580 + node), classic, of 8 bytes.
fn is_sdo_response(frame: &Frame) -> bool {
    matches!(Cob::from_id(frame.id()), Ok(Cob::SdoTx(_)))
        && !frame.is_fd()
        && frame.data().len() == 8
}

fn carries_frames(health: BusHealth) -> bool {
    matches!(health, BusHealth::Ok | BusHealth::Degraded)
}

/// The shutdown sequence's stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShutdownStage {
    /// Running normally.
    Running,
    /// Zero force on enabled actuators (cycles left).
    ZeroForce(u32),
    /// Disable voltage (cycles left).
    Disable(u32),
    /// NMT stop sent: the core is finished.
    Stopped,
}

struct ActuatorRt {
    // From the plan.
    node: NodeId,
    /// Index of its bus.
    bus: usize,
    /// Which of the drive's objects carries each signal (its profile).
    signals: SignalMap,
    /// A bring-up failure of this cycle, for the status the non-RT threads report.
    failed: Option<BringUpError>,
    /// A segmented SDO request of this cycle's bring-up step (0x600 + node).
    sdo_frame: Option<[u8; 8]>,
    frame_kind: FrameKind,
    /// TPDO1–4 maps (TPDO1 always).
    tpdos: [Option<PdoMap>; MAX_TPDOS],
    /// Which TPDOs the drive sends each cycle (bit n − 1 for TPDOn).
    tpdo_mask: u8,
    /// This cycle's TPDOs so far: their signals, and which arrived.
    parts: FeedbackParts,
    tpdos_arrived: u8,
    rpdo: PdoMap,
    estimator: ForceEstimator,
    law: ForceLaw,
    schedule: Option<GainSchedule>,
    supervisor: Supervisor,
    bounds: SetpointBounds,
    feedforward: bool,
    // Bring-up and the drive as seen on the wire.
    bring_up: BringUp,
    observed: Observed,
    feedback: Option<Feedback>,
    last_feedback: Option<Feedback>,
    drive_state: Option<DriveState>,
    last_controlword: Controlword,
    heartbeat_at: Option<f64>,
    nmt: Option<NmtState>,
    emcy: Option<u16>,
    last_emcy_code: u16,
    // Setpoint.
    setpoint: Setpoint,
    setpoint_client: u64,
    setpoint_at: Option<f64>,
    /// The `sequence` of the frame the setpoint came from (0: none).
    setpoint_sequence: u64,
    /// Cycles left to retry a clear request (the drive's fault reset first).
    clear_cycles: u32,
    /// Bring-ups started (telemetry's `bring_ups`).
    bring_ups: u32,
    /// Automatic bring-ups left in this recovery.
    recovery_attempts_left: u8,
    /// When the next automatic bring-up starts (core time, s), after one failed.
    retry_at: Option<f64>,
    // This cycle's outputs, for telemetry.
    measured: f64,
    deflection: f64,
    load_x: f64,
    load_v: f64,
    desired: f64,
    command: f64,
    error: f64,
    directive: Directive,
    mode: SetpointMode,
    // Counters.
    rejected_setpoints: u64,
    rejected_frames: u64,
    missed_frames: u64,
    /// Setpoint entries for this actuator, owned, that did not come from the owner.
    foreign_setpoints: u64,
    dropped_commands: u64,
}

/// Loop timing counters (fixed; DESIGN.md §2 step 7).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Timing {
    /// Completed cycles.
    pub cycles: u64,
    /// This cycle's wake-up latency, ns.
    pub wake_latency_ns: u64,
    /// Largest wake-up latency, ns.
    pub wake_latency_max_ns: u64,
    /// This cycle's compute time (wake-up to RPDOs sent), ns.
    pub compute_ns: u64,
    /// Largest compute time, ns.
    pub compute_max_ns: u64,
    /// Time between the last two wake-ups, ns.
    pub last_period_ns: u64,
    /// Cycles that ended after the next cycle's deadline.
    pub overruns: u64,
    /// Replies dropped because the reply queue was full.
    pub replies_dropped: u64,
}

/// The RT core over buses of type `B`, reading setpoints from `S`, publishing to `T`.
pub struct RtCore<B, S, T> {
    period_s: f64,
    period_ns: u64,
    sync_window_ns: u64,
    pacing: Pacing,
    buses: Vec<BusRt<B>>,
    actuators: Vec<ActuatorRt>,
    setpoints: S,
    telemetry: T,
    ports: RtPorts,
    frame: Box<TelemetryFrame>,
    timing: Timing,
    degraded: u32,
    start_ns: u64,
    wake_ns: u64,
    deadline_ns: u64,
    now_s: f64,
    stage: ShutdownStage,
    started: bool,
    master_node: NodeId,
    heartbeat_period_s: f64,
    /// The event ring's producer ([`RtCore::log_events_to`]); None: no events kept.
    events: Option<EventDetector>,
}

/// The contract's fault bits of a set of supervisor faults.
fn fault_flags(set: FaultSet) -> u32 {
    let mut f = 0;
    for (kind, flag) in [
        (FaultKind::SensorMissing, FaultFlags::SENSOR_TIMEOUT),
        // A non-finite reading makes the sensor as unusable as a missing one.
        (FaultKind::SensorInvalid, FaultFlags::SENSOR_TIMEOUT),
        (FaultKind::HeartbeatLost, FaultFlags::HEARTBEAT_LOST),
        (FaultKind::SetpointStale, FaultFlags::SETPOINT_STALE),
        (FaultKind::DriveFault, FaultFlags::DRIVE_FAULT),
        (FaultKind::Emcy, FaultFlags::EMCY),
        (FaultKind::ForceLimit, FaultFlags::FORCE_LIMIT),
        (FaultKind::DeflectionLimit, FaultFlags::DEFLECTION_LIMIT),
        (FaultKind::MotorPositionLimit, FaultFlags::POSITION_LIMIT),
        (FaultKind::CommandSaturated, FaultFlags::COMMAND_LIMIT),
        (FaultKind::BusError, FaultFlags::BUS_ERROR),
        (FaultKind::BringUpFailed, FaultFlags::BRING_UP_FAILED),
        (FaultKind::ClientLost, FaultFlags::CLIENT_LOST),
        (FaultKind::DriveRestarted, FaultFlags::DRIVE_RESTARTED),
    ] {
        if set.contains(kind) {
            f |= flag;
        }
    }
    f
}

fn secs_to_cycles(seconds: f64, period: f64) -> u32 {
    let n = (seconds / period).round();
    if n.is_finite() && n >= 1.0 {
        n.min(f64::from(u32::MAX)) as u32
    } else {
        1
    }
}

impl ActuatorRt {
    fn new(plan: &crate::rtconfig::ActuatorPlan, master: NodeId, period: f64) -> Self {
        Self {
            node: plan.node,
            bus: plan.bus,
            signals: plan.signals,
            failed: None,
            sdo_frame: None,
            frame_kind: plan.frame_kind,
            tpdos: plan.tpdos,
            tpdo_mask: (0u8..)
                .zip(&plan.tpdos)
                .filter(|(_, t)| t.is_some())
                .fold(0, |m, (n, _)| m | 1 << n),
            parts: FeedbackParts::default(),
            tpdos_arrived: 0,
            rpdo: plan.rpdo,
            estimator: plan.estimator,
            law: plan.law,
            schedule: plan.schedule,
            supervisor: plan.supervisor,
            bounds: plan.setpoint_bounds,
            feedforward: plan.feedforward,
            bring_up: BringUp::new(plan, master, period),
            observed: Observed::default(),
            feedback: None,
            last_feedback: None,
            drive_state: None,
            last_controlword: Controlword::new(0),
            heartbeat_at: None,
            nmt: None,
            emcy: None,
            last_emcy_code: 0,
            setpoint: Setpoint::Off,
            setpoint_client: 0,
            setpoint_at: None,
            setpoint_sequence: 0,
            clear_cycles: 0,
            bring_ups: 0,
            recovery_attempts_left: 0,
            retry_at: None,
            measured: 0.0,
            deflection: 0.0,
            load_x: 0.0,
            load_v: 0.0,
            desired: 0.0,
            command: 0.0,
            error: 0.0,
            directive: Directive::Disable,
            mode: SetpointMode::Off,
            rejected_setpoints: 0,
            rejected_frames: 0,
            missed_frames: 0,
            foreign_setpoints: 0,
            dropped_commands: 0,
        }
    }

    fn state(&self) -> ActuatorState {
        match self.supervisor.state() {
            State::Off => ActuatorState::Off,
            State::BringingUp => ActuatorState::BringingUp,
            State::Ready => ActuatorState::Ready,
            State::Enabled => ActuatorState::Enabled,
            State::Fault => ActuatorState::Fault,
        }
    }

    /// Starts a full bring-up (NMT reset, set-up, start, switched on).
    fn start_bring_up(&mut self) {
        self.bring_up.begin();
        self.bring_ups = self.bring_ups.saturating_add(1);
        self.retry_at = None;
    }

    /// Starts an automatic bring-up that configures and starts the drive without switching
    /// it on (the bus came back, or the drive rebooted: `after_boot`), with
    /// [`MAX_RECOVERY_ATTEMPTS`] tries.
    fn start_recovery(&mut self, after_boot: bool) {
        if after_boot {
            self.bring_up.recover_after_boot();
        } else {
            self.bring_up.recover();
        }
        self.bring_ups = self.bring_ups.saturating_add(1);
        self.recovery_attempts_left = MAX_RECOVERY_ATTEMPTS.saturating_sub(1);
        self.retry_at = None;
    }

    /// After a successful clear: a drive that is configured and started only needs
    /// switching on; any other is brought up from the reset.
    fn after_clear(&mut self) {
        self.clear_cycles = 0;
        if self.bring_up.phase() == Phase::Up {
            self.bring_up.switch_on();
        } else {
            self.start_bring_up();
        }
    }

    /// The bring-up phase as telemetry shows it.
    fn bring_up_phase(&self) -> BringUpPhase {
        match self.bring_up.phase() {
            _ if self.retry_at.is_some() => BringUpPhase::Waiting,
            Phase::Idle => BringUpPhase::Idle,
            Phase::Reset => BringUpPhase::Reset,
            Phase::Sdo(_) => BringUpPhase::Configure,
            Phase::Start => BringUpPhase::Start,
            Phase::Cia402 => BringUpPhase::Cia402,
            Phase::Up => BringUpPhase::Up,
            Phase::Failed(_) => BringUpPhase::Failed,
        }
    }

    /// Whether its TPDO is expected this cycle.
    fn expects_tpdo(&self) -> bool {
        self.bring_up.started()
    }

    /// How many frames the cycle waits for from this drive: its TPDO, and the answer to an
    /// outstanding bring-up request (so lockstep bring-up advances with the drive, not with
    /// the wall clock; in realtime both wait within the sync window only).
    fn awaited(&self) -> usize {
        let tpdos = if self.expects_tpdo() {
            self.tpdo_mask.count_ones() as usize
        } else {
            0
        };
        tpdos + usize::from(self.bring_up.awaits_answer())
    }

    /// Of [`awaited`](Self::awaited), how many have arrived.
    fn arrived(&self) -> usize {
        let tpdos = if self.expects_tpdo() {
            (self.tpdos_arrived & self.tpdo_mask).count_ones() as usize
        } else {
            0
        };
        tpdos
            + usize::from(
                self.bring_up.awaits_answer()
                    && (self.observed.booted
                        || self.observed.sdo.is_some()
                        || self.observed.sdo_frame.is_some()),
            )
    }

    fn receive(&mut self, message: &Message, now: f64) {
        match *message {
            Message::Heartbeat { state, .. } => {
                self.heartbeat_at = Some(now);
                self.nmt = Some(state);
                if state == NmtState::BootUp {
                    self.observed.booted = true;
                }
            }
            Message::Emcy { emcy, .. } => {
                self.emcy = Some(emcy.error_code);
                if emcy.error_code != 0 {
                    self.last_emcy_code = emcy.error_code;
                }
            }
            Message::SdoResponse { response, .. } => self.observed.sdo = Some(response),
            Message::Pdo(ref pdo) if pdo.channel().direction == PdoDirection::Transmit => {
                let n = pdo.channel().number.get() - 1;
                let Some(map) = self.tpdos.get(usize::from(n)).copied().flatten() else {
                    // A TPDO the profile does not use: not ours to judge.
                    return;
                };
                let added = self
                    .parts
                    .add(&map, &self.signals, pdo.payload().as_bytes());
                if added.is_err() {
                    self.rejected_frames = self.rejected_frames.saturating_add(1);
                    return;
                }
                self.tpdos_arrived |= 1 << n;
                if self.tpdos_arrived & self.tpdo_mask != self.tpdo_mask {
                    return;
                }
                match self.parts.feedback(&self.signals) {
                    Ok(fb) => {
                        self.feedback = Some(fb);
                        self.last_feedback = Some(fb);
                        // An invalid statusword leaves the state unknown this cycle.
                        self.drive_state = fb.statusword.state().ok();
                        self.observed.drive_state = self.drive_state;
                    }
                    Err(_) => self.rejected_frames = self.rejected_frames.saturating_add(1),
                }
            }
            // Other PDOs of this node (RPDOs of another master) and requests.
            _ => {}
        }
    }

    fn clear_cycle_inputs(&mut self) {
        self.observed = Observed::default();
        self.feedback = None;
        self.parts = FeedbackParts::default();
        self.tpdos_arrived = 0;
        self.emcy = None;
    }

    /// The controlword for this cycle.
    fn controlword(&self, directive: Directive, stage: ShutdownStage) -> Controlword {
        let Some(state) = self.drive_state else {
            return Controlword::for_command(ControlCommand::DisableVoltage);
        };
        if let ShutdownStage::Disable(_) | ShutdownStage::Stopped = stage {
            return next_step(state, Goal::Disabled, self.last_controlword).controlword();
        }
        match (self.supervisor.state(), directive) {
            (_, Directive::Track | Directive::ZeroForce) => {
                next_step(state, Goal::OperationEnabled, self.last_controlword).controlword()
            }
            (State::Fault, Directive::Disable) if self.clear_cycles > 0 => {
                next_step(state, Goal::FaultReset, self.last_controlword).controlword()
            }
            (State::Ready, Directive::Disable) => ready_controlword(state),
            (State::BringingUp, Directive::Disable) if self.bring_up.phase() == Phase::Cia402 => {
                ready_controlword(state)
            }
            _ => next_step(state, Goal::Disabled, self.last_controlword).controlword(),
        }
    }
}

impl<B: CanBus, S: SetpointSource, T: TelemetrySink> RtCore<B, S, T> {
    /// Builds the core (not RT: allocates everything the loop will use). `buses` are the
    /// endpoints of the plan's buses, in order.
    pub fn new(
        plan: &RtPlan,
        buses: Vec<B>,
        setpoints: S,
        telemetry: T,
        ports: RtPorts,
        options: CoreOptions,
    ) -> Result<Self, BuildError> {
        if buses.len() != plan.buses.len() {
            return Err(BuildError::BusCount {
                expected: plan.buses.len(),
                given: buses.len(),
            });
        }
        let actuators: Vec<ActuatorRt> = plan
            .actuators
            .iter()
            .take(MAX_ACTUATORS)
            .map(|a| ActuatorRt::new(a, plan.master_node, plan.period_s))
            .collect();
        let buses = buses
            .into_iter()
            .zip(&plan.buses)
            .map(|(bus, bp)| {
                let mut by_node = [NO_ACTUATOR; 128];
                let mut list = [NO_ACTUATOR; MAX_ACTUATORS];
                let mut count = 0;
                for &i in bp.actuators.iter().filter(|&&i| i < actuators.len()) {
                    if let (Some(a), Some(slot)) = (plan.actuators.get(i), list.get_mut(count)) {
                        by_node[usize::from(a.node.get()) & 127] = i as u8;
                        *slot = i as u8;
                        count += 1;
                    }
                }
                BusRt {
                    bus,
                    by_node,
                    actuators: list,
                    count,
                    counters: BusCounters::default(),
                    health: BusHealth::Ok,
                    down: false,
                    blocked: false,
                    received: 0,
                    off_cycles: 0,
                    off_reports: 0,
                    off_reports_contradicted: 0,
                    heartbeat_sent: None,
                }
            })
            .collect();
        let mut frame = Box::new(TelemetryFrame::new(actuators.len() as u32));
        frame.daemon_epoch = options.daemon_epoch.max(1);
        frame.timing.period_ns = plan.period_ns;
        frame.timing.degraded = options.degraded;
        ports.status.set_degraded(options.degraded);
        Ok(Self {
            period_s: plan.period_s,
            period_ns: plan.period_ns,
            sync_window_ns: plan.sync_window_ns,
            pacing: plan.pacing,
            buses,
            actuators,
            setpoints,
            telemetry,
            ports,
            frame,
            timing: Timing::default(),
            degraded: options.degraded,
            start_ns: 0,
            wake_ns: 0,
            deadline_ns: 0,
            now_s: 0.0,
            stage: ShutdownStage::Running,
            started: false,
            master_node: plan.master_node,
            heartbeat_period_s: plan.master_heartbeat_period_s,
            events: None,
        })
    }

    /// Pushes the events the once-a-second limit still holds back (overruns, refused
    /// setpoints; see [`events`]): [`run`](Self::run) calls it when the loop ends.
    pub fn flush_events(&mut self) {
        if let Some(events) = &mut self.events {
            events.flush(&self.frame);
        }
    }

    // ----- accessors (tests, status) -------------------------------------------------------

    /// From now on, pushes the loop's events into `ring` (see [`events`]); not RT (call it
    /// before [`run`](Self::run)).
    pub fn log_events_to(&mut self, ring: EventSender) {
        self.events = Some(EventDetector::new(ring));
    }

    /// The timing counters.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The last published telemetry frame.
    pub fn telemetry_frame(&self) -> &TelemetryFrame {
        &self.frame
    }

    /// The telemetry sink.
    pub fn telemetry(&self) -> &T {
        &self.telemetry
    }

    /// The telemetry sink, mutably (to finish a recording after the loop ended).
    pub fn telemetry_mut(&mut self) -> &mut T {
        &mut self.telemetry
    }

    /// The setpoint source (to feed an in-memory one).
    pub fn setpoints_mut(&mut self) -> &mut S {
        &mut self.setpoints
    }

    /// Bus `index`'s endpoint.
    pub fn bus(&self, index: usize) -> Option<&B> {
        self.buses.get(index).map(|b| &b.bus)
    }

    /// Bus `index`'s counters.
    pub fn bus_counters(&self, index: usize) -> Option<BusCounters> {
        self.buses.get(index).map(|b| b.counters)
    }

    /// Actuator `index`'s bring-up phase.
    pub fn bring_up_phase(&self, index: usize) -> Option<Phase> {
        self.actuators.get(index).map(|a| a.bring_up.phase())
    }

    /// Actuator `index`'s supervisor state.
    pub fn supervisor_state(&self, index: usize) -> Option<State> {
        self.actuators.get(index).map(|a| a.supervisor.state())
    }

    /// Actuator `index`'s zero-force phase of its fault reactions, whole cycles.
    pub fn safe_stop_cycles(&self, index: usize) -> Option<u32> {
        self.actuators
            .get(index)
            .map(|a| a.supervisor.safe_stop_cycles())
    }

    /// Actuator `index`'s current law gains.
    pub fn law_gains(&self, index: usize) -> Option<sea_control::Gains> {
        self.actuators.get(index).map(|a| a.law.gains())
    }

    /// The shutdown stage.
    pub fn stage(&self) -> ShutdownStage {
        self.stage
    }

    /// Whether the shutdown sequence has finished (NMT stop sent).
    pub fn is_finished(&self) -> bool {
        self.stage == ShutdownStage::Stopped
    }

    /// Whether every drive finished bring-up (up, or failed into a latched fault).
    pub fn all_brought_up(&self) -> bool {
        self.actuators.iter().all(|a| {
            matches!(a.bring_up.phase(), Phase::Up | Phase::Failed(_))
                || a.supervisor.state() == State::Fault
        })
    }

    /// The core's time, s: cycles × period in lockstep, monotonic time since the first cycle
    /// in realtime.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    /// Starts the shutdown sequence (idempotent).
    pub fn request_shutdown(&mut self) {
        if self.stage == ShutdownStage::Running {
            let enabled = self
                .actuators
                .iter()
                .any(|a| matches!(a.directive, Directive::Track | Directive::ZeroForce));
            self.stage = if enabled {
                ShutdownStage::ZeroForce(secs_to_cycles(SHUTDOWN_ZERO_FORCE_S, self.period_s))
            } else {
                ShutdownStage::Disable(SHUTDOWN_DISABLE_CYCLES)
            };
        }
    }

    // ----- the cycle -----------------------------------------------------------------------

    /// Phase 1: the cycle starts at `wake_ns` (CLOCK_MONOTONIC ns); takes the setpoints and
    /// sends SYNC on every bus.
    pub fn begin_cycle(&mut self, wake_ns: u64) {
        if !self.started {
            self.started = true;
            self.start_ns = wake_ns;
            for a in &mut self.actuators {
                if a.supervisor.begin_bring_up().is_ok() {
                    a.start_bring_up();
                }
            }
        } else {
            self.timing.last_period_ns = wake_ns.saturating_sub(self.wake_ns);
        }
        self.wake_ns = wake_ns;
        self.now_s = match self.pacing {
            Pacing::Lockstep => self.timing.cycles as f64 * self.period_s,
            Pacing::Realtime => wake_ns.saturating_sub(self.start_ns) as f64 * 1e-9,
        };
        for a in &mut self.actuators {
            a.clear_cycle_inputs();
        }
        self.take_setpoints();
        let sync = encode(&Message::Sync(Sync { counter: None }));
        for b in &mut self.buses {
            b.blocked = false;
            b.received = 0;
            let result = b.bus.send(&sync);
            b.note_send(result);
        }
    }

    /// Sends sead's heartbeat, which every drive watches (0x1016), on the buses where it is
    /// due: a period has passed in the core's time (realtime: the monotonic clock; lockstep:
    /// cycles, so a lockstep run is the same frame for frame on any bus — a lockstep loop
    /// slower than real time must give its drives consumer times to match). After
    /// the RPDOs, so it never delays a TPDO in the sync window (its identifier, 0x700 +
    /// node, loses arbitration to theirs anyway, but not a frame already on the wire).
    fn send_heartbeats(&mut self) {
        if self.stage == ShutdownStage::Stopped {
            return;
        }
        let heartbeat = encode(&Message::Heartbeat {
            node: self.master_node,
            state: NmtState::Operational,
        });
        let period_s = self.heartbeat_period_s;
        let now_s = self.now_s;
        for b in &mut self.buses {
            let due = b
                .heartbeat_sent
                .is_none_or(|at_s| now_s - at_s >= period_s - 1e-9);
            if due {
                let result = b.bus.send(&heartbeat);
                if result.is_ok() {
                    b.heartbeat_sent = Some(now_s);
                }
                b.note_send(result);
            }
        }
    }

    fn take_setpoints(&mut self) {
        let actuators = &mut self.actuators;
        let ownership = &self.ports.ownership;
        let auth = &mut self.ports.setpoint_auth;
        let events = &mut self.events;
        let now = self.now_s;
        let count = actuators.len();
        self.setpoints.drain(&mut |frame: &SetpointFrame| {
            let header = frame.check_header(count);
            // One MAC per frame: all of an owner's actuators share its claim key.
            let authentic = header.is_ok() && auth.authenticate(ownership, frame);
            for i in frame.mask.iter().take(MAX_ACTUATORS) {
                let Some(a) = actuators.get_mut(i) else {
                    continue;
                };
                let owner = ownership.owner(i);
                if header.is_ok() && owner != 0 && !(authentic && owner == frame.client_id) {
                    // Owned, but not from the claim holder (another id, no or a wrong MAC, a
                    // copy of an earlier frame): counted, never applied.
                    a.foreign_setpoints = a.foreign_setpoints.saturating_add(1);
                    if let Some(e) = events.as_mut() {
                        e.refused(i, Refusal::Foreign);
                    }
                    continue;
                }
                let verdict = match (header, owner) {
                    (Err(e), _) => Err(Refusal::Frame(e)),
                    (Ok(()), 0) => Err(Refusal::NotClaimed),
                    (Ok(()), _) => frame
                        .actuators
                        .get(i)
                        .map_or(Err(Refusal::NotClaimed), |s: &ActuatorSetpoint| {
                            s.validate(&a.bounds).map_err(Refusal::Invalid)
                        }),
                };
                match verdict {
                    Ok(sp) => {
                        a.setpoint = sp;
                        a.setpoint_client = frame.client_id;
                        a.setpoint_at = Some(now);
                        a.setpoint_sequence = frame.sequence;
                    }
                    Err(reason) => {
                        a.rejected_setpoints = a.rejected_setpoints.saturating_add(1);
                        if let Some(e) = events.as_mut() {
                            e.refused(i, reason);
                        }
                    }
                }
            }
        });
        // A setpoint whose writer no longer owns the actuator is dropped.
        for (i, a) in self.actuators.iter_mut().enumerate() {
            if a.setpoint_client != 0 && self.ports.ownership.owner(i) != a.setpoint_client {
                a.setpoint = Setpoint::Off;
                a.setpoint_client = 0;
                a.setpoint_sequence = 0;
            }
        }
    }

    /// Phase 2: receives until every started drive's TPDO arrived or `deadline` passes (then
    /// takes what is already queued, without waiting).
    pub fn collect(&mut self, deadline: Instant) {
        let now = self.now_s;
        for b in &mut self.buses {
            let mut pending: usize = b
                .actuators
                .iter()
                .take(b.count)
                .filter_map(|&i| self.actuators.get(usize::from(i)))
                .map(ActuatorRt::awaited)
                .sum();
            let mut received = 0;
            loop {
                if received >= MAX_FRAMES_PER_BUS_PER_CYCLE {
                    b.counters.receive_limit_hits = b.counters.receive_limit_hits.saturating_add(1);
                    break;
                }
                let result = if pending > 0 {
                    b.bus.recv_until(deadline)
                } else {
                    b.bus.try_recv()
                };
                let frame = match result {
                    Ok(frame) => frame,
                    Err(e) => {
                        if e == BusError::InterfaceDown {
                            b.down = true;
                        }
                        break;
                    }
                };
                received += 1;
                b.received = received;
                b.counters.received = b.counters.received.saturating_add(1);
                let message = match decode(&frame) {
                    Ok(m) => m,
                    Err(e) => {
                        match e
                            .node()
                            .map(|n| b.by_node[usize::from(n.get()) & 127])
                            .and_then(|i| self.actuators.get_mut(usize::from(i)))
                        {
                            // A segmented transfer's answer (no expedited response) for a
                            // name check that waits for it.
                            Some(a) if is_sdo_response(&frame) && a.bring_up.awaits_segmented() => {
                                let before = a.arrived();
                                let mut data = [0; 8];
                                data.copy_from_slice(frame.data());
                                a.observed.sdo_frame = Some(data);
                                pending =
                                    pending.saturating_sub(a.arrived().saturating_sub(before));
                            }
                            Some(a) => a.rejected_frames = a.rejected_frames.saturating_add(1),
                            None => b.counters.rejected = b.counters.rejected.saturating_add(1),
                        }
                        continue;
                    }
                };
                let node = match message {
                    Message::Heartbeat { node, .. }
                    | Message::Emcy { node, .. }
                    | Message::SdoResponse { node, .. } => Some(node),
                    Message::Pdo(ref p) => Some(p.node()),
                    Message::Nmt(_) | Message::Sync(_) | Message::SdoRequest { .. } => None,
                };
                let Some(a) = node
                    .map(|n| b.by_node[usize::from(n.get()) & 127])
                    .and_then(|i| self.actuators.get_mut(usize::from(i)))
                else {
                    if node.is_some() {
                        b.counters.rejected = b.counters.rejected.saturating_add(1);
                    }
                    continue;
                };
                let before = a.arrived();
                a.receive(&message, now);
                pending = pending.saturating_sub(a.arrived().saturating_sub(before));
            }
        }
    }

    /// Phases 4–8: the per-actuator pipeline, RPDOs, telemetry, timing, commands.
    pub fn end_cycle(&mut self) {
        let now = self.now_s;
        let period = self.period_s;
        let stage = self.stage;
        let status = &self.ports.status;
        for b in &mut self.buses {
            let was_ok = carries_frames(b.health);
            let bus_ok = carries_frames(b.judge());
            let recovered = bus_ok && !was_ok;
            if recovered {
                b.counters.recoveries = b.counters.recoveries.saturating_add(1);
            }
            let on_bus = b.actuators;
            for &i in on_bus.iter().take(b.count) {
                let Some(a) = self.actuators.get_mut(usize::from(i)) else {
                    continue;
                };
                // The bus is back: its drives may have reset or faulted on their own
                // watchdogs meanwhile; configure them again from the reset.
                if recovered && a.bring_up.phase() != Phase::Idle {
                    a.start_recovery(false);
                }
                let send = Self::actuator_cycle(a, now, period, stage, bus_ok);
                if let Some(e) = a.failed.take() {
                    status.record_bring_up_failure(usize::from(i), e.to_words());
                }
                if let Some(data) = a.sdo_frame.take() {
                    let frame = CanId::standard(0x600 | u16::from(a.node.get()))
                        .and_then(|id| Frame::classic(id, &data));
                    if let Ok(frame) = frame {
                        let result = b.bus.send(&frame);
                        if result.is_err() {
                            a.dropped_commands = a.dropped_commands.saturating_add(1);
                        }
                        b.note_send(result);
                    }
                }
                for message in send.iter().flatten() {
                    let result = b.bus.send(&encode(message));
                    if result.is_err() {
                        a.dropped_commands = a.dropped_commands.saturating_add(1);
                    }
                    b.note_send(result);
                }
            }
        }
        self.send_heartbeats();
        let sent_ns = clock::now_ns();
        self.advance_shutdown();
        // This cycle's timing, then the frame that reports it.
        self.account(sent_ns);
        self.publish(sent_ns);
        self.apply_commands();
        self.ports.status.set_cycle(self.timing.cycles);
        self.ports.status.set_ready(self.all_brought_up());
    }

    /// One actuator's cycle; returns up to two frames to send (bring-up request, RPDO).
    fn actuator_cycle(
        a: &mut ActuatorRt,
        now: f64,
        period: f64,
        stage: ShutdownStage,
        bus_ok: bool,
    ) -> [Option<Message>; 3] {
        let mut out = [None, None, None];
        // Whether this cycle's TPDO was due (before bring-up moves on: a drive started now
        // sends its first TPDO next cycle).
        let expected = a.expects_tpdo();
        // A boot-up message from a drive that was configured (it rebooted and lost its
        // set-up) or whose bring-up had failed (it was off and came on): configure it again.
        if a.observed.booted
            && matches!(
                a.bring_up.phase(),
                Phase::Start | Phase::Cia402 | Phase::Up | Phase::Failed(_)
            )
        {
            a.supervisor.report(FaultKind::DriveRestarted);
            a.start_recovery(true);
        }
        // A failed automatic bring-up's next try.
        if bus_ok && a.retry_at.is_some_and(|t| now >= t) {
            a.retry_at = None;
            a.bring_up.recover();
            a.bring_ups = a.bring_ups.saturating_add(1);
        }
        // Bring-up: while bringing up, and while an automatic one runs in a fault; not while
        // the bus carries nothing (its requests could only time out).
        let state = a.supervisor.state();
        if bus_ok
            && a.retry_at.is_none()
            && (state == State::BringingUp || (state == State::Fault && a.bring_up.in_progress()))
        {
            let action = a.bring_up.step(&a.observed);
            out[0] = action.send;
            a.sdo_frame = a.bring_up.take_sdo_frame();
            match action.event {
                Some(Event::HeartbeatConfigured) => a.heartbeat_at = Some(now),
                Some(Event::Complete) => {
                    // Only fails if the supervisor left BringingUp: nothing to do then.
                    let _ = a.supervisor.bring_up_complete();
                }
                Some(Event::Failed(e)) if a.recovery_attempts_left > 0 => {
                    a.failed = Some(e);
                    a.recovery_attempts_left -= 1;
                    a.retry_at = Some(now + RECOVERY_RETRY_S);
                }
                Some(Event::Failed(e)) => {
                    a.failed = Some(e);
                    a.supervisor.report(FaultKind::BringUpFailed);
                }
                Some(Event::Configured) | None => {}
            }
        }
        if expected && a.feedback.is_none() {
            a.missed_frames = a.missed_frames.saturating_add(1);
        }
        // Estimate.
        let estimate = a
            .feedback
            .map(|fb| (fb, a.estimator.step(fb.spring_deflection)));
        let sensor = estimate.map(|(fb, est)| SensorReading {
            force: est.force,
            deflection: est.deflection,
            motor_position: fb.motor_position,
        });
        // Supervisor.
        let heartbeat_age = a.heartbeat_at.map_or(f64::INFINITY, |t| now - t);
        let setpoint_age = a.setpoint_at.map_or(f64::INFINITY, |t| now - t);
        let drive_fault = matches!(
            a.drive_state,
            Some(DriveState::Fault | DriveState::FaultReactionActive)
        );
        let out_sv = a.supervisor.step(&CycleInput {
            sensor,
            heartbeat_age,
            setpoint_age,
            drive_fault,
            bus_ok,
            // A drive that booted has no error pending (CiA 301: its error register starts
            // at 0), though it sends no EMCY 0x0000 to say so: the EMCY it sent before (its
            // lost-master watchdog's, say) is no cause any more.
            emcy: if a.observed.booted { Some(0) } else { a.emcy },
        });
        if out_sv.reset_law {
            a.law.reset();
        }
        // A pending clear: the drive's fault reset goes out with the controlword below;
        // the supervisor's clear succeeds once the causes are gone.
        if a.clear_cycles > 0 {
            a.clear_cycles -= 1;
            if a.supervisor.clear().is_ok() {
                a.after_clear();
            }
        }
        let mut directive = out_sv.directive;
        match stage {
            ShutdownStage::Running => {}
            ShutdownStage::ZeroForce(_) => {
                if directive == Directive::Track {
                    directive = Directive::ZeroForce;
                }
            }
            ShutdownStage::Disable(_) | ShutdownStage::Stopped => directive = Directive::Disable,
        }
        // Law.
        let (fb_pos, fb_vel) = match estimate {
            Some((fb, est)) => (
                fb.load_position
                    .unwrap_or(load_position(fb.motor_position, est.deflection)),
                fb.load_velocity.or(fb.motor_velocity).unwrap_or(0.0),
            ),
            None => (0.0, 0.0),
        };
        let measured = estimate.map_or(f64::NAN, |(_, est)| est.force);
        let scale = match (a.schedule, estimate) {
            (Some(s), Some((_, est))) => s.scale(est.stiffness),
            _ => 1.0,
        };
        let desired = match directive {
            Directive::Track => a.setpoint.desired_force(fb_pos, fb_vel).unwrap_or(0.0),
            Directive::ZeroForce | Directive::Disable => 0.0,
        };
        let (command, error, saturated) = match directive {
            Directive::Track | Directive::ZeroForce if estimate.is_some() => {
                let o = a
                    .law
                    .step(&LawInput::new(desired, measured, period).with_gain_scale(scale));
                (o.command, o.error, o.saturated)
            }
            // No measurement this cycle: hold zero (never extrapolate).
            _ => (0.0, 0.0, false),
        };
        a.supervisor.note_command(saturated);
        if let Some((_, est)) = estimate {
            a.measured = est.force;
            a.deflection = est.deflection;
            a.load_x = fb_pos;
            a.load_v = fb_vel;
        }
        a.directive = directive;
        a.desired = desired;
        a.command = command;
        a.error = error;
        a.mode = match (directive, a.setpoint) {
            (Directive::Track, Setpoint::Force { .. }) => SetpointMode::Force,
            (Directive::Track, Setpoint::Impedance { .. }) => SetpointMode::Impedance,
            _ => SetpointMode::Off,
        };
        // RPDO.
        if a.bring_up.started() {
            let cw = a.controlword(directive, stage);
            a.last_controlword = cw;
            let payload = Command {
                controlword: cw,
                command,
            }
            .encode(&a.rpdo, &a.signals);
            out[1] = payload
                .ok()
                .and_then(|p| {
                    Pdo::new(PdoChannel::rpdo(PdoNumber::One), a.node, a.frame_kind, p).ok()
                })
                .map(Message::Pdo);
            if out[1].is_none() {
                a.dropped_commands = a.dropped_commands.saturating_add(1);
            }
        }
        if stage == ShutdownStage::Stopped && a.bring_up.phase() != Phase::Idle {
            out[2] = Some(Message::Nmt(NmtCommand {
                specifier: NmtCommandSpecifier::Stop,
                target: NmtTarget::Node(a.node),
            }));
            a.bring_up.stop();
            a.supervisor.shut_down();
        }
        out
    }

    fn advance_shutdown(&mut self) {
        self.stage = match self.stage {
            ShutdownStage::Running => ShutdownStage::Running,
            ShutdownStage::ZeroForce(n) if n > 1 => ShutdownStage::ZeroForce(n - 1),
            ShutdownStage::ZeroForce(_) => ShutdownStage::Disable(SHUTDOWN_DISABLE_CYCLES),
            ShutdownStage::Disable(n) => {
                let disabled = self.actuators.iter().all(|a| {
                    !a.bring_up.started()
                        || matches!(
                            a.drive_state,
                            None | Some(DriveState::SwitchOnDisabled | DriveState::Fault)
                        )
                });
                if n > 1 && !disabled {
                    ShutdownStage::Disable(n - 1)
                } else {
                    // Next cycle sends NMT stop (after its last disable-voltage RPDO).
                    ShutdownStage::Stopped
                }
            }
            ShutdownStage::Stopped => ShutdownStage::Stopped,
        };
    }

    fn publish(&mut self, now_ns: u64) {
        let f = &mut *self.frame;
        self.timing.cycles = self.timing.cycles.saturating_add(1);
        f.sequence = self.timing.cycles;
        f.timestamp_ns = now_ns;
        f.timing.cycle = self.timing.cycles;
        f.timing.period_ns = self.period_ns;
        f.timing.last_period_ns = self.timing.last_period_ns;
        f.timing.wake_latency_ns = self.timing.wake_latency_ns;
        f.timing.wake_latency_max_ns = self.timing.wake_latency_max_ns;
        f.timing.compute_ns = self.timing.compute_ns;
        f.timing.compute_max_ns = self.timing.compute_max_ns;
        f.timing.overruns = self.timing.overruns;
        f.timing.degraded = self.degraded;
        let now = self.now_s;
        for (i, (a, t)) in self
            .actuators
            .iter()
            .zip(f.actuators.iter_mut())
            .enumerate()
        {
            let fb = a.last_feedback;
            let record = a.supervisor.faults();
            *t = ActuatorTelemetry {
                measured_force: a.measured,
                desired_force: a.desired,
                force_error: a.error,
                command: a.command,
                deflection: a.deflection,
                motor_position: fb.map_or(0.0, |f| f.motor_position),
                motor_velocity: fb.and_then(|f| f.motor_velocity).unwrap_or(0.0),
                // The load motion the impedance law used (measured, or x_m − x_s and the
                // motor velocity where the TPDO does not carry the load's).
                load_position: a.load_x,
                load_velocity: a.load_v,
                setpoint_age_ns: a.setpoint_at.map_or(u64::MAX, |t| {
                    let age = (now - t).max(0.0) * 1e9;
                    age.min(u64::MAX as f64) as u64
                }),
                setpoint_sequence: a.setpoint_sequence,
                owner_client_id: self.ports.ownership.owner(i),
                rejected_setpoints: a.rejected_setpoints,
                rejected_frames: a.rejected_frames,
                missed_frames: a.missed_frames,
                foreign_setpoints: a.foreign_setpoints,
                dropped_commands: a.dropped_commands,
                active_faults: fault_flags(a.supervisor.waiting_for()),
                bring_ups: a.bring_ups,
                bring_up_phase: a.bring_up_phase().raw(),
                bus_health: self
                    .buses
                    .get(a.bus)
                    .map_or(BusHealth::Ok, |b| b.health)
                    .raw(),
                faults: fault_flags(record.latched),
                last_emcy_code: record.emcy_code.unwrap_or(a.last_emcy_code),
                statusword: fb.map_or(0, |f| f.statusword.raw()),
                state: a.state().raw(),
                drive_state: a.drive_state.map_or(DRIVE_STATE_UNKNOWN, DriveState::raw),
                mode: a.mode.raw() as u8,
                reserved: [0; 3],
            };
        }
        if let Some(events) = &mut self.events {
            events.detect(f, self.buses.iter().map(|b| b.health.raw()));
            f.timing.events_lost = u32::try_from(events.lost()).unwrap_or(u32::MAX);
        }
        self.telemetry.publish(f);
        self.telemetry.notify_cycle();
    }

    fn account(&mut self, end_ns: u64) {
        let t = &mut self.timing;
        t.compute_ns = end_ns.saturating_sub(self.wake_ns);
        t.compute_max_ns = t.compute_max_ns.max(t.compute_ns);
        if self.pacing == Pacing::Realtime
            && self.deadline_ns != 0
            && end_ns > self.deadline_ns.saturating_add(self.period_ns)
        {
            t.overruns = t.overruns.saturating_add(1);
        }
    }

    // ----- commands ------------------------------------------------------------------------

    fn apply_commands(&mut self) {
        for _ in 0..COMMAND_QUEUE_CAPACITY {
            let Some(command) = self.ports.commands.recv() else {
                break;
            };
            let reply = self.apply(&command);
            if self.ports.replies.send(reply).is_err() {
                self.timing.replies_dropped = self.timing.replies_dropped.saturating_add(1);
            }
        }
    }

    fn refuse(request_id: u64, result: ControlResult, actuator: usize) -> RtReply {
        Self::refuse_waiting(request_id, result, actuator, FaultSet::EMPTY)
    }

    /// A refusal that names the fault conditions it waits for (`detail`: their
    /// [`FaultFlags`] bits).
    fn refuse_waiting(
        request_id: u64,
        result: ControlResult,
        actuator: usize,
        waiting: FaultSet,
    ) -> RtReply {
        RtReply::Refused {
            request_id,
            result,
            actuator: actuator as u32,
            detail: fault_flags(waiting),
        }
    }

    /// Applies one command to all of its actuators or none.
    fn apply(&mut self, command: &RtCommand) -> RtReply {
        let id = command.request_id();
        let mask = command.actuators();
        if let Some(i) = mask.first_beyond(self.actuators.len()) {
            return Self::refuse(id, ControlResult::NoSuchActuator, i);
        }
        let n = self.actuators.len();
        match *command {
            RtCommand::Enable { .. } => {
                // Check on copies first (all or none), then commit.
                for i in mask.iter().take(n) {
                    let Some(a) = self.actuators.get(i) else {
                        return Self::refuse(id, ControlResult::NoSuchActuator, i);
                    };
                    let mut sv = a.supervisor;
                    let refusal = match sv.state() {
                        State::Enabled => continue,
                        // Latched: a clear comes first (its refusal names the causes).
                        State::Fault => Some((ControlResult::Faulted, FaultSet::EMPTY)),
                        State::Off | State::BringingUp => {
                            Some((ControlResult::NotReady, FaultSet::EMPTY))
                        }
                        State::Ready => sv.enable().err().map(|e| {
                            let waiting = e.waiting_for();
                            // Only the setpoint is missing: not a fault, a step to take.
                            if waiting == FaultSet::of(FaultKind::SetpointStale) {
                                (ControlResult::NoFreshSetpoint, waiting)
                            } else {
                                (ControlResult::Faulted, waiting)
                            }
                        }),
                    };
                    if let Some((result, waiting)) = refusal {
                        return Self::refuse_waiting(id, result, i, waiting);
                    }
                }
                for i in mask.iter().take(n) {
                    if let Some(a) = self.actuators.get_mut(i)
                        && a.supervisor.state() == State::Ready
                    {
                        let _ = a.supervisor.enable();
                    }
                }
                RtReply::Done { request_id: id }
            }
            RtCommand::Disable { .. } => {
                for i in mask.iter().take(n) {
                    if let Some(a) = self.actuators.get_mut(i) {
                        // Refused only where there is nothing to disable (not up, faulted).
                        let _ = a.supervisor.disable();
                    }
                }
                RtReply::Done { request_id: id }
            }
            RtCommand::ClearFaults { .. } => {
                let retry = secs_to_cycles(CLEAR_RETRY_S, self.period_s);
                for i in mask.iter().take(n) {
                    let Some(a) = self.actuators.get(i) else {
                        return Self::refuse(id, ControlResult::NoSuchActuator, i);
                    };
                    if a.supervisor.state() == State::Fault {
                        // The daemon can reset a drive fault or an EMCY (fault reset, then
                        // EMCY 0x0000); any other persisting cause refuses, named.
                        let resettable = FaultSet::of(FaultKind::DriveFault)
                            .union(FaultSet::of(FaultKind::Emcy))
                            .bits();
                        let waiting = a.supervisor.waiting_for();
                        if waiting.bits() & !resettable != 0 {
                            return Self::refuse_waiting(id, ControlResult::Faulted, i, waiting);
                        }
                    }
                }
                for i in mask.iter().take(n) {
                    if let Some(a) = self.actuators.get_mut(i)
                        && a.supervisor.state() == State::Fault
                    {
                        if a.supervisor.clear().is_ok() {
                            a.after_clear();
                        } else {
                            a.clear_cycles = retry;
                        }
                    }
                }
                RtReply::Done { request_id: id }
            }
            RtCommand::SetGains { gains, .. } => {
                let mut laws = [None; MAX_ACTUATORS];
                for i in mask.iter().take(n) {
                    let Some(a) = self.actuators.get(i) else {
                        return Self::refuse(id, ControlResult::NoSuchActuator, i);
                    };
                    let mut law = a.law;
                    if !Self::gains_fit(&mut law, &gains, a.feedforward) {
                        return Self::refuse(id, ControlResult::InvalidGains, i);
                    }
                    if let Some(slot) = laws.get_mut(i) {
                        *slot = Some(law);
                    }
                }
                for (a, law) in self.actuators.iter_mut().zip(laws) {
                    if let Some(law) = law {
                        a.law = law;
                    }
                }
                RtReply::Done { request_id: id }
            }
            RtCommand::ReleaseToSafe { reason, .. } => {
                for i in mask.iter().take(n) {
                    if let Some(a) = self.actuators.get_mut(i) {
                        match reason {
                            // Latched before anything else: an enabled actuator takes the
                            // stale setpoint's reaction (zero force, then disabled).
                            ReleaseReason::ClientLost => a.supervisor.report(FaultKind::ClientLost),
                            ReleaseReason::Released => {
                                let _ = a.supervisor.disable();
                            }
                        }
                        a.setpoint = Setpoint::Off;
                        a.setpoint_client = 0;
                        a.setpoint_at = None;
                        a.setpoint_sequence = 0;
                    }
                }
                RtReply::Done { request_id: id }
            }
        }
    }

    /// Sets `gains` on `law` (a copy) if they are for its kind and within its bounds.
    fn gains_fit(law: &mut ForceLaw, gains: &Gains, feedforward: bool) -> bool {
        let finite = gains.kp.is_finite()
            && gains.ki.is_finite()
            && gains.kd.is_finite()
            && gains.feedforward.is_finite();
        if !finite {
            return false;
        }
        let g = match law.kind() {
            LawKind::P if gains.ki == 0.0 && gains.kd == 0.0 && gains.feedforward == 0.0 => {
                sea_control::Gains::P(PGains { k: gains.kp })
            }
            LawKind::Pi if gains.kd == 0.0 && gains.feedforward == 0.0 => {
                sea_control::Gains::Pi(PiGains {
                    k: gains.kp,
                    ki: gains.ki,
                })
            }
            LawKind::Pd
                if gains.ki == 0.0 && gains.feedforward == if feedforward { 1.0 } else { 0.0 } =>
            {
                sea_control::Gains::Pd(PdGains {
                    kp: gains.kp,
                    kd: gains.kd,
                })
            }
            _ => return false,
        };
        law.set_gains(g).is_ok()
    }

    // ----- the loop ------------------------------------------------------------------------

    /// The RT thread's loop: cycles until `stop()` returns true (checked once per cycle; it
    /// must be RT-safe, e.g. one atomic load), then runs the shutdown sequence to
    /// its end (bounded: the zero-force and disable stages are a fixed number of cycles).
    ///
    /// Realtime pacing sleeps to absolute deadlines one period apart (a cycle that ends
    /// after the next deadline counts an overrun and the schedule skips the missed
    /// deadlines); lockstep pacing starts each cycle when the previous one has ended.
    pub fn run(&mut self, stop: &dyn Fn() -> bool) {
        let mut next = clock::now_ns();
        loop {
            if stop() {
                self.request_shutdown();
            }
            let wake = match self.pacing {
                Pacing::Realtime => {
                    clock::sleep_until_ns(next);
                    let wake = clock::now_ns();
                    self.timing.wake_latency_ns = wake.saturating_sub(next);
                    self.timing.wake_latency_max_ns = self
                        .timing
                        .wake_latency_max_ns
                        .max(self.timing.wake_latency_ns);
                    self.deadline_ns = next;
                    next = next.saturating_add(self.period_ns);
                    if wake >= next && self.period_ns > 0 {
                        // Late by whole periods: skip them, stay on the grid.
                        let missed = (wake - next) / self.period_ns + 1;
                        next = next.saturating_add(missed.saturating_mul(self.period_ns));
                    }
                    wake
                }
                Pacing::Lockstep => clock::now_ns(),
            };
            self.begin_cycle(wake);
            let window = match self.pacing {
                Pacing::Realtime => Duration::from_nanos(self.sync_window_ns),
                Pacing::Lockstep => LOCKSTEP_COLLECT_TIMEOUT,
            };
            let deadline = Instant::now()
                .checked_add(window)
                .unwrap_or_else(Instant::now);
            self.collect(deadline);
            self.end_cycle();
            if self.is_finished() {
                // One more cycle has sent the NMT stops (end_cycle of the Stopped stage).
                if self
                    .actuators
                    .iter()
                    .all(|a| a.bring_up.phase() == Phase::Idle)
                {
                    self.flush_events();
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use sea_bus::{BusMode, LoopbackHub, LoopbackPort};

    use super::*;

    fn bus_rt(bus: LoopbackPort) -> BusRt<LoopbackPort> {
        BusRt {
            bus,
            by_node: [NO_ACTUATOR; 128],
            actuators: [0; MAX_ACTUATORS],
            count: 0,
            counters: BusCounters::default(),
            health: BusHealth::Ok,
            down: false,
            blocked: false,
            received: 0,
            off_cycles: 0,
            off_reports: 0,
            off_reports_contradicted: 0,
            heartbeat_sent: None,
        }
    }

    /// The health after a cycle that received `received` frames and sent its SYNC.
    fn cycle(b: &mut BusRt<LoopbackPort>, received: usize) -> BusHealth {
        b.received = received;
        b.blocked = false;
        b.judge()
    }

    #[test]
    fn finding_1_a_bus_off_report_that_frames_contradict_stays_contradicted() {
        // The attack suite's soak: a forged CAN_ERR_BUSOFF while frames flow, later a
        // quiet stretch (a bus's drives rebooting send nothing until they are started):
        // the quiet cycles counted as bus-off, which stops the bring-up that would end
        // them, so the actuators stayed faulted for good.
        let hub = LoopbackHub::new(16);
        let port = hub.port(BusMode::Classic);
        let controller = port.fault_injector();
        let mut b = bus_rt(port);
        // The controller's state says bus-off (as a forged error frame makes it), frames
        // keep arriving.
        controller.set_bus_state(BusState::BusOff);
        assert_eq!(cycle(&mut b, 2), BusHealth::Degraded);
        assert_eq!(cycle(&mut b, 2), BusHealth::Degraded);
        for _ in 0..2 * BUS_OFF_CYCLES {
            assert_eq!(cycle(&mut b, 0), BusHealth::Degraded, "a quiet bus, on");
        }
        // A new report that nothing received contradicts is a bus-off after BUS_OFF_CYCLES.
        controller.set_bus_state(BusState::ErrorActive);
        controller.set_bus_state(BusState::BusOff);
        for _ in 1..BUS_OFF_CYCLES {
            assert_eq!(cycle(&mut b, 0), BusHealth::Degraded);
        }
        assert_eq!(cycle(&mut b, 0), BusHealth::BusOff);
    }
}
