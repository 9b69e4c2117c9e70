//! `sea sim --bus IFNAME --config ROBOT.toml [--bus-name NAME] [--pacing lockstep|realtime]
//! [--fault SPEC]... [--couple A,B[,C...]]... [--seed N] [--fd]`: the emulated drives of one
//! bus of a robot file on a SocketCAN interface, with the arguments of the `sea-sim` binary,
//! run through the `sea_sim` library in this process, until Ctrl-C or SIGTERM (then its frame
//! counters). For the daemon with in-process emulated buses and no CAN at all, run
//! `sead --sim` instead.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use sea_bus::{BusMode, SocketCanBus};
use sea_config::RobotConfig;
use sea_sim::{Emulator, FaultSpec, Options, Pacing};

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
    /// flood); repeatable.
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
    match s {
        "lockstep" => Ok(Pacing::Lockstep),
        "realtime" => Ok(Pacing::Realtime),
        other => Err(format!("{other:?}: expected lockstep or realtime")),
    }
}

fn parse_fault(s: &str) -> Result<FaultSpec, String> {
    FaultSpec::parse(s).map_err(|e| e.to_string())
}

fn parse_group(s: &str) -> Result<Vec<String>, String> {
    let group: Vec<String> = s
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_owned)
        .collect();
    if group.len() < 2 {
        return Err(format!(
            "{s:?}: name at least two actuators, comma-separated"
        ));
    }
    Ok(group)
}

/// The bus of the file to emulate: named, else the one on the interface, else the only one.
fn choose_bus(config: &RobotConfig, args: &Args) -> Result<String, CliError> {
    let buses = config.buses();
    let names = || {
        buses
            .iter()
            .map(|b| format!("{} (interface {})", b.name, b.interface))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(name) = &args.bus_name {
        return buses
            .iter()
            .find(|b| &b.name == name)
            .map(|b| b.name.clone())
            .ok_or_else(|| {
                CliError::Failed(format!(
                    "no bus {name:?} in the robot file; buses: {}",
                    names()
                ))
            });
    }
    if let Some(b) = buses.iter().find(|b| b.interface == args.interface) {
        return Ok(b.name.clone());
    }
    match buses {
        [only] => Ok(only.name.clone()),
        _ => Err(CliError::Failed(format!(
            "no bus of the robot file is on interface {:?}: choose one with --bus-name; buses: {}",
            args.interface,
            names()
        ))),
    }
}

fn sim(args: &Args) -> Result<(), CliError> {
    let stop = StopSignal::install()?;
    let config = RobotConfig::from_file(&args.config)
        .map_err(|e| CliError::Failed(format!("{}: {e}", args.config.display())))?;
    let bus_name = choose_bus(&config, args)?;
    let fd_bus = config
        .buses()
        .iter()
        .any(|b| b.name == bus_name && b.fd.is_some());
    let mode = if args.fd || fd_bus {
        BusMode::Fd
    } else {
        BusMode::Classic
    };
    let bus = SocketCanBus::open(&args.interface, mode).map_err(|e| {
        CliError::Failed(format!(
            "cannot open {:?} ({mode:?}): {e}; create it (`ip link add dev {0} type vcan && ip link set {0} up`), or run `sead --sim` for emulated buses without CAN",
            args.interface
        ))
    })?;
    let mut options = Options::new(args.pacing.unwrap_or(config.rt().pacing));
    options.faults = args.faults.clone();
    options.coupled = args.coupled.clone();
    if let Some(seed) = args.seed {
        options.seed = seed;
    }
    let pacing = options.pacing;
    let mut emulator = Emulator::with_options(&config, &bus_name, bus, options)
        .map_err(|e| CliError::Failed(e.to_string()))?;
    let nodes: Vec<String> = emulator
        .nodes()
        .iter()
        .map(|n| format!("{} (node {}, {:?})", n.name(), n.id().get(), n.kind()))
        .collect();
    eprintln!(
        "sea sim: bus {bus_name:?} on {} ({mode:?}, {pacing:?}, T = {} s): {}",
        args.interface,
        emulator.period(),
        nodes.join(", ")
    );
    // Slices of 20 ms: the exit latency after a signal.
    while !stop.raised() {
        emulator
            .run_until(Instant::now() + Duration::from_millis(20))
            .map_err(|e| CliError::Failed(format!("{}: {e}", args.interface)))?;
    }
    let c = emulator.counters();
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
