//! `sead --sim`: the same daemon with only the I/O edge swapped. Every bus of the robot file
//! becomes an in-process loopback hub with the emulated drives of `sea-sim` on it (each
//! emulator on its own thread); the RT core gets one port per hub, exactly as it would get a
//! SocketCAN endpoint per interface.
//!
//! Also here: [`StatusTelemetry`], a lock-free [`TelemetrySink`] that keeps the few numbers
//! the periodic status line prints, for runs without the IPC layer.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use sea_bus::{LoopbackHub, LoopbackPort};
use sea_config::RobotConfig;
use sea_protocol::shm::MAX_ACTUATORS;
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_sim::{Emulator, EmulatorError, Running};

use crate::ports::TelemetrySink;
use crate::rtconfig::RtPlan;

/// The emulated buses of a `--sim` run.
pub struct SimBuses {
    /// The RT core's endpoints, one per bus of the plan, in order.
    pub ports: Vec<LoopbackPort>,
    /// The emulators, running.
    pub emulators: Vec<Running<LoopbackPort>>,
}

/// Starts one emulator per bus of `plan` (paced like the plan: realtime or lockstep).
///
/// The emulated drives must answer each SYNC inside the sync window, as real drives do. Where
/// the RT thread gets SCHED_FIFO, the emulator threads get it one priority below, so ordinary
/// load on the machine cannot delay them past the window (without it, `sead --sim` on a busy
/// 2-core machine latched sensor timeouts within seconds). Without the privilege they stay
/// ordinary threads: the RT thread is then not real-time either, and the daemon already
/// reports that as degraded.
pub fn start(config: &RobotConfig, plan: &RtPlan) -> Result<SimBuses, EmulatorError> {
    let mut ports = Vec::with_capacity(plan.buses.len());
    let mut emulators = Vec::with_capacity(plan.buses.len());
    for bus in &plan.buses {
        let hub = LoopbackHub::default();
        ports.push(hub.port(bus.mode));
        let emulator = Emulator::new(config, &bus.name, hub.port(bus.mode), plan.pacing)?;
        let running = emulator.spawn();
        if plan.pacing == sea_config::Pacing::Realtime && plan.priority > 1 {
            let priority = plan.priority - 1;
            running.with(move |_| {
                // Unprivileged: stays SCHED_OTHER (see above); nothing to report twice.
                let _ = crate::os::rt::set_fifo(priority);
            });
        }
        emulators.push(running);
    }
    Ok(SimBuses { ports, emulators })
}

impl SimBuses {
    /// Stops the emulators; returns how many ended with a bus error.
    pub fn stop(self) -> usize {
        self.emulators
            .into_iter()
            .map(Running::stop)
            .filter(Result::is_err)
            .count()
    }
}

/// The numbers of the status line, written by the RT thread with relaxed atomic stores.
#[derive(Debug)]
pub struct StatusView {
    cycle: AtomicU64,
    overruns: AtomicU64,
    wake_latency_max_ns: AtomicU64,
    compute_max_ns: AtomicU64,
    count: AtomicU64,
    /// Per actuator: state (bits 0–7), faults (bits 32–63).
    state_faults: [AtomicU64; MAX_ACTUATORS],
    /// Per actuator: measured force, f64 bits.
    force: [AtomicU64; MAX_ACTUATORS],
}

/// A [`TelemetrySink`] that keeps a [`StatusView`] (no allocation, no locks).
pub struct StatusTelemetry {
    view: Arc<StatusView>,
}

/// A status sink and the view the status thread reads.
pub fn status_telemetry() -> (StatusTelemetry, Arc<StatusView>) {
    let view = Arc::new(StatusView {
        cycle: AtomicU64::new(0),
        overruns: AtomicU64::new(0),
        wake_latency_max_ns: AtomicU64::new(0),
        compute_max_ns: AtomicU64::new(0),
        count: AtomicU64::new(0),
        state_faults: std::array::from_fn(|_| AtomicU64::new(0)),
        force: std::array::from_fn(|_| AtomicU64::new(0)),
    });
    (
        StatusTelemetry {
            view: Arc::clone(&view),
        },
        view,
    )
}

impl TelemetrySink for StatusTelemetry {
    fn publish(&mut self, frame: &TelemetryFrame) {
        let v = &*self.view;
        v.cycle.store(frame.timing.cycle, Ordering::Relaxed);
        v.overruns.store(frame.timing.overruns, Ordering::Relaxed);
        v.wake_latency_max_ns
            .store(frame.timing.wake_latency_max_ns, Ordering::Relaxed);
        v.compute_max_ns
            .store(frame.timing.compute_max_ns, Ordering::Relaxed);
        let active = frame.active();
        v.count.store(active.len() as u64, Ordering::Relaxed);
        for ((a, sf), f) in active.iter().zip(&v.state_faults).zip(&v.force) {
            sf.store(
                u64::from(a.state) | (u64::from(a.faults) << 32),
                Ordering::Relaxed,
            );
            f.store(a.measured_force.to_bits(), Ordering::Relaxed);
        }
    }

    fn notify_cycle(&mut self) {}
}

impl StatusView {
    /// One status line: cycle, timing maxima, and per actuator state, faults and force.
    pub fn line(&self, names: &[String]) -> String {
        let states = ["off", "bringing-up", "ready", "enabled", "fault"];
        let n = self.count.load(Ordering::Relaxed) as usize;
        let mut line = format!(
            "cycle {} overruns {} wake max {:.0} µs compute max {:.0} µs",
            self.cycle.load(Ordering::Relaxed),
            self.overruns.load(Ordering::Relaxed),
            self.wake_latency_max_ns.load(Ordering::Relaxed) as f64 * 1e-3,
            self.compute_max_ns.load(Ordering::Relaxed) as f64 * 1e-3,
        );
        for (i, name) in names.iter().enumerate().take(n) {
            let sf = self.state_faults[i].load(Ordering::Relaxed);
            let state = states.get((sf & 0xFF) as usize).copied().unwrap_or("?");
            let faults = sf >> 32;
            let force = f64::from_bits(self.force[i].load(Ordering::Relaxed));
            line.push_str(&format!(" | {name}: {state}"));
            if faults != 0 {
                line.push_str(&format!(" faults {faults:#x}"));
            }
            line.push_str(&format!(" {force:.1} N"));
        }
        line
    }
}

/// Two telemetry sinks fed the same frames (the IPC publisher and the status view).
pub struct BothSinks<A, B>(pub A, pub B);

impl<A: TelemetrySink, B: TelemetrySink> TelemetrySink for BothSinks<A, B> {
    fn publish(&mut self, frame: &TelemetryFrame) {
        self.0.publish(frame);
        self.1.publish(frame);
    }

    fn notify_cycle(&mut self) {
        self.0.notify_cycle();
        self.1.notify_cycle();
    }
}
