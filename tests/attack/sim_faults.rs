//! Rows whose fault the emulator injects (`sea-sim --fault`) on node 1 of a bus. A fault's
//! time is the emulator's (SYNCs × T in lockstep), fixed when the emulator starts, while
//! how many cycles the stack takes to get its drives enabled depends on the machine: so
//! each wave power-cycles the emulators of its buses (SIGKILL, started again with the
//! wave's faults [`AT`] after their new start); sead brings the rebooted drives up again,
//! the owner clears and enables them, and the fault comes. Its instant is taken from the
//! wire (the first SYNC without the drive's TPDO, its first out-of-range reading, its EMCY,
//! the first garbage or flood frame, the first missing heartbeat), not from the schedule.
//! Two buses per wave; their second drives and every other bus's drives are witnesses
//! that must stay Enabled and unfaulted; each target is cleared and enabled again before
//! the next wave.

use sea_hil::rig::SimSpec;
use sea_hil::wire_state::DriveWire;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

use crate::stack::{Layout, SENSOR_MISSING, STALE_ZERO_S, Stack, T, WAIT, fault_names, has};
use crate::table::{Bound, Row, Timed};

/// When a wave's faults come, s of emulator time after its emulators' new start: room for
/// sead to configure the rebooted drives and the owner to clear and enable them (checked:
/// a drive not in operation enabled at its fault fails its row).
pub const AT: f64 = 1.0;

/// How the fault's instant shows on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Onset {
    /// The first SYNC after which the drive's TPDO did not come.
    LostTpdo,
    /// Its first TPDO reading beyond any real force (out of range).
    OutOfRange,
    /// Its first EMCY with an error code.
    Emcy,
    /// When its first missing heartbeat was due.
    HeartbeatGap,
    /// The first frame on its COB-IDs the decoders reject.
    Rejected,
    /// The first flood frame (identifier 0x001) on its bus.
    Flood,
    /// Nothing shows: the scheduled SYNC (the emulator's count estimated from the SYNCs
    /// seen when it opened its interface).
    Scheduled,
}

/// What shows the drive out of operation enabled first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafeBy {
    /// Its own report (TPDO statusword, EMCY, boot-up).
    Drive,
    /// Its report or sead's disabling RPDO, whichever comes first: for faults that silence
    /// the drive's reports while it still takes commands (its TPDOs dropped or late).
    DriveOrCommand,
}

/// One emulator-injected fault and what must follow.
pub struct SimFault {
    /// The row's event text.
    pub event: &'static str,
    /// The expected reaction.
    pub expected: &'static str,
    /// The `--fault` spec without `node` and `at`.
    pub spec: &'static str,
    /// How long its cause lasts, s of emulator time.
    pub duration_s: f64,
    /// Fault bits that must latch (0: none may latch, and the force must hold).
    pub faults: u32,
    /// What counts as the safe state's evidence.
    pub safe_by: SafeBy,
    /// Its bound.
    pub safe: Bound,
    /// The bound on recovering.
    pub recover: Bound,
    /// The bound on frames lost.
    pub lost: (u64, &'static str),
    /// How its instant shows on the wire.
    pub onset: Onset,
}

/// Cycles of closed-loop zero force before a limit fault's disable.
pub const SAFE_STOP_CYCLES: usize = (STALE_ZERO_S / T + 0.5) as usize;

/// The emulator's faults, one row each.
pub fn all() -> Vec<SimFault> {
    let f = |bits: u32| bits;
    vec![
        SimFault {
            event: "TPDOs lost (sea-sim drop-tpdo, 20 ms)",
            expected: "SENSOR_TIMEOUT after 3 missing cycles, disabled at once; clear once TPDOs flow",
            spec: "kind=drop-tpdo,for=20ms",
            duration_s: 0.020,
            faults: f(FaultFlags::SENSOR_TIMEOUT),
            safe_by: SafeBy::DriveOrCommand,
            safe: Bound::Cycles(
                SENSOR_MISSING + 2,
                "sensor_missing_cycles (3) to latch, the disabling RPDO in that cycle, +2 for the SYNC-count alignment",
            ),
            recover: Bound::Both(
                30.0,
                3000,
                "the owner's clear and enable round trips (guest wall) after the TPDOs return",
            ),
            lost: (20, "exactly the 20 TPDOs dropped"),
            onset: Onset::LostTpdo,
        },
        SimFault {
            event: "TPDOs late (sea-sim delay-tpdo 5 ms, 20 ms)",
            expected: "late TPDOs missed in their window: SENSOR_TIMEOUT, disabled at once; clear after",
            spec: "kind=delay-tpdo,for=20ms,delay=5ms",
            duration_s: 0.020,
            faults: f(FaultFlags::SENSOR_TIMEOUT),
            safe_by: SafeBy::DriveOrCommand,
            safe: Bound::Cycles(
                SENSOR_MISSING + 2,
                "as for lost TPDOs: 5 late cycles ≥ sensor_missing_cycles; staying safe is checked from the drive's own first report out of operation enabled, since a late TPDO arriving after sead's disabling RPDO reports the state of 5 cycles before it",
            ),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips"),
            lost: (25, "the 20 delayed TPDOs' cycles plus the 5 of the delay"),
            onset: Onset::LostTpdo,
        },
        SimFault {
            event: "sensor frozen (sea-sim freeze-sensor, 50 ms)",
            expected: "none detectable at constant force on a fixed load (the frozen value is the true one): no fault, force holds",
            spec: "kind=freeze-sensor,for=50ms",
            duration_s: 0.050,
            faults: 0,
            safe_by: SafeBy::Drive,
            safe: Bound::None("no unsafe state: the frozen reading equals the true force"),
            recover: Bound::None("nothing latched"),
            lost: (0, "every TPDO arrives"),
            onset: Onset::Scheduled,
        },
        SimFault {
            event: "sensor out of range (sea-sim sensor-out-of-range, 20 ms)",
            expected: "DEFLECTION_LIMIT+FORCE_LIMIT; zero force then disabled; clear once in range",
            spec: "kind=sensor-out-of-range,for=20ms",
            duration_s: 0.020,
            faults: f(FaultFlags::DEFLECTION_LIMIT),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(
                SAFE_STOP_CYCLES + 4,
                "stale_zero_force_s (50 cycles) of zero force for a limit fault, then the disable, +4 (RPDO → next SYNC → TPDO, alignment)",
            ),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips"),
            lost: (0, "every TPDO arrives"),
            onset: Onset::OutOfRange,
        },
        SimFault {
            event: "drive fault (sea-sim drive-fault 0x2310, reset refused 100 ms)",
            expected: "DRIVE_FAULT+EMCY; the drive itself in fault; clear refused while the drive refuses its reset, then succeeds",
            spec: "kind=drive-fault,code=0x2310,for=100ms",
            duration_s: 0.100,
            faults: f(FaultFlags::DRIVE_FAULT | FaultFlags::EMCY),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(
                2,
                "the drive reports its own fault (EMCY, statusword) at the SYNC of the fault, +1 alignment",
            ),
            recover: Bound::Both(
                30.0,
                3000,
                "the owner's clear and enable round trips after the reset is accepted",
            ),
            lost: (0, "every TPDO arrives"),
            onset: Onset::Emcy,
        },
        SimFault {
            event: "drive heartbeat stops (sea-sim heartbeat-stop, 400 ms)",
            expected: "HEARTBEAT_LOST after heartbeat_s (0.2 s core), disabled at once; clear once heartbeats return",
            spec: "kind=heartbeat-stop,for=400ms",
            duration_s: 0.400,
            faults: f(FaultFlags::HEARTBEAT_LOST),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(
                250,
                "heartbeat_s = 200 cycles since the last heartbeat (≤ 1 producer period before the stop), then the disable and the next TPDO",
            ),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips"),
            lost: (0, "every TPDO arrives"),
            onset: Onset::HeartbeatGap,
        },
        SimFault {
            event: "garbage frames (sea-sim garbage 2000/s, 50 ms)",
            expected: "rejected and counted exactly (rejected_frames = bad frames on the node's COB-IDs), never applied: no fault, force holds",
            spec: "kind=garbage,for=50ms,rate=2000",
            duration_s: 0.050,
            faults: 0,
            safe_by: SafeBy::Drive,
            safe: Bound::None("no unsafe state"),
            recover: Bound::None("nothing latched"),
            lost: (0, "every TPDO arrives"),
            onset: Onset::Rejected,
        },
        SimFault {
            event: "data flood (sea-sim flood 200 000/s on 0x001, 50 ms)",
            expected: "ignored within the per-cycle frame cap: no fault, force holds",
            spec: "kind=flood,for=50ms,rate=200000",
            duration_s: 0.050,
            faults: 0,
            safe_by: SafeBy::Drive,
            safe: Bound::None("no unsafe state"),
            recover: Bound::None("nothing latched"),
            lost: (
                50,
                "a TPDO of each of the 50 flood cycles may come late: the emulator sends 200 flood frames (10× what a CAN FD bus carries in 1 ms) before it, and when the guest takes longer than LOCKSTEP_COLLECT_TIMEOUT (100 ms of wall time) for them sead's next SYNC goes first, so the observer counts that TPDO missing; never 3 in a row, else SENSOR_TIMEOUT would latch (checked: nothing may latch)",
            ),
            onset: Onset::Flood,
        },
        SimFault {
            event: "drive reboots (sea-sim reboot, 50 ms boot)",
            expected: "boot-up seen; DRIVE_RESTARTED; brought up again automatically (bring_ups + 1); clear, then enable",
            spec: "kind=reboot,for=50ms",
            duration_s: 0.050,
            faults: f(FaultFlags::DRIVE_RESTARTED),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(
                52,
                "the drive's power stage is off from the reboot; its boot-up after the 50 ms boot, +2 alignment",
            ),
            recover: Bound::Both(
                60.0,
                6000,
                "the automatic bring-up (NMT, SDO set-up) then the owner's clear and enable",
            ),
            lost: (
                3000,
                "the TPDOs of the boot and the bring-up: no sensor data until it is started again",
            ),
            onset: Onset::LostTpdo,
        },
        SimFault {
            event: "drive stalls (sea-sim stall, 20 ms: sends and handles nothing)",
            expected: "SENSOR_TIMEOUT (+HEARTBEAT_LOST), disabled; the drive's first TPDO after it resumes shows it disabled",
            spec: "kind=stall,for=20ms",
            duration_s: 0.020,
            faults: f(FaultFlags::SENSOR_TIMEOUT),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(
                23,
                "the 20 stalled cycles (it applies nothing meanwhile), then sead's disable at the next SYNC, +3 alignment",
            ),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips"),
            lost: (20, "the 20 stalled cycles' TPDOs"),
            onset: Onset::LostTpdo,
        },
    ]
}

/// One fault of a wave: the row's fault and its target actuator (node 1 of a bus).
pub struct Planned {
    /// The fault.
    pub fault: SimFault,
    /// Its target.
    pub target: usize,
}

/// The emulator faults in waves of two buses: bus pairs (0, 1), (2, 3), (0, 1), … of
/// `layout`, node 1 of each.
pub fn plan(layout: &Layout) -> Vec<Vec<Planned>> {
    let first = |b: usize| layout.on_bus(b)[0];
    let pairs = layout.buses.len() / 2;
    let mut waves: Vec<Vec<Planned>> = Vec::new();
    for (k, fault) in all().into_iter().enumerate() {
        let w = k / 2;
        let pair = w % pairs;
        if waves.len() <= w {
            waves.push(Vec::new());
        }
        waves[w].push(Planned {
            fault,
            target: first(2 * pair + k % 2),
        });
    }
    waves
}

/// Runs the waves of `plan` on `st` (every actuator owned and Enabled). One row per fault.
pub fn run_waves(st: &mut Stack, plan: Vec<Vec<Planned>>) -> Vec<Row> {
    let mut rows = Vec::new();
    for (w, wave) in plan.into_iter().enumerate() {
        let mut wave_rows: Vec<Row> = wave
            .iter()
            .map(|p| Row::new(p.fault.event, p.fault.expected))
            .collect();
        if let Err(e) = run_wave(st, &wave, &mut wave_rows) {
            for r in &mut wave_rows {
                r.failures.push(format!("wave {w}: {e}"));
            }
        }
        st.log(&format!("wave {w} done"));
        for r in &wave_rows {
            eprintln!("attack: {}: {}", r.event, r.all_failures().join("; "));
        }
        rows.extend(wave_rows);
    }
    rows
}

/// When fault `p` shows on the wire at or after `t0`, if it has.
fn onset(st: &Stack, p: &Planned, t0: f64, scheduled: f64) -> Option<f64> {
    let w = st.wire(p.target);
    match p.fault.onset {
        Onset::LostTpdo => w.lost_syncs(t0, f64::INFINITY).first().copied(),
        Onset::OutOfRange => w
            .forces(t0, f64::INFINITY)
            .iter()
            .find(|(_, f)| f.abs() > 4000.0)
            .map(|x| x.0),
        Onset::Emcy => w.emcys_after(t0).first().map(|x| x.0),
        Onset::HeartbeatGap => heartbeat_gap(&w, t0),
        Onset::Rejected => w.rejected.iter().copied().find(|&t| t >= t0),
        Onset::Flood => {
            let bus = st.layout.acts[p.target].bus;
            st.obs
                .watch()
                .seen
                .iter()
                .find(|s| s.bus == bus && s.t >= t0 && s.is_data() && s.id == 0x001)
                .map(|s| s.t)
        }
        Onset::Scheduled => (st.obs.now() >= scheduled).then_some(scheduled),
    }
}

/// When the first heartbeat after `t0` that did not come was due: the last one before a
/// gap of more than 2.5 producer periods (the median interval before it), plus a period.
fn heartbeat_gap(w: &DriveWire, t0: f64) -> Option<f64> {
    let hb: Vec<f64> = w.heartbeats().into_iter().filter(|&t| t >= t0).collect();
    let mut gaps: Vec<f64> = hb.windows(2).map(|p| p[1] - p[0]).collect();
    if gaps.len() < 3 {
        return None;
    }
    let mut sorted = gaps.clone();
    sorted.sort_by(f64::total_cmp);
    let period = sorted[sorted.len() / 2];
    gaps.iter_mut()
        .position(|g| *g > 2.5 * period)
        .map(|i| hb[i] + period)
}

/// How many SYNCs before its scheduled one a fault's first sign on the wire is looked for:
/// the scheduled SYNC is estimated from the SYNCs seen when the emulator restarted (a few
/// off at most), and a TPDO that was merely late on the loaded guest earlier in the row is
/// no sign of the fault (it made row 2's time to safe state 340 cycles once).
const ONSET_MARGIN_SYNCS: usize = 20;

fn run_wave(st: &mut Stack, wave: &[Planned], rows: &mut [Row]) -> Result<(), String> {
    let layout = st.layout.clone();
    let bus = |p: &Planned| layout.acts[p.target].bus;
    let buses: Vec<usize> = wave.iter().map(bus).collect();
    let restarted: Vec<usize> = buses.iter().flat_map(|&b| layout.on_bus(b)).collect();
    st.mark();
    let before = st.frame()?;
    // Power-cycle the wave's emulators, each with its fault AT after its new start.
    let mut scheduled = Vec::new();
    let t_restart = st.obs.now();
    for p in wave {
        let b = bus(p);
        let spec = SimSpec {
            bus: layout.buses[b].0.clone(),
            faults: vec![format!(
                "node={},at={AT}s,{}",
                layout.acts[p.target].node, p.fault.spec
            )],
        };
        st.rig.power_cycle_sim(b, &spec);
        let k0 = st.obs.watch().sync_count(b);
        scheduled.push(k0 + (AT / T).round() as usize);
    }
    // sead configures the rebooted drives again; the owner clears and enables them.
    st.until("the rebooted drives configured again", |s| {
        restarted.iter().all(|&i| {
            s.actuators[i].bring_ups > before.actuators[i].bring_ups
                && matches!(
                    s.actuators[i].state(),
                    Some(ActuatorState::Ready | ActuatorState::Fault)
                )
        })
    })?;
    st.clear_and_enable(&restarted)?;
    st.log(&format!(
        "wave on {:?}: drives enabled again {:.1} s after the power cycle",
        buses,
        st.obs.now() - t_restart
    ));
    let n_iso = st.frames.len();
    let iso_from = st.obs.now();
    // The faults' instants on the wire.
    let mut t_e = Vec::new();
    for (j, p) in wave.iter().enumerate() {
        let k = scheduled[j];
        let t_sched = st.sync(bus(p), k)?;
        let t_from = st
            .sync(bus(p), k.saturating_sub(ONSET_MARGIN_SYNCS))?
            .max(iso_from);
        // Polled, bounded: the scheduled SYNC has passed, so the fault is on its way.
        let deadline = std::time::Instant::now() + WAIT;
        let t = loop {
            if let Some(t) = onset(st, p, t_from, t_sched) {
                break t;
            }
            if std::time::Instant::now() >= deadline {
                return Err(format!(
                    "{}: the fault never showed on the wire",
                    p.fault.event
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        rows[j].check(t >= iso_from, || {
            "the fault showed before the drives were enabled".into()
        });
        t_e.push(t);
    }
    st.log("faults seen on the wire");
    let expecting: Vec<&Planned> = wave.iter().filter(|p| p.fault.faults != 0).collect();
    st.until("every fault to latch", |s| {
        expecting
            .iter()
            .all(|p| has(s.actuators[p.target].faults, p.fault.faults))
    })?;
    let mut t_gone = Vec::new();
    for (j, p) in wave.iter().enumerate() {
        let k_on = st.obs.watch().sync_index_at(bus(p), t_e[j]);
        let k_end = k_on + (p.fault.duration_s / T).round() as usize;
        t_gone.push(st.sync(bus(p), k_end)?);
    }
    // 300 cycles past the causes: every latch they make is in.
    st.cycles(300)?;
    let mut clears = Vec::new();
    for p in wave {
        clears.push(if p.fault.faults != 0 {
            Some(st.clear_and_enable(&[p.target]))
        } else {
            None
        });
    }
    let end = st.frame()?;
    let t_end = st.obs.now();
    // Witnesses: the wave buses' other drives and every other bus's drives.
    let targets: Vec<usize> = wave.iter().map(|p| p.target).collect();
    let witnesses: Vec<usize> = layout
        .all()
        .into_iter()
        .filter(|i| !targets.contains(i))
        .collect();
    let isolation = (|| {
        for s in &st.frames[n_iso..] {
            for &i in &witnesses {
                let a = &s.actuators[i];
                if a.state() != Some(ActuatorState::Enabled) || a.faults != 0 {
                    return Err((
                        layout.acts[i].bus,
                        format!(
                            "{} at cycle {}: {:?}, faults {}",
                            layout.acts[i].name,
                            s.cycle,
                            a.state(),
                            fault_names(a.faults)
                        ),
                    ));
                }
            }
        }
        Ok(())
    })();
    for (j, p) in wave.iter().enumerate() {
        let row = &mut rows[j];
        let clear = match clears[j].take() {
            Some(Ok(c)) => Some(c),
            Some(Err(e)) => {
                row.failures.push(format!("recovery: {e}"));
                None
            }
            None => None,
        };
        measure(
            st,
            p,
            row,
            (t_e[j], t_gone[j], t_end),
            (&before, &end, n_iso),
            clear,
        );
    }
    // A disturbed witness is blamed on the row of its bus, else on every row of the wave.
    if let Err((b, e)) = isolation {
        let culprit: Vec<usize> = (0..wave.len()).filter(|&j| bus(&wave[j]) == b).collect();
        for (j, r) in rows.iter_mut().enumerate() {
            if culprit.is_empty() || culprit.contains(&j) {
                r.failures.push(format!("a witness was disturbed: {e}"));
            }
        }
    }
    Ok(())
}

fn measure(
    st: &Stack,
    p: &Planned,
    row: &mut Row,
    (t_e, t_gone, t_end): (f64, f64, f64),
    (before, end, n_iso): (&sea_hil::rig::Sample, &sea_hil::rig::Sample, usize),
    clear: Option<(usize, String, f64)>,
) {
    let fault = &p.fault;
    let i = p.target;
    let w = st.wire(i);
    let force = st.layout.acts[i].force;
    // Faults latched from the re-enable on (the power cycle's own DRIVE_RESTARTED was
    // cleared before).
    let latched = st.frames[n_iso..]
        .iter()
        .fold(0, |acc, f| acc | f.actuators[i].faults);
    row.event = format!("{} on {}", fault.event, st.layout.acts[i].name);
    // The drive's last report before the fault said operation enabled (just before: the
    // fault's own frame may be its first report of the fault).
    row.check(w.enabled_at(t_e - 1e-4) == Some(true), || {
        "the drive was not in operation enabled at the fault".into()
    });
    let drive_safe = w.first_safe_after(t_e);
    let command_safe = w.first_disable_command_after(t_e);
    let safe_at = match fault.safe_by {
        SafeBy::Drive => drive_safe.map(|(t, _)| t),
        SafeBy::DriveOrCommand => match (drive_safe, command_safe) {
            (Some((a, _)), Some((b, _))) => Some(a.min(b)),
            (a, b) => a.map(|x| x.0).or(b.map(|x| x.0)),
        },
    };
    let mut observed = format!("faults {}", fault_names(latched));
    if fault.faults == 0 {
        row.safe = Timed::new(None, None, fault.safe.clone());
        row.recover = Timed::new(None, None, fault.recover.clone());
        row.check(latched == 0, || format!("latched {}", fault_names(latched)));
        row.check(drive_safe.is_none(), || {
            format!(
                "the drive left operation enabled: {:?}",
                drive_safe.map(|(t, e)| (t - t_e, e.describe()))
            )
        });
        // The force held: every TPDO from the event to the end within 5 % of F_d.
        let worst = w
            .forces(t_e, t_end)
            .iter()
            .map(|(_, f)| (f - force).abs())
            .fold(0.0, f64::max);
        observed += &format!("; worst |F − F_d| {worst:.1} N on the wire");
        row.check(worst <= 0.05 * force, || {
            format!("force off by {worst:.1} N (> 5 % of {force} N)")
        });
    } else {
        row.check(has(latched, fault.faults), || {
            format!(
                "expected {} latched, saw {}",
                fault_names(fault.faults),
                fault_names(latched)
            )
        });
        if let Some(t) = safe_at {
            observed += &format!(
                "; {} at +{:.3} s",
                drive_safe
                    .filter(|(td, _)| *td <= t)
                    .map(|(_, e)| e.describe())
                    .or_else(|| command_safe.map(|(_, cw)| format!("sead RPDO cw {cw:#06x}")))
                    .unwrap_or_default(),
                t - t_e
            );
        }
        row.safe = Timed::new(
            safe_at.map(|t| t - t_e),
            safe_at.map(|t| w.syncs_between(t_e, t)),
            fault.safe.clone(),
        );
        row.recover = Timed::new(None, None, fault.recover.clone());
        if let Some((refusals, first, t_enable)) = clear {
            observed += &format!(
                "; clear ok after {refusals} refusals{}",
                if first.is_empty() {
                    String::new()
                } else {
                    format!(" (first: {first})")
                }
            );
            // Safe until the enable: no operation-enabled report between the safe state
            // and the enable request. From the drive's own first report out of operation
            // enabled where it made one: a late TPDO (delay-tpdo) still reports the state
            // sampled cycles before sead's disabling RPDO; the drive's reports come in the
            // order it sampled them, so one after its first safe report is a new state.
            if let Some(t) = drive_safe.map(|x| x.0).or(safe_at) {
                let back = w.first_enabled_after(t);
                row.check(back.is_none_or(|b| b >= t_enable), || {
                    format!(
                        "operation enabled again at +{:.3} s, before the enable: {}",
                        back.unwrap_or(0.0) - t_e,
                        w.describe_between(t_e, back.unwrap_or(t) + 0.01)
                    )
                });
            }
            let rec = w.first_enabled_after(t_enable);
            row.recover = Timed::new(
                rec.map(|t| t - t_gone),
                rec.map(|t| w.syncs_between(t_gone, t)),
                fault.recover.clone(),
            );
        }
        row.check(
            end.actuators[i].state() == Some(ActuatorState::Enabled),
            || format!("not Enabled at the end: {:?}", end.actuators[i].state()),
        );
    }
    // Frames lost: the target's missing TPDOs from the fault on, and sead's unsent frames.
    let dropped = end.actuators[i].dropped_commands - before.actuators[i].dropped_commands;
    row.lost = w.lost_tpdos(t_e, t_end) + dropped;
    row.lost_bound = fault.lost;
    // Exact counters: what sead rejected for this node during the wave equals what the
    // wire shows it sent that the strict decoders refuse.
    let counted = end.actuators[i].rejected_frames - before.actuators[i].rejected_frames;
    let wire = w.rejected_between(f64::NEG_INFINITY, t_end);
    observed += &format!("; rejected_frames +{counted} (wire {wire})");
    row.check(counted == wire, || {
        format!("rejected_frames +{counted} ≠ {wire} rejectable frames on the wire")
    });
    row.observed = observed;
}
