//! Rows caused from outside the emulator: sead killed (SIGKILL) or stopped (SIGSTOP), the
//! owner killed or stopped, the bus's interface taken down and up, a bus whose drives are
//! absent at start, and the two supervisor limits that need their own robot file (command
//! saturation, motor position).

use std::process::Command;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use sea_hil::bins::workspace_bin;
use sea_hil::client_proc::ClientProc;
use sea_hil::inject::set_link;
use sea_hil::rig::SimSpec;
use sea_hil::wire_state::DriveWire;
use sea_protocol::shm::telemetry::{ActuatorState, BusHealth, FaultFlags};

use crate::sim_faults::SAFE_STOP_CYCLES;
use crate::stack::{
    A, ACTUATORS, BUSES, FORCES, IFACES, LIMITS, MASTER_HB_S, STALE_S, Stack, T, WAIT,
    fault_names, has, robot_file,
};
use crate::table::{Bound, Row, Timed};

/// The drive's watchdog (guest wall time) plus what the guest's scheduling adds: the
/// emulator process wakes for it among sead, the owner and the observer on two emulated
/// CPUs.
const WATCHDOG_BOUND: f64 = MASTER_HB_S + 0.5;
const WATCHDOG_REASON: &str = "master_heartbeat_s (0.5 s, the drive's consumer time) + 0.5 s for the emulator's wake-up in the loaded guest";

/// Runs `f` as a row: its error, if any, is a failure of the row.
pub fn row(event: &str, expected: &str, f: impl FnOnce(&mut Row) -> Result<(), String>) -> Row {
    let mut r = Row::new(event, expected);
    if let Err(e) = f(&mut r) {
        r.failures.push(e);
    }
    r
}

/// The time from `t_e` to the first report of drive `i` out of operation enabled, waiting
/// for it on the wire (bounded); with its evidence.
fn wait_safe(st: &Stack, i: usize, t_e: f64) -> Option<(f64, String)> {
    let spec = crate::stack::drive_spec(i);
    st.obs.wait_for(WAIT, |r| {
        DriveWire::of(&r.seen, spec)
            .first_safe_after(t_e)
            .map(|(t, e)| (t, e.describe()))
    })
}

/// Fills `row.safe` from drive `i`'s first report after `t_e`, checking it was enabled then.
fn safe_of(st: &Stack, row: &mut Row, i: usize, t_e: f64, bound: Bound) -> Option<(f64, String)> {
    let w = st.wire(i);
    row.check(w.enabled_at(t_e) == Some(true), || {
        format!("{} was not in operation enabled at the event", ACTUATORS[i].0)
    });
    let s = wait_safe(st, i, t_e);
    let w = st.wire(i);
    row.safe = Timed::new(
        s.as_ref().map(|(t, _)| t - t_e),
        s.as_ref().map(|(t, _)| w.syncs_between(t_e, *t)),
        bound,
    );
    s
}

/// b and c after an event that silences sead: each out of operation enabled within the
/// watchdog's bound (checked into `row`); their evidence.
fn others_safe(st: &Stack, row: &mut Row, t_e: f64) -> Vec<Option<String>> {
    ACTUATORS
        .iter()
        .enumerate()
        .skip(1)
        .map(|(i, (name, _, _))| {
            let o = wait_safe(st, i, t_e);
            row.check(
                o.as_ref().is_some_and(|(t, _)| t - t_e <= WATCHDOG_BOUND),
                || format!("{name} not safe within {WATCHDOG_BOUND} s: {o:?}"),
            );
            o.map(|(t, e)| format!("{name} {e} +{:.3} s", t - t_e))
        })
        .collect()
}

/// Fills `row.recover` from `t_gone` to drive `i`'s first operation-enabled report after
/// the enable requested at `t_enable`, and checks it stayed out of operation enabled from
/// `t_safe` until then.
fn recover_of(st: &Stack, row: &mut Row, i: usize, t_gone: f64, t_safe: f64, t_enable: f64, bound: Bound) {
    let w = st.wire(i);
    let back = w.first_enabled_after(t_safe);
    row.check(back.is_none_or(|b| b >= t_enable), || {
        format!(
            "{} in operation enabled again {:.3} s before the enable",
            ACTUATORS[i].0,
            t_enable - back.unwrap_or(t_enable)
        )
    });
    let rec = w.first_enabled_after(t_enable);
    row.recover = Timed::new(
        rec.map(|t| t - t_gone),
        rec.map(|t| w.syncs_between(t_gone, t)),
        bound,
    );
}

/// Frames lost for actuator `i` from `t_e` to now: missing TPDOs after SYNCs, plus sead's
/// unsent frames counted from `dropped_before`.
fn lost_of(st: &mut Stack, i: usize, t_e: f64, dropped_before: u64) -> Result<u64, String> {
    let end = st.frame()?;
    let dropped = end.actuators[i]
        .dropped_commands
        .saturating_sub(dropped_before);
    Ok(st.wire(i).lost_tpdos(t_e, st.obs.now()) + dropped)
}

/// Every actuator's latched faults in the frames received since frame `from`.
fn latched_since(st: &Stack, from: usize, i: usize) -> u32 {
    st.frames[from..]
        .iter()
        .fold(0, |acc, f| acc | f.actuators[i].faults)
}

/// `sea clear a b c` (the CLI, as a user would), retried while it is refused (bounded);
/// the number of refusals and the first refusal's text.
fn sea_clear(st: &mut Stack, names: &[&str]) -> Result<(usize, String), String> {
    let deadline = Instant::now() + WAIT;
    let mut refusals = 0;
    let mut first = String::new();
    loop {
        let out = Command::new(workspace_bin("sea"))
            .arg("clear")
            .args(names)
            .envs(st.rig.client_env())
            .output()
            .map_err(|e| format!("sea clear: {e}"))?;
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if out.status.success() {
            return Ok((refusals, first));
        }
        if refusals == 0 {
            first = text.trim().replace('\n', " / ");
        }
        refusals += 1;
        if Instant::now() >= deadline {
            return Err(format!("sea clear refused {refusals} times: {text}"));
        }
        st.cycles(20)?;
    }
}

/// A fresh owner process that claims every actuator, holds [`FORCES`], clears and enables.
fn new_owner(st: &mut Stack) -> Result<f64, String> {
    if let Some(o) = st.owner.take() {
        o.quit();
    }
    let mut owner = ClientProc::spawn(&st.rig);
    owner.cmd("claim 0,1,2")?;
    for (i, f) in FORCES.iter().enumerate() {
        owner.cmd(&format!("force {i} {f}"))?;
    }
    st.owner = Some(owner);
    let t = st.obs.now();
    st.enable(&[0, 1, 2])?;
    Ok(t)
}

/// kill -9 of sead.
pub fn kill_sead(scenario: &str) -> Row {
    row(
        "sead killed (SIGKILL) with every drive enabled and loaded",
        "each drive hears no heartbeat from sead: fault reaction (EMCY 0x8130) within master_heartbeat_s; sead started again brings them up; clear, enable",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let t_e = st.obs.now();
            let _out = st.rig.kill_sead();
            let mut evidence = Vec::new();
            let s = safe_of(&st, row, A, t_e, Bound::Wall(WATCHDOG_BOUND, WATCHDOG_REASON));
            evidence.extend(others_safe(&st, row, t_e));
            let w = st.wire(A);
            let syncs_after = w.syncs.iter().filter(|&&t| t > t_e + 0.05).count();
            row.check(syncs_after == 0, || format!("{syncs_after} SYNCs after the kill"));
            let t_gone = st.obs.now();
            st.rig.restart_sead();
            st.watcher = st.rig.client();
            let t_enable = new_owner(&mut st)?;
            recover_of(
                &st,
                row,
                A,
                t_gone,
                s.as_ref().map_or(t_e, |x| x.0),
                t_enable,
                Bound::Wall(60.0, "sead's start-up and the bring-up of three drives (NMT reset, SDO set-up) in the guest, then claim and enable"),
            );
            row.lost = lost_of(&mut st, A, t_e, 0)?;
            row.lost_bound = (2000, "the TPDOs of the new sead's bring-up cycles (drives pre-operational): none while it was dead");
            row.observed = format!(
                "a {}; {}; no SYNC after the kill",
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e)).unwrap_or("never safe".into()),
                evidence.into_iter().flatten().collect::<Vec<_>>().join("; ")
            );
            st.finish();
            Ok(())
        },
    )
}

/// SIGSTOP of sead.
pub fn stop_sead(scenario: &str) -> Row {
    row(
        "sead stopped (SIGSTOP) with every drive enabled, until they react; then SIGCONT",
        "fault reaction of each drive (EMCY 0x8130) within master_heartbeat_s; after SIGCONT sead latches their faults; clear, enable",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let t_e = st.obs.now();
            st.rig.signal_sead(Signal::SIGSTOP);
            let s = safe_of(&st, row, A, t_e, Bound::Wall(WATCHDOG_BOUND, WATCHDOG_REASON));
            let others = others_safe(&st, row, t_e);
            let t_gone = st.obs.now();
            st.rig.signal_sead(Signal::SIGCONT);
            let f = st.until("a fault latched after SIGCONT", |s| s.actuators[A].faults != 0)?;
            let (refusals, first, t_enable) = st.clear_and_enable(A)?;
            for i in 1..3 {
                st.clear_and_enable(i)?;
            }
            recover_of(
                &st,
                row,
                A,
                t_gone,
                s.as_ref().map_or(t_e, |x| x.0),
                t_enable,
                Bound::Wall(30.0, "the owner's clear (the drive's fault reset, accepted once sead's heartbeat is back) and enable"),
            );
            let latched = latched_since(&st, n0, A) | f.actuators[A].faults;
            row.lost = lost_of(&mut st, A, t_e, f.actuators[A].dropped_commands)?;
            row.lost_bound = (0, "no SYNC while stopped, no TPDO missing after");
            row.observed = format!(
                "a {}; {}; then {}; clear ok after {refusals} refusals{}",
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e)).unwrap_or("never safe".into()),
                others.into_iter().flatten().collect::<Vec<_>>().join("; "),
                fault_names(latched),
                if first.is_empty() { String::new() } else { format!(" (first: {first})") }
            );
            st.finish();
            Ok(())
        },
    )
}

/// kill -9 of the owner.
pub fn kill_client(scenario: &str) -> Row {
    row(
        "owner killed (SIGKILL) holding every actuator",
        "CLIENT_LOST; zero force, then disabled; `sea clear` succeeds (nobody owns them); a new owner enables",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let before = st.frame()?;
            let t_e = st.obs.now();
            st.owner.take().expect("owner").kill9();
            let s = safe_of(
                &st,
                row,
                A,
                t_e,
                Bound::Both(
                    2.0,
                    SAFE_STOP_CYCLES + 60,
                    "the daemon's liveness check (every 50 ms wall) + 50 cycles of zero force + the disable; 2 s for the guest's scheduling",
                ),
            );
            st.until("CLIENT_LOST", |s| has(s.actuators[A].faults, FaultFlags::CLIENT_LOST))?;
            // Zero force before the disable: the last force the drive reported in operation
            // enabled.
            let w = st.wire(A);
            let t_s = s.as_ref().map_or(t_e, |x| x.0);
            let at_disable = w.forces(t_e, t_s).last().map(|x| x.1);
            row.check(at_disable.is_some_and(|f| f.abs() <= 0.15 * FORCES[A]), || {
                format!("force at the disable {at_disable:?} N: not near zero (≤ 15 % of {} N)", FORCES[A])
            });
            let t_gone = st.obs.now();
            let (refusals, first) = sea_clear(&mut st, &["a", "b", "c"])?;
            let t_enable = new_owner(&mut st)?;
            recover_of(
                &st,
                row,
                A,
                t_gone,
                t_s,
                t_enable,
                Bound::Wall(30.0, "`sea clear` as a process, a new owner's claim and enable"),
            );
            let latched = latched_since(&st, n0, A);
            row.check(has(latched, FaultFlags::CLIENT_LOST), || format!("latched {}", fault_names(latched)));
            row.lost = lost_of(&mut st, A, t_e, before.actuators[A].dropped_commands)?;
            row.observed = format!(
                "{}; {} ; force at disable {:.1} N; sea clear ok after {refusals} refusals{}",
                fault_names(latched),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e)).unwrap_or("never safe".into()),
                at_disable.unwrap_or(f64::NAN),
                if first.is_empty() { String::new() } else { format!(" (first: {first})") }
            );
            st.finish();
            Ok(())
        },
    )
}

/// SIGSTOP of the owner.
pub fn stop_client(scenario: &str) -> Row {
    row(
        "owner stopped (SIGSTOP) past setpoint_stale_s; then SIGCONT",
        "SETPOINT_STALE; zero force, then disabled; after SIGCONT the owner's clear succeeds (finding 3), enable",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let before = st.frame()?;
            let t_e = st.obs.now();
            st.owner().signal(Signal::SIGSTOP);
            let stale_cycles = (STALE_S / T).round() as usize;
            let s = safe_of(
                &st,
                row,
                A,
                t_e,
                Bound::Cycles(
                    stale_cycles + SAFE_STOP_CYCLES + 5,
                    "setpoint_stale_s (500 cycles) from its last frame, 50 cycles of zero force, the disable and the next TPDO",
                ),
            );
            st.until("SETPOINT_STALE", |s| has(s.actuators[A].faults, FaultFlags::SETPOINT_STALE))?;
            let t_gone = st.obs.now();
            st.owner().signal(Signal::SIGCONT);
            let (refusals, first, t_enable) = st.clear_and_enable(A)?;
            for i in 1..3 {
                st.clear_and_enable(i)?;
            }
            recover_of(
                &st,
                row,
                A,
                t_gone,
                s.as_ref().map_or(t_e, |x| x.0),
                t_enable,
                Bound::Wall(30.0, "the owner's clear and enable round trips after it resumes"),
            );
            let latched = latched_since(&st, n0, A);
            row.lost = lost_of(&mut st, A, t_e, before.actuators[A].dropped_commands)?;
            row.observed = format!(
                "{}; {}; clear ok after {refusals} refusals{}",
                fault_names(latched),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e)).unwrap_or("never safe".into()),
                if first.is_empty() { String::new() } else { format!(" (first: {first})") }
            );
            st.finish();
            Ok(())
        },
    )
}

/// `ip link set vcan0 down`, then up.
pub fn bus_down_up(scenario: &str) -> Row {
    row(
        "bus down (ip link set vcan0 down) for longer than the drives' consumer time, then up",
        "BUS_ERROR on a, b (bus_health Down), c untouched; the drives' watchdogs fault them; when the bus is back sead brings them up again (bring_ups + 1), clear, enable",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let before = st.frame()?;
            let t_e = st.obs.now();
            set_link(IFACES[0], false);
            let r = (|| -> Result<(f64, u32), String> {
                let s = st.until("BUS_ERROR on a and b, bus Down", |s| {
                    [0, 1].iter().all(|&i| {
                        has(s.actuators[i].faults, FaultFlags::BUS_ERROR)
                            && s.actuators[i].bus_health == BusHealth::Down.raw()
                    })
                })?;
                // The fault's duration: past the drives' consumer time, so their watchdogs
                // expire (their own clock, wall time), checked on telemetry meanwhile.
                let down_until = Instant::now() + Duration::from_secs_f64(MASTER_HB_S + 0.3);
                while Instant::now() < down_until {
                    st.frame()?;
                }
                Ok((st.obs.now(), s.actuators[A].bring_ups))
            })();
            set_link(IFACES[0], true);
            let (t_gone, bring_ups0) = r?;
            let down = t_gone - t_e;
            let s = safe_of(
                &st,
                row,
                A,
                t_e,
                Bound::Wall(down + 1.0, "the wire is down: the drive's first frame after it comes back (the down time + 1 s for the restart of the cycle)"),
            );
            st.until("a and b brought up again", |s| {
                [0, 1].iter().all(|&i| {
                    s.actuators[i].bring_ups > bring_ups0
                        && s.actuators[i].bus_health == BusHealth::Ok.raw()
                })
            })?;
            let (refusals, first, t_enable) = st.clear_and_enable(A)?;
            st.clear_and_enable(1)?;
            recover_of(
                &st,
                row,
                A,
                t_gone,
                s.as_ref().map_or(t_e, |x| x.0),
                t_enable,
                Bound::Wall(60.0, "the automatic bring-up of both drives (NMT reset, SDO set-up), then the owner's clear and enable"),
            );
            let latched = latched_since(&st, n0, A);
            row.check(has(latched, FaultFlags::BUS_ERROR), || format!("latched {}", fault_names(latched)));
            if let Err(e) = st.isolated(&[2]) {
                row.failures.push(format!("c not isolated: {e}"));
            }
            row.lost = lost_of(&mut st, A, t_e, before.actuators[A].dropped_commands)?;
            row.lost_bound = (
                ((down + 60.0) / T) as u64,
                "every frame of the down time (sead's RPDOs counted in dropped_commands) and of the bring-up",
            );
            row.observed = format!(
                "{} down {down:.2} s; first frame after: {}; clear ok after {refusals} refusals{}",
                fault_names(latched),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e)).unwrap_or("never safe".into()),
                if first.is_empty() { String::new() } else { format!(" (first: {first})") }
            );
            st.finish();
            Ok(())
        },
    )
}

/// A bus whose drives do not answer at start.
pub fn bring_up_failed(scenario: &str) -> Row {
    row(
        "drive absent at start (no sea-sim on vcan1), then powered up",
        "c: BRING_UP_FAILED after bounded retries (a, b come up); once its drive is there a clear brings it up; enable",
        |row| {
            let sims = [SimSpec::plain(BUSES[0])];
            let mut st = Stack::start_partial(scenario, &robot_file(scenario, LIMITS), &sims, &[0, 1]);
            let f = st.until("BRING_UP_FAILED on c", |s| {
                has(s.actuators[2].faults, FaultFlags::BRING_UP_FAILED)
            })?;
            let t_gone = st.obs.now();
            st.rig.add_sim(&SimSpec::plain(BUSES[1]));
            let mut owner = ClientProc::spawn(&st.rig);
            owner.cmd("claim 2")?;
            owner.cmd(&format!("force 2 {}", FORCES[2]))?;
            st.owner = Some(owner);
            let (refusals, first, t_enable) = st.clear_and_enable(2)?;
            let w = st.wire(2);
            let rec = w.first_enabled_after(t_enable);
            row.recover = Timed::new(
                rec.map(|t| t - t_gone),
                rec.map(|t| w.syncs_between(t_gone, t)),
                Bound::Wall(60.0, "the emulator's start, the bring-up the clear starts (NMT, SDO set-up), the enable"),
            );
            row.safe = Timed::none("the drive was never enabled");
            row.lost_bound = (u64::MAX, "not applicable: the drive was absent");
            row.observed = format!(
                "c {} (phase {}), a and b Ready; clear ok after {refusals} refusals{}",
                fault_names(f.actuators[2].faults),
                f.actuators[2].bring_up_phase,
                if first.is_empty() { String::new() } else { format!(" (first: {first})") }
            );
            st.finish();
            Ok(())
        },
    )
}

/// Command saturation past `limits.command_saturation_s`.
pub fn command_limit(scenario: &str) -> Row {
    limit_row(
        scenario,
        "command saturated (limits.command = 300 N, command_saturation_s = 50 ms; a asked for 400 N)",
        "COMMAND_LIMIT after 50 saturated cycles; zero force, then disabled; clear after the setpoint is back in reach",
        "force = 1350.0, deflection = 0.005, command = 300.0, command_saturation_s = 0.05",
        FaultFlags::COMMAND_LIMIT,
        |w, t0| {
            w.commands(t0, f64::INFINITY)
                .iter()
                .find(|(_, _, c)| *c >= 300.0 - 1e-6)
                .map(|x| x.0)
        },
        Bound::Cycles(
            2 * SAFE_STOP_CYCLES + 6,
            "command_saturation_s (50 cycles) of saturated RPDOs, 50 cycles of zero force, the disable and the next TPDO",
        ),
    )
}

/// Motor position past `limits.position`.
pub fn position_limit(scenario: &str) -> Row {
    limit_row(
        scenario,
        "motor position past its limit (limits.position = ±1 mm; a asked for 400 N = 1.4 mm of spring)",
        "POSITION_LIMIT; zero force, then disabled; clear once back inside",
        "force = 1350.0, deflection = 0.005, command = 1350.0, position = [-0.001, 0.001]",
        FaultFlags::POSITION_LIMIT,
        |w, t0| {
            w.positions(t0, f64::INFINITY)
                .iter()
                .find(|(_, x)| *x > 0.001)
                .map(|x| x.0)
        },
        Bound::Cycles(
            SAFE_STOP_CYCLES + 5,
            "the limit latches on the TPDO past it; 50 cycles of zero force, the disable and the next TPDO",
        ),
    )
}

#[allow(clippy::too_many_arguments)]
fn limit_row(
    scenario: &str,
    event: &str,
    expected: &str,
    limits: &str,
    bits: u32,
    crossing: impl Fn(&DriveWire, f64) -> Option<f64>,
    safe: Bound,
) -> Row {
    row(event, expected, |row| {
        let mut st = Stack::start(scenario, &robot_file(scenario, limits), &plain());
        st.own_and_enable();
        st.cycles(300)?;
        let n0 = st.frames.len();
        let before = st.frame()?;
        let t0 = st.obs.now();
        st.owner().cmd("force 0 400")?;
        let f = st.until("the limit fault", |s| has(s.actuators[A].faults, bits))?;
        let t_e = st
            .obs
            .wait_for(WAIT, |r| crossing(&DriveWire::of(&r.seen, crate::stack::drive_spec(A)), t0))
            .ok_or("the limit was never crossed on the wire")?;
        let s = safe_of(&st, row, A, t_e, safe);
        st.owner().cmd(&format!("force 0 {}", FORCES[A]))?;
        let t_gone = st.obs.now();
        let (refusals, first, t_enable) = st.clear_and_enable(A)?;
        recover_of(
            &st,
            row,
            A,
            t_gone,
            s.as_ref().map_or(t_e, |x| x.0),
            t_enable,
            Bound::Wall(30.0, "the owner's clear and enable round trips"),
        );
        let latched = latched_since(&st, n0, A) | f.actuators[A].faults;
        row.lost = lost_of(&mut st, A, t_e, before.actuators[A].dropped_commands)?;
        if let Err(e) = st.isolated(&[1, 2]) {
            row.failures.push(format!("not isolated: {e}"));
        }
        let end = st.frame()?;
        row.check(end.actuators[A].state() == Some(ActuatorState::Enabled), || {
            "a not Enabled at the end".into()
        });
        row.observed = format!(
            "{}; {}; clear ok after {refusals} refusals{}",
            fault_names(latched),
            s.map(|(t, e)| format!("{e} +{:.3} s after the crossing", t - t_e)).unwrap_or("never safe".into()),
            if first.is_empty() { String::new() } else { format!(" (first: {first})") }
        );
        st.finish();
        Ok(())
    })
}

/// Both buses' emulators, without faults.
pub fn plain() -> [SimSpec; 2] {
    [SimSpec::plain(BUSES[0]), SimSpec::plain(BUSES[1])]
}
