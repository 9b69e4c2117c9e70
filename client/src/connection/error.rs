//! Typed errors of the client library, each saying what to do.

use std::fmt;
use std::time::Duration;

use sea_protocol::shm::control::{ControlResult, GainsRejection};
use sea_protocol::shm::telemetry::FaultFlags;

use crate::validate::InvalidInput;

/// Why [`Client::connect`](super::Client::connect) failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ConnectError {
    /// The instance name is not 1–32 bytes of `[A-Za-z0-9_.-]`.
    InvalidInstance(String),
    /// No daemon serves this instance (its `control` service does not exist).
    DaemonAbsent {
        /// The instance.
        instance: String,
    },
    /// The daemon is starting: some of its services exist, not all yet, or it did not answer
    /// within the timeout.
    DaemonStarting {
        /// The instance.
        instance: String,
        /// What is missing.
        detail: String,
    },
    /// The daemon speaks another contract version.
    VersionMismatch {
        /// The daemon's version (0 when its message types differ so much that iceoryx2
        /// refused to open the service, so its number is unknown).
        daemon: u32,
        /// This client's version.
        client: u32,
    },
    /// iceoryx2 failed otherwise (permissions, a corrupted or foreign root directory).
    Ipc(String),
}

impl fmt::Display for ConnectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidInstance(name) => write!(
                f,
                "invalid instance name {name:?}: use 1-32 characters of A-Z a-z 0-9 _ . -"
            ),
            Self::DaemonAbsent { instance } => write!(
                f,
                "sead instance {instance:?} is not running: start it (`systemctl start sead`, or `sead --sim` for the emulator); if it runs, check that both use the same SEA_IPC_ROOT"
            ),
            Self::DaemonStarting { instance, detail } => write!(
                f,
                "sead instance {instance:?} is starting ({detail}): retry in a moment"
            ),
            Self::VersionMismatch { daemon, client } => {
                let daemon = if *daemon == 0 {
                    "another".to_string()
                } else {
                    daemon.to_string()
                };
                write!(
                    f,
                    "sead speaks contract version {daemon} but this client speaks {client}: use a client built from the same release as the daemon"
                )
            }
            Self::Ipc(m) => write!(f, "iceoryx2: {m}"),
        }
    }
}

impl std::error::Error for ConnectError {}

/// Why a request or a data operation failed.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientError {
    /// The daemon refused the request.
    Refused {
        /// Its result code.
        result: ControlResult,
        /// The actuator concerned (`None` if none).
        actuator: Option<u32>,
        /// For [`ControlResult::OwnedByOtherClient`]: the owner's client id and pid.
        owner: Option<(u64, u32)>,
        /// For [`ControlResult::InvalidGains`]: which gain and why.
        gains: Option<GainsRejection>,
        /// For [`ControlResult::Faulted`] and [`ControlResult::NoFreshSetpoint`]: the
        /// [`FaultFlags`](sea_protocol::shm::telemetry::FaultFlags) bits of the conditions the
        /// request waits for (0: none named).
        waiting_for: u32,
    },
    /// The daemon did not answer within the timeout.
    Timeout,
    /// The daemon restarted (its epoch changed): the client reconnected, every claim is gone
    /// and the daemon brought the actuators up in their safe state; claim again.
    DaemonRestarted {
        /// The previous epoch.
        old_epoch: u64,
        /// The new one.
        new_epoch: u64,
    },
    /// The daemon went away and could not be reached again.
    Disconnected(ConnectError),
    /// The daemon's process is gone (died or stopped): no telemetry for `silent_for` and
    /// iceoryx2 shows its telemetry publisher dead or absent.
    DaemonGone {
        /// The instance.
        instance: String,
        /// The daemon's process id (as it reported it).
        pid: u32,
        /// How long no telemetry frame came.
        silent_for: Duration,
    },
    /// The daemon's process lives but published no telemetry for `silent_for` (its RT loop
    /// is stopped or stalled).
    NoTelemetry {
        /// The instance.
        instance: String,
        /// How long no telemetry frame came.
        silent_for: Duration,
    },
    /// The client refused to send something out of range (nothing was sent).
    Invalid(InvalidInput),
    /// The answer was malformed.
    BadResponse(String),
    /// iceoryx2 failed.
    Ipc(String),
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Refused {
                result,
                actuator,
                owner,
                gains,
                waiting_for,
            } => {
                write!(f, "refused: {result:?}")?;
                if let Some(a) = actuator {
                    write!(f, " (actuator {a})")?;
                }
                if let Some((id, pid)) = owner {
                    write!(
                        f,
                        ": owned by client {id:#x} (pid {pid}); release it there or stop that process"
                    )?;
                }
                if let Some(g) = gains {
                    write!(f, ": {g:?}")?;
                }
                match result {
                    ControlResult::Faulted if *waiting_for != 0 => {
                        f.write_str(": waiting for ")?;
                        let mut names = FaultFlags::NAMES
                            .iter()
                            .filter(|(bit, _)| waiting_for & bit != 0)
                            .map(|(_, name)| *name);
                        if let Some(first) = names.next() {
                            f.write_str(first)?;
                        }
                        for name in names {
                            write!(f, ", {name}")?;
                        }
                        f.write_str(" to go away (then clear)")
                    }
                    ControlResult::Faulted => write!(f, ": clear the fault first"),
                    ControlResult::NoFreshSetpoint => {
                        write!(
                            f,
                            ": no setpoint from this client yet; send one, then enable"
                        )
                    }
                    ControlResult::NotOwner => write!(f, ": claim the actuator first"),
                    ControlResult::NotReady => write!(f, ": the drives are still bringing up"),
                    ControlResult::BadCredential => write!(
                        f,
                        ": the daemon holds this client id's claim under a key this request does not prove (another process using this client's id?)"
                    ),
                    _ => Ok(()),
                }
            }
            Self::Timeout => write!(f, "the daemon did not answer in time"),
            Self::DaemonRestarted {
                old_epoch,
                new_epoch,
            } => write!(
                f,
                "the daemon restarted (epoch {old_epoch} -> {new_epoch}): claims are gone, the actuators are in their safe state; claim again"
            ),
            Self::Disconnected(e) => write!(f, "disconnected: {e}"),
            Self::DaemonGone {
                instance,
                pid,
                silent_for,
            } => write!(
                f,
                "sead instance {instance:?} (pid {pid}) went away: no telemetry for {:.2} s and its process is gone, so nothing it commanded is held any more; start it again (`systemctl start sead`, or `sead --sim`) and claim again",
                silent_for.as_secs_f64()
            ),
            Self::NoTelemetry {
                instance,
                silent_for,
            } => write!(
                f,
                "sead instance {instance:?} published no telemetry for {:.2} s although its process lives: its RT loop is stopped or stalled; see its log (`journalctl -u sead`)",
                silent_for.as_secs_f64()
            ),
            Self::Invalid(e) => write!(f, "not sent: {e}"),
            Self::BadResponse(m) => write!(f, "malformed response: {m}"),
            Self::Ipc(m) => write!(f, "iceoryx2: {m}"),
        }
    }
}

impl std::error::Error for ClientError {}
