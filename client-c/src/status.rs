//! The result of every call ([`SeaStatus`]) and the calling thread's last error: its message
//! (the Rust client's own text) and, for a refusal, its details.

use std::cell::RefCell;
use std::ffi::{CString, c_char};
use std::sync::OnceLock;

use sea_client::{ClientError, ConnectError};
use sea_protocol::shm::control::{ControlResult, NO_ACTUATOR};
use sea_protocol::shm::telemetry::FaultFlags;

/// What a call returned: `SEA_OK`, or the kind of error (the same kinds as the Rust client's
/// `ConnectError` and `ClientError`). [`sea_last_error_message`] says what happened and what
/// to do.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeaStatus {
    /// Success.
    SeaOk = 0,
    /// A null pointer, an index ≥ 64, a string that is not UTF-8: nothing was done.
    SeaInvalidArgument = 1,
    /// The instance name is not 1–32 characters of `[A-Za-z0-9_.-]`.
    SeaInvalidInstance = 2,
    /// No daemon serves the instance.
    SeaDaemonAbsent = 3,
    /// The daemon is starting (or did not answer the handshake in time): retry.
    SeaDaemonStarting = 4,
    /// The daemon speaks another contract version.
    SeaVersionMismatch = 5,
    /// The daemon refused the request: [`sea_last_refusal`] has the result and the owner.
    SeaRefused = 6,
    /// The daemon did not answer in time.
    SeaTimeout = 7,
    /// The daemon restarted: claims are gone, the actuators are safe; claim again.
    SeaDaemonRestarted = 8,
    /// The daemon went away and could not be reached again.
    SeaDisconnected = 9,
    /// The daemon's process is gone.
    SeaDaemonGone = 10,
    /// The daemon lives but publishes no telemetry.
    SeaNoTelemetry = 11,
    /// A setpoint or gain out of range or not finite: nothing was sent.
    SeaInvalidInput = 12,
    /// A malformed or unsigned answer.
    SeaBadResponse = 13,
    /// iceoryx2 failed (permissions, a foreign root directory).
    SeaIpc = 14,
}

/// Every status, in code order.
const ALL_STATUSES: [SeaStatus; 15] = [
    SeaStatus::SeaOk,
    SeaStatus::SeaInvalidArgument,
    SeaStatus::SeaInvalidInstance,
    SeaStatus::SeaDaemonAbsent,
    SeaStatus::SeaDaemonStarting,
    SeaStatus::SeaVersionMismatch,
    SeaStatus::SeaRefused,
    SeaStatus::SeaTimeout,
    SeaStatus::SeaDaemonRestarted,
    SeaStatus::SeaDisconnected,
    SeaStatus::SeaDaemonGone,
    SeaStatus::SeaNoTelemetry,
    SeaStatus::SeaInvalidInput,
    SeaStatus::SeaBadResponse,
    SeaStatus::SeaIpc,
];

impl SeaStatus {
    /// Every status, in code order (the tests iterate them).
    pub fn all() -> impl Iterator<Item = Self> {
        ALL_STATUSES.into_iter()
    }

    /// The stable name of the kind (`"daemon_absent"`): what the Python package names its
    /// exceptions after and the scenarios compare across languages.
    pub fn name(self) -> &'static str {
        let nul_terminated = self.c_name();
        nul_terminated.strip_suffix('\0').unwrap_or(nul_terminated)
    }

    const fn c_name(self) -> &'static str {
        match self {
            Self::SeaOk => "ok\0",
            Self::SeaInvalidArgument => "invalid_argument\0",
            Self::SeaInvalidInstance => "invalid_instance\0",
            Self::SeaDaemonAbsent => "daemon_absent\0",
            Self::SeaDaemonStarting => "daemon_starting\0",
            Self::SeaVersionMismatch => "version_mismatch\0",
            Self::SeaRefused => "refused\0",
            Self::SeaTimeout => "timeout\0",
            Self::SeaDaemonRestarted => "daemon_restarted\0",
            Self::SeaDisconnected => "disconnected\0",
            Self::SeaDaemonGone => "daemon_gone\0",
            Self::SeaNoTelemetry => "no_telemetry\0",
            Self::SeaInvalidInput => "invalid_input\0",
            Self::SeaBadResponse => "bad_response\0",
            Self::SeaIpc => "ipc\0",
        }
    }
}

/// Details of a refusal ([`SeaStatus::SeaRefused`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeaRefusal {
    /// The daemon's `ControlResult` code ([`sea_control_result_name`] names it).
    pub result: u32,
    /// The actuator concerned, or `UINT32_MAX` for none.
    pub actuator: u32,
    /// For `OwnedByOtherClient`: the owner's client id (else 0).
    pub owner_client_id: u64,
    /// For `OwnedByOtherClient`: the owner's process id (else 0).
    pub owner_pid: u32,
    /// For `Faulted` and `NoFreshSetpoint`: the fault bits the request waits for (0: none).
    pub waiting_for: u32,
}

impl SeaRefusal {
    /// No refusal (actuator `UINT32_MAX`, everything else zero).
    pub const NONE: Self = Self {
        result: 0,
        actuator: NO_ACTUATOR,
        owner_client_id: 0,
        owner_pid: 0,
        waiting_for: 0,
    };
}

struct LastError {
    message: CString,
    refusal: SeaRefusal,
}

thread_local! {
    static LAST: RefCell<LastError> = RefCell::new(LastError {
        message: CString::default(),
        refusal: SeaRefusal::NONE,
    });
}

/// Records `message` (and `refusal`) as this thread's last error and returns `status`.
fn record(status: SeaStatus, message: String, refusal: SeaRefusal) -> SeaStatus {
    // A message with an interior NUL (none of ours has one) keeps its text up to it.
    let message = CString::new(message).unwrap_or_else(|e| {
        let end = e.nul_position();
        let mut bytes = e.into_vec();
        bytes.truncate(end);
        CString::new(bytes).unwrap_or_default()
    });
    // try_with: a call made while this thread's locals are torn down (a C++ static
    // destructor, a thread-exit handler) keeps its status and loses only the message.
    let _ = LAST.try_with(|last| {
        *last.borrow_mut() = LastError { message, refusal };
    });
    status
}

/// An argument the API refuses before doing anything.
pub(crate) fn invalid_argument(message: impl Into<String>) -> SeaStatus {
    record(
        SeaStatus::SeaInvalidArgument,
        message.into(),
        SeaRefusal::NONE,
    )
}

/// The kind of a connection failure.
pub fn connect_status(error: &ConnectError) -> SeaStatus {
    match error {
        ConnectError::InvalidInstance(_) => SeaStatus::SeaInvalidInstance,
        ConnectError::DaemonAbsent { .. } => SeaStatus::SeaDaemonAbsent,
        ConnectError::DaemonStarting { .. } => SeaStatus::SeaDaemonStarting,
        ConnectError::VersionMismatch { .. } => SeaStatus::SeaVersionMismatch,
        ConnectError::Ipc(_) => SeaStatus::SeaIpc,
    }
}

/// Records a connection failure.
pub(crate) fn connect_error(error: &ConnectError) -> SeaStatus {
    record(connect_status(error), error.to_string(), SeaRefusal::NONE)
}

/// The kind of a request's or data operation's failure, and a refusal's details (none for
/// other kinds).
pub fn client_status(error: &ClientError) -> (SeaStatus, SeaRefusal) {
    let mut refusal = SeaRefusal::NONE;
    let status = match error {
        ClientError::Refused {
            result,
            actuator,
            owner,
            waiting_for,
            ..
        } => {
            refusal = SeaRefusal {
                result: result.raw(),
                actuator: actuator.unwrap_or(NO_ACTUATOR),
                owner_client_id: owner.map_or(0, |(id, _)| id),
                owner_pid: owner.map_or(0, |(_, pid)| pid),
                waiting_for: *waiting_for,
            };
            SeaStatus::SeaRefused
        }
        ClientError::Timeout => SeaStatus::SeaTimeout,
        ClientError::DaemonRestarted { .. } => SeaStatus::SeaDaemonRestarted,
        ClientError::Disconnected(_) => SeaStatus::SeaDisconnected,
        ClientError::DaemonGone { .. } => SeaStatus::SeaDaemonGone,
        ClientError::NoTelemetry { .. } => SeaStatus::SeaNoTelemetry,
        ClientError::Invalid(_) => SeaStatus::SeaInvalidInput,
        ClientError::BadResponse(_) => SeaStatus::SeaBadResponse,
        ClientError::Ipc(_) => SeaStatus::SeaIpc,
    };
    (status, refusal)
}

/// Records a request's or data operation's failure.
pub(crate) fn client_error(error: &ClientError) -> SeaStatus {
    let (status, refusal) = client_status(error);
    record(status, error.to_string(), refusal)
}

/// The result of a call that may fail with a [`ClientError`].
pub(crate) fn from_result<T>(result: Result<T, ClientError>) -> SeaStatus {
    match result {
        Ok(_) => SeaStatus::SeaOk,
        Err(e) => client_error(&e),
    }
}

/// The message of the calling thread's last error (empty before any, and while the thread's
/// locals are being torn down): what happened and what to do, the same text as the Rust
/// client's. Valid until this thread's next failing call; never null.
#[unsafe(no_mangle)]
pub extern "C" fn sea_last_error_message() -> *const c_char {
    LAST.try_with(|last| last.borrow().message.as_ptr())
        .unwrap_or(c"".as_ptr())
}

/// Copies the details of the calling thread's last refusal into `*out` (when `out` is not
/// null). Returns whether the last error was a refusal; `*out` is zeroed (actuator
/// `UINT32_MAX`) when it was not.
///
/// # Safety
///
/// `out` is null or points to a writable `SeaRefusal`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_last_refusal(out: *mut SeaRefusal) -> bool {
    let refusal = LAST
        .try_with(|last| last.borrow().refusal)
        .unwrap_or(SeaRefusal::NONE);
    // SAFETY: the caller passes null or a valid, writable pointer.
    if let Some(out) = unsafe { out.as_mut() } {
        *out = refusal;
    }
    refusal.result != 0
}

/// The stable name of a status (`"daemon_absent"`); `"unknown"` for a code that is none.
/// Static storage.
#[unsafe(no_mangle)]
pub extern "C" fn sea_status_name(status: u32) -> *const c_char {
    ALL_STATUSES
        .iter()
        .find(|s| **s as u32 == status)
        .map_or("unknown\0", |s| s.c_name())
        .as_ptr()
        .cast()
}

/// The name of a daemon `ControlResult` code (`"OwnedByOtherClient"`, as the Rust client's
/// messages spell it); `"unknown"` for a code that is none. Static storage.
#[unsafe(no_mangle)]
pub extern "C" fn sea_control_result_name(result: u32) -> *const c_char {
    let name = match ControlResult::from_raw(result) {
        Some(ControlResult::Ok) => "Ok\0",
        Some(ControlResult::VersionMismatch) => "VersionMismatch\0",
        Some(ControlResult::UnknownRequest) => "UnknownRequest\0",
        Some(ControlResult::NoSuchActuator) => "NoSuchActuator\0",
        Some(ControlResult::OwnedByOtherClient) => "OwnedByOtherClient\0",
        Some(ControlResult::NotOwner) => "NotOwner\0",
        Some(ControlResult::InvalidGains) => "InvalidGains\0",
        Some(ControlResult::Faulted) => "Faulted\0",
        Some(ControlResult::NotReady) => "NotReady\0",
        Some(ControlResult::EmptyMask) => "EmptyMask\0",
        Some(ControlResult::ReservedNotZero) => "ReservedNotZero\0",
        Some(ControlResult::NoClientId) => "NoClientId\0",
        Some(ControlResult::BadCredential) => "BadCredential\0",
        Some(ControlResult::NoFreshSetpoint) => "NoFreshSetpoint\0",
        None => "unknown\0",
    };
    name.as_ptr().cast()
}

/// The name of fault bit `bit` (0–31) of telemetry's `faults` and `active_faults`
/// (`"client_lost"` for bit 11, as `sea status` prints it), or null for a bit that names no
/// fault. Static storage.
#[unsafe(no_mangle)]
pub extern "C" fn sea_fault_name(bit: u32) -> *const c_char {
    static NAMES: OnceLock<Vec<(u32, CString)>> = OnceLock::new();
    let names = NAMES.get_or_init(|| {
        FaultFlags::NAMES
            .iter()
            .filter_map(|&(flag, name)| Some((flag, CString::new(name).ok()?)))
            .collect()
    });
    let flag = 1u32.checked_shl(bit).unwrap_or(0);
    names
        .iter()
        .find(|(f, _)| *f == flag && flag != 0)
        .map_or(std::ptr::null(), |(_, name)| name.as_ptr())
}
