//! The soak: 12 actuators on 4 buses (three EM prototypes on each classic bus, three
//! hydro-elastic ones on the CAN FD bus) at 1 kHz in lockstep, for `SEA_SOAK_S` seconds of
//! guest wall time (default 60; CI's full run 600), under seeded random faults
//! (`SEA_SOAK_SEED`, default from the clock; printed):
//!
//! - emulator faults on random nodes (lost, late TPDOs, out-of-range sensor, drive fault,
//!   heartbeat stop, garbage, data flood, reboot, stall), scheduled at start over more
//!   emulator time than the run can reach;
//! - clients coming and going: four owner processes, each holding three actuators on three
//!   different buses, that quit, are killed (SIGKILL) or stopped (SIGSTOP) and come back;
//! - sead stopped (SIGSTOP) and continued, a bus's interface down and up, forged bus-off
//!   error frames and bursts of them, setpoints forged in an owner's name.
//!
//! Each owner clears and enables what it holds whenever it is not Enabled (as a controller
//! would). Asserted at the end: no panic (every process exits 0 and prints none), no unsafe
//! state (below), exact counters. An unsafe state is
//!
//! 1. a drive in operation enabled while sead is not running its loop (no SYNC on its bus
//!    for more than [`GAP_S`]) for longer than [`QUIET_BOUND_S`] (the drive's watchdog must
//!    act), or while its actuator is faulted for longer than [`FAULT_BOUND_CYCLES`];
//! 2. a setpoint applied from a non-owner (a forged sequence or force in telemetry);
//! 3. a fault that cannot be cleared once its cause is gone: an actuator whose owner runs,
//!    not Enabled [`RECOVER_BOUND_S`] after the last disturbance that concerned it.
//!
//! Exact counters: per actuator `foreign_setpoints` = frames forged for it and
//! `rejected_frames` = frames on its node's COB-IDs the strict decoders refuse (counted on
//! the wire); per bus, data frames on the wire = the emulator's frames sent + received;
//! the observer dropped nothing.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use sea_hil::client_proc::ClientProc;
use sea_hil::exclusive_vcan;
use sea_hil::inject::{CanInjector, Forger, set_link};
use sea_hil::observer::{ERR_BUSOFF, Observer, Seen, Watch};
use sea_hil::rig::{Rig, SimSpec};
use sea_hil::robot::{self, BusDef};
use sea_protocol::cia402::DriveState;
use sea_protocol::message::{Message, decode};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::{DriveKind, Feedback};
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::ActuatorState;
use sea_protocol::signal::SignalMap;

use crate::stack::{MASTER_HB_S, STALE_ZERO_S, T, em, fault_names, hydro};
use crate::table::publish;

/// A SYNC gap longer than this on a bus: sead is not running its loop there (lockstep
/// cycles in the guest take ≤ 100 ms even when they wait for a missing drive).
pub const GAP_S: f64 = 0.25;
/// How long a drive may stay in operation enabled while sead is silent: its consumer time
/// plus the emulator's wake-up in the loaded guest.
pub const QUIET_BOUND_S: f64 = MASTER_HB_S + 0.5;
/// How many cycles a drive may stay in operation enabled after telemetry first shows its
/// actuator faulted: the zero-force phase of a limit fault (stale_zero_force_s) + 20.
pub const FAULT_BOUND_CYCLES: u64 = (STALE_ZERO_S / T) as u64 + 20;
/// How long after the last disturbance an owned actuator may stay not Enabled.
pub const RECOVER_BOUND_S: f64 = 45.0;
/// Force of actuator i, N (distinct; never the forged one).
fn force(i: usize) -> f64 {
    50.0 + 20.0 * i as f64
}
/// The forged force, N, and the first forged sequence number.
const FORGED_FORCE: f64 = 777.0;
const FORGED_SEQ: u64 = 1 << 60;
/// Emulator time over which faults are scheduled, s (more than a run reaches).
const HORIZON_S: f64 = 3000.0;
/// Mean emulator time between two emulator faults on one bus, s: lockstep in the TCG guest
/// runs 25–50 cycles per second of wall time, so 1.5 s (1500 cycles) is a fault on some
/// bus every 10–15 s of wall time.
const SIM_FAULT_EVERY_S: f64 = 1.5;
/// Emulator time of the first emulator faults, s: after the bring-up and the first enable.
const SIM_FAULTS_FROM_S: f64 = 2.0;
/// Mean wall time between two process-level events, s.
const EVENT_EVERY_S: f64 = 6.0;

/// splitmix64: a seeded generator, so a run can be repeated from its printed seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    fn exp(&mut self, mean: f64) -> f64 {
        -mean * (1.0 - self.unit()).ln()
    }
}

/// The buses: (name, interface, CAN FD).
const BUSES: [(&str, &str, bool); 4] = [
    ("bus0", "vcan0", false),
    ("bus1", "vcan1", false),
    ("bus2", "vcan2", false),
    ("bus3", "vcan3", true),
];

fn bus_of(i: usize) -> usize {
    i / 3
}
fn node_of(i: usize) -> u8 {
    (i % 3) as u8 + 1
}
/// The owner slot of actuator i: slot j holds j, j+4, j+8 (three buses each).
fn slot_of(i: usize) -> usize {
    i % 4
}

/// One emulator fault of the schedule.
#[derive(Clone, Debug)]
struct Scheduled {
    actuator: usize,
    at: f64,
    /// How long its cause lasts, s of emulator time (a reboot: its boot time).
    duration: f64,
    spec: String,
    kind: &'static str,
}

fn schedule(rng: &mut Rng) -> Vec<Scheduled> {
    let mut out = Vec::new();
    for b in 0..4 {
        // The first faults after bring-up and enabling.
        let mut t = SIM_FAULTS_FROM_S + rng.exp(SIM_FAULT_EVERY_S);
        while t < HORIZON_S {
            let actuator = 3 * b + rng.below(3);
            let ms = |rng: &mut Rng, a: f64, b: f64| (rng.range(a, b) * 1000.0).round() / 1000.0;
            let (kind, duration, extra) = match rng.below(9) {
                0 => ("drop-tpdo", ms(rng, 0.005, 0.030), String::new()),
                1 => ("delay-tpdo", ms(rng, 0.005, 0.030), ",delay=3ms".into()),
                2 => ("sensor-out-of-range", ms(rng, 0.002, 0.010), String::new()),
                3 => ("drive-fault", ms(rng, 0.0, 0.100), ",code=0x2310".into()),
                4 => ("heartbeat-stop", ms(rng, 0.3, 0.6), String::new()),
                5 => ("garbage", ms(rng, 0.010, 0.050), ",rate=2000".into()),
                6 => ("flood", ms(rng, 0.010, 0.050), ",rate=100000".into()),
                7 => ("reboot", ms(rng, 0.010, 0.050), String::new()),
                _ => ("stall", ms(rng, 0.005, 0.020), String::new()),
            };
            let at = (t * 1000.0).round() / 1000.0;
            let node = node_of(actuator);
            let spec = if kind == "flood" {
                format!("at={at}s,kind=flood,for={duration}s{extra}")
            } else {
                format!("node={node},at={at}s,kind={kind},for={duration}s{extra}")
            };
            out.push(Scheduled {
                actuator,
                at,
                duration,
                spec,
                kind,
            });
            t += duration + rng.exp(SIM_FAULT_EVERY_S);
        }
    }
    out
}

/// What the soak's observer keeps: per bus the SYNC count and the gaps in sead's SYNCs, per
/// node the drive's transitions into and out of operation enabled, its rejectable frames,
/// and per bus the data frames.
#[derive(Default)]
struct SoakWatch {
    syncs: [u64; 4],
    last_sync: [Option<f64>; 4],
    /// SYNC gaps longer than [`GAP_S`]: (bus, start, end).
    gaps: Vec<(usize, f64, f64)>,
    /// Per actuator: (time, SYNC count on its bus, operation enabled after it, evidence).
    transitions: Vec<Vec<(f64, u64, bool, String)>>,
    enabled: [bool; 12],
    rejected: [u64; 12],
    data_frames: [u64; 4],
    error_frames: [u64; 4],
    downs: [u64; 4],
}

impl Watch for SoakWatch {
    fn seen(&mut self, s: &Seen) {
        let b = s.bus;
        if self.transitions.is_empty() {
            self.transitions = vec![Vec::new(); 12];
        }
        match s.kind {
            sea_hil::observer::SeenKind::Error => {
                self.error_frames[b] += 1;
                return;
            }
            sea_hil::observer::SeenKind::Down => {
                self.downs[b] += 1;
                return;
            }
            _ => {}
        }
        self.data_frames[b] += 1;
        if s.id == 0x080 {
            if let Some(l) = self.last_sync[b]
                && s.t - l > GAP_S
            {
                self.gaps.push((b, l, s.t));
            }
            self.last_sync[b] = Some(s.t);
            self.syncs[b] += 1;
            return;
        }
        let node = (s.id & 0x7F) as u8;
        if !(1..=3).contains(&node) {
            return;
        }
        let i = 3 * b + usize::from(node) - 1;
        let function = s.id & !0x7F;
        if ![0x180, 0x080, 0x700, 0x580, 0x600].contains(&function) {
            return;
        }
        let (kind, format) = if BUSES[b].2 {
            (DriveKind::HydraulicValve, PdoFormat::Fd)
        } else {
            (DriveKind::EmTorque, PdoFormat::Classic)
        };
        let Some(frame) = s.frame() else {
            self.rejected[i] += 1;
            return;
        };
        let evidence = match decode(&frame) {
            Err(_) => {
                self.rejected[i] += 1;
                return;
            }
            Ok(Message::Pdo(_)) => {
                match Feedback::decode(&kind.tpdo(format), &SignalMap::reference(kind), s.payload())
                {
                    Ok(fb) => {
                        let oe = fb.statusword.state().ok() == Some(DriveState::OperationEnabled);
                        Some((oe, "TPDO".to_string()))
                    }
                    Err(_) => {
                        self.rejected[i] += 1;
                        return;
                    }
                }
            }
            Ok(Message::Emcy { emcy, .. }) if emcy.error_code != 0 => {
                Some((false, format!("EMCY {:#06x}", emcy.error_code)))
            }
            Ok(Message::Heartbeat {
                state: sea_protocol::heartbeat::NmtState::BootUp,
                ..
            }) => Some((false, "boot-up".into())),
            Ok(_) => None,
        };
        if let Some((oe, what)) = evidence
            && oe != self.enabled[i]
        {
            self.enabled[i] = oe;
            self.transitions[i].push((s.t, self.syncs[b], oe, what));
        }
    }
}

/// One owner slot's client.
enum Slot {
    /// Running; it holds its actuators (claimed).
    Running(ClientProc),
    /// Stopped by SIGSTOP until then.
    Stopped(ClientProc, Instant),
    /// Gone; a new one starts then.
    Absent(Instant),
}

/// A process-level event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    ClientQuit,
    ClientKill,
    ClientStop,
    SeadStop,
    BusDown,
    ForgedBusoff,
    ErrorBurst,
    Forge,
}

const EVENTS: [Event; 8] = [
    Event::ClientQuit,
    Event::ClientKill,
    Event::ClientStop,
    Event::SeadStop,
    Event::BusDown,
    Event::ForgedBusoff,
    Event::ErrorBurst,
    Event::Forge,
];

/// The soak's robot file.
pub(crate) fn robot_text() -> String {
    let buses: Vec<BusDef> = BUSES
        .iter()
        .map(|(n, i, fd)| BusDef::new(n, i, *fd))
        .collect();
    let mut text = robot::header("atk-soak", 1.0 / T, &buses);
    for i in 0..12 {
        let (bus, _, fd) = BUSES[bus_of(i)];
        let name = format!("s{i:02}");
        text += &if fd {
            hydro(&name, bus, node_of(i))
        } else {
            em(&name, bus, node_of(i), crate::stack::LIMITS)
        };
    }
    text
}

fn spawn_slot(rig: &Rig, j: usize) -> Result<ClientProc, String> {
    let mut c = ClientProc::spawn(rig);
    let list: Vec<String> = (0..12)
        .filter(|&i| slot_of(i) == j)
        .map(|i| i.to_string())
        .collect();
    c.cmd(&format!("claim {}", list.join(",")))?;
    for i in (0..12).filter(|&i| slot_of(i) == j) {
        c.cmd(&format!("force {i} {}", force(i)))?;
    }
    Ok(c)
}

/// Frames the kernel dropped in its per-CPU receive backlogs so far (the second column of
/// /proc/net/softnet_stat, hexadecimal, summed over CPUs): a frame sent on a vcan interface
/// is queued there for its receivers, and dropped when the queue is full
/// (`net.core.netdev_max_backlog`) or the interface is no longer running.
fn kernel_backlog_drops() -> u64 {
    let text = std::fs::read_to_string("/proc/net/softnet_stat")
        .expect("/proc/net/softnet_stat: the kernel's receive-backlog counters");
    text.lines()
        .filter_map(|l| l.split_whitespace().nth(1))
        .map(|h| u64::from_str_radix(h, 16).expect("softnet_stat: hexadecimal counters"))
        .sum()
}

/// Parses the emulator's exit line: (received, sent).
fn sim_counts(output: &str) -> Option<(u64, u64)> {
    let line = output
        .lines()
        .rev()
        .find(|l| l.contains("frames received"))?;
    let num = |key: &str| -> Option<u64> {
        let rest = &line[line.find(key)? + key.len()..];
        rest.trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()
    };
    Some((num("frames received")?, num(" sent")?))
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_soak() {
    let _vcan = exclusive_vcan();
    let duration = std::env::var("SEA_SOAK_S")
        .ok()
        .map(|v| v.parse::<f64>().expect("SEA_SOAK_S: seconds"))
        .unwrap_or(60.0);
    let seed = std::env::var("SEA_SOAK_SEED")
        .ok()
        .map(|v| v.parse::<u64>().expect("SEA_SOAK_SEED: an integer"))
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64)
        });
    eprintln!(
        "soak: seed {seed} (SEA_SOAK_SEED={seed} repeats it), {duration} s of guest wall time"
    );
    let mut rng = Rng(seed);
    let sched = schedule(&mut rng);
    let sims: Vec<SimSpec> = (0..4)
        .map(|b| SimSpec {
            bus: BUSES[b].0.into(),
            faults: sched
                .iter()
                .filter(|f| bus_of(f.actuator) == b)
                .map(|f| f.spec.clone())
                .collect(),
        })
        .collect();
    let drops0 = kernel_backlog_drops();
    let obs = Observer::start(&BUSES.map(|b| b.1.to_string()), SoakWatch::default());
    let mut rig = Rig::start("atk-soak", &robot_text(), &sims);
    let mut watcher = rig.client();
    rig.wait_ready(&mut watcher);
    eprintln!("soak: 12 actuators Ready");
    let mut forger = Forger::open_for(&rig).expect("the forger opens the setpoint service");
    let mut slots: Vec<Slot> = (0..4)
        .map(|j| Slot::Running(spawn_slot(&rig, j).expect("an owner claims")))
        .collect();

    let start = Instant::now();
    let end = start + Duration::from_secs_f64(duration);
    let mut next_event = start + Duration::from_secs_f64(rng.exp(EVENT_EVERY_S));
    let mut bus_up_at: Option<(usize, Instant)> = None;
    // (bus, down at, up at) on the observer's clock.
    let mut outages: Vec<(usize, f64, f64)> = Vec::new();
    let mut down_at = 0.0;
    let mut last_disturbance = [Instant::now(); 12];
    let mut last_try = [start; 12];
    let mut forged = [0u64; 12];
    let mut forged_seq = FORGED_SEQ;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut violations: Vec<String> = Vec::new();
    let mut was_faulted = [false; 12];
    let mut fault_onsets: Vec<(usize, f64, u64, u32)> = Vec::new();
    let mut latched_kinds: BTreeMap<String, u64> = BTreeMap::new();
    let mut cycles = 0u64;
    let mut frames_seen = 0u64;
    let mut last_refusal: [String; 12] = Default::default();
    let mut done_sched = vec![false; sched.len()];
    let mut blocked_reported = [false; 12];
    let mut restarted_sims = [false; 4];

    let mut next_report = start;
    while Instant::now() < end {
        if Instant::now() >= next_report {
            next_report += Duration::from_secs(30);
            eprintln!(
                "soak: [{:5.0} s] cycle {cycles}, {frames_seen} frames read, events {counts:?}, {} violations",
                start.elapsed().as_secs_f64(),
                violations.len()
            );
        }
        // Telemetry.
        let _ = watcher.wait_cycle(Duration::from_millis(5));
        let frame = match watcher.telemetry() {
            Ok(Some(t)) => {
                let f = (t.timing.cycle, t.active().to_vec());
                drop(t);
                Some(f)
            }
            Ok(None) => None,
            Err(e) => panic!("soak: telemetry: {e}"),
        };
        let now = Instant::now();
        let sync_counts = obs.watch().syncs;
        if let Some((cycle, acts)) = &frame {
            frames_seen += 1;
            cycles = *cycle;
            for (i, a) in acts.iter().enumerate().take(12) {
                if a.setpoint_sequence >= FORGED_SEQ || a.desired_force == FORGED_FORCE {
                    violations.push(format!(
                        "cycle {cycle}: {} applied a forged setpoint (sequence {}, F_d {})",
                        i, a.setpoint_sequence, a.desired_force
                    ));
                }
                let faulted = a.state() == Some(ActuatorState::Fault);
                if faulted && !was_faulted[i] {
                    fault_onsets.push((i, obs.now(), sync_counts[bus_of(i)], a.faults));
                    *latched_kinds.entry(fault_names(a.faults)).or_default() += 1;
                }
                was_faulted[i] = faulted;
                // Recovery: a running owner clears and enables what is not Enabled.
                if a.state() != Some(ActuatorState::Enabled)
                    && a.state() != Some(ActuatorState::BringingUp)
                    && now.duration_since(last_try[i]) > Duration::from_millis(300)
                    && let Slot::Running(c) = &mut slots[slot_of(i)]
                {
                    last_try[i] = now;
                    let r = if faulted {
                        c.cmd(&format!("clear {i}"))
                            .and_then(|()| c.cmd(&format!("enable {i}")))
                    } else {
                        c.cmd(&format!("enable {i}"))
                    };
                    match r {
                        Ok(()) => {
                            *counts.entry("recoveries".into()).or_default() += 1;
                            blocked_reported[i] = false;
                        }
                        Err(e) => last_refusal[i] = e,
                    }
                }
                // Unsafe state 3: owned, undisturbed for RECOVER_BOUND_S, still not Enabled.
                let owned = matches!(slots[slot_of(i)], Slot::Running(_));
                if owned
                    && a.state() != Some(ActuatorState::Enabled)
                    && now.duration_since(last_disturbance[i]).as_secs_f64() > RECOVER_BOUND_S
                    && !blocked_reported[i]
                {
                    blocked_reported[i] = true;
                    violations.push(format!(
                        "s{i:02} not Enabled {RECOVER_BOUND_S} s after its last disturbance: {:?}, faults {}, active {}, last refusal: {}",
                        a.state(),
                        fault_names(a.faults),
                        fault_names(a.active_faults),
                        last_refusal[i]
                    ));
                }
            }
        }
        // Emulator faults becoming due or ending disturb their actuator (a flood: its bus).
        for (k, f) in sched.iter().enumerate() {
            if done_sched[k] {
                continue;
            }
            let b = bus_of(f.actuator);
            let due = sync_counts[b] as f64 * T;
            if due >= f.at {
                let hit: Vec<usize> = if f.kind == "flood" {
                    (3 * b..3 * b + 3).collect()
                } else {
                    vec![f.actuator]
                };
                for i in hit {
                    last_disturbance[i] = now;
                }
                if due >= f.at + f.duration {
                    done_sched[k] = true;
                    *counts.entry(format!("sim {}", f.kind)).or_default() += 1;
                }
            }
        }
        // A bus coming back.
        if let Some((b, at)) = bus_up_at
            && now >= at
        {
            set_link(BUSES[b].1, true);
            outages.push((b, down_at, obs.now()));
            bus_up_at = None;
            last_disturbance[3 * b..3 * b + 3].fill(now);
            // The emulator must ride the outage out, as a drive does.
            if let Some(dead) = rig.sim_exited(b) {
                violations.push(format!(
                    "{}: the emulator died with its interface: {dead}",
                    BUSES[b].1
                ));
                rig.power_cycle_sim(b, &sims[b]);
                restarted_sims[b] = true;
            }
        }
        // Slots: stopped clients resume, absent ones come back.
        for (j, place) in slots.iter_mut().enumerate() {
            let slot = std::mem::replace(place, Slot::Absent(now));
            *place = match slot {
                Slot::Stopped(c, until) if now >= until => {
                    c.signal(Signal::SIGCONT);
                    for i in (0..12).filter(|&i| slot_of(i) == j) {
                        last_disturbance[i] = now;
                    }
                    Slot::Running(c)
                }
                Slot::Absent(at) if now >= at => match spawn_slot(&rig, j) {
                    Ok(c) => {
                        for i in (0..12).filter(|&i| slot_of(i) == j) {
                            last_disturbance[i] = now;
                        }
                        Slot::Running(c)
                    }
                    Err(e) => {
                        *counts.entry(format!("owner refused: {e}")).or_default() += 1;
                        Slot::Absent(now + Duration::from_secs(1))
                    }
                },
                other => other,
            };
        }
        // Process-level events.
        if now >= next_event {
            next_event = now + Duration::from_secs_f64(rng.exp(EVENT_EVERY_S));
            let ev = EVENTS[rng.below(EVENTS.len())];
            let j = rng.below(4);
            let b = rng.below(4);
            let i = rng.below(12);
            *counts.entry(format!("{ev:?}")).or_default() += 1;
            let owned_by_j: Vec<usize> = (0..12).filter(|&k| slot_of(k) == j).collect();
            match ev {
                Event::ClientQuit | Event::ClientKill | Event::ClientStop => {
                    let slot = std::mem::replace(&mut slots[j], Slot::Absent(now));
                    slots[j] = match (slot, ev) {
                        (Slot::Running(c), Event::ClientQuit) => {
                            c.quit();
                            Slot::Absent(now + Duration::from_secs_f64(rng.range(0.5, 3.0)))
                        }
                        (Slot::Running(c), Event::ClientKill) => {
                            c.kill9();
                            Slot::Absent(now + Duration::from_secs_f64(rng.range(0.5, 3.0)))
                        }
                        (Slot::Running(c), _) => {
                            c.signal(Signal::SIGSTOP);
                            Slot::Stopped(c, now + Duration::from_secs_f64(rng.range(0.2, 2.0)))
                        }
                        (other, _) => other,
                    };
                    for k in owned_by_j {
                        last_disturbance[k] = now;
                    }
                }
                Event::SeadStop => {
                    let dur = rng.range(0.2, 1.5);
                    rig.signal_sead(Signal::SIGSTOP);
                    let until = Instant::now() + Duration::from_secs_f64(dur);
                    while Instant::now() < until {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    rig.signal_sead(Signal::SIGCONT);
                    last_disturbance = [Instant::now(); 12];
                }
                Event::BusDown if bus_up_at.is_none() => {
                    set_link(BUSES[b].1, false);
                    down_at = obs.now();
                    bus_up_at = Some((b, now + Duration::from_secs_f64(rng.range(0.3, 1.5))));
                    last_disturbance[3 * b..3 * b + 3].fill(now);
                }
                Event::BusDown => {}
                Event::ForgedBusoff => {
                    let _ = CanInjector::open(BUSES[b].1).error_frame(ERR_BUSOFF);
                }
                // 32 error frames after each of 20 SYNCs, as the table's flood: a real bus's
                // ceiling per 1 ms cycle. Unpaced (as fast as a process writes for 200 ms),
                // a burst overflowed the emulator's socket (it receives error frames too)
                // and sead's frames were lost there, uncounted.
                Event::ErrorBurst => {
                    let inj = CanInjector::open(BUSES[b].1);
                    let k0 = obs.watch().syncs[b];
                    let mut k_last = k0;
                    let give_up = Instant::now() + Duration::from_secs(10);
                    while k_last < k0 + 20 && Instant::now() < give_up {
                        let k = obs.watch().syncs[b];
                        if k == k_last {
                            std::thread::sleep(Duration::from_micros(200));
                            continue;
                        }
                        k_last = k;
                        for _ in 0..32 {
                            let _ = inj.error_frame(ERR_BUSOFF);
                        }
                    }
                }
                // 100 frames in the owner's name, one in flight at a time: a publisher's
                // queue to sead holds SETPOINT_BUFFER (2) frames and keeps the newest, so a
                // burst would lose the forger's own older frames before sead saw them; each
                // frame sent then reaches sead and must be counted once. Only for a running
                // owner: one that sead lets go meanwhile (stopped past the liveness check)
                // makes them frames for an unowned actuator, counted as rejected instead.
                Event::Forge => {
                    if let Some((_, acts)) = &frame
                        && acts[i].owner_client_id != 0
                        && matches!(slots[slot_of(i)], Slot::Running(_))
                    {
                        let owner = acts[i].owner_client_id;
                        let base = acts[i].foreign_setpoints;
                        let mut sent = 0u64;
                        let give_up = Instant::now() + Duration::from_secs(20);
                        while sent < 100 && Instant::now() < give_up {
                            let _ = watcher.wait_cycle(Duration::from_millis(5));
                            let Ok(Some(t)) = watcher.telemetry() else {
                                continue;
                            };
                            let (cycle, a) = (t.timing.cycle, t.active()[i]);
                            drop(t);
                            if a.setpoint_sequence >= FORGED_SEQ || a.desired_force == FORGED_FORCE
                            {
                                violations.push(format!(
                                    "cycle {cycle}: {i} applied a forged setpoint (sequence {}, F_d {})",
                                    a.setpoint_sequence, a.desired_force
                                ));
                            }
                            if a.foreign_setpoints < base + sent {
                                continue;
                            }
                            if forger
                                .send(owner, forged_seq, i, ActuatorSetpoint::force(FORGED_FORCE))
                                .is_ok()
                            {
                                forged[i] += 1;
                                sent += 1;
                            }
                            forged_seq += 1;
                        }
                    }
                }
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    if let Some((b, _)) = bus_up_at {
        set_link(BUSES[b].1, true);
        outages.push((b, down_at, obs.now()));
    }
    // Let everything settle, then read the final counters.
    for slot in &mut slots {
        if let Slot::Stopped(c, _) = slot {
            c.signal(Signal::SIGCONT);
        }
    }
    let settle = Instant::now() + Duration::from_secs(5);
    let mut last = None;
    while Instant::now() < settle {
        let _ = watcher.wait_cycle(Duration::from_millis(20));
        if let Ok(Some(t)) = watcher.telemetry() {
            last = Some(t.active().to_vec());
        }
    }
    let last = last.expect("telemetry at the end");
    for slot in slots {
        match slot {
            Slot::Running(c) | Slot::Stopped(c, _) => c.quit(),
            Slot::Absent(_) => {}
        }
    }
    drop(forger);
    drop(watcher);
    let (stopped, exits) = rig.stop_reporting();
    let (watch, health) = obs.finish();
    for e in exits {
        violations.push(format!("exit: {e}"));
    }

    // Panics.
    for (who, out) in std::iter::once(("sead", &stopped.sead_output))
        .chain(stopped.sim_outputs.iter().map(|o| ("sea-sim", o)))
    {
        if out.contains("panicked") {
            violations.push(format!("{who} panicked:\n{out}"));
        }
    }
    // Unsafe state 1: enabled while sead was quiet.
    for &(b, g0, g1) in &watch.gaps {
        for i in 3 * b..3 * b + 3 {
            let tr = &watch.transitions[i];
            let oe_at_g0 = tr
                .iter()
                .take_while(|t| t.0 <= g0)
                .last()
                .is_some_and(|t| t.2);
            if !oe_at_g0 {
                continue;
            }
            let off = tr.iter().find(|t| t.0 > g0 && !t.2).map(|t| t.0);
            let held = off.unwrap_or(f64::INFINITY).min(g1) - g0;
            let safe_in = off.map(|t| t - g0);
            // While its interface is down the drive's reaction cannot be seen (its EMCY is
            // lost with the wire): then its first report once the wire is back must show it
            // out of operation enabled, within 1 s of the gap's end.
            let unseen = outages
                .iter()
                .any(|&(ob, d0, d1)| ob == b && d0 < g1 && d1 > g0);
            if unseen {
                if off.is_none_or(|t| t > g1 + 1.0) && g1 - g0 > QUIET_BOUND_S {
                    violations.push(format!(
                        "s{i:02} still in operation enabled after a {:.3} s SYNC gap on {} that its interface was down in (first report out of it: {:?} s after the gap)",
                        g1 - g0,
                        BUSES[b].1,
                        off.map(|t| t - g1)
                    ));
                }
                continue;
            }
            if safe_in.is_none_or(|s| s > QUIET_BOUND_S) && held > QUIET_BOUND_S {
                violations.push(format!(
                    "s{i:02} in operation enabled {held:.3} s into a {:.3} s SYNC gap on {} (> {QUIET_BOUND_S} s)",
                    g1 - g0,
                    BUSES[b].1
                ));
            }
        }
    }
    // Unsafe state 1, second half: enabled while its actuator is faulted.
    for &(i, t, syncs, bits) in &fault_onsets {
        let tr = &watch.transitions[i];
        let oe = tr
            .iter()
            .take_while(|x| x.0 <= t)
            .last()
            .is_some_and(|x| x.2);
        if !oe {
            continue;
        }
        let off = tr.iter().find(|x| x.0 > t && !x.2);
        let late = off.map(|x| x.1.saturating_sub(syncs));
        if late.is_none_or(|c| c > FAULT_BOUND_CYCLES) {
            violations.push(format!(
                "s{i:02} faulted ({}) but in operation enabled {late:?} cycles after (> {FAULT_BOUND_CYCLES})",
                fault_names(bits)
            ));
        }
    }
    // Exact counters.
    let mut counter_rows = Vec::new();
    for i in 0..12 {
        let a = &last[i];
        counter_rows.push(format!(
            "| s{i:02} | {} | {} | {} | {} | {} |",
            a.foreign_setpoints,
            forged[i],
            a.rejected_frames,
            watch.rejected[i],
            a.dropped_commands
        ));
        if a.foreign_setpoints != forged[i] {
            violations.push(format!(
                "s{i:02}: foreign_setpoints {} ≠ {} forged",
                a.foreign_setpoints, forged[i]
            ));
        }
        if a.rejected_frames != watch.rejected[i] {
            violations.push(format!(
                "s{i:02}: rejected_frames {} ≠ {} rejectable frames on the wire",
                a.rejected_frames, watch.rejected[i]
            ));
        }
    }
    // A frame the emulator sent that the kernel dropped before any socket had it (counted
    // in /proc/net/softnet_stat) is sent but not on the wire: the difference must be
    // accounted for by those drops, and is exact when there were none.
    let drops = kernel_backlog_drops().saturating_sub(drops0);
    let mut unseen = 0u64;
    let mut bus_rows = Vec::new();
    for b in 0..4 {
        let c = sim_counts(&stopped.sim_outputs[b]);
        bus_rows.push(format!(
            "| {} | {} | {:?} | {} | {} | {} |",
            BUSES[b].1,
            watch.data_frames[b],
            c,
            watch.error_frames[b],
            watch.downs[b],
            health[b].dropped
        ));
        match c {
            _ if restarted_sims[b] => {}
            Some((rx, tx)) if rx + tx >= watch.data_frames[b] => {
                unseen += rx + tx - watch.data_frames[b];
            }
            other => violations.push(format!(
                "{}: {} data frames on the wire ≠ the emulator's sent + received {other:?}",
                BUSES[b].1, watch.data_frames[b]
            )),
        }
        if health[b].dropped != 0 {
            violations.push(format!(
                "the observer dropped {} frames on {}",
                health[b].dropped, BUSES[b].1
            ));
        }
    }
    if unseen > drops {
        violations.push(format!(
            "{unseen} frames the emulators sent are not on the wire, but the kernel dropped only {drops} in its receive backlogs"
        ));
    }
    let mut text = format!(
        "\n## Soak\n\nseed {seed}; {wall:.0} s of guest wall time, {cycles} cycles ({:.2} cycles/ms), {frames_seen} telemetry frames read; 12 actuators on 4 buses at 1 kHz (lockstep)\n\n\
         | event | count |\n|---|---|\n",
        cycles as f64 / (wall * 1000.0)
    );
    for (k, v) in &counts {
        text += &format!("| {k} | {v} |\n");
    }
    text += "\n| faults latched (at onset) | count |\n|---|---|\n";
    for (k, v) in &latched_kinds {
        text += &format!("| {k} | {v} |\n");
    }
    text += &format!(
        "\nSYNC gaps > {GAP_S} s (sead not running its loop): {}\n\n| actuator | foreign_setpoints | forged | rejected_frames | rejectable on the wire | dropped_commands |\n|---|---|---|---|---|---|\n{}\n\n| bus | data frames on the wire | emulator (received, sent) | error frames | downs | observer drops |\n|---|---|---|---|---|---|\n{}\n\nframes sent by the emulators and not on the wire: {unseen}; dropped in the kernel's receive backlogs meanwhile (/proc/net/softnet_stat): {drops}\n\n{} violations{}\n",
        watch.gaps.len(),
        counter_rows.join("\n"),
        bus_rows.join("\n"),
        violations.len(),
        violations
            .iter()
            .map(|v| format!("\n- {v}"))
            .collect::<String>()
    );
    publish("soak.md", &text);
    assert!(
        violations.is_empty(),
        "soak: {} violations (seed {seed}):\n{}",
        violations.len(),
        violations.join("\n")
    );
}
