//! Synthetic telemetry shared by the tests and the bench: smooth, varying signals per
//! actuator, like a force loop tracking a sine, with a little sensor noise.

use sea_protocol::shm::FixedName;
use sea_protocol::shm::control::DaemonInfo;
use sea_protocol::shm::telemetry::{ActuatorState, TelemetryFrame};

/// Loop period of the synthetic daemon: 1 kHz.
pub const PERIOD_NS: u64 = 1_000_000;
/// Publish time of frame 0 (an arbitrary CLOCK_MONOTONIC value).
pub const T0_NS: u64 = 5_000_000_000;

/// The description of a synthetic daemon with `count` actuators.
pub fn info(count: u32) -> DaemonInfo {
    let mut info = DaemonInfo::EMPTY;
    info.instance = FixedName::new("synthetic").unwrap();
    info.actuator_count = count;
    info.period_ns = PERIOD_NS;
    info.daemon_epoch = 1_765_000_000_000_000_000;
    info.daemon_pid = 4242;
    for i in 0..count as usize {
        info.actuator_kinds[i] = 1 + (i % 3) as u8;
        info.actuator_names[i] = FixedName::new(&format!("joint_{i}")).unwrap();
    }
    info
}

/// Frame `seq` of a synthetic run with `count` actuators, written into `f`.
pub fn fill(f: &mut TelemetryFrame, count: u32, seq: u64) {
    *f = TelemetryFrame::new(count);
    f.sequence = seq;
    f.timestamp_ns = T0_NS + seq * PERIOD_NS;
    f.daemon_epoch = 1_765_000_000_000_000_000;
    f.timing.cycle = seq;
    f.timing.period_ns = PERIOD_NS;
    // A deterministic noise source (LCG) so jitter and noise vary per cycle.
    let mut x = seq
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    let mut noise = || {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (x >> 40) as f64 / (1u64 << 24) as f64 - 0.5
    };
    f.timing.last_period_ns = PERIOD_NS - 2_000 + (seq * 7919 % 4_000);
    f.timing.wake_latency_ns = 20_000 + seq * 104_729 % 30_000;
    f.timing.wake_latency_max_ns = 50_000;
    f.timing.compute_ns = 40_000 + seq * 15_485_863 % 10_000;
    f.timing.compute_max_ns = 60_000;
    f.timing.overruns = seq / 4_000;
    let t = seq as f64 * 1e-3;
    for (i, a) in f.actuators.iter_mut().take(count as usize).enumerate() {
        let w = 2.0 * std::f64::consts::PI * (0.5 + i as f64 * 0.25);
        // Sensors come as integer counts from the drive (PDOs), scaled to SI; the controller's
        // values (desired force, error, command, velocities) have full f64 mantissas.
        let counts = |v: f64, unit: f64| (v / unit).round() * unit;
        a.desired_force = 100.0 * (w * t).sin();
        a.measured_force = counts(a.desired_force * 0.98 + 0.05 * noise(), 0.01);
        a.force_error = a.desired_force - a.measured_force;
        a.command = 0.3 * a.force_error + a.desired_force * 0.01;
        a.deflection = counts(a.measured_force / 200_000.0, 1e-7);
        a.load_position = counts(0.01 * (w * t).cos(), 1e-6);
        a.motor_position = counts(a.load_position + a.deflection, 1e-6);
        a.motor_velocity = -0.01 * w * (w * t).sin();
        a.load_velocity = -0.01 * w * (w * t).sin() + 1e-4 * noise();
        a.setpoint_age_ns = 200_000 + seq % 7 * 1_000;
        a.owner_client_id = 3;
        a.rejected_setpoints = seq / 1_000;
        a.missed_frames = seq / 3_000;
        a.faults = if seq % 2_500 < 10 { 1 << (i % 12) } else { 0 };
        a.statusword = 0x1237;
        a.state = ActuatorState::Enabled.raw();
        a.drive_state = 5;
        a.mode = 1;
    }
}
