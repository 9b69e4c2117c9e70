//! A counting global allocator proves that the RT core's cycle allocates nothing in steady
//! state (DESIGN.md §2): the allocations made on this thread while the core runs its three
//! phases are counted. The emulated drives' work between the phases is counted apart: it is
//! the drives, not the daemon, but `sead --sim` steps them on the RT thread
//! (sim_mode::SimBus), so it must allocate nothing in steady state too. The same holds for
//! a drive whose spring deflection is the difference of two encoders, gathered from two
//! TPDOs.

mod common;

use std::time::Instant;

use common::{CLIENT, Harness};
use sea_alloc_count::allocations_during;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorTelemetry;
use sea_protocol::signal::Signal;
use sead::ports::RtCommand;
use sead::rt::clock;
use sead::rt::events::EventKind;

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

#[test]
fn steady_state_cycles_allocate_nothing() {
    let h = Harness::example("sim-robot.toml");
    steady_state(h, 100.0);
}

/// The reference EM node read through a profile that measures the deflection as motor
/// position (0x6064) minus load position (0x2001) instead of by its spring encoder: on the
/// classic bus TPDO1 carries the statusword and the motor side, TPDO2 the load side
/// (sead remaps both over SDO; sea-sim's node follows). The load moves (a prescribed
/// 2 mm, 1 Hz sine), so the difference is not the motor position alone.
#[test]
fn steady_state_cycles_with_a_two_encoder_deflection_allocate_nothing() {
    let reference = include_str!("../../profiles/sea-reference-em.toml");
    let mut profile = String::new();
    let mut skip = false;
    for line in reference.lines() {
        if line.starts_with('[') {
            skip = false;
        }
        if line == "[signal.spring_deflection]" {
            profile += "[signal.spring_deflection]\ndifference = [\"motor_position\", \"load_position\"]\n\n";
            skip = true;
        }
        if line == "[pdo.classic]" {
            profile += "[pdo.classic]\ntpdo1 = [\"statusword\", \"motor_position\"]\ntpdo2 = [\"load_position\"]\nrpdo1 = [\"controlword\", \"command\"]\n\n";
            skip = true;
        }
        if line == "[pdo.fd]" {
            break;
        }
        if !skip {
            profile += line;
            profile += "\n";
        }
    }
    let dir = std::env::temp_dir().join(format!("sead-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two-encoders.toml");
    std::fs::write(&path, &profile).unwrap();
    let robot = std::fs::read_to_string(common::example_path("sim-robot.toml"))
        .unwrap()
        .replacen(
            "kind = \"em\"\n",
            &format!("kind = \"em\"\nprofile = \"{}\"\n", path.display()),
            1,
        )
        .replacen(
            "  [actuator.load]\n  kind = \"fixed\"",
            "  [actuator.load]\n  kind = \"prescribed\"\n  amplitude = 0.002\n  frequency_hz = 1.0",
            1,
        );
    let h = Harness::parse(&robot);
    std::fs::remove_dir_all(&dir).unwrap();
    let signals = h.plan.actuators[0].signals;
    assert_eq!(
        signals.deflection_difference(),
        Some((Signal::MotorPosition, Signal::LoadPosition)),
        "{profile}"
    );
    assert_eq!(h.plan.actuators[0].tpdos.iter().flatten().count(), 2);
    // `sead --check` says how the deflection is measured.
    let summary = h.plan.summary();
    assert!(
        summary.contains("    spring_deflection = motor_position − load_position"),
        "{summary}"
    );
    let t = steady_state(h, 100.0);
    // sead's deflection is the difference of the two positions it decoded, bit for bit;
    // the load has moved, so it is not the motor position alone.
    assert_eq!(t.deflection, t.motor_position - t.load_position);
    assert!(
        t.load_position.abs() > 1e-4,
        "load at {} m",
        t.load_position
    );
}

/// Brings `h` up, enables both actuators, warms up, then counts the allocations of 2000
/// cycles of the core and of the emulated drives; returns actuator 0's last telemetry.
fn steady_state(mut h: Harness, force: f64) -> ActuatorTelemetry {
    h.bring_up();
    h.enable(0);
    h.enable(1);
    // Warm up: a few hundred cycles with setpoints, telemetry, commands.
    for _ in 0..200 {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(force)),
                (1, ActuatorSetpoint::force(50.0)),
            ],
        );
        h.cycle();
    }
    let cycles = 2000;
    let mut core = 0;
    // Counted apart: `sead --sim` steps the emulated drives on the RT thread
    // (sim_mode::SimBus), so they must not allocate either.
    let mut emulated = 0;
    let mut events = Vec::new();
    for k in 0..cycles {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(force + (k % 7) as f64)),
                (1, ActuatorSetpoint::impedance(20.0, 1000.0, 10.0, 0.0, 0.0)),
            ],
        );
        if k % 100 == 50 {
            // A setpoint the daemon refuses (beyond any force bound): a refusal event.
            h.send_setpoints(CLIENT, &[(1, ActuatorSetpoint::force(1.0e12))]);
        }
        if k % 100 == 0 {
            // A command through the SPSC queue, applied and answered inside the cycle.
            h.ipc
                .commands
                .send(RtCommand::Disable {
                    request_id: k,
                    actuators: sea_protocol::shm::ActuatorMask::EMPTY,
                })
                .unwrap();
        }
        core += allocations_during(|| h.core.begin_cycle(clock::now_ns())).1;
        emulated += allocations_during(|| {
            for e in &mut h.emulators {
                e.poll().unwrap();
            }
        })
        .1;
        core += allocations_during(|| {
            h.core.collect(Instant::now());
            h.core.end_cycle();
        })
        .1;
        while h.ipc.replies.recv().is_some() {}
        while let Some(e) = h.events.recv() {
            events.push(e.kind);
        }
    }
    assert_eq!(
        core, 0,
        "{core} allocations in {cycles} steady-state cycles of the RT core"
    );
    // The event ring was in use meanwhile: the first of the 20 refusals was reported at once,
    // the later ones at most one report a second (of the frames' clock) with their count;
    // what the limit still holds is pushed when the loop ends.
    h.core.flush_events();
    while let Some(e) = h.events.recv() {
        events.push(e.kind);
    }
    let counts: Vec<u64> = events
        .iter()
        .filter_map(|k| match k {
            EventKind::SetpointRefused {
                actuator: 1, count, ..
            } => Some(*count),
            _ => None,
        })
        .collect();
    assert!(
        counts.first() == Some(&1) && counts.iter().sum::<u64>() == 20,
        "refusal reports {counts:?} of 20 refusals: {events:?}"
    );
    assert_eq!(h.events.lost(), 0);
    assert_eq!(
        emulated, 0,
        "{emulated} allocations in {cycles} cycles of the emulated drives (sead --sim steps \
         them on the RT thread)"
    );
    let t = h.tele(0);
    assert_eq!(
        t.state(),
        Some(sea_protocol::shm::telemetry::ActuatorState::Enabled)
    );
    t
}

/// The whole life of a drive on the RT thread allocates nothing either, not only its steady
/// state: bring-up from a profile (identity reads, the segmented upload of the device name
/// 0x1008 and its check, the PDO mapping over SDO with read-back, two TPDOs), enable, and
/// the loop on both TPDOs. Every cycle from the first is counted, core and emulated drives
/// apart as above.
#[test]
fn bring_up_from_a_profile_and_its_loop_allocate_nothing() {
    const EM_PROFILE: &str = include_str!("../../profiles/sea-reference-em.toml");
    let profile = EM_PROFILE
        .replacen(
            "[identity]\n",
            "[identity]\ndevice_name = \"sea-reference-em\"\n",
            1,
        )
        .replacen(
            "rpdo1 = [\"controlword\", \"command\"]",
            "tpdo2 = [\"motor_velocity\", \"load_position\"]\nrpdo1 = [\"controlword\", \"command\"]",
            1,
        );
    assert_eq!(profile.matches("device_name").count(), 1);
    assert_eq!(profile.matches("tpdo2").count(), 1);
    let mut h = Harness::new(common::robots::robot_with_em_profile("alloc", &profile));
    let (mut core, mut emulated) = (0, 0);
    let mut cycle = |h: &mut Harness| counted_cycle(h, &mut core, &mut emulated);
    let mut cycles = 0;
    while h.core.supervisor_state(0) != Some(sea_control::State::Ready) {
        assert!(cycles < 2000, "brought up within 2000 cycles");
        cycle(&mut h);
        cycles += 1;
    }
    let up = cycles;
    h.claim(0);
    for k in 0..1000 {
        h.send_setpoints(
            CLIENT,
            &[(0, ActuatorSetpoint::force(100.0 + (k % 5) as f64))],
        );
        if k == 2 {
            // Enabled once its owner's setpoints are fresh, through the command queue.
            h.ipc
                .commands
                .send(RtCommand::Enable {
                    request_id: 1,
                    actuators: sea_protocol::shm::ActuatorMask::single(0).unwrap(),
                })
                .unwrap();
        }
        cycle(&mut h);
        cycles += 1;
    }
    assert_eq!(
        core, 0,
        "{core} allocations by the RT core in {cycles} cycles ({up} of bring-up)"
    );
    assert_eq!(
        emulated, 0,
        "{emulated} allocations by the emulated drives in {cycles} cycles"
    );
    let t = h.tele(0);
    assert_eq!(
        t.state(),
        Some(sea_protocol::shm::telemetry::ActuatorState::Enabled),
        "the loop ran: enabled"
    );
    assert!(
        (t.measured_force - 100.0).abs() < 10.0,
        "{} N",
        t.measured_force
    );
}

/// Drives of other makes emulated from their profiles (generic-cia402-em: spring encoder
/// 0x4010 in µm; generic-cia402-rotary: two encoders in increments, two TPDOs): sea-sim's
/// node translates every SDO and PDO between the profile's objects and units and its own
/// on `sead --sim`'s RT thread, so bring-up (identity, set-up, maps over SDO with read-back)
/// and the loop allocate nothing, core and emulated drives counted apart as above.
#[test]
fn drives_of_the_generic_profiles_allocate_nothing() {
    let mut h = Harness::parse(common::robots::GENERIC);
    let (mut core, mut emulated) = (0, 0);
    let mut cycle = |h: &mut Harness| counted_cycle(h, &mut core, &mut emulated);
    let ready = |h: &Harness, i| h.core.supervisor_state(i) == Some(sea_control::State::Ready);
    let mut cycles = 0;
    while !(ready(&h, 0) && ready(&h, 1)) {
        assert!(cycles < 2000, "brought up within 2000 cycles");
        cycle(&mut h);
        cycles += 1;
    }
    h.claim(0);
    h.claim(1);
    let mut both = sea_protocol::shm::ActuatorMask::EMPTY;
    assert!(both.insert(0) && both.insert(1));
    for k in 0..500 {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(50.0)),
                (1, ActuatorSetpoint::force(5.0)),
            ],
        );
        if k == 2 {
            h.ipc
                .commands
                .send(RtCommand::Enable {
                    request_id: 1,
                    actuators: both,
                })
                .unwrap();
        }
        cycle(&mut h);
        cycles += 1;
    }
    assert_eq!(
        core, 0,
        "{core} allocations by the RT core in {cycles} cycles"
    );
    assert_eq!(
        emulated, 0,
        "{emulated} allocations by the emulated drives in {cycles} cycles"
    );
    for i in 0..2 {
        assert_eq!(
            h.tele(i).state(),
            Some(sea_protocol::shm::telemetry::ActuatorState::Enabled),
            "the loop ran: actuator {i} enabled"
        );
    }
}

/// One cycle of `h` with sea-sim's drives stepped in it (as `sead --sim`'s RT thread does),
/// the RT core's allocations added to `core` and the emulated drives' to `emulated`.
fn counted_cycle(h: &mut Harness, core: &mut u64, emulated: &mut u64) {
    *core += allocations_during(|| h.core.begin_cycle(clock::now_ns())).1;
    *emulated += allocations_during(|| {
        for e in &mut h.emulators {
            e.advance_drive_clock(h.plan.period_s).unwrap();
            e.poll().unwrap();
        }
    })
    .1;
    *core += allocations_during(|| {
        h.core.collect(Instant::now());
        h.core.end_cycle();
    })
    .1;
    while h.ipc.replies.recv().is_some() {}
}
