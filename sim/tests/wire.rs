//! The emulated drives driven through the wire protocol alone: a loopback master port that
//! sends and reads CANopen frames (sea-protocol's encode/decode), no daemon.

mod common;

use common::{PDO_SENSOR, Rig, abort, emcys, frame, node, ok, robot, state, value};
use sea_model::sim::Simulator;
use sea_protocol::cia402::DriveState;
use sea_protocol::heartbeat::NmtState;
use sea_protocol::message::{Message, decode};
use sea_protocol::nmt::NmtCommandSpecifier as Nmt;
use sea_protocol::reference_node::{self as rn, DriveKind, Feedback};
use sea_protocol::sdo::{ObjectAddr, SdoAbortCode, SdoData, SdoResponse};
use sea_sim::{DriveClock, FaultKind, FaultSpec, Options, Pacing};

const EM: DriveKind = DriveKind::EmTorque;
const VEL: DriveKind = DriveKind::VelocitySource;
const VALVE: DriveKind = DriveKind::HydraulicValve;

#[test]
fn bring_up_to_operation_enabled_frame_by_frame() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    // Power on: one boot-up per node, in file order, nothing else.
    assert_eq!(
        rig.boot(),
        vec![frame(0x701, &[0]), frame(0x702, &[0]), frame(0x703, &[0])]
    );
    // Pre-operational: SDO works, SYNC brings no TPDO (PDOs need operational).
    assert_eq!(
        rig.exchange(frame(0x601, &[0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0])),
        vec![frame(
            0x581,
            &[0x43, 0x18, 0x10, 0x01, 0x41, 0x45, 0x53, 0x00]
        )]
    );
    assert_eq!(
        rig.exchange(frame(0x601, &[0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0])),
        vec![frame(0x581, &[0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0])]
    );
    assert!(rig.exchange(frame(0x080, &[])).is_empty());
    // NMT start node 1: not answered (heartbeats follow the producer time, 100 ms).
    assert!(rig.exchange(frame(0x000, &[0x01, 0x01])).is_empty());
    // SYNC: TPDO1 of node 1 only. Statusword 0x0240: switch on disabled + remote; a fixed
    // load at rest: deflection 0, position 0.
    assert_eq!(
        rig.exchange(frame(0x080, &[])),
        vec![frame(0x181, &[0x40, 0x02, 0, 0, 0, 0, 0, 0])]
    );
    // RPDO1 [controlword, target torque]; each acts at the next SYNC.
    for (cw, status) in [
        (0x06u8, [0x31, 0x02]), // ready to switch on (0x21) + voltage enabled + remote
        (0x07, [0x33, 0x02]),   // switched on
        (0x0F, [0x37, 0x02]),   // operation enabled
    ] {
        assert!(rig.exchange(frame(0x201, &[cw, 0, 0, 0])).is_empty());
        assert_eq!(
            rig.exchange(frame(0x080, &[])),
            vec![frame(0x181, &[status[0], status[1], 0, 0, 0, 0, 0, 0])],
            "controlword {cw:#04x}"
        );
    }
    let s = rig.emulator.node(1).unwrap().snapshot();
    assert_eq!(
        (s.nmt, s.drive_state),
        (NmtState::Operational, DriveState::OperationEnabled)
    );
    // 1000 N (10000 × 0.1 N) sent after SYNC k acts from SYNC k+1: the TPDO of k+1 is still
    // at rest, the one of k+2 shows the spring compressed.
    assert!(
        rig.exchange(frame(0x201, &[0x0F, 0, 0x10, 0x27]))
            .is_empty()
    );
    let at_k1 = rig.sync_feedback(1, EM).unwrap();
    assert_eq!((at_k1.spring_deflection, at_k1.motor_position), (0.0, 0.0));
    let at_k2 = rig.sync_feedback(1, EM).unwrap();
    assert!(at_k2.spring_deflection > 0.0, "{at_k2:?}");
    // Disable voltage: back to switch on disabled, the drive no longer pushes.
    let frames = rig.cycle(1, EM, 0x0000, 100.0);
    let fb = rig.feedback(&frames, 1, EM).unwrap();
    assert_eq!(state(fb.statusword), DriveState::SwitchOnDisabled);
    assert_eq!(
        rig.emulator.node(1).unwrap().snapshot().applied_command,
        0.0
    );
}

#[test]
fn nmt_states_heartbeat_and_reset() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    // Heartbeat 10 ms on node 2: it beats every 10 SYNCs (lockstep time) with its state.
    assert_eq!(rig.write(2, 0x1017, 0, SdoData::u16(10)), ok(0x1017, 0));
    let mut beats = Vec::new();
    for k in 0..31 {
        if k == 15 {
            rig.nmt(Nmt::Start, 0);
        }
        for f in rig.sync() {
            if f.id().raw() == 0x702 {
                beats.push((k, f.data()[0]));
            }
        }
    }
    // Written at t = 0 (before SYNC 0): due at 10, 20, 30 ms = SYNCs 10, 20, 30.
    assert_eq!(beats, vec![(10, 0x7F), (20, 0x05), (30, 0x05)]);
    // Stopped: no SDO answers, no TPDOs.
    rig.nmt(Nmt::Stop, 2);
    assert!(
        rig.exchange(frame(0x602, &[0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]))
            .is_empty()
    );
    assert!(rig.sync().iter().all(|f| f.id().raw() != 0x182));
    // Reset communication: boot-up, pre-operational, the heartbeat time back to 100 ms.
    assert_eq!(
        rig.nmt(Nmt::ResetCommunication, 2),
        vec![frame(0x702, &[0x00])]
    );
    assert_eq!(value(rig.read(2, 0x1017, 0)), 100);
    // Reset node: also the application (mode of operation back to 0).
    assert_eq!(rig.write(2, 0x6060, 0, SdoData::i8(9)), ok(0x6060, 0));
    assert_eq!(rig.nmt(Nmt::ResetNode, 0).len(), 3, "every node boots");
    assert_eq!(value(rig.read(2, 0x6060, 0)), 0);
}

#[test]
fn sdo_reads_writes_and_abort_codes() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    // Identity 0x1018 per node: vendor, product code = drive kind, revision, serial (a hash
    // of the actuator's name, distinct per node).
    for (id, kind) in [(1, EM), (2, VEL), (3, VALVE)] {
        assert_eq!(value(rig.read(id, 0x1018, 0)), 4);
        assert_eq!(value(rig.read(id, 0x1018, 1)), rn::REFERENCE_VENDOR_ID);
        assert_eq!(value(rig.read(id, 0x1018, 2)), u32::from(kind.raw()));
        assert_eq!(value(rig.read(id, 0x1018, 3)), rn::REFERENCE_REVISION);
        assert_eq!(value(rig.read(id, 0x1000, 0)), 0x0002_0192);
        assert_eq!(value(rig.read(id, 0x6502, 0)), kind.supported_modes());
    }
    let serials: Vec<u32> = (1..=3).map(|id| value(rig.read(id, 0x1018, 4))).collect();
    assert!(
        serials[0] != serials[1] && serials[1] != serials[2],
        "{serials:?}"
    );
    // Unknown index, unknown subindex, a kind's object on another kind.
    use SdoAbortCode as A;
    assert_eq!(
        rig.read(1, 0x1234, 0),
        abort(0x1234, 0, A::ObjectDoesNotExist)
    );
    assert_eq!(
        rig.read(1, 0x1018, 5),
        abort(0x1018, 5, A::SubindexDoesNotExist)
    );
    assert_eq!(
        rig.read(1, 0x2100, 0),
        abort(0x2100, 0, A::ObjectDoesNotExist)
    );
    assert_eq!(
        rig.read(3, 0x6071, 0),
        abort(0x6071, 0, A::ObjectDoesNotExist)
    );
    // Heartbeat 0x1017: written, read back; a 4-byte value for a U16 is too long, 1 byte
    // too short.
    assert_eq!(rig.write(1, 0x1017, 0, SdoData::u16(25)), ok(0x1017, 0));
    assert_eq!(value(rig.read(1, 0x1017, 0)), 25);
    assert_eq!(
        rig.write(1, 0x1017, 0, SdoData::u32(25)),
        abort(0x1017, 0, A::LengthTooHigh)
    );
    assert_eq!(
        rig.write(1, 0x1017, 0, SdoData::u8(25)),
        abort(0x1017, 0, A::LengthTooLow)
    );
    // Mode 0x6060: only the kind's own mode (or 0); the display follows.
    assert_eq!(
        rig.write(1, 0x6060, 0, SdoData::i8(9)),
        abort(0x6060, 0, A::InvalidValue)
    );
    assert_eq!(
        rig.write(3, 0x6060, 0, SdoData::i8(10)),
        abort(0x6060, 0, A::InvalidValue)
    );
    assert_eq!(rig.write(3, 0x6060, 0, SdoData::i8(-1)), ok(0x6060, 0));
    assert_eq!(value(rig.read(3, 0x6061, 0)), 0xFF, "−1 as INTEGER8");
    // Access: read-only and const objects refuse writes, the write-only one refuses reads.
    assert_eq!(
        rig.write(1, 0x6041, 0, SdoData::u16(0)),
        abort(0x6041, 0, A::ReadOnly)
    );
    assert_eq!(
        rig.write(1, 0x1018, 1, SdoData::u32(1)),
        abort(0x1018, 1, A::ReadOnly)
    );
    assert_eq!(rig.read(1, 0x2F00, 0), abort(0x2F00, 0, A::WriteOnly));
    // Parameters: max torque up to the drive's rating, 1350 N = 13500 ‰ of 0x6076 (100 N);
    // rated valve current up to the file's 10 mA.
    assert_eq!(value(rig.read(1, 0x6072, 0)), 13500);
    assert_eq!(
        rig.write(1, 0x6072, 0, SdoData::u16(13501)),
        abort(0x6072, 0, A::ValueTooHigh)
    );
    assert_eq!(
        rig.write(1, 0x6072, 0, SdoData::u16(0)),
        abort(0x6072, 0, A::ValueTooLow)
    );
    assert_eq!(rig.write(1, 0x6072, 0, SdoData::u16(5000)), ok(0x6072, 0));
    assert_eq!(value(rig.read(3, 0x2102, 0)), 10_000);
    assert_eq!(
        value(rig.read(1, 0x2003, 0)),
        286_000,
        "the spring of the file"
    );
    assert_eq!(value(rig.read(1, 0x1006, 0)), 1000, "T = 1 ms");
    assert_eq!(
        rig.write(1, 0x1006, 0, SdoData::u32(50)),
        abort(0x1006, 0, A::ValueTooLow)
    );
    assert_eq!(
        rig.write(1, 0x605A, 0, SdoData::u16(2)),
        abort(0x605A, 0, A::InvalidValue)
    );
    // The TPDO COB-ID may only change its valid bit.
    assert_eq!(
        rig.write(1, 0x1800, 1, SdoData::u32(0x185)),
        abort(0x1800, 1, A::InvalidValue)
    );
    // Writing 0x2F00 raises a drive fault with that EMCY code.
    let frames = rig.send(&Message::SdoRequest {
        node: node(1),
        request: sea_protocol::sdo::SdoRequest::Download {
            addr: ObjectAddr::new(0x2F00, 0),
            data: SdoData::u16(0x5530),
        },
    });
    assert_eq!(emcys(&frames, 1)[0].error_code, 0x5530);
    assert_eq!(value(rig.read(1, 0x603F, 0)), 0x5530);
    assert_eq!(
        rig.write(1, 0x2F00, 0, SdoData::u16(0)),
        abort(0x2F00, 0, A::ValueTooLow)
    );
}

#[test]
fn finding_12_segmented_and_block_sdo_requests_are_aborted_not_ignored() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    let request = |rig: &mut Rig, data: [u8; 8]| rig.exchange(frame(0x601, &data));
    // A segmented download of 0x1017 (size indicated, 2 bytes): the server transfers
    // expedited only, 0x0601_0000 unsupported access, on the wire byte for byte.
    assert_eq!(
        request(&mut rig, [0x21, 0x17, 0x10, 0x00, 0x02, 0, 0, 0]),
        vec![frame(
            0x581,
            &[0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x01, 0x06]
        )]
    );
    use SdoAbortCode as A;
    let aborted = |frames: Vec<sea_protocol::frame::Frame>| -> SdoResponse {
        assert_eq!(frames.len(), 1, "one answer: {frames:?}");
        match decode(&frames[0]) {
            Ok(Message::SdoResponse { node: n, response }) if n == node(1) => response,
            other => panic!("not node 1's SDO response: {other:?}"),
        }
    };
    for (data, expected) in [
        // Segmented download initiates: the object's own abort first (unknown index,
        // unknown subindex, read-only), unsupported access otherwise; without a size too.
        (
            [0x21, 0x34, 0x12, 0x00, 4, 0, 0, 0],
            abort(0x1234, 0, A::ObjectDoesNotExist),
        ),
        (
            [0x21, 0x18, 0x10, 0x09, 4, 0, 0, 0],
            abort(0x1018, 9, A::SubindexDoesNotExist),
        ),
        (
            [0x21, 0x00, 0x10, 0x00, 4, 0, 0, 0],
            abort(0x1000, 0, A::ReadOnly),
        ),
        (
            [0x20, 0x60, 0x60, 0x00, 0, 0, 0, 0],
            abort(0x6060, 0, A::UnsupportedAccess),
        ),
        // A download segment and an upload segment request with no transfer under way:
        // command specifier not valid (0x0504_0001), naming no object.
        (
            [0x00, 1, 2, 3, 4, 5, 6, 7],
            abort(0x0000, 0, A::InvalidCommand),
        ),
        (
            [0x60, 0, 0, 0, 0, 0, 0, 0],
            abort(0x0000, 0, A::InvalidCommand),
        ),
        // Block download and block upload initiates: not offered.
        (
            [0xC6, 0x17, 0x10, 0x00, 2, 0, 0, 0],
            abort(0x1017, 0, A::InvalidCommand),
        ),
        (
            [0xA4, 0x18, 0x10, 0x01, 127, 0, 0, 0],
            abort(0x1018, 1, A::InvalidCommand),
        ),
        // An undefined specifier and a malformed upload initiate (reserved bits set).
        (
            [0xE0, 0x17, 0x10, 0x00, 0, 0, 0, 0],
            abort(0x0000, 0, A::InvalidCommand),
        ),
        (
            [0x41, 0x17, 0x10, 0x00, 0, 0, 0, 0],
            abort(0x1017, 0, A::InvalidCommand),
        ),
    ] {
        assert_eq!(aborted(request(&mut rig, data)), expected, "{data:02X?}");
    }
    // An abort from the client is never answered (not even a malformed one), nor is a frame
    // that is not an SDO request at all (7 bytes).
    assert!(request(&mut rig, [0x80, 0x17, 0x10, 0, 0, 0, 0x04, 0x05]).is_empty());
    assert!(request(&mut rig, [0x81, 0x17, 0x10, 0, 0, 0, 0, 0]).is_empty());
    assert!(
        rig.exchange(frame(0x601, &[0x21, 0x17, 0x10, 0x00, 2, 0, 0]))
            .is_empty()
    );
    // Stopped: no SDO at all, as for expedited requests.
    rig.nmt(Nmt::Stop, 1);
    assert!(request(&mut rig, [0x21, 0x17, 0x10, 0x00, 2, 0, 0, 0]).is_empty());
    // The expedited transfers still work, and the answers are counted.
    rig.nmt(Nmt::EnterPreOperational, 1);
    assert_eq!(value(rig.read(1, 0x1017, 0)), 100);
    assert_eq!(rig.emulator.node(1).unwrap().counters().sdo_requests, 12);
}

#[test]
fn the_tpdo_map_is_rewritten_by_sdo_with_cia301_checks() {
    use SdoAbortCode as A;
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    assert_eq!(value(rig.read(2, 0x1A00, 0)), 3);
    assert_eq!(value(rig.read(2, 0x1A00, 1)), 0x6041_0010);
    // An entry may change only while sub-index 0 is 0.
    assert_eq!(
        rig.write(2, 0x1A00, 1, SdoData::u32(0x6064_0020)),
        abort(0x1A00, 1, A::CannotTransferDeviceState)
    );
    assert_eq!(rig.write(2, 0x1A00, 0, SdoData::u8(0)), ok(0x1A00, 0));
    // Not mappable: identity; wrong length; the statusword in an RPDO.
    assert_eq!(
        rig.write(2, 0x1A00, 1, SdoData::u32(0x1018_0120)),
        abort(0x1A00, 1, A::NotMappable)
    );
    assert_eq!(
        rig.write(2, 0x1A00, 1, SdoData::u32(0x6041_0020)),
        abort(0x1A00, 1, A::NotMappable)
    );
    assert_eq!(rig.write(2, 0x1600, 0, SdoData::u8(0)), ok(0x1600, 0));
    assert_eq!(
        rig.write(2, 0x1600, 1, SdoData::u32(0x6041_0010)),
        abort(0x1600, 1, A::NotMappable)
    );
    // Statusword + motor velocity: 6 bytes.
    assert_eq!(
        rig.write(2, 0x1A00, 1, SdoData::u32(0x6041_0010)),
        ok(0x1A00, 1)
    );
    assert_eq!(
        rig.write(2, 0x1A00, 2, SdoData::u32(0x606C_0020)),
        ok(0x1A00, 2)
    );
    assert_eq!(rig.write(2, 0x1A00, 0, SdoData::u8(2)), ok(0x1A00, 0));
    // Statusword + velocity + position: 10 bytes, more than a classic frame.
    assert_eq!(rig.write(2, 0x1A00, 0, SdoData::u8(0)), ok(0x1A00, 0));
    assert_eq!(
        rig.write(2, 0x1A00, 4, SdoData::u32(0x2001_0020)),
        abort(0x1A00, 4, A::SubindexDoesNotExist),
        "a classic TPDO has subindices 1–3"
    );
    assert_eq!(
        rig.write(2, 0x1A00, 3, SdoData::u32(0x6064_0020)),
        ok(0x1A00, 3)
    );
    assert_eq!(
        rig.write(2, 0x1A00, 0, SdoData::u8(3)),
        abort(0x1A00, 0, A::PdoLengthExceeded)
    );
    assert_eq!(rig.write(2, 0x1A00, 0, SdoData::u8(2)), ok(0x1A00, 0));
    assert_eq!(rig.write(2, 0x1600, 0, SdoData::u8(2)), ok(0x1600, 0));
    rig.nmt(Nmt::Start, 2);
    // Operational: the mapping is locked.
    assert_eq!(
        rig.write(2, 0x1A00, 0, SdoData::u8(0)),
        abort(0x1A00, 0, A::CannotTransferDeviceState)
    );
    let tpdo = rig
        .sync()
        .into_iter()
        .find(|f| f.id().raw() == 0x182)
        .unwrap();
    assert_eq!(
        tpdo.data(),
        &[0x40, 0x02, 0, 0, 0, 0],
        "statusword, velocity 0"
    );
    // A wrong-length RPDO is refused with EMCY 0x8210 and the drive carries on.
    let frames = rig.exchange(frame(0x202, &[0x06, 0x00]));
    assert_eq!(emcys(&frames, 2)[0].error_code, 0x8210);
}

/// The TPDOs of `kind` under a constant command `command` (SI) from operation enabled,
/// checked SYNC by SYNC against `sea-model`'s `Simulator` of the same actuator and load
/// stepped with the command the drive applied in each period. Returns the largest
/// differences (deflection, motor position, motor velocity, load position, effort).
fn model_agreement(id: u8, kind: DriveKind, command: f64, syncs: usize) -> [f64; 5] {
    let config = robot(true, PDO_SENSOR);
    let index = usize::from(id - 1);
    let actuator = sea_config::to_model::actuator_params(&config, index).unwrap();
    let (load, _) = sea_config::to_model::load(&config, index).unwrap();
    // The emulator's default: 50 µs RK4 sub-steps, 20 per 1 ms period.
    let mut reference = Simulator::new(actuator, load, 1e-3, 20).unwrap();
    let mut rig = Rig::lockstep(&config);
    rig.boot();
    let fb = rig.bring_up(id, kind);
    assert_eq!(state(fb.statusword), DriveState::OperationEnabled);
    // The bring-up SYNCs advanced the plant with zero command: SYNC 0 is the start of
    // time, each later one a period.
    let bring_up_periods = rig.emulator.node(id).unwrap().simulator().unwrap().steps();
    assert_eq!(bring_up_periods, 2, "3 SYNCs");
    for _ in 0..bring_up_periods {
        reference.step(0.0, &Default::default()).unwrap();
    }
    // The command as the drive decodes it from the RPDO's counts.
    let map = kind.rpdo(rig.format);
    let payload = map.encode(&[15.0, command]).unwrap();
    let applied = map.decode(payload.as_bytes()).unwrap().si()[1];
    let mut worst = [0.0f64; 5];
    let mut applied_now = 0.0; // the bring-up's last RPDO carried 0
    for _ in 0..syncs {
        let frames = rig.cycle(id, kind, 0x000F, command);
        let o = reference.step(applied_now, &Default::default()).unwrap();
        // From this SYNC on, the drive applies the RPDO just latched.
        applied_now = applied;
        let fb = rig.feedback(&frames, id, kind).unwrap();
        let effort = match kind {
            DriveKind::EmTorque => o.drive,
            DriveKind::VelocitySource => o.spring_force,
            // The valve drive reports the current it applies from this SYNC on.
            DriveKind::HydraulicValve => applied,
        };
        let d = [
            fb.spring_deflection - o.spring_deflection,
            fb.motor_position - o.motor_position,
            fb.motor_velocity.unwrap() - o.motor_velocity,
            fb.load_position.unwrap() - o.load_position,
            fb.effort.unwrap() - effort,
        ];
        for (w, d) in worst.iter_mut().zip(d) {
            *w = w.max(d.abs());
        }
    }
    // The plant really moved (so the comparison is not of zeros with zeros).
    let end = reference.outputs();
    assert!(end.motor_position.abs() > 1e-4, "{end:?}");
    worst
}

/// The tolerance is the PDO quantisation. The emulator's plant is the same `Simulator`
/// (same parameters, same period and sub-steps, same held commands), so the physics agree
/// bit for bit; what the wire adds is rounding each value to its entry's count (half a count
/// at most; a hair more for the float division), and the sensor's own quantisation, set here
/// to the deflection's count of 0.5 µm, rounds onto the same grid.
const HALF: [f64; 5] = [
    0.5 * rn::DEFLECTION_SCALE,
    0.5 * rn::POSITION_SCALE,
    0.5 * rn::VELOCITY_SCALE,
    0.5 * rn::POSITION_SCALE,
    0.5 * rn::FORCE_SCALE,
];

fn assert_within_half_a_count(worst: [f64; 5], effort_half: f64) {
    let names = [
        "deflection",
        "motor position",
        "motor velocity",
        "load position",
        "effort",
    ];
    for (i, w) in worst.iter().enumerate() {
        let half = if i == 4 { effort_half } else { HALF[i] };
        assert!(
            *w <= half * (1.0 + 1e-9),
            "{}: {w:e} beyond half a count {half:e}",
            names[i]
        );
    }
}

#[test]
fn torque_command_feedback_equals_the_model() {
    // 200 N into the fixed load through 286 kN/m: a 7.5 Hz oscillation about 0.7 mm.
    let worst = model_agreement(1, EM, 200.0, 150);
    assert_within_half_a_count(worst, HALF[4]);
    eprintln!("EM agreement (deflection, x_m, v_m, x_l, F_m): {worst:?}");
}

#[test]
fn velocity_command_feedback_equals_the_model() {
    // 10 mm/s into the fixed load through 50 kN/m: the spring winds up 10 µm per SYNC.
    let worst = model_agreement(2, VEL, 0.01, 150);
    assert_within_half_a_count(worst, HALF[4]);
    eprintln!("velocity agreement (deflection, x_m, v_m, x_l, F_l): {worst:?}");
}

#[test]
fn valve_current_command_feedback_equals_the_model() {
    // 1 mA pushes the piston and the 18 kg free mass at ≈ 0.15 m/s.
    let worst = model_agreement(3, VALVE, 0.001, 150);
    assert_within_half_a_count(worst, 0.5 * rn::VALVE_CURRENT_SCALE);
    eprintln!("valve agreement (deflection, x_p, v_p, x_l, i): {worst:?}");
}

#[test]
fn the_drive_enforces_its_current_limit_and_travel_end_stops() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    rig.bring_up(1, EM);
    // 2000 N asked of a 1350 N drive: clamped, statusword bit 11 (internal limit active).
    let fb = rig.cycle_feedback(1, EM, 0x0F, 2000.0).unwrap();
    assert_ne!(
        fb.statusword.raw() & 0x0800,
        0,
        "{:#06x}",
        fb.statusword.raw()
    );
    assert_eq!(
        rig.emulator.node(1).unwrap().snapshot().applied_command,
        1350.0
    );
    let fb = rig.cycle_feedback(1, EM, 0x0F, 1000.0).unwrap();
    assert_eq!(fb.statusword.raw() & 0x0800, 0);
    // The velocity source's window is [−5, 5] mm widened by 10 % of its width each side, ±6 mm: at 0.2 m/s
    // (its V_sat) it passes +6 mm; the drive faults with EMCY 0x8612 and stops.
    rig.bring_up(2, VEL);
    // (The spring winds up against the fixed load, so it slows down on the way.)
    let mut faulted = false;
    let mut previous = 0.0;
    for _ in 0..200 {
        let frames = rig.cycle(2, VEL, 0x0F, 0.2);
        let fb = rig.feedback(&frames, 2, VEL).unwrap();
        if let Some(e) = emcys(&frames, 2).first() {
            assert_eq!(e.error_code, 0x8612);
            assert_eq!(state(fb.statusword), DriveState::Fault);
            // The first TPDO beyond the end (the count's half-step of 0.05 µm aside).
            assert!(fb.motor_position > 0.006 - 0.05e-6, "{fb:?}");
            assert!(previous <= 0.006 + 0.05e-6, "{previous}");
            faulted = true;
            break;
        }
        previous = fb.motor_position;
    }
    assert!(faulted, "the drive left its travel window ({previous} m)");
    // Fault reset (rising edge of bit 7): accepted, EMCY 0x0000; beyond the end the drive
    // refuses to push further out but moves back in.
    let frames = rig.cycle(2, VEL, 0x80, 0.0);
    assert_eq!(emcys(&frames, 2)[0].error_code, 0x0000);
    for cw in [0x06, 0x07, 0x0F] {
        rig.cycle(2, VEL, cw, 0.0);
    }
    let x0 = rig
        .emulator
        .node(2)
        .unwrap()
        .snapshot()
        .outputs
        .motor_position;
    let frames = rig.cycle(2, VEL, 0x0F, 0.1);
    let fb = rig.feedback(&frames, 2, VEL).unwrap();
    assert_eq!(state(fb.statusword), DriveState::OperationEnabled);
    assert_ne!(
        fb.statusword.raw() & 0x0800,
        0,
        "outward refused: limit active"
    );
    rig.cycle(2, VEL, 0x0F, -0.1);
    let frames = rig.cycle(2, VEL, 0x0F, -0.1);
    let x1 = rig.feedback(&frames, 2, VEL).unwrap().motor_position;
    assert!(x1 < x0 - 1e-5, "moved back in: {x0} → {x1}");
    assert!(emcys(&frames, 2).is_empty());
}

/// Every frame the emulator sends in a scripted run with sensor noise, a prescribed-free
/// configuration, garbage frames and a drive fault.
fn scripted_run(sensor_seed: u64) -> Vec<sea_protocol::frame::Frame> {
    let sensor = format!("sim = {{ sensor_noise = 2e-6, seed = {sensor_seed} }}");
    let mut options = Options::new(Pacing::Lockstep);
    options.faults = vec![
        FaultSpec::parse("node=3,at=20ms,for=30ms,kind=garbage,rate=500").unwrap(),
        FaultSpec::parse("node=1,at=60ms,kind=drive-fault,code=0x2310").unwrap(),
    ];
    let mut rig = Rig::new(&robot(false, &sensor), options);
    rig.boot();
    rig.bring_up(1, EM);
    rig.bring_up(2, VEL);
    rig.bring_up(3, VALVE);
    for k in 0..100 {
        let c = f64::from(k) * 1e-3;
        for (id, kind, cmd) in [
            (1, EM, 300.0 * c),
            (2, VEL, 0.02 * c),
            (3, VALVE, 0.002 * c),
        ] {
            let f = rig.rpdo(id, kind, 0x0F, cmd);
            rig.exchange(f);
        }
        rig.sync();
    }
    rig.log
}

#[test]
fn lockstep_runs_are_frame_for_frame_identical() {
    let a = scripted_run(5);
    let b = scripted_run(5);
    assert!(a.len() > 300, "{} frames", a.len());
    assert_eq!(
        a, b,
        "same script, same seeds: the same frames in the same order"
    );
    let c = scripted_run(6);
    assert_eq!(a.len(), c.len());
    assert_ne!(a, c, "another sensor seed: other noise in the TPDOs");
}

/// A rig with `fault` injected, every node enabled, `n` SYNCs with node 2 (velocity source)
/// commanded at 5 mm/s; returns each SYNC's frames.
fn faulted(fault: &str, n: usize) -> (Rig, Vec<Vec<sea_protocol::frame::Frame>>) {
    let mut options = Options::new(Pacing::Lockstep);
    options.faults = vec![FaultSpec::parse(fault).unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
    rig.boot();
    rig.bring_up(2, VEL);
    // The bring-up took SYNCs 0–2: the next SYNC is at t = 3 ms.
    let per_sync = (0..n).map(|_| rig.cycle(2, VEL, 0x0F, 0.005)).collect();
    (rig, per_sync)
}

fn has(frames: &[sea_protocol::frame::Frame], id: u32) -> bool {
    frames.iter().any(|f| f.id().raw() == id)
}

#[test]
fn dropped_tpdos_are_missing_on_the_wire() {
    // SYNC i of the loop is at t = (i + 3) ms (fault times sit between SYNCs): the drop
    // covers i = 7..=11.
    let (rig, s) = faulted("node=2,at=9.5ms,for=5ms,kind=drop-tpdo", 20);
    let missing: Vec<usize> = (0..20).filter(|&i| !has(&s[i], 0x182)).collect();
    assert_eq!(missing, vec![7, 8, 9, 10, 11]);
    assert_eq!(rig.emulator.node(2).unwrap().counters().tpdos_dropped, 5);
}

#[test]
fn delayed_tpdos_arrive_late_in_order() {
    // 2.5 ms late from t = 9.5 ms for 3 ms (i = 7, 8, 9): the TPDOs of i = 7, 8, 9 come out at the
    // first SYNC at or after +2.5 ms (i = 10, 11, 12), before that SYNC's own.
    let (_, s) = faulted("node=2,at=9.5ms,for=3ms,kind=delay-tpdo,delay=2.5ms", 16);
    let count = |i: usize| s[i].iter().filter(|f| f.id().raw() == 0x182).count();
    let counts: Vec<usize> = (0..16).map(count).collect();
    assert_eq!(counts, vec![1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 2, 2, 2, 1, 1, 1]);
    // The late one carries the older (smaller) motor position.
    let pos =
        |f: &sea_protocol::frame::Frame| i32::from_le_bytes(f.data()[4..8].try_into().unwrap());
    let at10: Vec<_> = s[10].iter().filter(|f| f.id().raw() == 0x182).collect();
    assert!(pos(at10[0]) < pos(at10[1]));
}

#[test]
fn a_frozen_sensor_repeats_its_reading() {
    let (_, s) = faulted("node=2,at=9.5ms,for=5ms,kind=freeze-sensor", 20);
    let deflection = |i: usize| {
        let f = s[i].iter().find(|f| f.id().raw() == 0x182).unwrap();
        i16::from_le_bytes([f.data()[2], f.data()[3]])
    };
    let d: Vec<i16> = (0..20).map(deflection).collect();
    // Frozen from i = 7 to 11 at the reading of i = 6; moving before and after (5 µm per
    // SYNC = 10 counts).
    for i in 7..=11 {
        assert_eq!(d[i], d[6], "{d:?}");
    }
    assert!(d[6] > d[5] && d[12] > d[11], "{d:?}");
}

#[test]
fn a_sensor_out_of_range_saturates_its_word() {
    let (_, s) = faulted("node=2,at=9.5ms,for=3ms,kind=sensor-out-of-range", 12);
    let deflection = |f: &[sea_protocol::frame::Frame]| {
        let f = f.iter().find(|f| f.id().raw() == 0x182).unwrap();
        i16::from_le_bytes([f.data()[2], f.data()[3]])
    };
    let d: Vec<i16> = s.iter().map(|f| deflection(f)).collect();
    assert_eq!(&d[7..10], &[i16::MAX; 3], "{d:?}");
    assert!(d[6] < 1000 && d[10] < 1000, "{d:?}");
    // Over SDO too, while active.
    let mut o = Options::new(Pacing::Lockstep);
    o.faults = vec![FaultSpec::parse("node=2,at=0s,for=1s,kind=sensor-out-of-range").unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), o);
    rig.boot();
    rig.sync();
    assert_eq!(value(rig.read(2, 0x2000, 0)), 0x7FFF);
}

#[test]
fn a_drive_fault_sends_emcy_and_holds_until_its_condition_clears() {
    let (mut rig, s) = faulted("node=2,at=9.5ms,for=5ms,kind=drive-fault,code=0x2310", 10);
    let at: Vec<usize> = (0..10).filter(|&i| !emcys(&s[i], 2).is_empty()).collect();
    assert_eq!(at, vec![7]);
    let e = emcys(&s[7], 2)[0];
    assert_eq!(
        (e.error_code, e.error_register.raw()),
        (0x2310, 0x03),
        "generic + current"
    );
    let fb = rig.feedback(&s[7], 2, VEL).unwrap();
    assert_eq!(state(fb.statusword), DriveState::Fault);
    assert_eq!(value(rig.read(2, 0x603F, 0)), 0x2310);
    // A fault reset while the condition lasts (until t = 14.5 ms) is refused.
    let frames = rig.cycle(2, VEL, 0x80, 0.0); // t = 13 ms
    assert_eq!(
        state(rig.feedback(&frames, 2, VEL).unwrap().statusword),
        DriveState::Fault
    );
    rig.cycle(2, VEL, 0x00, 0.0);
    rig.cycle(2, VEL, 0x00, 0.0); // t = 15 ms: the condition is gone
    rig.cycle(2, VEL, 0x00, 0.0);
    let frames = rig.cycle(2, VEL, 0x80, 0.0);
    assert_eq!(emcys(&frames, 2)[0].error_code, 0x0000, "error reset EMCY");
    assert_eq!(
        state(rig.feedback(&frames, 2, VEL).unwrap().statusword),
        DriveState::SwitchOnDisabled
    );
}

#[test]
fn a_stopped_heartbeat_is_silent_on_the_wire() {
    let mut options = Options::new(Pacing::Lockstep);
    options.faults =
        vec![FaultSpec::parse("node=2,at=29.5ms,for=30ms,kind=heartbeat-stop").unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
    rig.boot();
    rig.write(2, 0x1017, 0, SdoData::u16(10));
    // Due every 10 ms from t = 0; stopped from 29.5 to 59.5 ms.
    let beats: Vec<usize> = (0..100).filter(|_| has(&rig.sync(), 0x702)).collect();
    assert_eq!(beats, vec![10, 20, 60, 70, 80, 90]);
}

#[test]
fn a_rebooted_drive_boots_anew_with_its_defaults() {
    // Node 2 reboots at t = 9.5 ms with a boot time of 3 ms: silent from the SYNC at 10 ms
    // (loop index 7), its boot-up message at the first SYNC at or after 12.5 ms (13 ms,
    // index 10), then pre-operational in switch on disabled with its dictionary's defaults.
    let mut options = Options::new(Pacing::Lockstep);
    options.faults = vec![FaultSpec::parse("node=2,at=9.5ms,for=3ms,kind=reboot").unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
    rig.boot();
    assert_eq!(rig.write(2, 0x1017, 0, SdoData::u16(1)), ok(0x1017, 0));
    assert_eq!(rig.write(2, 0x6007, 0, SdoData::i16(3)), ok(0x6007, 0));
    rig.bring_up(2, VEL);
    let mut per_sync = Vec::new();
    for _ in 0..12 {
        let mut frames = rig.cycle(2, VEL, 0x0F, 0.005);
        // An SDO request is answered before and after the reboot, never during it.
        frames.extend(rig.exchange(frame(0x602, &[0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0])));
        per_sync.push(frames);
    }
    let from_node_2 = |frames: &[sea_protocol::frame::Frame]| -> Vec<u32> {
        frames
            .iter()
            .map(|f| f.id().raw())
            .filter(|id| id & 0x7F == 2)
            .collect()
    };
    for (i, frames) in per_sync.iter().enumerate().take(10) {
        if i < 7 {
            // TPDO, heartbeat (1 ms), SDO answer.
            assert_eq!(from_node_2(frames), vec![0x182, 0x702, 0x582], "{i}");
        } else {
            assert!(from_node_2(frames).is_empty(), "silent while booting: {i}");
        }
    }
    assert!(
        per_sync[10].contains(&frame(0x702, &[0x00])),
        "boot-up message"
    );
    assert_eq!(
        from_node_2(&per_sync[10]),
        vec![0x702, 0x582],
        "no TPDO: pre-op"
    );
    let s = rig.emulator.node(2).unwrap().snapshot();
    assert_eq!(
        (s.nmt, s.drive_state, s.applied_command),
        (NmtState::PreOperational, DriveState::SwitchOnDisabled, 0.0)
    );
    assert_eq!(
        value(rig.read(2, 0x1017, 0)),
        100,
        "heartbeat time back to default"
    );
    assert_eq!(value(rig.read(2, 0x6007, 0)), 1, "0x6007 back to default");
    assert_eq!(value(rig.read(2, 0x6060, 0)), 0, "mode back to default");
    // The other nodes never noticed.
    assert!(per_sync.iter().flatten().all(|f| f.id().raw() != 0x701));
}

#[test]
fn a_stalled_drive_is_silent_then_resumes_where_it_was() {
    // Node 2 stalls from t = 9.5 ms for 5 ms: the SYNCs of loop indices 7..=11 (t = 10..=14
    // ms), and the frames between them (lockstep time is that of the last SYNC: the RPDOs
    // of indices 8..=12).
    let mut options = Options::new(Pacing::Lockstep);
    options.faults = vec![FaultSpec::parse("node=2,at=9.5ms,for=5ms,kind=stall").unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
    rig.boot();
    rig.bring_up(2, VEL);
    let mut per_sync = Vec::new();
    for i in 0..16 {
        // During the stall the master tries to disable it and to read it: nothing arrives.
        let cw = if (8..=12).contains(&i) { 0x00 } else { 0x0F };
        let mut frames = rig.cycle(2, VEL, cw, 0.005);
        frames.extend(rig.exchange(frame(0x602, &[0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0])));
        per_sync.push(frames);
    }
    let tpdo = |i: usize| {
        per_sync[i].iter().find(|f| f.id().raw() == 0x182).map(|f| {
            Feedback::decode(
                &VEL.tpdo(rig.format),
                &sea_protocol::signal::SignalMap::reference(VEL),
                f.data(),
            )
            .unwrap()
        })
    };
    let silent: Vec<usize> = (0..16)
        .filter(|&i| per_sync[i].iter().all(|f| f.id().raw() & 0x7F != 2))
        .collect();
    assert_eq!(silent, vec![7, 8, 9, 10, 11]);
    // It resumes enabled (the disable it never saw), and its plant moved on meanwhile at the
    // command it held: 6 periods of 5 mm/s between the TPDOs of 6 and 12.
    assert_eq!(
        state(tpdo(12).unwrap().statusword),
        DriveState::OperationEnabled
    );
    let moved = tpdo(12).unwrap().motor_position - tpdo(6).unwrap().motor_position;
    // One period of motion is 5 µm = 50 position counts; a count is the PDO's resolution.
    assert!((moved - 6.0 * 5e-6).abs() <= 1e-7, "{moved}");
    assert_eq!(rig.emulator.node(2).unwrap().snapshot().syncs, 3 + 16 - 5);
}

#[test]
fn a_stall_longer_than_the_consumer_time_is_not_a_lost_master() {
    // The master's heartbeats go on during the stall (the drive misses them); coming back,
    // the drive's watchdog restarts from there instead of blaming the master.
    let mut options = Options::new(Pacing::Lockstep);
    options.drive_clock = DriveClock::Manual;
    options.faults = vec![FaultSpec::parse("node=1,at=10ms,for=200ms,kind=stall").unwrap()];
    let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
    rig.boot();
    let entry = (127u32 << 16) | 50;
    assert_eq!(rig.write(1, 0x1016, 1, SdoData::u32(entry)), ok(0x1016, 1));
    rig.bring_up(1, EM);
    let mut sent = Vec::new();
    for k in 0..400 {
        if k % 10 == 0 {
            sent.extend(rig.exchange(frame(0x77F, &[0x05])));
        }
        rig.emulator.advance_drive_clock(1e-3).unwrap();
        sent.extend(rig.cycle(1, EM, 0x0F, 0.0));
    }
    assert!(emcys(&sent, 1).is_empty(), "{:?}", emcys(&sent, 1));
    assert_eq!(
        rig.emulator.node(1).unwrap().snapshot().drive_state,
        DriveState::OperationEnabled
    );
    // The watchdog does run after the stall: the master falls silent, the drive faults.
    for _ in 0..51 {
        rig.emulator.advance_drive_clock(1e-3).unwrap();
        sent.extend(rig.sync());
    }
    assert_eq!(emcys(&sent, 1)[0].error_code, 0x8130);
}

#[test]
fn garbage_frames_are_invalid_and_at_their_rate() {
    // 2000 frames/s for 20 ms from t = 9.5 ms: 40 frames, 2 per SYNC from t = 10 ms.
    let (rig, s) = faulted("node=2,at=9.5ms,for=20ms,kind=garbage,rate=2000", 40);
    let is_ours = |f: &sea_protocol::frame::Frame| {
        // What the node itself sends in this run: its TPDO1 of 8 bytes.
        f.id().raw() == 0x182 && f.len() == 8
    };
    let garbage: Vec<&sea_protocol::frame::Frame> =
        s.iter().flatten().filter(|f| !is_ours(f)).collect();
    assert_eq!(garbage.len(), 40);
    assert_eq!(rig.emulator.counters().garbage, 40);
    // None is valid: a foreign or unknown COB-ID, or the node's own with a wrong length
    // (which the strict decoders refuse, or the TPDO map does).
    let map = VEL.tpdo(sea_protocol::pdo_map::PdoFormat::Classic);
    let mut own_ids = 0;
    for f in &garbage {
        let id = f.id().raw();
        assert!(id != 0x000 && id != 0x080, "never NMT or SYNC: {f:?}");
        if [0x082, 0x182, 0x582, 0x702].contains(&id) {
            own_ids += 1;
            let valid = match decode(f) {
                Ok(Message::Pdo(p)) => map.decode_pdo(&p).is_ok(),
                Ok(_) => true,
                Err(_) => false,
            };
            assert!(!valid, "{f:?}");
        }
    }
    assert!(own_ids > 5, "about half on the node's COB-IDs: {own_ids}");
    // The frames are spread over the SYNCs of the window (2 per 1 ms SYNC).
    let per_sync: Vec<usize> = s
        .iter()
        .map(|f| f.iter().filter(|f| !is_ours(f)).count())
        .collect();
    let expected: Vec<usize> = [0; 7].into_iter().chain([2; 20]).chain([0; 13]).collect();
    assert_eq!(per_sync, expected);
}

#[test]
fn a_flood_fills_the_bus_at_its_rate() {
    // 5000 frames/s on 0x001 for 10 ms from t = 9.5 ms: 50 frames, 3 at the first SYNC
    // (t = 10 ms: those due at 9.5, 9.7, 9.9 ms), then 5 per SYNC, the last 2 at 20 ms.
    let (rig, s) = faulted("at=9.5ms,for=10ms,kind=flood,rate=5000,id=0x001", 20);
    let floods: Vec<usize> = s
        .iter()
        .map(|f| f.iter().filter(|f| f.id().raw() == 0x001).count())
        .collect();
    assert_eq!(floods.iter().sum::<usize>(), 50, "{floods:?}");
    assert_eq!(rig.emulator.counters().flood, 50);
    let expected: Vec<usize> = [0; 7]
        .into_iter()
        .chain([3])
        .chain([5; 9])
        .chain([2, 0, 0])
        .collect();
    assert_eq!(floods, expected);
    // Frame payloads count up (a babbling node's sequence).
    let first = s.iter().flatten().find(|f| f.id().raw() == 0x001).unwrap();
    assert_eq!(first.data(), &1u64.to_le_bytes());
}

#[test]
fn faults_injected_while_running_take_effect() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    rig.bring_up(2, VEL);
    let kind = FaultKind::DropTpdo;
    rig.emulator
        .inject(FaultSpec {
            node: Some(2),
            at: rig.emulator.time() + 1.5e-3,
            duration: 2e-3,
            kind,
        })
        .unwrap();
    let present: Vec<bool> = (0..5)
        .map(|_| has(&rig.cycle(2, VEL, 0x0F, 0.0), 0x182))
        .collect();
    assert_eq!(present, vec![true, false, false, true, true]);
    let unknown = FaultSpec {
        node: Some(9),
        at: 0.0,
        duration: 1.0,
        kind,
    };
    assert_eq!(
        rig.emulator.inject(unknown).unwrap_err().to_string(),
        "no node 9 on this bus"
    );
    let nodeless = FaultSpec {
        node: None,
        ..unknown
    };
    assert_eq!(
        rig.emulator.inject(nodeless).unwrap_err().to_string(),
        "fault: drop-tpdo needs a node"
    );
    let flood = FaultSpec {
        node: None,
        kind: FaultKind::Flood {
            rate: f64::NAN,
            id: 1,
        },
        ..unknown
    };
    assert_eq!(
        rig.emulator.inject(flood).unwrap_err().to_string(),
        "fault: flood: rate NaN is not valid"
    );
}

#[test]
fn tpdo_transmission_type_and_valid_bit_are_obeyed() {
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    // Transmission type 2: every second SYNC (the first SYNC after start counts as 1).
    assert_eq!(rig.write(1, 0x1800, 2, SdoData::u8(2)), ok(0x1800, 2));
    assert_eq!(
        rig.write(1, 0x1800, 2, SdoData::u8(0)),
        abort(0x1800, 2, SdoAbortCode::ValueTooLow),
        "acyclic is not offered"
    );
    rig.nmt(Nmt::Start, 1);
    let sent: Vec<bool> = (0..6).map(|_| has(&rig.sync(), 0x181)).collect();
    assert_eq!(sent, vec![true, false, true, false, true, false]);
    // COB-ID bit 31: the TPDO is not valid, nothing is sent; the RPDO likewise ignored.
    rig.nmt(Nmt::EnterPreOperational, 1);
    assert_eq!(
        rig.write(1, 0x1800, 1, SdoData::u32(0x8000_0181)),
        ok(0x1800, 1)
    );
    assert_eq!(
        rig.write(1, 0x1400, 1, SdoData::u32(0x8000_0201)),
        ok(0x1400, 1)
    );
    rig.nmt(Nmt::Start, 1);
    assert!((0..4).all(|_| !has(&rig.sync(), 0x181)));
    rig.cycle(1, EM, 0x06, 0.0);
    assert_eq!(
        rig.emulator.node(1).unwrap().snapshot().drive_state,
        DriveState::SwitchOnDisabled,
        "an invalid RPDO is not taken"
    );
}
