//! A counting global allocator proves that a SYNC of a drive with a prescribed load
//! allocates nothing in steady state, before its drive is enabled (the load held) and after
//! (the path started, ramped in, then the pure sine): `sead --sim` steps the emulated drives
//! on its RT thread (DESIGN.md §2). Only the emulator's `poll` is counted, not the master's
//! side of the rig.

mod common;

use common::Rig;
use sea_bus::CanBus;
use sea_config::RobotConfig;
use sea_protocol::message::{Message, encode};
use sea_protocol::nmt::NmtCommandSpecifier;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::sync::Sync;

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

/// `n` SYNCs; returns the allocations made inside the emulator's `poll` of each, and the
/// largest |x_l| node 2's plant reached (m).
fn counted_syncs(rig: &mut Rig, n: u32) -> (u64, f64) {
    let sync = encode(&Message::Sync(Sync { counter: None }));
    let mut total = 0;
    let mut peak = 0.0f64;
    for _ in 0..n {
        rig.master.send(&sync).unwrap();
        let (polled, n) = sea_alloc_count::allocations_during(|| rig.emulator.poll());
        total += n;
        polled.unwrap();
        while rig.master.try_recv().is_ok() {}
        let x_l = rig
            .emulator
            .node(2)
            .unwrap()
            .snapshot()
            .outputs
            .load_position;
        peak = peak.max(x_l.abs());
    }
    (total, peak)
}

/// The velocity source of the rig's robot as node 2, its load a 1 mm, 5 Hz sine.
fn robot() -> RobotConfig {
    let text = r#"
[instance]
name = "t"
[rt]
rate_hz = 1000.0
pacing = "lockstep"
[[bus]]
name = "b"
interface = "vcan0"
fd = false
[[actuator]]
name = "vel"
bus = "b"
node_id = 2
kind = "velocity_source"
spring = { stiffness = 50000.0 }
velocity_source = { motor_gain = 1.0, force_limit = 500.0, velocity_limit = 0.2 }
limits = { force = 500.0, deflection = 0.011 }
control = { law = "p", kp = 2.513e-3 }
load = { kind = "prescribed", amplitude = 0.001, frequency_hz = 5.0 }
sim = { sensor_resolution = 0.5e-6 }
"#;
    RobotConfig::parse(text, "alloc.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_prescribed_load_allocates_nothing_per_sync() {
    let mut rig = Rig::lockstep(&robot());
    rig.boot();
    rig.nmt(NmtCommandSpecifier::Start, 2);
    // Warm-up SYNCs (the first SYNC is the start of time), then 500 with the load held.
    for _ in 0..10 {
        rig.sync();
    }
    let (held, held_peak) = counted_syncs(&mut rig, 500);
    rig.bring_up(2, DriveKind::VelocitySource);
    // 0.5 s enabled: the ramp's first period (0.2 s) and the pure sine after it.
    let (moving, moving_peak) = counted_syncs(&mut rig, 500);
    // The path was exercised both ways: held at exactly 0, then through the sine's peaks
    // (1 mm; the 1 kHz samples of a 5 Hz sine come within 1.2e-4 of them).
    assert_eq!(held_peak, 0.0);
    assert!(moving_peak > 0.999e-3, "{moving_peak}");
    assert_eq!((held, moving), (0, 0), "allocations (held, moving)");
}
