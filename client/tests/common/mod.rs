//! Shared fixture of the end-to-end tests: the real `sead --sim` binary as a child process
//! (emulated actuators `em` and `hydro` of `examples/sim-robot.toml`, instance `sim`), in
//! an iceoryx2 root directory and file prefix of its own so tests run in parallel without
//! seeing each other, and the `sea` binary run against it.
//!
//! ```ignore
//! mod common;
//! let sim = common::SimDaemon::start();          // waits until em and hydro are Ready
//! let mut client = sim.connect();                 // a sea_client::Client on it
//! let out = sim.sea(&["status", "--json"]);       // `sea` with the daemon's environment
//! assert!(out.status.success(), "{}", common::describe(&out));
//! // dropped: SIGTERM, bounded wait, SIGKILL only if sead hangs; the directory is removed
//! ```
//!
//! Every wait polls its condition and ends as soon as it holds; [`PATIENCE`] is only the
//! bound after which the test fails, with the daemon's log in the message.
//!
//! The sead binary is not built by `cargo test -p sea-client` (a dev-dependency builds only
//! the library): build it first with `cargo build -p sead`. It is looked up next to the test
//! executable (`target/debug/sead`).

#![allow(dead_code)] // Each test binary uses a different part of the fixture.

pub mod adversary;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use sea_client::{Client, ClientError, ConnectError, ConnectOptions};
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, TelemetryFrame};

/// The instance `sead --sim` serves (examples/sim-robot.toml).
pub const INSTANCE: &str = "sim";
/// The actuators of examples/sim-robot.toml, by index.
pub const ACTUATORS: [&str; 2] = ["em", "hydro"];
/// Bound on every wait of the fixture (start-up to Ready, exit after SIGTERM). Generous:
/// debug builds on 2 cores shared by several agents; waits end as soon as their condition
/// holds.
pub const PATIENCE: Duration = Duration::from_secs(60);
/// How long the daemon may take to exit after SIGTERM before it gets SIGKILL.
const EXIT_PATIENCE: Duration = Duration::from_secs(20);
/// Poll interval of the waits (not a synchronisation: each wait re-checks its condition).
const POLL: Duration = Duration::from_millis(20);

/// The directory of the workspace's binaries (`target/debug`): the test executable is
/// `target/debug/deps/<test>-<hash>`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("test executable has a directory");
    deps.parent()
        .expect("test executable is in target/<profile>/deps")
        .to_path_buf()
}

/// The `sead` binary next to the test executable; panics saying how to build it.
pub fn sead_binary() -> PathBuf {
    let path = bin_dir().join("sead");
    assert!(
        path.is_file(),
        "{} is absent: build it: cargo build -p sead (with the same CARGO_TARGET_DIR)",
        path.display()
    );
    path
}

/// The `sea` binary next to the test executable (sea-client's tests build it; the fixture is
/// also used by sea-client-c's tests, where `cargo build -p sea-client` builds it).
pub fn sea_binary() -> PathBuf {
    let path = bin_dir().join("sea");
    assert!(
        path.is_file(),
        "{} is absent: build it: cargo build -p sea-client (with the same CARGO_TARGET_DIR)",
        path.display()
    );
    path
}

/// Where one test's iceoryx2 files go: a fresh root directory (removed on drop) and file
/// prefix, and the instance name. Cloning shares the directory; only the original removes it.
#[derive(Debug)]
pub struct IpcEnv {
    /// iceoryx2's root directory (`SEA_IPC_ROOT`).
    pub root: PathBuf,
    /// iceoryx2's file prefix (`SEA_IPC_PREFIX`).
    pub prefix: String,
    /// The instance (`SEA_INSTANCE` for `sea`).
    pub instance: String,
}

impl IpcEnv {
    /// A fresh environment under the temp directory, for instance [`INSTANCE`].
    pub fn new() -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let root = std::env::temp_dir().join(format!("sea-e2e-{pid}-{n}"));
        std::fs::create_dir_all(&root).expect("create the iceoryx2 root directory");
        Self {
            root,
            prefix: format!("se{pid}x{n}_"),
            instance: INSTANCE.to_string(),
        }
    }

    /// The same root and prefix for the daemon's IPC layer (and raw iceoryx2 ports).
    pub fn ipc_options(&self) -> sead::ipc::IpcOptions {
        sead::ipc::IpcOptions {
            root: Some(self.root.clone()),
            prefix: Some(self.prefix.clone()),
        }
    }

    /// Connect options for this environment (control timeout 5 s: generous for a loaded
    /// machine, an answer normally takes well under 1 ms).
    pub fn options(&self) -> ConnectOptions {
        ConnectOptions {
            root: Some(self.root.clone()),
            prefix: Some(self.prefix.clone()),
            timeout: Duration::from_secs(5),
            ..ConnectOptions::default()
        }
    }

    /// One connection attempt.
    pub fn try_connect(&self) -> Result<Client, ConnectError> {
        Client::connect(&self.instance, &self.options())
    }

    /// Sets the environment `sea` (and `sead`) read on `command`.
    pub fn apply(&self, command: &mut Command) {
        command
            .env("SEA_IPC_ROOT", &self.root)
            .env("SEA_IPC_PREFIX", &self.prefix)
            .env("SEA_INSTANCE", &self.instance);
    }

    /// A `sea` command with `args` and this environment (stdin null, output captured).
    pub fn sea_command(&self, args: &[&str]) -> Command {
        let mut c = Command::new(sea_binary());
        c.args(args).stdin(Stdio::null());
        self.apply(&mut c);
        c
    }

    /// Runs `sea` with `args` in this environment to completion.
    pub fn sea(&self, args: &[&str]) -> Output {
        self.sea_command(args).output().expect("run sea")
    }
}

impl Drop for IpcEnv {
    fn drop(&mut self) {
        // The directory this fixture created under the temp directory (nothing else).
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

impl Default for IpcEnv {
    fn default() -> Self {
        Self::new()
    }
}

/// A `sead --sim` child process. Dropping it stops it: SIGTERM, then a bounded wait, then
/// SIGKILL only if it hangs (and the test fails if it hung, when not already panicking).
pub struct SimDaemon {
    /// Declared first: dropped (directory removed) after the child has exited.
    child: Option<Child>,
    log: PathBuf,
    starts: u32,
    env: IpcEnv,
    /// The robot file's text, and how many actuators it has.
    robot: String,
    actuators: usize,
    /// What sead runs under (a program and its arguments, sead's command line after them),
    /// and sead's arguments after `--config FILE` ([`SimDaemon::start_custom`]).
    wrapper: Vec<std::ffi::OsString>,
    extra: Vec<std::ffi::OsString>,
    /// Held (an exclusive lock on a file shared by every test process) while this daemon
    /// lives: one `sead --sim` at a time. Each runs three SCHED_FIFO threads (its RT loop and
    /// the two emulated drives); several at once on two cores starve each other's drives
    /// past the 0.5 ms sync window and latch sensor timeouts that have nothing to do with
    /// the test. Released last, after the child has exited.
    _serial: File,
}

/// sead --sim's own robot file, `examples/sim-robot.toml`, with each actuator's setpoint
/// staleness timeout at 0.5 s instead of its default 50 ms: a `sea` command or test client
/// descheduled that long on a loaded two-core machine (a host-stage run of `tests/run` saw
/// `sea sweep` faulted with SETPOINT_STALE) would otherwise fault the actuator for a reason
/// that is not the test's. None of these tests is about staleness (sead's rt tests are).
pub fn sim_robot_for_tests() -> String {
    let text = std::fs::read_to_string(workspace_path("examples/sim-robot.toml"))
        .expect("read examples/sim-robot.toml");
    let patched = text.replace(
        "  [actuator.load]",
        "  [actuator.timeouts]\n  setpoint_stale_s = 0.5\n\n  [actuator.load]",
    );
    assert_eq!(
        patched.matches("setpoint_stale_s").count(),
        2,
        "both actuators of sim-robot.toml got the timeout"
    );
    patched
}

/// Waits for the machine-wide `sead --sim` test slot (see [`SimDaemon`]).
pub fn serial_slot() -> File {
    let path = std::env::temp_dir().join("sea-client-tests-sead-sim.lock");
    let f = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    f.lock()
        .unwrap_or_else(|e| panic!("lock {}: {e}", path.display()));
    f
}

impl SimDaemon {
    /// Starts `sead --sim` on [`sim_robot_for_tests`] in a fresh [`IpcEnv`] and waits until
    /// both actuators are Ready.
    pub fn start() -> Self {
        Self::start_with(sim_robot_for_tests(), ACTUATORS.len())
    }

    /// Starts `sead --sim` on the robot file `robot` (instance [`INSTANCE`], `actuators`
    /// actuators) in a fresh [`IpcEnv`] and waits until all are Ready.
    pub fn start_with(robot: String, actuators: usize) -> Self {
        Self::start_custom(robot, actuators, &[], &[])
    }

    /// [`start_with`](Self::start_with), with sead run under `wrapper` (a program and its
    /// arguments; empty: none) and given `extra` arguments after `--config FILE`.
    pub fn start_custom(
        robot: String,
        actuators: usize,
        wrapper: &[&std::ffi::OsStr],
        extra: &[&std::ffi::OsStr],
    ) -> Self {
        let mut d = Self {
            child: None,
            log: PathBuf::new(),
            starts: 0,
            env: IpcEnv::new(),
            robot,
            actuators,
            wrapper: wrapper.iter().map(|&a| a.to_owned()).collect(),
            extra: extra.iter().map(|&a| a.to_owned()).collect(),
            _serial: serial_slot(),
        };
        d.spawn();
        d.wait_ready();
        d
    }

    /// The environment (root, prefix, instance).
    pub fn env(&self) -> &IpcEnv {
        &self.env
    }

    /// The daemon's process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("sead is running").id()
    }

    /// What the daemon wrote (stdout and stderr) so far in this run.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The robot file of this daemon (written into its environment's directory, named as the
    /// example it comes from).
    fn robot_file(&self) -> PathBuf {
        let path = self.env.root.join("sim-robot.toml");
        if !path.exists() {
            std::fs::write(&path, &self.robot).expect("write the test robot file");
        }
        path
    }

    fn spawn(&mut self) {
        self.starts += 1;
        self.log = self.env.root.join(format!("sead-{}.log", self.starts));
        let log = File::create(&self.log).expect("create the sead log");
        let mut c = match self.wrapper.split_first() {
            Some((program, args)) => {
                let mut c = Command::new(program);
                c.args(args).arg(sead_binary());
                c
            }
            None => Command::new(sead_binary()),
        };
        c.arg("--sim")
            .arg("--config")
            .arg(self.robot_file())
            .args(&self.extra)
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("dup the log"))
            .stderr(log);
        self.env.apply(&mut c);
        self.child = Some(c.spawn().expect("spawn sead --sim"));
    }

    /// Panics with the log if the daemon exited.
    fn check_alive(&mut self, what: &str) {
        let child = self.child.as_mut().expect("sead is running");
        if let Some(status) = child.try_wait().expect("try_wait sead") {
            panic!(
                "sead --sim exited ({status}) while {what}; its log:\n{}",
                self.log()
            );
        }
    }

    /// Connects, retrying while the daemon is absent or starting (bounded by [`PATIENCE`]).
    pub fn connect(&mut self) -> Client {
        let deadline = Instant::now() + PATIENCE;
        loop {
            match self.env.try_connect() {
                Ok(c) => return c,
                Err(ConnectError::DaemonAbsent { .. } | ConnectError::DaemonStarting { .. })
                    if Instant::now() < deadline =>
                {
                    self.check_alive("connecting");
                    std::thread::sleep(POLL);
                }
                Err(e) => panic!(
                    "cannot connect to sead --sim within {PATIENCE:?}: {e}; its log:\n{}",
                    self.log()
                ),
            }
        }
    }

    /// Waits until a telemetry frame shows every actuator in `state`; returns that frame.
    pub fn wait_state(&mut self, client: &mut Client, state: ActuatorState) -> TelemetryFrame {
        let deadline = Instant::now() + PATIENCE;
        let mut last = None;
        loop {
            assert!(
                Instant::now() < deadline,
                "the actuators did not all become {state:?} within {PATIENCE:?}; last frame: {}; sead log:\n{}",
                last.as_ref().map_or("none".to_string(), describe_frame),
                self.log()
            );
            self.check_alive("waiting for the actuators");
            match client.wait_cycle(Duration::from_millis(100)) {
                Ok(_) => {}
                Err(e) => panic!("wait_cycle: {e}"),
            }
            match client.telemetry() {
                Ok(Some(t)) => {
                    let frame: TelemetryFrame = *t;
                    if frame.actuator_count as usize == self.actuators
                        && frame.active().iter().all(|a| a.state() == Some(state))
                    {
                        return frame;
                    }
                    last = Some(frame);
                }
                Ok(None) => {}
                // A frame of a new run (after restart_after_kill): the client reconnected.
                Err(ClientError::DaemonRestarted { .. }) => {}
                Err(e) => panic!("telemetry: {e}"),
            }
        }
    }

    /// Waits until the daemon serves and all its actuators are Ready.
    pub fn wait_ready(&mut self) {
        let mut client = self.connect();
        self.wait_state(&mut client, ActuatorState::Ready);
    }

    /// SIGKILLs the daemon (no shutdown sequence) and reaps it.
    pub fn kill_hard(&mut self) {
        let mut child = self.child.take().expect("sead is running");
        child.kill().expect("SIGKILL sead");
        child.wait().expect("reap sead");
    }

    /// Starts a new `sead --sim` in the same environment (after [`kill_hard`](Self::kill_hard))
    /// and waits until it is Ready.
    pub fn restart(&mut self) {
        assert!(self.child.is_none(), "kill the running sead first");
        self.spawn();
        self.wait_ready();
    }

    /// Runs `sea` with `args` against this daemon to completion.
    pub fn sea(&self, args: &[&str]) -> Output {
        self.env.sea(args)
    }

    /// A `sea` command against this daemon (for children the test controls).
    pub fn sea_command(&self, args: &[&str]) -> Command {
        self.env.sea_command(args)
    }

    /// Stops the daemon with SIGTERM and waits (bounded) for it to exit; returns its status.
    /// SIGKILLs it and panics if it hangs.
    pub fn stop(&mut self) -> std::process::ExitStatus {
        let mut child = self.child.take().expect("sead is running");
        terminate(&mut child, EXIT_PATIENCE).unwrap_or_else(|| {
            panic!(
                "sead did not exit within {EXIT_PATIENCE:?} of SIGTERM (SIGKILLed); its log:\n{}",
                self.log()
            )
        })
    }
}

impl Drop for SimDaemon {
    fn drop(&mut self) {
        if self.child.is_none() {
            return;
        }
        if std::thread::panicking() {
            // Already failing: stop it without a second panic.
            if let Some(mut child) = self.child.take() {
                let _ = terminate(&mut child, EXIT_PATIENCE);
            }
            return;
        }
        let status = self.stop();
        assert!(
            status.success(),
            "sead --sim exited with {status} after SIGTERM; its log:\n{}",
            self.log()
        );
    }
}

/// SIGTERM to `child`, then waits up to `patience` for it to exit: its status, or `None`
/// if it hung (it is then SIGKILLed and reaped).
pub fn terminate(child: &mut Child, patience: Duration) -> Option<std::process::ExitStatus> {
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
    let deadline = Instant::now() + patience;
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(POLL);
    }
}

/// Reads telemetry (publishing `setpoint` for em, index 0, every cycle if given) until `f`
/// holds; fails after [`PATIENCE`] with the last frame.
pub fn wait_for(
    client: &mut Client,
    setpoint: Option<ActuatorSetpoint>,
    what: &str,
    f: impl Fn(&TelemetryFrame) -> bool,
) -> TelemetryFrame {
    let deadline = Instant::now() + PATIENCE;
    let mut last = None;
    loop {
        assert!(
            Instant::now() < deadline,
            "{what}: not seen within {PATIENCE:?}; last frame: {}",
            last.as_ref().map_or("none".into(), describe_frame)
        );
        if let Some(s) = setpoint {
            client
                .publish(|frame| {
                    frame.set(0, s);
                })
                .unwrap();
        }
        client.wait_cycle(Duration::from_millis(100)).unwrap();
        if let Some(t) = client.telemetry().unwrap() {
            if f(&t) {
                return *t;
            }
            last = Some(*t);
        }
    }
}

/// Whether `t` shows em (index 0) enabled at `force` N and owned by some client.
pub fn em_held_at(t: &TelemetryFrame, force: f64) -> bool {
    let a = &t.actuators[0];
    a.state() == Some(ActuatorState::Enabled) && a.desired_force == force && a.owner_client_id != 0
}

/// Runs `sea args` in `env` (which has no daemon) and returns its JSON error, checked to be
/// `daemon_absent` with exit status 3.
pub fn absent_error(env: &IpcEnv, args: &[&str]) -> serde_json::Value {
    let out = env.sea(args);
    assert_eq!(
        out.status.code(),
        Some(3),
        "sea {args:?}: {}",
        describe(&out)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("sea {args:?}: no JSON on stdout ({e}): {}", describe(&out)));
    assert_eq!(v["error"]["kind"], "daemon_absent", "sea {args:?}: {v}");
    v["error"].clone()
}

/// A process's status, stdout and stderr, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "status {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A frame's actuator states and faults, for assertion messages.
pub fn describe_frame(frame: &TelemetryFrame) -> String {
    let parts: Vec<String> = frame
        .active()
        .iter()
        .enumerate()
        .map(|(i, a)| {
            format!(
                "{}: {:?} faults {:#x} F {:.1} N (desired {:.1})",
                ACTUATORS.get(i).unwrap_or(&"?"),
                a.state(),
                a.faults,
                a.measured_force,
                a.desired_force
            )
        })
        .collect();
    format!("cycle {}: {}", frame.sequence, parts.join("; "))
}

/// The stdout of a successful `sea ... --json` run, parsed; panics with the output otherwise.
pub fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "sea failed: {}", describe(out));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("sea's stdout is not JSON ({e}): {}", describe(out)))
}

/// `path` relative to the workspace root (for robot files in examples/).
pub fn workspace_path(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}
