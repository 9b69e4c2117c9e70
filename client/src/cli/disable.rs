//! `sea disable ACTUATOR... [--json]`: claims the actuators, disables their force loops
//! (zero force) and releases them. An actuator another client holds is refused, saying which
//! process holds it: stop that client (it disables what it holds when it ends).

use std::process::ExitCode;

use serde_json::json;

use super::common::{
    ActuatorArgs, CliError, actuator_names, claimed_request, finish, print_json, resolve_mask,
    state_name,
};

/// Arguments of `sea disable`.
pub type Args = ActuatorArgs;

fn disable(args: &Args) -> Result<(), CliError> {
    let mut client = args.instance.connect()?;
    let mask = resolve_mask(client.info(), &args.actuators)?;
    let names = actuator_names(client.info());
    let frame = claimed_request(&mut client, mask, |c, m| c.disable(m))?;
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
