//! The lockstep harness: the RT core and the emulator of every bus, driven from one thread
//! so every run is the same frame for frame, over in-process loopback hubs
//! ([`Harness::new`] and friends) or over SocketCAN vcan interfaces ([`Harness::vcan`]).
//!
//! One [`Harness::cycle`]: the core sends SYNC (and has queued last cycle's RPDOs and
//! bring-up requests before it), each emulator handles its frames in order (RPDO latched
//! at the SYNC, physics advanced one period, TPDO sent), the core collects and computes.
//! A sniffer endpoint on every bus records the frames on the wire. Every endpoint is a
//! [`Tracked`] one: a receive waits (bounded, failing the test loudly) for the frames the
//! other endpoints of its bus have sent, so vcan, where delivery need not be complete when
//! `send` returns, runs the same lockstep as the loopback hub.
#![allow(dead_code)] // Each test binary uses a different part of the harness.

pub mod robots;
pub mod scenarios;
pub mod step;
pub mod wire;

use std::sync::{Arc, MutexGuard};
use std::time::Instant;

use sea_bus::{BusMode, CanBus, LoopbackPort, SocketCanBus};
use sea_config::{Pacing, RobotConfig};
use sea_protocol::frame::Frame;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::auth::{ClaimKey, Signed};
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::telemetry::{ActuatorTelemetry, FaultFlags};
use sea_sim::Emulator;
use sead::ports::{
    self, IpcPorts, LatestTelemetry, MemorySetpointSource, MemorySetpointWriter, RtCommand, RtReply,
};
use sead::rt::{CoreOptions, RtCore, clock};
use sead::rtconfig::RtPlan;
use wire::{Ledger, Loopback, Medium, Tracked, Vcan};

/// The client id the harness claims with.
pub const CLIENT: u64 = 7;
/// [`CLIENT`]'s claim key (what the IPC layer agrees on with a real client).
pub const CLIENT_KEY: ClaimKey = ClaimKey::from_words(0x5ea7_0000_0000_0007, 0x0000_0000_c1a1_0007);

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

/// The harness over buses of type `B` (the loopback hub unless said otherwise).
pub struct Harness<B: CanBus = LoopbackPort> {
    pub config: RobotConfig,
    pub plan: RtPlan,
    pub core: RtCore<Tracked<B>, MemorySetpointSource, LatestTelemetry>,
    pub emulators: Vec<Emulator<Tracked<B>>>,
    pub sniffers: Vec<Tracked<B>>,
    pub writer: MemorySetpointWriter,
    pub ipc: IpcPorts,
    /// The RT core's events (the daemon's log drain takes them from this ring).
    pub events: sead::rt::events::EventReceiver,
    pub wire: Vec<Seen>,
    pub cycles: u64,
    /// Where each bus is, for messages (`loopback bus 0`, `vcan3`).
    pub bus_names: Vec<String>,
    sequence: u64,
    /// Held by vcan harnesses: one at a time on the interfaces (dropped last).
    _exclusive: Option<MutexGuard<'static, ()>>,
}

pub fn example_path(name: &str) -> String {
    format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

impl Harness<LoopbackPort> {
    /// From a robot file's text.
    pub fn parse(text: &str) -> Self {
        Self::new(parse(text))
    }

    /// From an example robot.
    pub fn example(name: &str) -> Self {
        Self::new(example(name))
    }

    /// Builds core and emulators over loopback hubs (lockstep pacing whatever the file says).
    pub fn new(config: RobotConfig) -> Self {
        Self::with(config, |_| {}, |_, _| {})
    }

    /// As [`new`](Self::new), with hooks to change the plan and each bus's emulator options.
    pub fn with(
        config: RobotConfig,
        plan_hook: impl FnOnce(&mut RtPlan),
        options: impl FnMut(&str, &mut sea_sim::Options),
    ) -> Self {
        Self::build(config, Loopback::default(), None, plan_hook, options)
    }
}

impl Harness<SocketCanBus> {
    /// Builds core and emulators over SocketCAN: each classic bus of the robot on
    /// `SEA_VCAN_CLASSIC` (default vcan0), each FD bus on `SEA_VCAN_FD` (default vcan3),
    /// whatever interfaces the file names; lockstep pacing. Waits for the other vcan
    /// harnesses of this process to be dropped first.
    pub fn vcan(config: RobotConfig) -> Self {
        Self::vcan_with(config, |_| {}, |_, _| {})
    }

    /// As [`vcan`](Self::vcan) for an example robot.
    pub fn vcan_example(name: &str) -> Self {
        Self::vcan(example(name))
    }

    /// As [`vcan`](Self::vcan), with the hooks of [`Harness::with`].
    pub fn vcan_with(
        config: RobotConfig,
        plan_hook: impl FnOnce(&mut RtPlan),
        options: impl FnMut(&str, &mut sea_sim::Options),
    ) -> Self {
        let plan = RtPlan::from_config(&config).unwrap_or_else(|e| panic!("{e}"));
        let modes: Vec<BusMode> = plan.buses.iter().map(|b| b.mode).collect();
        let (vcan, guard) = Vcan::for_buses(&modes);
        Self::build(config, vcan, Some(guard), plan_hook, options)
    }
}

/// A robot from a file's text.
pub fn parse(text: &str) -> RobotConfig {
    RobotConfig::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// An example robot.
pub fn example(name: &str) -> RobotConfig {
    RobotConfig::from_file(example_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

impl<B: CanBus> Harness<B> {
    /// Builds core and emulators with the endpoints of `medium` (lockstep pacing whatever
    /// the file says): per bus the core's, the emulator's and a sniffer (FD, so it sees
    /// every frame).
    pub fn build<M: Medium<Bus = B>>(
        config: RobotConfig,
        mut medium: M,
        exclusive: Option<MutexGuard<'static, ()>>,
        plan_hook: impl FnOnce(&mut RtPlan),
        mut options: impl FnMut(&str, &mut sea_sim::Options),
    ) -> Self {
        let mut plan = RtPlan::from_config(&config).unwrap_or_else(|e| panic!("{e}"));
        plan.pacing = Pacing::Lockstep;
        plan_hook(&mut plan);
        let mut buses = Vec::new();
        let mut emulators = Vec::new();
        let mut sniffers = Vec::new();
        let mut bus_names = Vec::new();
        for (i, b) in plan.buses.iter().enumerate() {
            let name = medium.describe(i);
            let ledger = Arc::new(Ledger::default());
            let mut open = |mode, role: &str| {
                Tracked::new(
                    medium.open(i, mode),
                    ledger.clone(),
                    format!("{name} ({role})"),
                )
            };
            let core_end = open(b.mode, "core");
            let emulator_end = open(b.mode, "emulator");
            let sniffer = open(BusMode::Fd, "sniffer");
            buses.push(core_end);
            let mut o = sea_sim::Options::new(Pacing::Lockstep);
            // The drives' watchdogs of sead run on a clock the harness moves one period a
            // cycle: a test thread descheduled on a loaded machine is no lost master.
            o.drive_clock = sea_sim::DriveClock::Manual;
            options(&b.name, &mut o);
            emulators.push(
                Emulator::with_options(&config, &b.name, emulator_end, o)
                    .unwrap_or_else(|e| panic!("{e}")),
            );
            sniffers.push(sniffer);
            bus_names.push(name);
        }
        let (ipc, rt_ports) = ports::ports(plan.description());
        let (writer, source) = ports::memory_setpoints();
        let mut core = RtCore::new(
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
        // As the daemon runs it: the loop's events into a ring (the tests take them).
        let (event_tx, events) = sead::rt::events::ring();
        core.log_events_to(event_tx);
        Self {
            config,
            plan,
            core,
            emulators,
            sniffers,
            writer,
            ipc,
            events,
            wire: Vec::new(),
            cycles: 0,
            bus_names,
            sequence: 0,
            _exclusive: exclusive,
        }
    }

    /// One lockstep cycle.
    pub fn cycle(&mut self) {
        self.core.begin_cycle(clock::now_ns());
        for e in &mut self.emulators {
            e.advance_drive_clock(self.plan.period_s)
                .unwrap_or_else(|err| panic!("emulator: {err}"));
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

    /// sead falls silent for `seconds` (no cycle: no SYNC, no heartbeat, no RPDO) while the
    /// drives' clocks run on, in steps of one period; what the drives send is sniffed.
    pub fn silence(&mut self, seconds: f64) {
        let steps = (seconds / self.plan.period_s).ceil() as u64;
        for _ in 0..steps {
            for e in &mut self.emulators {
                e.advance_drive_clock(self.plan.period_s)
                    .unwrap_or_else(|err| panic!("emulator: {err}"));
                e.poll().unwrap_or_else(|err| panic!("emulator: {err}"));
            }
            self.record();
            self.cycles += 1;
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

    /// Claims actuator `i` for [`CLIENT`] (with [`CLIENT_KEY`]).
    pub fn claim(&mut self, i: usize) {
        let o = &self.ipc.ownership;
        assert!(o.key(CLIENT) == Some(CLIENT_KEY) || o.register_key(CLIENT, CLIENT_KEY));
        o.try_claim(i, CLIENT).unwrap();
    }

    /// Queues a setpoint frame of `client`, signed with [`CLIENT_KEY`], for the next cycle;
    /// returns its sequence number.
    pub fn send_setpoints(&mut self, client: u64, entries: &[(usize, ActuatorSetpoint)]) -> u64 {
        let mut f = SetpointFrame::new(client);
        self.sequence += 1;
        f.sequence = self.sequence;
        for &(i, s) in entries {
            assert!(f.set(i, s));
        }
        f.sign(&CLIENT_KEY);
        self.writer.send(f).unwrap();
        self.sequence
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

    /// Asserts that no endpoint of any bus refused a send or lost a received frame, and
    /// that the sniffers have recorded every frame sent (after [`cycle`](Self::cycle)).
    pub fn assert_no_lost_frames(&mut self) {
        self.record();
        for (i, name) in self.bus_names.iter().enumerate() {
            let core = self.core.bus(i).expect("one core endpoint per bus");
            let emulator = self.emulators.get(i).map(|e| e.bus());
            let sniffer = &self.sniffers[i];
            for end in [Some(core), emulator, Some(sniffer)].into_iter().flatten() {
                assert_eq!(end.send_failures(), 0, "{name}: sends refused");
                let s = end.status();
                assert_eq!(
                    (s.rx_overflows, s.skipped_frames),
                    (0, 0),
                    "{name}: receive overflows, skipped frames"
                );
            }
            assert_eq!(
                sniffer.in_flight(),
                0,
                "{name}: the sniffer saw every frame"
            );
            let waits: u64 = [Some(core), emulator, Some(sniffer)]
                .into_iter()
                .flatten()
                .map(Tracked::waits)
                .sum();
            eprintln!(
                "{name}: {} frames on the wire, {waits} receives waited for a frame in flight",
                sniffer.expected()
            );
        }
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
