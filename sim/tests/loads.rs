//! Loads (prescribed, free mass with an external force, mass on gravity and an end stop, a
//! load shared by two drives), realtime pacing and the emulator on its own thread — all
//! seen through the wire protocol.

mod common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::{Rig, state};
use sea_bus::{BusMode, CanBus, LoopbackHub};
use sea_config::RobotConfig;
use sea_model::params::Load;
use sea_model::plant::LoadInput;
use sea_model::sim::Simulator;
use sea_protocol::cia402::DriveState;
use sea_protocol::reference_node::{self as rn, DriveKind};
use sea_sim::from_config::Sine;
use sea_sim::{Emulator, EmulatorError, FaultSpec, Options, Pacing};

const EM: DriveKind = DriveKind::EmTorque;
const VEL: DriveKind = DriveKind::VelocitySource;

/// Two EM drives (nodes 1, 2) and a velocity source (node 3) on a CAN FD bus (whose TPDO
/// carries the load's position), loads as given.
fn robot(load1: &str, load2: &str, load3: &str) -> RobotConfig {
    let em = |name: &str, id: u8, load: &str| {
        format!(
            r#"
[[actuator]]
name = "{name}"
bus = "b"
node_id = {id}
kind = "em"
spring = {{ stiffness = 100000.0 }}
em = {{ motor_mass = 20.0, damping = 400.0, force_limit = 1000.0, velocity_limit = 1.0 }}
limits = {{ force = 1000.0, deflection = 0.01, command = 1000.0 }}
control = {{ law = "pd", kp = 4.0, kd = 0.01 }}
load = {load}
sim = {{ sensor_resolution = 0.5e-6 }}
"#
        )
    };
    let text = format!(
        r#"
[instance]
name = "t"
[rt]
rate_hz = 1000.0
pacing = "lockstep"
[[bus]]
name = "b"
interface = "vcan3"
fd = true
data_bitrate = 5000000
{}{}
[[actuator]]
name = "vel"
bus = "b"
node_id = 3
kind = "velocity_source"
spring = {{ stiffness = 50000.0 }}
velocity_source = {{ motor_gain = 1.0, force_limit = 500.0, velocity_limit = 0.2 }}
limits = {{ force = 500.0, deflection = 0.011 }}
control = {{ law = "p", kp = 2.513e-3 }}
load = {load3}
sim = {{ sensor_resolution = 0.5e-6 }}
"#,
        em("a", 1, load1),
        em("b", 2, load2)
    );
    RobotConfig::parse(&text, "loads.toml").unwrap_or_else(|e| panic!("{e}"))
}

const FIXED: &str = r#"{ kind = "fixed" }"#;

/// Half a count of the FD TPDO's position and deflection entries (the PDO's rounding).
const HALF_POSITION: f64 = 0.5 * rn::POSITION_SCALE * (1.0 + 1e-9);
const HALF_DEFLECTION: f64 = 0.5 * rn::DEFLECTION_SCALE * (1.0 + 1e-9);

#[test]
fn a_prescribed_load_starts_when_its_drive_is_enabled_and_keeps_moving() {
    // 1 mm at 5 Hz on the velocity source; with zero command the motor stays at 0, so the
    // deflection is −x_l(t).
    let config = robot(
        FIXED,
        FIXED,
        r#"{ kind = "prescribed", amplitude = 0.001, frequency_hz = 5.0 }"#,
    );
    let sine = Sine {
        amplitude: 0.001,
        frequency_hz: 5.0,
    };
    let mut rig = Rig::lockstep(&config);
    rig.boot();
    rig.nmt(sea_protocol::nmt::NmtCommandSpecifier::Start, 3);
    // Operational but not enabled for 0.3 s: the load is held at 0 (started at boot it would
    // be 1 mm · sin(2π · 5 Hz · t), up to 1 mm away from it).
    for k in 0..300 {
        let fb = rig.sync_feedback(3, VEL).unwrap();
        assert!(fb.load_position.unwrap().abs() <= HALF_POSITION, "k {k}");
        assert!(fb.spring_deflection.abs() <= HALF_DEFLECTION, "k {k}");
    }
    // Enabled at the last SYNC of the bring-up: the path's τ = 0 is that SYNC.
    let fb = rig.bring_up(3, VEL);
    assert!(fb.load_position.unwrap().abs() <= HALF_POSITION, "{fb:?}");
    // From then on x_l(kT) = the ramped sine at τ = kT: the first period (0.2 s) ramps up
    // (its peaks below 1 mm), the second is the pure sine. The chord input of each period
    // ends exactly on the path.
    let follows = |rig: &mut Rig, j: u32, what: &str| {
        let fb = rig.sync_feedback(3, VEL).unwrap();
        let x_l = sine.started_at(f64::from(j) * 1e-3);
        assert!(
            (fb.load_position.unwrap() - x_l).abs() <= HALF_POSITION,
            "{what}: τ {j} ms"
        );
        assert!(
            (fb.spring_deflection + x_l).abs() <= HALF_DEFLECTION,
            "{what}: τ {j} ms"
        );
    };
    for j in 1..=400 {
        follows(&mut rig, j, "enabled");
    }
    // Disabled (controlword 0: disable voltage), the drive's state does not stop the load.
    let frames = rig.cycle(3, VEL, 0x0000, 0.0);
    let fb = rig.feedback(&frames, 3, VEL).unwrap();
    assert_eq!(state(fb.statusword), DriveState::SwitchOnDisabled);
    for j in 402..=500 {
        follows(&mut rig, j, "disabled");
    }
    // A ramp of 1 mm/s from τ = 0.5 s (the present) instead; its time is still counted from
    // the drive's first enable.
    rig.emulator
        .set_load_motion(3, |tau| 1e-3 * (tau - 0.5))
        .unwrap();
    rig.sync();
    let fb = rig.sync_feedback(3, VEL).unwrap();
    assert!(
        (fb.load_position.unwrap() - 2e-6).abs() <= HALF_POSITION,
        "{fb:?}"
    );
    // Only a prescribed load takes a motion.
    assert_eq!(
        rig.emulator.set_load_motion(1, |_| 0.0).unwrap_err(),
        EmulatorError::NotPrescribed(1)
    );
}

#[test]
fn a_free_mass_pushed_by_a_hand_moves_as_the_model_says() {
    let config = robot(r#"{ kind = "free_mass", mass = 5.0 }"#, FIXED, FIXED);
    let actuator = sea_config::to_model::actuator_params(&config, 0).unwrap();
    let mut reference = Simulator::new(actuator, Load::FreeMass { mass: 5.0 }, 1e-3, 20).unwrap();
    let mut rig = Rig::lockstep(&config);
    rig.boot();
    rig.nmt(sea_protocol::nmt::NmtCommandSpecifier::Start, 1);
    rig.sync(); // SYNC 0: the start of time
    rig.emulator.set_load_force(1, 20.0).unwrap();
    let hand = LoadInput {
        force: 20.0,
        ..LoadInput::default()
    };
    for _ in 0..400 {
        let fb = rig.sync_feedback(1, EM).unwrap();
        let o = reference.step(0.0, &hand).unwrap();
        assert!((fb.load_position.unwrap() - o.load_position).abs() <= HALF_POSITION);
        assert!((fb.spring_deflection - o.spring_deflection).abs() <= HALF_DEFLECTION);
    }
    assert!(
        reference.outputs().load_position > 0.01,
        "the pair was pushed 1 cm or more"
    );
}

#[test]
fn a_mass_on_gravity_falls_to_its_end_stop_and_stays() {
    let config = robot(
        r#"{ kind = "mass_gravity", mass = 5.0, end_stop = -0.002, restitution = 0.0 }"#,
        FIXED,
        FIXED,
    );
    let mut rig = Rig::lockstep(&config);
    rig.boot();
    rig.nmt(sea_protocol::nmt::NmtCommandSpecifier::Start, 1);
    let mut lowest = f64::INFINITY;
    let mut last = 0.0;
    for _ in 0..1500 {
        let fb = rig.sync_feedback(1, EM).unwrap();
        last = fb.load_position.unwrap();
        lowest = lowest.min(last);
    }
    // Starts at rest on x = 0 under gravity: the motor (unpowered, free) and the load sink
    // together until the load sits on the stop at −2 mm (the stop never lets it below).
    assert!(lowest >= -0.002 - HALF_POSITION, "{lowest}");
    assert!(
        (last + 0.002).abs() <= HALF_POSITION,
        "resting on the stop: {last}"
    );
}

#[test]
fn two_drives_on_a_shared_load_move_it_as_the_coupled_model_says() {
    let mass = r#"{ kind = "free_mass", mass = 8.0 }"#;
    let config = robot(mass, FIXED, FIXED);
    let mut options = Options::new(Pacing::Lockstep);
    options.coupled = vec![vec!["a".into(), "b".into()]];
    let mut rig = Rig::new(&config, options);
    let actuators = (0..2)
        .map(|i| sea_config::to_model::actuator_params(&config, i).unwrap())
        .collect();
    let mut reference =
        Simulator::coupled(actuators, Load::FreeMass { mass: 8.0 }, 1e-3, 20).unwrap();
    rig.boot();
    rig.bring_up(1, EM);
    rig.bring_up(2, EM);
    // Node 1 has done its bring-up SYNCs alone (3) and node 2's (3): the shared plant has
    // run 5 periods at zero command.
    assert_eq!(rig.emulator.shared_simulator(1).unwrap().steps(), 5);
    assert!(rig.emulator.node(1).unwrap().simulator().is_none());
    let mut out = [Default::default(); 2];
    for _ in 0..5 {
        reference
            .step_coupled(&[0.0, 0.0], &LoadInput::default(), &mut out)
            .unwrap();
    }
    // 150 N and 50 N: the load and both motors accelerate together, the springs share.
    let mut applied = [0.0, 0.0];
    for _ in 0..300 {
        let f = rig.rpdo(1, EM, 0x0F, 150.0);
        rig.exchange(f);
        let frames = rig.cycle(2, EM, 0x0F, 50.0);
        reference
            .step_coupled(&applied, &LoadInput::default(), &mut out)
            .unwrap();
        applied = [150.0, 50.0];
        for (i, id) in [(0, 1), (1, 2)] {
            let fb = rig.feedback(&frames, id, EM).unwrap();
            let o = out[i];
            assert!((fb.load_position.unwrap() - o.load_position).abs() <= HALF_POSITION);
            assert!((fb.motor_position - o.motor_position).abs() <= HALF_POSITION);
            assert!((fb.spring_deflection - o.spring_deflection).abs() <= HALF_DEFLECTION);
        }
    }
    let (x, v) = rig.emulator.shared_load(2).unwrap();
    assert!(x > 0.01 && v > 0.0, "the shared load moved: {x} m, {v} m/s");
    // The group is checked.
    let mut bad = Options::new(Pacing::Lockstep);
    bad.coupled = vec![vec!["vel".into(), "a".into()]];
    let hub = LoopbackHub::default();
    let e = Emulator::with_options(&config, "b", hub.port(BusMode::Fd), bad).unwrap_err();
    assert!(
        e.to_string().contains("must be free_mass or mass_gravity"),
        "{e}"
    );
}

#[test]
fn realtime_pacing_advances_the_physics_by_the_wall_clock() {
    let config = robot(FIXED, FIXED, FIXED);
    let mut rig = Rig::new(&config, Options::new(Pacing::Realtime));
    rig.boot();
    // The first SYNC starts the clock; the second advances by the whole periods between
    // the two as the emulator saw them, which lie between these bounds.
    let a0 = Instant::now();
    rig.sync();
    let a1 = Instant::now();
    // Wall time has to pass for there to be anything to measure (not a synchronisation).
    std::thread::sleep(Duration::from_millis(30));
    let b0 = Instant::now();
    rig.sync();
    let b1 = Instant::now();
    let steps = rig.emulator.node(1).unwrap().simulator().unwrap().steps() as f64;
    let lo = ((b0 - a1).as_secs_f64() / 1e-3).floor();
    let hi = ((b1 - a0).as_secs_f64() / 1e-3).floor();
    assert!(
        lo >= 30.0 && steps >= lo && steps <= hi,
        "{lo} ≤ {steps} ≤ {hi}"
    );
}

#[test]
fn a_spawned_emulator_answers_on_its_thread_and_takes_jobs() {
    let config = robot(FIXED, FIXED, FIXED);
    let hub = LoopbackHub::default();
    let mut master = hub.port(BusMode::Fd);
    let emulator = Emulator::new(&config, "b", hub.port(BusMode::Fd), Pacing::Lockstep).unwrap();
    let running = emulator.spawn();
    let deadline = || Instant::now() + Duration::from_secs(10);
    let boot: Vec<u32> = (0..3)
        .map(|_| master.recv_until(deadline()).unwrap().id().raw())
        .collect();
    assert_eq!(boot, vec![0x701, 0x702, 0x703]);
    // A job: drop node 1's TPDOs from t = 0 for 1 s, acknowledged through a channel.
    let (tx, rx) = mpsc::channel();
    running.with(move |e| {
        let spec = FaultSpec::parse("node=1,at=0s,for=1s,kind=drop-tpdo").unwrap();
        tx.send(e.inject(spec)).unwrap();
    });
    rx.recv_timeout(Duration::from_secs(10)).unwrap().unwrap();
    master.send(&common::frame(0x000, &[0x01, 0x00])).unwrap();
    master.send(&common::frame(0x080, &[])).unwrap();
    let got: Vec<u32> = (0..2)
        .map(|_| master.recv_until(deadline()).unwrap().id().raw())
        .collect();
    assert_eq!(got, vec![0x182, 0x183], "node 1's TPDO is dropped");
    let emulator = running.stop().unwrap();
    assert_eq!(emulator.counters().syncs, 1);
    assert_eq!(emulator.node(1).unwrap().counters().tpdos_dropped, 1);
}

#[test]
fn an_emulator_that_cannot_be_built_says_why() {
    let config = robot(r#"{ kind = "free_mass", mass = 8.0 }"#, FIXED, FIXED);
    let hub = LoopbackHub::default();
    let build = |bus: &str, mode: BusMode, options: Options| {
        Emulator::with_options(&config, bus, hub.port(mode), options)
            .unwrap_err()
            .to_string()
    };
    let lockstep = || Options::new(Pacing::Lockstep);
    assert_eq!(
        build("x", BusMode::Fd, lockstep()),
        "no bus \"x\" in the robot file; buses: b"
    );
    assert_eq!(
        build("b", BusMode::Classic, lockstep()),
        "bus \"b\" is CAN FD in the robot file but the interface was opened classic"
    );
    let group = |names: &[&str]| {
        let mut o = lockstep();
        o.coupled = vec![names.iter().map(|n| n.to_string()).collect()];
        o
    };
    assert_eq!(
        build("b", BusMode::Fd, group(&["a"])),
        "coupling: a group needs at least two actuators: [\"a\"]"
    );
    assert_eq!(
        build("b", BusMode::Fd, group(&["a", "zz"])),
        "coupling: no actuator \"zz\" on this bus; actuators: a, b, vel"
    );
    let mut twice = group(&["a", "b"]);
    twice.coupled.push(vec!["b".into(), "vel".into()]);
    assert_eq!(
        build("b", BusMode::Fd, twice),
        "coupling: actuator \"b\" is in two groups"
    );
}
