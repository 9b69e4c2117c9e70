//! `sea disable ACTUATOR... [--json]`: claims the actuators, disables their force loops
//! (zero force) and releases them. An actuator another client holds is refused, saying which
//! process holds it: stop that client (it disables what it holds when it ends).

use std::process::ExitCode;

use serde_json::json;

use super::common::state_name;
use super::common::{CliError, InstanceArgs, actuator_names, finish, print_json, resolve_mask};
use super::status::next_frame;

/// Arguments of `sea disable`.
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

fn disable(args: &Args) -> Result<(), CliError> {
    let mut client = args.instance.connect()?;
    let mask = resolve_mask(client.info(), &args.actuators)?;
    let names = actuator_names(client.info());
    client.claim(mask)?;
    let done = client.disable(mask).map_err(CliError::from);
    let released = client.release(mask).map_err(CliError::from);
    done?;
    released?;
    // The first frame after the answer may have been published before the request took
    // effect: take one of a later cycle.
    let first = next_frame(&mut client)?;
    let mut frame = next_frame(&mut client)?;
    while frame.sequence <= first.sequence {
        frame = next_frame(&mut client)?;
    }
    let states: Vec<(String, String)> = mask
        .iter()
        .map(|i| (names[i].clone(), state_name(frame.actuators[i].state)))
        .collect();
    if args.json {
        print_json(&json!({
            "disabled": states.iter().map(|(n, s)| json!({"actuator": n, "state": s})).collect::<Vec<_>>(),
        }))
    } else {
        for (n, s) in &states {
            println!("{n}: disabled and released (now {s})");
        }
        Ok(())
    }
}

/// Runs `sea disable`.
pub fn run(args: &Args) -> ExitCode {
    finish(disable(args), args.json)
}
