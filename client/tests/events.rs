//! The RT thread's events reach the journal and the recording (issue 18): a fault, a refused
//! setpoint and an overrun, each caused on purpose in `sead --sim --record` run as a systemd
//! service logs (its stderr the journal stream), appear as one journal entry each, with
//! their priority and fields, and as one `foxglove.Log` record each on the recording's
//! `/sea/log` channel, read back by sea-record and by the Python `mcap` package; each record
//! carries the time of the cycle whose telemetry first shows what happened.
//!
//! The journal is a real systemd-journald of the test's own, in a mount namespace where it
//! binds journald's fixed socket path, and the entries are read back with journalctl
//! (support/journal_ns.py), so the test needs root (CI runs as root) and systemd's
//! programs; it fails, never skips, without them. Build first: `cargo build -p sead`.

mod common;
#[path = "../../record/tests/support/mcap_oracle.rs"]
mod oracle;

use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{ACTUATORS, SimDaemon, sim_robot_for_tests, wait_for};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{FaultFlags, TelemetryFrame};
use sea_record::{Recorded, read_file};
use serde_json::Value;

const EM: usize = 0;

/// How long the daemon is stopped (SIGSTOP … SIGCONT) to make one cycle overrun: 40 periods
/// of sim-robot.toml's 1 kHz loop (short of its drives' heartbeat timeout, so no fault).
const STALL: Duration = Duration::from_millis(40);
/// How late that cycle ends at least: the stall less the part of a period the RT thread
/// had still to sleep when it was stopped, halved for margin. Overruns a loaded machine
/// causes by itself end a few ms late (6 ms the worst seen here), so the test tells its own
/// overrun from those by this lateness.
const STALL_LATE_NS: u64 = 20_000_000;

/// A journal entry: field name → value.
type Entry = BTreeMap<String, String>;

fn test_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sea-events-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create the test directory");
    dir
}

/// The pid of the daemon itself (journal_ns.py's child), from journal_ns.py's line.
fn daemon_pid(sim: &SimDaemon) -> Pid {
    let log = sim.log();
    let pid = log
        .lines()
        .find_map(|l| l.strip_prefix("journal_ns: pid "))
        .unwrap_or_else(|| panic!("no pid line from journal_ns.py:\n{log}"));
    Pid::from_raw(pid.trim().parse().expect("a pid"))
}

fn journal(path: &Path) -> Vec<Entry> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("read {}: {e}", path.display()))
        .lines()
        // journalctl writes a field given twice as an array: not a string, so it fails here.
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// The one entry `f` picks; fails with all of them if there is not exactly one.
fn one<'a>(entries: &'a [Entry], what: &str, f: impl Fn(&Entry) -> bool) -> &'a Entry {
    let found: Vec<&Entry> = entries.iter().filter(|e| f(e)).collect();
    assert_eq!(
        found.len(),
        1,
        "{what}: {} entries, one expected; all entries:\n{entries:#?}",
        found.len()
    );
    found[0]
}

fn field<'a>(e: &'a Entry, name: &str) -> &'a str {
    e.get(name)
        .map_or_else(|| panic!("no {name} in {e:#?}"), String::as_str)
}

#[test]
fn a_fault_a_refused_setpoint_and_an_overrun_are_one_journal_entry_and_one_log_record_each() {
    assert!(
        nix::unistd::geteuid().is_root(),
        "this test needs root: it binds journald's socket path in a mount namespace (unshare)"
    );
    let dir = test_dir();
    let recording = dir.join("run.mcap");
    let entries = dir.join("journal.jsonl");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support/journal_ns.py");
    let wrapper: [&OsStr; 7] = [
        "unshare".as_ref(),
        "--mount".as_ref(),
        "--propagation".as_ref(),
        "private".as_ref(),
        "python3".as_ref(),
        script.as_os_str(),
        entries.as_os_str(),
    ];
    let mut wrapper = wrapper.to_vec();
    wrapper.push("--".as_ref());
    let mut sim = SimDaemon::start_custom(
        sim_robot_for_tests(),
        ACTUATORS.len(),
        &wrapper,
        &["--record".as_ref(), recording.as_os_str()],
    );
    let pid = daemon_pid(&sim);
    let mut client = sim.connect();
    let start = wait_for(&mut client, None, "a first frame", |_| true);

    // 1. An overrun: the whole daemon stopped for STALL, its RT thread with it.
    kill(pid, Signal::SIGSTOP).expect("SIGSTOP sead");
    // The stall's length, not a synchronisation: the daemon cannot run meanwhile.
    std::thread::sleep(STALL);
    kill(pid, Signal::SIGCONT).expect("SIGCONT sead");
    wait_for(&mut client, None, "the stall counted as an overrun", |t| {
        t.timing.overruns > start.timing.overruns && t.timing.compute_max_ns > 0
    });

    // 2. A refused setpoint: em claimed, a force far outside its bounds (this client knows
    // no bounds, so the frame goes out and the daemon refuses the entry).
    let em = ActuatorMask::single(EM).unwrap();
    client.claim(em).expect("claim em");
    let before = wait_for(&mut client, None, "a frame after the claim", |_| true);
    client
        .publish(|f| {
            f.set(EM, ActuatorSetpoint::force(1.0e6));
        })
        .expect("publish the out-of-bounds setpoint");
    wait_for(&mut client, None, "the refusal counted", |t| {
        t.actuators[EM].rejected_setpoints > before.actuators[EM].rejected_setpoints
    });

    // 3. A fault: em enabled at 0 N, then no more setpoints: SETPOINT_STALE after 0.5 s.
    client
        .publish(|f| {
            f.set(EM, ActuatorSetpoint::force(0.0));
        })
        .expect("publish 0 N");
    client.enable(em).expect("enable em");
    wait_for(&mut client, None, "SETPOINT_STALE latched", |t| {
        t.actuators[EM].faults & FaultFlags::SETPOINT_STALE != 0
    });
    drop(client);
    let status = sim.stop();
    assert!(
        status.success(),
        "sead exited with {status}:\n{}",
        sim.log()
    );

    // The journal: one entry each, with the priority and the fields.
    let entries = journal(&entries);
    assert!(
        entries
            .iter()
            .all(|e| e.get("SYSLOG_IDENTIFIER").map(String::as_str) == Some("sead")),
        "every entry of sead's pid says it is sead: {entries:#?}"
    );
    let fault = one(&entries, "the fault", |e| {
        e.get("FAULT").map(String::as_str) == Some("setpoint_stale")
            && e.get("MESSAGE")
                .is_some_and(|m| m.contains("fault latched"))
    });
    assert_eq!(field(fault, "ACTUATOR"), "em");
    assert_eq!(field(fault, "NODE"), "1");
    assert_eq!(field(fault, "PRIORITY"), "4", "a warning");
    // Sent over journald's native protocol (not a line of stderr), as journald itself says.
    assert_eq!(field(fault, "_TRANSPORT"), "journal");
    assert_eq!(
        field(fault, "MESSAGE"),
        "actuator em: fault latched: setpoint_stale"
    );
    let refusal = one(&entries, "the refusal", |e| e.contains_key("REASON"));
    assert_eq!(field(refusal, "ACTUATOR"), "em");
    assert_eq!(field(refusal, "COUNT"), "1");
    assert_eq!(field(refusal, "PRIORITY"), "4");
    assert!(
        field(refusal, "REASON").contains("OutOfRange(ForceFf)"),
        "{refusal:#?}"
    );
    let overrun = one(&entries, "the stall's overrun", |e| {
        e.get("LATE_NS")
            .and_then(|v| v.parse::<u64>().ok())
            .is_some_and(|late| late >= STALL_LATE_NS)
    });
    assert_eq!(field(overrun, "PRIORITY"), "4");
    // The state changes are events too: em came up, was enabled and faulted (and stays so
    // through the shutdown).
    let em_states: Vec<&str> = entries
        .iter()
        .filter(|e| e.contains_key("STATE") && e.get("ACTUATOR").map(String::as_str) == Some("em"))
        .map(|e| field(e, "STATE"))
        .collect();
    assert_eq!(
        em_states,
        ["bringing_up", "ready", "enabled", "fault"],
        "{entries:#?}"
    );
    assert!(
        entries.iter().any(
            |e| field(e, "MESSAGE") == "stopping: zero force, disable, NMT stop"
                && field(e, "PRIORITY") == "5"
        ),
        "the daemon's own lines go to the journal too, INFO as notice: {entries:#?}"
    );

    // The recording: the same three as foxglove.Log records, at their cycle's time.
    let mut frames: BTreeMap<u64, TelemetryFrame> = BTreeMap::new();
    let mut ours: Vec<(u64, Value)> = Vec::new();
    let summary = read_file(&recording, |m| match m {
        Recorded::Telemetry { frame, .. } => {
            frames.insert(frame.sequence, *frame);
        }
        Recorded::Log { log_time, json } => {
            ours.push((log_time, serde_json::from_str(json).expect("a log record")));
        }
        Recorded::Info { .. } => {}
    })
    .expect("read the recording");
    assert_eq!(summary.tail_error, None);
    let theirs: Vec<Value> = oracle::logs(&recording)
        .iter()
        .map(|l| serde_json::from_str(l).expect("the Python reader's record"))
        .collect();
    assert_eq!(
        theirs.len(),
        ours.len(),
        "both readers see every record: {theirs:#?}"
    );
    // The Python reader yields them in log-time order, ours in file order (a line from a
    // non-RT thread can be written after an RT event of a slightly later cycle): compare
    // both sorted by time and text.
    let key = |t: u64, v: &Value| (t, v["message"].as_str().unwrap_or_default().to_owned());
    let mut sorted = ours.clone();
    sorted.sort_by_key(|(t, v)| key(*t, v));
    let mut theirs = theirs;
    theirs.sort_by_key(|v| key(v["log_time"].as_u64().unwrap_or_default(), v));
    for ((log_time, record), python) in sorted.iter().zip(&theirs) {
        assert_eq!(python["log_time"], *log_time);
        for key in ["message", "level", "fields"] {
            assert_eq!(python[key], record[key], "{python}");
        }
    }
    let pick = |what: &str, f: &dyn Fn(&Value) -> bool| -> (u64, Value) {
        let found: Vec<&(u64, Value)> = ours.iter().filter(|(_, r)| f(r)).collect();
        assert_eq!(found.len(), 1, "{what}: {found:#?}");
        found[0].clone()
    };
    let (fault_at, fault) = pick("the fault's record", &|r| {
        r["fields"]["fault"] == "setpoint_stale"
    });
    assert_eq!(fault["level"], 3, "foxglove.LogLevel WARNING");
    assert_eq!(fault["fields"]["actuator"], "em");
    assert_eq!(fault["fields"]["node"], 1);
    // Its time is the cycle's whose telemetry first shows the fault.
    let cycle = fault["fields"]["cycle"].as_u64().expect("the cycle");
    let (now, then) = (&frames[&cycle], &frames[&(cycle - 1)]);
    assert_eq!(fault_at, now.timestamp_ns);
    assert_ne!(now.actuators[EM].faults & FaultFlags::SETPOINT_STALE, 0);
    assert_eq!(then.actuators[EM].faults & FaultFlags::SETPOINT_STALE, 0);
    let (refusal_at, refusal) = pick("the refusal's record", &|r| {
        r["fields"].get("reason").is_some()
    });
    assert_eq!(refusal["fields"]["count"], 1);
    let cycle = refusal["fields"]["cycle"].as_u64().unwrap();
    assert_eq!(refusal_at, frames[&cycle].timestamp_ns);
    assert_eq!(
        frames[&cycle].actuators[EM].rejected_setpoints,
        frames[&(cycle - 1)].actuators[EM].rejected_setpoints + 1
    );
    let (_, overrun) = pick("the stall's record", &|r| {
        r["fields"]["late_ns"]
            .as_u64()
            .is_some_and(|l| l >= STALL_LATE_NS)
    });
    let cycle = overrun["fields"]["cycle"].as_u64().unwrap();
    assert!(frames[&cycle].timing.overruns > frames[&(cycle - 1)].timing.overruns);
    let _ = std::fs::remove_dir_all(&dir);
}
