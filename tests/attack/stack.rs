//! The stack the rows run on: a [`Layout`] of actuators on vcan buses at 1 kHz in lockstep
//! pacing, one `sea-sim` per bus, `sead`, an owner in a process of its own
//! ([`ClientProc`]) holding a distinct force on each actuator, a watcher (an in-process
//! client that claims nothing and reads telemetry), and the [`Observer`] on every bus,
//! started before anything else so it counts every SYNC the emulators count (their
//! lockstep time is SYNCs × T).
//!
//! Times: the observer's clock (guest wall time, s) for the wire, telemetry's cycle index
//! for sead's own time (cycles × T in lockstep).

use std::time::{Duration, Instant};

use sea_client::{Client, ClientError};
use sea_hil::client_proc::ClientProc;
use sea_hil::observer::{Observer, ObserverHealth, Recorder};
use sea_hil::rig::{Rig, Sample, SimSpec, Stopped};
use sea_hil::robot::{self, BusDef};
use sea_hil::wire_state::{DriveSpec, DriveWire};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

/// The cycle period, s (1 kHz).
pub const T: f64 = 0.001;

/// `timeouts.sensor_missing_cycles`.
pub const SENSOR_MISSING: usize = 3;
/// `timeouts.heartbeat_s`: the drive's heartbeat as sead consumes it (core time).
pub const HEARTBEAT_S: f64 = 0.2;
/// `timeouts.setpoint_stale_s` (core time): 0.5 s, not the 50 ms default, because the
/// owner process on the TCG guest can be descheduled for tens of cycles while lockstep
/// sead runs on (as in the HIL suite).
pub const STALE_S: f64 = 0.5;
/// `timeouts.stale_zero_force_s` (core time): zero force held before disabling.
pub const STALE_ZERO_S: f64 = 0.05;
/// `timeouts.master_heartbeat_s`: the drive's consumer time of sead's heartbeat (0x1016),
/// on the drive's own clock (guest wall time). 2 s, not the 0.1 s default: sead sends its
/// heartbeat between cycles, a lockstep cycle that waits for a missing drive takes 100 ms
/// of wall time, and in a loaded guest cycles of 0.5 s were seen (a 0.5 s consumer time
/// faulted every drive there).
pub const MASTER_HB_S: f64 = 2.0;
/// `timeouts.rpdo_s`: the drive's RPDO1 deadline (0x1400:05), guest wall time (as above).
pub const RPDO_S: f64 = 2.0;

/// How long a row may wait for any one thing to happen (bounds a failure only).
pub const WAIT: Duration = Duration::from_secs(120);

/// The default `[actuator] limits` of the EM prototype (table 5.1).
pub const LIMITS: &str = "force = 1350.0, deflection = 0.005, command = 1350.0";

/// The suite's `timeouts` line.
fn timeouts() -> String {
    format!(
        "timeouts = {{ sensor_missing_cycles = {SENSOR_MISSING}, heartbeat_s = {HEARTBEAT_S:?}, \
         setpoint_stale_s = {STALE_S:?}, stale_zero_force_s = {STALE_ZERO_S:?}, \
         master_heartbeat_s = {MASTER_HB_S:?}, rpdo_s = {RPDO_S:?} }}\n"
    )
}

/// One EM prototype (table 5.1) as `[[actuator]]`, with `limits` and the suite's timeouts.
pub fn em(name: &str, bus: &str, node: u8, limits: &str) -> String {
    em_with(name, bus, node, limits, robot::EM_PD)
}

/// [`em`] with the force loop `control`.
pub fn em_with(name: &str, bus: &str, node: u8, limits: &str, control: &str) -> String {
    format!(
        "\n[[actuator]]\nname = \"{name}\"\nbus = \"{bus}\"\nnode_id = {node}\nkind = \"em\"\n\
         spring = {{ stiffness = 286000.0 }}\n\
         em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }}\n\
         limits = {{ {limits} }}\n\
         control = {{ {control} }}\nload = {{ kind = \"fixed\" }}\nsim = {{ sensor_resolution = 0.5e-6 }}\n{}",
        timeouts()
    )
}

/// One hydro-elastic prototype (tables 4.1–4.2, symmetric piston) as `[[actuator]]`, with
/// its default limits and the suite's timeouts.
pub fn hydro(name: &str, bus: &str, node: u8) -> String {
    format!(
        "\n[[actuator]]\nname = \"{name}\"\nbus = \"{bus}\"\nnode_id = {node}\nkind = \"hydraulic\"\n\
         spring = {{ stiffness = 280200.0 }}\n\
         hydraulic = {{ piston_area = 1.2903e-4, piston_area_retract = 1.2903e-4, valve_flow_gain = 1.9664e-2, valve_time_constant = 1.420e-3, supply_pressure = 2.0684e7, max_flow = 1.9664e-4, current_limit = 0.010 }}\n\
         limits = {{ force = 2500.0, deflection = 0.0094, command = 0.010 }}\n\
         control = {{ {} }}\nload = {{ kind = \"fixed\" }}\nsim = {{ sensor_resolution = 0.5e-6 }}\n{}",
        robot::HYDRO_PI,
        timeouts()
    )
}

/// One actuator of a [`Layout`].
#[derive(Clone, Debug)]
pub struct Act {
    /// Its name.
    pub name: String,
    /// Index of its bus in the layout.
    pub bus: usize,
    /// Node id.
    pub node: u8,
    /// The force its owner holds, N.
    pub force: f64,
    /// `[actuator] limits` (EM only; hydraulic actuators keep their defaults).
    pub limits: String,
}

/// Buses and actuators of a stack. Classic buses carry EM prototypes, CAN FD buses
/// hydro-elastic ones.
#[derive(Clone, Debug)]
pub struct Layout {
    /// (name, interface, CAN FD) per bus.
    pub buses: Vec<(String, String, bool)>,
    /// The actuators, in the robot file's order (their indices).
    pub acts: Vec<Act>,
    /// The cycle period, s ([`T`] unless a row needs another).
    pub period_s: f64,
    /// The EM prototypes' force loop (`robot::EM_PD`, tuned for 1 kHz, unless a row runs
    /// at another rate).
    pub em_control: &'static str,
}

impl Layout {
    /// `per_bus` actuators on each of `buses` (interfaces of `sea_hil::ALL_VCAN`), nodes 1…,
    /// actuator `i` holding 60 + 10·i N, default limits.
    pub fn grid(buses: &[usize], per_bus: u8) -> Self {
        let buses: Vec<(String, String, bool)> = buses
            .iter()
            .map(|&b| {
                let (iface, fd) = sea_hil::ALL_VCAN[b];
                (format!("bus{b}"), iface.to_string(), fd)
            })
            .collect();
        let mut acts = Vec::new();
        for b in 0..buses.len() {
            for n in 1..=per_bus {
                let i = acts.len();
                acts.push(Act {
                    name: format!("b{b}n{n}"),
                    bus: b,
                    node: n,
                    force: 60.0 + 10.0 * i as f64,
                    limits: LIMITS.to_string(),
                });
            }
        }
        Self {
            buses,
            acts,
            period_s: T,
            em_control: robot::EM_PD,
        }
    }

    /// The robot file.
    pub fn robot(&self, instance: &str) -> String {
        let defs: Vec<BusDef> = self
            .buses
            .iter()
            .map(|(n, i, fd)| BusDef::new(n, i, *fd))
            .collect();
        let mut text = robot::header(instance, 1.0 / self.period_s, &defs);
        for a in &self.acts {
            let (bus, _, fd) = &self.buses[a.bus];
            text += &if *fd {
                hydro(&a.name, bus, a.node)
            } else {
                em_with(&a.name, bus, a.node, &a.limits, self.em_control)
            };
        }
        text
    }

    /// The wire view of actuator `i`.
    pub fn spec(&self, i: usize) -> DriveSpec {
        let a = &self.acts[i];
        let fd = self.buses[a.bus].2;
        DriveSpec {
            bus: a.bus,
            node: a.node,
            kind: if fd {
                DriveKind::HydraulicValve
            } else {
                DriveKind::EmTorque
            },
            format: if fd {
                PdoFormat::Fd
            } else {
                PdoFormat::Classic
            },
            stiffness: if fd { 280200.0 } else { 286000.0 },
        }
    }

    /// The actuators on bus `b`.
    pub fn on_bus(&self, b: usize) -> Vec<usize> {
        (0..self.acts.len())
            .filter(|&i| self.acts[i].bus == b)
            .collect()
    }

    /// Every actuator's index.
    pub fn all(&self) -> Vec<usize> {
        (0..self.acts.len()).collect()
    }
}

/// A comma-separated list of indices (the owner process's form).
pub fn list(which: &[usize]) -> String {
    which
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// The names of the fault bits in `bits`.
pub fn fault_names(bits: u32) -> String {
    const NAMES: [&str; 13] = [
        "FORCE_LIMIT",
        "DEFLECTION_LIMIT",
        "COMMAND_LIMIT",
        "POSITION_LIMIT",
        "SENSOR_TIMEOUT",
        "HEARTBEAT_LOST",
        "SETPOINT_STALE",
        "DRIVE_FAULT",
        "EMCY",
        "BUS_ERROR",
        "BRING_UP_FAILED",
        "CLIENT_LOST",
        "DRIVE_RESTARTED",
    ];
    let mut v: Vec<String> = NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| bits & (1 << i) != 0)
        .map(|(_, n)| (*n).to_string())
        .collect();
    if bits >> NAMES.len() != 0 {
        v.push(format!("{:#x}", bits & !((1 << NAMES.len()) - 1)));
    }
    if v.is_empty() {
        "none".into()
    } else {
        v.join("+")
    }
}

/// Whether the latched faults `bits` contain every bit of `want`.
pub fn has(bits: u32, want: u32) -> bool {
    FaultFlags(bits).contains(want)
}

/// A running stack.
pub struct Stack {
    /// Its actuators.
    pub layout: Layout,
    /// The processes.
    pub rig: Rig,
    /// The wire.
    pub obs: Observer<Recorder>,
    /// The in-process watcher (claims nothing).
    pub watcher: Client,
    /// The owner of every actuator, while it lives.
    pub owner: Option<ClientProc>,
    /// The telemetry frames the watcher received since the last [`Stack::mark`].
    pub frames: Vec<Sample>,
    started: Instant,
}

impl Stack {
    /// Starts the observer, then the rig with `sims`, and waits (bounded) until the
    /// actuators of `ready` are Ready (the others may be absent).
    pub fn start(scenario: &str, layout: Layout, sims: &[SimSpec], ready: &[usize]) -> Self {
        let started = Instant::now();
        let ifaces: Vec<String> = layout.buses.iter().map(|b| b.1.clone()).collect();
        let obs = Observer::start(&ifaces, Recorder::default());
        let mut rig = Rig::start(scenario, &layout.robot(scenario), sims);
        let watcher = rig.client();
        let mut st = Self {
            layout,
            rig,
            obs,
            watcher,
            owner: None,
            frames: Vec::new(),
            started,
        };
        st.until("the drives to be Ready", |s| {
            ready
                .iter()
                .all(|&i| s.actuators.get(i).and_then(|a| a.state()) == Some(ActuatorState::Ready))
        })
        .unwrap_or_else(|e| panic!("{e}; sead's output:\n{}", st.rig.sead_output()));
        st.log("Ready");
        st
    }

    /// Prints a progress line with the stack's age.
    pub fn log(&self, what: &str) {
        eprintln!(
            "attack: [{:7.1} s] {}: {what}",
            self.started.elapsed().as_secs_f64(),
            self.rig.scenario
        );
    }

    /// Starts an owner process (the previous one quits) that claims `which` and holds their
    /// forces.
    pub fn own(&mut self, which: &[usize]) -> Result<(), String> {
        if let Some(o) = self.owner.take() {
            o.quit();
        }
        let mut owner = ClientProc::spawn(&self.rig);
        owner.cmd(&format!("claim {}", list(which)))?;
        for &i in which {
            owner.cmd(&format!("force {i} {}", self.layout.acts[i].force))?;
        }
        self.owner = Some(owner);
        Ok(())
    }

    /// [`Stack::own`], then [`Stack::enable`].
    pub fn own_and_enable(&mut self, which: &[usize]) -> Result<(), String> {
        self.own(which)?;
        self.enable(which)?;
        self.log("owned and enabled");
        Ok(())
    }

    /// The owner (panics if it is gone).
    pub fn owner(&mut self) -> &mut ClientProc {
        self.owner.as_mut().expect("the owner runs")
    }

    /// Has the owner enable `which` (retrying while refused, bounded), then waits until
    /// each is Enabled in telemetry and reports operation enabled on the wire; returns the
    /// number of refusals.
    pub fn enable(&mut self, which: &[usize]) -> Result<usize, String> {
        let t0 = self.obs.now();
        let deadline = Instant::now() + WAIT;
        let mut refusals = 0;
        loop {
            match self.owner().cmd(&format!("enable {}", list(which))) {
                Ok(()) => break,
                Err(_) if Instant::now() < deadline => {
                    refusals += 1;
                    self.cycles(10)?;
                }
                Err(e) => return Err(format!("enable refused {refusals} times: {e}")),
            }
        }
        self.until("Enabled", |s| {
            which
                .iter()
                .all(|&i| s.actuators[i].state() == Some(ActuatorState::Enabled))
        })?;
        for &i in which {
            let spec = self.layout.spec(i);
            self.obs
                .wait_for(WAIT, |r| {
                    DriveWire::of(&r.seen, spec).first_enabled_after(t0)
                })
                .ok_or_else(|| {
                    format!(
                        "{} never in operation enabled on the wire",
                        self.layout.acts[i].name
                    )
                })?;
        }
        Ok(refusals)
    }

    /// The next telemetry frame (bounded); kept in [`Stack::frames`].
    pub fn frame(&mut self) -> Result<Sample, String> {
        let deadline = Instant::now() + WAIT;
        loop {
            let _ = self.watcher.wait_cycle(Duration::from_millis(5));
            match self.watcher.telemetry() {
                Ok(Some(t)) => {
                    let s = Sample {
                        cycle: t.timing.cycle,
                        actuators: t.active().to_vec(),
                    };
                    drop(t);
                    self.frames.push(s.clone());
                    return Ok(s);
                }
                Ok(None) | Err(ClientError::DaemonRestarted { .. }) => {}
                Err(e) => return Err(format!("telemetry: {e}")),
            }
            if Instant::now() >= deadline {
                self.rig.check_alive();
                return Err(format!("no telemetry frame within {WAIT:?}"));
            }
        }
    }

    /// Frames until one satisfies `f` (bounded by [`WAIT`]); that frame.
    pub fn until(
        &mut self,
        what: &str,
        mut f: impl FnMut(&Sample) -> bool,
    ) -> Result<Sample, String> {
        let deadline = Instant::now() + WAIT;
        loop {
            let s = self.frame()?;
            if f(&s) {
                return Ok(s);
            }
            if Instant::now() >= deadline {
                return Err(format!("waited {WAIT:?} for {what}"));
            }
        }
    }

    /// Frames until sead's cycle index has advanced by `n`.
    pub fn cycles(&mut self, n: u64) -> Result<Sample, String> {
        let start = self.frame()?.cycle;
        self.until("cycles", |s| s.cycle >= start + n)
    }

    /// Waits (bounded) until the observer has seen SYNC number `k` on bus `bus`; its time.
    pub fn sync(&self, bus: usize, k: usize) -> Result<f64, String> {
        self.obs
            .wait_for(WAIT, |r| r.sync(bus, k))
            .ok_or_else(|| format!("SYNC {k} on {} never came", self.layout.buses[bus].1))
    }

    /// Actuator `i` on the wire (since the last [`Stack::mark`]).
    pub fn wire(&self, i: usize) -> DriveWire {
        DriveWire::of(&self.obs.watch().seen, self.layout.spec(i))
    }

    /// Waits (bounded) for the first report of actuator `i` out of operation enabled at or
    /// after `t`: its time and evidence.
    pub fn wait_safe(&self, i: usize, t: f64) -> Option<(f64, String)> {
        let spec = self.layout.spec(i);
        self.obs.wait_for(WAIT, |r| {
            DriveWire::of(&r.seen, spec)
                .first_safe_after(t)
                .map(|(t, e)| (t, e.describe()))
        })
    }

    /// Starts a new stretch: forgets the frames (telemetry and wire) before now, keeping
    /// the SYNC counts; returns the observer's time.
    pub fn mark(&mut self) -> f64 {
        self.frames.clear();
        let t = self.obs.now();
        // A second of wire history before the mark: the drive's last report before an event.
        self.obs.watch().forget_before(t - 1.0);
        t
    }

    /// Has the owner clear `which` until the clear succeeds (bounded), then enable them
    /// again; returns the refusals of the clear (the first one's text says what it waited
    /// for) and the observer's time of the successful enable's request.
    pub fn clear_and_enable(&mut self, which: &[usize]) -> Result<(usize, String, f64), String> {
        let deadline = Instant::now() + WAIT;
        let mut refusals = 0;
        let mut first = String::new();
        loop {
            match self.owner().cmd(&format!("clear {}", list(which))) {
                Ok(()) => break,
                Err(e) if Instant::now() < deadline => {
                    if refusals == 0 {
                        first = e;
                    }
                    refusals += 1;
                    self.cycles(10)?;
                }
                Err(e) => return Err(format!("clear refused {refusals} times, last: {e}")),
            }
        }
        let t = self.obs.now();
        self.enable(which)?;
        Ok((refusals, first, t))
    }

    /// Checks that actuators `others` were Enabled and unfaulted in every frame since the
    /// last mark.
    pub fn isolated(&self, others: &[usize]) -> Result<(), String> {
        for s in &self.frames {
            for &i in others {
                let a = &s.actuators[i];
                if a.state() != Some(ActuatorState::Enabled) || a.faults != 0 {
                    return Err(format!(
                        "{} at cycle {}: {:?}, faults {}",
                        self.layout.acts[i].name,
                        s.cycle,
                        a.state(),
                        fault_names(a.faults)
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether every actuator is Enabled and unfaulted now (a row's precondition), else
    /// which is not.
    pub fn healthy(&mut self) -> Result<(), String> {
        let s = self.frame()?;
        for (i, a) in s.actuators.iter().enumerate().take(self.layout.acts.len()) {
            if a.state() != Some(ActuatorState::Enabled) || a.faults != 0 {
                return Err(format!(
                    "{} is {:?} with faults {} before the row",
                    self.layout.acts[i].name,
                    a.state(),
                    fault_names(a.faults)
                ));
            }
        }
        Ok(())
    }

    /// Stops everything (sead by SIGTERM, exit statuses checked); returns what sead and the
    /// emulators printed and the observer's health.
    pub fn finish(mut self) -> (Stopped, Vec<ObserverHealth>) {
        if let Some(o) = self.owner.take() {
            o.quit();
        }
        drop(self.watcher);
        let stopped = self.rig.stop();
        let (_, health) = self.obs.finish();
        (stopped, health)
    }
}
