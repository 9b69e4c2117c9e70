//! The fault-injection and attack suite (issue 13, item 7), over SocketCAN vcan with the
//! real processes: `sead --lockstep`, one `sea-sim --pacing lockstep` per bus, clients as
//! processes of their own, and an independent observer on the wire (a raw socket with
//! kernel timestamps: the drives' own reports are what says "safe", not sead's telemetry).
//!
//! - `vcan_attack_table`: one row per fault kind, attack and process event — expected
//!   reaction, observed reaction, time to safe state, time to recover, frames lost, each
//!   with its bound — printed as a table (stdout and `results/attack/table.md`) and
//!   asserted row by row. A row that panics is a failed row; the others still run.
//! - `vcan_soak`: 12 actuators on 4 buses at 1 kHz, seeded random faults and clients coming
//!   and going (see `soak.rs`).
//!
//! Times are guest wall time unless given in cycles (lockstep: one cycle is one SYNC, and
//! sead's own timeouts count cycles × T). `SEA_ATTACK_ROWS=word,word` runs only the rows
//! whose event contains one of the words (development; the table says so).

mod attacks;
mod events;
mod sim_faults;
mod soak;
mod stack;
mod table;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use sea_hil::exclusive_vcan;

use table::Row;

/// One row to run: its label (for a row that panics) and the scenario.
type Scenario = (String, Box<dyn Fn(&str) -> Row>);

/// A row that is one function of its scenario name.
type RowFn = fn(&str) -> Row;

fn scenarios() -> Vec<Scenario> {
    let mut v: Vec<Scenario> = Vec::new();
    for (i, f) in sim_faults::all().into_iter().enumerate() {
        let label = f.event.to_string();
        v.push((
            label,
            Box::new(move |s: &str| sim_faults::run(&f, &format!("{s}{i}"))),
        ));
    }
    let events: [(&str, RowFn); 11] = [
        ("command limit", events::command_limit),
        ("position limit", events::position_limit),
        ("bring-up failed", events::bring_up_failed),
        ("sead killed (SIGKILL)", events::kill_sead),
        ("sead stopped (SIGSTOP)", events::stop_sead),
        ("owner killed (SIGKILL)", events::kill_client),
        ("owner stopped (SIGSTOP)", events::stop_client),
        ("bus down/up", events::bus_down_up),
        ("forged bus-off error frame", attacks::forged_busoff),
        ("error-frame flood", attacks::error_flood),
        ("forged setpoints", attacks::forged_setpoints),
    ];
    for (i, (label, f)) in events.into_iter().enumerate() {
        v.push((label.to_string(), Box::new(move |s: &str| f(&format!("{s}e{i}")))));
    }
    v
}

fn panic_text(e: &Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| (*s).to_string()))
        .unwrap_or_else(|| "a panic without a message".into())
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_attack_table() {
    let _vcan = exclusive_vcan();
    let filter: Option<Vec<String>> = std::env::var("SEA_ATTACK_ROWS")
        .ok()
        .map(|v| v.split(',').map(|w| w.trim().to_lowercase()).collect());
    let all = scenarios();
    let total = all.len();
    let start = Instant::now();
    let mut rows = Vec::new();
    for (label, f) in all {
        if let Some(words) = &filter
            && !words.iter().any(|w| label.to_lowercase().contains(w))
        {
            continue;
        }
        let t0 = Instant::now();
        let row = match catch_unwind(AssertUnwindSafe(|| f("atk"))) {
            Ok(r) => r,
            Err(e) => {
                let mut r = Row::new(&label, "?");
                r.failures.push(format!("panicked: {}", panic_text(&e)));
                r
            }
        };
        eprintln!(
            "attack: {label}: {} in {:.1} s",
            if row.passed() { "pass" } else { "FAIL" },
            t0.elapsed().as_secs_f64()
        );
        rows.push(row);
    }
    let mut title = format!(
        "Attack table ({} rows, {:.0} s of guest wall time; sead, sea-sim lockstep at 1 kHz on vcan)",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
    if rows.len() < total {
        title += &format!(" — FILTERED by SEA_ATTACK_ROWS: {} of {total} rows run", rows.len());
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
