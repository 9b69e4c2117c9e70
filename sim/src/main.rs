//! `sea-sim`: the emulated drives of one bus of a robot file on a SocketCAN interface, as a
//! process of its own, the way hardware would be.
//!
//! ```text
//! sea-sim --bus vcan0 --config robot.toml [--bus-name NAME] [--pacing lockstep|realtime]
//!         [--fault SPEC]... [--couple A,B[,C...]]... [--seed N] [--fd]
//! ```
//!
//! It runs until SIGTERM or SIGINT, then prints its frame counters and exits with status 0.
//! Bad arguments exit with status 2, a bad robot file or an interface that cannot be opened
//! with status 1, each with a message saying what is wrong.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::{Duration, Instant};

use nix::sys::signal::{SigSet, Signal};
use sea_bus::{BusMode, SocketCanBus};
use sea_config::RobotConfig;
use sea_sim::{Emulator, FaultSpec, Options, Pacing};

const USAGE: &str = "\
usage: sea-sim --bus <ifname> --config <robot.toml> [options]

Emulates the drives of one bus of a robot file on a SocketCAN interface (CiA 402 SEA nodes
backed by sea-model's physics), until SIGTERM or SIGINT.

options:
  --bus <ifname>        SocketCAN interface to attach to (e.g. vcan0)
  --config <file>       the robot file (the daemon's)
  --bus-name <name>     which bus of the file to emulate (default: the bus whose interface
                        is <ifname>, else the file's only bus)
  --pacing <mode>       lockstep (one period of physics per SYNC) or realtime (the wall
                        clock between SYNCs); default: the file's rt.pacing
  --fault <spec>        inject a fault, e.g. node=1,at=2s,kind=drop-tpdo,for=100ms
                        (kinds: drop-tpdo, delay-tpdo, freeze-sensor, sensor-out-of-range,
                        drive-fault, heartbeat-stop, garbage, flood); repeatable
  --couple <a,b,...>    these actuators push one shared load (the first one's); repeatable
  --seed <n>            seed of the garbage-frame generator (default 1)
  --fd                  open the interface in CAN FD mode (implied by a CAN FD bus)
  -h, --help            this text";

/// The command line, parsed.
#[derive(Debug)]
struct Args {
    interface: String,
    config: PathBuf,
    bus_name: Option<String>,
    pacing: Option<Pacing>,
    faults: Vec<FaultSpec>,
    coupled: Vec<Vec<String>>,
    seed: Option<u64>,
    fd: bool,
}

/// `Ok(None)` for `--help`.
fn parse(args: impl IntoIterator<Item = String>) -> Result<Option<Args>, String> {
    let mut it = args.into_iter();
    let mut interface = None;
    let mut config = None;
    let mut bus_name = None;
    let mut pacing = None;
    let mut faults = Vec::new();
    let mut coupled = Vec::new();
    let mut seed = None;
    let mut fd = false;
    while let Some(arg) = it.next() {
        // `--key=value` and `--key value` both work.
        let (key, inline) = match arg.split_once('=') {
            Some((k, v)) if k.starts_with("--") => (k.to_owned(), Some(v.to_owned())),
            _ => (arg.clone(), None),
        };
        let mut value = || {
            inline
                .clone()
                .or_else(|| it.next())
                .ok_or_else(|| format!("{key} needs a value"))
        };
        match key.as_str() {
            "-h" | "--help" => return Ok(None),
            "--bus" => interface = Some(value()?),
            "--config" => config = Some(PathBuf::from(value()?)),
            "--bus-name" => bus_name = Some(value()?),
            "--pacing" => {
                pacing = Some(match value()?.as_str() {
                    "lockstep" => Pacing::Lockstep,
                    "realtime" => Pacing::Realtime,
                    other => {
                        return Err(format!("--pacing {other:?}: expected lockstep or realtime"));
                    }
                });
            }
            "--fault" => faults.push(FaultSpec::parse(&value()?).map_err(|e| e.to_string())?),
            "--couple" => {
                let v = value()?;
                let group: Vec<String> = v
                    .split(',')
                    .map(str::trim)
                    .filter(|n| !n.is_empty())
                    .map(str::to_owned)
                    .collect();
                if group.len() < 2 {
                    return Err(format!(
                        "--couple {v:?}: name at least two actuators, comma-separated"
                    ));
                }
                coupled.push(group);
            }
            "--seed" => {
                let v = value()?;
                seed = Some(
                    v.parse()
                        .map_err(|_| format!("--seed {v:?}: expected a non-negative integer"))?,
                );
            }
            "--fd" if inline.is_none() => fd = true,
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    Ok(Some(Args {
        interface: interface.ok_or("--bus <ifname> is required")?,
        config: config.ok_or("--config <robot.toml> is required")?,
        bus_name,
        pacing,
        faults,
        coupled,
        seed,
        fd,
    }))
}

/// The bus of the file to emulate: named, else the one on `interface`, else the only one.
fn choose_bus(config: &RobotConfig, args: &Args) -> Result<String, String> {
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
            .ok_or_else(|| format!("no bus {name:?} in the robot file; buses: {}", names()));
    }
    if let Some(b) = buses.iter().find(|b| b.interface == args.interface) {
        return Ok(b.name.clone());
    }
    match buses {
        [only] => Ok(only.name.clone()),
        _ => Err(format!(
            "no bus of the robot file is on interface {:?}: choose one with --bus-name; buses: {}",
            args.interface,
            names()
        )),
    }
}

fn run(args: Args) -> Result<(), String> {
    let config = RobotConfig::from_file(&args.config).map_err(|e| e.to_string())?;
    let bus_name = choose_bus(&config, &args)?;
    let fd_bus = config
        .buses()
        .iter()
        .any(|b| b.name == bus_name && b.fd.is_some());
    let mode = if args.fd || fd_bus {
        BusMode::Fd
    } else {
        BusMode::Classic
    };

    // SIGTERM and SIGINT are blocked in every thread and taken by one waiting thread
    // (sigwait), which raises the flag the emulator loop checks between slices.
    let signals: SigSet = [Signal::SIGTERM, Signal::SIGINT].into_iter().collect();
    signals
        .thread_block()
        .map_err(|e| format!("cannot block SIGTERM/SIGINT: {e}"))?;
    let caught = Arc::new(AtomicI32::new(0));
    let flag = Arc::clone(&caught);
    std::thread::spawn(move || {
        if let Ok(signal) = signals.wait() {
            flag.store(signal as i32, Ordering::Release);
        }
    });

    let bus = SocketCanBus::open(&args.interface, mode)
        .map_err(|e| format!("cannot open {:?} ({mode:?}): {e}", args.interface))?;
    let mut options = Options::new(args.pacing.unwrap_or(config.rt().pacing));
    options.faults = args.faults;
    options.coupled = args.coupled;
    if let Some(seed) = args.seed {
        options.seed = seed;
    }
    let pacing = options.pacing;
    let mut emulator =
        Emulator::with_options(&config, &bus_name, bus, options).map_err(|e| e.to_string())?;
    let nodes: Vec<String> = emulator
        .nodes()
        .iter()
        .map(|n| format!("{} (node {}, {:?})", n.name(), n.id().get(), n.kind()))
        .collect();
    eprintln!(
        "sea-sim: bus {bus_name:?} on {} ({mode:?}, {pacing:?}, T = {} s): {}",
        args.interface,
        emulator.period(),
        nodes.join(", ")
    );
    // Slices of 20 ms: the exit latency after a signal.
    while caught.load(Ordering::Acquire) == 0 {
        emulator
            .run_until(Instant::now() + Duration::from_millis(20))
            .map_err(|e| format!("{}: {e}", args.interface))?;
    }
    let signal = Signal::try_from(caught.load(Ordering::Acquire))
        .map(Signal::as_str)
        .unwrap_or("a signal");
    let c = emulator.counters();
    eprintln!(
        "sea-sim: {signal}: stopping; frames received {}, sent {}, send failures {}, \
         undecodable {}, SYNCs {}, garbage {}, flood {}",
        c.received, c.sent, c.send_failures, c.undecodable, c.syncs, c.garbage, c.flood
    );
    Ok(())
}

fn main() -> ExitCode {
    match parse(std::env::args().skip(1)) {
        Ok(None) => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("sea-sim: {message}\n\n{USAGE}");
            ExitCode::from(2)
        }
        Ok(Some(args)) => match run(args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(message) => {
                eprintln!("sea-sim: {message}");
                ExitCode::FAILURE
            }
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(list: &[&str]) -> Result<Option<Args>, String> {
        parse(list.iter().map(|s| s.to_string()))
    }

    #[test]
    fn every_option_parses() {
        let a = args(&[
            "--bus",
            "vcan0",
            "--config=robot.toml",
            "--bus-name",
            "main",
            "--pacing",
            "lockstep",
            "--fault",
            "node=1,at=1s,for=1s,kind=drop-tpdo",
            "--fault=at=0s,for=1ms,kind=flood,rate=100",
            "--couple",
            "a, b",
            "--seed",
            "7",
            "--fd",
        ])
        .unwrap()
        .unwrap();
        assert_eq!(a.interface, "vcan0");
        assert_eq!(a.config, PathBuf::from("robot.toml"));
        assert_eq!(a.bus_name.as_deref(), Some("main"));
        assert_eq!(a.pacing, Some(Pacing::Lockstep));
        assert_eq!(a.faults.len(), 2);
        assert_eq!(a.coupled, vec![vec!["a".to_owned(), "b".to_owned()]]);
        assert_eq!(a.seed, Some(7));
        assert!(a.fd);
        assert!(args(&["--help"]).unwrap().is_none());
    }

    #[test]
    fn bad_arguments_say_what_is_wrong() {
        let err = |l: &[&str]| args(l).unwrap_err();
        assert_eq!(err(&["--config", "r.toml"]), "--bus <ifname> is required");
        assert_eq!(
            err(&["--bus", "vcan0"]),
            "--config <robot.toml> is required"
        );
        assert_eq!(err(&["--bus"]), "--bus needs a value");
        assert_eq!(
            err(&["--pacing", "fast"]),
            "--pacing \"fast\": expected lockstep or realtime"
        );
        assert_eq!(err(&["--frobnicate"]), "unknown argument \"--frobnicate\"");
        assert!(err(&["--fault", "node=1"]).starts_with("bad fault \"node=1\": missing kind"));
        assert_eq!(
            err(&["--couple", "a"]),
            "--couple \"a\": name at least two actuators, comma-separated"
        );
    }

    #[test]
    fn the_bus_is_chosen_by_name_interface_or_being_alone() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sim-robot.toml");
        let config = RobotConfig::from_file(path).unwrap();
        let a = |list: &[&str]| {
            let mut v = vec!["--config", path];
            v.extend_from_slice(list);
            args(&v).unwrap().unwrap()
        };
        assert_eq!(
            choose_bus(&config, &a(&["--bus", "vcan1"])).unwrap(),
            "hydro-bus"
        );
        assert_eq!(
            choose_bus(&config, &a(&["--bus", "vcan9", "--bus-name", "em-bus"])).unwrap(),
            "em-bus"
        );
        let e = choose_bus(&config, &a(&["--bus", "vcan9"])).unwrap_err();
        assert!(e.contains("choose one with --bus-name"), "{e}");
        let e = choose_bus(&config, &a(&["--bus", "vcan0", "--bus-name", "x"])).unwrap_err();
        assert!(e.starts_with("no bus \"x\""), "{e}");
    }
}
