//! Tests of the RT core against the emulator that run over any bus: `rt.rs` runs them over
//! the loopback hub, `vcan.rs` over SocketCAN vcan. Each takes a harness built from the
//! robot it names and checks what is on the wire from the sniffed frames.

use sea_bus::CanBus;
use sea_protocol::cia402::DriveState;
use sea_protocol::frame::Frame;
use sea_protocol::reference_node as rn;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};
use sea_sim::{FaultKind, FaultSpec};
use sead::rt::drive::Phase;

use super::{CLIENT, Harness};

/// (COB-ID, payload) of the frames on `bus` that are not SYNC, TPDO1, RPDO1 or heartbeats
/// other than boot-up: the bring-up conversation.
pub fn conversation<B: CanBus>(h: &Harness<B>, bus: usize) -> Vec<(u32, Vec<u8>)> {
    h.frames_since(bus, 0)
        .iter()
        .filter(|f| {
            let id = f.id().raw();
            let heartbeat = (0x701..=0x77F).contains(&id) && f.data() != [0x00];
            !(id == 0x080
                || (0x181..=0x1FF).contains(&id)
                || (0x201..=0x27F).contains(&id)
                || heartbeat)
        })
        .map(|f| (f.id().raw(), f.data().to_vec()))
        .collect()
}

/// The controlwords of the RPDO1s to node 1 among `frames`, in order.
pub fn controlwords(frames: &[Frame]) -> Vec<u16> {
    frames
        .iter()
        .filter(|f| f.id().raw() == 0x201)
        .map(|f| u16::from_le_bytes([f.data()[0], f.data()[1]]))
        .collect()
}

/// Asserts node 1's bring-up conversation on `bus`: NMT reset, boot-up, the identity
/// uploads (product code `product`), heartbeat producer `heartbeat_ms`, mode of operation
/// `mode`, NMT start; then CiA 402 through the RPDO to switched on, and no enable operation.
fn assert_bring_up_conversation<B: CanBus>(
    h: &Harness<B>,
    bus: usize,
    product: rn::DriveKind,
    heartbeat_ms: u8,
    mode: i8,
) {
    let name = &h.bus_names[bus];
    let vendor = rn::REFERENCE_VENDOR_ID.to_le_bytes();
    let product = u32::from(product.raw()).to_le_bytes();
    let expected: Vec<(u32, Vec<u8>)> = vec![
        (0x000, vec![0x81, 0x01]),                         // NMT reset node 1
        (0x701, vec![0x00]),                               // boot-up
        (0x601, vec![0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0]), // upload 0x1018:1
        (
            0x581,
            [vec![0x43, 0x18, 0x10, 0x01], vendor.to_vec()].concat(),
        ),
        (0x601, vec![0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0]), // upload 0x1018:2
        (
            0x581,
            [vec![0x43, 0x18, 0x10, 0x02], product.to_vec()].concat(),
        ),
        (0x601, vec![0x40, 0x18, 0x10, 0x03, 0, 0, 0, 0]), // upload 0x1018:3
    ];
    let seen = conversation(h, bus);
    // The emulator's own boot-up at power-on comes first; the daemon's reset follows.
    let start = seen
        .iter()
        .position(|f| f.0 == 0x000)
        .unwrap_or_else(|| panic!("{name}: an NMT reset on the wire"));
    assert_eq!(seen[start..start + expected.len()], expected[..], "{name}");
    let rest = &seen[start + expected.len()..];
    // Revision answer, then heartbeat producer (0x1017), the drive's watchdogs of sead
    // (0x1016:01 = node 127 << 16 | 100 ms, 0x1400:05 = 100 ms, 0x6007 = 1 fault), mode of
    // operation (0x6060), each downloaded and confirmed.
    assert_eq!(rest[0].0, 0x581, "{name}");
    assert_eq!(rest[0].1[..4], [0x43, 0x18, 0x10, 0x03], "{name}");
    let downloads: [(u8, [u8; 3], [u8; 4]); 5] = [
        (0x2B, [0x17, 0x10, 0x00], [heartbeat_ms, 0, 0, 0]),
        (0x23, [0x16, 0x10, 0x01], [100, 0, 127, 0]),
        (0x2B, [0x00, 0x14, 0x05], [100, 0, 0, 0]),
        (0x2B, [0x07, 0x60, 0x00], [1, 0, 0, 0]),
        (0x2F, [0x60, 0x60, 0x00], [mode as u8, 0, 0, 0]),
    ];
    for (k, (command, addr, value)) in downloads.into_iter().enumerate() {
        let request = [vec![command], addr.to_vec(), value.to_vec()].concat();
        assert_eq!(rest[1 + 2 * k], (0x601, request), "{name}: download {k}");
        let confirm = [vec![0x60], addr.to_vec(), vec![0; 4]].concat();
        assert_eq!(rest[2 + 2 * k], (0x581, confirm), "{name}: download {k}");
    }
    assert_eq!(
        rest[11],
        (0x000, vec![0x01, 0x01]),
        "{name}: NMT start node 1"
    );
    // Then CiA 402 through the RPDO: shutdown (0x0006), switch on (0x0007), and no enable
    // operation (0x000F) until a client enables.
    let cws = controlwords(&h.frames_since(bus, 0));
    assert!(
        cws.contains(&0x0006) && cws.contains(&0x0007),
        "{name}: {cws:x?}"
    );
    assert!(!cws.contains(&0x000F), "{name}: {cws:x?}");
}

/// examples/sim-robot.toml (an EM drive on a classic bus, a hydraulic one on a CAN FD bus,
/// node 1 each): NMT, SDO identity/heartbeat/mode, CiA 402 to switched on, on both buses.
pub fn bring_up_on_the_wire<B: CanBus>(mut h: Harness<B>) {
    let cycles = h.bring_up();
    // Reset + 8 SDO round trips + start + TPDO + 2 controlword transitions: a handful of
    // cycles in lockstep (each answer arrives in the next cycle).
    assert!(cycles < 20, "bring-up took {cycles} cycles");
    // Heartbeat producer 33 ms (the 0.1 s consumer timeout / 3); modes 10 (cyclic
    // synchronous torque) and −1 (the valve's manufacturer mode).
    assert_bring_up_conversation(&h, 0, rn::DriveKind::EmTorque, 33, 10);
    assert_bring_up_conversation(&h, 1, rn::DriveKind::HydraulicValve, 33, -1);
    // The classic bus carries classic frames only; the FD bus's PDOs are CAN FD frames.
    assert!(h.frames_since(0, 0).iter().all(|f| !f.is_fd()));
    let fd_pdos = h.frames_since(1, 0);
    let fd_pdos: Vec<_> = fd_pdos
        .iter()
        .filter(|f| [0x181, 0x201].contains(&f.id().raw()))
        .collect();
    assert!(!fd_pdos.is_empty() && fd_pdos.iter().all(|f| f.is_fd()));
    h.run(20);
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Ready));
    assert_eq!(t.drive_state(), Some(DriveState::SwitchedOn));
    assert_eq!(t.command, 0.0, "ready: zero command");
    let hyd = h.tele(1);
    assert_eq!(
        hyd.state(),
        Some(ActuatorState::Ready),
        "hydro on the FD bus"
    );
    assert_eq!(hyd.drive_state(), Some(DriveState::SwitchedOn));
    assert!(h.ipc.status.is_ready());
    assert_eq!(t.missed_frames, 0);
    assert_eq!(hyd.missed_frames, 0);
    h.assert_no_lost_frames();
}

/// examples/sim-robot.toml: the EM drive's TPDOs stop; only it faults, with the sensor
/// timeout, and is disabled on the wire; the hydraulic actuator keeps tracking.
pub fn sensor_timeout_disables_only_that_actuator<B: CanBus>(mut h: Harness<B>) {
    h.bring_up();
    h.enable(0);
    h.enable(1);
    let at = h.emulators[0].time() + 0.002;
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at,
            duration: 1.0,
            kind: FaultKind::DropTpdo,
        })
        .unwrap();
    for _ in 0..20 {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(10.0)),
                (1, ActuatorSetpoint::force(10.0)),
            ],
        );
        h.cycle();
    }
    let t = h.tele(0);
    assert_eq!(t.state(), Some(ActuatorState::Fault));
    assert!(
        h.faults(0).contains(FaultFlags::SENSOR_TIMEOUT),
        "{:#x}",
        t.faults
    );
    assert!(
        t.missed_frames >= 3,
        "3 missing cycles make the fault (default)"
    );
    // Disabled at once (no trustworthy force): disable voltage on the wire.
    let last_cw = controlwords(&h.frames_since(0, h.cycles - 2))
        .last()
        .copied();
    assert_eq!(last_cw, Some(0x0000));
    // The hydraulic actuator on the other bus keeps tracking.
    let hyd = h.tele(1);
    assert_eq!(hyd.state(), Some(ActuatorState::Enabled));
    assert_eq!(hyd.faults, 0);
    assert_eq!(hyd.desired_force, 10.0);
    h.assert_no_lost_frames();
}

/// examples/sim-robot.toml: the EM drive's heartbeats (every 33 ms) stop; the 0.1 s consumer
/// timeout (default) latches HEARTBEAT_LOST on that actuator only, by 0.15 s at most.
pub fn heartbeat_loss_latches<B: CanBus>(mut h: Harness<B>) {
    h.bring_up();
    let at = h.emulators[0].time() + 0.001;
    h.emulators[0]
        .inject(FaultSpec {
            node: Some(1),
            at,
            duration: 10.0,
            kind: FaultKind::HeartbeatStop,
        })
        .unwrap();
    let n = h.run_until(200, |h| h.faults(0).contains(FaultFlags::HEARTBEAT_LOST));
    assert!(n >= 60, "not before the timeout: {n} cycles");
    assert_eq!(h.tele(0).state(), Some(ActuatorState::Fault));
    assert_eq!(h.tele(1).state(), Some(ActuatorState::Ready));
    h.assert_no_lost_frames();
}

/// examples/sim-robot.toml, the EM actuator enabled and loaded: shutdown is zero force,
/// then disable voltage, then NMT stop, each on the wire, in a bounded number of cycles.
pub fn shutdown_sequence_on_the_wire<B: CanBus>(mut h: Harness<B>) {
    h.bring_up();
    h.enable(0);
    for _ in 0..100 {
        h.send_setpoints(CLIENT, &[(0, ActuatorSetpoint::force(300.0))]);
        h.cycle();
    }
    let from = h.cycles;
    h.core.request_shutdown();
    let n = h.run_until(200, |h| {
        h.core.is_finished() && h.core.bring_up_phase(0) == Some(Phase::Idle)
    });
    assert!(n < 80, "bounded: {n} cycles");
    // RPDOs of node 1: enable operation with a zero-force command first, then disable
    // voltage (0x0000), then NMT stop 02 01, and nothing from the daemon after it.
    let frames = h.frames_since(0, from);
    let cws = controlwords(&frames);
    let first_disable = cws
        .iter()
        .position(|&c| c == 0x0000)
        .expect("disable voltage");
    assert!(
        first_disable >= 40,
        "zero force held 50 ms first: {first_disable}"
    );
    assert!(cws[..first_disable].iter().all(|&c| c == 0x000F));
    let stop = frames
        .iter()
        .position(|f| f.id().raw() == 0x000 && f.data() == [0x02, 0x01])
        .expect("NMT stop node 1");
    assert!(
        frames[stop + 1..].iter().all(|f| f.id().raw() != 0x201),
        "no RPDO after stop"
    );
    // The FD bus's node gets its stop too.
    assert!(
        h.frames_since(1, from)
            .iter()
            .any(|f| f.id().raw() == 0x000 && f.data() == [0x02, 0x01])
    );
    // The drive has it once it handles its frames.
    h.emulators[0].poll().unwrap();
    assert_eq!(
        h.emulators[0].node(1).unwrap().snapshot().nmt,
        sea_protocol::heartbeat::NmtState::Stopped
    );
    h.assert_no_lost_frames();
}
