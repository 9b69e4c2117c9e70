//! The same scenarios against `sead --sim` from Rust, C and Python (issue 16): each language
//! runs a driver of its own API (examples/driver.rs, examples/driver.c,
//! python/tests/driver.py) that takes the same commands and prints the same JSON answers,
//! and every scenario holds all three to one set of expectations — the same error kind, the
//! same message word for word, the same daemon behaviour seen in telemetry.
//!
//! The C driver and the C++ example are built the way the README says: `client-c/install`
//! (here `--debug`, into a temporary prefix) and `pkg-config --cflags --libs sea-client`.
//! The Python driver runs on the package `python/dev-env` installs with `pip install`.
//! With `SEA_TEST_WRAPPER` set (e.g. `valgrind --error-exitcode=99 -q`), the C driver runs
//! under it (tests/run runs the scenarios without timing under memcheck).

#[path = "../../client/tests/common/mod.rs"]
mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{PATIENCE, SimDaemon, describe_frame, wait_for};
use sea_client::Client;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};
use serde_json::Value;

/// em, actuator 0 of sead --sim, as a mask.
const EM: ActuatorMask = ActuatorMask { bits: 1 };

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

fn run(command: &mut Command, what: &str) -> String {
    let out = command.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(out.status.success(), "{what}: {}", common::describe(&out));
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// The installed C library: its prefix (client-c/install --debug).
fn c_prefix() -> &'static Path {
    static PREFIX: OnceLock<PathBuf> = OnceLock::new();
    PREFIX.get_or_init(|| {
        let prefix = std::env::temp_dir().join(format!("sea-c-prefix-{}", std::process::id()));
        run(
            Command::new(repo().join("client-c/install"))
                .args(["--debug", "--prefix"])
                .arg(&prefix),
            "client-c/install --debug",
        );
        prefix
    })
}

/// `pkg-config --cflags --libs sea-client` (with `--static` for the static library) for the
/// installed prefix, as arguments.
fn pkg_config(static_link: bool) -> Vec<String> {
    let mut c = Command::new("pkg-config");
    c.env("PKG_CONFIG_PATH", c_prefix().join("lib/pkgconfig"));
    if static_link {
        c.arg("--static");
    }
    c.args(["--cflags", "--libs", "sea-client"]);
    run(&mut c, "pkg-config sea-client")
        .split_whitespace()
        .map(String::from)
        .collect()
}

/// Compiles `source` with `compiler` against the installed library into `out`.
fn compile(compiler: &str, source: &str, out: &str, extra: &[&str]) -> PathBuf {
    let exe = c_prefix().join(out);
    let mut c = Command::new(compiler);
    c.args(["-Wall", "-Wextra", "-Werror", "-O1"])
        .arg(repo().join(source))
        .arg("-o")
        .arg(&exe)
        .args(extra)
        .args(pkg_config(false))
        .arg("-lm");
    run(&mut c, &format!("{compiler} {source}"));
    exe
}

/// The C driver, compiled once per test binary against the installed library.
fn c_driver() -> &'static Path {
    static DRIVER: OnceLock<PathBuf> = OnceLock::new();
    DRIVER.get_or_init(|| {
        compile(
            "cc",
            "client-c/examples/driver.c",
            "driver-c",
            &["-std=c11"],
        )
    })
}

/// The Python of python/dev-env's venv (the package installed from this checkout).
fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| {
        PathBuf::from(run(
            &mut Command::new(repo().join("python/dev-env")),
            "python/dev-env",
        ))
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Language {
    Rust,
    C,
    Python,
}

const LANGUAGES: [Language; 3] = [Language::Rust, Language::C, Language::Python];

/// One driver process, spoken to line by line.
struct Driver {
    language: Language,
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl Driver {
    fn start(language: Language, sim: &SimDaemon) -> Self {
        let mut c = match language {
            Language::Rust => {
                let exe = common::bin_dir().join("examples/driver");
                assert!(
                    exe.is_file(),
                    "{} is absent: cargo build -p sea-client-c --examples",
                    exe.display()
                );
                Command::new(exe)
            }
            Language::C => {
                let exe = c_driver();
                // Under SEA_TEST_WRAPPER (tests/run: valgrind memcheck) when it is set: C
                // calling the library's unsafe entry points is what memcheck should see.
                let wrapper = std::env::var("SEA_TEST_WRAPPER").unwrap_or_default();
                let mut words = wrapper.split_whitespace();
                let mut c = match words.next() {
                    Some(program) => {
                        let mut c = Command::new(program);
                        c.args(words).arg(exe);
                        c
                    }
                    None => Command::new(exe),
                };
                c.env("LD_LIBRARY_PATH", c_prefix().join("lib"));
                c
            }
            Language::Python => {
                let mut c = Command::new(python());
                c.arg(repo().join("python/tests/driver.py"));
                c
            }
        };
        sim.env().apply(&mut c);
        let mut child = c
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("start the {language:?} driver: {e}"));
        let stdin = child.stdin.take().expect("stdin");
        let stdout = BufReader::new(child.stdout.take().expect("stdout"));
        Self {
            language,
            child,
            stdin,
            stdout,
        }
    }

    /// Sends a command without waiting for its answer.
    fn send(&mut self, command: &str) {
        writeln!(self.stdin, "{command}").expect("write to the driver");
        self.stdin.flush().expect("flush");
    }

    /// The answer to the last command sent.
    fn answer(&mut self, command: &str) -> Value {
        let mut line = String::new();
        let n = self.stdout.read_line(&mut line).expect("read the driver");
        assert!(
            n > 0,
            "the {:?} driver exited before answering {command:?}",
            self.language
        );
        let v: Value = serde_json::from_str(&line)
            .unwrap_or_else(|e| panic!("{:?} driver: {line:?}: {e}", self.language));
        assert_eq!(
            v["cmd"].as_str(),
            command.split_whitespace().next(),
            "{:?}: {v}",
            self.language
        );
        v
    }

    /// Sends a command and returns its answer.
    fn ask(&mut self, command: &str) -> Value {
        self.send(command);
        self.answer(command)
    }

    /// Sends a command that must succeed; returns the client id.
    fn ok(&mut self, command: &str) -> u64 {
        let v = self.ask(command);
        assert_eq!(v["ok"], true, "{:?}: {command}: {v}", self.language);
        v["client_id"].as_u64().expect("client_id")
    }

    /// Sends a command that must fail with `kind`; returns the answer.
    fn fails(&mut self, command: &str, kind: &str) -> Value {
        let v = self.ask(command);
        assert_eq!(v["ok"], false, "{:?}: {command}: {v}", self.language);
        assert_eq!(v["kind"], kind, "{:?}: {command}: {v}", self.language);
        v
    }

    fn quit(mut self) {
        self.send("quit");
        let status = self.child.wait().expect("wait for the driver");
        assert!(status.success(), "{:?} driver: {status}", self.language);
    }
}

/// Each language's answer to the same step, checked to be word for word the same message.
fn same_message(answers: &[(Language, Value)]) -> String {
    let (_, first) = &answers[0];
    for (language, v) in answers {
        assert_eq!(
            v["message"], first["message"],
            "{language:?} says otherwise than Rust"
        );
    }
    first["message"].as_str().unwrap_or_default().to_string()
}

/// Clears em for the next language: claim, clear its latched faults, release (a watcher's
/// own client; waits while a cause persists).
fn reset_em(sim: &mut SimDaemon) {
    let mut c = sim.connect();
    c.claim(EM).expect("claim em to reset it");
    let deadline = Instant::now() + PATIENCE;
    while let Err(e) = c.clear_faults(EM) {
        assert!(Instant::now() < deadline, "em's faults never cleared: {e}");
        c.wait_cycle(Duration::from_millis(100)).expect("wait");
    }
    c.release(EM).expect("release em");
}

#[test]
fn no_daemon_is_the_same_error_in_every_language() {
    let sim = SimDaemon::start();
    let rust = Client::connect("absent", &sim.env().options())
        .err()
        .expect("nothing serves `absent`")
        .to_string();
    let mut answers = Vec::new();
    for language in LANGUAGES {
        let mut d = Driver::start(language, &sim);
        answers.push((language, d.fails("connect absent 1000", "daemon_absent")));
        d.fails("connect no/such 1000", "invalid_instance");
        d.quit();
    }
    assert_eq!(same_message(&answers), rust);
}

#[test]
fn a_claim_conflict_names_the_owner_in_every_language() {
    let mut sim = SimDaemon::start();
    let mut owner = sim.connect();
    owner.claim(EM).expect("the harness claims em");
    let mut second = sim.connect();
    let rust = second
        .claim(EM)
        .expect_err("em is the harness's")
        .to_string();
    let mut answers = Vec::new();
    for language in LANGUAGES {
        let mut d = Driver::start(language, &sim);
        d.ok("connect sim 5000");
        let v = d.fails("claim 1", "refused");
        assert_eq!(v["result"], "OwnedByOtherClient", "{language:?}: {v}");
        assert_eq!(v["owner_client_id"], owner.client_id(), "{language:?}");
        assert_eq!(v["owner_pid"], std::process::id(), "{language:?}");
        answers.push((language, v));
        // The refusal changed nothing: the harness still owns em.
        assert_eq!(owner.claimed(), EM);
        d.quit();
    }
    let message = same_message(&answers);
    assert_eq!(message, rust);
    assert!(
        message.contains(&format!("{:#x}", owner.client_id())),
        "{message}"
    );
}

#[test]
fn bad_setpoints_are_refused_in_every_language() {
    let mut sim = SimDaemon::start();
    let mut watcher = sim.connect();
    let mut steps: Vec<Vec<(Language, Value)>> = vec![Vec::new(), Vec::new(), Vec::new()];
    for language in LANGUAGES {
        let mut d = Driver::start(language, &sim);
        d.ok("connect sim 5000");
        d.ok("claim 1");
        d.ok("enable 1");
        // Refused by the client, nothing sent: not finite, a negative gain, beyond bounds.
        for (n, (stage, what)) in [
            ("force 0 nan", "NaN"),
            ("impedance 0 0 -5 0 0 0", "kp = -5"),
            ("force 0 150", "±100 N"),
        ]
        .into_iter()
        .enumerate()
        {
            if n == 2 {
                d.ok("bounds 0 100");
            }
            d.ok(stage);
            let v = d.fails("publish", "invalid_input");
            assert!(
                v["message"].as_str().unwrap_or_default().contains(what),
                "{language:?}: {v}"
            );
            steps[n].push((language, v));
        }
        d.ok("bounds 0 inf");
        // Beyond the daemon's limit (1350 N) and unknown to the client: sent, and the daemon
        // drops it, counts it and applies nothing of it.
        let before = wait_for(&mut watcher, None, "a frame", |_| true).actuators[0];
        d.ok("force 0 5000");
        d.ok("publish");
        let t = wait_for(&mut watcher, None, "the drop counted", |t| {
            t.actuators[0].rejected_setpoints > before.rejected_setpoints
        });
        assert!(
            t.actuators[0].desired_force.abs() <= 1350.0,
            "{language:?}: {}",
            describe_frame(&t)
        );
        // Fresh valid setpoints, then release: em is safe and unfaulted for the next one.
        d.ok("hold 0 0 0.3");
        d.ok("release 1");
        let t = wait_for(&mut watcher, None, "em released and safe", |t| {
            let a = &t.actuators[0];
            a.owner_client_id == 0 && a.state() != Some(ActuatorState::Enabled)
        });
        assert_eq!(t.actuators[0].desired_force, 0.0, "{}", describe_frame(&t));
        d.quit();
        reset_em(&mut sim);
    }
    for step in &steps {
        same_message(step);
    }
}

#[test]
fn a_killed_client_leaves_its_actuator_safe_in_every_language() {
    let mut sim = SimDaemon::start();
    let mut watcher = sim.connect();
    for language in LANGUAGES {
        let mut d = Driver::start(language, &sim);
        let id = d.ok("connect sim 5000");
        d.ok("claim 1");
        d.ok("enable 1");
        d.send("hold 0 5 120");
        wait_for(&mut watcher, None, "em held at 5 N by the driver", |t| {
            let a = &t.actuators[0];
            a.state() == Some(ActuatorState::Enabled)
                && a.desired_force == 5.0
                && a.owner_client_id == id
        });
        d.child.kill().expect("SIGKILL the driver");
        d.child.wait().expect("reap the driver");
        let killed = Instant::now();
        let t = wait_for(&mut watcher, None, "em safe after its owner died", |t| {
            let a = &t.actuators[0];
            a.owner_client_id == 0 && a.state() != Some(ActuatorState::Enabled)
        });
        eprintln!(
            "{language:?}: em safe {:.0} ms after its owner was killed",
            killed.elapsed().as_secs_f64() * 1e3
        );
        let a = t.actuators[0];
        assert_eq!(a.desired_force, 0.0, "{language:?}: {}", describe_frame(&t));
        assert!(
            FaultFlags(a.faults).contains(FaultFlags::CLIENT_LOST),
            "{language:?}: CLIENT_LOST latched: {}",
            describe_frame(&t)
        );
        reset_em(&mut sim);
    }
}

#[test]
fn a_daemon_restarted_under_a_running_client_is_noticed_in_every_language() {
    let mut sim = SimDaemon::start();
    for language in LANGUAGES {
        let mut d = Driver::start(language, &sim);
        let id = d.ok("connect sim 2000");
        d.ok("claim 1");
        d.ok("enable 1");
        let old_epoch = sim.connect().info().daemon_epoch;
        sim.kill_hard();
        sim.restart();
        // The driver keeps publishing 5 N; it notices the new run through a frame of another
        // epoch or a request answered by it (daemon_restarted), or a request to the dead run
        // that timed out and reconnected (timeout).
        let v = d.ask("watch 0 5 60");
        assert_eq!(
            v["ok"], false,
            "{language:?} never noticed the restart: {v}"
        );
        let kind = v["kind"].as_str().unwrap_or_default();
        assert!(
            kind == "daemon_restarted" || kind == "timeout",
            "{language:?}: {v}"
        );
        let mut watcher = sim.connect();
        assert_ne!(watcher.info().daemon_epoch, old_epoch);
        // The new run holds nothing of the driver's: em is ready, unowned, at zero force,
        // although the driver published 5 N all along.
        let t = wait_for(&mut watcher, None, "a frame of the new run", |_| true);
        let a = t.actuators[0];
        assert_eq!(
            a.state(),
            Some(ActuatorState::Ready),
            "{language:?}: {}",
            describe_frame(&t)
        );
        assert_eq!(a.owner_client_id, 0, "{language:?}");
        assert_eq!(a.desired_force, 0.0, "{language:?}");
        // And the driver claims again in the new run.
        assert_eq!(d.ok("claim 1"), id);
        watcher.refresh_info().expect("refresh");
        assert_eq!(watcher.info().owners[0], id, "{language:?}");
        d.ok("release 1");
        d.quit();
    }
}

#[test]
fn the_cpp_example_runs_an_impedance_loop_for_two_seconds_and_releases() {
    let mut sim = SimDaemon::start();
    let shared = compile(
        "g++",
        "client-c/examples/impedance.cpp",
        "impedance",
        &["-std=c++17"],
    );
    // The static library too: pkg-config --static adds what the Rust runtime links.
    let mut static_flags: Vec<String> =
        vec![c_prefix().join("lib/libseaclient.a").display().to_string()];
    static_flags.extend(pkg_config(true).into_iter().filter(|f| f != "-lseaclient"));
    let static_exe = c_prefix().join("impedance-static");
    run(
        Command::new("g++")
            .args(["-std=c++17", "-O1"])
            .arg(repo().join("client-c/examples/impedance.cpp"))
            .arg("-o")
            .arg(&static_exe)
            .args(&static_flags),
        "g++ impedance.cpp (static)",
    );
    let mut watcher = sim.connect();
    for (exe, seconds) in [(&shared, "2"), (&static_exe, "0.3")] {
        let mut c = Command::new(exe);
        c.args(["sim", "0", seconds])
            .env("LD_LIBRARY_PATH", c_prefix().join("lib"));
        sim.env().apply(&mut c);
        let out = run(&mut c, &format!("{} sim 0 {seconds}", exe.display()));
        let v: Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{out:?}: {e}"));
        eprintln!("{}: {v}", exe.display());
        let cycles = v["cycles"].as_u64().expect("cycles");
        let expected = seconds.parse::<f64>().expect("seconds") * 1000.0;
        // A cycle is a frame received and answered; on a loaded 2-core machine some cycles
        // merge (the example counts them as `without_frame` or skips them), so the bound is
        // a tenth of the periods: it fails on a loop that does not run, not on a slow host.
        assert!(cycles as f64 >= expected / 10.0, "{v}");
        // The daemon computed from the example's setpoints what the example expected, up to
        // the fixed load's motion between two frames (k = 2000 N/m: 1 N is 0.5 mm).
        assert!(v["worst_gap_n"].as_f64().expect("gap") < 1.0, "{v}");
        // Released on exit: em is unowned and not enabled.
        let t = wait_for(&mut watcher, None, "em released by the example", |t| {
            let a = &t.actuators[0];
            a.owner_client_id == 0 && a.state() != Some(ActuatorState::Enabled)
        });
        assert_eq!(t.actuators[0].desired_force, 0.0, "{}", describe_frame(&t));
    }
}
