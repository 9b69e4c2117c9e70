//! The telemetry frame's layout for languages that view it in place without a compiler:
//! [`sea_telemetry_layout`] describes every field of `TelemetryFrame`, `LoopTiming` and
//! `ActuatorTelemetry` (name, byte offset, numpy format), computed here from the Rust
//! definitions (`offset_of!`), so the Python package's numpy dtype cannot drift from the
//! contract.

use std::ffi::{CString, c_char};
use std::fmt::Write;
use std::mem::{offset_of, size_of};
use std::sync::OnceLock;

use sea_protocol::shm::MAX_ACTUATORS;
use sea_protocol::shm::telemetry::{ActuatorTelemetry, LoopTiming, TelemetryFrame};

/// A field type's numpy format (native byte order: the frame is this host's memory).
pub trait NumpyFormat {
    /// The format string (`"f8"`, `"(3,)u1"`).
    const FORMAT: &'static str;
}

impl NumpyFormat for f64 {
    const FORMAT: &'static str = "f8";
}
impl NumpyFormat for u64 {
    const FORMAT: &'static str = "u8";
}
impl NumpyFormat for u32 {
    const FORMAT: &'static str = "u4";
}
impl NumpyFormat for u16 {
    const FORMAT: &'static str = "u2";
}
impl NumpyFormat for u8 {
    const FORMAT: &'static str = "u1";
}
impl NumpyFormat for [u8; 3] {
    const FORMAT: &'static str = "(3,)u1";
}

/// One field: name, byte offset in its record, numpy format, size in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// The Rust field name.
    pub name: &'static str,
    /// Its offset in the record.
    pub offset: usize,
    /// Its numpy format.
    pub format: &'static str,
    /// Its size.
    pub size: usize,
}

/// The format and size of the type a field accessor returns.
const fn typed<T, F: NumpyFormat>(_: fn(&T) -> &F) -> (&'static str, usize) {
    (F::FORMAT, size_of::<F>())
}

macro_rules! fields {
    ($record:ty: $($name:ident),* $(,)?) => {
        [$({
            let (format, size) = typed::<$record, _>(|r| &r.$name);
            Field { name: stringify!($name), offset: offset_of!($record, $name), format, size }
        }),*]
    };
}

/// `TelemetryFrame`'s own numeric fields (the timing and the actuators are records).
pub fn frame_fields() -> [Field; 5] {
    fields!(TelemetryFrame: version, actuator_count, sequence, timestamp_ns, daemon_epoch)
}

/// `LoopTiming`'s fields.
pub fn timing_fields() -> [Field; 10] {
    fields!(LoopTiming: cycle, period_ns, last_period_ns, wake_latency_ns, wake_latency_max_ns,
        compute_ns, compute_max_ns, overruns, degraded, events_lost)
}

/// `ActuatorTelemetry`'s fields.
pub fn actuator_fields() -> [Field; 28] {
    fields!(ActuatorTelemetry: measured_force, desired_force, force_error, command, deflection,
        motor_position, motor_velocity, load_position, load_velocity, setpoint_age_ns,
        setpoint_sequence, owner_client_id, rejected_setpoints, rejected_frames, missed_frames,
        foreign_setpoints, dropped_commands, faults, active_faults, bring_ups, last_emcy_code,
        statusword, state, drive_state, mode, bring_up_phase, bus_health, reserved)
}

fn json_fields(out: &mut String, fields: &[Field]) {
    out.push('[');
    for (n, f) in fields.iter().enumerate() {
        if n > 0 {
            out.push(',');
        }
        let _ = write!(out, "[\"{}\",\"{}\",{}]", f.name, f.format, f.offset);
    }
    out.push(']');
}

/// The layout as JSON: `{"itemsize", "fields": [[name, format, offset]…], "timing":
/// {"offset", "itemsize", "fields"}, "actuators": {"offset", "count", "itemsize", "fields"}}`.
pub fn layout_json() -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "{{\"itemsize\":{},\"fields\":",
        size_of::<TelemetryFrame>()
    );
    json_fields(&mut out, &frame_fields());
    let _ = write!(
        out,
        ",\"timing\":{{\"offset\":{},\"itemsize\":{},\"fields\":",
        offset_of!(TelemetryFrame, timing),
        size_of::<LoopTiming>()
    );
    json_fields(&mut out, &timing_fields());
    let _ = write!(
        out,
        "}},\"actuators\":{{\"offset\":{},\"count\":{},\"itemsize\":{},\"fields\":",
        offset_of!(TelemetryFrame, actuators),
        MAX_ACTUATORS,
        size_of::<ActuatorTelemetry>()
    );
    json_fields(&mut out, &actuator_fields());
    out.push_str("}}");
    out
}

/// The telemetry frame's layout as a JSON document (see the module documentation): what the
/// Python package builds its numpy dtype from. Static storage, never null.
#[unsafe(no_mangle)]
pub extern "C" fn sea_telemetry_layout() -> *const c_char {
    static LAYOUT: OnceLock<CString> = OnceLock::new();
    LAYOUT
        .get_or_init(|| CString::new(layout_json()).unwrap_or_default())
        .as_ptr()
}
