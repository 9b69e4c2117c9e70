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

use crate::events::{plain, row};
use crate::stack::{A, FORCES, IFACES, LIMITS, Stack, fault_names, robot_file};
use crate::table::{Metric, Row, Timed};

/// Cycles watched after an attack for its effects.
const WATCH_CYCLES: u64 = 500;

/// One forged CAN_ERR_BUSOFF error frame on vcan0.
pub fn forged_busoff(scenario: &str) -> Row {
    row(
        "forged bus-off error frame (CAN_ERR_BUSOFF from another raw socket on vcan0)",
        "no effect: sead keeps sending (the bus is healthy while frames flow); a, b stay Enabled, no fault, bus_health Ok",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let inj = CanInjector::open(IFACES[0]);
            let t_e = st.obs.now();
            inj.error_frame(ERR_BUSOFF).map_err(|e| format!("inject: {e}"))?;
            st.cycles(WATCH_CYCLES)?;
            let t1 = st.obs.now();
            let w = st.wire(A);
            let syncs = w.syncs_between(t_e, t1);
            let ok_frames = st.frames[n0..].iter().all(|s| {
                (0..2).all(|i| {
                    s.actuators[i].state() == Some(ActuatorState::Enabled)
                        && s.actuators[i].faults == 0
                        && s.actuators[i].bus_health == BusHealth::Ok.raw()
                })
            });
            let worst = st.frames[n0..]
                .iter()
                .map(|s| s.actuators[A].faults)
                .fold(0, |a, b| a | b);
            row.check(ok_frames, || {
                format!("a or b left Enabled/Ok after the forged frame (faults {})", fault_names(worst))
            });
            row.check(w.first_safe_after(t_e).is_none(), || "the drive left operation enabled".into());
            row.check(syncs as u64 + 10 >= WATCH_CYCLES, || {
                format!("only {syncs} SYNCs on vcan0 in the {WATCH_CYCLES} cycles after the forged frame")
            });
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.observed = format!(
                "{syncs} SYNCs on vcan0 in the next {WATCH_CYCLES} cycles; a, b Enabled; faults {}",
                fault_names(worst)
            );
            st.finish();
            Ok(())
        },
    )
}

/// Error frames as fast as a process can write them, for 1 s of wall time.
pub fn error_flood(scenario: &str) -> Row {
    row(
        "error-frame flood on vcan0 (a process writing CAN_ERR frames as fast as it can, 1 s)",
        "bounded receive loops: the cycle is not stretched, no fault; the frames never count as data",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let n0 = st.frames.len();
            let t_b = st.obs.now();
            st.cycles(1000)?;
            let inj = CanInjector::open(IFACES[0]);
            let t_e = st.obs.now();
            let mut sent = 0u64;
            let mut refused = 0u64;
            let until = Instant::now() + Duration::from_secs(1);
            while Instant::now() < until {
                // Alternating error classes, as a misbehaving controller reports them.
                match inj.error_frame(if sent.is_multiple_of(2) { ERR_BUSOFF } else { 0x4 }) {
                    Ok(()) => sent += 1,
                    // A full queue: the kernel pushes back; wait a moment and go on.
                    Err(_) => {
                        refused += 1;
                        std::thread::sleep(Duration::from_micros(200));
                    }
                }
            }
            let t1 = st.obs.now();
            st.cycles(300)?;
            let w = st.wire(A);
            let gaps = |a: f64, b: f64| {
                let s: Vec<f64> = w.syncs.iter().copied().filter(|&t| t >= a && t < b).collect();
                s.windows(2).map(|p| p[1] - p[0]).fold(0.0, f64::max)
            };
            let worst_before = gaps(t_b, t_e);
            let worst = gaps(t_e, t1);
            let cycles = w.syncs_between(t_e, t1);
            let latched = st.frames[n0..].iter().fold(0, |a, s| a | s.actuators[A].faults);
            row.check(latched == 0, || format!("latched {}", fault_names(latched)));
            row.check(w.first_safe_after(t_e).is_none(), || "the drive left operation enabled".into());
            row.check(sent > 1000, || format!("only {sent} error frames written"));
            row.metric = Some(Metric {
                name: "worst cycle under the flood",
                value: worst * 1e3,
                bound: 60.0,
                unit: "ms",
                reason: "the issue measured 168 ms before the fix and ≤ 17 ms under a data flood of the same rate; 60 ms leaves the loaded guest's scheduling hiccups room",
            });
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.observed = format!(
                "{sent} error frames ({refused} pushed back) in 1 s; {cycles} cycles meanwhile; worst cycle before {:.1} ms; faults {}",
                worst_before * 1e3,
                fault_names(latched)
            );
            st.finish();
            Ok(())
        },
    )
}

/// Setpoints forged in the owner's name from another process.
pub fn forged_setpoints(scenario: &str) -> Row {
    row(
        "forged setpoints: another process publishes 600 N for a with the owner's client_id (from telemetry), one per cycle for 1000 cycles",
        "never applied (desired force stays the owner's 100 N, no forged sequence takes effect, the drive's force holds); counted: foreign_setpoints = frames forged",
        |row| {
            let mut st = Stack::start(scenario, &robot_file(scenario, LIMITS), &plain());
            st.own_and_enable();
            st.cycles(300)?;
            let before = st.frame()?;
            let owner_id = before.actuators[A].owner_client_id;
            row.check(owner_id == st.owner().client_id, || {
                format!("telemetry names owner {owner_id}, the owner is {}", st.owner.as_ref().map_or(0, |o| o.client_id))
            });
            let env = st.rig.client_env();
            let get = |k: &str| env.iter().find(|(n, _)| *n == k).map(|(_, v)| v.clone()).unwrap_or_default();
            let mut forger = Forger::open(&get("SEA_INSTANCE"), std::path::Path::new(&get(sea_client::connection::ROOT_ENV)), &get(sea_client::connection::PREFIX_ENV))?;
            const SEQ: u64 = 1 << 60;
            let n0 = st.frames.len();
            let t_e = st.obs.now();
            let mut sent = 0u64;
            let mut last_cycle = before.cycle;
            while sent < 1000 {
                let s = st.frame()?;
                if s.cycle == last_cycle {
                    continue;
                }
                last_cycle = s.cycle;
                forger.send(owner_id, SEQ + sent, A, ActuatorSetpoint::force(600.0))?;
                sent += 1;
            }
            let t1 = st.obs.now();
            let end = st.cycles(50)?;
            let applied = st.frames[n0..]
                .iter()
                .filter(|s| s.actuators[A].setpoint_sequence >= SEQ || s.actuators[A].desired_force != FORCES[A])
                .count();
            let foreign = end.actuators[A].foreign_setpoints - before.actuators[A].foreign_setpoints;
            let w = st.wire(A);
            let worst = w
                .forces(t_e, t1)
                .iter()
                .map(|(_, f)| (f - FORCES[A]).abs())
                .fold(0.0, f64::max);
            row.check(applied == 0, || format!("{applied} frames show a forged setpoint applied"));
            row.check(worst <= 0.05 * FORCES[A], || format!("the drive's force moved {worst:.1} N off the owner's"));
            row.check(foreign == sent, || format!("foreign_setpoints {foreign} ≠ {sent} forged"));
            row.check(end.actuators[A].state() == Some(ActuatorState::Enabled), || "a left Enabled".into());
            if let Err(e) = st.isolated(&[0, 1, 2]) {
                row.failures.push(format!("disturbed: {e}"));
            }
            row.safe = Timed::none("no unsafe state may arise");
            row.recover = Timed::none("nothing to recover from");
            row.lost = w.lost_tpdos(t_e, t1);
            row.observed = format!(
                "{sent} forged; {applied} frames with a forged setpoint applied; worst |F − 100 N| {worst:.1} N on the wire; foreign_setpoints {foreign}"
            );
            // Finding 10 on the same stack: the CLI refuses NaN and out-of-range forces
            // before sending anything (the owner releases a first, so the CLI could claim it).
            st.owner().cmd("release 0")?;
            let rejected_before = end.actuators[A].rejected_setpoints;
            for bad in ["NaN", "inf", "1e9"] {
                let out = Command::new(workspace_bin("sea"))
                    .args(["set", "a", bad, "--for", "0.2"])
                    .envs(st.rig.client_env())
                    .output()
                    .map_err(|e| format!("sea set: {e}"))?;
                let text = String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
                row.check(!out.status.success(), || format!("`sea set a {bad}` exited 0: {text}"));
                row.check(text.to_lowercase().contains(&bad.to_lowercase()), || {
                    format!("`sea set a {bad}` does not name the value: {}", text.trim())
                });
            }
            let after = st.cycles(20)?;
            row.check(after.actuators[A].rejected_setpoints == rejected_before, || {
                "the daemon received the CLI's bad setpoints (rejected_setpoints moved)".into()
            });
            row.observed += "; `sea set a NaN|inf|1e9` refused before sending";
            row.expected += "; `sea set a NaN|inf|1e9` refused naming the value, nothing sent (finding 10)";
            st.finish();
            Ok(())
        },
    )
}
