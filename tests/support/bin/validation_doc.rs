//! `validation-doc`: writes `docs/validation.md` from the HIL suite's
//! `results/hil/summary.json`, and copies the plots it cites into `docs/validation/`.
//!
//! ```text
//! cargo run -p sea-hil --bin validation-doc [-- RESULTS_DIR [DOCS_DIR]]
//! ```
//!
//! Run it after the suite ran in the guest (`tests/run`, or `tests/vm-exec <hil binary>
//! --ignored vcan_ --test-threads=1`), which writes `results/hil/`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use sea_hil::results::{Row, num, results_dir};

/// What each scenario is, for the document.
const SCENARIOS: &[(&str, &str, &str)] = &[
    (
        "s0_bringup",
        "Scenario 0 — bring-up and shutdown as processes",
        "sead and one sea-sim per bus (EM on classic vcan, hydro-elastic on CAN FD vcan) as \
         processes; the drives come up to Ready, a client claims, enables and loads them, then \
         SIGTERM: a sniffer socket sees closed-loop zero force, disable voltage (0x0000) and \
         NMT stop on each bus, and sead exits 0.",
    ),
    (
        "s1_bode",
        "Scenario 1 — small-force closed-loop frequency response, load fixed (figs. 4-12, 5-17)",
        "Stepped sines of desired force (EM PD 5 N, hydro-elastic PI 20 N), load fixed, both \
         actuators in one run; F_l/F_d from the received frames (sea_client::sweep's offline \
         fits) against sea-model's discrete prediction, and at 2 Hz against the continuous \
         model.",
    ),
    (
        "s2_large_force",
        "Scenario 2 — large-force bandwidth, load fixed (figs. 4-14, 5-16)",
        "Both prototypes commanded to oscillate at their maximum force (EM F_sat = 1350 N, \
         hydro-elastic 2000 N = 75 % of P_s A) from ω_o/4 to 4 ω_o: the amplitude reached \
         against sea-model's nonlinear prediction (sead's law on sea-model's nonlinear plant, \
         offline), the commanded maximum below ω_o, and above it the thesis's envelope \
         (eqs. 5.18, 4.12 with the valve's lag) times 4/π (the bang-bang drive's \
         fundamental) and its fall from 2 ω_o to 4 ω_o.",
    ),
    (
        "s3_impedance",
        "Scenario 3 — output impedance with the load moved (eqs. 5.8/5.14, 4.8/4.16, 4.20–4.21; figs. 5-8, 4-6)",
        "Both prototypes at zero desired force while the emulator moves their outputs \
         sinusoidally from their enable (ramped in over one period): EM PD at 1, 7.5 and 30 Hz; \
         hydro-elastic PI at 1, 25 (≈ ω_o) and 60 Hz, with amplitudes small enough that nothing \
         saturates and the flow law stays linear. Z = F_l/x_l in magnitude and phase from the \
         same frames, against sea-model's sampled impedance; at 1 Hz against the continuous \
         eqs. 5.8 and 4.8, and the hydro-elastic |Z|/ω² against m_eq (eq. 4.21). Two more \
         hydro-elastic motions (1 mm at 25 Hz, 0.5 mm at 60 Hz: 6 % and 12 % of P_s A) against \
         sea-model's nonlinear loop moved the same way, and the linear model's error there \
         against the describing function of the flow law (eqs. 4.9–4.10).",
    ),
    (
        "s4_inertial",
        "Scenario 4 — inertial load, PI against P (fig. 4-17)",
        "The hydro-elastic prototype pushing an 18 kg free mass; sines of desired force from 2 \
         to 32 Hz under PI and under P. F_l/F_d through sead against sea-model's nonlinear \
         loop driven by the F_d sead applied; the same model with the clean sine against the \
         sampled loop with the mass (`DiscreteLoop::free_mass_force`) and at 2 Hz against \
         eq. 4.25 with the valve (`load_force`).",
    ),
    (
        "s5_stiction",
        "Scenario 5, EM — internal force-error rejection (fig. 5-10)",
        "The EM prototype with static friction F_s = F_c = 100 N, five gains K_p = κ² (κ = \
         2…6) at once (five actuators on two buses): the steady-state error after a step sits \
         at the stick band's edge F_s/(K_p+1) (eq. 5.28) where the sampled loop is well damped \
         (least pole ζ ≥ 0.1), inside the band where it is not (K_p = 36, ζ = 0.019). κ = 7 \
         is unstable when sampled at 1 kHz: sead refuses it.",
    ),
    (
        "s5_hunting",
        "Scenario 5, hydro-elastic — PI hunting under piston stiction, removed by dither (fig. 4-13)",
        "Two hydro-elastic prototypes under PI, load fixed, piston static friction 15 N and \
         sliding friction 3 N (stick-slip), a 100 N step; the second with the thesis's dither \
         (1 % of rated current at 100 Hz). The force's mean over each dither period in the \
         last second: without dither it hunts (peak-to-peak against sea-model's nonlinear \
         loop, each slip moving at least (q_s − q_c)/(K_v K)), with dither the hunting is \
         gone.",
    ),
    (
        "s6_drop",
        "Scenario 6 — impact: the drop test (§4.4.3, figs. 4-18 to 4-21)",
        "18 kg hanging from the hydro-elastic actuator's spring, its piston at the bottom of \
         its stroke; lifted 5 cm by an impedance setpoint, then the desired force set to zero: \
         mass and piston fall, the piston stops at the end of its stroke and the spring stops \
         the mass. From sead's own recording of every cycle: the velocity at impact against \
         eq. 4.31, the impulse that stops the mass against its momentum (fig. 4-20), the peak \
         force, its time and the peak spring power against the spring–mass closed form \
         (fig. 4-21); the same impact on a stiff load cell (LBO-500, table 3.1) on the \
         emulator's plant offline (1 kHz frames cannot sample a 0.7 ms impact).",
    ),
    (
        "s7_step",
        "Scenario 7 — step response (fig. 4-13)",
        "One step of desired force, hydro-elastic PI and EM PD, load fixed; every received \
         telemetry frame against sea-model's discrete prediction, rise and settling time.",
    ),
    (
        "s8_many",
        "Scenario 8 — 12 actuators on 4 buses at 1 kHz",
        "Three EM actuators on each of three classic buses, three hydro-elastic on a CAN FD \
         bus, a sea-sim process per bus; one node's TPDOs stop: it faults alone within the \
         configured cycles, the others keep tracking.",
    ),
];

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let results = args.next().map(PathBuf::from).unwrap_or_else(results_dir);
    let docs = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs")));
    let summary = results.join("summary.json");
    let text = match std::fs::read_to_string(&summary) {
        Ok(t) => t,
        Err(e) => {
            eprintln!(
                "validation-doc: {}: {e}: run the HIL suite first (tests/run)",
                summary.display()
            );
            return ExitCode::from(1);
        }
    };
    let rows: Vec<Row> = match serde_json::from_str(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("validation-doc: {}: {e}", summary.display());
            return ExitCode::from(1);
        }
    };
    let mut by: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
    for r in &rows {
        by.entry(r.scenario.as_str()).or_default().push(r);
    }
    let plots_dir = docs.join("validation");
    if let Err(e) = std::fs::create_dir_all(&plots_dir) {
        eprintln!("validation-doc: {}: {e}", plots_dir.display());
        return ExitCode::from(1);
    }
    let passed = rows.iter().filter(|r| r.pass).count();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Validation: the thesis's results reproduced through the real stack\n\n\
         <!-- Generated by `cargo run -p sea-hil --bin validation-doc` from \
         results/hil/summary.json, written by the HIL suite (tests/hil/) when it runs in the \
         guest (`tests/run`). Do not edit by hand: rerun the suite and the command. -->\n\n\
         Regenerate: run the suite (`tests/run`, or `tests/vm-exec <hil test binary> --ignored \
         vcan_ --test-threads=1` from the repository root), then \
         `cargo run -p sea-hil --bin validation-doc`.\n\n\
         Every scenario runs the real processes — `sead --lockstep`, one `sea-sim --pacing \
         lockstep` per bus on SocketCAN vcan inside a QEMU guest, and a `sea-client` in the \
         loop — with the thesis's prototypes (`examples/em-prototype.toml`, \
         `examples/hydro-elastic-prototype.toml`). *Model* is sea-model's prediction for the \
         scenario's robot file through sea-config's `to_model` (discrete: the loop sead runs; \
         continuous where the thesis's equation is named). *Thesis* is what the thesis reports \
         (its figures are measurements of the physical prototypes; we compare with the \
         model, and list the thesis's value beside it). A row passes when \
         |measured − model| ≤ tolerance; each tolerance has its reason.\n\n\
         **{passed} of {} checks pass.**\n\n\
         ## About the measurements\n\n\
         Telemetry reaches a client through an iceoryx2 service with history 1: a client that \
         is late for a cycle misses that frame. The suite analyses only the frames the client \
         received, each at its own cycle index (lockstep: the daemon's time is cycles × T), \
         so a missed frame is a missing sample, never a shifted one; tolerances on instants \
         (rise, settling) include the spacing of the received samples around them. A step's \
         cycle is dated exactly from the setpoint age in telemetry (the step is published \
         once). Scenario 6 (an impact of 25 ms) and the hydraulic half of scenario 5 (means over \
         every 10 cycles) read sead's own recording of every cycle instead (`sead --record`, \
         MCAP, written from the RT thread).\n",
        rows.len()
    );
    for (scenario, rows) in &by {
        let (title, what) = SCENARIOS
            .iter()
            .find(|s| s.0 == *scenario)
            .map_or((*scenario, ""), |s| (s.1, s.2));
        let _ = writeln!(md, "## {title}\n\n{what}\n");
        md.push_str(
            "| figure | quantity | thesis | model | measured | tolerance | match | why this tolerance |\n\
             |---|---|---|---|---|---|---|---|\n",
        );
        for r in rows {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | ±{} | {} | {} |",
                r.figure,
                r.quantity,
                r.thesis,
                num(r.model),
                num(r.measured),
                num(r.tolerance),
                if r.pass { "yes" } else { "**NO**" },
                r.reason
            );
        }
        md.push('\n');
        let plots = rows.first().map(|r| r.plots.clone()).unwrap_or_default();
        for p in plots {
            let from = results.join(&p);
            let to = plots_dir.join(&p);
            if let Err(e) = std::fs::copy(&from, &to) {
                eprintln!("validation-doc: copy {}: {e}", from.display());
                return ExitCode::from(1);
            }
            let _ = writeln!(md, "![{p}](validation/{p})\n");
        }
    }
    md.push_str(
        "## Limits of this validation\n\n\
         - The emulator's spring, mass and end stops are lossless: after the drop test's first \
         impact the mass keeps bouncing on the spring (the thesis's bounces die out, fig. \
         4-18), so only the first impact is compared.\n\
         - The stiff load cell of scenario 6 runs on the emulator's plant offline: sead's 1 kHz \
         frames cannot sample a 0.7 ms impact.\n\
         - A scenario missing above did not produce rows in the last guest run.\n",
    );
    let out = docs.join("validation.md");
    if let Err(e) = std::fs::write(&out, md) {
        eprintln!("validation-doc: {}: {e}", out.display());
        return ExitCode::from(1);
    }
    println!(
        "validation-doc: wrote {} ({passed}/{} checks pass)",
        out.display(),
        rows.len()
    );
    ExitCode::SUCCESS
}
