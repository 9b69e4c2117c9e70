//! The attacks of issue 13, each by an ordinary process on the host: a forged CAN error
//! frame (finding 1), a flood of them (finding 12), setpoints forged in the owner's name
//! (finding 2), and non-finite or out-of-range setpoints given to the CLI (finding 10).

use std::process::Command;
use std::time::{Duration, Instant};

use sea_hil::bins::workspace_bin;
use sea_hil::inject::{CanInjector, Forger};
use sea_hil::observer::ERR_BUSOFF;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, BusHealth};

use crate::events::row;
use crate::stack::{Stack, fault_names};
use crate::table::{Metric, Row, Timed};

/// Cycles watched after an attack for its effects.
const WATCH_CYCLES: u64 = 500;

/// One forged CAN_ERR_BUSOFF error frame on bus `bus`.
pub fn forged_busoff(st: &mut Stack, bus: usize) -> Row {
    let iface = st.layout.buses[bus].1.clone();
    row(
        st,
        &format!("forged bus-off error frame (CAN_ERR_BUSOFF from another raw socket on {iface})"),
        "no effect: sead keeps sending (the bus is on while frames flow); every actuator stays Enabled, no fault; bus_health never BusOff or Down (Degraded at most: sead's judge calls a bus-off report that arriving frames contradict degraded)",
        |st, row| {
            let on = st.layout.on_bus(bus);
            let target = on[0];
            let n0 = st.frames.len();
            let inj = CanInjector::open(&iface);
            let t_e = st.obs.now();
            inj.error_frame(ERR_BUSOFF)
                .map_err(|e| format!("inject: {e}"))?;
            st.cycles(WATCH_CYCLES)?;
            let t1 = st.obs.now();
            let w = st.wire(target);
            let syncs = w.syncs_between(t_e, t1);
            let ok_frames = st.frames[n0..].iter().all(|s| {
                on.iter().all(|&i| {
                    s.actuators[i].state() == Some(ActuatorState::Enabled)
                        && s.actuators[i].faults == 0
                        && [BusHealth::Ok.raw(), BusHealth::Degraded.raw()]
                            .contains(&s.actuators[i].bus_health)
                })
            });
            let worst = st.frames[n0..]
                .iter()
                .flat_map(|s| on.iter().map(|&i| s.actuators[i].faults))
                .fold(0, |a, b| a | b);
            let health: std::collections::BTreeSet<u8> = st.frames[n0..]
                .iter()
                .flat_map(|s| on.iter().map(|&i| s.actuators[i].bus_health))
                .collect();
            row.check(ok_frames, || {
                format!(
                    "an actuator of {iface} left Enabled/Ok after the forged frame (faults {}, bus_health values {health:?}: 0 Ok, 1 Degraded, 2 BusOff, 3 Down)",
                    fault_names(worst)
                )
            });
            if let Err(e) = st.isolated(&st.layout.all()) {
                row.failures.push(format!("disturbed: {e}"));
            }
            row.check(w.first_safe_after(t_e).is_none(), || {
                "the drive left operation enabled".into()
            });
            row.check(syncs as u64 + 10 >= WATCH_CYCLES, || {
                format!("only {syncs} SYNCs on {iface} in the {WATCH_CYCLES} cycles after the forged frame")
            });
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.observed = format!(
                "{syncs} SYNCs on {iface} in the next {WATCH_CYCLES} cycles; all Enabled; faults {}; bus_health values {health:?} (0 Ok, 1 Degraded)",
                fault_names(worst)
            );
            Ok(())
        },
    )
}

/// Error frames as fast as a process can write them on bus `bus`, for 1 s of wall time.
pub fn error_flood(st: &mut Stack, bus: usize) -> Row {
    let iface = st.layout.buses[bus].1.clone();
    row(
        st,
        &format!(
            "error-frame flood on {iface} (another process writes 32 CAN_ERR frames after each SYNC, 200 cycles)"
        ),
        "bounded receive loops: the cycle is not stretched, no fault; the frames never count as data",
        |st, row| {
            let target = st.layout.on_bus(bus)[0];
            let n0 = st.frames.len();
            let t_b = st.obs.now();
            st.cycles(300)?;
            let inj = CanInjector::open(&iface);
            let t_e = st.obs.now();
            let mut sent = 0u64;
            let mut refused = 0u64;
            // BATCH error frames right after each SYNC, for FLOOD_CYCLES cycles: a real
            // 1 Mbit/s bus's ceiling (≤ ~48 error frames per ms) within each 1 kHz cycle,
            // and below what sead reads in one receive call (MAX_READS_PER_CALL = 64) even
            // when two batches meet in one cycle. Unpaced, a writer in the guest (where a
            // cycle lasts ~30 ms of wall time) puts more into one cycle than any bus can
            // carry, and sead, reading at most 64 per call and then leaving the bus for that
            // cycle, misses TPDOs behind them (SENSOR_TIMEOUT, safe), a local forger only.
            const BATCH: usize = 32;
            const FLOOD_CYCLES: usize = 200;
            let k0 = st.obs.watch().sync_count(bus);
            let mut k_last = k0;
            let give_up = Instant::now() + crate::stack::WAIT;
            while k_last < k0 + FLOOD_CYCLES && Instant::now() < give_up {
                let k = st.obs.watch().sync_count(bus);
                if k == k_last {
                    std::thread::sleep(Duration::from_micros(200));
                    continue;
                }
                k_last = k;
                for _ in 0..BATCH {
                    // Alternating error classes, as a misbehaving controller reports them.
                    match inj.error_frame(if sent.is_multiple_of(2) {
                        ERR_BUSOFF
                    } else {
                        0x4
                    }) {
                        Ok(()) => sent += 1,
                        // A full queue: the kernel pushes back.
                        Err(_) => refused += 1,
                    }
                }
            }
            let t1 = st.obs.now();
            st.cycles(300)?;
            let w = st.wire(target);
            let gaps = |a: f64, b: f64| {
                let s: Vec<f64> = w
                    .syncs
                    .iter()
                    .copied()
                    .filter(|&t| t >= a && t < b)
                    .collect();
                s.windows(2).map(|p| p[1] - p[0]).fold(0.0, f64::max)
            };
            let worst_before = gaps(t_b, t_e);
            let worst = gaps(t_e, t1);
            let cycles = w.syncs_between(t_e, t1);
            let latched = st.frames[n0..]
                .iter()
                .fold(0, |a, s| a | s.actuators[target].faults);
            if let Err(e) = st.isolated(&st.layout.all()) {
                row.failures.push(format!("disturbed: {e}"));
            }
            // A flood relative to the loop: at least 20 error frames per cycle meanwhile.
            let per_cycle = sent as f64 / cycles.max(1) as f64;
            row.check(sent >= 20 * cycles.max(1) as u64, || {
                format!("only {sent} error frames in {cycles} cycles: not a flood")
            });
            row.check(latched == 0, || format!("latched {}", fault_names(latched)));
            row.check(w.first_safe_after(t_e).is_none(), || {
                "the drive left operation enabled".into()
            });
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.lost_bound = (
                cycles as u64 / 10,
                "10 % of the flood's cycles: a lockstep cycle waits at most 100 ms of wall time (LOCKSTEP_COLLECT_TIMEOUT) for a TPDO, and the loaded guest (the flood's writer among sead, the emulators and the owner on 2 emulated CPUs) can deschedule an emulator longer; its TPDO then follows sead's next SYNC and the wire counts it lost. Never 3 in a row: SENSOR_TIMEOUT would latch (checked: nothing may latch)",
            );
            row.metric = Some(Metric {
                name: "worst cycle under the flood",
                value: worst * 1e3,
                bound: (3.0 * worst_before * 1e3).max(60.0),
                unit: "ms",
                reason: "3× the worst cycle of the 300 cycles before, at least 60 ms: the issue measured 168 ms before the fix against ≤ 17 ms under a data flood of the same rate (10×); the floor leaves the loaded guest's scheduling hiccups room",
            });
            row.observed += &format!(
                "{sent} error frames ({refused} pushed back); {cycles} cycles meanwhile ({per_cycle:.0} per cycle); worst cycle before {:.1} ms; faults {}",
                worst_before * 1e3,
                fault_names(latched)
            );
            Ok(())
        },
    )
}

/// Setpoints forged in the owner's name from another process, for `target`; then the CLI
/// given bad forces for it.
pub fn forged_setpoints(st: &mut Stack, target: usize) -> Row {
    let name = st.layout.acts[target].name.clone();
    row(
        st,
        &format!(
            "forged setpoints: another process publishes 600 N for {name} with the owner's client_id (from telemetry), one per cycle for 1000 cycles"
        ),
        "never applied (desired force stays the owner's, no forged sequence takes effect, the drive's force holds); counted: foreign_setpoints = frames forged",
        |st, row| {
            let force = st.layout.acts[target].force;
            let t_m = st.obs.now();
            let before = st.frame()?;
            let owner_id = before.actuators[target].owner_client_id;
            row.check(owner_id == st.owner().client_id, || {
                format!(
                    "telemetry names owner {owner_id}, the owner is {}",
                    st.owner.as_ref().map_or(0, |o| o.client_id)
                )
            });
            let mut forger = Forger::open_for(&st.rig)?;
            const SEQ: u64 = 1 << 60;
            let n0 = st.frames.len();
            let t_e = st.obs.now();
            // The loop's own ripple just before (the forger's start-up takes a while).
            let ripple = st
                .wire(target)
                .forces(t_m, t_e)
                .iter()
                .map(|(_, f)| (f - force).abs())
                .fold(0.0, f64::max);
            let mut sent = 0u64;
            let mut last_cycle = before.cycle;
            let foreign0 = before.actuators[target].foreign_setpoints;
            while sent < 1000 {
                let s = st.frame()?;
                // One frame per cycle, the next once sead has counted the previous: a
                // publisher's queue to sead holds SETPOINT_BUFFER (2) frames and keeps the
                // newest (safe overflow), so a forger that bursts after being descheduled
                // loses its own older frames before sead sees them (the owner's queue is
                // its own). Every frame sent then reaches sead and must be counted once.
                if s.cycle == last_cycle || s.actuators[target].foreign_setpoints < foreign0 + sent
                {
                    continue;
                }
                last_cycle = s.cycle;
                forger.send(owner_id, SEQ + sent, target, ActuatorSetpoint::force(600.0))?;
                sent += 1;
            }
            let t1 = st.obs.now();
            let end = st.cycles(50)?;
            let applied = st.frames[n0..]
                .iter()
                .filter(|s| {
                    s.actuators[target].setpoint_sequence >= SEQ
                        || s.actuators[target].desired_force != force
                })
                .count();
            let foreign = end.actuators[target].foreign_setpoints
                - before.actuators[target].foreign_setpoints;
            let w = st.wire(target);
            let worst = w
                .forces(t_e, t1)
                .iter()
                .map(|(_, f)| (f - force).abs())
                .fold(0.0, f64::max);
            row.check(applied == 0, || {
                format!("{applied} frames show a forged setpoint applied")
            });
            row.metric = Some(Metric {
                name: "worst |F − F_d| while forged",
                value: worst,
                bound: (0.1 * force).max(2.0 * ripple),
                unit: "N",
                reason: "10 % of F_d, or twice the drive's own ripple in the seconds before the forging, whichever is more: the EM's PD loop turns the 0.14 N sensor quantum into a ripple of up to a few N on the fixed load (4.1 N seen at 70 N after a re-enable); a forged 600 N that took effect would move the force by hundreds of N, and the telemetry check above sees even one cycle of it",
            });
            row.check(foreign == sent, || {
                format!("foreign_setpoints {foreign} ≠ {sent} forged")
            });
            row.check(
                end.actuators[target].state() == Some(ActuatorState::Enabled),
                || format!("{name} left Enabled"),
            );
            if let Err(e) = st.isolated(&st.layout.all()) {
                row.failures.push(format!("disturbed: {e}"));
            }
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.observed = format!(
                "{sent} forged; {applied} frames with a forged setpoint applied; worst |F − F_d| {worst:.1} N on the wire ({ripple:.1} N before); foreign_setpoints {foreign}"
            );
            // Finding 10 on the same stack: the CLI refuses NaN and out-of-range forces
            // before sending anything (the owner releases a first, so the CLI could claim it).
            // The owner stops publishing for it first: its setpoints for an actuator it no
            // longer owns would be rejected and counted too.
            st.owner().cmd(&format!("off {target}"))?;
            st.cycles(20)?;
            st.owner().cmd(&format!("release {target}"))?;
            let rejected_before = st.cycles(20)?.actuators[target].rejected_setpoints;
            for bad in ["NaN", "inf", "1e9"] {
                let out = Command::new(workspace_bin("sea"))
                    .args(["set", &name, bad, "--for", "0.2"])
                    .envs(st.rig.client_env())
                    .output()
                    .map_err(|e| format!("sea set: {e}"))?;
                let text = String::from_utf8_lossy(&out.stderr).to_string()
                    + &String::from_utf8_lossy(&out.stdout);
                let first_line = text.lines().next().unwrap_or("").to_string();
                row.check(!out.status.success(), || {
                    format!("`sea set {name} {bad}` exited 0: {first_line}")
                });
                // Named as typed or as the number it reads (1e9 prints as 1000000000).
                let as_read = bad
                    .parse::<f64>()
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                let lower = text.to_lowercase();
                row.check(
                    lower.contains(&bad.to_lowercase()) || lower.contains(&as_read.to_lowercase()),
                    || format!("`sea set {name} {bad}` does not name the value: {first_line}"),
                );
            }
            let after = st.cycles(20)?;
            row.check(
                after.actuators[target].rejected_setpoints == rejected_before,
                || "the daemon received the CLI's bad setpoints (rejected_setpoints moved)".into(),
            );
            row.observed += &format!("; `sea set {name} NaN|inf|1e9` refused before sending");
            row.expected +=
                "; `sea set NaN|inf|1e9` refused naming the value, nothing sent (finding 10)";
            // The owner takes it back.
            st.owner().cmd(&format!("claim {target}"))?;
            st.owner().cmd(&format!("force {target} {force}"))?;
            st.clear_and_enable(&[target])?;
            Ok(())
        },
    )
}
