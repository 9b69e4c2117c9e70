//! Bringing one drive up over the wire, as a non-blocking state machine stepped once per
//! cycle (DESIGN.md §3):
//!
//! 1. NMT reset node (0x000 `81 nn`), wait for its boot-up message (0x700+n `00`);
//! 2. SDO uploads of the identity object 0x1018 (vendor id, product code, major revision),
//!    each compared with what the configuration expects;
//! 3. SDO download of the heartbeat producer time 0x1017 (the consumer timeout / 3, ms);
//! 4. the drive's protection against a master that goes quiet (DESIGN.md §9, issue 13):
//!    SDO downloads of its consumer heartbeat time 0x1016:01 (sead's node id and the
//!    consumer time), its RPDO timeout 0x1400:05 and its abort connection option 0x6007
//!    (1: fault) — a drive that stops hearing sead's heartbeat or commands faults by itself;
//! 5. SDO download of the mode of operation 0x6060 (10 torque, 9 velocity, −1 valve);
//! 6. NMT start (0x000 `01 nn`), wait for the first TPDO;
//! 7. CiA 402 to *switched on* through the RPDO's controlword (shutdown → switch on); the
//!    drive stays there, power stage on and command zero, until a client enables the
//!    actuator (then enable operation).
//!
//! A bring-up either switches the drive on at its end ([`BringUp::begin`]: at start and
//! after a clear) or only configures and starts it ([`BringUp::recover`] after the bus came
//! back, [`BringUp::recover_after_boot`] after the drive rebooted): its frames flow again, so
//! the latched faults' causes can go away, and a clear then only switches it on
//! ([`BringUp::switch_on`]).
//!
//! One request is outstanding at a time; each waits a bounded number of cycles and is
//! retried [`MAX_ATTEMPTS`] times before bring-up fails with a typed [`BringUpError`]. No
//! allocation, no panics: everything here is `Copy` and fixed-size.

use sea_protocol::cia402::{ControlCommand, Controlword, DriveState};
use sea_protocol::cob::NodeId;
use sea_protocol::message::Message;
use sea_protocol::nmt::{NmtCommand, NmtCommandSpecifier, NmtTarget};
use sea_protocol::reference_node as rn;
use sea_protocol::sdo::{ObjectAddr, SdoData, SdoRequest, SdoResponse};

use crate::rtconfig::{ABORT_CONNECTION_FAULT, ActuatorPlan};

/// Attempts per request before bring-up fails.
pub const MAX_ATTEMPTS: u8 = 3;
/// How long a drive may take to answer an NMT reset with its boot-up message, s.
pub const BOOT_TIMEOUT_S: f64 = 2.0;
/// How long a drive may take to answer an SDO request, s.
pub const SDO_TIMEOUT_S: f64 = 0.1;
/// How long after NMT start the first TPDO and then *switched on* may take, s.
pub const START_TIMEOUT_S: f64 = 0.5;

/// The SDO requests of bring-up, in order.
pub const SDO_STEPS: usize = 8;

/// One SDO step: read and compare, or write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoStep {
    /// Upload `addr`; `(value & mask) == expect` or bring-up fails.
    Check {
        /// The object.
        addr: ObjectAddr,
        /// The bits compared.
        mask: u32,
        /// Their expected value.
        expect: u32,
    },
    /// Download `data` to `addr`.
    Write {
        /// The object.
        addr: ObjectAddr,
        /// The value.
        data: SdoData,
    },
}

impl SdoStep {
    fn request(self) -> SdoRequest {
        match self {
            Self::Check { addr, .. } => SdoRequest::Upload { addr },
            Self::Write { addr, data } => SdoRequest::Download { addr, data },
        }
    }

    fn addr(self) -> ObjectAddr {
        match self {
            Self::Check { addr, .. } | Self::Write { addr, .. } => addr,
        }
    }
}

/// Why a drive's bring-up failed (telemetry shows `BRING_UP_FAILED`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BringUpError {
    /// No boot-up message after NMT reset.
    NoBootUp,
    /// No answer to the SDO request for this object.
    SdoTimeout(ObjectAddr),
    /// The drive aborted the SDO transfer of this object (CiA 301 abort code).
    SdoAbort(ObjectAddr, u32),
    /// An identity object does not hold what the configuration expects.
    IdentityMismatch {
        /// The object.
        addr: ObjectAddr,
        /// The expected (masked) value.
        expected: u32,
        /// The value read (masked).
        got: u32,
    },
    /// No TPDO after NMT start.
    NoTpdo,
    /// The drive did not reach *switched on*.
    Cia402Timeout,
}

/// Where a drive's bring-up is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Not started (or stopped at shutdown).
    Idle,
    /// NMT reset sent, waiting for the boot-up message.
    Reset,
    /// SDO step `n` of [`SDO_STEPS`].
    Sdo(u8),
    /// NMT start sent, waiting for the first TPDO.
    Start,
    /// Moving the drive to *switched on* through the controlword.
    Cia402,
    /// Done: the drive is configured and its frames flow (switched on, unless the bring-up
    /// only configured it).
    Up,
    /// Failed (latched until faults are cleared).
    Failed(BringUpError),
}

/// What bring-up saw of its drive this cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct Observed {
    /// A boot-up message arrived.
    pub booted: bool,
    /// The last SDO response that arrived.
    pub sdo: Option<SdoResponse>,
    /// The drive state of this cycle's TPDO, if one arrived.
    pub drive_state: Option<DriveState>,
}

/// What one bring-up step asks of the cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Action {
    /// A frame to send now (NMT or SDO).
    pub send: Option<Message>,
    /// Something happened.
    pub event: Option<Event>,
}

/// Bring-up milestones the cycle reacts to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// The drive confirmed its heartbeat producer time: heartbeat ages count from now.
    HeartbeatConfigured,
    /// The drive is switched on: the supervisor goes to Ready.
    Complete,
    /// The drive is configured and started (a bring-up that does not switch it on).
    Configured,
    /// Bring-up failed.
    Failed(BringUpError),
}

/// One drive's bring-up.
#[derive(Clone, Copy, Debug)]
pub struct BringUp {
    node: NodeId,
    phase: Phase,
    sent: bool,
    waited: u32,
    attempts: u8,
    /// Whether this bring-up ends with the drive switched on.
    switch_on: bool,
    steps: [SdoStep; SDO_STEPS],
    boot_timeout: u32,
    sdo_timeout: u32,
    start_timeout: u32,
}

fn cycles(seconds: f64, period: f64) -> u32 {
    let n = (seconds / period).ceil();
    if n.is_finite() && n >= 2.0 {
        n.min(f64::from(u32::MAX)) as u32
    } else {
        2
    }
}

/// The controlword that takes a drive to *switched on* and keeps it there (power stage on,
/// not following the command): the Ready state of the daemon.
pub const fn ready_controlword(state: DriveState) -> Controlword {
    Controlword::for_command(match state {
        DriveState::SwitchOnDisabled => ControlCommand::Shutdown,
        DriveState::ReadyToSwitchOn | DriveState::SwitchedOn => ControlCommand::SwitchOn,
        DriveState::OperationEnabled => ControlCommand::DisableOperation,
        DriveState::NotReadyToSwitchOn
        | DriveState::QuickStopActive
        | DriveState::FaultReactionActive
        | DriveState::Fault => ControlCommand::DisableVoltage,
    })
}

impl BringUp {
    /// The bring-up of `plan`'s drive at loop period `period` (s), whose consumer heartbeat
    /// watches `master` (sead's node id).
    pub fn new(plan: &ActuatorPlan, master: NodeId, period: f64) -> Self {
        let id = plan.identity;
        Self {
            node: plan.node,
            phase: Phase::Idle,
            sent: false,
            waited: 0,
            attempts: 0,
            switch_on: true,
            steps: [
                SdoStep::Check {
                    addr: rn::VENDOR_ID,
                    mask: u32::MAX,
                    expect: id.vendor_id,
                },
                SdoStep::Check {
                    addr: rn::PRODUCT_CODE,
                    mask: u32::MAX,
                    expect: id.product_code,
                },
                SdoStep::Check {
                    addr: rn::REVISION,
                    mask: 0xFFFF_0000,
                    expect: u32::from(id.revision_major) << 16,
                },
                SdoStep::Write {
                    addr: rn::HEARTBEAT_TIME,
                    data: SdoData::u16(plan.heartbeat_producer_ms),
                },
                SdoStep::Write {
                    addr: rn::CONSUMER_HEARTBEAT_TIME,
                    data: SdoData::u32(
                        (u32::from(master.get()) << 16) | u32::from(plan.master_heartbeat_ms),
                    ),
                },
                SdoStep::Write {
                    addr: rn::RPDO1_EVENT_TIMER,
                    data: SdoData::u16(plan.rpdo_timeout_ms),
                },
                SdoStep::Write {
                    addr: rn::ABORT_CONNECTION_OPTION,
                    data: SdoData::i16(ABORT_CONNECTION_FAULT),
                },
                SdoStep::Write {
                    addr: rn::MODES_OF_OPERATION,
                    data: SdoData::i8(plan.kind.mode().raw()),
                },
            ],
            boot_timeout: cycles(BOOT_TIMEOUT_S, period),
            sdo_timeout: cycles(SDO_TIMEOUT_S, period),
            start_timeout: cycles(START_TIMEOUT_S, period),
        }
    }

    /// Where bring-up is.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether the drive has been started (NMT operational: RPDOs are listened to).
    pub fn started(&self) -> bool {
        matches!(self.phase, Phase::Start | Phase::Cia402 | Phase::Up)
    }

    /// Whether a request is outstanding whose answer (boot-up message, SDO response) the
    /// cycle should wait for, within the sync window, like a TPDO.
    pub fn awaits_answer(&self) -> bool {
        self.sent && matches!(self.phase, Phase::Reset | Phase::Sdo(_))
    }

    /// (Re)starts from the NMT reset, to end with the drive switched on.
    pub fn begin(&mut self) {
        self.switch_on = true;
        self.enter(Phase::Reset);
    }

    /// Configures and starts the drive again from the NMT reset (the bus came back: the
    /// drive's state is unknown), without switching it on.
    pub fn recover(&mut self) {
        self.switch_on = false;
        self.enter(Phase::Reset);
    }

    /// Configures and starts a drive that rebooted (it sent its boot-up message: no reset
    /// needed), without switching it on.
    pub fn recover_after_boot(&mut self) {
        self.switch_on = false;
        self.enter(Phase::Sdo(0));
    }

    /// Takes a configured, started drive ([`Phase::Up`]) to *switched on*.
    pub fn switch_on(&mut self) {
        self.switch_on = true;
        self.enter(Phase::Cia402);
        self.sent = true;
    }

    /// Whether a bring-up request is under way (reset, set-up or start).
    pub fn in_progress(&self) -> bool {
        matches!(self.phase, Phase::Reset | Phase::Sdo(_) | Phase::Start)
    }

    /// Back to idle (shutdown).
    pub fn stop(&mut self) {
        self.enter(Phase::Idle);
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.sent = false;
        self.waited = 0;
        self.attempts = 0;
    }

    fn nmt(&self, specifier: NmtCommandSpecifier) -> Message {
        Message::Nmt(NmtCommand {
            specifier,
            target: NmtTarget::Node(self.node),
        })
    }

    fn fail(&mut self, error: BringUpError) -> Action {
        self.enter(Phase::Failed(error));
        Action {
            send: None,
            event: Some(Event::Failed(error)),
        }
    }

    /// Waits one more cycle for an answer: retries the request, or fails with `error`.
    fn wait(&mut self, timeout: u32, error: BringUpError) -> Action {
        self.waited = self.waited.saturating_add(1);
        if self.waited <= timeout {
            return Action {
                send: None,
                event: None,
            };
        }
        self.attempts = self.attempts.saturating_add(1);
        if self.attempts >= MAX_ATTEMPTS {
            return self.fail(error);
        }
        self.sent = false;
        self.waited = 0;
        self.send_request()
    }

    /// Sends the current phase's request (if it has one).
    fn send_request(&mut self) -> Action {
        let send = match self.phase {
            Phase::Reset => Some(self.nmt(NmtCommandSpecifier::ResetNode)),
            Phase::Sdo(i) => self.steps.get(usize::from(i)).map(|s| Message::SdoRequest {
                node: self.node,
                request: s.request(),
            }),
            Phase::Start => Some(self.nmt(NmtCommandSpecifier::Start)),
            Phase::Idle | Phase::Cia402 | Phase::Up | Phase::Failed(_) => None,
        };
        self.sent = true;
        self.waited = 0;
        Action { send, event: None }
    }

    fn next_sdo(&mut self, i: u8) -> Phase {
        if usize::from(i) + 1 < SDO_STEPS {
            Phase::Sdo(i + 1)
        } else {
            Phase::Start
        }
    }

    /// One cycle of bring-up with what was seen of the drive this cycle.
    pub fn step(&mut self, seen: &Observed) -> Action {
        let idle = Action {
            send: None,
            event: None,
        };
        match self.phase {
            Phase::Idle | Phase::Up | Phase::Failed(_) => idle,
            _ if !self.sent => self.send_request(),
            Phase::Reset => {
                if seen.booted {
                    self.enter(Phase::Sdo(0));
                    self.send_request()
                } else {
                    self.wait(self.boot_timeout, BringUpError::NoBootUp)
                }
            }
            Phase::Sdo(i) => {
                let Some(step) = self.steps.get(usize::from(i)).copied() else {
                    return self.fail(BringUpError::NoBootUp);
                };
                let addr = step.addr();
                match (step, seen.sdo) {
                    (_, Some(SdoResponse::Abort { addr: a, code })) if a == addr => {
                        self.fail(BringUpError::SdoAbort(addr, code.raw()))
                    }
                    (
                        SdoStep::Check { mask, expect, .. },
                        Some(SdoResponse::Upload { addr: a, data }),
                    ) if a == addr => {
                        let got = data.to_u32() & mask;
                        if got != expect {
                            return self.fail(BringUpError::IdentityMismatch {
                                addr,
                                expected: expect,
                                got,
                            });
                        }
                        let next = self.next_sdo(i);
                        self.enter(next);
                        self.send_request()
                    }
                    (SdoStep::Write { .. }, Some(SdoResponse::Download { addr: a }))
                        if a == addr =>
                    {
                        let next = self.next_sdo(i);
                        self.enter(next);
                        let mut action = self.send_request();
                        if addr == rn::HEARTBEAT_TIME {
                            action.event = Some(Event::HeartbeatConfigured);
                        }
                        action
                    }
                    _ => self.wait(self.sdo_timeout, BringUpError::SdoTimeout(addr)),
                }
            }
            Phase::Start => {
                if seen.drive_state.is_some() && !self.switch_on {
                    self.enter(Phase::Up);
                    Action {
                        send: None,
                        event: Some(Event::Configured),
                    }
                } else if seen.drive_state.is_some() {
                    self.enter(Phase::Cia402);
                    self.sent = true;
                    idle
                } else {
                    self.wait(self.start_timeout, BringUpError::NoTpdo)
                }
            }
            Phase::Cia402 => {
                if seen.drive_state == Some(DriveState::SwitchedOn) {
                    self.enter(Phase::Up);
                    Action {
                        send: None,
                        event: Some(Event::Complete),
                    }
                } else {
                    self.waited = self.waited.saturating_add(1);
                    if self.waited > self.start_timeout {
                        self.fail(BringUpError::Cia402Timeout)
                    } else {
                        idle
                    }
                }
            }
        }
    }
}
