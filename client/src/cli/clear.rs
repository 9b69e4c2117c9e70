//! `sea clear ACTUATOR... [--json]`: claims the actuators, clears their latched faults and
//! releases them; prints the faults before and after (a fault whose cause persists latches
//! again at once).

use std::process::ExitCode;

use serde_json::json;

use super::common::{
    ActuatorArgs, CliError, actuator_names, claimed_request, fault_names, finish, print_json,
    resolve_mask, state_name,
};
use super::status::next_frame;

/// Arguments of `sea clear`.
pub type Args = ActuatorArgs;

fn clear(args: &Args) -> Result<(), CliError> {
    let mut client = args.instance.connect()?;
    let mask = resolve_mask(client.info(), &args.actuators)?;
    let names = actuator_names(client.info());
    let before = next_frame(&mut client)?;
    let after = claimed_request(&mut client, mask, |c, m| c.clear_faults(m))?;
    let rows: Vec<_> = mask
        .iter()
        .map(|i| {
            (
                names[i].clone(),
                fault_names(before.actuators[i].faults),
                fault_names(after.actuators[i].faults),
                state_name(after.actuators[i].state),
            )
        })
        .collect();
    if args.json {
        print_json(&json!({
            "cleared": rows.iter().map(|(n, b, a, s)| json!({
                "actuator": n,
                "faults_before": b,
                "faults_after": a,
                "state": s,
            })).collect::<Vec<_>>(),
        }))
    } else {
        let list = |f: &Vec<String>| {
            if f.is_empty() {
                "none".to_string()
            } else {
                f.join(", ")
            }
        };
        for (n, b, a, s) in &rows {
            println!(
                "{n}: faults before: {}; after: {} (now {s})",
                list(b),
                list(a)
            );
        }
        Ok(())
    }
}

/// Runs `sea clear`.
pub fn run(args: &Args) -> ExitCode {
    finish(clear(args), args.json)
}
