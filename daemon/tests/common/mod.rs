//! The in-process, lockstep harness: the RT core and the emulator of every bus on loopback
//! hubs, driven from one thread so every run is the same frame for frame.
//!
//! One [`Harness::cycle`]: the core sends SYNC (and has queued last cycle's RPDOs and
//! bring-up requests before it), each emulator handles its frames in order (RPDO latched
//! at the SYNC, physics advanced one period, TPDO sent), the core collects and computes.
//! A sniffer port on every hub records the frames on the wire.
#![allow(dead_code)] // Each test binary uses a different part of the harness.

use std::time::Instant;

use sea_bus::{BusMode, CanBus, LoopbackHub, LoopbackPort};
use sea_config::{Pacing, RobotConfig};
use sea_protocol::frame::Frame;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::telemetry::{ActuatorTelemetry, FaultFlags};
use sea_sim::Emulator;
use sead::ports::{
    self, IpcPorts, LatestTelemetry, MemorySetpointSource, MemorySetpointWriter, RtCommand, RtReply,
};
use sead::rt::{CoreOptions, RtCore, clock};
use sead::rtconfig::RtPlan;

/// The client id the harness claims with.
pub const CLIENT: u64 = 7;

/// One frame seen on the wire: cycle, bus index, frame.
#[derive(Clone, Copy, Debug)]
pub struct Seen {
    /// The cycle (0-based) in which it was sent.
    pub cycle: u64,
    /// Which bus.
    pub bus: usize,
    /// The frame.
    pub frame: Frame,
}

/// The harness.
pub struct Harness {
    pub config: RobotConfig,
    pub plan: RtPlan,
    pub core: RtCore<LoopbackPort, MemorySetpointSource, LatestTelemetry>,
    pub emulators: Vec<Emulator<LoopbackPort>>,
    pub sniffers: Vec<LoopbackPort>,
    pub writer: MemorySetpointWriter,
    pub ipc: IpcPorts,
    pub wire: Vec<Seen>,
    pub cycles: u64,
    sequence: u64,
}

pub fn example_path(name: &str) -> String {
    format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

impl Harness {
    /// From a robot file's text.
    pub fn parse(text: &str) -> Self {
        let config = RobotConfig::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}"));
        Self::new(config)
    }

    /// From an example robot.
    pub fn example(name: &str) -> Self {
        let config = RobotConfig::from_file(example_path(name)).unwrap_or_else(|e| panic!("{e}"));
        Self::new(config)
    }

    /// Builds core and emulators over loopback hubs (lockstep pacing whatever the file says).
    pub fn new(config: RobotConfig) -> Self {
        Self::with(config, |_| {}, |_, _| {})
    }

    /// As [`new`](Self::new), with hooks to change the plan and each bus's emulator options.
    pub fn with(
        config: RobotConfig,
        plan_hook: impl FnOnce(&mut RtPlan),
        mut options: impl FnMut(&str, &mut sea_sim::Options),
    ) -> Self {
        let mut plan = RtPlan::from_config(&config).unwrap_or_else(|e| panic!("{e}"));
        plan.pacing = Pacing::Lockstep;
        plan_hook(&mut plan);
        let mut buses = Vec::new();
        let mut emulators = Vec::new();
        let mut sniffers = Vec::new();
        for b in &plan.buses {
            let hub = LoopbackHub::default();
            buses.push(hub.port(b.mode));
            let mut o = sea_sim::Options::new(Pacing::Lockstep);
            options(&b.name, &mut o);
            emulators.push(
                Emulator::with_options(&config, &b.name, hub.port(b.mode), o)
                    .unwrap_or_else(|e| panic!("{e}")),
            );
            sniffers.push(hub.port(BusMode::Fd));
        }
        let (ipc, rt_ports) = ports::ports(plan.description());
        let (writer, source) = ports::memory_setpoints();
        let core = RtCore::new(
            &plan,
            buses,
            source,
            LatestTelemetry::default(),
            rt_ports,
            CoreOptions {
                daemon_epoch: 42,
                degraded: 0,
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        Self {
            config,
            plan,
            core,
            emulators,
            sniffers,
            writer,
            ipc,
            wire: Vec::new(),
            cycles: 0,
            sequence: 0,
        }
    }

    /// One lockstep cycle.
    pub fn cycle(&mut self) {
        self.core.begin_cycle(clock::now_ns());
        for e in &mut self.emulators {
            e.poll().unwrap_or_else(|err| panic!("emulator: {err}"));
        }
        self.core.collect(Instant::now());
        self.core.end_cycle();
        self.record();
        self.cycles += 1;
    }

    fn record(&mut self) {
        for (bus, s) in self.sniffers.iter_mut().enumerate() {
            while let Ok(frame) = s.try_recv() {
                self.wire.push(Seen {
                    cycle: self.cycles,
                    bus,
                    frame,
                });
            }
        }
    }

    /// `n` cycles.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.cycle();
        }
    }

    /// Cycles until `done` holds (at most `max`); returns the cycles taken.
    pub fn run_until(&mut self, max: u64, mut done: impl FnMut(&Self) -> bool) -> u64 {
        for n in 0..max {
            if done(self) {
                return n;
            }
            self.cycle();
        }
        panic!("condition not reached in {max} cycles");
    }

    /// Runs until every drive is brought up (Ready).
    pub fn bring_up(&mut self) -> u64 {
        let n = self.plan.actuators.len();
        self.run_until(2000, |h| {
            (0..n).all(|i| h.core.supervisor_state(i) == Some(sea_control::State::Ready))
        })
    }

    /// Telemetry of actuator `i` as last published.
    pub fn tele(&self, i: usize) -> ActuatorTelemetry {
        self.core.telemetry().latest.actuators[i]
    }

    /// The latched fault flags of actuator `i`.
    pub fn faults(&self, i: usize) -> FaultFlags {
        FaultFlags(self.tele(i).faults)
    }

    /// Claims actuator `i` for [`CLIENT`].
    pub fn claim(&mut self, i: usize) {
        self.ipc.ownership.try_claim(i, CLIENT).unwrap();
    }

    /// Queues a setpoint frame of `client` for the next cycle.
    pub fn send_setpoints(&mut self, client: u64, entries: &[(usize, ActuatorSetpoint)]) {
        let mut f = SetpointFrame::new(client);
        self.sequence += 1;
        f.sequence = self.sequence;
        for &(i, s) in entries {
            assert!(f.set(i, s));
        }
        self.writer.send(f).unwrap();
    }

    /// Queues a raw setpoint frame.
    pub fn send_frame(&mut self, frame: SetpointFrame) {
        self.writer.send(frame).unwrap();
    }

    /// Sends `command`, runs one cycle, returns the reply.
    pub fn command(&mut self, command: RtCommand) -> RtReply {
        self.ipc.commands.send(command).unwrap();
        self.cycle();
        self.ipc
            .replies
            .recv()
            .expect("one reply per command, in the same cycle")
    }

    /// Claims, sends a zero force and enables actuator `i` (asserting it worked).
    pub fn enable(&mut self, i: usize) {
        self.claim(i);
        self.send_setpoints(CLIENT, &[(i, ActuatorSetpoint::force(0.0))]);
        self.cycle();
        self.send_setpoints(CLIENT, &[(i, ActuatorSetpoint::force(0.0))]);
        let reply = self.command(RtCommand::Enable {
            request_id: 1,
            actuators: ActuatorMask::single(i).unwrap(),
        });
        assert_eq!(reply, RtReply::Done { request_id: 1 }, "enable {i}");
    }

    /// Frames on bus `bus` sent from cycle `from` on.
    pub fn frames_since(&self, bus: usize, from: u64) -> Vec<Frame> {
        self.wire
            .iter()
            .filter(|s| s.bus == bus && s.cycle >= from)
            .map(|s| s.frame)
            .collect()
    }
}

/// The refusal of `reply`, if it was refused.
pub fn refused(reply: RtReply) -> Option<ControlResult> {
    match reply {
        RtReply::Refused { result, .. } => Some(result),
        RtReply::Done { .. } => None,
    }
}
