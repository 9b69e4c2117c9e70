//! `sea/<instance>/telemetry` (publish-subscribe, history 1, daemon → clients): one frame
//! per cycle with the loop timing and, per actuator, its state, latched faults, forces,
//! command, deflection, motor and load motion, setpoint age and rejection counters. SI units
//! in the actuator's motion ([`DaemonInfo::actuator_motions`], [`Motion::units`]): N, m, m/s
//! for a linear actuator, N·m, rad, rad/s for a rotary one; times in nanoseconds.
//!
//! [`DaemonInfo::actuator_motions`]: super::control::DaemonInfo::actuator_motions
//! [`Motion::units`]: crate::motion::Motion::units

#[cfg(feature = "iceoryx2")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use super::{CONTRACT_VERSION, MAX_ACTUATORS};

/// The supervisor state of an actuator (stored as `u8` in [`ActuatorTelemetry::state`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ActuatorState {
    /// 0: not in use (drive disabled).
    Off = 0,
    /// 1: bringing the drive up (NMT, SDO setup, CiA 402).
    BringingUp = 1,
    /// 2: drive ready, force loop not enabled (zero force).
    Ready = 2,
    /// 3: force loop running.
    Enabled = 3,
    /// 4: a latched fault; see [`ActuatorTelemetry::faults`].
    Fault = 4,
}

impl ActuatorState {
    /// The state for a stored value, or `None`.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Off),
            1 => Some(Self::BringingUp),
            2 => Some(Self::Ready),
            3 => Some(Self::Enabled),
            4 => Some(Self::Fault),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// Latched fault bits of an actuator ([`ActuatorTelemetry::faults`]); unknown bits are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct FaultFlags(pub u32);

impl FaultFlags {
    /// Measured force beyond its limit.
    pub const FORCE_LIMIT: u32 = 1 << 0;
    /// Spring deflection beyond its limit (spring bottoming).
    pub const DEFLECTION_LIMIT: u32 = 1 << 1;
    /// The command sat clamped at its limit for longer than the configured
    /// `limits.command_saturation_s` (off unless configured).
    pub const COMMAND_LIMIT: u32 = 1 << 2;
    /// Motor position beyond its limit.
    pub const POSITION_LIMIT: u32 = 1 << 3;
    /// Sensor frames (TPDO) missing for too many cycles.
    pub const SENSOR_TIMEOUT: u32 = 1 << 4;
    /// Drive heartbeat lost.
    pub const HEARTBEAT_LOST: u32 = 1 << 5;
    /// Setpoint stale.
    pub const SETPOINT_STALE: u32 = 1 << 6;
    /// The drive reports fault in its statusword.
    pub const DRIVE_FAULT: u32 = 1 << 7;
    /// The drive sent an EMCY (code in [`ActuatorTelemetry::last_emcy_code`]).
    pub const EMCY: u32 = 1 << 8;
    /// The bus went bus-off or its interface down.
    pub const BUS_ERROR: u32 = 1 << 9;
    /// Bring-up failed (identity mismatch, SDO abort, timeout).
    pub const BRING_UP_FAILED: u32 = 1 << 10;
    /// The owning client died.
    pub const CLIENT_LOST: u32 = 1 << 11;
    /// The drive rebooted or lost its set-up (boot-up message while up, or brought up again
    /// after the bus came back): the daemon configured it again; clear to use it.
    pub const DRIVE_RESTARTED: u32 = 1 << 12;

    /// Every bit with its stable name (as the CLI and the JSON forms print it), in bit order.
    pub const NAMES: [(u32, &'static str); 13] = [
        (Self::FORCE_LIMIT, "force_limit"),
        (Self::DEFLECTION_LIMIT, "deflection_limit"),
        (Self::COMMAND_LIMIT, "command_limit"),
        (Self::POSITION_LIMIT, "position_limit"),
        (Self::SENSOR_TIMEOUT, "sensor_timeout"),
        (Self::HEARTBEAT_LOST, "heartbeat_lost"),
        (Self::SETPOINT_STALE, "setpoint_stale"),
        (Self::DRIVE_FAULT, "drive_fault"),
        (Self::EMCY, "emcy"),
        (Self::BUS_ERROR, "bus_error"),
        (Self::BRING_UP_FAILED, "bring_up_failed"),
        (Self::CLIENT_LOST, "client_lost"),
        (Self::DRIVE_RESTARTED, "drive_restarted"),
    ];

    /// Whether every bit of `mask` is set.
    pub const fn contains(self, mask: u32) -> bool {
        self.0 & mask == mask
    }

    /// Whether no fault is latched.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// Degraded-operation bits of the daemon ([`LoopTiming::degraded`]); unknown bits are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct DegradedFlags(pub u32);

impl DegradedFlags {
    /// `mlockall` failed: page faults may add latency.
    pub const NO_MLOCK: u32 = 1 << 0;
    /// SCHED_FIFO could not be set: the loop runs at normal priority.
    pub const NO_REALTIME_PRIORITY: u32 = 1 << 1;
    /// CPU affinity could not be set.
    pub const NO_CPU_AFFINITY: u32 = 1 << 2;
    /// The stack could not be prefaulted.
    pub const NO_STACK_PREFAULT: u32 = 1 << 3;

    /// Whether every bit of `mask` is set.
    pub const fn contains(self, mask: u32) -> bool {
        self.0 & mask == mask
    }
}

/// Loop timing of the cycle (72 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct LoopTiming {
    /// Cycles since start (this one included).
    pub cycle: u64,
    /// The configured period, ns.
    pub period_ns: u64,
    /// Measured time between the last two wake-ups, ns.
    pub last_period_ns: u64,
    /// This cycle's wake-up latency (actual − deadline), ns.
    pub wake_latency_ns: u64,
    /// Largest wake-up latency since start, ns.
    pub wake_latency_max_ns: u64,
    /// This cycle's compute time (wake-up to RPDOs sent), ns.
    pub compute_ns: u64,
    /// Largest compute time since start, ns.
    pub compute_max_ns: u64,
    /// Cycles that missed their deadline since start.
    pub overruns: u64,
    /// [`DegradedFlags`] bits.
    pub degraded: u32,
    /// Events of the RT thread (faults, state changes, overruns, refused setpoints) that
    /// its full event ring could not keep, since start (saturating): the log misses them.
    pub events_lost: u32,
}

/// One actuator's telemetry (160 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ActuatorTelemetry {
    /// Measured (spring) force or torque, N or N·m (the actuator's motion, `DaemonInfo`).
    pub measured_force: f64,
    /// Desired force or torque, N or N·m.
    pub desired_force: f64,
    /// `desired_force − measured_force`, N or N·m.
    pub force_error: f64,
    /// The command sent to the drive, in the unit of its kind: the motor's force or torque
    /// (N or N·m) for an EM drive, m/s for a velocity source, A for a valve.
    pub command: f64,
    /// Spring deflection, m or rad.
    pub deflection: f64,
    /// Motor position, m or rad.
    pub motor_position: f64,
    /// Motor velocity, m/s or rad/s.
    pub motor_velocity: f64,
    /// Load position, m or rad.
    pub load_position: f64,
    /// Load velocity, m/s or rad/s.
    pub load_velocity: f64,
    /// Age of the setpoint applied this cycle, ns (`u64::MAX`: none yet).
    pub setpoint_age_ns: u64,
    /// The `sequence` of the owner's setpoint frame that set the setpoint applied this cycle
    /// (0: none yet; a client counts its frames from 1): which of its frames took effect when,
    /// also when a late frame made the daemon hold the previous one.
    pub setpoint_sequence: u64,
    /// Id of the owning client (0: unowned).
    pub owner_client_id: u64,
    /// Setpoints rejected since start (invalid or not owned).
    pub rejected_setpoints: u64,
    /// Frames from this node rejected by the decoder since start.
    pub rejected_frames: u64,
    /// Cycles whose TPDO did not arrive in the sync window, since start.
    pub missed_frames: u64,
    /// Setpoint frames for this actuator that did not come from its claim's holder (wrong
    /// or missing claim credential), since start: never applied.
    pub foreign_setpoints: u64,
    /// Frames for this drive the daemon could not send (encode failure, send error), since
    /// start.
    pub dropped_commands: u64,
    /// [`FaultFlags`] bits, latched until cleared.
    pub faults: u32,
    /// [`FaultFlags`] bits of the fault conditions present this cycle: of the latched
    /// [`faults`](Self::faults), those a clear still waits for.
    pub active_faults: u32,
    /// Bring-ups of this drive started since start (the first one, those after a clear and
    /// the automatic ones after a drive reboot or a bus recovery).
    pub bring_ups: u32,
    /// Error code of the last EMCY (0: none).
    pub last_emcy_code: u16,
    /// The drive's last statusword.
    pub statusword: u16,
    /// [`ActuatorState`] as `u8`.
    pub state: u8,
    /// [`DriveState`](crate::cia402::DriveState) as `u8` (0xFF: unknown).
    pub drive_state: u8,
    /// [`SetpointMode`](super::setpoint::SetpointMode) applied this cycle, as `u8`.
    pub mode: u8,
    /// [`BringUpPhase`] of the drive, as `u8`.
    pub bring_up_phase: u8,
    /// [`BusHealth`] of the actuator's bus, as `u8`.
    pub bus_health: u8,
    /// Zero.
    pub reserved: [u8; 3],
}

/// Where the daemon's bring-up of a drive is ([`ActuatorTelemetry::bring_up_phase`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BringUpPhase {
    /// 0: not started, or stopped at shutdown.
    Idle = 0,
    /// 1: NMT reset sent, waiting for the boot-up message.
    Reset = 1,
    /// 2: SDO set-up (identity checks, heartbeat, lost-master reaction, mode).
    Configure = 2,
    /// 3: NMT start sent, waiting for the first TPDO.
    Start = 3,
    /// 4: CiA 402 to *switched on*.
    Cia402 = 4,
    /// 5: up: the drive is configured and its frames flow.
    Up = 5,
    /// 6: failed after its retries; a clear starts it again.
    Failed = 6,
    /// 7: waiting before an automatic retry (bus down, drive silent).
    Waiting = 7,
}

impl BringUpPhase {
    /// The phase for a stored value, or `None`.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Idle),
            1 => Some(Self::Reset),
            2 => Some(Self::Configure),
            3 => Some(Self::Start),
            4 => Some(Self::Cia402),
            5 => Some(Self::Up),
            6 => Some(Self::Failed),
            7 => Some(Self::Waiting),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// The health of a CAN bus as the daemon sees it ([`ActuatorTelemetry::bus_health`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BusHealth {
    /// 0: frames flow.
    Ok = 0,
    /// 1: the controller reports error-warning or error-passive: frames still flow.
    Degraded = 1,
    /// 2: the controller reported bus-off (or sends fail with no buffer space): waiting
    /// for the interface's automatic restart (`restart-ms`).
    BusOff = 2,
    /// 3: the interface is down.
    Down = 3,
}

impl BusHealth {
    /// The health for a stored value, or `None`.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Ok),
            1 => Some(Self::Degraded),
            2 => Some(Self::BusOff),
            3 => Some(Self::Down),
            _ => None,
        }
    }

    /// The stored value.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// The telemetry frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct TelemetryFrame {
    /// [`CONTRACT_VERSION`].
    pub version: u32,
    /// Number of configured actuators (entries past it are zero).
    pub actuator_count: u32,
    /// Incremented every cycle (equals `timing.cycle`).
    pub sequence: u64,
    /// When the frame was published, CLOCK_MONOTONIC ns.
    pub timestamp_ns: u64,
    /// Identifies this run of the daemon (chosen at start, e.g. CLOCK_REALTIME ns of the
    /// start; never 0): a change tells a client the daemon restarted.
    pub daemon_epoch: u64,
    /// Loop timing.
    pub timing: LoopTiming,
    /// Per actuator index.
    pub actuators: [ActuatorTelemetry; MAX_ACTUATORS],
}

/// The stored `drive_state` of an actuator whose drive state is unknown.
pub const DRIVE_STATE_UNKNOWN: u8 = 0xFF;

impl ActuatorTelemetry {
    /// A zeroed entry: off, no setpoint, drive state unknown.
    pub const EMPTY: Self = Self {
        measured_force: 0.0,
        desired_force: 0.0,
        force_error: 0.0,
        command: 0.0,
        deflection: 0.0,
        motor_position: 0.0,
        motor_velocity: 0.0,
        load_position: 0.0,
        load_velocity: 0.0,
        setpoint_age_ns: u64::MAX,
        setpoint_sequence: 0,
        owner_client_id: 0,
        rejected_setpoints: 0,
        rejected_frames: 0,
        missed_frames: 0,
        foreign_setpoints: 0,
        dropped_commands: 0,
        faults: 0,
        active_faults: 0,
        bring_ups: 0,
        last_emcy_code: 0,
        statusword: 0,
        state: ActuatorState::Off as u8,
        drive_state: DRIVE_STATE_UNKNOWN,
        mode: 0,
        bring_up_phase: BringUpPhase::Idle as u8,
        bus_health: BusHealth::Ok as u8,
        reserved: [0; 3],
    };

    /// The supervisor state, if the stored value is valid.
    pub const fn state(&self) -> Option<ActuatorState> {
        ActuatorState::from_raw(self.state)
    }

    /// The drive state, if known and valid.
    pub const fn drive_state(&self) -> Option<crate::cia402::DriveState> {
        crate::cia402::DriveState::from_raw(self.drive_state)
    }

    /// The latched faults.
    pub const fn faults(&self) -> FaultFlags {
        FaultFlags(self.faults)
    }
}

impl TelemetryFrame {
    /// An empty frame for `actuator_count` actuators, current version.
    pub const fn new(actuator_count: u32) -> Self {
        Self {
            version: CONTRACT_VERSION,
            actuator_count,
            sequence: 0,
            timestamp_ns: 0,
            daemon_epoch: 0,
            timing: LoopTiming {
                cycle: 0,
                period_ns: 0,
                last_period_ns: 0,
                wake_latency_ns: 0,
                wake_latency_max_ns: 0,
                compute_ns: 0,
                compute_max_ns: 0,
                overruns: 0,
                degraded: 0,
                events_lost: 0,
            },
            actuators: [ActuatorTelemetry::EMPTY; MAX_ACTUATORS],
        }
    }

    /// The configured actuators' entries (at most 64, whatever `actuator_count` says).
    pub fn active(&self) -> &[ActuatorTelemetry] {
        let n = (self.actuator_count as usize).min(MAX_ACTUATORS);
        let (head, _) = self.actuators.split_at(n);
        head
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::DriveState;

    #[test]
    fn stored_enums_are_checked() {
        let mut t = ActuatorTelemetry::EMPTY;
        assert_eq!(t.state(), Some(ActuatorState::Off));
        assert_eq!(t.drive_state(), None);
        t.state = 9;
        t.drive_state = DriveState::Fault.raw();
        assert_eq!(t.state(), None);
        assert_eq!(t.drive_state(), Some(DriveState::Fault));
        for s in 0..=4 {
            assert_eq!(ActuatorState::from_raw(s).map(ActuatorState::raw), Some(s));
        }
        t.faults = FaultFlags::EMCY | FaultFlags::DRIVE_FAULT;
        assert!(
            t.faults().contains(FaultFlags::EMCY) && !t.faults().contains(FaultFlags::BUS_ERROR)
        );
    }

    #[test]
    fn active_entries_never_exceed_64() {
        let mut f = TelemetryFrame::new(12);
        assert_eq!(f.active().len(), 12);
        f.actuator_count = u32::MAX;
        assert_eq!(f.active().len(), MAX_ACTUATORS);
        assert!(DegradedFlags(3).contains(DegradedFlags::NO_MLOCK));
    }
}
