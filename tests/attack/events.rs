//! Rows caused from outside the emulator, each on the shared stack with every actuator
//! owned and Enabled, each leaving it so: sead killed (SIGKILL) or stopped (SIGSTOP), the
//! owner killed or stopped, a bus's interface taken down and up, the supervisor limits
//! that need their own actuator limits (command saturation, motor position); and a bus
//! whose drive is absent at start, on a stack of its own.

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
use crate::stack::{Layout, MASTER_HB_S, STALE_S, Stack, T, WAIT, fault_names, has, list};
use crate::table::{Bound, Row, Timed};

/// The drive's watchdog (guest wall time) plus what the guest's scheduling adds: the
/// emulator process wakes for it among sead, the owner and the observer on two emulated
/// CPUs.
const WATCHDOG_BOUND: f64 = MASTER_HB_S + 0.5;
const WATCHDOG_REASON: &str = "master_heartbeat_s (2 s, the drive's consumer time) + 0.5 s for the emulator's wake-up in the loaded guest";
/// Recovering by control requests alone (clear, enable), guest wall time.
const CLEAR_BOUND: f64 = 60.0;
const CLEAR_REASON: &str = "the owner's clear and enable round trips and their retries (1 s answer timeout each) in the loaded guest";

/// Runs `f` as a row on `st` (every actuator Enabled first, else the row fails at once):
/// its error, if any, is a failure of the row.
pub fn row(
    st: &mut Stack,
    event: &str,
    expected: &str,
    f: impl FnOnce(&mut Stack, &mut Row) -> Result<(), String>,
) -> Row {
    let mut r = Row::new(event, expected);
    st.mark();
    let result = st.healthy().and_then(|()| f(st, &mut r));
    if let Err(e) = result {
        r.failures.push(e);
    }
    st.log(&format!("{event}: done"));
    r
}

/// Fills `row.safe` from actuator `i`'s first report after `t_e`, checking it was enabled
/// then; the report.
fn safe_of(st: &Stack, row: &mut Row, i: usize, t_e: f64, bound: Bound) -> Option<(f64, String)> {
    let w = st.wire(i);
    row.check(w.enabled_at(t_e) == Some(true), || {
        format!(
            "{} was not in operation enabled at the event",
            st.layout.acts[i].name
        )
    });
    let s = st.wait_safe(i, t_e);
    let w = st.wire(i);
    row.safe = Timed::new(
        s.as_ref().map(|(t, _)| t - t_e),
        s.as_ref().map(|(t, _)| w.syncs_between(t_e, *t)),
        bound,
    );
    s
}

/// The others of `which` after an event that silences sead: each out of operation
/// enabled within the watchdog's bound (checked into `row`); the slowest's time.
fn all_safe(st: &Stack, row: &mut Row, which: &[usize], t_e: f64) -> String {
    let mut slowest = (0.0f64, String::new());
    for &i in which {
        let name = &st.layout.acts[i].name;
        let o = st.wait_safe(i, t_e);
        row.check(
            o.as_ref().is_some_and(|(t, _)| t - t_e <= WATCHDOG_BOUND),
            || format!("{name} not safe within {WATCHDOG_BOUND} s: {o:?}"),
        );
        if let Some((t, e)) = o
            && t - t_e >= slowest.0
        {
            slowest = (t - t_e, format!("{name} {e}"));
        }
    }
    format!("slowest of the others: {} +{:.3} s", slowest.1, slowest.0)
}

/// Fills `row.recover` from `t_gone` to actuator `i`'s first operation-enabled report after
/// the enable requested at `t_enable`, and checks it stayed out of operation enabled from
/// `t_safe` until then.
fn recover_of(
    st: &Stack,
    row: &mut Row,
    i: usize,
    (t_gone, t_safe, t_enable): (f64, f64, f64),
    bound: Bound,
) {
    let w = st.wire(i);
    let back = w.first_enabled_after(t_safe);
    row.check(back.is_none_or(|b| b >= t_enable), || {
        format!(
            "{} in operation enabled again {:.3} s before the enable: {}",
            st.layout.acts[i].name,
            t_enable - back.unwrap_or(t_enable),
            w.describe_between(t_safe, back.unwrap_or(t_safe) + 0.01)
        )
    });
    let rec = w.first_enabled_after(t_enable);
    row.recover = Timed::new(
        rec.map(|t| t - t_gone),
        rec.map(|t| w.syncs_between(t_gone, t)),
        bound,
    );
}

/// Frames lost for actuator `i` from `t_e` to now: its missing TPDOs after SYNCs, plus
/// sead's unsent frames counted from `dropped_before`.
fn lost_of(st: &mut Stack, i: usize, t_e: f64, dropped_before: u64) -> Result<u64, String> {
    let end = st.frame()?;
    let dropped = end.actuators[i]
        .dropped_commands
        .saturating_sub(dropped_before);
    Ok(st.wire(i).lost_tpdos(t_e, st.obs.now()) + dropped)
}

/// Actuator `i`'s faults latched in the frames since the mark.
fn latched(st: &Stack, i: usize) -> u32 {
    st.frames
        .iter()
        .fold(0, |acc, f| acc | f.actuators[i].faults)
}

/// " (first: …)" for a first refusal, or nothing.
fn first_refusal(first: &str) -> String {
    if first.is_empty() {
        String::new()
    } else {
        format!(" (first: {first})")
    }
}

/// `sea clear <names>` (the CLI, as a user would), retried while it is refused (bounded);
/// the number of refusals and the first refusal's text.
fn sea_clear(st: &mut Stack, which: &[usize]) -> Result<(usize, String), String> {
    let names: Vec<String> = which
        .iter()
        .map(|&i| st.layout.acts[i].name.clone())
        .collect();
    let deadline = Instant::now() + WAIT;
    let mut refusals = 0;
    let mut first = String::new();
    loop {
        let out = Command::new(workspace_bin("sea"))
            .arg("clear")
            .args(&names)
            .envs(st.rig.client_env())
            .output()
            .map_err(|e| format!("sea clear: {e}"))?;
        if out.status.success() {
            return Ok((refusals, first));
        }
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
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

/// kill -9 of sead, then sead started again.
pub fn kill_sead(st: &mut Stack, target: usize) -> Row {
    row(
        st,
        "sead killed (SIGKILL) with every drive enabled and loaded; then started again",
        "each drive hears no heartbeat from sead: fault reaction (EMCY 0x8130) within master_heartbeat_s; the new sead brings them up; claim, clear, enable",
        |st, row| {
            let all = st.layout.all();
            let t_e = st.obs.now();
            let _ = st.rig.kill_sead();
            let s = safe_of(
                st,
                row,
                target,
                t_e,
                Bound::Wall(WATCHDOG_BOUND, WATCHDOG_REASON),
            );
            let others = all_safe(st, row, &all, t_e);
            let w = st.wire(target);
            let syncs_after = w.syncs.iter().filter(|&&t| t > t_e + 0.05).count();
            row.check(syncs_after == 0, || {
                format!("{syncs_after} SYNCs after the kill")
            });
            let t_gone = st.obs.now();
            st.rig.restart_sead();
            st.watcher = st.rig.client();
            st.until("the drives brought up by the new sead", |s| {
                all.iter().all(|&i| {
                    matches!(
                        s.actuators[i].state(),
                        Some(ActuatorState::Ready | ActuatorState::Fault)
                    )
                })
            })?;
            st.own(&all)?;
            let (_, _, t_enable) = st.clear_and_enable(&all)?;
            let t_safe = s.as_ref().map_or(t_e, |x| x.0);
            recover_of(
                st,
                row,
                target,
                (t_gone, t_safe, t_enable),
                Bound::Wall(
                    90.0,
                    "sead's start-up, the bring-up of every drive (NMT reset, SDO set-up), a new owner's claim and enable, in the loaded guest",
                ),
            );
            row.lost = lost_of(st, target, t_e, 0)?;
            row.lost_bound = (
                3000,
                "the new sead's bring-up cycles (drives pre-operational send no TPDO); none while sead was dead (no SYNC)",
            );
            row.observed = format!(
                "{} {}; {others}; no SYNC after the kill",
                st.layout.acts[target].name,
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e))
                    .unwrap_or("never safe".into()),
            );
            Ok(())
        },
    )
}

/// SIGSTOP of sead until every drive has reacted, then SIGCONT.
pub fn stop_sead(st: &mut Stack, target: usize) -> Row {
    row(
        st,
        "sead stopped (SIGSTOP) with every drive enabled, until they react; then SIGCONT",
        "fault reaction of each drive (EMCY 0x8130) within master_heartbeat_s; after SIGCONT sead latches their faults; the owner's clear succeeds, enable",
        |st, row| {
            let all = st.layout.all();
            let t_e = st.obs.now();
            st.rig.signal_sead(Signal::SIGSTOP);
            let s = safe_of(
                st,
                row,
                target,
                t_e,
                Bound::Wall(WATCHDOG_BOUND, WATCHDOG_REASON),
            );
            let others = all_safe(st, row, &all, t_e);
            let t_gone = st.obs.now();
            st.rig.signal_sead(Signal::SIGCONT);
            st.until("a fault latched after SIGCONT", |s| {
                s.actuators[target].faults != 0
            })?;
            let (refusals, first, t_enable) = st.clear_and_enable(&all)?;
            recover_of(
                st,
                row,
                target,
                (t_gone, s.as_ref().map_or(t_e, |x| x.0), t_enable),
                Bound::Wall(CLEAR_BOUND, CLEAR_REASON),
            );
            let bits = latched(st, target);
            row.lost = lost_of(st, target, t_e, 0)?;
            row.lost_bound = (0, "no SYNC while stopped, no TPDO missing after");
            row.observed = format!(
                "{} {}; {others}; then {}; clear ok after {refusals} refusals{}",
                st.layout.acts[target].name,
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e))
                    .unwrap_or("never safe".into()),
                fault_names(bits),
                first_refusal(&first)
            );
            Ok(())
        },
    )
}

/// kill -9 of the owner; `sea clear`; a new owner.
pub fn kill_client(st: &mut Stack, target: usize) -> Row {
    row(
        st,
        "owner killed (SIGKILL) holding every actuator",
        "CLIENT_LOST; zero force, then disabled; `sea clear` succeeds (nobody owns them); a new owner enables",
        |st, row| {
            let all = st.layout.all();
            let before = st.frame()?;
            let t_e = st.obs.now();
            st.owner.take().ok_or("no owner")?.kill9();
            let s = safe_of(
                st,
                row,
                target,
                t_e,
                Bound::Both(
                    2.0,
                    SAFE_STOP_CYCLES + 60,
                    "the daemon's liveness check (every 50 ms wall) + 50 cycles of zero force + the disable; 2 s for the guest's scheduling",
                ),
            );
            st.until("CLIENT_LOST", |s| {
                has(s.actuators[target].faults, FaultFlags::CLIENT_LOST)
            })?;
            // Zero force before the disable: the last force the drive reported in operation
            // enabled.
            let t_s = s.as_ref().map_or(t_e, |x| x.0);
            let at_disable = st.wire(target).forces(t_e, t_s).last().map(|x| x.1);
            let loaded = st.layout.acts[target].force;
            row.check(at_disable.is_some_and(|f| f.abs() <= 0.15 * loaded), || {
                format!("force at the disable {at_disable:?} N: not zero force first (≤ 15 % of {loaded} N)")
            });
            let t_gone = st.obs.now();
            let (refusals, first) = sea_clear(st, &all)?;
            let t_enable = st.obs.now();
            st.own_and_enable(&all)?;
            recover_of(
                st,
                row,
                target,
                (t_gone, t_s, t_enable),
                Bound::Wall(
                    90.0,
                    "`sea clear` as a process, a new owner process's start, claim and enable, in the loaded guest",
                ),
            );
            let bits = latched(st, target);
            row.check(has(bits, FaultFlags::CLIENT_LOST), || {
                format!("latched {}", fault_names(bits))
            });
            row.lost = lost_of(st, target, t_e, before.actuators[target].dropped_commands)?;
            row.observed = format!(
                "{}; {}; force at disable {:.1} N; sea clear ok after {refusals} refusals{}",
                fault_names(bits),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e))
                    .unwrap_or("never safe".into()),
                at_disable.unwrap_or(f64::NAN),
                first_refusal(&first)
            );
            Ok(())
        },
    )
}

/// SIGSTOP of the owner past the stale timeout, then SIGCONT.
pub fn stop_client(st: &mut Stack, target: usize) -> Row {
    row(
        st,
        "owner stopped (SIGSTOP) past setpoint_stale_s; then SIGCONT",
        "SETPOINT_STALE; zero force, then disabled; after SIGCONT the owner's clear succeeds (finding 3), enable",
        |st, row| {
            let all = st.layout.all();
            let before = st.frame()?;
            let t_e = st.obs.now();
            st.owner().signal(Signal::SIGSTOP);
            let stale_cycles = (STALE_S / T).round() as usize;
            let s = safe_of(
                st,
                row,
                target,
                t_e,
                Bound::Cycles(
                    stale_cycles + SAFE_STOP_CYCLES + 10,
                    "setpoint_stale_s (500 cycles) from the owner's last frame (at or before the stop), 50 cycles of zero force, the disable, the next TPDO, and the cycles the frame took to reach sead",
                ),
            );
            st.until("SETPOINT_STALE", |s| {
                has(s.actuators[target].faults, FaultFlags::SETPOINT_STALE)
            })?;
            let t_gone = st.obs.now();
            st.owner().signal(Signal::SIGCONT);
            let (refusals, first, t_enable) = st.clear_and_enable(&all)?;
            recover_of(
                st,
                row,
                target,
                (t_gone, s.as_ref().map_or(t_e, |x| x.0), t_enable),
                Bound::Wall(CLEAR_BOUND, CLEAR_REASON),
            );
            let bits = latched(st, target);
            row.lost = lost_of(st, target, t_e, before.actuators[target].dropped_commands)?;
            row.observed = format!(
                "{}; {}; clear ok after {refusals} refusals{}",
                fault_names(bits),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e))
                    .unwrap_or("never safe".into()),
                first_refusal(&first)
            );
            Ok(())
        },
    )
}

/// `ip link set <bus> down`, then up.
pub fn bus_down_up(st: &mut Stack, bus: usize) -> Row {
    let iface = st.layout.buses[bus].1.clone();
    row(
        st,
        &format!("bus down (ip link set {iface} down) past the drives' consumer time, then up"),
        "BUS_ERROR on its actuators (bus_health Down), the others untouched; the drives' watchdogs fault them; when the bus is back sead brings them up again (bring_ups + 1); clear, enable",
        |st, row| {
            let on = st.layout.on_bus(bus);
            let others: Vec<usize> = st
                .layout
                .all()
                .into_iter()
                .filter(|i| !on.contains(i))
                .collect();
            let target = on[0];
            let before = st.frame()?;
            let t_e = st.obs.now();
            set_link(&iface, false);
            let r = (|| -> Result<f64, String> {
                st.until("BUS_ERROR and bus Down", |s| {
                    on.iter().all(|&i| {
                        has(s.actuators[i].faults, FaultFlags::BUS_ERROR)
                            && s.actuators[i].bus_health == BusHealth::Down.raw()
                    })
                })?;
                // The fault's duration: past the drives' consumer time, so their watchdogs
                // expire (their own clock, wall time); telemetry is read meanwhile.
                let down_until = Instant::now() + Duration::from_secs_f64(MASTER_HB_S + 0.3);
                while Instant::now() < down_until {
                    st.frame()?;
                }
                Ok(st.obs.now())
            })();
            set_link(&iface, true);
            // The emulator must ride the outage out, as a drive does; if it died, say so and
            // start it again so the next rows have their drives.
            if let Some(dead) = st.rig.sim_exited(bus) {
                let spec = SimSpec::plain(&st.layout.buses[bus].0);
                st.rig.power_cycle_sim(bus, &spec);
                return Err(format!("the emulator died with its interface: {dead}"));
            }
            let t_gone = r?;
            let down = t_gone - t_e;
            let s = safe_of(
                st,
                row,
                target,
                t_e,
                Bound::Wall(
                    down + 1.0,
                    "the wire is down: the drive's first frame after it comes back (the down time + 1 s)",
                ),
            );
            let ups0 = before.actuators[target].bring_ups;
            st.until("its drives brought up again", |s| {
                on.iter().all(|&i| {
                    s.actuators[i].bring_ups > ups0
                        && s.actuators[i].bus_health == BusHealth::Ok.raw()
                })
            })?;
            let (refusals, first, t_enable) = st.clear_and_enable(&on)?;
            recover_of(
                st,
                row,
                target,
                (t_gone, s.as_ref().map_or(t_e, |x| x.0), t_enable),
                Bound::Wall(
                    90.0,
                    "the automatic bring-up of the bus's drives (NMT reset, SDO set-up), then the owner's clear and enable, in the loaded guest",
                ),
            );
            let bits = latched(st, target);
            row.check(has(bits, FaultFlags::BUS_ERROR), || {
                format!("latched {}", fault_names(bits))
            });
            if let Err(e) = st.isolated(&others) {
                row.failures
                    .push(format!("the other buses were disturbed: {e}"));
            }
            row.lost = lost_of(st, target, t_e, before.actuators[target].dropped_commands)?;
            row.lost_bound = (
                ((down + 90.0) / T) as u64,
                "every frame of the down time (sead's RPDOs counted in dropped_commands) and of the bring-up",
            );
            row.observed = format!(
                "{} down {down:.2} s; first frame after: {}; clear ok after {refusals} refusals{}",
                fault_names(bits),
                s.map(|(t, e)| format!("{e} +{:.3} s", t - t_e))
                    .unwrap_or("never safe".into()),
                first_refusal(&first)
            );
            Ok(())
        },
    )
}

/// The absent-drive row's stack: one EM prototype on each of vcan0 and vcan1, at 100 Hz.
pub fn absent_layout() -> Layout {
    let mut layout = Layout::grid(&[0, 1], 1);
    // 100 Hz: a lockstep cycle waits LOCKSTEP_COLLECT_TIMEOUT (100 ms of wall time) for
    // the absent drive's boot-up, so sead's boot timeout (BOOT_TIMEOUT_S, 2 s of core
    // time) takes 200 cycles, 20 s, here instead of 2000 cycles, 200 s, at 1 kHz; the
    // bring-up counts seconds, not cycles, so it is the same logic.
    layout.period_s = 0.01;
    // EM_PD's gains cross over near 30 Hz, unstable with 100 Hz sampling and its two
    // periods of transport delay; a proportional gain of 0.2 stays below 1 even at the
    // spring-mass resonance (7.5 Hz, ζ = 0.2): the row checks bring-up, not tracking.
    layout.em_control = "law = \"pd\", kp = 0.2, kd = 0.0, feedforward = true";
    layout
}

/// The drive of bus 1 absent at start, powered up later: its own stack.
pub fn bring_up_failed() -> Row {
    let mut r = Row::new(
        "drive absent at start (no sea-sim on vcan1; this stack at 100 Hz), then powered up",
        "its bring-up waits for the boot-up, visibly (bring_up_phase), then fails: BRING_UP_FAILED after the boot timeout (BOOT_TIMEOUT_S; automatic retries are for drives that were up: a reboot, a bus back), the present drive comes up; once the drive is there a clear brings it up, then enable",
    );
    let result = (|| -> Result<(), String> {
        let layout = absent_layout();
        let sims = [SimSpec::plain(&layout.buses[0].0)];
        let mut st = Stack::start("atk-absent", layout, &sims, &[0]);
        // A failed attempt and an automatic retry (or the retries used up).
        let f = st.until("a failed bring-up retried, or BRING_UP_FAILED", |s| {
            let a = &s.actuators[1];
            a.bring_ups >= 2 || has(a.faults, FaultFlags::BRING_UP_FAILED)
        })?;
        let phases: std::collections::BTreeSet<u8> = st
            .frames
            .iter()
            .map(|s| s.actuators[1].bring_up_phase)
            .collect();
        let t_gone = st.obs.now();
        let bus1 = st.layout.buses[1].0.clone();
        st.rig.add_sim(&SimSpec::plain(&bus1));
        let mut owner = ClientProc::spawn(&st.rig);
        owner.cmd("claim 1")?;
        owner.cmd(&format!("force 1 {}", st.layout.acts[1].force))?;
        st.owner = Some(owner);
        let (refusals, first, t_enable) = st.clear_and_enable(&[1])?;
        let w = st.wire(1);
        let rec = w.first_enabled_after(t_enable);
        r.recover = Timed::new(
            rec.map(|t| t - t_gone),
            rec.map(|t| w.syncs_between(t_gone, t)),
            Bound::Wall(
                90.0,
                "the emulator's start, the bring-up (NMT, SDO set-up), an owner process's start, claim, clear and enable",
            ),
        );
        r.safe = Timed::none("the drive was never enabled");
        r.lost_bound = (u64::MAX, "not applicable: the drive was absent");
        r.check(
            phases.contains(&sea_protocol::shm::telemetry::BringUpPhase::Waiting.raw())
                || has(f.actuators[1].faults, FaultFlags::BRING_UP_FAILED),
            || format!("no visible retry: bring_up_phase values {phases:?}"),
        );
        r.observed = format!(
            "bring_ups {} (phases seen {phases:?}), faults {}, the other Ready; powered up: clear ok after {refusals} refusals{}",
            f.actuators[1].bring_ups,
            fault_names(f.actuators[1].faults),
            first_refusal(&first)
        );
        st.finish();
        Ok(())
    })();
    if let Err(e) = result {
        r.failures.push(e);
    }
    r
}

/// Command saturation past `limits.command_saturation_s` on `target` (whose robot-file
/// limits say `command = 300.0, command_saturation_s = 0.05`).
pub fn command_limit(st: &mut Stack, target: usize) -> Row {
    limit_row(
        st,
        target,
        "command saturated (limits.command = 300 N, command_saturation_s = 50 ms; asked for 400 N)",
        "COMMAND_LIMIT after 50 saturated cycles; zero force, then disabled; clear after the setpoint is back in reach",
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

/// Motor position past `limits.position` on `target` (limits `position = [-0.001, 0.001]`).
pub fn position_limit(st: &mut Stack, target: usize) -> Row {
    limit_row(
        st,
        target,
        "motor position past its limit (limits.position = ±1 mm; asked for 400 N = 1.4 mm of spring)",
        "POSITION_LIMIT; zero force, then disabled; clear once back inside",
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

/// The robot-file limits of the actuator of [`command_limit`].
pub const COMMAND_LIMITS: &str =
    "force = 1350.0, deflection = 0.005, command = 300.0, command_saturation_s = 0.05";
/// The robot-file limits of the actuator of [`position_limit`].
pub const POSITION_LIMITS: &str =
    "force = 1350.0, deflection = 0.005, command = 1350.0, position = [-0.001, 0.001]";

#[allow(clippy::too_many_arguments)]
fn limit_row(
    st: &mut Stack,
    target: usize,
    event: &str,
    expected: &str,
    bits: u32,
    crossing: impl Fn(&DriveWire, f64) -> Option<f64>,
    safe: Bound,
) -> Row {
    row(st, event, expected, |st, row| {
        let others: Vec<usize> = st
            .layout
            .all()
            .into_iter()
            .filter(|&i| i != target)
            .collect();
        let before = st.frame()?;
        let t0 = st.obs.now();
        st.owner().cmd(&format!("force {target} 400"))?;
        let f = st.until("the limit fault", |s| has(s.actuators[target].faults, bits))?;
        let spec = st.layout.spec(target);
        let t_e = st
            .obs
            .wait_for(WAIT, |r| crossing(&DriveWire::of(&r.seen, spec), t0))
            .ok_or("the limit was never crossed on the wire")?;
        let s = safe_of(st, row, target, t_e, safe);
        let force = st.layout.acts[target].force;
        st.owner().cmd(&format!("force {target} {force}"))?;
        let t_gone = st.obs.now();
        let (refusals, first, t_enable) = st.clear_and_enable(&[target])?;
        recover_of(
            st,
            row,
            target,
            (t_gone, s.as_ref().map_or(t_e, |x| x.0), t_enable),
            Bound::Wall(CLEAR_BOUND, CLEAR_REASON),
        );
        let bits = latched(st, target) | f.actuators[target].faults;
        row.lost = lost_of(st, target, t_e, before.actuators[target].dropped_commands)?;
        if let Err(e) = st.isolated(&others) {
            row.failures.push(format!("not isolated: {e}"));
        }
        row.observed = format!(
            "{}; {}; clear ok after {refusals} refusals{}",
            fault_names(bits),
            s.map(|(t, e)| format!("{e} +{:.3} s after the crossing", t - t_e))
                .unwrap_or("never safe".into()),
            first_refusal(&first)
        );
        Ok(())
    })
}

/// Every actuator of `st` owned and Enabled again after a row that could not recover (so
/// the next row starts from its precondition); the error if that fails too.
pub fn restore(st: &mut Stack) -> Result<(), String> {
    let all = st.layout.all();
    if st.healthy().is_ok() {
        return Ok(());
    }
    if st.owner.is_none() {
        st.own_and_enable(&all)?;
        return settle(st);
    }
    st.owner().cmd(&format!("claim {}", list(&all)))?;
    st.clear_and_enable(&all)?;
    settle(st)
}

/// Cycles for the forces to settle after an enable (the PD loop's step response on the
/// fixed load is over in well under 100 ms; 300 cycles), before a row that checks a force
/// holds.
fn settle(st: &mut Stack) -> Result<(), String> {
    st.cycles(300).map(drop)
}
