//! The client handle ([`SeaClient`]) and the operations on it: connect, claims and
//! requests, setpoints, the cycle event, telemetry, the daemon's description.
//!
//! Every function checks its pointers and indices first (null or ≥ 64: `SeaInvalidArgument`,
//! nothing done) and then does exactly what the Rust [`Client`] method of the same name does.

use std::ffi::{CStr, c_char, c_int};
use std::time::Duration;

use sea_client::{Client, ConnectOptions, Telemetry};
use sea_protocol::shm::control::Gains;
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointBounds};

use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_protocol::shm::{ActuatorMask, MAX_ACTUATORS};

use crate::status::{self, SeaStatus, from_result, invalid_argument};

/// A connection to one sead instance (opaque). Use it on the thread that connected (iceoryx2
/// ports belong to their thread); free it with [`sea_client_free`], which releases what it
/// holds.
pub struct SeaClient {
    client: Client,
    /// The setpoints staged since the last publish (`sea_stage_*`).
    staged: [Option<ActuatorSetpoint>; MAX_ACTUATORS],
    /// The newest telemetry frame, held in shared memory until the next `sea_telemetry`.
    telemetry: Option<Telemetry>,
    /// Name buffers handed out by [`sea_actuator_name`] and [`sea_instance_name`] (NUL
    /// terminated copies of the daemon's fixed names).
    names: [[u8; 33]; MAX_ACTUATORS],
    instance: [u8; 33],
    /// The thread that connected (see [`this_thread`]): the only one that may use it.
    thread: usize,
}

/// This thread's identity: the address of a thread-local without destructor, readable at
/// any point of the thread's life (also while its other locals are torn down) and distinct
/// between threads alive at the same time; no syscall, no allocation.
fn this_thread() -> usize {
    thread_local! {
        static MARK: u8 = const { 0 };
    }
    MARK.try_with(|m| std::ptr::from_ref(m) as usize)
        .unwrap_or(0)
}

/// The client behind `client` if it is not null and this is its thread.
///
/// # Safety
///
/// `client` is null or a pointer from [`sea_connect`] not yet freed.
unsafe fn owned<'a>(client: *const SeaClient) -> Option<&'a SeaClient> {
    // SAFETY: the caller passes null or a live handle.
    unsafe { client.as_ref() }.filter(|c| c.thread == this_thread())
}

/// The client behind `client`, or `SeaInvalidArgument` for a null pointer or a call from
/// another thread than the one that connected (iceoryx2's ports are not thread-safe: two
/// threads using one client would corrupt it).
///
/// # Safety
///
/// `client` is null or a pointer from [`sea_connect`] not yet freed.
unsafe fn handle<'a>(client: *mut SeaClient) -> Result<&'a mut SeaClient, SeaStatus> {
    // SAFETY: the caller passes null or a live handle.
    let c =
        unsafe { client.as_mut() }.ok_or_else(|| invalid_argument("the client handle is null"))?;
    if c.thread != this_thread() {
        return Err(invalid_argument(
            "this client was connected on another thread: use it only there (iceoryx2's ports \
             belong to one thread); connect one client per thread",
        ));
    }
    Ok(c)
}

/// Runs `f` on the client behind `client`.
///
/// # Safety
///
/// As [`handle`].
unsafe fn with_client(
    client: *mut SeaClient,
    f: impl FnOnce(&mut SeaClient) -> SeaStatus,
) -> SeaStatus {
    // SAFETY: forwarded to the caller.
    match unsafe { handle(client) } {
        Ok(c) => f(c),
        Err(status) => status,
    }
}

fn index(actuator: u32) -> Result<usize, SeaStatus> {
    let i = actuator as usize;
    if i < MAX_ACTUATORS {
        Ok(i)
    } else {
        Err(invalid_argument(format!(
            "actuator index {actuator}: use 0-{}",
            MAX_ACTUATORS - 1
        )))
    }
}

fn nanos(timeout_ns: u64) -> Duration {
    Duration::from_nanos(timeout_ns)
}

/// Connects to sead instance `instance` (the IPC root and prefix from `SEA_IPC_ROOT` and
/// `SEA_IPC_PREFIX`, as for the `sea` CLI), checks the contract version and learns the
/// daemon; `timeout_ns` bounds each control answer (0: one second). `*out` is the new client
/// on success and null otherwise. The client belongs to the calling thread: every other
/// function refuses it on another thread (`SEA_INVALID_ARGUMENT`), except
/// [`sea_client_free`].
///
/// # Safety
///
/// `instance` is null or a NUL-terminated string; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_connect(
    instance: *const c_char,
    timeout_ns: u64,
    out: *mut *mut SeaClient,
) -> SeaStatus {
    if out.is_null() {
        return invalid_argument("sea_connect: out must not be null");
    }
    // SAFETY: non-null and writable by the caller's contract; null until success.
    unsafe { *out = std::ptr::null_mut() };
    if instance.is_null() {
        return invalid_argument("sea_connect: the instance name must not be null");
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    let Ok(name) = unsafe { CStr::from_ptr(instance) }.to_str() else {
        return invalid_argument("sea_connect: the instance name is not UTF-8");
    };
    let mut options = ConnectOptions::from_env();
    if timeout_ns != 0 {
        options.timeout = nanos(timeout_ns);
    }
    match Client::connect(name, &options) {
        Ok(client) => {
            let boxed = Box::new(SeaClient {
                client,
                staged: [None; MAX_ACTUATORS],
                telemetry: None,
                names: [[0; 33]; MAX_ACTUATORS],
                instance: [0; 33],
                thread: this_thread(),
            });
            // SAFETY: `out` is non-null and writable.
            unsafe { *out = Box::into_raw(boxed) };
            SeaStatus::SeaOk
        }
        Err(e) => status::connect_error(&e),
    }
}

/// Releases what the client holds (the daemon puts those actuators in their safe state;
/// skipped when the daemon is gone, as the Rust client's drop does) and frees it. Null is
/// ignored. Any thread may free a client, as long as no other thread uses it meanwhile.
///
/// # Safety
///
/// `client` is null or a pointer from [`sea_connect`], not used again.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_client_free(client: *mut SeaClient) {
    if !client.is_null() {
        // SAFETY: a handle from `sea_connect` (Box::into_raw), freed once.
        drop(unsafe { Box::from_raw(client) });
    }
}

/// Drops every port, opens them again and repeats the handshake (after a daemon restart).
/// Claims of the old daemon run are gone.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_reconnect(client: *mut SeaClient) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            c.telemetry = None;
            match c.client.reconnect() {
                Ok(()) => SeaStatus::SeaOk,
                Err(e) => status::connect_error(&e),
            }
        })
    }
}

/// Runs a request on the actuators of bit mask `actuators`.
///
/// # Safety
///
/// `client` is null or a live handle.
unsafe fn mask_request(
    client: *mut SeaClient,
    actuators: u64,
    request: fn(&mut Client, ActuatorMask) -> Result<(), sea_client::ClientError>,
) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            from_result(request(&mut c.client, ActuatorMask { bits: actuators }))
        })
    }
}

/// Becomes the owner of `actuators` (bit `i`: actuator `i`; all or none). Refused
/// (`SEA_REFUSED`, `OwnedByOtherClient`) with the owner's client id and pid when another
/// client holds one of them.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_claim(client: *mut SeaClient, actuators: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { mask_request(client, actuators, Client::claim) }
}

/// Gives `actuators` up (a bit mask): the daemon puts them in their safe state (zero
/// force, loop off).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_release(client: *mut SeaClient, actuators: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { mask_request(client, actuators, Client::release) }
}

/// Enables the force loop of owned `actuators` (a bit mask) at zero force, publishing zero
/// force for them across two cycles first so the daemon has a fresh setpoint. Stage and
/// publish the wanted setpoint right after.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_enable(client: *mut SeaClient, actuators: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { mask_request(client, actuators, Client::enable) }
}

/// Disables the force loop of owned `actuators` (a bit mask): zero force, the drive stays
/// operational.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_disable(client: *mut SeaClient, actuators: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { mask_request(client, actuators, Client::disable) }
}

/// Clears the latched faults of owned `actuators` (a bit mask); refused while a cause
/// persists (the refusal's `waiting_for` names it).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_clear_faults(client: *mut SeaClient, actuators: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { mask_request(client, actuators, Client::clear_faults) }
}

/// Sets the force-loop gains of owned `actuators` (the daemon checks them against the
/// configured bounds; a refusal names the gain).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_set_gains(
    client: *mut SeaClient,
    actuators: u64,
    kp: f64,
    ki: f64,
    kd: f64,
    feedforward: f64,
) -> SeaStatus {
    let gains = Gains {
        kp,
        ki,
        kd,
        feedforward,
    };
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            from_result(c.client.set_gains(ActuatorMask { bits: actuators }, gains))
        })
    }
}

/// Asks the daemon for its current description (owners, degraded flags): the `sea_info_*`
/// and `sea_actuator_*` getters then read it.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_refresh_info(client: *mut SeaClient) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { with_client(client, |c| from_result(c.client.refresh_info().map(drop))) }
}

/// Stages `setpoint` for actuator `actuator` in the next published frame.
///
/// # Safety
///
/// `client` is null or a live handle.
unsafe fn stage(client: *mut SeaClient, actuator: u32, setpoint: ActuatorSetpoint) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| match index(actuator) {
            Ok(i) => {
                if let Some(slot) = c.staged.get_mut(i) {
                    *slot = Some(setpoint);
                }
                SeaStatus::SeaOk
            }
            Err(status) => status,
        })
    }
}

/// Stages a force (torque) setpoint, N (N·m), for actuator `actuator` in the next frame
/// [`sea_publish`] sends.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_stage_force(
    client: *mut SeaClient,
    actuator: u32,
    force: f64,
) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { stage(client, actuator, ActuatorSetpoint::force(force)) }
}

/// Stages an impedance setpoint: F = force_ff + kp (position − x) + kd (velocity − v), in
/// the actuator's units (N, N/m, N·s/m, m, m/s; rotary N·m, N·m/rad, N·m·s/rad, rad, rad/s).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_stage_impedance(
    client: *mut SeaClient,
    actuator: u32,
    force_ff: f64,
    kp: f64,
    kd: f64,
    position: f64,
    velocity: f64,
) -> SeaStatus {
    let setpoint = ActuatorSetpoint::impedance(force_ff, kp, kd, position, velocity);
    // SAFETY: forwarded.
    unsafe { stage(client, actuator, setpoint) }
}

/// Stages an off setpoint (zero force) for actuator `actuator`.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_stage_off(client: *mut SeaClient, actuator: u32) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { stage(client, actuator, ActuatorSetpoint::OFF) }
}

/// Publishes the staged setpoints as one signed frame and clears them. A setpoint outside
/// what the client knows to be allowed (non-finite, a negative gain, outside
/// [`sea_set_setpoint_bounds`]) is not sent: `SeaInvalidInput` names it, and the staged
/// setpoints are dropped.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_publish(client: *mut SeaClient) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            let staged = std::mem::replace(&mut c.staged, [None; MAX_ACTUATORS]);
            from_result(c.client.publish(|frame| {
                for (i, s) in staged.iter().enumerate() {
                    if let Some(s) = s {
                        frame.set(i, *s);
                    }
                }
            }))
        })
    }
}

/// Sets the bounds [`sea_publish`] checks actuator `actuator`'s setpoints against (by default
/// only finite fields and stiffness, damping ≥ 0; the daemon checks its configured limits
/// again and counts what it drops in the actuator's `rejected_setpoints`).
///
/// # Safety
///
/// `client` is null or a live handle; `bounds` is null or readable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_set_setpoint_bounds(
    client: *mut SeaClient,
    actuator: u32,
    bounds: *const SetpointBounds,
) -> SeaStatus {
    // SAFETY: the caller passes null or a readable pointer.
    let Some(bounds) = (unsafe { bounds.as_ref() }) else {
        return invalid_argument("sea_set_setpoint_bounds: bounds must not be null");
    };
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| match index(actuator) {
            Ok(i) => {
                c.client.set_setpoint_bounds(i, *bounds);
                SeaStatus::SeaOk
            }
            Err(status) => status,
        })
    }
}

/// Waits up to `timeout_ns` for the cycle event (notified after each telemetry frame);
/// `*came` says whether it came (several cycles count as one; a signal ends the wait like a
/// timeout).
///
/// # Safety
///
/// `client` is null or a live handle; `came` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_wait_cycle(
    client: *mut SeaClient,
    timeout_ns: u64,
    came: *mut bool,
) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { report(client, came, |c| c.wait_cycle(nanos(timeout_ns))) }
}

/// Takes the cycle events that came since the last wait without blocking (after
/// [`sea_cycle_fd`] became readable); `*came` says whether there were any.
///
/// # Safety
///
/// `client` is null or a live handle; `came` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_take_cycle_events(
    client: *mut SeaClient,
    came: *mut bool,
) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe { report(client, came, Client::take_cycle_events) }
}

/// Runs a boolean operation and writes its answer to `*out`.
///
/// # Safety
///
/// `client` is null or a live handle; `out` is null or writable.
unsafe fn report(
    client: *mut SeaClient,
    out: *mut bool,
    f: impl FnOnce(&mut Client) -> Result<bool, sea_client::ClientError>,
) -> SeaStatus {
    if out.is_null() {
        return invalid_argument("the output pointer is null");
    }
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| match f(&mut c.client) {
            Ok(v) => {
                // SAFETY: non-null and writable by the caller's contract.
                *out = v;
                SeaStatus::SeaOk
            }
            Err(e) => status::client_error(&e),
        })
    }
}

/// A file descriptor that becomes readable when the cycle event arrives, for the caller's
/// `poll`/`epoll`/`select` (then call [`sea_take_cycle_events`]); −1 for a null handle or
/// another thread. Valid until the client is freed or reconnects — which [`sea_reconnect`]
/// does, and also a request that timed out (`SEA_TIMEOUT`) and a daemon restart
/// (`SEA_DAEMON_RESTARTED`): after those, fetch it again.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_cycle_fd(client: *mut SeaClient) -> c_int {
    // SAFETY: forwarded.
    unsafe { owned(client) }.map_or(-1, |c| c.client.cycle_fd())
}

/// The newest telemetry frame, read in place in shared memory: `*frame` points to it, or is
/// null when no frame arrived since the last call. The frame stays valid, unchanged, until
/// the next `sea_telemetry`, `sea_reconnect` or `sea_client_free` on this client. A frame of
/// another daemon run means the daemon restarted: `SeaDaemonRestarted` (the client has
/// reconnected).
///
/// # Safety
///
/// `client` is null or a live handle; `frame` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_telemetry(
    client: *mut SeaClient,
    frame: *mut *const TelemetryFrame,
) -> SeaStatus {
    if frame.is_null() {
        return invalid_argument("sea_telemetry: frame must not be null");
    }
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            // The held frame goes back first: the subscriber may borrow only so many.
            c.telemetry = None;
            // SAFETY: non-null and writable by the caller's contract.
            *frame = std::ptr::null();
            match c.client.telemetry() {
                Ok(t) => {
                    if let Some(t) = t {
                        let held: &TelemetryFrame = &t;
                        *frame = held;
                        c.telemetry = Some(t);
                    }
                    SeaStatus::SeaOk
                }
                Err(e) => status::client_error(&e),
            }
        })
    }
}

/// Checks that the daemon still publishes: `SeaOk` while telemetry came within `bound_ns`,
/// else `SeaDaemonGone` (its process is gone) or `SeaNoTelemetry` (it lives but is silent).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_check_publishing(client: *mut SeaClient, bound_ns: u64) -> SeaStatus {
    // SAFETY: forwarded.
    unsafe {
        with_client(client, |c| {
            from_result(c.client.check_publishing(nanos(bound_ns)))
        })
    }
}

/// Whether the daemon's process is gone (no telemetry for a while and iceoryx2 shows its
/// publisher dead): what the Rust client checks before releasing on drop. False for a null
/// handle or another thread.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_daemon_gone(client: *const SeaClient) -> bool {
    // SAFETY: forwarded.
    unsafe { owned(client) }.is_some_and(|c| c.client.daemon_gone())
}

/// Reads a number from the daemon's description (as of the last answer); 0 for null.
///
/// # Safety
///
/// `client` is null or a live handle.
unsafe fn info<T: Default>(
    client: *const SeaClient,
    f: impl FnOnce(&sea_protocol::shm::control::DaemonInfo) -> T,
) -> T {
    // SAFETY: forwarded.
    unsafe { owned(client) }.map_or_else(T::default, |c| f(c.client.info()))
}

/// The number of actuators the daemon runs.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_actuator_count(client: *const SeaClient) -> u32 {
    // SAFETY: forwarded.
    unsafe { info(client, |i| i.actuator_count) }
}

/// The daemon's loop period, ns.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_period_ns(client: *const SeaClient) -> u64 {
    // SAFETY: forwarded.
    unsafe { info(client, |i| i.period_ns) }
}

/// The daemon run's epoch (changes when it restarts).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_daemon_epoch(client: *const SeaClient) -> u64 {
    // SAFETY: forwarded.
    unsafe { info(client, |i| i.daemon_epoch) }
}

/// The daemon's process id.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_daemon_pid(client: *const SeaClient) -> u32 {
    // SAFETY: forwarded.
    unsafe { info(client, |i| i.daemon_pid) }
}

/// This client's id (its setpoint frames', and the owner id in telemetry and refusals).
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_client_id(client: *const SeaClient) -> u64 {
    // SAFETY: forwarded.
    unsafe { owned(client) }.map_or(0, |c| c.client.client_id())
}

/// The actuators this client holds, as a bit mask.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_claimed(client: *const SeaClient) -> u64 {
    // SAFETY: forwarded.
    unsafe { owned(client) }.map_or(0, |c| c.client.claimed().bits)
}

/// Actuator `actuator`'s motion: 1 linear (N, m), 2 rotary (N·m, rad), 0 none.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_actuator_motion(client: *const SeaClient, actuator: u32) -> u8 {
    // SAFETY: forwarded.
    unsafe {
        info(client, |i| {
            i.actuator_motions
                .get(actuator as usize)
                .copied()
                .unwrap_or(0)
        })
    }
}

/// The client id of actuator `actuator`'s owner (0: unowned), as of the last answer.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_actuator_owner(client: *const SeaClient, actuator: u32) -> u64 {
    // SAFETY: forwarded.
    unsafe {
        info(client, |i| {
            i.owners.get(actuator as usize).copied().unwrap_or(0)
        })
    }
}

/// Copies a fixed name into `buf` NUL-terminated and returns it.
fn c_name(name: &sea_protocol::shm::FixedName, buf: &mut [u8; 33]) -> *const c_char {
    let text = name.as_str().unwrap_or("");
    *buf = [0; 33];
    for (dst, src) in buf.iter_mut().zip(text.bytes()) {
        *dst = src;
    }
    buf.as_ptr().cast()
}

/// Actuator `actuator`'s name (empty beyond the actuator count; null for a null handle).
/// Valid until the next call of this function for that actuator or the client's free.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_actuator_name(client: *mut SeaClient, actuator: u32) -> *const c_char {
    // SAFETY: forwarded.
    let Ok(c) = (unsafe { handle(client) }) else {
        return std::ptr::null();
    };
    let Some(name) = c
        .client
        .info()
        .actuator_names
        .get(actuator as usize)
        .copied()
    else {
        return c"".as_ptr();
    };
    match c.names.get_mut(actuator as usize) {
        Some(buf) => c_name(&name, buf),
        None => c"".as_ptr(),
    }
}

/// The instance's name (null for a null handle). Valid until the client's free.
///
/// # Safety
///
/// `client` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sea_instance_name(client: *mut SeaClient) -> *const c_char {
    // SAFETY: forwarded.
    let Ok(c) = (unsafe { handle(client) }) else {
        return std::ptr::null();
    };
    let name = c.client.info().instance;
    c_name(&name, &mut c.instance)
}
