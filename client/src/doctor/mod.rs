//! `sea doctor`'s host inspection: whether this host can run the hard-real-time loop a
//! robot file asks for. One function per check in [`checks`], each returning a [`Finding`]
//! (what was checked, ok / warn / fail, what was found, what to do); [`inspect`] runs them
//! all for the [`Wants`] of a robot file.
//!
//! Every host read goes through [`Host`]'s root directory, so the tests run each check on a
//! fake tree.

pub mod checks;
pub mod host;
pub mod iplink;

pub use host::Host;

use sea_config::RobotConfig;

/// A check's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// As the file needs.
    Ok,
    /// The loop runs, but worse than it could (latency, jitter), or it cannot be told.
    Warn,
    /// The loop cannot run as the file asks on this host.
    Fail,
}

impl Verdict {
    /// `ok`, `warn`, `fail`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Warn => "warn",
            Self::Fail => "fail",
        }
    }
}

/// One check's result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finding {
    /// Which check (`preemption`, `rt-cpu`, `can-up`, …).
    pub check: &'static str,
    /// What it is about, when the check runs for several things (an interface), else empty.
    pub subject: String,
    /// The outcome.
    pub verdict: Verdict,
    /// What was found.
    pub found: String,
    /// What to do (empty when nothing).
    pub fix: String,
}

impl Finding {
    /// A finding of `check` about `subject`.
    pub fn new(
        check: &'static str,
        subject: impl Into<String>,
        verdict: Verdict,
        found: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self {
            check,
            subject: subject.into(),
            verdict,
            found: found.into(),
            fix: fix.into(),
        }
    }
}

/// One bus as the robot file has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WantedBus {
    /// Its name in the file.
    pub name: String,
    /// Its SocketCAN interface.
    pub interface: String,
    /// Nominal bit rate, bit/s.
    pub bitrate: u32,
    /// CAN FD data bit rate, bit/s (`None`: classic CAN).
    pub data_bitrate: Option<u32>,
    /// How many actuators (drives) are on it.
    pub drives: usize,
}

impl WantedBus {
    /// The frames sead transmits on this bus in one cycle: one SYNC, each drive's RPDO1 and
    /// sead's heartbeat (in the cycles that carry it) — what its transmit queue must hold
    /// when the controller is slow to take them (the drives' TPDOs are received, not
    /// queued here).
    pub fn frames_per_cycle(&self) -> usize {
        1 + self.drives + 1
    }
}

/// What a robot file and its service need from the host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Wants {
    /// The CPU the RT thread is pinned to (`rt.cpu`), if any.
    pub rt_cpu: Option<u16>,
    /// The RT thread's SCHED_FIFO priority (`rt.priority`).
    pub priority: u8,
    /// The buses.
    pub buses: Vec<WantedBus>,
    /// The user the service runs as.
    pub user: String,
    /// The systemd unit that runs it (e.g. `sead.service`).
    pub unit: String,
}

impl Wants {
    /// What `config` needs, for the service `unit` running as `user`.
    pub fn from_config(config: &RobotConfig, user: &str, unit: &str) -> Self {
        let buses = config
            .buses()
            .iter()
            .enumerate()
            .map(|(i, b)| WantedBus {
                name: b.name.clone(),
                interface: b.interface.clone(),
                bitrate: b.bitrate,
                data_bitrate: b.fd.map(|fd| fd.data_bitrate),
                drives: config.actuators().iter().filter(|a| a.bus.0 == i).count(),
            })
            .collect();
        Self {
            rt_cpu: config.rt().cpu,
            priority: config.rt().priority,
            buses,
            user: user.to_owned(),
            unit: unit.to_owned(),
        }
    }
}

/// Every check of `wants` on `host`, in the order they are printed.
pub fn inspect(host: &Host, wants: &Wants) -> Vec<Finding> {
    let unit = host::Unit::load(host, &wants.unit);
    let mut findings = vec![
        checks::preemption(host),
        checks::rt_cpu(host, wants),
        checks::governor(host, wants),
        checks::service_user(host, wants, unit.as_ref()),
        checks::service_unit(wants, unit.as_ref()),
        checks::rtprio(host, wants, unit.as_ref()),
        checks::memlock(host, wants, unit.as_ref()),
    ];
    for bus in &wants.buses {
        findings.extend(checks::can_bus(host, bus));
    }
    findings.push(checks::ipc_root(host, wants, unit.as_ref()));
    findings
}

/// How many findings have each verdict: (ok, warn, fail).
pub fn tally(findings: &[Finding]) -> (usize, usize, usize) {
    let count = |v| findings.iter().filter(|f| f.verdict == v).count();
    (
        count(Verdict::Ok),
        count(Verdict::Warn),
        count(Verdict::Fail),
    )
}
