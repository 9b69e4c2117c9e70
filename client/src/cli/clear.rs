//! `sea clear ACTUATOR... [--json]`: claims the actuators, clears their latched faults and
//! releases them; prints the faults before and after (a fault whose cause persists latches
//! again at once).

use std::process::ExitCode;

use serde_json::json;

use super::common::{
    CliError, InstanceArgs, actuator_names, fault_names, finish, print_json, resolve_mask,
    state_name,
};
use super::status::next_frame;

/// Arguments of `sea clear`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The instance.
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// The actuators (names or indices).
    #[arg(required = true)]
    pub actuators: Vec<String>,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

fn clear(args: &Args) -> Result<(), CliError> {
    let mut client = args.instance.connect()?;
    let mask = resolve_mask(client.info(), &args.actuators)?;
    let names = actuator_names(client.info());
    let before = next_frame(&mut client)?;
    client.claim(mask)?;
    let done = client.clear_faults(mask).map_err(CliError::from);
    let released = client.release(mask).map_err(CliError::from);
    done?;
    released?;
    // The first frame after the answer may have been published before the request took
    // effect: take one of a later cycle.
    let first = next_frame(&mut client)?;
    let mut after = next_frame(&mut client)?;
    while after.sequence <= first.sequence {
        after = next_frame(&mut client)?;
    }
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
