//! CiA 402 (IEC 61800-7-201) drive state machine: controlword (0x6040) commands, statusword
//! (0x6041) → drive state, modes of operation (0x6060), and the state machine from both
//! sides as pure functions:
//!
//! - [`next_step`] (daemon side): from the drive's state and a [`Goal`], the controlword to
//!   send next;
//! - [`drive_transition`] (drive side, for the emulator): from the drive's state and the
//!   controlword received, the next state.
//!
//! The two agree: iterating them together reaches every goal from every state (tested).
//!
//! The reference node implements quick-stop option code 6 (0x605A): in quick stop the drive
//! brings its command to zero and *stays* in quick-stop-active until voltage is disabled
//! (transition 12) or operation is enabled again (transition 16).

/// A controlword (object 0x6040).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Controlword(u16);

/// The commands of the CiA 402 device control (what the daemon sends).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlCommand {
    /// Shutdown, `0bxxxx_x110` → 0x0006 (transitions 2, 6, 8).
    Shutdown,
    /// Switch on, `0bxxxx_0111` → 0x0007 (transition 3).
    SwitchOn,
    /// Enable operation, `0bxxxx_1111` → 0x000F (transitions 4, 16).
    EnableOperation,
    /// Disable voltage, `0bxxxx_xx0x` → 0x0000 (transitions 7, 9, 10, 12).
    DisableVoltage,
    /// Quick stop, `0bxxxx_x01x` → 0x0002 (transitions 7, 10, 11).
    QuickStop,
    /// Disable operation, `0bxxxx_0111` → 0x0007 (transition 5; same bits as switch on).
    DisableOperation,
    /// Fault reset, rising edge of bit 7 → 0x0080 (transition 15).
    FaultReset,
}

/// What the low four bits of a controlword command (the drive's reading; bit 7, fault reset,
/// is edge-triggered and read separately with [`Controlword::fault_reset`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceCommand {
    /// Bit 1 (enable voltage) clear.
    DisableVoltage,
    /// Bit 1 set, bit 2 (quick stop, active low) clear.
    QuickStop,
    /// Bits 2, 1 set, bit 0 clear.
    Shutdown,
    /// Bits 2, 1, 0 set, bit 3 clear: switch on, or disable operation from
    /// operation-enabled.
    SwitchOn,
    /// Bits 3, 2, 1, 0 set.
    EnableOperation,
}

impl Controlword {
    /// Bit 0: switch on.
    pub const SWITCH_ON_BIT: u16 = 1 << 0;
    /// Bit 1: enable voltage.
    pub const ENABLE_VOLTAGE_BIT: u16 = 1 << 1;
    /// Bit 2: quick stop (0 = quick stop requested).
    pub const QUICK_STOP_BIT: u16 = 1 << 2;
    /// Bit 3: enable operation.
    pub const ENABLE_OPERATION_BIT: u16 = 1 << 3;
    /// Bit 7: fault reset (rising edge).
    pub const FAULT_RESET_BIT: u16 = 1 << 7;
    /// Bit 8: halt.
    pub const HALT_BIT: u16 = 1 << 8;

    /// A controlword from its raw value.
    pub const fn new(raw: u16) -> Self {
        Self(raw)
    }

    /// The raw value.
    pub const fn raw(self) -> u16 {
        self.0
    }

    /// The controlword for a command (all other bits clear).
    pub const fn for_command(command: ControlCommand) -> Self {
        Self(match command {
            ControlCommand::Shutdown => 0x0006,
            ControlCommand::SwitchOn | ControlCommand::DisableOperation => 0x0007,
            ControlCommand::EnableOperation => 0x000F,
            ControlCommand::DisableVoltage => 0x0000,
            ControlCommand::QuickStop => 0x0002,
            ControlCommand::FaultReset => 0x0080,
        })
    }

    /// The command of the low four bits.
    pub const fn command(self) -> DeviceCommand {
        let cw = self.0;
        if cw & Self::ENABLE_VOLTAGE_BIT == 0 {
            DeviceCommand::DisableVoltage
        } else if cw & Self::QUICK_STOP_BIT == 0 {
            DeviceCommand::QuickStop
        } else if cw & Self::SWITCH_ON_BIT == 0 {
            DeviceCommand::Shutdown
        } else if cw & Self::ENABLE_OPERATION_BIT == 0 {
            DeviceCommand::SwitchOn
        } else {
            DeviceCommand::EnableOperation
        }
    }

    /// Whether bit 7 (fault reset) is set.
    pub const fn fault_reset(self) -> bool {
        self.0 & Self::FAULT_RESET_BIT != 0
    }

    /// Whether bit 8 (halt) is set.
    pub const fn halt(self) -> bool {
        self.0 & Self::HALT_BIT != 0
    }
}

impl From<ControlCommand> for Controlword {
    fn from(command: ControlCommand) -> Self {
        Self::for_command(command)
    }
}

/// The states of the CiA 402 drive state machine. The discriminants are the values used in
/// the shared-memory contract.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DriveState {
    /// Not ready to switch on: initialising (`xxxx_xxxx_x0xx_0000`).
    NotReadyToSwitchOn = 0,
    /// Switch on disabled (`x1xx_0000`).
    SwitchOnDisabled = 1,
    /// Ready to switch on (`x01x_0001`).
    ReadyToSwitchOn = 2,
    /// Switched on (`x01x_0011`).
    SwitchedOn = 3,
    /// Operation enabled: the drive follows the command (`x01x_0111`).
    OperationEnabled = 4,
    /// Quick stop active (`x00x_0111`).
    QuickStopActive = 5,
    /// Fault reaction active (`x0xx_1111`).
    FaultReactionActive = 6,
    /// Fault (`x0xx_1000`).
    Fault = 7,
}

impl DriveState {
    /// All states.
    pub const ALL: [Self; 8] = [
        Self::NotReadyToSwitchOn,
        Self::SwitchOnDisabled,
        Self::ReadyToSwitchOn,
        Self::SwitchedOn,
        Self::OperationEnabled,
        Self::QuickStopActive,
        Self::FaultReactionActive,
        Self::Fault,
    ];

    /// The state for a discriminant (as stored in shared memory), or `None`.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::NotReadyToSwitchOn),
            1 => Some(Self::SwitchOnDisabled),
            2 => Some(Self::ReadyToSwitchOn),
            3 => Some(Self::SwitchedOn),
            4 => Some(Self::OperationEnabled),
            5 => Some(Self::QuickStopActive),
            6 => Some(Self::FaultReactionActive),
            7 => Some(Self::Fault),
            _ => None,
        }
    }

    /// The discriminant.
    pub const fn raw(self) -> u8 {
        self as u8
    }

    /// The statusword bits 0–3, 5, 6 that encode this state (other bits clear).
    pub const fn statusword_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0x0000,
            Self::SwitchOnDisabled => 0x0040,
            Self::ReadyToSwitchOn => 0x0021,
            Self::SwitchedOn => 0x0023,
            Self::OperationEnabled => 0x0027,
            Self::QuickStopActive => 0x0007,
            Self::FaultReactionActive => 0x000F,
            Self::Fault => 0x0008,
        }
    }
}

/// A statusword (object 0x6041).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Statusword(u16);

/// A statusword whose state bits match no CiA 402 state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidStatusword {
    /// The statusword received.
    pub raw: u16,
}

impl Statusword {
    /// Bit 4: voltage enabled.
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Bit 7: warning.
    pub const WARNING: u16 = 1 << 7;
    /// Bit 9: remote (the controlword is obeyed).
    pub const REMOTE: u16 = 1 << 9;
    /// Bit 10: target reached.
    pub const TARGET_REACHED: u16 = 1 << 10;
    /// Bit 11: internal limit active.
    pub const INTERNAL_LIMIT_ACTIVE: u16 = 1 << 11;

    /// A statusword from its raw value.
    pub const fn new(raw: u16) -> Self {
        Self(raw)
    }

    /// The statusword a drive in `state` reports, with `flags` (e.g. [`Self::REMOTE`]) added.
    pub const fn for_state(state: DriveState, flags: u16) -> Self {
        Self((flags & !0x006F) | state.statusword_bits())
    }

    /// The raw value.
    pub const fn raw(self) -> u16 {
        self.0
    }

    /// The drive state the statusword encodes (CiA 402 table 30 masks).
    pub const fn state(self) -> Result<DriveState, InvalidStatusword> {
        let sw = self.0;
        let s = match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => DriveState::NotReadyToSwitchOn,
            (0x40, _) => DriveState::SwitchOnDisabled,
            (_, 0x21) => DriveState::ReadyToSwitchOn,
            (_, 0x23) => DriveState::SwitchedOn,
            (_, 0x27) => DriveState::OperationEnabled,
            (_, 0x07) => DriveState::QuickStopActive,
            (0x0F, _) => DriveState::FaultReactionActive,
            (0x08, _) => DriveState::Fault,
            _ => return Err(InvalidStatusword { raw: sw }),
        };
        Ok(s)
    }

    /// Whether every bit of `mask` is set.
    pub const fn contains(self, mask: u16) -> bool {
        self.0 & mask == mask
    }
}

/// Mode of operation (objects 0x6060 / 0x6061, INTEGER8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OperationMode {
    /// 8: cyclic synchronous position.
    CyclicSyncPosition,
    /// 9: cyclic synchronous velocity (the velocity-source SEA, thesis ch. 3).
    CyclicSyncVelocity,
    /// 10: cyclic synchronous torque (the EM SEA under force control, thesis ch. 5).
    CyclicSyncTorque,
    /// −1 (manufacturer specific): cyclic synchronous valve current, the reference node's
    /// servo-valve mode (thesis ch. 4). The command is object 0x2100.
    CyclicSyncValveCurrent,
    /// Any other value, kept as received.
    Other(i8),
}

impl OperationMode {
    /// The mode for a raw 0x6060/0x6061 value.
    pub const fn from_raw(raw: i8) -> Self {
        match raw {
            8 => Self::CyclicSyncPosition,
            9 => Self::CyclicSyncVelocity,
            10 => Self::CyclicSyncTorque,
            -1 => Self::CyclicSyncValveCurrent,
            other => Self::Other(other),
        }
    }

    /// The raw value.
    pub const fn raw(self) -> i8 {
        match self {
            Self::CyclicSyncPosition => 8,
            Self::CyclicSyncVelocity => 9,
            Self::CyclicSyncTorque => 10,
            Self::CyclicSyncValveCurrent => -1,
            Self::Other(raw) => raw,
        }
    }
}

/// Where the daemon wants a drive to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Goal {
    /// Operation enabled: the drive follows the cyclic command.
    OperationEnabled,
    /// Not producing motion: quick-stop-active if it was enabled; any state that does not
    /// follow the command counts as reached.
    QuickStop,
    /// Power stage off: switch-on-disabled (or fault, which is also off).
    Disabled,
    /// No fault latched: leave the fault state (to switch-on-disabled).
    FaultReset,
}

impl Goal {
    /// All goals.
    pub const ALL: [Self; 4] = [
        Self::OperationEnabled,
        Self::QuickStop,
        Self::Disabled,
        Self::FaultReset,
    ];

    /// Whether a drive in `state` has reached this goal.
    pub const fn is_reached(self, state: DriveState) -> bool {
        use DriveState as S;
        match self {
            Self::OperationEnabled => matches!(state, S::OperationEnabled),
            Self::QuickStop => matches!(
                state,
                S::QuickStopActive
                    | S::SwitchOnDisabled
                    | S::ReadyToSwitchOn
                    | S::SwitchedOn
                    | S::Fault
            ),
            Self::Disabled => matches!(state, S::SwitchOnDisabled | S::Fault),
            Self::FaultReset => !matches!(
                state,
                S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn
            ),
        }
    }
}

/// What to do next to move a drive towards a goal. Every variant carries the controlword to
/// put in this cycle's RPDO.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Step {
    /// Send this controlword: it performs the next transition.
    Send(Controlword),
    /// Already there; keep sending this controlword to stay.
    Reached(Controlword),
    /// The drive is in a transient state (initialising, fault reaction) and moves on by
    /// itself; keep sending this controlword meanwhile.
    Wait(Controlword),
    /// The goal needs a fault reset first (operation-enabled asked from fault): faults are
    /// latched until someone clears them deliberately.
    NeedsFaultReset(Controlword),
}

impl Step {
    /// The controlword to send this cycle.
    pub const fn controlword(self) -> Controlword {
        match self {
            Self::Send(cw) | Self::Reached(cw) | Self::Wait(cw) | Self::NeedsFaultReset(cw) => cw,
        }
    }
}

/// The controlword that keeps a drive in `state` (no transition).
pub const fn hold_controlword(state: DriveState) -> Controlword {
    use ControlCommand as C;
    Controlword::for_command(match state {
        DriveState::ReadyToSwitchOn => C::Shutdown,
        DriveState::SwitchedOn => C::SwitchOn,
        DriveState::OperationEnabled => C::EnableOperation,
        DriveState::QuickStopActive => C::QuickStop,
        DriveState::NotReadyToSwitchOn
        | DriveState::SwitchOnDisabled
        | DriveState::FaultReactionActive
        | DriveState::Fault => C::DisableVoltage,
    })
}

const fn send(command: ControlCommand) -> Step {
    Step::Send(Controlword::for_command(command))
}

/// Daemon side: the next controlword towards `goal` for a drive in `state`. `last_sent` is
/// the controlword of the previous cycle (fault reset needs a rising edge of bit 7).
pub const fn next_step(state: DriveState, goal: Goal, last_sent: Controlword) -> Step {
    use ControlCommand as C;
    use DriveState as S;
    let hold = hold_controlword(state);
    if goal.is_reached(state) {
        return Step::Reached(hold);
    }
    match state {
        S::NotReadyToSwitchOn | S::FaultReactionActive => Step::Wait(hold),
        S::Fault => match goal {
            Goal::OperationEnabled => Step::NeedsFaultReset(hold),
            // Bit 7 still high from the previous attempt: drop it first to make an edge.
            _ if last_sent.fault_reset() => send(C::DisableVoltage),
            _ => send(C::FaultReset),
        },
        S::SwitchOnDisabled => send(C::Shutdown),
        S::ReadyToSwitchOn => match goal {
            Goal::OperationEnabled => send(C::SwitchOn),
            _ => send(C::DisableVoltage),
        },
        S::SwitchedOn => match goal {
            Goal::OperationEnabled => send(C::EnableOperation),
            _ => send(C::DisableVoltage),
        },
        S::OperationEnabled => match goal {
            Goal::QuickStop => send(C::QuickStop),
            _ => send(C::DisableVoltage),
        },
        // Leave quick stop through switch-on-disabled (transition 12): every drive supports
        // it, unlike transition 16.
        S::QuickStopActive => send(C::DisableVoltage),
    }
}

/// Drive side: the state after one cycle, given the controlword received now and in the
/// previous cycle, and whether a fault condition is present. Follows the CiA 402 state
/// diagram (transition numbers in the comments); automatic transitions (0→1 after
/// initialisation, 14 after the fault reaction) take one call.
pub const fn drive_transition(
    state: DriveState,
    controlword: Controlword,
    previous: Controlword,
    fault_present: bool,
) -> DriveState {
    use DeviceCommand as D;
    use DriveState as S;
    if fault_present && !matches!(state, S::Fault | S::FaultReactionActive) {
        return S::FaultReactionActive; // 13
    }
    let command = controlword.command();
    match state {
        S::NotReadyToSwitchOn => S::SwitchOnDisabled, // 1
        S::FaultReactionActive => S::Fault,           // 14
        S::Fault => {
            let edge = controlword.fault_reset() && !previous.fault_reset();
            if edge && !fault_present {
                S::SwitchOnDisabled
            } else {
                S::Fault
            } // 15
        }
        S::SwitchOnDisabled => match command {
            D::Shutdown => S::ReadyToSwitchOn, // 2
            _ => S::SwitchOnDisabled,
        },
        S::ReadyToSwitchOn => match command {
            D::SwitchOn | D::EnableOperation => S::SwitchedOn, // 3 (then 4 next cycle)
            D::DisableVoltage | D::QuickStop => S::SwitchOnDisabled, // 7
            D::Shutdown => S::ReadyToSwitchOn,
        },
        S::SwitchedOn => match command {
            D::EnableOperation => S::OperationEnabled, // 4
            D::Shutdown => S::ReadyToSwitchOn,         // 6
            D::DisableVoltage | D::QuickStop => S::SwitchOnDisabled, // 10
            D::SwitchOn => S::SwitchedOn,
        },
        S::OperationEnabled => match command {
            D::SwitchOn => S::SwitchedOn,             // 5
            D::Shutdown => S::ReadyToSwitchOn,        // 8
            D::DisableVoltage => S::SwitchOnDisabled, // 9
            D::QuickStop => S::QuickStopActive,       // 11
            D::EnableOperation => S::OperationEnabled,
        },
        S::QuickStopActive => match command {
            D::DisableVoltage => S::SwitchOnDisabled,  // 12
            D::EnableOperation => S::OperationEnabled, // 16 (quick-stop option code 6)
            D::QuickStop | D::Shutdown | D::SwitchOn => S::QuickStopActive,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_controlwords() {
        use ControlCommand as C;
        let cases = [
            (C::Shutdown, 0x0006, DeviceCommand::Shutdown),
            (C::SwitchOn, 0x0007, DeviceCommand::SwitchOn),
            (C::EnableOperation, 0x000F, DeviceCommand::EnableOperation),
            (C::DisableVoltage, 0x0000, DeviceCommand::DisableVoltage),
            (C::QuickStop, 0x0002, DeviceCommand::QuickStop),
            (C::DisableOperation, 0x0007, DeviceCommand::SwitchOn),
        ];
        for (cmd, raw, decoded) in cases {
            let cw = Controlword::from(cmd);
            assert_eq!(cw.raw(), raw, "{cmd:?}");
            assert_eq!(cw.command(), decoded, "{cmd:?}");
            assert!(!cw.fault_reset());
        }
        assert!(Controlword::from(C::FaultReset).fault_reset());
        // Don't-care bits do not change the command.
        assert_eq!(
            Controlword::new(0xFF71).command(),
            DeviceCommand::DisableVoltage
        );
        assert_eq!(Controlword::new(0x0106).command(), DeviceCommand::Shutdown);
        assert!(Controlword::new(0x0106).halt());
    }

    #[test]
    fn statusword_states_use_the_standard_masks() {
        let cases = [
            (0x0000, DriveState::NotReadyToSwitchOn),
            (0x0250, DriveState::SwitchOnDisabled),
            (0x0231, DriveState::ReadyToSwitchOn),
            (0x0233, DriveState::SwitchedOn),
            (0x1637, DriveState::OperationEnabled),
            (0x0217, DriveState::QuickStopActive),
            (0x021F, DriveState::FaultReactionActive),
            (0x0218, DriveState::Fault),
        ];
        for (raw, state) in cases {
            assert_eq!(Statusword::new(raw).state(), Ok(state), "{raw:#06x}");
        }
        for raw in [0x0001u16, 0x0003, 0x0041, 0x0061, 0x0048] {
            assert_eq!(Statusword::new(raw).state(), Err(InvalidStatusword { raw }));
        }
    }

    #[test]
    fn every_state_encodes_and_decodes_with_any_flags() {
        for state in DriveState::ALL {
            for flags in [
                0u16,
                Statusword::REMOTE | Statusword::VOLTAGE_ENABLED,
                0xFFFF,
            ] {
                assert_eq!(Statusword::for_state(state, flags).state(), Ok(state));
            }
            assert_eq!(DriveState::from_raw(state.raw()), Some(state));
        }
        assert_eq!(DriveState::from_raw(8), None);
    }

    #[test]
    fn statusword_decoding_is_total_and_consistent() {
        for raw in 0..=u16::MAX {
            if let Ok(state) = Statusword::new(raw).state() {
                assert_eq!(raw & 0x6F & mask_of(state), state.statusword_bits());
            }
        }
    }

    fn mask_of(state: DriveState) -> u16 {
        match state {
            DriveState::ReadyToSwitchOn
            | DriveState::SwitchedOn
            | DriveState::OperationEnabled
            | DriveState::QuickStopActive => 0x6F,
            _ => 0x4F,
        }
    }

    #[test]
    fn operation_modes() {
        assert_eq!(OperationMode::from_raw(10), OperationMode::CyclicSyncTorque);
        assert_eq!(
            OperationMode::from_raw(9),
            OperationMode::CyclicSyncVelocity
        );
        assert_eq!(
            OperationMode::from_raw(-1),
            OperationMode::CyclicSyncValveCurrent
        );
        for raw in i8::MIN..=i8::MAX {
            assert_eq!(OperationMode::from_raw(raw).raw(), raw);
        }
    }

    /// Runs client and drive together; returns the state once the goal is reached. When the
    /// client says a fault reset is needed, it plays the daemon clearing the fault first.
    fn drive_to(
        mut state: DriveState,
        goal: Goal,
        mut last: Controlword,
    ) -> Option<(DriveState, Controlword)> {
        let mut current = goal;
        let mut needed_reset = false;
        for _ in 0..16 {
            let step = next_step(state, current, last);
            match step {
                Step::Reached(cw) if current == goal => {
                    assert!(goal.is_reached(state));
                    // Only a start in (or on the way to) fault may need a reset.
                    assert!(!needed_reset || goal == Goal::OperationEnabled);
                    return Some((state, cw));
                }
                Step::Reached(_) => {
                    current = goal;
                    continue;
                }
                Step::NeedsFaultReset(_) => {
                    assert_eq!(state, DriveState::Fault);
                    needed_reset = true;
                    current = Goal::FaultReset;
                    continue;
                }
                Step::Send(_) | Step::Wait(_) => {}
            }
            let cw = step.controlword();
            state = drive_transition(state, cw, last, false);
            last = cw;
        }
        None
    }

    #[test]
    fn client_and_drive_reach_every_goal_from_every_state() {
        let lasts = [0x0000, 0x0080, 0x000F, 0x0006].map(Controlword::new);
        for start in DriveState::ALL {
            for goal in Goal::ALL {
                for last in lasts {
                    let Some((end, hold)) = drive_to(start, goal, last) else {
                        panic!("{goal:?} not reached from {start:?} (last {last:?})")
                    };
                    assert!(goal.is_reached(end), "{start:?} {goal:?} → {end:?}");
                    // Holding the reached controlword keeps the drive where it is.
                    assert_eq!(drive_transition(end, hold, hold, false), end);
                }
            }
        }
        assert!(matches!(
            next_step(
                DriveState::Fault,
                Goal::OperationEnabled,
                Controlword::default()
            ),
            Step::NeedsFaultReset(_)
        ));
    }

    #[test]
    fn bring_up_sequence_is_shutdown_switch_on_enable() {
        let mut state = DriveState::SwitchOnDisabled;
        let mut last = Controlword::default();
        let mut sent = [0u16; 3];
        for slot in &mut sent {
            let cw = next_step(state, Goal::OperationEnabled, last).controlword();
            *slot = cw.raw();
            state = drive_transition(state, cw, last, false);
            last = cw;
        }
        assert_eq!(sent, [0x0006, 0x0007, 0x000F]);
        assert_eq!(state, DriveState::OperationEnabled);
    }

    #[test]
    fn fault_from_any_state_and_reset_needs_an_edge() {
        for state in DriveState::ALL {
            let next = drive_transition(
                state,
                Controlword::new(0x000F),
                Controlword::new(0x000F),
                true,
            );
            // The fault reaction completes (14) even while the fault persists.
            let expected = match state {
                DriveState::Fault | DriveState::FaultReactionActive => DriveState::Fault,
                _ => DriveState::FaultReactionActive,
            };
            assert_eq!(next, expected, "{state:?}");
        }
        assert_eq!(
            drive_transition(
                DriveState::FaultReactionActive,
                Controlword::default(),
                Controlword::default(),
                false
            ),
            DriveState::Fault
        );
        let reset = Controlword::from(ControlCommand::FaultReset);
        // Bit 7 held high: no edge, no reset.
        assert_eq!(
            drive_transition(DriveState::Fault, reset, reset, false),
            DriveState::Fault
        );
        assert_eq!(
            drive_transition(DriveState::Fault, reset, Controlword::default(), false),
            DriveState::SwitchOnDisabled
        );
        // A persisting fault cannot be reset.
        assert_eq!(
            drive_transition(DriveState::Fault, reset, Controlword::default(), true),
            DriveState::Fault
        );
        // The client drops bit 7 before trying again.
        assert_eq!(
            next_step(DriveState::Fault, Goal::FaultReset, reset),
            Step::Send(Controlword::default())
        );
        assert_eq!(
            next_step(DriveState::Fault, Goal::FaultReset, Controlword::default()),
            Step::Send(reset)
        );
    }

    #[test]
    fn quick_stop_from_operation_enabled() {
        let s = next_step(
            DriveState::OperationEnabled,
            Goal::QuickStop,
            Controlword::new(0x0F),
        );
        assert_eq!(s, Step::Send(Controlword::new(0x0002)));
        let next = drive_transition(
            DriveState::OperationEnabled,
            s.controlword(),
            Controlword::new(0x0F),
            false,
        );
        assert_eq!(next, DriveState::QuickStopActive);
        // Option code 6: stays there while quick stop is held; 16 back to enabled.
        assert_eq!(
            drive_transition(next, Controlword::new(2), Controlword::new(2), false),
            next
        );
        assert_eq!(
            drive_transition(next, Controlword::new(0x0F), Controlword::new(2), false),
            DriveState::OperationEnabled
        );
    }
}
