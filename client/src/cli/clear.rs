//! `sea clear ACTUATOR... [--json]`: claims the actuators, clears their latched faults and
//! releases them; prints the faults before and after.
//!
//! A clear takes effect over several cycles: the daemon retries a drive's fault reset for up
//! to half a second, then brings the drive up again. So the faults "after" are those of the
//! first frame in which every cleared actuator has settled (no fault latched, not bringing
//! up), waiting at most [`CLEAR_SETTLE`]; an actuator still faulted then is reported with
//! what the daemon says a clear still waits for (the fault conditions present), and the exit
//! status is 4.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::telemetry::{ActuatorState, ActuatorTelemetry, TelemetryFrame};
use serde_json::json;

use super::common::{
    ActuatorArgs, CliError, EXIT_REFUSED, actuator_names, claimed_request, fault_names, finish,
    print_json, resolve_mask, state_name,
};
use super::status::next_frame;
use crate::{Client, ClientError};

/// Arguments of `sea clear`.
pub type Args = ActuatorArgs;

/// How long a clear may take to settle: the daemon's drive fault-reset retries (0.5 s) and a
/// bring-up (tens of ms on the simulated robot, more on a real bus), with margin.
pub const CLEAR_SETTLE: Duration = Duration::from_secs(3);

/// Whether a cleared actuator has settled: nothing latched, not bringing its drive up.
fn settled(a: &ActuatorTelemetry) -> bool {
    a.faults == 0
        && !matches!(
            a.state(),
            Some(ActuatorState::Fault | ActuatorState::BringingUp)
        )
}

/// Frames until every actuator of `mask` settled or [`CLEAR_SETTLE`] passed; the last one.
fn settle(
    client: &mut Client,
    mask: ActuatorMask,
    first: TelemetryFrame,
) -> Result<TelemetryFrame, CliError> {
    let deadline = Instant::now() + CLEAR_SETTLE;
    let mut frame = first;
    while !mask.iter().all(|i| settled(&frame.actuators[i])) && Instant::now() < deadline {
        frame = next_frame(client)?;
    }
    Ok(frame)
}

fn names_or_none(f: &[String]) -> String {
    if f.is_empty() {
        "none".to_string()
    } else {
        f.join(", ")
    }
}

/// Clears; `Ok(false)` when an actuator is still faulted after [`CLEAR_SETTLE`].
fn clear(args: &Args) -> Result<bool, CliError> {
    let mut client = args.instance.connect()?;
    let mask = resolve_mask(client.info(), &args.actuators)?;
    let names = actuator_names(client.info());
    let before = next_frame(&mut client)?;
    let after = match claimed_request(&mut client, mask, |c, m| c.clear_faults(m)) {
        Ok(frame) => settle(&mut client, mask, frame)?,
        Err(CliError::Client(ClientError::Refused {
            result: ControlResult::Faulted,
            actuator: Some(i),
            waiting_for,
            ..
        })) => {
            // The daemon refuses a clear whose cause it cannot remove: say which (its
            // answer names the conditions; else the telemetry's).
            let a = next_frame(&mut client)?.actuators[i as usize];
            let waits = if waiting_for != 0 {
                waiting_for
            } else {
                a.active_faults
            };
            return Err(CliError::Refused(format!(
                "{}: the daemon refused the clear: the cause of its faults persists (faults: {}; a clear waits for: {}); remove the cause, then clear again",
                names.get(i as usize).map_or("?", String::as_str),
                names_or_none(&fault_names(a.faults)),
                names_or_none(&fault_names(waits)),
            )));
        }
        Err(e) => return Err(e),
    };
    let rows: Vec<_> = mask
        .iter()
        .map(|i| {
            let a = &after.actuators[i];
            (
                names[i].clone(),
                fault_names(before.actuators[i].faults),
                fault_names(a.faults),
                fault_names(a.active_faults),
                state_name(a.state),
                settled(a),
            )
        })
        .collect();
    let all_settled = rows.iter().all(|r| r.5);
    if args.json {
        print_json(&json!({
            "cleared": rows.iter().map(|(n, b, a, w, s, ok)| json!({
                "actuator": n,
                "faults_before": b,
                "faults_after": a,
                "waiting_for": w,
                "state": s,
                "settled": ok,
            })).collect::<Vec<_>>(),
            "settle_limit_s": CLEAR_SETTLE.as_secs_f64(),
        }))?;
    } else {
        for (n, b, a, w, s, ok) in &rows {
            print!(
                "{n}: faults before: {}; after: {} (now {s})",
                names_or_none(b),
                names_or_none(a)
            );
            if *ok {
                println!();
            } else {
                println!(
                    "; not settled within {:.1} s, a clear waits for: {}",
                    CLEAR_SETTLE.as_secs_f64(),
                    names_or_none(w)
                );
            }
        }
    }
    Ok(all_settled)
}

/// Runs `sea clear`.
pub fn run(args: &Args) -> ExitCode {
    match clear(args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => {
            eprintln!("sea: error: faults remain after the clear (see above)");
            ExitCode::from(EXIT_REFUSED)
        }
        Err(e) => finish(Err(e), args.json),
    }
}
