//! The RT core's bring-up and control tests of `rt.rs` and `control.rs` over SocketCAN vcan
//! instead of the in-process loopback hub: the core, each emulator and a sniffer on their
//! own raw sockets of one interface per bus (classic buses on `SEA_VCAN_CLASSIC`, default
//! vcan0, MTU 16; CAN FD buses on `SEA_VCAN_FD`, default vcan3, MTU 72), lockstep, the
//! checks on the sniffed frames. The scenarios are shared with the loopback tests
//! (`common/scenarios.rs`, `common/step.rs`): the same frames and the same tolerances.
//!
//! The harness serialises these tests on the interfaces itself; `tests/run` runs them in a
//! QEMU guest with `--test-threads=1`. The `tracked_*` tests at the end run on the host:
//! they check the harness's own guard (a frame sent but never received, or received but
//! sent by no endpoint of the test, fails the test loudly).

mod common;

use common::{CLIENT, Harness, robots, scenarios, step};
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

use std::sync::Arc;
use std::time::Duration;

use common::wire::{Ledger, Tracked};
use sea_bus::{BusError, BusMode, CanBus, LoopbackHub};
use sea_protocol::frame::{CanId, Frame};

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_bring_up_on_the_wire_classic_and_fd() {
    scenarios::bring_up_on_the_wire(Harness::vcan_example("sim-robot.toml"));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_p_step_matches_the_discrete_prediction() {
    step::p_step(Harness::vcan_example("minimal.toml"));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_pi_step_matches_the_discrete_prediction_on_fd() {
    step::pi_step(Harness::vcan(common::parse(robots::HYDRO)));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_pd_step_matches_the_discrete_prediction() {
    step::pd_step(Harness::vcan(common::parse(robots::EM)));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_shutdown_sequence_on_the_wire() {
    scenarios::shutdown_sequence_on_the_wire(Harness::vcan_example("sim-robot.toml"));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_sensor_timeout_disables_only_that_actuator() {
    scenarios::sensor_timeout_disables_only_that_actuator(Harness::vcan_example("sim-robot.toml"));
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_heartbeat_loss_latches() {
    scenarios::heartbeat_loss_latches(Harness::vcan_example("sim-robot.toml"));
}

/// What one cycle left: per bus the frames on the wire (sorted by COB-ID and payload: the
/// order on the wire is checked by the scenarios), and both actuators' telemetry.
type CycleRecord = (Vec<Vec<(u32, Vec<u8>)>>, Vec<(f64, f64, f64, u8, u32)>);

/// sim-robot.toml brought up, both actuators enabled and stepped, 300 cycles.
fn tracking_run<B: sea_bus::CanBus>(mut h: Harness<B>) -> Vec<CycleRecord> {
    h.bring_up();
    h.enable(0);
    h.enable(1);
    let mut records = Vec::new();
    for k in 0..300 {
        let from = h.cycles;
        h.send_setpoints(
            CLIENT,
            &[
                (
                    0,
                    ActuatorSetpoint::force(if k < 150 { 100.0 } else { -50.0 }),
                ),
                (1, ActuatorSetpoint::force(50.0)),
            ],
        );
        h.cycle();
        let wire = (0..h.plan.buses.len())
            .map(|bus| {
                let mut f: Vec<_> = h
                    .frames_since(bus, from)
                    .iter()
                    .map(|f| (f.id().raw(), f.data().to_vec()))
                    .collect();
                f.sort();
                f
            })
            .collect();
        let tele = (0..2)
            .map(|i| {
                let t = h.tele(i);
                (t.measured_force, t.command, t.deflection, t.state, t.faults)
            })
            .collect();
        records.push((wire, tele));
    }
    for i in 0..2 {
        assert_eq!(
            h.tele(i).state(),
            Some(ActuatorState::Enabled),
            "actuator {i}"
        );
        assert_eq!(h.tele(i).missed_frames, 0, "actuator {i}");
    }
    h.assert_no_lost_frames();
    records
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_lockstep_is_the_loopback_run_frame_for_frame() {
    // The same lockstep run over the loopback hub and over vcan: every cycle the same
    // frames on both buses and bit-identical telemetry. What the other vcan tests check of
    // their runs therefore holds of the loopback runs of rt.rs and control.rs and back.
    let over_loopback = tracking_run(Harness::example("sim-robot.toml"));
    let over_vcan = tracking_run(Harness::vcan_example("sim-robot.toml"));
    assert_eq!(over_loopback.len(), over_vcan.len());
    for (k, (l, v)) in over_loopback.iter().zip(&over_vcan).enumerate() {
        assert_eq!(l.0, v.0, "cycle {k}: the frames on the wire");
        assert_eq!(l.1, v.1, "cycle {k}: telemetry");
    }
}

// ----- the harness's guard (host tests: they need no vcan) ------------------------------

fn frame() -> Frame {
    Frame::classic(CanId::standard(0x123).unwrap(), &[1, 2]).unwrap()
}

#[test]
#[should_panic(expected = "did not arrive within")]
fn tracked_receive_fails_loudly_when_a_sent_frame_never_arrives() {
    // One ledger over two hubs: the frame sent on one is counted for the other's endpoint,
    // which never gets it (as a frame lost on a vcan would be).
    let (a, b) = (LoopbackHub::default(), LoopbackHub::default());
    let ledger = Arc::new(Ledger::default());
    let mut tx = Tracked::new(a.port(BusMode::Classic), ledger.clone(), "tx");
    let mut rx = Tracked::new(b.port(BusMode::Classic), ledger, "rx")
        .with_timeout(Duration::from_millis(50));
    tx.send(&frame()).unwrap();
    let _ = rx.try_recv();
}

#[test]
#[should_panic(expected = "a frame from outside the test")]
fn tracked_receive_fails_loudly_on_a_frame_no_tracked_endpoint_sent() {
    let hub = LoopbackHub::default();
    let mut rx = Tracked::new(hub.port(BusMode::Classic), Arc::default(), "rx");
    hub.port(BusMode::Classic).send(&frame()).unwrap();
    let _ = rx.try_recv();
    let _ = rx.try_recv();
}

#[test]
fn tracked_receive_takes_what_was_sent_and_then_would_block() {
    let hub = LoopbackHub::default();
    let ledger = Arc::new(Ledger::default());
    let mut tx = Tracked::new(hub.port(BusMode::Classic), ledger.clone(), "tx");
    let mut rx = Tracked::new(hub.port(BusMode::Classic), ledger, "rx");
    tx.send(&frame()).unwrap();
    tx.send(&frame()).unwrap();
    assert_eq!(rx.in_flight(), 2);
    assert_eq!(rx.try_recv().unwrap(), frame());
    assert_eq!(rx.recv_until(std::time::Instant::now()).unwrap(), frame());
    assert_eq!(rx.try_recv(), Err(BusError::WouldBlock));
    assert_eq!((rx.received(), rx.waits(), tx.expected()), (2, 0, 0));
}
