//! `sead --check`: a robot file is validated as start-up would validate it and nothing is
//! started: exit 0 with a summary of what would run, or exit 2 with the errors.

use std::path::PathBuf;
use std::process::{Command, Output};

fn sead_check(config: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sead"))
        .args(["--check", "--config", config])
        .output()
        .expect("run sead --check")
}

fn example(name: &str) -> String {
    format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_good_file_is_summarised_and_exits_0() {
    let out = sead_check(&example("sim-robot.toml"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    // The path is made absolute (what DaemonInfo reports too).
    let first = stdout.lines().next().unwrap_or_default();
    assert!(
        first.starts_with('/') && first.contains("examples/sim-robot.toml: ok: instance \"sim\""),
        "{stdout}"
    );
    assert!(stdout.contains("actuator \"em\": EmTorque"), "{stdout}");
    assert!(stdout.contains("bus \"hydro-bus\""), "{stdout}");
}

#[test]
fn a_bad_file_gives_its_errors_and_exits_2() {
    // The example with the hydraulic PI's K_i above the valve bandwidth (Routh unstable, as
    // in daemon/BAD_CONFIGS.md): sea-config accepts it, the daemon's plan refuses it.
    let text = std::fs::read_to_string(example("sim-robot.toml")).expect("example");
    let bad = text.replacen("ki = 50.0 ", "ki = 900.0", 1);
    assert_ne!(bad, text, "the example's K_i was found");
    let path: PathBuf =
        std::env::temp_dir().join(format!("sead-check-{}.toml", std::process::id()));
    std::fs::write(&path, bad).expect("write the bad file");
    let out = sead_check(&path.to_string_lossy());
    let _ = std::fs::remove_file(&path);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(out.stdout.is_empty(), "nothing summarised");
    assert!(
        stderr.contains("control.ki: gains are unstable: K_i = 900 1/s"),
        "{stderr}"
    );
}
