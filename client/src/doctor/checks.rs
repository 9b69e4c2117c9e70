//! The checks, one function each, every one reading the host through [`Host`].
//!
//! What each reads and why:
//!
//! - [`preemption`]: `/sys/kernel/realtime` (`1` on a PREEMPT_RT kernel) and
//!   `/proc/sys/kernel/version` (what `uname -v` prints: `PREEMPT_RT` on such a kernel);
//! - [`rt_cpu`]: `rt.cpu` against `/sys/devices/system/cpu/{online,isolated,nohz_full}`;
//! - [`governor`]: `/sys/devices/system/cpu/cpuN/cpufreq/scaling_governor` of the RT CPU
//!   (of every online CPU when none is pinned);
//! - [`service_user`], [`service_unit`]: `/etc/passwd`, `/etc/group`, the unit files;
//! - [`rtprio`], [`memlock`]: the unit's `LimitRTPRIO=`/`LimitMEMLOCK=` (else systemd's
//!   defaults from `/etc/systemd/system.conf`), and this process's own limits
//!   (`/proc/self/limits`, what getrlimit(2) returns) when it runs as the service user;
//! - [`can_bus`]: `/sys/class/net/IF/{type,mtu,flags,tx_queue_len}` and iproute2's view
//!   ([`super::iplink`]) for the bit rates, restart-ms and controller state;
//! - [`ipc_root`]: the iceoryx2 root (`SEA_IPC_ROOT` of the unit, else `/run/sea`): a
//!   directory of the service's group, mode 2770.

use std::os::unix::fs::{MetadataExt, PermissionsExt};

use sea_ipc::root::{ROOT_ENV, SYSTEM_ROOT};

use super::host::{
    Host, Limit, Limits, Unit, find_account, parse_cpu_list, parse_systemd_limit, proc_limit,
    status_euid,
};
use super::iplink::{self, LinkDetails};
use super::{Finding, Verdict, WantedBus, Wants};

/// `ARPHRD_CAN`, the `type` of a CAN network interface (linux/if_arp.h).
pub const ARPHRD_CAN: u32 = 280;
/// `CANFD_MTU`: the MTU of an interface that carries CAN FD frames (linux/can.h).
pub const CANFD_MTU: u32 = 72;
/// `IFF_UP` in an interface's flags (linux/if.h).
const IFF_UP: u32 = 0x1;

/// A list of CPUs for a message: `0,1,3`, or `none`.
fn cpus_text(cpus: &[u32]) -> String {
    if cpus.is_empty() {
        return "none".into();
    }
    cpus.iter()
        .map(u32::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// PREEMPT_RT or not.
pub fn preemption(host: &Host) -> Finding {
    let realtime = host.read_trimmed("/sys/kernel/realtime");
    let release = host
        .read_trimmed("/proc/sys/kernel/osrelease")
        .unwrap_or_default();
    let version = host
        .read_trimmed("/proc/sys/kernel/version")
        .unwrap_or_default();
    let kernel = format!("kernel {release} {version}");
    let check = "preemption";
    if realtime.as_deref() == Some("1") {
        return Finding::new(
            check,
            "",
            Verdict::Ok,
            format!("{kernel}: PREEMPT_RT (/sys/kernel/realtime is 1)"),
            "",
        );
    }
    if version.contains("PREEMPT_RT") {
        return Finding::new(check, "", Verdict::Ok, format!("{kernel}: PREEMPT_RT"), "");
    }
    let flag = realtime.map_or("absent".to_owned(), |v| format!("is {v}"));
    Finding::new(
        check,
        "",
        Verdict::Fail,
        format!(
            "{kernel}: not PREEMPT_RT (/sys/kernel/realtime {flag}): the loop's wake-up latency is unbounded"
        ),
        "boot a PREEMPT_RT kernel: on Debian `apt install linux-image-rt-amd64`, reboot into it (`uname -v` then says PREEMPT_RT)",
    )
}

/// The RT thread's CPU (`rt.cpu`): present, isolated (`isolcpus=`) and tickless
/// (`nohz_full=`).
pub fn rt_cpu(host: &Host, wants: &Wants) -> Finding {
    let check = "rt-cpu";
    let Some(cpu) = wants.rt_cpu else {
        return Finding::new(
            check,
            "",
            Verdict::Warn,
            "the robot file pins the RT thread to no CPU (no rt.cpu): it shares every CPU with the rest of the system",
            "isolate a CPU for it (kernel command line `isolcpus=N nohz_full=N rcu_nocbs=N`) and set `cpu = N` in the file's [rt]",
        );
    };
    let cpu = u32::from(cpu);
    let subject = format!("CPU {cpu}");
    let cmdline = format!(
        "add `isolcpus={cpu} nohz_full={cpu} rcu_nocbs={cpu}` to the kernel command line (Debian: GRUB_CMDLINE_LINUX in /etc/default/grub, `update-grub`, reboot)"
    );
    let list = |abs: &str| host.read_trimmed(abs).and_then(|t| parse_cpu_list(&t));
    if let Some(online) = list("/sys/devices/system/cpu/online")
        && !online.contains(&cpu)
    {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "rt.cpu = {cpu}, but this host's online CPUs are {}",
                cpus_text(&online)
            ),
            "set rt.cpu to one of them (an isolated one)",
        );
    }
    let isolated = list("/sys/devices/system/cpu/isolated").unwrap_or_default();
    if !isolated.contains(&cpu) {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "CPU {cpu} (rt.cpu) is not isolated (isolated CPUs: {}): other tasks and interrupts run on it",
                cpus_text(&isolated)
            ),
            cmdline,
        );
    }
    match list("/sys/devices/system/cpu/nohz_full") {
        Some(nohz) if nohz.contains(&cpu) => Finding::new(
            check,
            subject,
            Verdict::Ok,
            format!("CPU {cpu} (rt.cpu) is isolated and nohz_full"),
            "",
        ),
        nohz => Finding::new(
            check,
            subject,
            Verdict::Warn,
            format!(
                "CPU {cpu} (rt.cpu) is isolated but not nohz_full ({}): the scheduler tick still interrupts it",
                nohz.map_or("this kernel has no nohz_full".to_owned(), |n| format!(
                    "nohz_full CPUs: {}",
                    cpus_text(&n)
                ))
            ),
            cmdline,
        ),
    }
}

/// The CPU frequency governor of the RT CPU (of every online CPU when none is pinned).
pub fn governor(host: &Host, wants: &Wants) -> Finding {
    let check = "cpu-governor";
    let cpus = match wants.rt_cpu {
        Some(cpu) => vec![u32::from(cpu)],
        None => host
            .read_trimmed("/sys/devices/system/cpu/online")
            .and_then(|t| parse_cpu_list(&t))
            .unwrap_or_else(|| vec![0]),
    };
    let subject = if wants.rt_cpu.is_some() {
        format!("CPU {}", cpus_text(&cpus))
    } else {
        format!("CPUs {}", cpus_text(&cpus))
    };
    let governors: Vec<(u32, Option<String>)> = cpus
        .iter()
        .map(|&c| {
            (
                c,
                host.read_trimmed(&format!(
                    "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
                )),
            )
        })
        .collect();
    if governors.iter().all(|(_, g)| g.is_none()) {
        return Finding::new(
            check,
            subject,
            Verdict::Warn,
            "no cpufreq: this kernel does not control the CPU frequency here (a VM, or no cpufreq driver)",
            "nothing to set from Linux; on a robot computer turn the firmware's power saving off so the frequency does not change under the loop",
        );
    }
    let text = governors
        .iter()
        .map(|(c, g)| format!("CPU {c}: {}", g.as_deref().unwrap_or("no cpufreq")))
        .collect::<Vec<_>>()
        .join(", ");
    if governors
        .iter()
        .all(|(_, g)| g.as_deref() == Some("performance"))
    {
        return Finding::new(check, subject, Verdict::Ok, format!("governor {text}"), "");
    }
    Finding::new(
        check,
        subject,
        Verdict::Warn,
        format!("governor {text}: frequency changes add latency to the loop"),
        "`cpupower frequency-set -g performance` (Debian package linux-cpupower), or write performance to /sys/devices/system/cpu/cpuN/cpufreq/scaling_governor; make it persistent (a unit at boot)",
    )
}

/// The group of the service: its unit's `Group=`, else the group named as the user.
fn service_group(wants: &Wants, unit: Option<&Unit>) -> String {
    unit.and_then(|u| u.get("Group"))
        .map_or_else(|| wants.user.clone(), str::to_owned)
}

/// The service's user and group exist.
pub fn service_user(host: &Host, wants: &Wants, unit: Option<&Unit>) -> Finding {
    let check = "service-user";
    let group = service_group(wants, unit);
    let user = host
        .read("/etc/passwd")
        .ok()
        .and_then(|t| find_account(&t, &wants.user));
    let gid = host
        .read("/etc/group")
        .ok()
        .and_then(|t| find_account(&t, &group));
    let fix = "create them: `systemd-sysusers` with systemd/sysusers.d/sead.conf installed in /usr/lib/sysusers.d/";
    match (user, gid) {
        (Some(u), Some(g)) => Finding::new(
            check,
            "",
            Verdict::Ok,
            format!(
                "user {} (uid {}), group {} (gid {})",
                u.name, u.id, g.name, g.id
            ),
            "",
        ),
        (u, g) => {
            let missing: Vec<String> = [
                u.is_none().then(|| format!("user {}", wants.user)),
                g.is_none().then(|| format!("group {group}")),
            ]
            .into_iter()
            .flatten()
            .collect();
            Finding::new(
                check,
                "",
                Verdict::Fail,
                format!("no {}", missing.join(" and no ")),
                fix,
            )
        }
    }
}

/// The systemd unit is installed, and runs as the user the check assumes.
pub fn service_unit(wants: &Wants, unit: Option<&Unit>) -> Finding {
    let check = "service-unit";
    let Some(unit) = unit else {
        return Finding::new(
            check,
            wants.unit.as_str(),
            Verdict::Warn,
            format!(
                "{} is not installed (none in {}): its limits below cannot be read",
                wants.unit,
                crate::doctor::host::UNIT_DIRS.join(", ")
            ),
            "install systemd/sead.service in /usr/lib/systemd/system/ (README, \"On a robot\", step 3)",
        );
    };
    if let Some(mask) = &unit.masked {
        return Finding::new(
            check,
            wants.unit.as_str(),
            Verdict::Fail,
            format!(
                "{} is masked ({mask} is /dev/null or empty): systemd will not start it",
                wants.unit
            ),
            format!("`systemctl unmask {}`", wants.unit),
        );
    }
    let files = unit.files.join(" + ");
    match unit.get("User") {
        Some(u) if u != wants.user => Finding::new(
            check,
            wants.unit.as_str(),
            Verdict::Warn,
            format!(
                "{files}: runs as User={u}, not {} as checked here",
                wants.user
            ),
            format!("run `sea doctor --user {u}`"),
        ),
        _ => Finding::new(
            check,
            wants.unit.as_str(),
            Verdict::Ok,
            format!("installed: {files}"),
            "",
        ),
    }
}

/// One resource limit of the service, as [`rtprio`] and [`memlock`] check it.
struct LimitSpec {
    check: &'static str,
    /// The unit setting (`LimitRTPRIO`).
    key: &'static str,
    /// The name in `/proc/<pid>/limits`.
    proc_name: &'static str,
    /// A byte count (systemd's K/M/G suffixes apply).
    bytes: bool,
    /// What systemd gives a unit without the setting (before `/etc/systemd/system.conf`).
    systemd_default: Limits,
    /// What sead needs, for the messages.
    need: String,
    /// What happens to sead without it.
    consequence: &'static str,
    /// The unit line that gives it.
    unit_line: &'static str,
    /// The limits.d line that gives it to the user's sessions.
    limits_line: String,
}

/// The user's uid and whether this process runs as that user (`/proc/self/status`).
fn running_as(host: &Host, user: &str) -> bool {
    let uid = host
        .read("/etc/passwd")
        .ok()
        .and_then(|t| find_account(&t, user));
    let me = host
        .read("/proc/self/status")
        .ok()
        .and_then(|t| status_euid(&t));
    matches!((uid, me), (Some(u), Some(m)) if u.id == m)
}

/// A limit check: the unit's setting decides when the unit is installed, this process's
/// own limit when it runs as the service user and no unit is; `enough` says whether a
/// limit is.
fn limit_finding(
    host: &Host,
    wants: &Wants,
    unit: Option<&Unit>,
    spec: &LimitSpec,
    enough: impl Fn(Limits) -> bool,
) -> Finding {
    let text = |l: Limits| {
        if l.soft == l.hard {
            l.soft.to_string()
        } else {
            format!("{} (hard {})", l.soft, l.hard)
        }
    };
    let own = running_as(host, &wants.user)
        .then(|| host.read("/proc/self/limits").ok())
        .flatten()
        .and_then(|t| proc_limit(&t, spec.proc_name));
    let own_text = own.map_or(String::new(), |l| {
        format!("; this process (user {}): {}", wants.user, text(l))
    });
    let unit_fix = format!(
        "`{}` in {} (a drop-in: `systemctl edit {}`), then `systemctl restart {}`",
        spec.unit_line, wants.unit, wants.unit, wants.unit
    );
    let Some(unit) = unit else {
        return match own {
            Some(l) if enough(l) => Finding::new(
                spec.check,
                wants.user.as_str(),
                Verdict::Ok,
                format!(
                    "no {} installed; this process (user {}): {} ({})",
                    wants.unit,
                    wants.user,
                    text(l),
                    spec.need
                ),
                "",
            ),
            Some(l) => Finding::new(
                spec.check,
                wants.user.as_str(),
                Verdict::Fail,
                format!(
                    "no {} installed; this process (user {}): {}, {} needed: {}",
                    wants.unit,
                    wants.user,
                    text(l),
                    spec.need,
                    spec.consequence
                ),
                format!(
                    "for sead run by hand: `{}` in /etc/security/limits.d/sead.conf (log in again); for the service: {unit_fix}",
                    spec.limits_line
                ),
            ),
            None => Finding::new(
                spec.check,
                wants.user.as_str(),
                Verdict::Warn,
                format!(
                    "no {} installed and this process is not user {}: the limit sead gets cannot be told ({} needed)",
                    wants.unit, wants.user, spec.need
                ),
                format!(
                    "install the unit, or run `sea doctor` as user {} (`sudo -u {} sea doctor …`)",
                    wants.user, wants.user
                ),
            ),
        };
    };
    let (limits, source) = match unit.get(spec.key) {
        Some(v) => match parse_systemd_limit(v, spec.bytes) {
            Some(l) => (l, format!("{}={v}", spec.key)),
            None => {
                return Finding::new(
                    spec.check,
                    wants.user.as_str(),
                    Verdict::Fail,
                    format!(
                        "{}: {}={v} is not a limit systemd reads",
                        wants.unit, spec.key
                    ),
                    unit_fix,
                );
            }
        },
        None => {
            let default_key = format!("Default{}", spec.key);
            // systemd-system.conf(5): system.conf, then the drop-ins of every
            // system.conf.d, by file name, the later winning.
            let mut system = Unit::default();
            if let Ok(t) = host.read("/etc/systemd/system.conf") {
                system.add(&t.replace("[Manager]", "[Service]"));
            }
            let mut dropins: Vec<(String, String)> = Vec::new();
            for dir in [
                "/usr/lib/systemd/system.conf.d",
                "/run/systemd/system.conf.d",
                "/etc/systemd/system.conf.d",
            ] {
                for file in host.list(dir).into_iter().filter(|f| f.ends_with(".conf")) {
                    dropins.retain(|(f, _)| *f != file);
                    dropins.push((file.clone(), format!("{dir}/{file}")));
                }
            }
            dropins.sort();
            for (_, path) in dropins {
                if let Ok(t) = host.read(&path) {
                    system.add(&t.replace("[Manager]", "[Service]"));
                }
            }
            match system
                .get(&default_key)
                .and_then(|v| parse_systemd_limit(v, spec.bytes))
            {
                Some(l) => (
                    l,
                    format!(
                        "no {}=, so systemd's {default_key} (system.conf and its drop-ins)",
                        spec.key
                    ),
                ),
                None => (
                    spec.systemd_default,
                    format!("no {}=, so systemd's default", spec.key),
                ),
            }
        }
    };
    if enough(limits) {
        Finding::new(
            spec.check,
            wants.user.as_str(),
            Verdict::Ok,
            format!(
                "{}: {source}: {} ({}){own_text}",
                wants.unit,
                text(limits),
                spec.need
            ),
            "",
        )
    } else {
        Finding::new(
            spec.check,
            wants.user.as_str(),
            Verdict::Fail,
            format!(
                "{}: {source}: {}, {} needed: {}{own_text}",
                wants.unit,
                text(limits),
                spec.need,
                spec.consequence
            ),
            unit_fix,
        )
    }
}

/// RLIMIT_RTPRIO of the service: at least the file's `rt.priority`.
pub fn rtprio(host: &Host, wants: &Wants, unit: Option<&Unit>) -> Finding {
    let need = u64::from(wants.priority);
    let spec = LimitSpec {
        check: "rlimit-rtprio",
        key: "LimitRTPRIO",
        proc_name: "Max realtime priority",
        bytes: false,
        systemd_default: Limits {
            soft: Limit::Value(0),
            hard: Limit::Value(0),
        },
        need: format!("≥ rt.priority {need}"),
        consequence: "SCHED_FIFO is refused and the RT thread runs as an ordinary one (degraded)",
        unit_line: "LimitRTPRIO=95",
        limits_line: format!("{} - rtprio 95", wants.user),
    };
    limit_finding(host, wants, unit, &spec, |l| l.soft.allows(need))
}

/// RLIMIT_MEMLOCK of the service: sead locks its memory only when no finite limit can
/// bite later (daemon/src/os/rt.rs): an unlimited soft limit, or an unlimited hard one it
/// raises the soft one to.
pub fn memlock(host: &Host, wants: &Wants, unit: Option<&Unit>) -> Finding {
    let spec = LimitSpec {
        check: "rlimit-memlock",
        key: "LimitMEMLOCK",
        proc_name: "Max locked memory",
        bytes: true,
        // systemd ≥ 253 sets DefaultLimitMEMLOCK=8M; the kernel's default is 8 MiB too.
        systemd_default: Limits {
            soft: Limit::Value(8 << 20),
            hard: Limit::Value(8 << 20),
        },
        need: "unlimited".into(),
        consequence: "sead locks no memory (mlockall skipped, degraded): page faults in the loop",
        unit_line: "LimitMEMLOCK=infinity",
        limits_line: format!("{} - memlock unlimited", wants.user),
    };
    limit_finding(host, wants, unit, &spec, |l| {
        l.soft == Limit::Unlimited || l.hard == Limit::Unlimited
    })
}

/// The command that sets a controller's bit timing as `bus` needs.
fn bit_timing_fix(bus: &WantedBus) -> String {
    let fd = bus
        .data_bitrate
        .map_or(String::new(), |d| format!(" dbitrate {d} fd on"));
    format!(
        "`ip link set {i} down; ip link set {i} type can bitrate {b}{fd} restart-ms 100; ip link set {i} up`, persistently in systemd-networkd's [CAN] BitRate=, DataBitRate=, RestartSec= (systemd/network/80-sead-can0.network)",
        i = bus.interface,
        b = bus.bitrate
    )
}

/// Every check of one bus's interface: present, a CAN interface (with the MTU CAN FD
/// needs), up, bit rate, data bit rate, restart-ms, transmit queue. An absent interface is
/// one finding (the others cannot be made).
pub fn can_bus(host: &Host, bus: &WantedBus) -> Vec<Finding> {
    let i = bus.interface.as_str();
    let subject = format!("{i} (bus {})", bus.name);
    let sys = |f: &str| host.read_trimmed(&format!("/sys/class/net/{i}/{f}"));
    if !host.exists(&format!("/sys/class/net/{i}")) {
        let fix = if i.starts_with("vcan") {
            format!(
                "create it: `ip link add dev {i} type vcan; ip link set {i} up` (tests/scripts/vcan-up)"
            )
        } else {
            format!(
                "connect the CAN adapter and load its driver (`ip -details link show type can` lists CAN interfaces), or name the right interface in the file's bus {}",
                bus.name
            )
        };
        return vec![Finding::new(
            "can-present",
            subject,
            Verdict::Fail,
            format!(
                "no interface {i}: its type, state, bit rates, restart-ms and queue cannot be checked"
            ),
            fix,
        )];
    }
    let details = host.ip_link_json(i).and_then(|j| iplink::parse(&j, i));
    let mut out = vec![Finding::new(
        "can-present",
        subject.as_str(),
        Verdict::Ok,
        format!("{i} exists"),
        "",
    )];
    out.push(can_type(bus, &subject, sys("type"), sys("mtu")));
    out.push(can_up(
        bus,
        &subject,
        sys("flags"),
        sys("operstate"),
        details.as_ref().ok(),
    ));
    out.extend(can_timing(bus, &subject, &details));
    out.push(can_queue(bus, &subject, sys("tx_queue_len")));
    out
}

/// `type` 280 (CAN), and MTU 72 on a CAN FD bus.
fn can_type(bus: &WantedBus, subject: &str, kind: Option<String>, mtu: Option<String>) -> Finding {
    let i = &bus.interface;
    let check = "can-type";
    let kind: Option<u32> = kind.and_then(|k| k.parse().ok());
    let mtu: Option<u32> = mtu.and_then(|m| m.parse().ok());
    if kind != Some(ARPHRD_CAN) {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "{i} is not a CAN interface (type {}, CAN is {ARPHRD_CAN})",
                kind.map_or("unknown".into(), |k| k.to_string())
            ),
            format!(
                "name the CAN interface in the file's bus {} (`ip -details link show type can`)",
                bus.name
            ),
        );
    }
    let mtu_text = mtu.map_or("unknown".into(), |m| m.to_string());
    if bus.data_bitrate.is_some() && mtu != Some(CANFD_MTU) {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "CAN, MTU {mtu_text}: the bus is CAN FD in the file, FD frames need MTU {CANFD_MTU}"
            ),
            format!(
                "a controller: `ip link set {i} type can … fd on`; a vcan: `ip link set {i} down; ip link set {i} mtu {CANFD_MTU}; ip link set {i} up`"
            ),
        );
    }
    Finding::new(
        check,
        subject,
        Verdict::Ok,
        format!("CAN (type {ARPHRD_CAN}), MTU {mtu_text}"),
        "",
    )
}

/// IFF_UP, and a controller that is not bus-off or stopped.
fn can_up(
    bus: &WantedBus,
    subject: &str,
    flags: Option<String>,
    operstate: Option<String>,
    details: Option<&LinkDetails>,
) -> Finding {
    let i = &bus.interface;
    let check = "can-up";
    let flags = flags.and_then(|f| u32::from_str_radix(f.trim_start_matches("0x"), 16).ok());
    let oper = operstate.unwrap_or_else(|| "unknown".into());
    let state = details.and_then(|d| d.state.clone());
    let state_text = state
        .as_ref()
        .map_or(String::new(), |s| format!(", controller {s}"));
    if flags.is_none_or(|f| f & IFF_UP == 0) {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!("{i} is down (operstate {oper}{state_text})"),
            format!(
                "`ip link set {i} up` (systemd-networkd brings it up with its .network file, systemd/network/)"
            ),
        );
    }
    let silent = details
        .map(|d| {
            d.ctrlmode
                .iter()
                .filter(|m| matches!(m.as_str(), "LISTEN-ONLY" | "LOOPBACK"))
                .cloned()
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    if !silent.is_empty() {
        return Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "{i} is up but in {} mode: sead's SYNC and commands would never reach the drives",
                silent.join(" and ")
            ),
            format!(
                "`ip link set {i} down; ip link set {i} type can listen-only off loopback off; ip link set {i} up` (and drop those from the .network file)"
            ),
        );
    }
    match state.as_deref() {
        Some("BUS-OFF" | "STOPPED") => Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "{i} is up but the controller is {}",
                state.as_deref().unwrap_or_default()
            ),
            format!("check the wiring and termination, then `ip link set {i} type can restart`"),
        ),
        Some("ERROR-PASSIVE" | "ERROR-WARNING") => Finding::new(
            check,
            subject,
            Verdict::Warn,
            format!(
                "{i} is up, controller {}: frames are being lost on the wire",
                state.as_deref().unwrap_or_default()
            ),
            "check the wiring, termination (120 Ω at both ends) and every node's bit rate",
        ),
        _ => Finding::new(
            check,
            subject,
            Verdict::Ok,
            format!("{i} is up (operstate {oper}{state_text})"),
            "",
        ),
    }
}

/// Bit rate, data bit rate and restart-ms as the file needs (not applicable on vcan).
fn can_timing(
    bus: &WantedBus,
    subject: &str,
    details: &Result<LinkDetails, String>,
) -> Vec<Finding> {
    let d = match details {
        Ok(d) => d,
        Err(e) => {
            return ["can-bitrate", "can-data-bitrate", "can-restart"]
                .into_iter()
                .map(|c| {
                    Finding::new(
                        c,
                        subject,
                        Verdict::Fail,
                        format!("cannot read the controller's settings: {e}"),
                        "make `ip -details -json link show` work (iproute2)",
                    )
                })
                .collect();
        }
    };
    if d.is_virtual() {
        let kind = d.kind.as_deref().unwrap_or_default();
        let na = |c: &'static str, what: &str| {
            Finding::new(
                c,
                subject,
                Verdict::Ok,
                format!("virtual interface ({kind}): {what} not applicable"),
                "",
            )
        };
        let data = if bus.data_bitrate.is_some() {
            "data bit rate"
        } else {
            "data bit rate (classic bus)"
        };
        return vec![
            na("can-bitrate", "bit rate"),
            na("can-data-bitrate", data),
            na("can-restart", "bus-off restart"),
        ];
    }
    let rate = |r: Option<u32>| r.map_or("none set".to_owned(), |r| format!("{r} bit/s"));
    let bitrate = if d.bitrate == Some(bus.bitrate) {
        Finding::new(
            "can-bitrate",
            subject,
            Verdict::Ok,
            format!("bit rate {}", rate(d.bitrate)),
            "",
        )
    } else {
        Finding::new(
            "can-bitrate",
            subject,
            Verdict::Fail,
            format!(
                "bit rate {}, the file's bus {} has {} bit/s",
                rate(d.bitrate),
                bus.name,
                bus.bitrate
            ),
            bit_timing_fix(bus),
        )
    };
    let data = match bus.data_bitrate {
        None => Finding::new(
            "can-data-bitrate",
            subject,
            Verdict::Ok,
            "classic CAN bus in the file: no data phase",
            "",
        ),
        Some(want) if d.fd() && d.data_bitrate == Some(want) => Finding::new(
            "can-data-bitrate",
            subject,
            Verdict::Ok,
            format!("CAN FD, data bit rate {}", rate(d.data_bitrate)),
            "",
        ),
        Some(want) => Finding::new(
            "can-data-bitrate",
            subject,
            Verdict::Fail,
            format!(
                "CAN FD {}, data bit rate {}; the file's bus {} is CAN FD at {want} bit/s",
                if d.fd() { "on" } else { "off" },
                rate(d.data_bitrate),
                bus.name
            ),
            bit_timing_fix(bus),
        ),
    };
    let restart = match d.restart_ms {
        Some(ms) if ms > 0 => Finding::new(
            "can-restart",
            subject,
            Verdict::Ok,
            format!(
                "restart-ms {ms}: the controller restarts {ms} ms after bus-off and sead configures its drives again"
            ),
            "",
        ),
        ms => Finding::new(
            "can-restart",
            subject,
            Verdict::Fail,
            format!(
                "restart-ms {}: after a bus-off the controller stays off until restarted by hand (the file has no restart setting; sead relies on the kernel's)",
                ms.map_or("unknown".into(), |m| m.to_string())
            ),
            bit_timing_fix(bus),
        ),
    };
    vec![bitrate, data, restart]
}

/// The transmit queue holds one cycle of sead's frames ([`WantedBus::frames_per_cycle`]).
fn can_queue(bus: &WantedBus, subject: &str, len: Option<String>) -> Finding {
    let i = &bus.interface;
    let check = "can-txqueuelen";
    let need = bus.frames_per_cycle();
    let why = format!(
        "one cycle of sead's frames on it is {need}: SYNC, the RPDO of each of its {} drive(s), its heartbeat",
        bus.drives
    );
    let len: Option<usize> = len.and_then(|l| l.parse().ok());
    match len {
        Some(l) if l >= need => Finding::new(
            check,
            subject,
            Verdict::Ok,
            format!("txqueuelen {l}; {why}"),
            "",
        ),
        l => Finding::new(
            check,
            subject,
            Verdict::Fail,
            format!(
                "txqueuelen {}; {why}: a cycle's frames may be refused (ENOBUFS)",
                l.map_or("unknown".into(), |l| l.to_string())
            ),
            format!(
                "`ip link set {i} txqueuelen 1024`, persistently TransmitQueueLength=1024 in a .link file (systemd/network/80-sead-can0.link)"
            ),
        ),
    }
}

/// The iceoryx2 root of the service: a directory of its group, group-writable and setgid,
/// nothing for others (mode 2770).
pub fn ipc_root(host: &Host, wants: &Wants, unit: Option<&Unit>) -> Finding {
    let check = "ipc-root";
    let path = unit
        .and_then(|u| u.environment(ROOT_ENV))
        .unwrap_or_else(|| SYSTEM_ROOT.to_owned());
    let group = service_group(wants, unit);
    let fix = format!(
        "`systemd-tmpfiles --create` with systemd/tmpfiles.d/sead.conf installed in /usr/lib/tmpfiles.d/ (it makes {path} 2770 {u}:{group} at every boot), or `chgrp {group} {path}; chmod 2770 {path}`",
        u = wants.user
    );
    let meta = match host.metadata(&path) {
        Ok(m) => m,
        Err(e) => {
            let what = if e.kind() == std::io::ErrorKind::NotFound {
                "does not exist".to_owned()
            } else {
                format!("cannot be examined: {e}")
            };
            return Finding::new(
                check,
                path.as_str(),
                Verdict::Fail,
                format!("{path} {what}"),
                fix,
            );
        }
    };
    if !meta.is_dir() {
        return Finding::new(
            check,
            path.as_str(),
            Verdict::Fail,
            format!("{path} is not a directory"),
            fix,
        );
    }
    let mode = meta.permissions().mode() & 0o7777;
    let gid = host
        .read("/etc/group")
        .ok()
        .and_then(|t| find_account(&t, &group));
    let mut problems = Vec::new();
    match &gid {
        Some(g) if g.id == meta.gid() => {}
        Some(g) => problems.push(format!(
            "its group is gid {}, not {group} (gid {})",
            meta.gid(),
            g.id
        )),
        None => problems.push(format!("there is no group {group}")),
    }
    if mode & 0o070 != 0o070 {
        problems.push("the group cannot read, write and enter it".into());
    }
    if mode & 0o2000 == 0 {
        problems.push("not setgid: files created in it would not be the group's".into());
    }
    if mode & 0o007 != 0 {
        problems.push("others have access".into());
    }
    let found = format!("{path}: mode {mode:04o}, gid {}", meta.gid());
    if problems.is_empty() {
        Finding::new(
            check,
            path.as_str(),
            Verdict::Ok,
            format!("{found} (group {group})"),
            "",
        )
    } else {
        Finding::new(
            check,
            path.as_str(),
            Verdict::Fail,
            format!("{found}: {}", problems.join("; ")),
            fix,
        )
    }
}
