//! The C API without a daemon: the layout it describes covers the frame byte for byte, the
//! status and result names are the Rust client's, null pointers and bad indices are refused
//! with a message, and a missing daemon is the Rust client's own error.

use std::ffi::CStr;
use std::mem::size_of;
use std::ptr;

use sea_client::{Client, ConnectOptions};
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::telemetry::{ActuatorTelemetry, LoopTiming, TelemetryFrame};
use seaclient::*;

fn text(p: *const std::ffi::c_char) -> String {
    assert!(!p.is_null());
    // SAFETY: the library returns NUL-terminated strings.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .expect("UTF-8")
        .to_string()
}

/// Fields sorted by offset tile the record exactly: every byte belongs to one field, so no
/// field of the Rust struct is missing from the table (repr(C) leaves no other bytes here).
fn assert_tiles(fields: &[Field], start: usize, end: usize, what: &str) {
    let mut sorted = fields.to_vec();
    sorted.sort_by_key(|f| f.offset);
    let mut at = start;
    for f in &sorted {
        assert_eq!(f.offset, at, "{what}: a gap or overlap before {}", f.name);
        at += f.size;
    }
    assert_eq!(
        at, end,
        "{what}: the fields end at {at}, the record at {end}"
    );
}

#[test]
fn the_layout_covers_every_byte_of_the_frame() {
    assert_tiles(
        &actuator_fields(),
        0,
        size_of::<ActuatorTelemetry>(),
        "ActuatorTelemetry",
    );
    assert_tiles(&timing_fields(), 0, size_of::<LoopTiming>(), "LoopTiming");
    let timing = std::mem::offset_of!(TelemetryFrame, timing);
    assert_tiles(&frame_fields(), 0, timing, "TelemetryFrame header");
    assert_eq!(
        timing + size_of::<LoopTiming>(),
        std::mem::offset_of!(TelemetryFrame, actuators),
        "the actuators follow the timing"
    );
    let json = text(sea_telemetry_layout());
    assert_eq!(json, layout_json());
    assert!(json.contains("[\"measured_force\",\"f8\",0]"), "{json}");
    assert!(json.contains(&format!("\"itemsize\":{}", size_of::<TelemetryFrame>())));
}

#[test]
fn status_and_result_names_are_stable_and_the_rust_client_s() {
    let names: Vec<String> = SeaStatus::all()
        .map(|s| text(sea_status_name(s as u32)))
        .collect();
    assert_eq!(names[0], "ok");
    assert_eq!(names[3], "daemon_absent");
    let mut unique = names.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "names are distinct: {names:?}");
    assert_eq!(text(sea_status_name(names.len() as u32)), "unknown");
    for raw in 0..=13u32 {
        let result = ControlResult::from_raw(raw).expect("a result code");
        assert_eq!(text(sea_control_result_name(raw)), format!("{result:?}"));
    }
    assert_eq!(text(sea_control_result_name(99)), "unknown");
}

#[test]
fn fault_bits_have_the_cli_s_names() {
    use sea_protocol::shm::telemetry::FaultFlags;
    for (flag, name) in FaultFlags::NAMES {
        assert_eq!(text(sea_fault_name(flag.trailing_zeros())), name);
    }
    assert_eq!(text(sea_fault_name(11)), "client_lost");
    assert!(sea_fault_name(31).is_null(), "bit 31 names no fault");
    assert!(sea_fault_name(99).is_null(), "no bit 99");
}

#[test]
fn null_pointers_and_bad_indices_are_refused_with_a_message() {
    // SAFETY: null handles and pointers are what is being tested.
    unsafe {
        assert_eq!(sea_claim(ptr::null_mut(), 1), SeaStatus::SeaInvalidArgument);
        assert!(text(sea_last_error_message()).contains("null"));
        assert_eq!(
            sea_connect(ptr::null(), 0, ptr::null_mut()),
            SeaStatus::SeaInvalidArgument
        );
        assert_eq!(
            sea_telemetry(ptr::null_mut(), ptr::null_mut()),
            SeaStatus::SeaInvalidArgument
        );
        assert_eq!(sea_cycle_fd(ptr::null_mut()), -1);
        assert_eq!(sea_actuator_count(ptr::null()), 0);
        assert!(sea_actuator_name(ptr::null_mut(), 0).is_null());
        let mut refusal = SeaRefusal {
            result: 7,
            actuator: 0,
            owner_client_id: 1,
            owner_pid: 1,
            waiting_for: 1,
        };
        assert!(
            !sea_last_refusal(&mut refusal),
            "the last error was no refusal"
        );
        assert_eq!(refusal.actuator, u32::MAX);
        assert_eq!(refusal.result, 0);
    }
}

#[test]
fn a_missing_daemon_is_the_rust_client_s_error_word_for_word() {
    let dir = std::env::temp_dir().join(format!("sea-c-api-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp root");
    // SAFETY: single-threaded test; the variable is read by both clients below.
    unsafe { std::env::set_var("SEA_IPC_ROOT", &dir) };
    let rust = Client::connect("absent", &ConnectOptions::from_env())
        .err()
        .expect("no daemon serves `absent`")
        .to_string();
    let mut client = ptr::null_mut();
    // SAFETY: valid NUL-terminated name and output pointer.
    let status = unsafe { sea_connect(c"absent".as_ptr(), 0, &mut client) };
    assert_eq!(status, SeaStatus::SeaDaemonAbsent);
    assert!(client.is_null());
    assert_eq!(text(sea_last_error_message()), rust);
    // SAFETY: as above.
    let status = unsafe { sea_connect(c"not a name!".as_ptr(), 0, &mut client) };
    assert_eq!(status, SeaStatus::SeaInvalidInstance);
    assert!(text(sea_last_error_message()).contains("A-Z a-z 0-9"));
    let _ = std::fs::remove_dir_all(&dir);
}
