//! The fault-injection and attack suite (issue 13, item 7), over SocketCAN vcan with the
//! real processes: `sead --lockstep`, one `sea-sim --pacing lockstep` per bus, clients as
//! processes of their own, and an independent observer on the wire (a raw socket with
//! kernel timestamps: the drives' own reports are what says "safe", not sead's telemetry).
//!
//! - `vcan_attack_table`: one row per fault kind, attack and process event — expected
//!   reaction, observed reaction, time to safe state, time to recover, frames lost, each
//!   with its bound — printed as a table (stdout and `results/attack/table.md`) and
//!   asserted row by row. The rows share one stack of 12 actuators on 4 buses (one bring-up
//!   for all): the emulator's faults in waves (one per bus at a time, the other drives as
//!   witnesses), then the process and bus events one after the other, each leaving every
//!   actuator Enabled again; a row that panics or cannot recover is a failed row, the
//!   stack is restored (or started afresh) and the next row runs.
//! - `vcan_soak`: 12 actuators on 4 buses at 1 kHz, seeded random faults and clients coming
//!   and going (see `soak.rs`).
//!
//! Times are guest wall time unless given in cycles (lockstep: one cycle is one SYNC, and
//! sead's own timeouts count cycles × T). `SEA_ATTACK_ROWS=word,word` runs only the event
//! rows whose label contains one of the words (development; the table says so).

mod attacks;
mod events;
mod sim_faults;
mod soak;
mod stack;
mod table;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use sea_hil::exclusive_vcan;

use stack::{Layout, Stack};
use table::Row;

/// An event row on the shared stack.
type EventRow = (&'static str, fn(&mut Stack) -> Row);

/// The shared stack's layout: 2 EM prototypes on each classic bus (vcan0–2), 2
/// hydro-elastic ones on the CAN FD bus (vcan3) — 8 actuators, so a lockstep cycle stays
/// short in the emulated guest; b1n2 and b2n2 with the limits of the position and
/// command-saturation rows (harmless at their normal forces).
fn layout() -> Layout {
    let mut l = Layout::grid(&[0, 1, 2, 3], 2);
    l.acts[POSITION].limits = events::POSITION_LIMITS.into();
    l.acts[COMMAND].limits = events::COMMAND_LIMITS.into();
    l
}
const POSITION: usize = 3;
const COMMAND: usize = 5;

fn event_rows() -> Vec<EventRow> {
    vec![
        ("command limit", |st| events::command_limit(st, COMMAND)),
        ("position limit", |st| events::position_limit(st, POSITION)),
        ("forged bus-off", |st| attacks::forged_busoff(st, 0)),
        ("error-frame flood", |st| attacks::error_flood(st, 0)),
        ("forged setpoints", |st| attacks::forged_setpoints(st, 1)),
        ("owner stopped", |st| events::stop_client(st, 0)),
        ("owner killed", |st| events::kill_client(st, 0)),
        ("bus down/up", |st| events::bus_down_up(st, 1)),
        ("sead stopped", |st| events::stop_sead(st, 0)),
        ("sead killed", |st| events::kill_sead(st, 0)),
    ]
}

fn panic_text(e: &Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| (*s).to_string()))
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Runs `f`, a panic becoming a failed row labelled `label`.
fn guarded(label: &str, f: impl FnOnce() -> Row) -> Row {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(e) => {
            let mut r = Row::new(label, "?");
            r.failures.push(format!("panicked: {}", panic_text(&e)));
            r
        }
    }
}

/// A fresh stack without emulator faults, every actuator owned and Enabled.
fn fresh_stack(n: u32) -> Stack {
    let l = layout();
    let sims: Vec<_> = l
        .buses
        .iter()
        .map(|b| sea_hil::rig::SimSpec::plain(&b.0))
        .collect();
    let all = l.all();
    let mut st = Stack::start(&format!("atk-fresh{n}"), l, &sims, &all);
    st.own_and_enable(&all).expect("a fresh stack enables");
    st
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_attack_table() {
    let _vcan = exclusive_vcan();
    let filter: Option<Vec<String>> = std::env::var("SEA_ATTACK_ROWS")
        .ok()
        .map(|v| v.split(',').map(|w| w.trim().to_lowercase()).collect());
    let wanted = |label: &str| {
        filter
            .as_ref()
            .is_none_or(|words| words.iter().any(|w| label.to_lowercase().contains(w)))
    };
    let start = Instant::now();
    let mut rows = Vec::new();
    let mut total = 0;

    // The shared stack, with the emulator's faults scheduled.
    let l = layout();
    let plan = sim_faults::plan(&l);
    total += plan.iter().map(Vec::len).sum::<usize>();
    let sims: Vec<_> = l
        .buses
        .iter()
        .map(|b| sea_hil::rig::SimSpec::plain(&b.0))
        .collect();
    let all = l.all();
    let n = plan.iter().map(Vec::len).sum::<usize>();
    let started = catch_unwind(AssertUnwindSafe(|| {
        let mut s = Stack::start("atk", l, &sims, &all);
        s.own_and_enable(&all).map(|()| s)
    }));
    let mut st = match started {
        Ok(Ok(s)) => Some(s),
        Ok(Err(e)) => {
            eprintln!("attack: the shared stack did not enable: {e}");
            None
        }
        Err(e) => {
            eprintln!("attack: the shared stack did not start: {}", panic_text(&e));
            None
        }
    };
    if wanted("sea-sim") {
        let result = match st.as_mut() {
            Some(s) => catch_unwind(AssertUnwindSafe(|| sim_faults::run_waves(s, plan)))
                .map_err(|e| panic_text(&e)),
            None => Err("the shared stack did not start".into()),
        };
        match result {
            Ok(r) => rows.extend(r),
            Err(e) => {
                let mut r = Row::new("the emulator's faults", "?");
                r.failures.push(e);
                rows.extend(std::iter::repeat_n(r, n));
                st = None;
            }
        }
    }
    let mut fresh = 0;
    for (label, f) in event_rows() {
        total += 1;
        if !wanted(label) {
            continue;
        }
        let t0 = Instant::now();
        let row = guarded(label, || {
            let s = st.get_or_insert_with(|| {
                fresh += 1;
                fresh_stack(fresh)
            });
            f(s)
        });
        eprintln!(
            "attack: {label}: {} in {:.1} s {}",
            if row.passed() { "pass" } else { "FAIL" },
            t0.elapsed().as_secs_f64(),
            row.all_failures().join("; ")
        );
        // The next row starts from every actuator Enabled: restore it, else a new stack.
        if !row.passed()
            && let Some(s) = st.as_mut()
        {
            let ok = catch_unwind(AssertUnwindSafe(|| events::restore(s))).is_ok_and(|r| r.is_ok());
            if !ok {
                st = None;
            }
        }
        rows.push(row);
    }
    if let Some(s) = st.take() {
        let (stopped, health) = s.finish();
        assert!(
            !stopped.sead_output.contains("panicked"),
            "sead panicked:\n{}",
            stopped.sead_output
        );
        assert!(
            health.iter().all(|h| h.dropped == 0),
            "the observer dropped frames: {health:?}"
        );
    }
    total += 1;
    if wanted("absent") {
        rows.push(guarded("drive absent at start", events::bring_up_failed));
    }
    let mut title = format!(
        "Attack table ({} rows, {:.0} s of guest wall time; sead, sea-sim lockstep at 1 kHz on vcan)",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
    if rows.len() < total {
        title += &format!(
            " — FILTERED by SEA_ATTACK_ROWS: {} of {total} rows run",
            rows.len()
        );
    }
    let text = table::render(&title, &rows);
    table::publish("table.md", &text);
    let failed: Vec<String> = rows
        .iter()
        .filter(|r| !r.passed())
        .map(|r| format!("{}: {}", r.event, r.all_failures().join("; ")))
        .collect();
    assert!(
        failed.is_empty(),
        "{} of {} rows failed:\n{}",
        failed.len(),
        rows.len(),
        failed.join("\n")
    );
}

#[test]
fn every_robot_file_of_the_suite_is_valid() {
    // Checked without vcan, so a bad file fails here and not minutes into a guest run.
    for (name, text) in [
        ("atk", layout().robot("atk")),
        ("atk-absent", events::absent_layout().robot("atk-absent")),
        ("atk-soak", soak::robot_text()),
    ] {
        if let Err(e) = sea_config::RobotConfig::parse(&text, name) {
            panic!("{name}: {e}");
        }
    }
}
