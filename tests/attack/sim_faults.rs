//! Rows whose fault the emulator injects (`sea-sim --fault`, on node 1 of vcan0: actuator
//! `a`) at emulator time [`AT`], which in lockstep is SYNC number AT/T: the observer counts
//! the SYNCs too, so it knows the event's instant on the wire exactly.

use sea_hil::rig::SimSpec;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

use crate::stack::{
    A, BUSES, FORCES, LIMITS, SENSOR_MISSING, STALE_ZERO_S, Stack, T, fault_names, has,
    robot_file,
};
use crate::table::{Bound, Row, Timed};

/// When the fault starts, s of emulator time: late enough for bring-up, enabling and 300
/// cycles of settling (checked).
pub const AT: f64 = 5.0;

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
                "as for lost TPDOs: 5 late cycles ≥ sensor_missing_cycles",
            ),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips"),
            lost: (25, "the 20 delayed TPDOs' cycles plus the 5 of the delay"),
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
        },
        SimFault {
            event: "drive fault (sea-sim drive-fault 0x2310, reset refused 100 ms)",
            expected: "DRIVE_FAULT+EMCY; the drive itself in fault; clear refused while the drive refuses its reset, then succeeds",
            spec: "kind=drive-fault,code=0x2310,for=100ms",
            duration_s: 0.100,
            faults: f(FaultFlags::DRIVE_FAULT | FaultFlags::EMCY),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(2, "the drive reports its own fault (EMCY, statusword) at the SYNC of the fault, +1 alignment"),
            recover: Bound::Both(30.0, 3000, "the owner's clear and enable round trips after the reset is accepted"),
            lost: (0, "every TPDO arrives"),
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
            lost: (0, "every TPDO arrives"),
        },
        SimFault {
            event: "drive reboots (sea-sim reboot, 50 ms boot)",
            expected: "boot-up seen; DRIVE_RESTARTED; brought up again automatically (bring_ups + 1); clear, then enable",
            spec: "kind=reboot,for=50ms",
            duration_s: 0.050,
            faults: f(FaultFlags::DRIVE_RESTARTED),
            safe_by: SafeBy::Drive,
            safe: Bound::Cycles(52, "the drive's power stage is off from the reboot; its boot-up after the 50 ms boot, +2 alignment"),
            recover: Bound::Both(60.0, 6000, "the automatic bring-up (NMT, SDO set-up) then the owner's clear and enable"),
            lost: (3000, "the TPDOs of the boot and the bring-up: no sensor data until it is started again"),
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
        },
    ]
}

/// Runs one emulator fault as a row.
pub fn run(fault: &SimFault, scenario: &str) -> Row {
    let mut row = Row::new(fault.event, fault.expected);
    if let Err(e) = measure(fault, scenario, &mut row) {
        row.failures.push(e);
    }
    row
}

fn measure(fault: &SimFault, scenario: &str, row: &mut Row) -> Result<(), String> {
    let k = (AT / T).round() as usize;
    let k_end = ((AT + fault.duration_s) / T).round() as usize;
    let sims = [
        SimSpec {
            bus: BUSES[0].into(),
            faults: vec![format!("node=1,at={AT}s,{}", fault.spec)],
        },
        SimSpec::plain(BUSES[1]),
    ];
    let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &sims);
    st.own_and_enable();
    st.cycles(300)?;
    let seen = st.obs.watch().sync_count(0);
    if seen + 10 >= k {
        return Err(format!(
            "enabled and settled only at SYNC {seen}, too late for the fault at SYNC {k}: raise AT"
        ));
    }
    let t_e = st.sync(0, k)?;
    let mut latched = 0u32;
    let mut clear = None;
    if fault.faults != 0 {
        let s = st.until("the fault to latch", |s| has(s.actuators[A].faults, fault.faults))?;
        latched |= s.actuators[A].faults;
    }
    let t_gone = st.sync(0, k_end)?;
    // 300 cycles past the cause: every latch it makes is in.
    let s = st.cycles(300)?;
    latched |= st.frames.iter().fold(0, |acc, f| acc | f.actuators[A].faults);
    let _ = s;
    if fault.faults != 0 {
        clear = Some(st.clear_and_enable(A)?);
    }
    let end = st.frame()?;
    let t_end = st.obs.now();
    let w = st.wire(A);
    let before = st.frames.first().cloned().ok_or("no frames")?;
    // Observed.
    row.check(w.enabled_at(t_e) == Some(true), || {
        "the drive was not in operation enabled at the event".into()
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
        row.check(latched == 0, || format!("latched {}", fault_names(latched)));
        row.check(drive_safe.is_none(), || {
            format!(
                "the drive left operation enabled: {:?}",
                drive_safe.map(|(t, e)| (t - t_e, e.describe()))
            )
        });
        // The force held: every TPDO from the event to the end within 5 % of F_a.
        let worst = w
            .forces(t_e, t_end)
            .iter()
            .map(|(_, f)| (f - FORCES[A]).abs())
            .fold(0.0, f64::max);
        observed += &format!("; worst |F − F_d| {worst:.1} N on the wire");
        row.check(worst <= 0.05 * FORCES[A], || {
            format!("force off by {worst:.1} N (> 5 % of {} N)", FORCES[A])
        });
        row.recover = Timed::new(None, None, fault.recover.clone());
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
        let (refusals, first, t_enable) = clear.clone().expect("cleared");
        observed += &format!(
            "; clear ok after {refusals} refusals{}",
            if first.is_empty() {
                String::new()
            } else {
                format!(" (first: {first})")
            }
        );
        // Safe until the enable: no operation-enabled report between the safe state and
        // the enable request.
        if let Some(t) = safe_at {
            let back = w.first_enabled_after(t);
            row.check(back.is_none_or(|b| b >= t_enable), || {
                format!(
                    "operation enabled again at +{:.3} s, before the enable",
                    back.unwrap_or(0.0) - t_e
                )
            });
        }
        let rec = w.first_enabled_after(t_enable);
        row.recover = Timed::new(
            rec.map(|t| t - t_gone),
            rec.map(|t| w.syncs_between(t_gone, t)),
            fault.recover.clone(),
        );
        row.check(end.actuators[A].state() == Some(ActuatorState::Enabled), || {
            format!("not Enabled at the end: {:?}", end.actuators[A].state())
        });
    }
    // Frames lost: the target's missing TPDOs from the event on, and sead's unsent frames.
    let dropped = end.actuators[A].dropped_commands - before.actuators[A].dropped_commands;
    row.lost = w.lost_tpdos(t_e, t_end) + dropped;
    row.lost_bound = fault.lost;
    // Exact counters: what sead rejected for this node equals what the wire shows it sent
    // that the strict decoders refuse.
    let wire_rejected = w.rejected_between(f64::NEG_INFINITY, t_end);
    observed += &format!(
        "; rejected_frames {} (wire {wire_rejected})",
        end.actuators[A].rejected_frames
    );
    row.check(end.actuators[A].rejected_frames == wire_rejected, || {
        format!(
            "rejected_frames {} ≠ {wire_rejected} rejectable frames on the wire",
            end.actuators[A].rejected_frames
        )
    });
    if let Err(e) = st.isolated(&[1, 2]) {
        row.failures.push(format!("not isolated: {e}"));
    }
    row.observed = observed;
    let (_stopped, _rec, health) = st.finish();
    row.check(health.iter().all(|h| h.dropped == 0), || {
        format!("the observer dropped frames: {health:?}")
    });
    Ok(())
}
