//! A [`Rig`]: one scenario's processes — a `sea-sim` per bus and a `sead` on SocketCAN vcan,
//! each with its own iceoryx2 root and prefix — started from a robot file the rig writes,
//! waited for (bounded polling) until the actuators are Ready, and stopped on drop (SIGTERM,
//! exit status checked by [`Rig::stop`]).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use sea_client::sweep::{Excitation, Sample as SweepSample};
use sea_client::{Client, ConnectError, ConnectOptions};
use sea_config::RobotConfig;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, ActuatorTelemetry, TelemetryFrame};

use crate::bins::workspace_bin;

/// How long start-up may take: the guest is TCG-emulated, and a drive's bring-up is a few
/// hundred SDO round trips. It only bounds a failure; a passing run never waits for it.
pub const START_TIMEOUT: Duration = Duration::from_secs(180);

/// How long a process may take to exit after SIGTERM (bounds a failure only).
pub const STOP_TIMEOUT: Duration = Duration::from_secs(60);

/// How long one cycle event may take to arrive (bounds a failure only: in lockstep a cycle
/// is one CAN round trip to the emulators).
pub const CYCLE_TIMEOUT: Duration = Duration::from_secs(10);

/// The interval between polls of a condition no event signals (a process's output, the
/// daemon's services appearing). Polling, not synchronisation: every wait is bounded and
/// rechecks its condition.
const POLL: Duration = Duration::from_millis(20);

/// One `sea-sim` process: the bus it emulates and its `--fault` specs.
#[derive(Clone, Debug)]
pub struct SimSpec {
    /// The bus's name in the robot file.
    pub bus: String,
    /// `--fault` specs (see `sim/README.md`).
    pub faults: Vec<String>,
}

impl SimSpec {
    /// The `sea-sim` of bus `bus` without faults.
    pub fn plain(bus: &str) -> Self {
        Self {
            bus: bus.to_owned(),
            faults: Vec::new(),
        }
    }
}

struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn spawn(name: &str, mut cmd: Command, log: PathBuf) -> Self {
        let out = File::create(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
        let err = out.try_clone().expect("clone the log file");
        cmd.stdin(Stdio::null()).stdout(out).stderr(err);
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("sea-hil: cannot start {name}: {e}"));
        Self {
            name: name.to_owned(),
            child,
            log,
        }
    }

    fn output(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn check_running(&mut self) {
        if let Ok(Some(status)) = self.child.try_wait() {
            panic!(
                "sea-hil: {} exited early ({status}); its output:\n{}",
                self.name,
                self.output()
            );
        }
    }

    fn terminate(&mut self) -> Option<ExitStatus> {
        if let Ok(Some(s)) = self.child.try_wait() {
            return Some(s);
        }
        let pid = Pid::from_raw(self.child.id() as i32);
        let _ = kill(pid, Signal::SIGTERM);
        let deadline = Instant::now() + STOP_TIMEOUT;
        while Instant::now() < deadline {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(POLL);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        None
    }
}

/// What [`Rig::stop`] saw.
#[derive(Debug)]
pub struct Stopped {
    /// sead's output (stderr and stdout).
    pub sead_output: String,
    /// Each emulator's output, in the order of the buses.
    pub sim_outputs: Vec<String>,
    /// sead's own recording of every cycle ([`Rig::start_recorded`]), if it made one.
    pub recording: Option<PathBuf>,
}

impl Stopped {
    /// Every cycle sead recorded, as samples in cycle order (the client's telemetry misses
    /// the cycles it was descheduled for; sead's recorder, fed from the RT thread, does not).
    /// Panics when the run was not recorded or the file does not read back whole.
    pub fn recorded_samples(&self) -> Vec<Sample> {
        let path = self
            .recording
            .as_ref()
            .expect("the run was started recorded");
        let mut out = Vec::new();
        let summary = sea_record::read_file(path, |r| {
            if let sea_record::Recorded::Telemetry { frame, .. } = r {
                out.push(Sample {
                    cycle: frame.timing.cycle,
                    actuators: frame.active().to_vec(),
                });
            }
        })
        .unwrap_or_else(|e| panic!("sea-hil: {}: {e}", path.display()));
        assert!(
            summary.tail_error.is_none(),
            "sea-hil: {} is cut short: {:?}",
            path.display(),
            summary.tail_error
        );
        out
    }
}

/// One scenario's running stack.
pub struct Rig {
    /// The scenario's name (directory, iceoryx2 prefix).
    pub scenario: String,
    dir: PathBuf,
    config_path: PathBuf,
    config: RobotConfig,
    options: ConnectOptions,
    sims: Vec<Proc>,
    sead: Option<Proc>,
    /// Where sead records every cycle, if it does.
    recording: Option<PathBuf>,
    /// How often sead was started again ([`Rig::restart_sead`]).
    restarts: u32,
}

impl Rig {
    /// Writes `robot` (TOML) to the scenario's directory, starts one `sea-sim` per entry of
    /// `sims` (lockstep pacing) and waits until each has opened its interface, then starts
    /// `sead --lockstep` with its own iceoryx2 root and prefix.
    pub fn start(scenario: &str, robot: &str, sims: &[SimSpec]) -> Self {
        Self::launch(scenario, robot, sims, None)
    }

    /// [`Rig::start`] with sead recording every cycle (`sead --record`) to
    /// `results/hil/<scenario>_sead.mcap`, read back by [`Stopped::recorded_samples`]: for
    /// scenarios whose event is too short to trust to the client's telemetry, which misses
    /// the cycles the client was descheduled for.
    pub fn start_recorded(scenario: &str, robot: &str, sims: &[SimSpec]) -> Self {
        let path = crate::results::results_dir().join(format!("{scenario}_sead.mcap"));
        std::fs::create_dir_all(crate::results::results_dir()).expect("the results directory");
        Self::launch(scenario, robot, sims, Some(path))
    }

    fn launch(scenario: &str, robot: &str, sims: &[SimSpec], recording: Option<PathBuf>) -> Self {
        let name = format!("sea-hil-{}-{scenario}", std::process::id());
        // The system's temporary directory, else (a read-only guest) one beside the results.
        let dir = [
            std::env::temp_dir(),
            crate::results::results_dir().join("tmp"),
        ]
        .into_iter()
        .map(|base| base.join(&name))
        .find(|d| {
            let _ = std::fs::remove_dir_all(d);
            std::fs::create_dir_all(d.join("ipc")).is_ok()
        })
        .unwrap_or_else(|| panic!("sea-hil: no writable directory for {name}"));
        let config_path = dir.join(format!("{scenario}.toml"));
        std::fs::write(&config_path, robot).expect("write the robot file");
        let config = RobotConfig::parse(robot, &config_path.to_string_lossy())
            .unwrap_or_else(|e| panic!("sea-hil: the scenario's robot file is bad:\n{e}"));
        let options = ConnectOptions {
            root: Some(dir.join("ipc")),
            prefix: Some(format!("hil{}_", std::process::id())),
            timeout: Duration::from_secs(5),
            ..ConnectOptions::default()
        };
        let mut rig = Self {
            scenario: scenario.to_owned(),
            dir,
            config_path,
            config,
            options,
            sims: Vec::new(),
            sead: None,
            recording,
            restarts: 0,
        };
        for s in sims {
            rig.spawn_sim(s);
        }
        // Each emulator prints "sea-sim: bus …" once its socket is open: sead's bring-up
        // frames must find it listening.
        for i in 0..rig.sims.len() {
            rig.wait_sim_open(i);
        }
        rig.spawn_sead();
        rig
    }

    fn spawn_sim(&mut self, s: &SimSpec) {
        let bus = self
            .config
            .buses()
            .iter()
            .find(|b| b.name == s.bus)
            .unwrap_or_else(|| panic!("sea-hil: no bus {:?} in the robot file", s.bus));
        let mut cmd = Command::new(workspace_bin("sea-sim"));
        cmd.arg("--bus")
            .arg(&bus.interface)
            .arg("--config")
            .arg(&self.config_path)
            .arg("--bus-name")
            .arg(&s.bus)
            .arg("--pacing")
            .arg("lockstep");
        for f in &s.faults {
            cmd.arg("--fault").arg(f);
        }
        let log = self.dir.join(format!("sea-sim-{}.log", self.sims.len()));
        self.sims
            .push(Proc::spawn(&format!("sea-sim ({})", s.bus), cmd, log));
    }

    fn wait_sim_open(&mut self, i: usize) {
        let deadline = Instant::now() + START_TIMEOUT;
        while !self.sims[i].output().contains("sea-sim: bus ") {
            self.sims[i].check_running();
            assert!(
                Instant::now() < deadline,
                "sea-hil: {} did not open its interface",
                self.sims[i].name
            );
            std::thread::sleep(POLL);
        }
    }

    fn spawn_sead(&mut self) {
        // As root (the guest), sead would run its RT thread under SCHED_FIFO; lockstep needs
        // no real-time scheduling, and on the guest's two emulated CPUs a FIFO sead starved
        // the emulators, the client and its own status line (a run stalled for > 10 s at
        // cycle 131). So the suite drops CAP_SYS_NICE from sead's capability bounding set
        // (sead then warns, runs degraded and says so in telemetry); SEA_HIL_SEAD_RT=1 keeps it.
        let sead = workspace_bin("sead");
        let setpriv = Path::new("/usr/bin/setpriv");
        let drop_rt = nix::unistd::geteuid().is_root()
            && setpriv.is_file()
            && std::env::var_os("SEA_HIL_SEAD_RT").is_none();
        let mut cmd = if drop_rt {
            let mut c = Command::new(setpriv);
            c.args(["--bounding-set", "-sys_nice", "--"]).arg(&sead);
            c
        } else {
            Command::new(&sead)
        };
        if let Some(path) = &self.recording {
            cmd.arg("--record").arg(path);
        }
        cmd.arg("--config")
            .arg(&self.config_path)
            .arg("--lockstep")
            .env(sea_client::connection::ROOT_ENV, self.dir.join("ipc"))
            .env(
                sea_client::connection::PREFIX_ENV,
                self.options.prefix.clone().unwrap_or_default(),
            );
        let log = match self.restarts {
            0 => self.dir.join("sead.log"),
            n => self.dir.join(format!("sead-{n}.log")),
        };
        self.sead = Some(Proc::spawn("sead", cmd, log));
    }

    /// Starts one more `sea-sim` (for a bus whose drives were absent at start: they power
    /// up) and waits until it has opened its interface.
    pub fn add_sim(&mut self, spec: &SimSpec) {
        self.spawn_sim(spec);
        self.wait_sim_open(self.sims.len() - 1);
    }

    /// Cuts the power of bus `i`'s emulator (SIGKILL: its drives stop mid-cycle, as on a
    /// power loss) and starts it again with `spec` (its faults' times count from the new
    /// start; its drives boot anew), waiting until it has opened its interface.
    pub fn power_cycle_sim(&mut self, i: usize, spec: &SimSpec) {
        let _ = self.sims[i].child.kill();
        let _ = self.sims[i].child.wait();
        self.spawn_sim(spec);
        let last = self.sims.len() - 1;
        self.sims.swap(i, last);
        self.sims.pop();
        self.wait_sim_open(i);
    }

    /// If bus `i`'s emulator has exited: its status and the last lines of its output.
    pub fn sim_exited(&mut self, i: usize) -> Option<String> {
        let p = &mut self.sims[i];
        match p.child.try_wait() {
            Ok(Some(status)) => Some(format!(
                "{} exited ({status}): {}",
                p.name,
                tail(&p.output(), 3)
            )),
            _ => None,
        }
    }

    /// The environment a client process needs to reach this rig's sead (`SEA_INSTANCE`,
    /// `SEA_IPC_ROOT`, `SEA_IPC_PREFIX`, as `sea` reads them).
    pub fn client_env(&self) -> Vec<(&'static str, String)> {
        vec![
            ("SEA_INSTANCE", self.config.instance().name.clone()),
            (
                sea_client::connection::ROOT_ENV,
                self.dir.join("ipc").to_string_lossy().into_owned(),
            ),
            (
                sea_client::connection::PREFIX_ENV,
                self.options.prefix.clone().unwrap_or_default(),
            ),
        ]
    }

    /// How the rig's clients connect (root, prefix, timeout).
    pub fn options(&self) -> &ConnectOptions {
        &self.options
    }

    /// sead's process id, while it runs.
    pub fn sead_pid(&self) -> Option<Pid> {
        self.sead
            .as_ref()
            .map(|p| Pid::from_raw(p.child.id() as i32))
    }

    /// Sends sead `signal` (SIGSTOP, SIGCONT; [`Rig::kill_sead`] for SIGKILL).
    pub fn signal_sead(&self, signal: Signal) {
        let pid = self.sead_pid().expect("sead runs");
        kill(pid, signal).expect("signal sead");
    }

    /// Kills sead with SIGKILL (no shutdown sequence: what a crash does), reaps it and
    /// returns its output.
    pub fn kill_sead(&mut self) -> String {
        let mut p = self.sead.take().expect("sead runs");
        let _ = p.child.kill();
        let _ = p.child.wait();
        p.output()
    }

    /// Starts sead again (after [`Rig::kill_sead`]) with the same robot file, IPC root and
    /// prefix; its output goes to a new log.
    pub fn restart_sead(&mut self) {
        assert!(self.sead.is_none(), "sead still runs");
        self.restarts += 1;
        self.spawn_sead();
    }

    /// Whether every process of the rig still runs (sead's exit is reported with its output).
    pub fn check_alive(&mut self) {
        self.check_running();
    }

    /// The robot file as parsed.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// The robot file's path.
    pub fn config_path(&self) -> &Path {
        &self.config_path
    }

    /// sead's output so far.
    pub fn sead_output(&self) -> String {
        self.sead.as_ref().map(Proc::output).unwrap_or_default()
    }

    fn check_running(&mut self) {
        if let Some(s) = &mut self.sead {
            s.check_running();
        }
        for s in &mut self.sims {
            s.check_running();
        }
    }

    /// A client connected to the rig's sead: polls `Client::connect` (bounded by
    /// [`START_TIMEOUT`]) while the daemon starts.
    pub fn client(&mut self) -> Client {
        let instance = self.config.instance().name.clone();
        let deadline = Instant::now() + START_TIMEOUT;
        loop {
            match Client::connect(&instance, &self.options) {
                Ok(c) => return c,
                Err(ConnectError::DaemonAbsent { .. } | ConnectError::DaemonStarting { .. })
                    if Instant::now() < deadline =>
                {
                    self.check_running();
                    std::thread::sleep(POLL);
                }
                Err(e) => panic!(
                    "sea-hil: cannot connect to sead: {e}; its output:\n{}",
                    self.sead_output()
                ),
            }
        }
    }

    /// Waits (bounded) until every configured actuator is Ready; returns that frame's cycle.
    pub fn wait_ready(&mut self, client: &mut Client) -> u64 {
        let n = self.config.actuators().len();
        let deadline = Instant::now() + START_TIMEOUT;
        loop {
            assert!(
                Instant::now() < deadline,
                "sea-hil: the actuators did not all become Ready; sead's output:\n{}",
                self.sead_output()
            );
            self.check_running();
            let _ = client
                .wait_cycle(Duration::from_millis(20))
                .expect("cycle event");
            let Some(t) = client.telemetry().expect("telemetry") else {
                continue;
            };
            if let Some((i, a)) = t
                .active()
                .iter()
                .enumerate()
                .find(|(_, a)| a.state() == Some(ActuatorState::Fault))
            {
                panic!(
                    "sea-hil: actuator {i} faulted during bring-up (faults {:#x}); sead's \
                     output:\n{}",
                    a.faults,
                    self.sead_output()
                );
            }
            if t.active()
                .iter()
                .take(n)
                .all(|a| a.state() == Some(ActuatorState::Ready))
                && t.active().len() >= n
            {
                return t.timing.cycle;
            }
        }
    }

    /// Stops sead (SIGTERM), then the emulators, and checks every exit status is 0.
    pub fn stop(mut self) -> Stopped {
        self.stop_all(true)
    }

    /// [`Rig::stop`] that returns what went wrong (a non-zero exit, with the process's
    /// output) instead of panicking: for a long run that reports everything at its end.
    pub fn stop_reporting(mut self) -> (Stopped, Vec<String>) {
        let (stopped, failures) = self.stop_collect();
        if failures.is_empty() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        (stopped, failures)
    }

    fn stop_all(&mut self, check: bool) -> Stopped {
        let (stopped, failures) = self.stop_collect();
        if check {
            assert!(
                failures.is_empty(),
                "sea-hil: {}; sead's output:\n{}",
                failures.join("; "),
                stopped.sead_output
            );
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        stopped
    }

    fn stop_collect(&mut self) -> (Stopped, Vec<String>) {
        let mut failures = Vec::new();
        let mut sead_output = String::new();
        if let Some(mut s) = self.sead.take() {
            let status = s.terminate();
            sead_output = s.output();
            if status.map(|s| s.code()) != Some(Some(0)) {
                failures.push(format!("sead ended with {status:?}"));
            }
        }
        let mut sim_outputs = Vec::new();
        for mut s in std::mem::take(&mut self.sims) {
            let status = s.terminate();
            if status.map(|s| s.code()) != Some(Some(0)) {
                failures.push(format!("{} ended with {status:?}:\n{}", s.name, s.output()));
            }
            sim_outputs.push(s.output());
        }
        let stopped = Stopped {
            sead_output,
            sim_outputs,
            recording: self.recording.clone(),
        };
        (stopped, failures)
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        if self.sead.is_none() && self.sims.is_empty() {
            return;
        }
        let panicking = std::thread::panicking();
        let s = self.stop_all(false);
        if panicking {
            eprintln!(
                "sea-hil: {}: sead's output:\n{}",
                self.scenario,
                tail(&s.sead_output, 40)
            );
            for o in &s.sim_outputs {
                eprintln!("sea-hil: emulator output:\n{}", tail(o, 20));
            }
        }
    }
}

fn tail(s: &str, lines: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

/// One received telemetry frame, reduced to what the analyses use: the daemon's cycle index
/// and the actuators' telemetry (copied out of shared memory).
#[derive(Clone, Debug)]
pub struct Sample {
    /// `timing.cycle` of the frame.
    pub cycle: u64,
    /// The active actuators' telemetry.
    pub actuators: Vec<ActuatorTelemetry>,
}

/// Waits for the drives, claims and enables actuators 0..`ex.len()`, plays excitation i on
/// actuator i (each desired force published for the cycle after the frame it answers) for as
/// long as the longest lasts, then stops the rig (asserting clean exits). Returns the frames
/// received, the first at the excitations' cycle 0, and the robot file.
pub fn run_excitations(mut rig: Rig, ex: &[&Excitation]) -> (Vec<Sample>, RobotConfig) {
    let cycles = ex.iter().map(|e| e.cycles()).max().unwrap_or(0);
    let mut client = rig.client();
    rig.wait_ready(&mut client);
    let mask = ActuatorMask::first(ex.len());
    claim_and_enable(&mut client, mask);
    let mut start = None;
    let samples = drive(&mut client, cycles + 1, |cycle, _| {
        let c0 = *start.get_or_insert(cycle);
        Some(
            ex.iter()
                .enumerate()
                .map(|(i, e)| (i, ActuatorSetpoint::force(e.force_at(cycle + 1 - c0))))
                .collect(),
        )
    });
    let config = rig.config().clone();
    drop(client);
    rig.stop();
    (samples, config)
}

/// Actuator `index`'s (F_d, F_l) of each sample, as `sea_client::sweep`'s samples with the
/// cycle counted from `first_cycle` (the excitation's start).
pub fn sweep_samples(samples: &[Sample], index: usize, first_cycle: u64) -> Vec<SweepSample> {
    samples
        .iter()
        .map(|s| SweepSample {
            cycle: s.cycle - first_cycle,
            desired: s.actuators[index].desired_force,
            measured: s.actuators[index].measured_force,
        })
        .collect()
}

/// After every telemetry frame received, publishes the setpoints `setpoint(cycle, frame)`
/// returns (`None`: publish nothing), for `cycles` cycles of the daemon from the first frame,
/// and returns the frames received. Telemetry has history 1: frames the client was too slow
/// for are missing (each sample carries its cycle index; the analyses use only those).
pub fn drive(
    client: &mut Client,
    cycles: u64,
    mut setpoint: impl FnMut(u64, &TelemetryFrame) -> Option<Vec<(usize, ActuatorSetpoint)>>,
) -> Vec<Sample> {
    let mut out = Vec::new();
    let mut start = None;
    let deadline = Instant::now() + Duration::from_secs(900);
    let mut last_frame = Instant::now();
    loop {
        assert!(Instant::now() < deadline, "sea-hil: drive: wall-time bound");
        // The cycle event wakes the client; telemetry is checked after a short wait even
        // without it (runs in the guest saw the client stop getting cycle events while sead
        // kept publishing — reported to the daemon's owner); a frame is new by its cycle.
        let _ = client
            .wait_cycle(Duration::from_millis(5))
            .expect("cycle event");
        let Some(t) = client.telemetry().expect("telemetry") else {
            assert!(
                last_frame.elapsed() < CYCLE_TIMEOUT,
                "sea-hil: no telemetry frame within {CYCLE_TIMEOUT:?}"
            );
            continue;
        };
        last_frame = Instant::now();
        let cycle = t.timing.cycle;
        let first = *start.get_or_insert(cycle);
        out.push(Sample {
            cycle,
            actuators: t.active().to_vec(),
        });
        if cycle >= first + cycles {
            return out;
        }
        let frame: &TelemetryFrame = &t;
        let sps = setpoint(cycle, frame);
        drop(t);
        if let Some(sps) = sps {
            client
                .publish(|f| {
                    for (i, sp) in sps {
                        f.set(i, sp);
                    }
                })
                .expect("publish setpoints");
        }
    }
}

/// The same setpoint for every actuator of `mask`.
pub fn all(mask: ActuatorMask, sp: ActuatorSetpoint) -> Option<Vec<(usize, ActuatorSetpoint)>> {
    Some(mask.iter().map(|i| (i, sp)).collect())
}

/// Claims and enables `mask`, and drives zero force until every one of them is Enabled.
/// The supervisor enables only with a fresh setpoint from the owner, and the daemon's RT
/// thread learns of the claim at the end of a cycle: zero force is published for a few
/// cycles after the claim before enabling, and an enable refused while the claim's first
/// setpoint is on its way (`Faulted`: a stale-setpoint condition, no latched fault) is
/// retried after more cycles of zero force (bounded).
pub fn claim_and_enable(client: &mut Client, mask: ActuatorMask) {
    client.claim(mask).expect("claim");
    let mut attempts = 0;
    loop {
        let s = drive(client, 10, |_, _| all(mask, ActuatorSetpoint::force(0.0)));
        let last = s.last().expect("a frame");
        for i in mask.iter() {
            assert_ne!(
                last.actuators[i].state(),
                Some(ActuatorState::Fault),
                "actuator {i} has a latched fault before enabling: {:#x}",
                last.actuators[i].faults
            );
        }
        match client.enable(mask) {
            Ok(()) => break,
            Err(e) if attempts < 20 => {
                attempts += 1;
                eprintln!("sea-hil: enable refused ({e}), retrying after 10 more cycles");
            }
            Err(e) => panic!("sea-hil: enable refused {attempts} times: {e}"),
        }
    }
    let deadline = Instant::now() + START_TIMEOUT;
    loop {
        assert!(Instant::now() < deadline, "sea-hil: not Enabled in time");
        let s = drive(client, 0, |_, _| all(mask, ActuatorSetpoint::force(0.0)));
        let last = s.last().expect("a frame");
        if mask
            .iter()
            .all(|i| last.actuators[i].state() == Some(ActuatorState::Enabled))
        {
            return;
        }
        for i in mask.iter() {
            assert_ne!(
                last.actuators[i].state(),
                Some(ActuatorState::Fault),
                "actuator {i} faulted while enabling: faults {:#x}",
                last.actuators[i].faults
            );
        }
    }
}
