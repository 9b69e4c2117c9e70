//! The RT core's cycle compute time for 1, 12 and 64 actuators, and the wake-up latency of
//! the absolute-deadline sleep at 1 kHz. Prints percentiles; asserts nothing (timing on a
//! shared machine is for reading, not for pass/fail).
//!
//! Compute time: the core's three phases (setpoints and SYNC, collect, per-actuator
//! pipeline with RPDOs, telemetry and commands) over loopback buses, in lockstep with the emulated drives;
//! the emulators' own work between the phases is not counted. Every actuator is an EM
//! actuator under PD force control, enabled and tracking a changing force setpoint; two per
//! classic 1 Mbit/s bus (the bus budget allows three at 1 kHz).
//!
//! `cargo bench -p sead --bench cycle`

use std::time::Instant;

use sea_bus::{BusMode, LoopbackHub, LoopbackPort};
use sea_config::{Pacing, RobotConfig};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::auth::{ClaimKey, Signed};
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_sim::Emulator;
use sead::ports::{self, LatestTelemetry, RtCommand};
use sead::rt::{CoreOptions, RtCore, clock};
use sead::rtconfig::RtPlan;

const PER_BUS: usize = 2;
const CLIENT: u64 = 1;

fn robot(n: usize) -> String {
    let buses = n.div_ceil(PER_BUS);
    let mut s = String::from("[instance]\nname = \"bench\"\n[rt]\nrate_hz = 1000.0\n");
    for b in 0..buses {
        s.push_str(&format!(
            "[[bus]]\nname = \"b{b}\"\ninterface = \"vcan{b}\"\n"
        ));
    }
    for i in 0..n {
        s.push_str(&format!(
            r#"[[actuator]]
name = "a{i}"
bus = "b{}"
node_id = {}
kind = "em"
spring = {{ stiffness = 286000.0 }}
em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }}
limits = {{ force = 1350.0, deflection = 0.005, command = 1350.0 }}
control = {{ law = "pd", kp = 16.0, kd = 0.16, feedforward = true, derivative_filter_hz = 200.0 }}
load = {{ kind = "fixed" }}
"#,
            i / PER_BUS,
            i % PER_BUS + 1
        ));
    }
    s
}

fn percentiles(name: &str, unit_ns: &mut [u64]) {
    unit_ns.sort_unstable();
    let p = |q: f64| unit_ns[((unit_ns.len() - 1) as f64 * q).round() as usize] as f64 * 1e-3;
    println!(
        "{name:<34} n={:<6} p50 {:>8.1} µs  p90 {:>8.1} µs  p99 {:>8.1} µs  p99.9 {:>8.1} µs  max {:>8.1} µs",
        unit_ns.len(),
        p(0.5),
        p(0.9),
        p(0.99),
        p(0.999),
        p(1.0)
    );
}

fn compute(n: usize, cycles: usize) {
    let config = RobotConfig::parse(&robot(n), "bench.toml").unwrap_or_else(|e| panic!("{e}"));
    let mut plan = RtPlan::from_config(&config).unwrap_or_else(|e| panic!("{e}"));
    plan.pacing = Pacing::Lockstep;
    let mut buses: Vec<LoopbackPort> = Vec::new();
    let mut emulators = Vec::new();
    for b in &plan.buses {
        let hub = LoopbackHub::default();
        buses.push(hub.port(BusMode::Classic));
        emulators.push(
            Emulator::new(
                &config,
                &b.name,
                hub.port(BusMode::Classic),
                Pacing::Lockstep,
            )
            .unwrap_or_else(|e| panic!("{e}")),
        );
    }
    let (mut ipc, rt_ports) = ports::ports(plan.description());
    let (mut writer, source) = ports::memory_setpoints();
    let mut core = RtCore::new(
        &plan,
        buses,
        source,
        LatestTelemetry::default(),
        rt_ports,
        CoreOptions {
            daemon_epoch: 1,
            degraded: 0,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    // The client's claim key: every frame is signed and checked (issue 13 finding 2).
    let key = ClaimKey::from_words(1, 2);
    assert!(ipc.ownership.register_key(CLIENT, key));
    for i in 0..n {
        ipc.ownership.try_claim(i, CLIENT).unwrap();
    }
    let mut samples = Vec::with_capacity(cycles);
    let mut sequence = 0;
    let mut step = |core: &mut RtCore<_, _, _>, k: usize, timed: bool| {
        let mut f = SetpointFrame::new(CLIENT);
        sequence += 1;
        f.sequence = sequence;
        for i in 0..n {
            f.set(i, ActuatorSetpoint::force(50.0 + (k % 10) as f64));
        }
        f.sign(&key);
        writer.send(f).unwrap();
        let t0 = Instant::now();
        core.begin_cycle(clock::now_ns());
        let t1 = Instant::now();
        for e in &mut emulators {
            e.poll().unwrap();
        }
        let t2 = Instant::now();
        core.collect(t2);
        core.end_cycle();
        let t3 = Instant::now();
        if timed {
            samples.push(((t1 - t0) + (t3 - t2)).as_nanos() as u64);
        }
    };
    for k in 0..100 {
        step(&mut core, k, false);
    }
    ipc.commands
        .send(RtCommand::Enable {
            request_id: 1,
            actuators: ActuatorMask::first(n),
        })
        .unwrap();
    for k in 0..200 {
        step(&mut core, k, false);
    }
    let enabled = core
        .telemetry()
        .latest
        .active()
        .iter()
        .filter(|a| a.state == 3)
        .count();
    assert_eq!(enabled, n, "every actuator enabled before measuring");
    for k in 0..cycles {
        step(&mut core, k, true);
    }
    percentiles(
        &format!("cycle compute, {n} actuators ({} buses)", plan.buses.len()),
        &mut samples,
    );
}

fn wake_latency(cycles: usize) {
    let period = 1_000_000u64;
    let mut next = clock::now_ns() + period;
    let mut samples = Vec::with_capacity(cycles);
    for _ in 0..cycles {
        clock::sleep_until_ns(next);
        samples.push(clock::now_ns().saturating_sub(next));
        next += period;
    }
    percentiles("wake-up latency at 1 kHz", &mut samples);
}

fn main() {
    // `cargo test --benches` passes --bench too; a quick run is enough there.
    let quick = std::env::args().any(|a| a == "--test");
    let cycles = if quick { 200 } else { 5000 };
    // SCHED_FIFO 80 if the privileges allow (as the daemon's RT thread), else as is.
    let rt = sead::os::rt::bring_up_rt_thread(80, None, false, false)
        .map(|b| b.degraded)
        .unwrap_or(u32::MAX);
    let fifo = rt & sea_protocol::shm::telemetry::DegradedFlags::NO_REALTIME_PRIORITY == 0;
    println!(
        "sead cycle benchmark ({}; shared machine)",
        if fifo {
            "SCHED_FIFO 80"
        } else {
            "SCHED_OTHER: no RT privileges"
        }
    );
    for n in [1, 12, 64] {
        compute(n, cycles);
    }
    wake_latency(if quick { 200 } else { 5000 });
}
