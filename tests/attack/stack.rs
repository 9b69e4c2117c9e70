//! The stack one row runs on: three EM prototypes — `a` (the target, node 1 of vcan0), `b`
//! (node 2 of vcan0: same bus) and `c` (node 1 of vcan1: another bus) — at 1 kHz in lockstep
//! pacing, one `sea-sim` per bus, `sead`, an owner in a process of its own
//! ([`ClientProc`]) holding a distinct force on each, a watcher (an in-process client that
//! claims nothing and reads telemetry), and the [`Observer`] on both interfaces, started
//! before anything else so it counts every SYNC the emulators count (their lockstep time
//! is SYNCs × T).
//!
//! Times: the observer's clock (guest wall time, s) for the wire, telemetry's cycle index
//! for sead's own time (cycles × T in lockstep).

use std::time::{Duration, Instant};

use sea_client::{Client, ClientError};
use sea_hil::client_proc::ClientProc;
use sea_hil::observer::{ObserverHealth, Observer, Recorder};
use sea_hil::rig::{Rig, Sample, SimSpec, Stopped};
use sea_hil::robot::{self, BusDef};
use sea_hil::wire_state::{DriveSpec, DriveWire};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

/// The cycle period, s (1 kHz).
pub const T: f64 = 0.001;
/// The interfaces of the two buses.
pub const IFACES: [&str; 2] = ["vcan0", "vcan1"];
/// The buses' names in the robot file.
pub const BUSES: [&str; 2] = ["bus0", "bus1"];
/// The actuators: (name, bus index, node).
pub const ACTUATORS: [(&str, usize, u8); 3] = [("a", 0, 1), ("b", 0, 2), ("c", 1, 1)];
/// The target of a row.
pub const A: usize = 0;
/// The force each actuator holds, N (distinct, so a crossed wire shows).
pub const FORCES: [f64; 3] = [100.0, 150.0, 200.0];
/// The EM prototype's spring, N/m (table 5.1).
pub const STIFFNESS: f64 = 286000.0;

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
/// on the drive's own clock (guest wall time). 0.5 s, not the 0.1 s default: a lockstep
/// cycle that waits for a missing drive takes up to 100 ms of wall time.
pub const MASTER_HB_S: f64 = 0.5;
/// `timeouts.rpdo_s`: the drive's RPDO1 deadline (0x1400:05), guest wall time (as above).
pub const RPDO_S: f64 = 0.5;

/// How long a row may wait for any one thing to happen (bounds a failure only).
pub const WAIT: Duration = Duration::from_secs(90);

/// The default `[actuator] limits` of the EM prototype (table 5.1).
pub const LIMITS: &str = "force = 1350.0, deflection = 0.005, command = 1350.0";

/// One EM prototype as `[[actuator]]`, with `limits` and the suite's timeouts.
pub fn em(name: &str, bus: &str, node: u8, limits: &str) -> String {
    format!(
        "\n[[actuator]]\nname = \"{name}\"\nbus = \"{bus}\"\nnode_id = {node}\nkind = \"em\"\n\
         spring = {{ stiffness = {STIFFNESS:?} }}\n\
         em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25 }}\n\
         limits = {{ {limits} }}\n\
         control = {{ {} }}\nload = {{ kind = \"fixed\" }}\nsim = {{ sensor_resolution = 0.5e-6 }}\n{}",
        robot::EM_PD,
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

/// The suite's `timeouts` line.
fn timeouts() -> String {
    format!(
        "timeouts = {{ sensor_missing_cycles = {SENSOR_MISSING}, heartbeat_s = {HEARTBEAT_S:?}, \
         setpoint_stale_s = {STALE_S:?}, stale_zero_force_s = {STALE_ZERO_S:?}, \
         master_heartbeat_s = {MASTER_HB_S:?}, rpdo_s = {RPDO_S:?} }}\n"
    )
}

/// The robot file of a row: `a` with `limits_a`, `b` and `c` with [`LIMITS`].
pub fn robot_file(instance: &str, limits_a: &str) -> String {
    let buses: Vec<BusDef> = BUSES
        .iter()
        .zip(IFACES)
        .map(|(b, i)| BusDef::new(b, i, false))
        .collect();
    let mut text = robot::header(instance, 1.0 / T, &buses);
    for (i, (name, bus, node)) in ACTUATORS.iter().enumerate() {
        let limits = if i == A { limits_a } else { LIMITS };
        text += &em(name, BUSES[*bus], *node, limits);
    }
    text
}

/// The wire view of actuator `i`.
pub fn drive_spec(i: usize) -> DriveSpec {
    let (_, bus, node) = ACTUATORS[i];
    DriveSpec {
        bus,
        node,
        kind: DriveKind::EmTorque,
        format: PdoFormat::Classic,
        stiffness: STIFFNESS,
    }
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

/// A running row stack.
pub struct Stack {
    /// The processes.
    pub rig: Rig,
    /// The wire.
    pub obs: Observer<Recorder>,
    /// The in-process watcher (claims nothing).
    pub watcher: Client,
    /// The owner of every actuator, while it lives.
    pub owner: Option<ClientProc>,
    /// Every telemetry frame the watcher received since the start.
    pub frames: Vec<Sample>,
}

impl Stack {
    /// Starts the observer, then the rig with `robot` and `sims`, and waits (bounded) until
    /// every actuator is Ready.
    pub fn start(scenario: &str, robot: &str, sims: &[SimSpec]) -> Self {
        let obs = Observer::start(
            &IFACES.map(str::to_owned),
            Recorder::default(),
        );
        let mut rig = Rig::start(scenario, robot, sims);
        let mut watcher = rig.client();
        rig.wait_ready(&mut watcher);
        Self {
            rig,
            obs,
            watcher,
            owner: None,
            frames: Vec::new(),
        }
    }

    /// [`Stack::start`] when some drives cannot come up: waits (bounded) until those of
    /// `ready` are Ready.
    pub fn start_partial(scenario: &str, robot: &str, sims: &[SimSpec], ready: &[usize]) -> Self {
        let obs = Observer::start(&IFACES.map(str::to_owned), Recorder::default());
        let mut rig = Rig::start(scenario, robot, sims);
        let watcher = rig.client();
        let mut st = Self {
            rig,
            obs,
            watcher,
            owner: None,
            frames: Vec::new(),
        };
        st.until("the drives that are there to be Ready", |s| {
            ready
                .iter()
                .all(|&i| s.actuators.get(i).and_then(|a| a.state()) == Some(ActuatorState::Ready))
        })
        .unwrap_or_else(|e| panic!("{e}; sead's output:\n{}", st.rig.sead_output()));
        st
    }

    /// Starts the owner process, has it claim every actuator, hold [`FORCES`] and enable;
    /// waits until every actuator is Enabled in telemetry and in operation enabled on the
    /// wire.
    pub fn own_and_enable(&mut self) {
        let mut owner = ClientProc::spawn(&self.rig);
        owner.must("claim 0,1,2");
        for (i, f) in FORCES.iter().enumerate() {
            owner.must(&format!("force {i} {f}"));
        }
        self.owner = Some(owner);
        self.enable(&[0, 1, 2]).expect("enable every actuator");
    }

    /// The owner (panics if it is gone).
    pub fn owner(&mut self) -> &mut ClientProc {
        self.owner.as_mut().expect("the owner runs")
    }

    /// Has the owner enable `which` (retrying while the enable is refused because its
    /// first setpoint is on its way, bounded), then waits until each is Enabled in
    /// telemetry and reports operation enabled on the wire; returns the number of refusals.
    pub fn enable(&mut self, which: &[usize]) -> Result<usize, String> {
        let list = which
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(",");
        let t0 = self.obs.now();
        let deadline = Instant::now() + WAIT;
        let mut refusals = 0;
        loop {
            match self.owner().cmd(&format!("enable {list}")) {
                Ok(()) => break,
                Err(e) if Instant::now() < deadline => {
                    refusals += 1;
                    let _ = e;
                    self.cycles(10)?;
                }
                Err(e) => return Err(format!("enable {list} refused {refusals} times: {e}")),
            }
        }
        self.until("Enabled", |s| {
            which
                .iter()
                .all(|&i| s.actuators[i].state() == Some(ActuatorState::Enabled))
        })?;
        for &i in which {
            let spec = drive_spec(i);
            self.obs
                .wait_for(WAIT, |r| DriveWire::of(&r.seen, spec).first_enabled_after(t0))
                .ok_or_else(|| format!("actuator {i} never in operation enabled on the wire"))?;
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
    pub fn until(&mut self, what: &str, mut f: impl FnMut(&Sample) -> bool) -> Result<Sample, String> {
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
            .ok_or_else(|| format!("SYNC {k} on {} never came", IFACES[bus]))
    }

    /// Actuator `i` on the wire so far.
    pub fn wire(&self, i: usize) -> DriveWire {
        DriveWire::of(&self.obs.watch().seen, drive_spec(i))
    }

    /// Has the owner clear actuator `i` until the clear succeeds (bounded), then enable it
    /// again; returns the refusals of the clear (the first one's text says what it waited
    /// for) and the observer's time of the successful enable's request.
    pub fn clear_and_enable(&mut self, i: usize) -> Result<(usize, String, f64), String> {
        let deadline = Instant::now() + WAIT;
        let mut refusals = 0;
        let mut first = String::new();
        loop {
            match self.owner().cmd(&format!("clear {i}")) {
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
        self.enable(&[i])?;
        Ok((refusals, first, t))
    }

    /// Checks that actuators `others` were Enabled and unfaulted in every frame received.
    pub fn isolated(&self, others: &[usize]) -> Result<(), String> {
        for s in &self.frames {
            for &i in others {
                let a = &s.actuators[i];
                if a.state() != Some(ActuatorState::Enabled) || a.faults != 0 {
                    return Err(format!(
                        "{} at cycle {}: {:?}, faults {}",
                        ACTUATORS[i].0,
                        s.cycle,
                        a.state(),
                        fault_names(a.faults)
                    ));
                }
            }
        }
        Ok(())
    }

    /// Stops everything (sead by SIGTERM, exit statuses checked); returns what sead and the
    /// emulators printed, the wire and the observer's health.
    pub fn finish(mut self) -> (Stopped, Recorder, Vec<ObserverHealth>) {
        if let Some(o) = self.owner.take() {
            o.quit();
        }
        drop(self.watcher);
        let stopped = self.rig.stop();
        let (rec, health) = self.obs.finish();
        (stopped, rec, health)
    }
}

/// Whether the latched faults `bits` contain every bit of `want`.
pub fn has(bits: u32, want: u32) -> bool {
    FaultFlags(bits).contains(want)
}
