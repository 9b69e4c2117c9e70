//! Client ↔ daemon latencies against `sead --sim` (printed, not asserted):
//!
//! - **telemetry receive**: the frame's publish timestamp (daemon, CLOCK_MONOTONIC) → the
//!   client holding it, woken by the cycle event;
//! - **setpoint publish → applied**: the client publishes a setpoint with a force no other
//!   setpoint has, stamped with CLOCK_MONOTONIC; the first telemetry frame whose applied
//!   desired force is that value is the cycle that applied it. Reported as publish → that
//!   frame's publish timestamp (the daemon has applied it), publish → the client receiving
//!   that frame (the round trip a controller sees), and in cycles.
//!
//! - **Rust and Python side by side** (issue 16): the Python example
//!   `python/examples/impedance_loop.py` (a 1 kHz impedance loop on the `sea_client`
//!   package) and its twin here on the Rust client run against the same daemon, one after
//!   the other: loop rate, wake-up jitter, telemetry receive latency and missed frames
//!   (Python twice: telemetry copied, its default, and read in place with `view=True`);
//!   then the setpoint → applied measurement above from Python. Printed with the
//!   Python/Rust ratio of each number. The Python package comes from `python/dev-env` (or
//!   `SEA_BENCH_PYTHON`) and loads the libseaclient of this build's profile
//!   (`SEA_CLIENT_LIBRARY`), so both languages run the same optimised client code.
//!
//! `cargo bench -p sea-client --bench latency [-- CYCLES]` (default 3000 per measurement).
//! It starts `sead --sim` from the same target directory (build it first:
//! `cargo build --release -p sead`, or the debug build is used) with its own iceoryx2 root
//! and prefix, or uses a running daemon when `SEA_BENCH_INSTANCE` names its instance (with
//! `SEA_IPC_ROOT`/`SEA_IPC_PREFIX` as for any client).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use sea_client::{Client, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;

fn monotonic_ns() -> u64 {
    let ts =
        nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC");
    ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
}

/// A `sead --sim` child with its own iceoryx2 root, stopped (SIGTERM) on drop.
struct Daemon {
    child: Child,
    root: PathBuf,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(self.child.id().to_string())
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn sead_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("SEAD_BIN") {
        return PathBuf::from(p);
    }
    // The bench runs from <target>/release/deps/: sead is in <target>/{release,debug}/.
    let exe = std::env::current_exe().expect("current_exe");
    let target = exe
        .ancestors()
        .nth(3)
        .map(Path::to_path_buf)
        .expect("target dir");
    for profile in ["release", "debug"] {
        let p = target.join(profile).join("sead");
        if p.exists() {
            return p;
        }
    }
    panic!(
        "no sead binary under {}: build it (cargo build --release -p sead) or set SEAD_BIN",
        target.display()
    );
}

fn start_daemon() -> (Daemon, ConnectOptions) {
    let root = std::env::temp_dir().join(format!("sea-bench-{}", std::process::id()));
    std::fs::create_dir_all(&root).expect("temp root");
    let prefix = format!("bench{}_", std::process::id());
    let bin = sead_binary();
    eprintln!("starting {} --sim", bin.display());
    let child = Command::new(&bin)
        .arg("--sim")
        .env("SEA_IPC_ROOT", &root)
        .env("SEA_IPC_PREFIX", &prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn sead");
    let options = ConnectOptions {
        root: Some(root.clone()),
        prefix: Some(prefix),
        ..ConnectOptions::default()
    };
    (Daemon { child, root }, options)
}

/// Connects (retrying while the daemon starts) and waits until actuator 0 is ready.
fn connect(instance: &str, options: &ConnectOptions) -> Client {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut client = loop {
        match Client::connect(instance, options) {
            Ok(c) => break c,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => panic!("cannot connect to {instance}: {e}"),
        }
    };
    while Instant::now() < deadline {
        if client.wait_cycle(Duration::from_millis(100)).expect("wait")
            && let Some(t) = client.telemetry().expect("telemetry")
            && t.actuators[0].state() == Some(ActuatorState::Ready)
        {
            return client;
        }
    }
    panic!("actuator 0 of {instance} did not become ready in 30 s");
}

/// p50/p90/p99/max of `v` (ns), printed in µs; returns p50 and p99 (scaled).
fn report(name: &str, v: &mut [f64], unit_scale: f64, unit: &str) -> (f64, f64) {
    if v.is_empty() {
        println!("{name:<44} n     0  (nothing measured)");
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * unit_scale;
    println!(
        "{name:<44} n {:>5}  p50 {:>8.1}  p90 {:>8.1}  p99 {:>8.1}  max {:>8.1} {unit}",
        v.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0),
    );
    (q(0.5), q(0.99))
}

fn main() {
    let cycles: usize = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .and_then(|a| a.parse().ok())
        .unwrap_or(3000);
    let (_daemon, instance, options) = match std::env::var("SEA_BENCH_INSTANCE") {
        Ok(i) => (None, i, ConnectOptions::from_env()),
        Err(_) => {
            let (d, o) = start_daemon();
            (Some(d), "sim".to_owned(), o)
        }
    };
    let mut client = connect(&instance, &options);
    let period_us = client.info().period_ns as f64 * 1e-3;
    println!(
        "sea-client latency bench: instance {instance}, loop {period_us} µs, degraded flags {:#x}, {cycles} cycles each",
        client.info().degraded
    );

    // Telemetry receive: publish timestamp → the client holds the frame.
    let mut receive = Vec::with_capacity(cycles);
    let mut last_seq = 0;
    let mut skipped = 0u64;
    while receive.len() < cycles {
        if !client.wait_cycle(Duration::from_millis(100)).expect("wait") {
            continue;
        }
        let Some(t) = client.telemetry().expect("telemetry") else {
            continue;
        };
        let now = monotonic_ns();
        if last_seq != 0 && t.sequence > last_seq + 1 {
            skipped += t.sequence - last_seq - 1;
        }
        last_seq = t.sequence;
        receive.push(now.saturating_sub(t.timestamp_ns) as f64);
    }
    report(
        "telemetry publish → client receive",
        &mut receive,
        1e-3,
        "µs",
    );
    println!("  frames the client never saw (history 1, woke late): {skipped}");

    // Setpoint publish → applied.
    let mask = ActuatorMask::single(0).expect("mask");
    client.claim(mask).expect("claim");
    client
        .publish(|f| {
            f.set(0, ActuatorSetpoint::force(0.0));
        })
        .expect("publish");
    client.enable(mask).expect("enable");
    let mut pending: VecDeque<(f64, u64, u64)> = VecDeque::new();
    let (mut to_applied, mut to_seen, mut in_cycles) = (Vec::new(), Vec::new(), Vec::new());
    let mut superseded = 0u64;
    let mut was_enabled = false;
    let mut i = 0u64;
    let deadline = Instant::now() + Duration::from_secs(60);
    while to_applied.len() < cycles && Instant::now() < deadline {
        if !client.wait_cycle(Duration::from_millis(100)).expect("wait") {
            continue;
        }
        let Some(t) = client.telemetry().expect("telemetry") else {
            continue;
        };
        let seen = monotonic_ns();
        let a = t.actuators[0];
        let enabled = a.state() == Some(ActuatorState::Enabled);
        // The enable takes effect at a cycle boundary: frames before it still say Ready.
        assert!(
            enabled || !was_enabled,
            "actuator 0 left the enabled state (faults {:#x})",
            a.faults
        );
        was_enabled |= enabled;
        let (seq, stamp) = (t.sequence, t.timestamp_ns);
        drop(t);
        if let Some(pos) = pending.iter().position(|&(v, _, _)| v == a.desired_force) {
            // Older pending values were replaced in the daemon's queue by newer ones.
            superseded += pos as u64;
            let (_, sent, sent_seq) = pending.drain(..=pos).next_back().expect("pos");
            to_applied.push(stamp.saturating_sub(sent) as f64);
            to_seen.push(seen.saturating_sub(sent) as f64);
            in_cycles.push((seq - sent_seq) as f64);
        }
        // A force no other setpoint of this run has: 1 N + i mN, 0–10 N, exact in f64.
        i += 1;
        let force = 1.0 + (i % 10_000) as f64 * 1e-3;
        let sent = monotonic_ns();
        client
            .publish(|f| {
                f.set(0, ActuatorSetpoint::force(force));
            })
            .expect("publish");
        pending.push_back((force, sent, seq));
        if pending.len() > 64 {
            pending.pop_front();
        }
    }
    let _ = client.publish(|f| {
        f.set(0, ActuatorSetpoint::force(0.0));
    });
    let _ = client.disable(mask);
    let _ = client.release(mask);
    let rust_applied = report(
        "setpoint publish → applied (frame stamp)",
        &mut to_applied,
        1e-3,
        "µs",
    );
    let rust_seen = report(
        "setpoint publish → client sees it applied",
        &mut to_seen,
        1e-3,
        "µs",
    );
    report(
        "setpoint publish → applied, cycles after",
        &mut in_cycles,
        1.0,
        "cycles",
    );
    println!("  setpoints replaced by a newer one before a cycle took them: {superseded}");

    // Rust and Python side by side: the same loop, the same daemon, one after the other.
    let rust_loop = match impedance_loop(&mut client, mask, LOOP_SECONDS) {
        Ok(l) => l,
        Err(why) => {
            println!("Rust impedance loop not measured: {why}");
            return;
        }
    };
    drop(client);
    println!();
    let python = match python() {
        Ok(p) => p,
        Err(why) => {
            println!("Python side not measured: {why}");
            return;
        }
    };
    let run = |args: &[&str]| -> Result<serde_json::Value, String> {
        let mut c = Command::new(&python.0);
        c.arg(repo().join("python/examples/impedance_loop.py"))
            .args(["--instance", &instance, "--json"])
            .args(args)
            .env("SEA_CLIENT_LIBRARY", &python.1);
        if let Some(root) = &options.root {
            c.env("SEA_IPC_ROOT", root);
        }
        if let Some(prefix) = &options.prefix {
            c.env("SEA_IPC_PREFIX", prefix);
        }
        let out = c
            .output()
            .map_err(|e| format!("run {}: {e}", python.0.display()))?;
        if !out.status.success() {
            return Err(format!(
                "the Python example failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        serde_json::from_slice(&out.stdout).map_err(|e| format!("its output: {e}"))
    };
    let seconds = LOOP_SECONDS.as_secs_f64().to_string();
    let (py_loop, py_view, py_latency) = match (
        run(&["--seconds", &seconds]),
        run(&["--seconds", &seconds, "--view"]),
        run(&["--latency", &cycles.to_string()]),
    ) {
        (Ok(l), Ok(v), Ok(s)) => (l, v, s),
        (Err(e), _, _) | (_, Err(e), _) | (_, _, Err(e)) => {
            println!("Python side not measured: {e}");
            return;
        }
    };
    println!(
        "Rust and Python clients, the same 1 kHz impedance loop ({seconds} s each; Python with \
         telemetry copied (the default) and read in place (view=True)) and setpoint probe, \
         library {}",
        python.1.display()
    );
    // A number of the Python example's summary: `key`, or `key`'s quantile `p`.
    let get = |v: &serde_json::Value, key: &str, p: Option<&str>| {
        let field = &v[key];
        p.map_or(field, |p| &field[p]).as_f64().unwrap_or(f64::NAN)
    };
    println!(
        "{:<44} {:>10} {:>10} {:>8} {:>10} {:>8}",
        "", "Rust", "Py copy", "/Rust", "Py view", "/Rust"
    );
    let loop_rows = [
        ("loop rate, Hz", rust_loop.rate_hz, "rate_hz", None),
        (
            "wake-up interval p50, µs",
            rust_loop.interval.0,
            "interval_us",
            Some("p50"),
        ),
        (
            "wake-up interval p99, µs",
            rust_loop.interval.1,
            "interval_us",
            Some("p99"),
        ),
        (
            "wake-up interval std (jitter), µs",
            rust_loop.interval_std_us,
            "interval_std_us",
            None,
        ),
        (
            "telemetry publish → receive p50, µs",
            rust_loop.receive.0,
            "receive_us",
            Some("p50"),
        ),
        (
            "telemetry publish → receive p99, µs",
            rust_loop.receive.1,
            "receive_us",
            Some("p99"),
        ),
        (
            "frames never seen (of the loop's)",
            rust_loop.missed as f64,
            "missed_frames",
            None,
        ),
    ];
    for (name, rust, key, p) in loop_rows {
        let (copy, view) = (get(&py_loop, key, p), get(&py_view, key, p));
        println!(
            "{name:<44} {rust:>10.1} {copy:>10.1} {:>8.2} {view:>10.1} {:>8.2}",
            copy / rust,
            view / rust
        );
    }
    let setpoint_rows = [
        (
            "setpoint publish → applied p50, µs",
            rust_applied.0,
            "to_applied_us",
            "p50",
        ),
        (
            "setpoint publish → applied p99, µs",
            rust_applied.1,
            "to_applied_us",
            "p99",
        ),
        (
            "setpoint publish → seen applied p50, µs",
            rust_seen.0,
            "to_seen_us",
            "p50",
        ),
        (
            "setpoint publish → seen applied p99, µs",
            rust_seen.1,
            "to_seen_us",
            "p99",
        ),
    ];
    for (name, rust, key, p) in setpoint_rows {
        let copy = get(&py_latency, key, Some(p));
        println!("{name:<44} {rust:>10.1} {copy:>10.1} {:>8.2}", copy / rust);
    }
}

/// How long each language runs the impedance loop.
const LOOP_SECONDS: Duration = Duration::from_secs(5);

/// What the impedance loop achieved.
struct LoopStats {
    rate_hz: f64,
    /// Wake-up interval p50, p99, µs.
    interval: (f64, f64),
    interval_std_us: f64,
    /// Telemetry publish → receive p50, p99, µs.
    receive: (f64, f64),
    missed: u64,
}

/// The Rust twin of python/examples/impedance_loop.py: every cycle, wait, take the frame,
/// command a spring (2000 N/m, 20 N·s/m) towards a 10 mm, 1 Hz sinusoid.
fn impedance_loop(
    client: &mut Client,
    mask: ActuatorMask,
    length: Duration,
) -> Result<LoopStats, String> {
    client.claim(mask).map_err(|e| format!("claim: {e}"))?;
    // A fault latched during the probe before (a late cycle on a loaded machine) is cleared
    // first; one whose cause persists is reported, not hidden.
    let _ = client.clear_faults(mask);
    client.enable(mask).map_err(|e| format!("enable: {e}"))?;
    let (mut intervals, mut receive) = (Vec::new(), Vec::new());
    let (mut last_wake, mut last_seq, mut missed, mut cycles) = (None, None, 0u64, 0u64);
    let start = Instant::now();
    while start.elapsed() < length {
        if !client
            .wait_cycle(Duration::from_millis(100))
            .map_err(|e| format!("wait: {e}"))?
        {
            continue;
        }
        let Some(t) = client.telemetry().map_err(|e| format!("telemetry: {e}"))? else {
            continue;
        };
        let woke = monotonic_ns();
        receive.push(woke.saturating_sub(t.timestamp_ns) as f64);
        if let Some(last) = last_wake {
            intervals.push(woke.saturating_sub(last) as f64);
        }
        last_wake = Some(woke);
        if let Some(last) = last_seq
            && t.sequence > last + 1
        {
            missed += t.sequence - last - 1;
        }
        last_seq = Some(t.sequence);
        drop(t);
        let target = 0.01 * (2.0 * std::f64::consts::PI * start.elapsed().as_secs_f64()).sin();
        client
            .publish(|f| {
                f.set(
                    0,
                    ActuatorSetpoint::impedance(0.0, 2000.0, 20.0, target, 0.0),
                );
            })
            .map_err(|e| format!("publish: {e}"))?;
        cycles += 1;
    }
    let rate_hz = cycles as f64 / start.elapsed().as_secs_f64();
    let _ = client.disable(mask);
    let _ = client.release(mask);
    let mean = intervals.iter().sum::<f64>() / intervals.len().max(1) as f64;
    let var =
        intervals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / intervals.len().max(1) as f64;
    println!("Rust impedance loop ({:.0} s):", length.as_secs_f64());
    let interval = report("  wake-up interval", &mut intervals, 1e-3, "µs");
    let receive = report("  telemetry publish → receive", &mut receive, 1e-3, "µs");
    Ok(LoopStats {
        rate_hz,
        interval,
        interval_std_us: var.sqrt() * 1e-3,
        receive,
        missed,
    })
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

/// The Python with the sea_client package and the libseaclient of this build's profile.
fn python() -> Result<(PathBuf, PathBuf), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    // <target>/<profile>/deps/latency-…
    let profile_dir = exe
        .ancestors()
        .nth(2)
        .ok_or("no target directory")?
        .to_path_buf();
    let release = profile_dir.ends_with("release");
    if release {
        let status = Command::new(env!("CARGO"))
            .args(["build", "--release", "--locked", "-p", "sea-client-c"])
            .current_dir(repo())
            .status()
            .map_err(|e| format!("cargo build -p sea-client-c: {e}"))?;
        if !status.success() {
            return Err(format!("cargo build --release -p sea-client-c: {status}"));
        }
    }
    let library = profile_dir.join("libseaclient.so");
    let python = match std::env::var_os("SEA_BENCH_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => {
            let out = Command::new(repo().join("python/dev-env"))
                .output()
                .map_err(|e| format!("python/dev-env: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "python/dev-env failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
            PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
        }
    };
    if !library.is_file() {
        return Err(format!("{} is absent", library.display()));
    }
    Ok((python, library))
}
