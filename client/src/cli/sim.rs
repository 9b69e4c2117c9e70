//! `sea sim --bus IFNAME --config ROBOT.toml [--bus-name NAME] [--pacing lockstep|realtime]
//! [--fault SPEC]... [--couple A,B[,C...]]... [--seed N] [--fd]`: the emulated drives of one
//! bus of a robot file on a SocketCAN interface, with the arguments of the `sea-sim` binary,
//! run through the `sea_sim` library in this process, until Ctrl-C or SIGTERM (then its frame
//! counters). For the daemon with in-process emulated buses and no CAN at all, run
//! `sead --sim` instead.

use std::path::PathBuf;
use std::process::ExitCode;

use sea_sim::{FaultSpec, Pacing};

use super::common::{CliError, StopSignal, finish};

/// Arguments of `sea sim` (those of `sea-sim`).
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// SocketCAN interface to attach to (e.g. vcan0).
    #[arg(long = "bus", value_name = "IFNAME")]
    pub interface: String,
    /// The robot file (the daemon's).
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Which bus of the file to emulate (default: the bus whose interface is IFNAME, else
    /// the file's only bus).
    #[arg(long, value_name = "NAME")]
    pub bus_name: Option<String>,
    /// lockstep (one period of physics per SYNC) or realtime (the wall clock between SYNCs);
    /// default: the file's rt.pacing.
    #[arg(long, value_name = "MODE", value_parser = parse_pacing)]
    pub pacing: Option<Pacing>,
    /// Inject a fault, e.g. node=1,at=2s,kind=drop-tpdo,for=100ms (kinds: drop-tpdo,
    /// delay-tpdo, freeze-sensor, sensor-out-of-range, drive-fault, heartbeat-stop, garbage,
    /// flood, reboot — `for` its boot time —, stall); repeatable.
    #[arg(long = "fault", value_name = "SPEC", value_parser = parse_fault)]
    pub faults: Vec<FaultSpec>,
    /// These actuators push one shared load (the first one's); comma-separated, repeatable.
    #[arg(long = "couple", value_name = "A,B,...", value_parser = parse_group)]
    pub coupled: Vec<Vec<String>>,
    /// Seed of the garbage-frame generator (default 1).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Open the interface in CAN FD mode (implied by a CAN FD bus).
    #[arg(long)]
    pub fd: bool,
}

fn parse_pacing(s: &str) -> Result<Pacing, String> {
    sea_sim::process::parse_pacing(s)
}

fn parse_fault(s: &str) -> Result<FaultSpec, String> {
    FaultSpec::parse(s).map_err(|e| e.to_string())
}

fn parse_group(s: &str) -> Result<Vec<String>, String> {
    sea_sim::process::parse_group(s)
}

fn sim(args: &Args) -> Result<(), CliError> {
    let stop = StopSignal::install()?;
    let args = sea_sim::process::Args {
        interface: args.interface.clone(),
        config: args.config.clone(),
        bus_name: args.bus_name.clone(),
        pacing: args.pacing,
        faults: args.faults.clone(),
        coupled: args.coupled.clone(),
        seed: args.seed,
        fd: args.fd,
    };
    let c = sea_sim::process::run(&args, &|| stop.raised(), "sea sim").map_err(CliError::Failed)?;
    eprintln!(
        "sea sim: stopping; frames received {}, sent {}, send failures {}, undecodable {}, SYNCs {}, garbage {}, flood {}",
        c.received, c.sent, c.send_failures, c.undecodable, c.syncs, c.garbage, c.flood
    );
    Ok(())
}

/// Runs `sea sim`.
pub fn run(args: &Args) -> ExitCode {
    finish(sim(args), false)
}
