//! Scenario 0: bring-up and shutdown as processes on vcan. `sea-sim` emulates the EM
//! prototype on a classic bus and the hydro-elastic prototype on a CAN FD bus; `sead` brings
//! both drives up (NMT, SDO, CiA 402) until Ready, a client claims, enables and commands a
//! force; then SIGTERM: sead must hold closed-loop zero force, disable the drives, send NMT
//! stop — all seen on the wire by a sniffer socket — and exit 0.

use sea_bus::BusMode;
use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, claim_and_enable, drive};
use sea_hil::robot;
use sea_hil::sniff::Sniffer;
use sea_hil::{exclusive_vcan, vcan_classic, vcan_fd};
use sea_protocol::frame::Frame;
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::{DriveKind, Feedback};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;
use sea_protocol::signal::SignalMap;

/// The forces commanded before SIGTERM, N: EM, hydro.
const FORCE: [f64; 2] = [200.0, 300.0];

/// What one node did on the wire from the sniffer's start to the end.
struct NodeWire {
    /// Controlwords of its RPDO1s, in order.
    controlwords: Vec<u16>,
    /// Index in the frame list of each RPDO1.
    rpdo_at: Vec<usize>,
    /// Spring force from its TPDO1s (k_s · deflection), with the frame index.
    forces: Vec<(usize, f64)>,
    /// Index of the NMT stop addressed to it.
    nmt_stop: Option<usize>,
}

fn node_wire(frames: &[Frame], node: u8, kind: DriveKind, format: PdoFormat, k_s: f64) -> NodeWire {
    let tpdo = kind.tpdo(format);
    let mut w = NodeWire {
        controlwords: Vec::new(),
        rpdo_at: Vec::new(),
        forces: Vec::new(),
        nmt_stop: None,
    };
    for (i, f) in frames.iter().enumerate() {
        let id = f.id().raw();
        if id == 0x200 + u32::from(node) {
            w.controlwords
                .push(u16::from_le_bytes([f.data()[0], f.data()[1]]));
            w.rpdo_at.push(i);
        } else if id == 0x180 + u32::from(node) {
            let fb = Feedback::decode(&tpdo, &SignalMap::reference(kind), f.data())
                .expect("TPDO1 decodes");
            w.forces.push((i, k_s * fb.spring_deflection));
        } else if id == 0x000 && f.data() == [0x02, node] && w.nmt_stop.is_none() {
            w.nmt_stop = Some(i);
        }
    }
    w
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s0_bring_up_and_shutdown_as_processes() {
    let _vcan = exclusive_vcan();
    let (classic, fd) = (vcan_classic(), vcan_fd());
    let text = robot::em_and_hydro("hil-s0", &classic, &fd);
    let sims = robot::EM_AND_HYDRO_BUSES.map(SimSpec::plain);
    let mut rig = Rig::start("s0_bringup", &text, &sims);
    let mut client = rig.client();
    let ready_cycle = rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(2);
    claim_and_enable(&mut client, mask);
    // 300 cycles at the commanded force: both loops settle (the PI's integrator within
    // ≈ 5/K_i-ish; fig. 4-13 settles in 50 ms).
    let s = drive(&mut client, 300, |_, _| {
        Some(vec![
            (0, ActuatorSetpoint::force(FORCE[0])),
            (1, ActuatorSetpoint::force(FORCE[1])),
        ])
    });
    let last = s.last().expect("frames");
    let mut results = Results::new("s0_bringup");
    for (i, name) in ["EM", "hydro"].iter().enumerate() {
        let a = &last.actuators[i];
        assert_eq!(a.state(), Some(ActuatorState::Enabled), "{name}");
        results.check(
            "§5.3 / §4.4",
            &format!("{name}: force after 0.3 s at {} N (N)", FORCE[i]),
            "tracks F_d",
            FORCE[i],
            a.measured_force,
            // 3 % of F_d: both loops are settled well within 0.3 s (PD: ζ_c = 1 at 30 Hz;
            // PI: integrator zero at 8 Hz), the rest is sensor quantisation (0.5 µm → 0.14 N)
            // and the PD's K_p/(K_p+1) with feedforward giving exactly 1 at DC.
            0.03 * FORCE[i],
            "3 % of F_d: settled loops, 0.5 µm sensor quanta",
        );
    }
    // SIGTERM with the loops enabled and loaded, a sniffer on both buses.
    let sniffer = Sniffer::start(&[
        (classic.clone(), BusMode::Classic),
        (fd.clone(), BusMode::Fd),
    ]);
    // Keep the sniffer's first frames inside the loaded phase: a few more cycles.
    drive(&mut client, 20, |_, _| {
        Some(vec![
            (0, ActuatorSetpoint::force(FORCE[0])),
            (1, ActuatorSetpoint::force(FORCE[1])),
        ])
    });
    let stopped = rig.stop(); // SIGTERM sead, exit 0 checked; then the emulators
    drop(client);
    let heard = sniffer.finish();
    assert!(
        stopped.sead_output.contains("hil-s0"),
        "sead's start line: {}",
        stopped.sead_output
    );
    let kinds = [
        (DriveKind::EmTorque, PdoFormat::Classic, 286000.0),
        (DriveKind::HydraulicValve, PdoFormat::Fd, 280200.0),
    ];
    for (b, (kind, format, k_s)) in kinds.iter().enumerate() {
        let frames = &heard[b].frames;
        let w = node_wire(frames, 1, *kind, *format, *k_s);
        let bus = &heard[b].interface;
        assert!(!w.controlwords.is_empty(), "{bus}: RPDOs heard");
        // Sequence: enable operation (0x000F) while zero force is held, then disable voltage
        // (0x0000), then NMT stop 02 01, and no RPDO after it.
        let first_disable = w
            .controlwords
            .iter()
            .position(|&c| c == 0x0000)
            .unwrap_or_else(|| panic!("{bus}: no disable-voltage RPDO: {:?}", w.controlwords));
        assert!(
            w.controlwords[..first_disable].iter().all(|&c| c == 0x000F),
            "{bus}: operation enabled until the disable"
        );
        assert!(
            w.controlwords[first_disable..].iter().all(|&c| c == 0x0000),
            "{bus}: stays disabled"
        );
        let stop = w
            .nmt_stop
            .unwrap_or_else(|| panic!("{bus}: no NMT stop (02 01) on the wire"));
        let disable_at = w.rpdo_at[first_disable];
        assert!(stop > disable_at, "{bus}: NMT stop after the disable");
        assert!(
            w.rpdo_at.iter().all(|&i| i < stop),
            "{bus}: no RPDO after NMT stop"
        );
        // Zero force before the disable: the spring force the drive reported last before
        // the first disable, against the loaded force at the sniffer's start.
        let loaded = w.forces.first().map(|f| f.1).expect("TPDOs heard");
        let at_disable = w
            .forces
            .iter()
            .rev()
            .find(|f| f.0 < disable_at)
            .map(|f| f.1)
            .expect("a TPDO before the disable");
        results.check(
            "§5 safe state",
            &format!("{}: spring force at disable (N)", ["EM", "hydro"][b]),
            "0 (backdrivable)",
            0.0,
            at_disable,
            // 5 % of the loaded force: the shutdown holds closed-loop zero force for 50 ms
            // (SHUTDOWN_ZERO_FORCE_S), 1.5 closed-loop time constants of the slower (PI)
            // loop past its 10 ms rise: the force is down to a few % of where it started.
            0.05 * loaded.abs(),
            "5 % of the loaded force: 50 ms of closed-loop zero force before disable",
        );
        eprintln!(
            "s0: {bus}: loaded {loaded:.1} N, at disable {at_disable:.2} N; {} RPDOs \
             enabled then {} disabled; NMT stop at frame {stop}",
            first_disable,
            w.controlwords.len() - first_disable
        );
    }
    results.check(
        "—",
        "sead exit status after SIGTERM",
        "0",
        0.0,
        0.0,
        0.0,
        "Rig::stop asserts exit 0 (sead and the emulators)",
    );
    eprintln!("s0: Ready at cycle {ready_cycle}");
    results.finish();
}
