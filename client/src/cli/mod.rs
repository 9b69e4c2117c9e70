//! The `sea` command line: one module per subcommand, each with its clap `Args` and a `run`
//! returning the process exit code. [`main`] parses the arguments and dispatches.
//!
//! To add a subcommand: a module here with `Args` (clap derive, doc comments become the help)
//! and `run(&Args) -> ExitCode`, a variant of [`Command`] and its arm in [`run`].
//!
//! Exit codes: 0 success; 1 the input was read but is wrong (a robot file error, a design that
//! cannot be made) or an output could not be written; 2 usage errors (clap's own).

pub mod design;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// sea — tools for sead, the force-control daemon for series elastic actuators.
#[derive(Debug, Parser)]
#[command(name = "sea", version, about, long_about = None)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Analyse and design the actuators of a robot file with the thesis's models: report,
    /// JSON and Bode plots.
    Design(design::Args),
}

/// Runs a parsed command line.
pub fn run(cli: &Cli) -> ExitCode {
    match &cli.command {
        Command::Design(args) => design::run(args),
    }
}

/// Parses the process's arguments and runs them.
pub fn main() -> ExitCode {
    run(&Cli::parse())
}
