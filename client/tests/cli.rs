//! The `sea` subcommands run as processes against the real `sead --sim` (tests/common), their
//! `--json` output parsed and checked; errors and exit codes without a daemon.
//!
//! The daemon-facing subcommands share one daemon, in one test, in order (each sead start
//! costs a bring-up on a shared 2-core machine). Needs `cargo build -p sead` first.

mod common;

use common::{IpcEnv, SimDaemon, describe, json, workspace_path};
use sea_client::cli::step::{predicted_step, step_metrics};
use sea_config::RobotConfig;
use sea_protocol::shm::CONTRACT_VERSION;
use sea_record::{Recorded, read_file};
use serde_json::Value;

fn temp_file(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("sea-cli-{}-{name}", std::process::id()))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn every_subcommand_against_sead_sim() {
    let sim = SimDaemon::start();
    let pid = sim.pid();

    // status: the daemon and both actuators, ready and unowned.
    let s = json(&sim.sea(&["status", "--json"]));
    assert_eq!(s["instance"], "sim", "{s}");
    assert_eq!(s["daemon_pid"], pid, "{s}");
    assert_eq!(s["contract_version"], CONTRACT_VERSION, "{s}");
    // The robot file sead --sim runs (SimDaemon's copy of sim-robot.toml), named by its
    // absolute path.
    let robot = s["robot_file"].as_str().unwrap_or_default();
    assert!(
        robot.starts_with('/') && robot.ends_with("/sim-robot.toml"),
        "{s}"
    );
    assert!((f(&s["period_s"]) - 1e-3).abs() < 1e-12, "{s}");
    assert!(s["timing"]["cycle"].as_u64().unwrap() > 0, "{s}");
    assert!(s["degraded"].is_array(), "{s}");
    let names: Vec<&str> = s["actuators"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["em", "hydro"]);
    for a in s["actuators"].as_array().unwrap() {
        assert_eq!(a["state"], "ready", "{a}");
        assert_eq!(a["owner"], Value::Null, "{a}");
        assert_eq!(a["faults"], serde_json::json!([]), "{a}");
    }
    let text = sim.sea(&["status"]);
    assert!(text.status.success(), "{}", describe(&text));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("em") && text.contains("hydro") && text.contains("ready"),
        "{text}"
    );

    // top: 3 frames as JSON lines, cycles increasing; the drawn view clears the screen.
    let out = sim.sea(&["top", "--count", "3", "--json", "--interval", "0.05"]);
    assert!(out.status.success(), "{}", describe(&out));
    let cycles: Vec<u64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["timing"]["cycle"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(cycles.len(), 3, "{}", describe(&out));
    assert!(cycles.windows(2).all(|w| w[1] > w[0]), "{cycles:?}");
    let out = sim.sea(&["top", "--count", "2", "--interval", "0.05"]);
    assert!(out.status.success(), "{}", describe(&out));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout)
            .matches("\x1b[H\x1b[2J")
            .count(),
        2
    );

    // set: 0.5 s at 50 N; the last frame shows 50 N desired and close to it measured.
    let config = RobotConfig::from_file(workspace_path("examples/sim-robot.toml")).unwrap();
    let v = json(&sim.sea(&["set", "em", "50", "--for", "0.5", "--json"]));
    assert_eq!(v["actuator"], "em");
    assert_eq!(v["stopped_by"], "duration");
    assert!(v["published"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(f(&v["last"]["desired_force_n"]), 50.0, "{v}");
    // Settled after ≥ 0.4 s (the loop settles in ~50 ms): the model's final value within
    // 2 % + 2 N (sensor quantisation and the emulated drive's noise).
    let settled = *predicted_step(&config, 0, 50.0, 400)
        .unwrap()
        .last()
        .unwrap();
    let measured = f(&v["last"]["measured_force_n"]);
    assert!(
        (measured - settled).abs() <= 0.02 * 50.0 + 2.0,
        "measured {measured} N, model {settled} N"
    );
    // set with an impedance: kp = 1000 N/m about x = 0 on a fixed load is F ≈ force_ff.
    let v = json(&sim.sea(&[
        "set", "em", "30", "--kp", "1000", "--kd", "10", "--for", "0.3", "--json",
    ]));
    assert_eq!(v["setpoint"]["mode"], "impedance", "{v}");
    assert_eq!(f(&v["setpoint"]["kp_n_m"]), 1000.0);

    // enable: both held enabled for 0.2 s, then released: ready again.
    let v = json(&sim.sea(&["enable", "em", "hydro", "--for", "0.2", "--json"]));
    assert_eq!(v["actuators"], serde_json::json!(["em", "hydro"]), "{v}");
    assert_eq!(v["stopped_by"], "duration");
    let s = json(&sim.sea(&["status", "--json"]));
    for a in s["actuators"].as_array().unwrap() {
        assert_eq!(a["state"], "ready", "released after enable: {a}");
        assert_eq!(a["owner"], Value::Null, "{a}");
    }

    // step: the measured figures against the model's.
    let csv = temp_file("step.csv");
    let robot = workspace_path("examples/sim-robot.toml");
    let v = json(&sim.sea(&[
        "step",
        "em",
        "5",
        "--duration",
        "0.4",
        "--csv",
        csv.to_str().unwrap(),
        "--config",
        robot.to_str().unwrap(),
        "--json",
    ]));
    let m = &v["measured"];
    let p = &v["predicted"];
    eprintln!("sea step em 5 (small: linear, unsaturated): measured {m}, predicted {p}");
    // Rise time: within 30 % + 2 ms of the model's (one period of phase between the
    // emulated drive and the loop, and the step cycle is the first *received* frame).
    let (rm, rp) = (f(&m["rise_time_s"]), f(&p["rise_time_s"]));
    assert!((rm - rp).abs() <= 0.3 * rp + 2e-3, "rise {rm} s vs {rp} s");
    // Overshoot within 5 percentage points; final value within 2 % + 0.6 N (two sensor
    // counts of 0.29 N).
    assert!(
        (f(&m["overshoot_percent"]) - f(&p["overshoot_percent"])).abs() <= 5.0,
        "{m} {p}"
    );
    assert!(
        (f(&m["final_n"]) - f(&p["final_n"])).abs() <= 0.02 * 5.0 + 0.6,
        "{m} {p}"
    );
    // The frames and the missed cycles add up to the step's length in cycles (0.4 s).
    let frames = v["frames"].as_u64().unwrap() + v["missed_cycles"].as_u64().unwrap();
    assert!((380..=420).contains(&frames), "{v}");
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert!(
        rows.starts_with("t_s,cycle,phase,desired_force_n,measured_force_n"),
        "{rows}"
    );
    assert!(rows.lines().count() > 200, "{} rows", rows.lines().count());
    let _ = std::fs::remove_file(&csv);
    // step_metrics is what computes "measured": consistent with the model's curve itself
    // (the same 5 N step; the JSON carries 12 significant digits: 1e-12 s of 2 ms).
    let y = predicted_step(&config, 0, 5.0, 400).unwrap();
    let t: Vec<f64> = (0..400).map(|k| f64::from(k) / 1e3).collect();
    let pm = step_metrics(&t, &y, 0.0, 5.0);
    assert!((pm.rise_time_s.unwrap() - rp).abs() < 1e-12, "{pm:?} {rp}");

    // clear and disable: claim, act, release.
    let v = json(&sim.sea(&["clear", "em", "--json"]));
    assert_eq!(v["cleared"][0]["actuator"], "em", "{v}");
    assert_eq!(
        v["cleared"][0]["faults_after"],
        serde_json::json!([]),
        "{v}"
    );
    let v = json(&sim.sea(&["disable", "hydro", "--json"]));
    assert_eq!(v["disabled"][0]["actuator"], "hydro", "{v}");
    assert_eq!(v["disabled"][0]["state"], "ready", "{v}");

    // record: 2 s of telemetry, read back: every frame the recorder wrote is in the file,
    // in order, and written + missed covers the span of cycles.
    let mcap = temp_file("rec.mcap");
    let v = json(&sim.sea(&[
        "record",
        mcap.to_str().unwrap(),
        "--duration",
        "2",
        "--json",
    ]));
    let written = v["frames_written"].as_u64().unwrap();
    let missed = v["missed_cycles"].as_u64().unwrap();
    let (first, last) = (
        v["first_cycle"].as_u64().unwrap(),
        v["last_cycle"].as_u64().unwrap(),
    );
    assert_eq!(v["dropped_by_writer"], 0, "{v}");
    assert_eq!(written + missed, last - first + 1, "{v}");
    // 2 s at 1 kHz: at least 1 s worth received even on a loaded machine.
    assert!(written >= 1000, "{v}");
    let mut seqs = Vec::new();
    let summary = read_file(&mcap, |r| {
        if let Recorded::Telemetry { frame, .. } = r {
            seqs.push(frame.sequence);
        }
    })
    .unwrap();
    assert_eq!(summary.tail_error, None);
    assert_eq!(seqs.len() as u64, written);
    assert_eq!((seqs[0], *seqs.last().unwrap()), (first, last));
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    eprintln!("sea record 2 s: {written} frames written, {missed} cycles missed");
    let _ = std::fs::remove_file(&mcap);

    // An actuator the daemon does not have: exit 1, the known ones listed.
    let out = sim.sea(&["set", "knee", "1", "--for", "0.1"]);
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("knee") && err.contains("em, hydro"), "{err}");
}

#[test]
fn help_documents_the_exit_codes() {
    let out = IpcEnv::new().sea(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "Exit codes",
        "3  the daemon is not running",
        "4  the daemon refused",
        "5  the daemon speaks another contract version",
        "status",
        "top",
        "step",
        "record",
        "sim",
    ] {
        assert!(help.contains(needle), "{needle:?} missing from:\n{help}");
    }
}

#[test]
fn without_a_daemon_every_daemon_command_says_how_to_start_it() {
    let env = IpcEnv::new();
    for args in [
        &["status", "--json"][..],
        &["top", "--count", "1", "--json"],
        &["set", "em", "1", "--for", "0.1", "--json"],
        &["enable", "em", "--for", "0.1", "--json"],
        &["disable", "em", "--json"],
        &["clear", "em", "--json"],
        &["step", "em", "10", "--json"],
        &["record", "/nonexistent/never.mcap", "--json"],
    ] {
        let e = common::absent_error(&env, args);
        assert!(e["message"].as_str().unwrap().contains("sead --sim"), "{e}");
    }
}

#[test]
fn sim_without_can_says_what_to_do() {
    let env = IpcEnv::new();
    let robot = workspace_path("examples/sim-robot.toml");
    let out = env.sea(&[
        "sim",
        "--bus",
        "vcan-absent",
        "--config",
        robot.to_str().unwrap(),
        "--bus-name",
        "em-bus",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot open \"vcan-absent\"") && err.contains("sead --sim"),
        "{err}"
    );
    // Its arguments are sea-sim's: a bad pacing is a usage error.
    let out = env.sea(&[
        "sim",
        "--bus",
        "vcan0",
        "--config",
        robot.to_str().unwrap(),
        "--pacing",
        "sometimes",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    // Two buses and none on the interface: it asks for --bus-name and lists them.
    let out = env.sea(&["sim", "--bus", "vcan9", "--config", robot.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--bus-name") && err.contains("em-bus") && err.contains("hydro-bus"),
        "{err}"
    );
}
