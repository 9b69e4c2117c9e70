//! Pins the size, alignment and field offsets of every contract type: a layout change (which
//! would silently break every client built against the old one) fails here.

use core::mem::{align_of, offset_of, size_of};

use super::auth::{ClaimKey, Signed};
use super::control::{ControlRequest, ControlResponse, DaemonInfo, Gains};
use super::setpoint::{ActuatorSetpoint, SetpointFrame};
use super::telemetry::{ActuatorTelemetry, LoopTiming, TelemetryFrame};
use super::{ActuatorMask, FixedName, FixedPath, MAX_ACTUATORS};

#[test]
fn sizes_and_alignments() {
    assert_eq!(
        (size_of::<ActuatorMask>(), align_of::<ActuatorMask>()),
        (8, 8)
    );
    assert_eq!((size_of::<FixedName>(), align_of::<FixedName>()), (32, 1));
    assert_eq!((size_of::<FixedPath>(), align_of::<FixedPath>()), (256, 1));
    assert_eq!(
        (
            size_of::<ActuatorSetpoint>(),
            align_of::<ActuatorSetpoint>()
        ),
        (48, 8)
    );
    assert_eq!(
        (size_of::<SetpointFrame>(), align_of::<SetpointFrame>()),
        (3120, 8)
    );
    assert_eq!((size_of::<LoopTiming>(), align_of::<LoopTiming>()), (72, 8));
    assert_eq!(
        (
            size_of::<ActuatorTelemetry>(),
            align_of::<ActuatorTelemetry>()
        ),
        (160, 8)
    );
    assert_eq!(
        (size_of::<TelemetryFrame>(), align_of::<TelemetryFrame>()),
        (10344, 8)
    );
    assert_eq!((size_of::<Gains>(), align_of::<Gains>()), (32, 8));
    assert_eq!(
        (size_of::<ControlRequest>(), align_of::<ControlRequest>()),
        (112, 8)
    );
    assert_eq!(
        (size_of::<DaemonInfo>(), align_of::<DaemonInfo>()),
        (3264, 8)
    );
    assert_eq!(
        (size_of::<ControlResponse>(), align_of::<ControlResponse>()),
        (3344, 8)
    );
}

#[test]
fn setpoint_offsets_have_no_padding() {
    assert_eq!(offset_of!(ActuatorSetpoint, force_ff), 0);
    assert_eq!(offset_of!(ActuatorSetpoint, kp), 8);
    assert_eq!(offset_of!(ActuatorSetpoint, kd), 16);
    assert_eq!(offset_of!(ActuatorSetpoint, position), 24);
    assert_eq!(offset_of!(ActuatorSetpoint, velocity), 32);
    assert_eq!(offset_of!(ActuatorSetpoint, mode), 40);
    assert_eq!(offset_of!(ActuatorSetpoint, reserved), 44);
    assert_eq!(offset_of!(SetpointFrame, version), 0);
    assert_eq!(offset_of!(SetpointFrame, reserved), 4);
    assert_eq!(offset_of!(SetpointFrame, client_id), 8);
    assert_eq!(offset_of!(SetpointFrame, sequence), 16);
    assert_eq!(offset_of!(SetpointFrame, timestamp_ns), 24);
    assert_eq!(offset_of!(SetpointFrame, mask), 32);
    assert_eq!(offset_of!(SetpointFrame, mac), 40);
    assert_eq!(offset_of!(SetpointFrame, actuators), 48);
    assert_eq!(48 + MAX_ACTUATORS * 48, size_of::<SetpointFrame>());
}

#[test]
fn telemetry_offsets_have_no_padding() {
    assert_eq!(offset_of!(LoopTiming, overruns), 56);
    assert_eq!(offset_of!(LoopTiming, degraded), 64);
    assert_eq!(offset_of!(LoopTiming, events_lost), 68);
    assert_eq!(offset_of!(ActuatorTelemetry, measured_force), 0);
    assert_eq!(offset_of!(ActuatorTelemetry, load_velocity), 64);
    assert_eq!(offset_of!(ActuatorTelemetry, setpoint_age_ns), 72);
    assert_eq!(offset_of!(ActuatorTelemetry, setpoint_sequence), 80);
    assert_eq!(offset_of!(ActuatorTelemetry, owner_client_id), 88);
    assert_eq!(offset_of!(ActuatorTelemetry, rejected_setpoints), 96);
    assert_eq!(offset_of!(ActuatorTelemetry, rejected_frames), 104);
    assert_eq!(offset_of!(ActuatorTelemetry, missed_frames), 112);
    assert_eq!(offset_of!(ActuatorTelemetry, foreign_setpoints), 120);
    assert_eq!(offset_of!(ActuatorTelemetry, dropped_commands), 128);
    assert_eq!(offset_of!(ActuatorTelemetry, faults), 136);
    assert_eq!(offset_of!(ActuatorTelemetry, active_faults), 140);
    assert_eq!(offset_of!(ActuatorTelemetry, bring_ups), 144);
    assert_eq!(offset_of!(ActuatorTelemetry, last_emcy_code), 148);
    assert_eq!(offset_of!(ActuatorTelemetry, statusword), 150);
    assert_eq!(offset_of!(ActuatorTelemetry, state), 152);
    assert_eq!(offset_of!(ActuatorTelemetry, drive_state), 153);
    assert_eq!(offset_of!(ActuatorTelemetry, mode), 154);
    assert_eq!(offset_of!(ActuatorTelemetry, bring_up_phase), 155);
    assert_eq!(offset_of!(ActuatorTelemetry, bus_health), 156);
    assert_eq!(offset_of!(ActuatorTelemetry, reserved), 157);
    assert_eq!(offset_of!(TelemetryFrame, sequence), 8);
    assert_eq!(offset_of!(TelemetryFrame, timestamp_ns), 16);
    assert_eq!(offset_of!(TelemetryFrame, daemon_epoch), 24);
    assert_eq!(offset_of!(TelemetryFrame, timing), 32);
    assert_eq!(offset_of!(TelemetryFrame, actuators), 104);
    assert_eq!(104 + MAX_ACTUATORS * 160, size_of::<TelemetryFrame>());
}

#[test]
fn control_offsets_have_no_padding() {
    assert_eq!(offset_of!(ControlRequest, kind), 4);
    assert_eq!(offset_of!(ControlRequest, client_id), 8);
    assert_eq!(offset_of!(ControlRequest, request_id), 16);
    assert_eq!(offset_of!(ControlRequest, actuators), 24);
    assert_eq!(offset_of!(ControlRequest, client_pid), 32);
    assert_eq!(offset_of!(ControlRequest, reserved), 36);
    assert_eq!(offset_of!(ControlRequest, gains), 40);
    assert_eq!(offset_of!(ControlRequest, public_key), 72);
    assert_eq!(offset_of!(ControlRequest, mac), 104);
    assert_eq!(104 + 8, size_of::<ControlRequest>());
    assert_eq!(offset_of!(DaemonInfo, period_ns), 8);
    assert_eq!(offset_of!(DaemonInfo, daemon_epoch), 16);
    assert_eq!(offset_of!(DaemonInfo, daemon_pid), 24);
    assert_eq!(offset_of!(DaemonInfo, degraded), 28);
    assert_eq!(offset_of!(DaemonInfo, instance), 32);
    assert_eq!(offset_of!(DaemonInfo, actuator_kinds), 64);
    assert_eq!(offset_of!(DaemonInfo, actuator_motions), 64 + 64);
    assert_eq!(offset_of!(DaemonInfo, actuator_names), 128 + 64);
    assert_eq!(offset_of!(DaemonInfo, owners), 192 + 64 * 32);
    assert_eq!(offset_of!(DaemonInfo, owner_pids), 2240 + 64 * 8);
    assert_eq!(offset_of!(DaemonInfo, robot_file), 2752 + 64 * 4);
    assert_eq!(3008 + 256, size_of::<DaemonInfo>());
    assert_eq!(offset_of!(ControlResponse, request_id), 8);
    assert_eq!(offset_of!(ControlResponse, owner_client_id), 16);
    assert_eq!(offset_of!(ControlResponse, owner_pid), 24);
    assert_eq!(offset_of!(ControlResponse, actuator), 28);
    assert_eq!(offset_of!(ControlResponse, detail), 32);
    assert_eq!(offset_of!(ControlResponse, reserved), 36);
    assert_eq!(offset_of!(ControlResponse, info), 40);
    assert_eq!(offset_of!(ControlResponse, public_key), 40 + 3264);
    assert_eq!(offset_of!(ControlResponse, mac), 3304 + 32);
    assert_eq!(3336 + 8, size_of::<ControlResponse>());
}

/// Any bit pattern is a valid value of every contract type (no bool, no enum, no
/// reference inside): build each from arbitrary bytes and read every checked accessor.
#[test]
fn any_bytes_are_safe_to_read() {
    fn from_bytes<T: Copy>(fill: u8) -> T {
        let mut value = core::mem::MaybeUninit::<T>::uninit();
        // SAFETY: every contract type is plain old data made of integers and floats (the
        // layout tests above pin that there are no padding bytes left uninitialised), so
        // any fully written byte pattern is a valid value.
        unsafe {
            core::ptr::write_bytes(value.as_mut_ptr().cast::<u8>(), fill, size_of::<T>());
            value.assume_init()
        }
    }
    for fill in [0x00u8, 0xFF, 0xA5, 0x7F] {
        let sp: SetpointFrame = from_bytes(fill);
        // No fill pattern is the current version: the daemon refuses the frame.
        assert!(sp.check_header(64).is_err());
        // The MAC check reads every byte of a frame and a request as plain data too.
        let key = ClaimKey::from_words(1, 2);
        assert!(!sp.verify(&key), "no fill pattern carries this key's MAC");
        for a in &sp.actuators {
            let _ = a.validate(&super::setpoint::SetpointBounds {
                force_max: 1.0,
                kp_max: 1.0,
                kd_max: 1.0,
                position_min: -1.0,
                position_max: 1.0,
                velocity_max: 1.0,
            });
        }
        let t: TelemetryFrame = from_bytes(fill);
        for a in t.active() {
            let _ = (a.state(), a.drive_state(), a.faults());
        }
        let req: ControlRequest = from_bytes(fill);
        assert!(req.check(64).is_err());
        assert!(!req.verify(&key));
        let resp: ControlResponse = from_bytes(fill);
        assert!(!resp.verify(&key));
        let _ = resp.result();
        // No fill pattern is a motion code (1, 2): every entry reads as no motion.
        assert!((0..MAX_ACTUATORS).all(|i| resp.info.motion(i).is_none()));
        for n in &resp.info.actuator_names {
            assert!(fill == b'x' || n.as_str().is_err());
        }
    }
}
