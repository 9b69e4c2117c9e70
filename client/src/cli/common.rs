//! What the daemon-facing subcommands share: the instance option, connecting, actuator
//! names, errors that say what to do (with their exit codes and a `--json` form), the
//! stop signal (SIGINT/SIGTERM), and names for the contract's stored enums and bits.

use std::io::Write;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nix::sys::signal::{SigSet, Signal};
use sea_protocol::cia402::DriveState;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::shm::control::{ControlResult, DaemonInfo};
use sea_protocol::shm::setpoint::SetpointMode;
use sea_protocol::shm::telemetry::{ActuatorState, DegradedFlags, FaultFlags, TelemetryFrame};
use sea_protocol::shm::{ActuatorMask, MAX_ACTUATORS};
use serde_json::{Value, json};

use super::status::next_frame;
use crate::{Client, ClientError, ConnectError, ConnectOptions};

/// Environment variable with the default instance of `--instance`.
pub const INSTANCE_ENV: &str = "SEA_INSTANCE";
/// The instance when neither `--instance` nor [`INSTANCE_ENV`] names one (`sead --sim`'s).
pub const DEFAULT_INSTANCE: &str = "sim";

/// Exit status: success.
pub const EXIT_OK: u8 = 0;
/// Exit status: the command ran and failed (bad input, an output not written, a measurement
/// that could not be made, a fault during the command).
pub const EXIT_FAILED: u8 = 1;
/// Exit status: usage error (clap's own).
pub const EXIT_USAGE: u8 = 2;
/// Exit status: the daemon is not running, still starting, or went away.
pub const EXIT_NO_DAEMON: u8 = 3;
/// Exit status: the daemon refused (actuator owned by another client, fault latched, not
/// owner, gains out of bounds, drives not ready).
pub const EXIT_REFUSED: u8 = 4;
/// Exit status: the daemon speaks another contract version.
pub const EXIT_VERSION: u8 = 5;

/// The arguments of the one-shot actuator commands (`sea clear`, `sea disable`): which
/// actuators, and the output form.
#[derive(Debug, Clone, clap::Args)]
pub struct ActuatorArgs {
    /// The instance.
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// The actuators (names or indices).
    #[arg(required = true)]
    pub actuators: Vec<String>,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Claims `mask`, makes `request` on it and releases it (also when the request was
/// refused), then returns a telemetry frame of a cycle after the answer: the first frame
/// received afterwards may have been published before the request took effect.
pub fn claimed_request(
    client: &mut Client,
    mask: ActuatorMask,
    request: impl FnOnce(&mut Client, ActuatorMask) -> Result<(), ClientError>,
) -> Result<TelemetryFrame, CliError> {
    client.claim(mask)?;
    let done = request(client, mask).map_err(CliError::from);
    let released = client.release(mask).map_err(CliError::from);
    done?;
    released?;
    let first = next_frame(client)?;
    let mut after = next_frame(client)?;
    while after.sequence <= first.sequence {
        after = next_frame(client)?;
    }
    Ok(after)
}

/// The instance option of every daemon-facing subcommand.
#[derive(Debug, Clone, clap::Args)]
pub struct InstanceArgs {
    /// The sead instance (default: $SEA_INSTANCE, else "sim", the instance of `sead --sim`).
    /// iceoryx2's root directory and file prefix come from $SEA_IPC_ROOT and
    /// $SEA_IPC_PREFIX (they must match the daemon's).
    #[arg(long, value_name = "NAME")]
    pub instance: Option<String>,
}

impl InstanceArgs {
    /// The instance name to use.
    pub fn name(&self) -> String {
        self.instance.clone().unwrap_or_else(|| {
            std::env::var(INSTANCE_ENV)
                .ok()
                .filter(|v| !v.is_empty())
                .unwrap_or_else(|| DEFAULT_INSTANCE.to_string())
        })
    }

    /// Connects to the instance (options from the environment).
    pub fn connect(&self) -> Result<Client, CliError> {
        Client::connect(&self.name(), &ConnectOptions::from_env()).map_err(CliError::Connect)
    }
}

/// Why a subcommand failed; [`CliError::exit`] prints it and gives the exit status.
#[derive(Debug)]
pub enum CliError {
    /// Connecting failed.
    Connect(ConnectError),
    /// A request or data operation failed.
    Client(ClientError),
    /// An actuator name or index the daemon does not have.
    NoSuchActuator {
        /// What was given.
        given: String,
        /// The daemon's actuators.
        known: Vec<String>,
    },
    /// Anything else (message says what and what to do).
    Failed(String),
}

impl From<ConnectError> for CliError {
    fn from(e: ConnectError) -> Self {
        Self::Connect(e)
    }
}

impl From<ClientError> for CliError {
    fn from(e: ClientError) -> Self {
        Self::Client(e)
    }
}

/// The name of a process (`/proc/<pid>/comm`), if it still runs.
pub fn process_name(pid: u32) -> Option<String> {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

impl CliError {
    /// The exit status.
    pub fn code(&self) -> u8 {
        match self {
            Self::Connect(ConnectError::VersionMismatch { .. }) => EXIT_VERSION,
            Self::Connect(
                ConnectError::DaemonAbsent { .. } | ConnectError::DaemonStarting { .. },
            )
            | Self::Client(
                ClientError::Timeout
                | ClientError::Disconnected(_)
                | ClientError::DaemonRestarted { .. },
            ) => EXIT_NO_DAEMON,
            Self::Client(ClientError::Refused {
                result: ControlResult::VersionMismatch,
                ..
            }) => EXIT_VERSION,
            Self::Client(ClientError::Refused { .. }) => EXIT_REFUSED,
            Self::Connect(_) | Self::Client(_) | Self::NoSuchActuator { .. } | Self::Failed(_) => {
                EXIT_FAILED
            }
        }
    }

    /// A short stable name of the kind of error (the `kind` of the JSON form).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Connect(ConnectError::DaemonAbsent { .. }) => "daemon_absent",
            Self::Connect(ConnectError::DaemonStarting { .. }) => "daemon_starting",
            Self::Connect(ConnectError::VersionMismatch { .. }) => "version_mismatch",
            Self::Connect(ConnectError::InvalidInstance(_)) => "invalid_instance",
            Self::Connect(ConnectError::Ipc(_)) | Self::Client(ClientError::Ipc(_)) => "ipc",
            Self::Client(ClientError::Refused {
                result: ControlResult::OwnedByOtherClient,
                ..
            }) => "owned_by_other_client",
            Self::Client(ClientError::Refused { .. }) => "refused",
            Self::Client(ClientError::Timeout) => "timeout",
            Self::Client(ClientError::DaemonRestarted { .. }) => "daemon_restarted",
            Self::Client(ClientError::Disconnected(_)) => "disconnected",
            Self::Client(ClientError::BadResponse(_)) => "bad_response",
            Self::NoSuchActuator { .. } => "no_such_actuator",
            Self::Failed(_) => "failed",
        }
    }

    /// The message for people: what went wrong and what to do.
    pub fn message(&self) -> String {
        match self {
            Self::Connect(e) => e.to_string(),
            Self::Client(ClientError::Refused {
                result: ControlResult::OwnedByOtherClient,
                actuator,
                owner: Some((id, pid)),
                ..
            }) => {
                let who = match process_name(*pid) {
                    Some(name) => format!("{name} (pid {pid}, client {id:#x})"),
                    None => format!("pid {pid} (client {id:#x}; no such process any more)"),
                };
                let which =
                    actuator.map_or("the actuator".to_string(), |a| format!("actuator {a}"));
                format!(
                    "{which} is owned by another client: {who}; stop that process or let it release the actuator (`kill {pid}`), then retry"
                )
            }
            Self::Client(e) => e.to_string(),
            Self::NoSuchActuator { given, known } => format!(
                "the daemon has no actuator {given:?}; its actuators: {} (names or indices)",
                known.join(", ")
            ),
            Self::Failed(m) => m.clone(),
        }
    }

    /// The JSON form: `{"error": {"kind", "message", "exit_code", ...details}}`.
    pub fn to_json(&self) -> Value {
        let mut e = json!({
            "kind": self.kind(),
            "message": self.message(),
            "exit_code": self.code(),
        });
        match self {
            Self::Connect(ConnectError::VersionMismatch { daemon, client }) => {
                e["daemon_version"] = json!(daemon);
                e["client_version"] = json!(client);
            }
            Self::Connect(
                ConnectError::DaemonAbsent { instance }
                | ConnectError::DaemonStarting { instance, .. },
            ) => e["instance"] = json!(instance),
            Self::Client(ClientError::Refused {
                result,
                actuator,
                owner,
                ..
            }) => {
                e["result"] = json!(format!("{result:?}"));
                e["actuator"] = json!(actuator);
                if let Some((id, pid)) = owner {
                    e["owner"] = json!({
                        "client_id": id,
                        "pid": pid,
                        "process": process_name(*pid),
                    });
                }
            }
            Self::NoSuchActuator { given, known } => {
                e["given"] = json!(given);
                e["known"] = json!(known);
            }
            _ => {}
        }
        json!({ "error": e })
    }

    /// Prints the error (to stderr; with `json` also its JSON form to stdout) and returns
    /// its exit status.
    pub fn exit(&self, json: bool) -> ExitCode {
        eprintln!("sea: error: {}", self.message());
        if json {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{}", self.to_json());
            let _ = out.flush();
        }
        ExitCode::from(self.code())
    }
}

/// Prints `value` as one line of JSON to stdout.
pub fn print_json(value: &Value) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{value}")
        .and_then(|()| out.flush())
        .map_err(|e| CliError::Failed(format!("cannot write to stdout: {e}")))
}

/// The exit status of a subcommand's result.
pub fn finish(result: Result<(), CliError>, json: bool) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => e.exit(json),
    }
}

/// The daemon's actuator names, by index.
pub fn actuator_names(info: &DaemonInfo) -> Vec<String> {
    let n = (info.actuator_count as usize).min(MAX_ACTUATORS);
    info.actuator_names[..n]
        .iter()
        .enumerate()
        .map(|(i, name)| {
            name.as_str()
                .map_or_else(|_| format!("#{i}"), str::to_string)
        })
        .collect()
}

/// The index of an actuator given by name or index.
pub fn resolve(info: &DaemonInfo, given: &str) -> Result<usize, CliError> {
    let names = actuator_names(info);
    if let Some(i) = names.iter().position(|n| n == given) {
        return Ok(i);
    }
    match given.parse::<usize>() {
        Ok(i) if i < names.len() => Ok(i),
        _ => Err(CliError::NoSuchActuator {
            given: given.to_string(),
            known: names,
        }),
    }
}

/// The mask of actuators given by names or indices.
pub fn resolve_mask(info: &DaemonInfo, given: &[String]) -> Result<ActuatorMask, CliError> {
    let mut mask = ActuatorMask::EMPTY;
    for g in given {
        mask.insert(resolve(info, g)?);
    }
    Ok(mask)
}

/// Set when SIGINT or SIGTERM arrives (after [`StopSignal::install`]).
#[derive(Clone, Debug)]
pub struct StopSignal(Arc<AtomicBool>);

impl StopSignal {
    /// Blocks SIGINT and SIGTERM in this thread (and so in threads it spawns later) and takes
    /// them on a thread of their own with sigwait(2), which raises the flag: the command
    /// stops at its next check and cleans up (releases, finishes its file). Call it before
    /// spawning other threads.
    pub fn install() -> Result<Self, CliError> {
        let signals: SigSet = [Signal::SIGTERM, Signal::SIGINT].into_iter().collect();
        signals
            .thread_block()
            .map_err(|e| CliError::Failed(format!("cannot block SIGINT/SIGTERM: {e}")))?;
        let flag = Arc::new(AtomicBool::new(false));
        let raised = Arc::clone(&flag);
        std::thread::Builder::new()
            .name("sea-signals".into())
            .spawn(move || {
                if signals.wait().is_ok() {
                    raised.store(true, Ordering::Release);
                }
            })
            .map_err(|e| CliError::Failed(format!("cannot start the signal thread: {e}")))?;
        Ok(Self(flag))
    }

    /// Whether a stop was asked for.
    pub fn raised(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }

    /// Asks for a stop (as a signal would).
    pub fn raise(&self) {
        self.0.store(true, Ordering::Release);
    }
}

/// An [`ActuatorState`] as a lowercase word.
pub fn state_name(raw: u8) -> String {
    match ActuatorState::from_raw(raw) {
        Some(ActuatorState::Off) => "off".into(),
        Some(ActuatorState::BringingUp) => "bringing_up".into(),
        Some(ActuatorState::Ready) => "ready".into(),
        Some(ActuatorState::Enabled) => "enabled".into(),
        Some(ActuatorState::Fault) => "fault".into(),
        None => format!("unknown({raw})"),
    }
}

/// The names of the set [`FaultFlags`] bits (unknown bits as `bit<N>`).
pub fn fault_names(bits: u32) -> Vec<String> {
    bit_names(bits, &FaultFlags::NAMES)
}

/// The names of the set [`DegradedFlags`] bits (unknown bits as `bit<N>`).
pub fn degraded_names(bits: u32) -> Vec<String> {
    const NAMES: [(u32, &str); 4] = [
        (DegradedFlags::NO_MLOCK, "no_mlock"),
        (DegradedFlags::NO_REALTIME_PRIORITY, "no_realtime_priority"),
        (DegradedFlags::NO_CPU_AFFINITY, "no_cpu_affinity"),
        (DegradedFlags::NO_STACK_PREFAULT, "no_stack_prefault"),
    ];
    bit_names(bits, &NAMES)
}

fn bit_names(bits: u32, names: &[(u32, &str)]) -> Vec<String> {
    (0..32)
        .map(|b| 1u32 << b)
        .filter(|bit| bits & bit != 0)
        .map(|bit| {
            names.iter().find(|(v, _)| *v == bit).map_or_else(
                || format!("bit{}", bit.trailing_zeros()),
                |(_, n)| (*n).to_string(),
            )
        })
        .collect()
}

/// A [`DriveKind`] as a word.
pub fn kind_name(raw: u8) -> String {
    match DriveKind::from_raw(raw) {
        Some(DriveKind::EmTorque) => "em_torque".into(),
        Some(DriveKind::VelocitySource) => "velocity_source".into(),
        Some(DriveKind::HydraulicValve) => "hydraulic_valve".into(),
        None => format!("unknown({raw})"),
    }
}

/// The unit of a drive kind's command.
pub fn command_unit(raw: u8) -> &'static str {
    match DriveKind::from_raw(raw) {
        Some(DriveKind::EmTorque) => "N",
        Some(DriveKind::VelocitySource) => "m/s",
        Some(DriveKind::HydraulicValve) => "A",
        None => "?",
    }
}

/// A [`DriveState`] as a word.
pub fn drive_state_name(raw: u8) -> String {
    DriveState::from_raw(raw).map_or_else(|| "unknown".into(), |s| format!("{s:?}"))
}

/// A [`SetpointMode`] as a word.
pub fn mode_name(raw: u8) -> String {
    match SetpointMode::from_raw(u32::from(raw)) {
        Some(SetpointMode::Off) => "off".into(),
        Some(SetpointMode::Force) => "force".into(),
        Some(SetpointMode::Impedance) => "impedance".into(),
        None => format!("unknown({raw})"),
    }
}

/// Nanoseconds as seconds.
pub fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// CLOCK_MONOTONIC now, ns (the daemon's clock).
pub fn monotonic_ns() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).map_or(0, |ts| {
        (ts.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec() as u64)
    })
}
