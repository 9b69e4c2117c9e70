//! The `sea` command line: one module per subcommand, each with its clap `Args` and a `run`
//! returning the process exit code. [`main`] parses the arguments and dispatches.
//!
//! To add a subcommand: a module here with `Args` (clap derive, doc comments become the help)
//! and `run(&Args) -> ExitCode`, a variant of [`Command`] and its arm in [`run`].
//!
//! The daemon-facing subcommands share [`common`]: `--instance` (a global option, before or
//! after the subcommand; default `$SEA_INSTANCE`, else `sim`), connecting with
//! `SEA_IPC_ROOT` / `SEA_IPC_PREFIX`, errors that say what to do, and with `--json` the error
//! as `{"error": {...}}` on stdout too.
//!
//! Exit codes (also in `sea --help`): see [`EXIT_CODES`].

pub mod clear;
pub mod common;
pub mod design;
pub mod disable;
pub mod doctor;
pub mod enable;
pub mod record;
pub mod set;
pub mod sim;
pub mod status;
pub mod step;
pub mod sweep;
pub mod top;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The exit codes of `sea`, as `sea --help` prints them.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  success
  1  the command failed: bad input (robot file, arguments out of range), an output not
     written, a measurement not made, a fault latched while commanding
  2  usage error
  3  the daemon is not running, still starting, or went away (start it: `sead --sim`
     for the emulator, `systemctl start sead` on the robot)
  4  the daemon refused: actuator owned by another client (named), fault latched,
     not the owner, gains out of bounds, drives not ready
  5  the daemon speaks another contract version (both are printed)

Environment: SEA_INSTANCE (default instance), SEA_IPC_ROOT and SEA_IPC_PREFIX
(iceoryx2's root directory and file prefix; they must match the daemon's).";

/// sea — tools for sead, the force-control daemon for series elastic actuators.
#[derive(Debug, Parser)]
#[command(name = "sea", version, about, long_about = None, after_help = EXIT_CODES)]
pub struct Cli {
    /// The sead instance (default: $SEA_INSTANCE, else "sim", that of `sead --sim`).
    ///
    /// For the daemon-facing subcommands; given before or after the subcommand. iceoryx2's
    /// root directory and file prefix come from $SEA_IPC_ROOT and $SEA_IPC_PREFIX (they must
    /// match the daemon's).
    #[arg(long, value_name = "NAME", global = true)]
    pub instance: Option<String>,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Analyse and design the actuators of a robot file with the thesis's models: report,
    /// JSON and Bode plots.
    Design(design::Args),
    /// The daemon, its loop timing and every actuator's state, faults and owner.
    Status(status::Args),
    /// A live view of `status`, redrawn ~10 times a second (q or Ctrl-C quits).
    Top(top::Args),
    /// Claim an actuator and hold a force or torque (or impedance) setpoint until Ctrl-C or --for.
    Set(set::Args),
    /// Claim actuators and hold them enabled at zero force (torque) until Ctrl-C or --for.
    Enable(enable::Args),
    /// Disable actuators (zero force) and release them.
    Disable(disable::Args),
    /// Clear actuators' latched faults.
    Clear(clear::Args),
    /// Command a force step and measure rise, settling and overshoot from the telemetry.
    Step(step::Args),
    /// Record the telemetry to MCAP (a subscriber of its own) until Ctrl-C or --duration.
    Record(record::Args),
    /// Run the emulated drives of one bus on a SocketCAN interface (as `sea-sim`).
    Sim(sim::Args),
    /// Measure an actuator's closed-loop force response through the daemon (stepped sines
    /// or a chirp): CSV and a Bode plot with the model's prediction overlaid.
    Sweep(sweep::Args),
    /// Check whether this host can run the robot file's hard-real-time loop: PREEMPT_RT,
    /// the RT CPU, RT limits, CPU governor, CAN interfaces, the IPC root; what to do for each.
    Doctor(doctor::Args),
}

impl Command {
    /// The instance of a daemon-facing subcommand (`None` for the others).
    fn instance_mut(&mut self) -> Option<&mut common::InstanceArgs> {
        match self {
            Self::Status(a) => Some(&mut a.instance),
            Self::Top(a) => Some(&mut a.instance),
            Self::Set(a) => Some(&mut a.instance),
            Self::Enable(a) => Some(&mut a.instance),
            Self::Disable(a) => Some(&mut a.instance),
            Self::Clear(a) => Some(&mut a.instance),
            Self::Step(a) => Some(&mut a.instance),
            Self::Record(a) => Some(&mut a.instance),
            Self::Sweep(a) => Some(&mut a.instance),
            Self::Design(_) | Self::Sim(_) | Self::Doctor(_) => None,
        }
    }
}

/// Runs a parsed command line (the global options applied to its subcommand).
pub fn run(cli: &Cli) -> ExitCode {
    let mut command = cli.command.clone();
    if let Some(instance) = command.instance_mut() {
        instance.instance.clone_from(&cli.instance);
    }
    match &command {
        Command::Design(args) => design::run(args),
        Command::Status(args) => status::run(args),
        Command::Top(args) => top::run(args),
        Command::Set(args) => set::run(args),
        Command::Enable(args) => enable::run(args),
        Command::Disable(args) => disable::run(args),
        Command::Clear(args) => clear::run(args),
        Command::Step(args) => step::run(args),
        Command::Record(args) => record::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Doctor(args) => doctor::run(args),
    }
}

/// Parses the process's arguments and runs them.
pub fn main() -> ExitCode {
    run(&Cli::parse())
}
