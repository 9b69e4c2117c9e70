//! `sea doctor` on a real kernel's CAN interfaces (the vcan stage: natively where the kernel
//! has vcan, else in tests/run's QEMU guest): it creates vcan interfaces named as in a
//! robot file of the scenarios ([`sea_hil::robot::em_and_hydro`]: a classic bus and a CAN
//! FD bus), runs the `sea` binary on that file and reads its JSON findings.

use std::process::Command;

use sea_hil::bins::workspace_bin;
use sea_hil::robot::em_and_hydro;
use serde_json::Value;

/// The interfaces the test creates: the robot file's classic bus and its CAN FD bus (names
/// apart from tests/scripts/vcan-up's vcan0–vcan3, which other tests use).
const CLASSIC: &str = "seadoc0";
const FD: &str = "seadoc1";

/// Runs `ip ARGS`, panicking with its error (the test needs root and a kernel with vcan).
fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("run ip (iproute2: apt install iproute2)");
    assert!(
        out.status.success(),
        "`ip {}` failed: {} (needs root and the vcan module)",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The test's vcan interfaces, deleted on drop.
struct Interfaces;

impl Interfaces {
    /// The classic one with MTU 16 and up, the FD one (a new vcan has MTU 72) down.
    fn create() -> Self {
        for i in [CLASSIC, FD] {
            let _ = Command::new("ip").args(["link", "del", "dev", i]).output();
            ip(&["link", "add", "dev", i, "type", "vcan"]);
        }
        ip(&["link", "set", CLASSIC, "mtu", "16"]);
        ip(&["link", "set", CLASSIC, "up"]);
        Self
    }
}

impl Drop for Interfaces {
    fn drop(&mut self) {
        for i in [CLASSIC, FD] {
            let _ = Command::new("ip").args(["link", "del", "dev", i]).output();
        }
    }
}

/// `sea doctor --json --config FILE`: the report and the exit code.
fn doctor(config: &std::path::Path) -> (Value, i32) {
    let out = Command::new(workspace_bin("sea"))
        .args(["doctor", "--json", "--config"])
        .arg(config)
        .output()
        .expect("run sea doctor");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "sea doctor printed no JSON ({e}): {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (report, out.status.code().expect("sea doctor exited"))
}

/// The findings about interface `i`: (check, verdict, found).
fn about(report: &Value, i: &str) -> Vec<(String, String, String)> {
    report["findings"]
        .as_array()
        .expect("findings")
        .iter()
        .filter(|f| {
            f["subject"]
                .as_str()
                .is_some_and(|s| s.starts_with(&format!("{i} ")))
        })
        .map(|f| {
            let s = |k: &str| f[k].as_str().unwrap_or_default().to_owned();
            (s("check"), s("verdict"), s("found"))
        })
        .collect()
}

/// The exit code follows the verdicts: 1 with any fail, else 0.
fn assert_exit_follows(report: &Value, code: i32) {
    let fails = report["findings"]
        .as_array()
        .expect("findings")
        .iter()
        .filter(|f| f["verdict"] == "fail")
        .count();
    assert_eq!(
        report["summary"]["fail"].as_u64(),
        Some(fails as u64),
        "{report:#}"
    );
    assert_eq!(code, i32::from(fails > 0), "{report:#}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_doctor_checks_the_robot_files_interfaces() {
    let _interfaces = Interfaces::create();
    let dir = std::env::temp_dir().join(format!("sea-doctor-guest-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let config = dir.join("robot.toml");
    std::fs::write(&config, em_and_hydro("doctor", CLASSIC, FD)).expect("write the robot file");

    // The FD bus's interface is down: that check fails, and so the exit code is 1.
    let (report, code) = doctor(&config);
    let fd = about(&report, FD);
    assert!(
        fd.iter()
            .any(|(c, v, found)| c == "can-up" && v == "fail" && found.contains("is down")),
        "{fd:#?}"
    );
    assert_eq!(code, 1, "{report:#}");
    assert_exit_follows(&report, code);

    // Both up: every CAN check passes, the bit timing is not applicable on vcan.
    ip(&["link", "set", FD, "up"]);
    let (report, code) = doctor(&config);
    for (i, mtu) in [(CLASSIC, 16), (FD, 72)] {
        let found = about(&report, i);
        let checks: Vec<&str> = found.iter().map(|(c, _, _)| c.as_str()).collect();
        assert_eq!(
            checks,
            [
                "can-present",
                "can-type",
                "can-up",
                "can-bitrate",
                "can-data-bitrate",
                "can-restart",
                "can-txqueuelen"
            ],
            "{found:#?}"
        );
        for (check, verdict, text) in &found {
            assert_eq!(verdict, "ok", "{i} {check}: {text}");
        }
        let text = |c: &str| &found.iter().find(|(k, _, _)| k == c).expect("the check").2;
        assert!(
            text("can-type").contains(&format!("MTU {mtu}")),
            "{found:#?}"
        );
        assert!(
            text("can-bitrate").contains("virtual interface (vcan): bit rate not applicable"),
            "{found:#?}"
        );
        assert!(text("can-restart").contains("not applicable"), "{found:#?}");
    }
    assert_exit_follows(&report, code);
    println!(
        "{}",
        serde_json::to_string_pretty(&report).unwrap_or_default()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
