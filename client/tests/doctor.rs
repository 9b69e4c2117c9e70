//! `sea doctor`: every check's ok and failing cases on fake host trees (`Host` under a
//! temporary root, as `sea doctor --root DIR` reads it), and the real binary on this
//! machine.
//!
//! The fake tree starts fit — a PREEMPT_RT kernel, CPU 1 isolated and tickless with the
//! performance governor, user and group `sead`, the repository's own `systemd/sead.service`
//! installed, can0 (classic, 1 Mbit/s) and can1 (CAN FD, 1/5 Mbit/s) up with restart-ms
//! 100, `/run/sea` 2770 of group sead — and each test breaks one thing and asserts the
//! verdict of the check that reads it.

use std::fs;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sea_client::doctor::{self, Finding, Host, Verdict, Wants};
use sea_config::RobotConfig;
use serde_json::{Value, json};

/// `examples/sim-robot.toml` with the RT thread on CPU 1 and its buses on can0 (classic)
/// and can1 (CAN FD).
fn robot_text() -> String {
    let text = fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sim-robot.toml"),
    )
    .expect("examples/sim-robot.toml");
    assert!(text.contains("interface = \"vcan0\"") && text.contains("priority = 80"));
    text.replace("priority = 80", "priority = 80\ncpu = 1")
        .replace("interface = \"vcan0\"", "interface = \"can0\"")
        .replace("interface = \"vcan1\"", "interface = \"can1\"")
}

fn wants() -> Wants {
    let config =
        RobotConfig::parse(&robot_text(), "robot.toml").expect("the test robot file validates");
    Wants::from_config(&config, "sead", "sead.service")
}

/// iproute2's JSON for a CAN interface, in the shape `ip -details -json link show` prints
/// it (see the captures in the crate's `doctor::iplink` tests).
fn ip_json(
    name: &str,
    kind: &str,
    state: &str,
    restart_ms: u32,
    bitrate: u32,
    data: Option<u32>,
) -> Value {
    let mut info = json!({
        "ctrlmode": if data.is_some() { json!(["FD"]) } else { json!([]) },
        "state": state,
        "berr_counter": { "tx": 0, "rx": 0 },
        "restart_ms": restart_ms,
        "bittiming": { "bitrate": bitrate, "sample_point": "0.875" },
    });
    if let Some(d) = data {
        info["data_bittiming"] = json!({ "bitrate": d, "sample_point": "0.750" });
    }
    let linkinfo = if kind == "can" {
        json!({ "info_kind": "can", "info_data": info })
    } else {
        json!({ "info_kind": kind })
    };
    json!([{ "ifname": name, "flags": ["NOARP", "UP", "LOWER_UP", "ECHO"], "txqlen": 1024,
             "link_type": "can", "linkinfo": linkinfo }])
}

/// A fake host tree under a temporary directory, removed on drop.
struct Tree {
    root: PathBuf,
}

impl Tree {
    /// A fit host (see the module docs).
    fn fit(name: &str) -> Self {
        let root = std::env::temp_dir().join(format!("sea-doctor-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        fs::create_dir_all(&root).unwrap();
        let t = Self { root };
        let gid = fs::metadata(&t.root).unwrap().gid();
        t.write("/sys/kernel/realtime", "1\n");
        t.write("/proc/sys/kernel/osrelease", "6.1.0-28-rt-amd64\n");
        t.write(
            "/proc/sys/kernel/version",
            "#1 SMP PREEMPT_RT Debian 6.1.119-1 (2024-11-22)\n",
        );
        t.write("/sys/devices/system/cpu/online", "0-3\n");
        t.write("/sys/devices/system/cpu/isolated", "1\n");
        t.write("/sys/devices/system/cpu/nohz_full", "1\n");
        t.write(
            "/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
            "performance\n",
        );
        t.write(
            "/etc/passwd",
            "root:x:0:0:root:/root:/bin/bash\nsead:x:990:990::/:/usr/sbin/nologin\n",
        );
        t.write("/etc/group", &format!("root:x:0:\nsead:x:{gid}:\n"));
        t.write("/proc/self/status", "Name:\tsea\nUid:\t0\t0\t0\t0\n");
        t.write("/proc/self/limits", &limits(0, "8388608"));
        let unit = fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../systemd/sead.service"),
        )
        .expect("systemd/sead.service");
        t.write("/usr/lib/systemd/system/sead.service", &unit);
        t.interface(
            "can0",
            16,
            ip_json("can0", "can", "ERROR-ACTIVE", 100, 1_000_000, None),
        );
        t.interface(
            "can1",
            72,
            ip_json(
                "can1",
                "can",
                "ERROR-ACTIVE",
                100,
                1_000_000,
                Some(5_000_000),
            ),
        );
        t.ipc_root("/run/sea", 0o2770);
        t
    }

    fn path(&self, abs: &str) -> PathBuf {
        self.root.join(abs.trim_start_matches('/'))
    }

    fn write(&self, abs: &str, text: &str) {
        let p = self.path(abs);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(p, text).unwrap();
    }

    fn remove(&self, abs: &str) {
        let p = self.path(abs);
        if p.is_dir() {
            fs::remove_dir_all(p).unwrap();
        } else {
            fs::remove_file(p).unwrap();
        }
    }

    /// A CAN interface up, with its sysfs files and its `ip` capture.
    fn interface(&self, name: &str, mtu: u32, ip: Value) {
        let d = format!("/sys/class/net/{name}");
        self.write(&format!("{d}/type"), "280\n");
        self.write(&format!("{d}/mtu"), &format!("{mtu}\n"));
        self.write(&format!("{d}/flags"), "0x40081\n");
        self.write(&format!("{d}/operstate"), "up\n");
        self.write(&format!("{d}/tx_queue_len"), "1024\n");
        self.write(&format!("/ip-details/{name}.json"), &ip.to_string());
    }

    fn ipc_root(&self, abs: &str, mode: u32) {
        let p = self.path(abs);
        fs::create_dir_all(&p).unwrap();
        fs::set_permissions(&p, fs::Permissions::from_mode(mode)).unwrap();
    }

    fn host(&self) -> Host {
        Host::new(&self.root)
    }

    fn inspect(&self) -> Vec<Finding> {
        doctor::inspect(&self.host(), &wants())
    }

    /// The one finding of `check` (about `subject`, when given).
    fn finding(&self, check: &str, subject: &str) -> Finding {
        let all = self.inspect();
        let mut matching = all
            .iter()
            .filter(|f| f.check == check && f.subject.starts_with(subject));
        let f = matching
            .next()
            .unwrap_or_else(|| panic!("no {check} {subject} finding in {all:#?}"));
        assert!(
            matching.next().is_none(),
            "several {check} {subject} findings: {all:#?}"
        );
        f.clone()
    }
}

impl Drop for Tree {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.root);
    }
}

/// `/proc/self/limits` text with these RLIMIT_RTPRIO and RLIMIT_MEMLOCK (both soft and
/// hard), in the kernel's layout.
fn limits(rtprio: u32, memlock: &str) -> String {
    format!(
        "Limit                     Soft Limit           Hard Limit           Units     \n\
         Max locked memory         {memlock:<20} {memlock:<20} bytes     \n\
         Max realtime priority     {rtprio:<20} {rtprio:<20} \n"
    )
}

fn assert_verdict(f: &Finding, verdict: Verdict, found: &str, fix: &str) {
    assert_eq!(f.verdict, verdict, "{f:#?}");
    assert!(
        f.found.contains(found),
        "found {:?} lacks {found:?}",
        f.found
    );
    assert!(f.fix.contains(fix), "fix {:?} lacks {fix:?}", f.fix);
}

#[test]
fn a_fit_host_passes_every_check_and_the_binary_exits_0() {
    let t = Tree::fit("fit");
    let findings = t.inspect();
    let checks: Vec<String> = findings
        .iter()
        .map(|f| {
            format!(
                "{} {}",
                f.check,
                f.subject.split(' ').next().unwrap_or_default()
            )
        })
        .collect();
    let per_bus = |i: &str| {
        [
            "can-present",
            "can-type",
            "can-up",
            "can-bitrate",
            "can-data-bitrate",
            "can-restart",
            "can-txqueuelen",
        ]
        .map(|c| format!("{c} {i}"))
    };
    let mut expected: Vec<String> = [
        "preemption ",
        "rt-cpu CPU",
        "cpu-governor CPU",
        "service-user ",
        "service-unit sead.service",
        "rlimit-rtprio sead",
        "rlimit-memlock sead",
    ]
    .map(str::to_owned)
    .to_vec();
    expected.extend(per_bus("can0"));
    expected.extend(per_bus("can1"));
    expected.push("ipc-root /run/sea".into());
    assert_eq!(checks, expected);
    for f in &findings {
        assert_eq!(f.verdict, Verdict::Ok, "{f:#?}");
        assert!(f.fix.is_empty(), "{f:#?}");
    }
    assert_eq!(doctor::tally(&findings), (findings.len(), 0, 0));

    let out = sea_doctor(&t, &robot_file(&t), &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&format!(
            "sea doctor: {} ok, 0 warn, 0 fail",
            findings.len()
        )),
        "{stdout}"
    );
}

/// The robot file of [`robot_text`], written beside the fake tree.
fn robot_file(t: &Tree) -> PathBuf {
    let p = t.root.with_extension("toml");
    fs::write(&p, robot_text()).unwrap();
    p
}

fn sea_doctor(t: &Tree, robot: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sea"))
        .arg("doctor")
        .arg("--config")
        .arg(robot)
        .arg("--root")
        .arg(&t.root)
        .args(extra)
        .output()
        .expect("run sea doctor")
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_kernel_without_preempt_rt_fails_and_one_naming_it_in_uname_passes() {
    let t = Tree::fit("preempt");
    t.remove("/sys/kernel/realtime");
    t.write(
        "/proc/sys/kernel/version",
        "#1 SMP PREEMPT_DYNAMIC Debian 6.1.119-1\n",
    );
    assert_verdict(
        &t.finding("preemption", ""),
        Verdict::Fail,
        "not PREEMPT_RT",
        "apt install linux-image-rt-amd64",
    );
    t.write("/sys/kernel/realtime", "0\n");
    assert_verdict(
        &t.finding("preemption", ""),
        Verdict::Fail,
        "/sys/kernel/realtime is 0",
        "reboot",
    );
    t.remove("/sys/kernel/realtime");
    t.write(
        "/proc/sys/kernel/version",
        "#1 SMP PREEMPT_RT Debian 6.1.119-1\n",
    );
    assert_verdict(&t.finding("preemption", ""), Verdict::Ok, "PREEMPT_RT", "");
}

#[test]
fn the_rt_cpu_must_be_online_isolated_and_tickless() {
    let t = Tree::fit("rtcpu");
    t.write("/sys/devices/system/cpu/isolated", "2-3\n");
    assert_verdict(
        &t.finding("rt-cpu", "CPU 1"),
        Verdict::Fail,
        "not isolated (isolated CPUs: 2,3)",
        "isolcpus=1 nohz_full=1 rcu_nocbs=1",
    );
    t.write("/sys/devices/system/cpu/isolated", "\n");
    assert_verdict(
        &t.finding("rt-cpu", "CPU 1"),
        Verdict::Fail,
        "isolated CPUs: none",
        "isolcpus=1",
    );
    t.write("/sys/devices/system/cpu/isolated", "1\n");
    t.write("/sys/devices/system/cpu/nohz_full", "\n");
    assert_verdict(
        &t.finding("rt-cpu", "CPU 1"),
        Verdict::Warn,
        "not nohz_full",
        "nohz_full=1",
    );
    t.remove("/sys/devices/system/cpu/nohz_full");
    assert_verdict(
        &t.finding("rt-cpu", "CPU 1"),
        Verdict::Warn,
        "this kernel has no nohz_full",
        "nohz_full=1",
    );
    t.write("/sys/devices/system/cpu/online", "0\n");
    assert_verdict(
        &t.finding("rt-cpu", "CPU 1"),
        Verdict::Fail,
        "online CPUs are 0",
        "set rt.cpu",
    );

    // A file that pins no CPU: a warning, and the governor of every online CPU is checked.
    let config = RobotConfig::parse(&robot_text().replace("cpu = 1\n", ""), "robot.toml").unwrap();
    let unpinned = Wants::from_config(&config, "sead", "sead.service");
    t.write("/sys/devices/system/cpu/online", "0-1\n");
    let f = doctor::checks::rt_cpu(&t.host(), &unpinned);
    assert_verdict(&f, Verdict::Warn, "pins the RT thread to no CPU", "cpu = N");
    let g = doctor::checks::governor(&t.host(), &unpinned);
    assert_verdict(
        &g,
        Verdict::Warn,
        "CPU 0: no cpufreq, CPU 1: performance",
        "cpupower frequency-set -g performance",
    );
}

#[test]
fn a_governor_other_than_performance_warns_and_no_cpufreq_says_so() {
    let t = Tree::fit("governor");
    t.write(
        "/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
        "powersave\n",
    );
    assert_verdict(
        &t.finding("cpu-governor", "CPU 1"),
        Verdict::Warn,
        "CPU 1: powersave",
        "cpupower frequency-set -g performance",
    );
    t.remove("/sys/devices/system/cpu/cpu1/cpufreq");
    assert_verdict(
        &t.finding("cpu-governor", "CPU 1"),
        Verdict::Warn,
        "no cpufreq",
        "firmware",
    );
}

#[test]
fn a_missing_user_or_group_fails() {
    let t = Tree::fit("user");
    t.write("/etc/passwd", "root:x:0:0:root:/root:/bin/bash\n");
    assert_verdict(
        &t.finding("service-user", ""),
        Verdict::Fail,
        "no user sead",
        "systemd-sysusers",
    );
    t.write("/etc/group", "root:x:0:\n");
    assert_verdict(
        &t.finding("service-user", ""),
        Verdict::Fail,
        "no user sead and no group sead",
        "sysusers.d/sead.conf",
    );
}

#[test]
fn the_units_limits_decide_and_etc_and_drop_ins_override_the_shipped_unit() {
    let t = Tree::fit("limits");
    let shipped = "/usr/lib/systemd/system/sead.service";
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Ok,
        "LimitRTPRIO=95",
        "",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Ok,
        "LimitMEMLOCK=infinity",
        "",
    );

    // A drop-in lowers the priority limit below rt.priority 80.
    t.write(
        "/etc/systemd/system/sead.service.d/50-low.conf",
        "[Service]\nLimitRTPRIO=50\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Fail,
        "LimitRTPRIO=50: 50, ≥ rt.priority 80 needed",
        "LimitRTPRIO=95",
    );
    assert_verdict(
        &t.finding("service-unit", "sead.service"),
        Verdict::Ok,
        "50-low.conf",
        "",
    );
    t.remove("/etc/systemd/system/sead.service.d");

    // A unit in /etc replaces the shipped one: no limits at all → systemd's defaults.
    t.write(
        "/etc/systemd/system/sead.service",
        "[Service]\nUser=sead\nGroup=sead\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Fail,
        "no LimitRTPRIO=, so systemd's default: 0",
        "systemctl edit sead.service",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Fail,
        "8388608, unlimited needed",
        "LimitMEMLOCK=infinity",
    );
    t.write(
        "/etc/systemd/system.conf",
        "[Manager]\nDefaultLimitRTPRIO=99\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Ok,
        "DefaultLimitRTPRIO (system.conf and its drop-ins): 99",
        "",
    );

    // A finite soft limit under an unlimited hard one is enough (sead raises it); a finite
    // hard one is not, however large.
    t.write(
        "/etc/systemd/system/sead.service",
        "[Service]\nLimitMEMLOCK=8M:infinity\n",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Ok,
        "8388608 (hard unlimited)",
        "",
    );
    t.write(
        "/etc/systemd/system/sead.service",
        "[Service]\nLimitMEMLOCK=1G\n",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Fail,
        "1073741824, unlimited needed: sead locks no memory",
        "",
    );
    t.write(
        "/etc/systemd/system/sead.service",
        "[Service]\nLimitMEMLOCK=lots\n",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Fail,
        "LimitMEMLOCK=lots is not a limit",
        "",
    );
    t.remove("/etc/systemd/system/sead.service");

    // A unit that runs as another user than the one checked.
    t.write(
        "/etc/systemd/system/sead.service.d/user.conf",
        "[Service]\nUser=robot\n",
    );
    assert_verdict(
        &t.finding("service-unit", "sead.service"),
        Verdict::Warn,
        "User=robot",
        "--user robot",
    );
    t.remove("/etc/systemd/system/sead.service.d");

    // No unit: this process's own limits decide when it runs as sead, else it cannot tell.
    t.remove(shipped);
    assert_verdict(
        &t.finding("service-unit", "sead.service"),
        Verdict::Warn,
        "not installed",
        "/usr/lib/systemd/system/",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Warn,
        "cannot be told",
        "sudo -u sead",
    );
    t.write(
        "/proc/self/status",
        "Name:\tsea\nUid:\t990\t990\t990\t990\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Fail,
        "this process (user sead): 0, ≥ rt.priority 80 needed",
        "sead - rtprio 95",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Fail,
        "8388608",
        "sead - memlock unlimited",
    );
    t.write("/proc/self/limits", &limits(95, "unlimited"));
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Ok,
        "this process (user sead): 95",
        "",
    );
    assert_verdict(
        &t.finding("rlimit-memlock", "sead"),
        Verdict::Ok,
        "unlimited",
        "",
    );
}

#[test]
fn an_absent_interface_is_one_failure_and_a_wrong_kind_or_mtu_fails() {
    let t = Tree::fit("iface");
    t.remove("/sys/class/net/can0");
    let all = t.inspect();
    let can0: Vec<&Finding> = all
        .iter()
        .filter(|f| f.subject.starts_with("can0"))
        .collect();
    assert_eq!(can0.len(), 1, "{can0:#?}");
    assert_verdict(
        can0[0],
        Verdict::Fail,
        "no interface can0",
        "connect the CAN adapter",
    );
    assert_eq!(can0[0].check, "can-present");

    t.write("/sys/class/net/can1/type", "1\n");
    assert_verdict(
        &t.finding("can-type", "can1"),
        Verdict::Fail,
        "not a CAN interface (type 1",
        "",
    );
    t.write("/sys/class/net/can1/type", "280\n");
    t.write("/sys/class/net/can1/mtu", "16\n");
    assert_verdict(
        &t.finding("can-type", "can1"),
        Verdict::Fail,
        "MTU 16",
        "fd on",
    );
}

#[test]
fn an_interface_down_or_bus_off_fails_and_error_passive_warns() {
    let t = Tree::fit("up");
    t.write("/sys/class/net/can0/flags", "0x40080\n");
    t.write("/sys/class/net/can0/operstate", "down\n");
    assert_verdict(
        &t.finding("can-up", "can0"),
        Verdict::Fail,
        "can0 is down (operstate down",
        "ip link set can0 up",
    );
    t.write("/sys/class/net/can0/flags", "0x40081\n");
    t.interface(
        "can0",
        16,
        ip_json("can0", "can", "BUS-OFF", 100, 1_000_000, None),
    );
    assert_verdict(
        &t.finding("can-up", "can0"),
        Verdict::Fail,
        "controller is BUS-OFF",
        "type can restart",
    );
    t.interface(
        "can0",
        16,
        ip_json("can0", "can", "ERROR-PASSIVE", 100, 1_000_000, None),
    );
    assert_verdict(
        &t.finding("can-up", "can0"),
        Verdict::Warn,
        "ERROR-PASSIVE",
        "termination",
    );
}

#[test]
fn bit_rates_and_restart_ms_must_be_the_files() {
    let t = Tree::fit("timing");
    t.interface(
        "can0",
        16,
        ip_json("can0", "can", "ERROR-ACTIVE", 0, 500_000, None),
    );
    assert_verdict(
        &t.finding("can-bitrate", "can0"),
        Verdict::Fail,
        "bit rate 500000 bit/s, the file's bus em-bus has 1000000",
        "type can bitrate 1000000 restart-ms 100",
    );
    assert_verdict(
        &t.finding("can-restart", "can0"),
        Verdict::Fail,
        "restart-ms 0",
        "restart-ms 100",
    );
    assert_verdict(
        &t.finding("can-data-bitrate", "can0"),
        Verdict::Ok,
        "classic CAN bus",
        "",
    );
    t.interface(
        "can1",
        72,
        ip_json(
            "can1",
            "can",
            "ERROR-ACTIVE",
            100,
            1_000_000,
            Some(2_000_000),
        ),
    );
    assert_verdict(
        &t.finding("can-data-bitrate", "can1"),
        Verdict::Fail,
        "data bit rate 2000000 bit/s; the file's bus hydro-bus is CAN FD at 5000000",
        "dbitrate 5000000 fd on",
    );
    t.interface(
        "can1",
        72,
        ip_json("can1", "can", "ERROR-ACTIVE", 100, 1_000_000, None),
    );
    assert_verdict(
        &t.finding("can-data-bitrate", "can1"),
        Verdict::Fail,
        "CAN FD off",
        "fd on",
    );
    t.remove("/ip-details/can1.json");
    assert_verdict(
        &t.finding("can-bitrate", "can1"),
        Verdict::Fail,
        "cannot read the controller's settings",
        "iproute2",
    );
}

#[test]
fn vcan_has_no_bit_timing_to_check() {
    let t = Tree::fit("vcan");
    t.interface("can1", 72, ip_json("can1", "vcan", "", 0, 0, None));
    for check in ["can-bitrate", "can-data-bitrate", "can-restart"] {
        assert_verdict(
            &t.finding(check, "can1"),
            Verdict::Ok,
            "virtual interface (vcan)",
            "",
        );
        assert!(t.finding(check, "can1").found.contains("not applicable"));
    }
}

#[test]
fn the_transmit_queue_must_hold_one_cycles_frames() {
    let t = Tree::fit("queue");
    // One drive on em-bus: SYNC + its RPDO + sead's heartbeat = 3 frames.
    t.write("/sys/class/net/can0/tx_queue_len", "3\n");
    assert_verdict(
        &t.finding("can-txqueuelen", "can0"),
        Verdict::Ok,
        "txqueuelen 3; one cycle of sead's frames on it is 3",
        "",
    );
    t.write("/sys/class/net/can0/tx_queue_len", "2\n");
    assert_verdict(
        &t.finding("can-txqueuelen", "can0"),
        Verdict::Fail,
        "txqueuelen 2",
        "txqueuelen 1024",
    );
}

#[test]
fn the_ipc_root_must_be_the_groups_2770_directory() {
    let t = Tree::fit("ipc");
    for (mode, problem) in [
        (0o0770, "not setgid"),
        (0o2777, "others have access"),
        (0o2750, "cannot read, write and enter"),
    ] {
        t.ipc_root("/run/sea", mode);
        assert_verdict(
            &t.finding("ipc-root", "/run/sea"),
            Verdict::Fail,
            problem,
            "chmod 2770 /run/sea",
        );
    }
    t.ipc_root("/run/sea", 0o2770);
    t.write("/etc/group", "sead:x:4242:\n");
    assert_verdict(
        &t.finding("ipc-root", "/run/sea"),
        Verdict::Fail,
        "not sead (gid 4242)",
        "chgrp sead",
    );
    t.remove("/run/sea");
    assert_verdict(
        &t.finding("ipc-root", "/run/sea"),
        Verdict::Fail,
        "/run/sea does not exist",
        "systemd-tmpfiles --create",
    );
    // The unit's SEA_IPC_ROOT names the root it uses.
    t.write(
        "/etc/systemd/system/sead.service.d/root.conf",
        "[Service]\nEnvironment=SEA_IPC_ROOT=/run/sea-b\n",
    );
    let gid = fs::metadata(&t.root).unwrap().gid();
    t.write("/etc/group", &format!("sead:x:{gid}:\n"));
    t.ipc_root("/run/sea-b", 0o2770);
    assert_verdict(
        &t.finding("ipc-root", "/run/sea-b"),
        Verdict::Ok,
        "/run/sea-b: mode 2770",
        "",
    );
}

#[test]
fn a_bad_robot_file_exits_2_with_the_config_error() {
    let t = Tree::fit("badfile");
    let p = t.root.with_extension("bad.toml");
    fs::write(
        &p,
        robot_text().replace("rate_hz = 1000.0", "rate_hz = -5.0"),
    )
    .unwrap();
    let out = sea_doctor(&t, &p, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("does not validate") && err.contains("rate_hz"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "{}", text(&out));
    // With --json the error is also the one JSON object on stdout.
    let out = sea_doctor(&t, &p, &["--json"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(
        (
            doc["error"]["kind"].as_str(),
            doc["error"]["exit_code"].as_u64()
        ),
        (Some("invalid_config"), Some(2))
    );
    assert!(
        doc["error"]["message"]
            .as_str()
            .unwrap()
            .contains("rate_hz"),
        "{doc}"
    );
    // Bad arguments are clap's usage error, 2 as well.
    let out = sea_doctor(&t, &p, &["--no-such-option"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let _ = fs::remove_file(p);
}

/// The words of a verdict at the start of `sea doctor`'s lines.
fn count_lines(stdout: &str, verdict: &str) -> usize {
    stdout.lines().filter(|l| l.starts_with(verdict)).count()
}

#[test]
fn on_this_machine_every_check_prints_a_missing_interface_fails_and_the_exit_code_follows() {
    // sim-robot.toml with interfaces no host has (names of 15 characters at most).
    let text = fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sim-robot.toml"),
    )
    .unwrap();
    let text = text
        .replace("interface = \"vcan0\"", "interface = \"seadoc-none0\"")
        .replace("interface = \"vcan1\"", "interface = \"seadoc-none1\"");
    let p = std::env::temp_dir().join(format!("sea-doctor-{}-here.toml", std::process::id()));
    fs::write(&p, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sea"))
        .arg("doctor")
        .arg("--config")
        .arg(&p)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    for check in [
        "preemption",
        "rt-cpu",
        "cpu-governor",
        "service-user",
        "service-unit",
        "rlimit-rtprio",
        "rlimit-memlock",
        "can-present seadoc-none0 (bus em-bus)",
        "can-present seadoc-none1 (bus hydro-bus)",
        "ipc-root",
    ] {
        assert!(
            stdout.lines().any(|l| l
                .split_once("  ")
                .is_some_and(|(_, rest)| rest.starts_with(check))),
            "no {check} line in:\n{stdout}"
        );
    }
    assert!(
        stdout.contains("FAIL  can-present seadoc-none0 (bus em-bus): no interface seadoc-none0"),
        "{stdout}"
    );
    let (ok, warn, fail) = (
        count_lines(&stdout, "OK  "),
        count_lines(&stdout, "WARN"),
        count_lines(&stdout, "FAIL"),
    );
    assert!(
        stdout.contains(&format!(
            "sea doctor: {ok} ok, {warn} warn, {fail} fail: this host cannot run the loop"
        )),
        "{stdout}"
    );
    assert_eq!(ok + warn + fail, 10, "{stdout}");
    assert_eq!(out.status.code(), Some(1), "{stdout}");

    // The same as JSON: the verdicts, the summary and `fit` agree with each other.
    let out = Command::new(env!("CARGO_BIN_EXE_sea"))
        .args(["doctor", "--json", "--config"])
        .arg(&p)
        .output()
        .unwrap();
    let doc: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let findings = doc["findings"].as_array().unwrap();
    let fails = findings.iter().filter(|f| f["verdict"] == "fail").count();
    assert_eq!(
        (doc["summary"]["fail"].as_u64(), doc["fit"].as_bool()),
        (Some(fails as u64), Some(false))
    );
    assert_eq!(fails, fail);
    assert_eq!(out.status.code(), Some(1));
    // The preemption verdict reads the kernel: it agrees with what `uname -v` and
    // /sys/kernel/realtime say.
    let rt = fs::read_to_string("/sys/kernel/realtime").is_ok_and(|s| s.trim() == "1")
        || fs::read_to_string("/proc/sys/kernel/version").is_ok_and(|s| s.contains("PREEMPT_RT"));
    let preemption = findings
        .iter()
        .find(|f| f["check"] == "preemption")
        .unwrap();
    assert_eq!(preemption["verdict"], if rt { "ok" } else { "fail" });
    let _ = fs::remove_file(p);
}

#[test]
fn a_controller_that_cannot_send_fails_though_it_is_up() {
    let t = Tree::fit("listen_only");
    for mode in ["LISTEN-ONLY", "LOOPBACK"] {
        let mut ip = ip_json("can0", "can", "ERROR-ACTIVE", 100, 1_000_000, None);
        ip[0]["linkinfo"]["info_data"]["ctrlmode"] = json!([mode]);
        t.interface("can0", 16, ip);
        assert_verdict(
            &t.finding("can-up", "can0"),
            Verdict::Fail,
            &format!("in {mode} mode"),
            "listen-only off loopback off",
        );
    }
}

#[test]
fn a_masked_unit_fails_and_runtime_and_reset_settings_count() {
    let t = Tree::fit("masked");
    // `systemctl mask sead`: a link to /dev/null in /etc hides the shipped unit.
    std::fs::create_dir_all(t.path("/etc/systemd/system")).unwrap();
    std::os::unix::fs::symlink("/dev/null", t.path("/etc/systemd/system/sead.service")).unwrap();
    assert_verdict(
        &t.finding("service-unit", "sead.service"),
        Verdict::Fail,
        "is masked",
        "systemctl unmask sead.service",
    );
    t.remove("/etc/systemd/system/sead.service");
    assert_verdict(
        &t.finding("service-unit", "sead.service"),
        Verdict::Ok,
        "",
        "",
    );
    // `systemctl edit --runtime`: a drop-in under /run counts.
    t.write(
        "/run/systemd/system/sead.service.d/override.conf",
        "[Service]\nLimitRTPRIO=10\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Fail,
        "LimitRTPRIO=10",
        "",
    );
    // An empty assignment resets to systemd's default (0 here: no DefaultLimitRTPRIO).
    t.write(
        "/run/systemd/system/sead.service.d/override.conf",
        "[Service]\nLimitRTPRIO=\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Fail,
        "no LimitRTPRIO=, so systemd's default: 0",
        "",
    );
    // A system.conf drop-in's default decides then.
    t.write(
        "/etc/systemd/system.conf.d/90-rt.conf",
        "[Manager]\nDefaultLimitRTPRIO=99\n",
    );
    assert_verdict(
        &t.finding("rlimit-rtprio", "sead"),
        Verdict::Ok,
        "DefaultLimitRTPRIO (system.conf and its drop-ins)",
        "",
    );
}
