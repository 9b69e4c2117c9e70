//! The RT core against the emulator, in-process and lockstep: bring-up on the wire, every
//! supervisor path, commands, and the shutdown sequence as frames.

mod common;

use common::{CLIENT, Harness, refused, scenarios};
use sea_bus::CanBus;
use sea_control::State;
use sea_protocol::cia402::DriveState;
use sea_protocol::frame::{CanId, Frame};
use sea_protocol::reference_node as rn;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::{ControlResult, Gains};
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::telemetry::{ActuatorState, BringUpPhase, BusHealth, FaultFlags};
use sea_sim::{FaultKind, FaultSpec};
use sead::ports::{ReleaseReason, RtCommand, RtReply};
use sead::rt::drive::{BringUpError, Phase};

fn em() -> ActuatorMask {
    ActuatorMask::single(0).unwrap()
}

#[test]
fn bring_up_on_the_wire_nmt_sdo_cia402() {
    scenarios::bring_up_on_the_wire(Harness::example("sim-robot.toml"));
}

#[test]
fn identity_mismatch_fails_bring_up_with_the_flag() {
    let config =
        sea_config::RobotConfig::from_file(common::example_path("sim-robot.toml")).unwrap();
    let mut h = Harness::with(
        config,
        |plan| {
            for check in &mut plan.actuators[0].profile.identity {
                if check.object == rn::PRODUCT_CODE {
                    check.value = 99;
                }
            }
        },
        |_, _| {},
    );
    h.run_until(100, |h| {
        matches!(h.core.bring_up_phase(0), Some(Phase::Failed(_)))
    });
    assert_eq!(
        h.core.bring_up_phase(0),
        Some(Phase::Failed(BringUpError::IdentityMismatch {
            addr: rn::PRODUCT_CODE,
            expected: 99,
            got: u32::from(rn::DriveKind::EmTorque.raw()),
        }))
    );
    assert!(h.faults(0).contains(FaultFlags::BRING_UP_FAILED));
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Fault));
    // The drive was never started, so it gets no RPDO.
    assert!(h.frames_since(0, 0).iter().all(|f| f.id().raw() != 0x201));
    // The other actuator is unaffected.
    h.run_until(100, |h| h.core.supervisor_state(1) == Some(State::Ready));
}

#[test]
fn sensor_timeout_disables_only_that_actuator() {
    scenarios::sensor_timeout_disables_only_that_actuator(Harness::example("sim-robot.toml"));
}

#[test]
fn heartbeat_loss_latches() {
    scenarios::heartbeat_loss_latches(Harness::example("sim-robot.toml"));
}

#[test]
fn stale_setpoint_zero_force_then_disable() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    for _ in 0..100 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(200.0))]);
        h.cycle();
    }
    assert_eq!(h.tele(0).desired_force, 200.0);
    // No more setpoints: stale after 50 ms (default), then zero force 0.5 s, then disable.
    let n = h.run_until(100, |h| h.faults(0).contains(FaultFlags::SETPOINT_STALE));
    assert!(
        (49..=52).contains(&n),
        "stale after {n} cycles (50 ms at 1 kHz)"
    );
    h.run(100);
    let t = h.tele(0);
    assert_eq!(t.desired_force, 0.0, "zero force phase");
    assert_eq!(
        t.drive_state(),
        Some(DriveState::OperationEnabled),
        "still enabled"
    );
    assert!(
        t.measured_force.abs() < 50.0,
        "the spring unloads: {} N",
        t.measured_force
    );
    h.run(420);
    assert_eq!(
        h.tele(0).drive_state(),
        Some(DriveState::SwitchOnDisabled),
        "then disabled"
    );
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Fault));
}

fn limit_robot(extra_limits: &str, load: &str) -> String {
    format!(
        r#"
[instance]
name = "limits"
[rt]
rate_hz = 1000.0
[[bus]]
name = "b"
interface = "vcan0"
[[actuator]]
name = "em"
bus = "b"
node_id = 1
kind = "em"
spring = {{ stiffness = 286000.0 }}
em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }}
limits = {{ force = 1350.0, deflection = 0.005, command = 1350.0{extra_limits} }}
control = {{ law = "pd", kp = 16.0, kd = 0.16, feedforward = true, derivative_filter_hz = 200.0 }}
load = {load}
"#
    )
}

#[test]
fn force_limit() {
    // A free 1 kg load pushed with 2 kN while the loop is only Ready (limits are watched).
    let mut h = Harness::parse(&limit_robot("", r#"{ kind = "free_mass", mass = 1.0 }"#));
    h.bring_up();
    h.emulators[0].set_load_force(1, -2000.0).unwrap();
    h.run_until(200, |h| h.tele(0).state() == Some(ActuatorState::Fault));
    assert!(
        h.faults(0).contains(FaultFlags::FORCE_LIMIT),
        "{:#x}",
        h.tele(0).faults
    );
}

#[test]
fn deflection_limit() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    let at = h.emulators[0].time() + 0.001;
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at,
            duration: 1.0,
            kind: FaultKind::SensorOutOfRange,
        })
        .unwrap();
    h.run(5);
    assert!(
        h.faults(0).contains(FaultFlags::DEFLECTION_LIMIT),
        "{:#x}",
        h.tele(0).faults
    );
}

#[test]
fn position_limit() {
    // 100 N on a fixed load moves the motor by F/k_s = 0.35 mm, beyond a ±0.2 mm window.
    let mut h = Harness::parse(&limit_robot(
        ", position = [-0.0002, 0.0002]",
        r#"{ kind = "fixed" }"#,
    ));
    h.bring_up();
    h.enable(0);
    for _ in 0..300 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(100.0))]);
        h.cycle();
        if h.tele(0).state() == Some(ActuatorState::Fault) {
            break;
        }
    }
    assert!(
        h.faults(0).contains(FaultFlags::POSITION_LIMIT),
        "{:#x}",
        h.tele(0).faults
    );
}

#[test]
fn command_limit_clamps_never_exceeds() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    let mut peak: f64 = 0.0;
    for _ in 0..200 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(1300.0))]);
        h.cycle();
        peak = peak.max(h.tele(0).command.abs());
    }
    // K_p·e + F_d = 16·1300 + 1300 N at the step: clamped to limits.command = 1350 N.
    assert_eq!(peak, 1350.0);
    // Without `limits.command_saturation_s` saturation is the normal large-force regime.
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Enabled));
}

#[test]
fn command_saturation_latches_when_configured() {
    // 5 ms = 5 cycles at 1 kHz. The 1300 N step on a fixed load saturates the 1350 N motor
    // force for longer than that: the spring must deflect 4.5 mm at most V_sat = 0.25 m/s.
    let mut h = Harness::parse(&limit_robot(
        ", command_saturation_s = 0.005",
        r#"{ kind = "fixed" }"#,
    ));
    h.bring_up();
    h.enable(0);
    let mut saturated = 0;
    for _ in 0..200 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(1300.0))]);
        h.cycle();
        let t = h.tele(0);
        if t.state() == Some(ActuatorState::Fault) {
            break;
        }
        if t.command.abs() == 1350.0 {
            saturated += 1;
        }
    }
    assert!(
        h.faults(0).contains(FaultFlags::COMMAND_LIMIT),
        "{:#x}",
        h.tele(0).faults
    );
    // The 5th consecutive clamped command is counted into the next cycle's supervisor step.
    assert_eq!(saturated, 5, "clamped cycles seen before the fault");
}

#[test]
fn drive_fault_and_emcy_latch_then_clear_brings_up_again() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    let at = h.emulators[0].time() + 0.001;
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at,
            duration: 0.0,
            kind: FaultKind::DriveFault { code: 0x2310 },
        })
        .unwrap();
    for _ in 0..5 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(10.0))]);
        h.cycle();
    }
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    assert!(
        h.faults(0)
            .contains(FaultFlags::DRIVE_FAULT | FaultFlags::EMCY)
    );
    assert_eq!(t.last_emcy_code, 0x2310);
    assert_eq!(t.drive_state(), Some(DriveState::Fault));
    // Enable refused while latched.
    let r = h.command(RtCommand::Enable {
        request_id: 5,
        actuators: em(),
    });
    assert_eq!(refused(r), Some(ControlResult::Faulted));
    // Clear: fault reset (0x0080) on the wire, EMCY 0x0000 back, switched on again, Ready.
    let from = h.cycles;
    let r = h.command(RtCommand::ClearFaults {
        request_id: 6,
        actuators: em(),
    });
    assert_eq!(r, RtReply::Done { request_id: 6 });
    h.run_until(100, |h| h.core.supervisor_state(0) == Some(State::Ready));
    let frames = h.frames_since(0, from);
    assert!(
        frames
            .iter()
            .any(|f| f.id().raw() == 0x201 && f.data()[..2] == [0x80, 0x00])
    );
    assert!(
        frames
            .iter()
            .any(|f| f.id().raw() == 0x081 && f.data()[..2] == [0x00, 0x00])
    );
    // The drive kept its set-up: switched on again without an NMT reset.
    assert!(
        !frames
            .iter()
            .any(|f| f.id().raw() == 0x000 && f.data() == [0x81, 0x01])
    );
    assert_eq!(h.tele(0).faults, 0);
}

#[test]
fn emcy_alone_latches_with_its_code() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    // An EMCY (0x4210, temperature) from node 1 without a drive fault.
    let emcy = Frame::classic(
        CanId::standard(0x081).unwrap(),
        &[0x10, 0x42, 0x09, 0, 0, 0, 0, 0],
    )
    .unwrap();
    h.sniffers[0].send(&emcy).unwrap();
    h.run(2);
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    assert!(h.faults(0).contains(FaultFlags::EMCY));
    assert!(!h.faults(0).contains(FaultFlags::DRIVE_FAULT));
    assert_eq!(t.last_emcy_code, 0x4210);
}

#[test]
fn bad_and_unowned_setpoints_are_rejected_and_counted() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    let mut good = 0;
    for _ in 0..5 {
        good = h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(50.0))]);
        h.cycle();
        assert_eq!(
            h.tele(0).setpoint_sequence,
            good,
            "telemetry names the frame applied"
        );
    }
    assert_eq!(h.tele(0).rejected_setpoints, 0);
    let cases = [
        ActuatorSetpoint::force(f64::NAN),
        ActuatorSetpoint::force(f64::INFINITY),
        ActuatorSetpoint::force(1e6), // beyond limits.force
        ActuatorSetpoint {
            mode: 9,
            ..ActuatorSetpoint::force(1.0)
        },
    ];
    for (n, bad) in cases.into_iter().enumerate() {
        h.send_setpoints(CLIENT, &[(0, bad)]);
        h.cycle();
        let t = h.tele(0);
        assert_eq!(t.rejected_setpoints, n as u64 + 1, "case {n}: {bad:?}");
        assert_eq!(t.desired_force, 50.0, "case {n}: never applied");
        assert_eq!(
            t.setpoint_sequence, good,
            "case {n}: still the last good frame's"
        );
    }
    // Another client's setpoint for an owned actuator (foreign), and one for an unowned
    // actuator.
    h.send_setpoints(9, &[(0, ActuatorSetpoint::force(-50.0))]);
    h.send_setpoints(CLIENT, &[(1, ActuatorSetpoint::force(5.0))]);
    h.cycle();
    assert_eq!(h.tele(0).rejected_setpoints, 4);
    assert_eq!(h.tele(0).foreign_setpoints, 1, "not the owner's");
    assert_eq!(h.tele(0).desired_force, 50.0);
    assert_eq!(h.tele(1).rejected_setpoints, 1, "actuator 1 is unowned");
    // A frame of another contract version is rejected for every actuator it names.
    let mut f = SetpointFrame::new(CLIENT);
    f.set(0, ActuatorSetpoint::force(1.0));
    f.version = 99;
    h.send_frame(f);
    h.cycle();
    assert_eq!(h.tele(0).rejected_setpoints, 5);
}

#[test]
fn client_death_goes_to_the_safe_state_and_latches() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    for _ in 0..50 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(300.0))]);
        h.cycle();
    }
    let r = h.command(RtCommand::ReleaseToSafe {
        request_id: 0,
        actuators: em(),
        reason: ReleaseReason::ClientLost,
    });
    assert_eq!(r, RtReply::Done { request_id: 0 });
    // The safe state of an SEA: closed-loop zero force (the lost client's force is gone at
    // once), for the safe stop time, then disabled.
    h.cycle();
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    assert!(h.faults(0).contains(FaultFlags::CLIENT_LOST));
    assert_eq!(t.desired_force, 0.0);
    assert_eq!(t.setpoint_sequence, 0, "the lost client's setpoint is gone");
    assert_eq!(
        t.drive_state(),
        Some(DriveState::OperationEnabled),
        "zero force"
    );
    let stop = h.core.safe_stop_cycles(0).unwrap();
    assert!(stop > 10, "a zero-force phase to see: {stop} cycles");
    h.run(u64::from(stop) + 3);
    let t = h.tele(0);
    assert_eq!(t.command, 0.0);
    assert_eq!(
        t.drive_state(),
        Some(DriveState::SwitchOnDisabled),
        "drive disabled"
    );
    let r = h.command(RtCommand::Enable {
        request_id: 2,
        actuators: em(),
    });
    assert_eq!(refused(r), Some(ControlResult::Faulted));
    let r = h.command(RtCommand::ClearFaults {
        request_id: 3,
        actuators: em(),
    });
    assert_eq!(r, RtReply::Done { request_id: 3 });
    // Telemetry of the cycle that applied the command was published before it.
    h.run(3);
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Ready));
    assert_eq!(h.tele(0).faults, 0);
    assert_eq!(
        h.tele(0).drive_state(),
        Some(DriveState::SwitchedOn),
        "back to switched on"
    );
}

#[test]
fn commands_all_or_none_and_gains() {
    let mut h = Harness::example("sim-robot.toml");
    // Before bring-up: not ready.
    let r = h.command(RtCommand::Enable {
        request_id: 1,
        actuators: em(),
    });
    assert_eq!(refused(r), Some(ControlResult::NotReady));
    h.bring_up();
    let r = h.command(RtCommand::Enable {
        request_id: 1,
        actuators: ActuatorMask::single(5).unwrap(),
    });
    assert_eq!(refused(r), Some(ControlResult::NoSuchActuator));
    // Enable without a fresh setpoint (issue 13 finding 12: right after the claim): not a
    // fault, a step to take, and the answer says so.
    let r = h.command(RtCommand::Enable {
        request_id: 1,
        actuators: em(),
    });
    assert_eq!(refused(r), Some(ControlResult::NoFreshSetpoint));
    assert!(
        matches!(r, RtReply::Refused { detail, .. } if detail == FaultFlags::SETPOINT_STALE),
        "{r:?}"
    );
    assert_eq!(h.core.supervisor_state(0), Some(State::Ready));
    // Gains: PD on the EM actuator (feedforward must stay 1), PI gains refused for it.
    let pd = Gains {
        kp: 8.0,
        ki: 0.0,
        kd: 0.1,
        feedforward: 1.0,
    };
    let r = h.command(RtCommand::SetGains {
        request_id: 3,
        actuators: em(),
        gains: pd,
    });
    assert_eq!(r, RtReply::Done { request_id: 3 });
    assert_eq!(
        h.core.law_gains(0),
        Some(sea_control::Gains::Pd(sea_control::PdGains {
            kp: 8.0,
            kd: 0.1
        }))
    );
    // Both actuators at once with PD gains: the hydraulic PI refuses, so neither changes.
    let r = h.command(RtCommand::SetGains {
        request_id: 4,
        actuators: ActuatorMask::first(2),
        gains: Gains { kp: 4.0, ..pd },
    });
    assert_eq!(refused(r), Some(ControlResult::InvalidGains));
    assert_eq!(
        h.core.law_gains(0),
        Some(sea_control::Gains::Pd(sea_control::PdGains {
            kp: 8.0,
            kd: 0.1
        }))
    );
    // Beyond the headroom (4 × 16).
    let r = h.command(RtCommand::SetGains {
        request_id: 5,
        actuators: em(),
        gains: Gains { kp: 65.0, ..pd },
    });
    assert_eq!(refused(r), Some(ControlResult::InvalidGains));
}

#[test]
fn garbage_frames_are_counted_never_fatal() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    // A TPDO1 of node 1 one byte short: rejected by the strict decoder.
    let short = Frame::classic(CanId::standard(0x181).unwrap(), &[0; 7]).unwrap();
    h.sniffers[0].send(&short).unwrap();
    // An unknown node's heartbeat: not ours.
    let other = Frame::classic(CanId::standard(0x705).unwrap(), &[0x05]).unwrap();
    h.sniffers[0].send(&other).unwrap();
    h.run(3);
    assert_eq!(h.tele(0).rejected_frames, 1);
    assert!(h.core.bus_counters(0).unwrap().rejected >= 1);
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Ready));
}

#[test]
fn shutdown_sequence_on_the_wire() {
    scenarios::shutdown_sequence_on_the_wire(Harness::example("sim-robot.toml"));
}

#[test]
fn bring_up_failure_is_typed_and_latched() {
    // A drive that never answers: the robot file's node 1, but the emulator has node 2.
    let text = std::fs::read_to_string(common::example_path("minimal.toml")).unwrap();
    let mut h = Harness::parse(&text);
    // Drop every frame the emulator would see by replacing its endpoint's hub: simplest is
    // to stop polling it, which the harness cannot; instead silence the node's answers by
    // running the core alone.
    h.emulators.clear();
    // Three attempts of 2 s each (BOOT_TIMEOUT_S) at 1 kHz.
    h.run_until(7000, |h| {
        matches!(h.core.bring_up_phase(0), Some(Phase::Failed(_)))
    });
    assert_eq!(
        h.core.bring_up_phase(0),
        Some(Phase::Failed(BringUpError::NoBootUp))
    );
    assert!(h.faults(0).contains(FaultFlags::BRING_UP_FAILED));
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Fault));
    // Three NMT resets (one per attempt).
    let resets = h
        .frames_since(0, 0)
        .iter()
        .filter(|f| f.id().raw() == 0 && f.data() == [0x81, 0x01])
        .count();
    assert_eq!(resets, 3);
}

/// Issue 13 finding 1: when sead falls silent (no SYNC, heartbeat or RPDO) the drive protects
/// itself: within its consumer time of sead's heartbeat it sends EMCY 0x8130 and goes to
/// fault (0x6007 = 1), whatever it was commanded last — here 100 N, enabled.
#[test]
fn finding_1_a_silent_sead_leaves_no_drive_enabled() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    for _ in 0..100 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(100.0))]);
        h.cycle();
    }
    assert_eq!(h.tele(0).drive_state(), Some(DriveState::OperationEnabled));
    let from = h.cycles;
    // sead's heartbeat period is a quarter of the 0.1 s consumer time: one heartbeat at
    // least every 25 cycles went out while it ran.
    let beats = h
        .frames_since(0, 0)
        .iter()
        .filter(|f| f.id().raw() == 0x77F && f.data() == [0x05])
        .count() as u64;
    assert!(
        beats * 25 >= h.cycles - 1,
        "{beats} heartbeats in {} cycles",
        h.cycles
    );
    h.silence(0.2);
    let frames = h.frames_since(0, from);
    let emcy = frames
        .iter()
        .position(|f| f.id().raw() == 0x081 && f.data()[..2] == [0x30, 0x81])
        .expect("EMCY 0x8130 (heartbeat lost) from the drive");
    // No SYNC, so no TPDO shows it: the emulated drive's own state does.
    let snapshot = h.emulators[0].node(1).unwrap().snapshot();
    assert_eq!(
        snapshot.drive_state,
        DriveState::Fault,
        "the drive faulted by itself"
    );
    assert_eq!(snapshot.applied_command, 0.0);
    // Within the consumer time (0.1 s = 100 periods) plus one step of the drive clock.
    let at = h
        .wire
        .iter()
        .filter(|s| s.bus == 0 && s.cycle >= from)
        .nth(emcy)
        .map(|s| s.cycle - from)
        .unwrap();
    assert!(at <= 101, "EMCY {at} periods after sead fell silent");
}

/// Issue 13 finding 4: a drive that reboots (boot-up message, dictionary back to its
/// defaults, pre-operational) is configured again by itself — no clear needed for that —
/// latches DRIVE_RESTARTED, and once its frames flow again a clear succeeds and it can be
/// enabled. Before, it stayed pre-operational for good: clearing needed sensor data, the
/// drive sent none until started, starting needed a clear.
#[test]
fn finding_4_a_rebooted_drive_is_brought_up_again_and_can_be_cleared() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    for _ in 0..20 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(50.0))]);
        h.cycle();
    }
    let bring_ups = h.tele(0).bring_ups;
    let now = h.emulators[0].time();
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at: now,
            duration: 0.05,
            kind: FaultKind::Reboot,
        })
        .unwrap();
    // It reboots, boots in 50 ms, and is configured and started again automatically.
    let cycles = h.run_until(2000, |h| {
        h.tele(0).bring_up_phase == BringUpPhase::Up.raw() && h.tele(0).bring_ups > bring_ups
    });
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    assert!(
        h.faults(0).contains(FaultFlags::DRIVE_RESTARTED),
        "{:#x}",
        t.faults
    );
    assert_eq!(t.bring_ups, bring_ups + 1, "one automatic bring-up");
    assert!(
        cycles < 200,
        "configured again {cycles} cycles after the reboot"
    );
    // Its frames flow again: nothing holds a clear back.
    h.run(3);
    assert_eq!(h.tele(0).active_faults, 0, "{:#x}", h.tele(0).active_faults);
    let r = h.command(RtCommand::ClearFaults {
        request_id: 1,
        actuators: em(),
    });
    assert_eq!(r, RtReply::Done { request_id: 1 });
    h.run_until(100, |h| h.core.supervisor_state(0) == Some(State::Ready));
    assert_eq!(h.tele(0).faults, 0);
    for _ in 0..3 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(50.0))]);
        h.cycle();
    }
    h.enable(0);
    assert_eq!(h.core.supervisor_state(0), Some(State::Enabled));
}

/// Issue 13 finding 4 (the clear's answer): while a cause persists the clear is refused and
/// names it; here the drive is silent (stalled), so its heartbeat and sensor are missing.
#[test]
fn finding_4_a_refused_clear_names_what_it_waits_for() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    let now = h.emulators[0].time();
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at: now,
            duration: 1.0,
            kind: FaultKind::Stall,
        })
        .unwrap();
    h.run_until(500, |h| h.tele(0).state() == Some(ActuatorState::Fault));
    h.run(150);
    let r = h.command(RtCommand::ClearFaults {
        request_id: 1,
        actuators: em(),
    });
    let RtReply::Refused { result, detail, .. } = r else {
        panic!("clear accepted while the drive is silent: {r:?}");
    };
    assert_eq!(result, ControlResult::Faulted);
    assert!(
        FaultFlags(detail).contains(FaultFlags::SENSOR_TIMEOUT | FaultFlags::HEARTBEAT_LOST),
        "{detail:#x}"
    );
    assert_eq!(h.tele(0).active_faults, detail);
    // The stall ends: the causes go, the clear succeeds.
    h.run_until(2000, |h| h.tele(0).active_faults == 0);
    let r = h.command(RtCommand::ClearFaults {
        request_id: 2,
        actuators: em(),
    });
    assert_eq!(r, RtReply::Done { request_id: 2 });
    h.run_until(100, |h| h.core.supervisor_state(0) == Some(State::Ready));
}

/// Issue 13 finding 12: telemetry's timing fields are this cycle's, not the previous one's.
#[test]
fn finding_12_telemetry_reports_this_cycles_timing() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    for _ in 0..5 {
        h.cycle();
        let frame = h.core.telemetry_frame().timing;
        let timing = h.core.timing();
        assert!(timing.compute_ns > 0);
        assert_eq!(frame.compute_ns, timing.compute_ns);
        assert_eq!(frame.compute_max_ns, timing.compute_max_ns);
        assert_eq!(frame.cycle, timing.cycles);
    }
}

/// Issue 13 findings 12 and 4 over the loopback bus: commands the bus refuses are counted
/// (`dropped_commands`); a bus that takes nothing for 3 cycles is bus-off (BUS_ERROR, the
/// drive disabled — and its own watchdog faults it); once frames flow again its drive is
/// configured again from the NMT reset by itself, and a clear then succeeds.
#[test]
fn finding_4_a_bus_that_comes_back_is_brought_up_again() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    for _ in 0..20 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(100.0))]);
        h.cycle();
    }
    let injector = h.core.bus(0).unwrap().inner().fault_injector();
    let before = h.tele(0);
    // Two cycles of a full transmit queue: counted, not yet a bus fault.
    injector.set_tx_queue_full(true);
    h.run(2);
    let t = h.tele(0);
    assert_eq!(
        t.dropped_commands,
        before.dropped_commands + 2,
        "one RPDO a cycle"
    );
    assert_eq!(t.faults & FaultFlags::BUS_ERROR, 0);
    // Nothing gets out for longer: bus-off.
    h.run(3);
    let t = h.tele(0);
    assert!(
        h.faults(0).contains(FaultFlags::BUS_ERROR),
        "{:#x}",
        t.faults
    );
    assert_eq!(t.bus_health, BusHealth::BusOff.raw());
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    // Meanwhile the drive, hearing nothing, faults by itself.
    h.run(150);
    let drive = h.emulators[0].node(1).unwrap().snapshot();
    assert_eq!(
        drive.drive_state,
        DriveState::Fault,
        "the drive's own watchdog"
    );
    assert!(h.tele(0).active_faults & FaultFlags::BUS_ERROR != 0);
    // The queue drains: frames flow, the drive is configured again (one more bring-up,
    // from the NMT reset), then a clear succeeds.
    let bring_ups = h.tele(0).bring_ups;
    let from = h.cycles;
    injector.set_tx_queue_full(false);
    h.run_until(500, |h| {
        h.tele(0).bring_ups > bring_ups && h.tele(0).bring_up_phase == BringUpPhase::Up.raw()
    });
    let t = h.tele(0);
    assert_eq!(t.bring_ups, bring_ups + 1);
    assert_eq!(t.bus_health, BusHealth::Ok.raw());
    assert!(
        h.frames_since(0, from)
            .iter()
            .any(|f| f.id().raw() == 0x000 && f.data() == [0x81, 0x01]),
        "NMT reset node 1"
    );
    assert_eq!(h.core.bus_counters(0).unwrap().recoveries, 1);
    h.run(3);
    let r = h.command(RtCommand::ClearFaults {
        request_id: 9,
        actuators: em(),
    });
    assert_eq!(r, RtReply::Done { request_id: 9 });
    h.run_until(200, |h| h.core.supervisor_state(0) == Some(State::Ready));
    assert_eq!(h.tele(0).faults, 0);
}
