//! The `sea-sim` process as a library: its command line and its run loop on a SocketCAN
//! interface, shared by the `sea-sim` binary and `sea sim` (sea-client's CLI), which differ
//! only in how they parse arguments and catch signals.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, SocketCanBus};
use sea_config::RobotConfig;

use crate::{Counters, DriveClock, Emulator, FaultSpec, Options, Pacing};

/// The usage text of `sea-sim` (and `sea sim`).
pub const USAGE: &str = "\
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
                        drive-fault, heartbeat-stop, reboot, stall, garbage, flood);
                        repeatable
  --couple <a,b,...>    these actuators push one shared load (the first one's); repeatable
  --seed <n>            seed of the garbage-frame generator (default 1)
  --fd                  open the interface in CAN FD mode (implied by a CAN FD bus)
  -h, --help            this text";

/// The command line, parsed.
#[derive(Debug, Clone)]
pub struct Args {
    /// SocketCAN interface to attach to.
    pub interface: String,
    /// The robot file.
    pub config: PathBuf,
    /// Which bus of the file (default: the one on `interface`, else the only one).
    pub bus_name: Option<String>,
    /// Pacing (default: the file's `rt.pacing`).
    pub pacing: Option<Pacing>,
    /// Faults to inject.
    pub faults: Vec<FaultSpec>,
    /// Groups of actuators pushing one shared load.
    pub coupled: Vec<Vec<String>>,
    /// Seed of the garbage-frame generator.
    pub seed: Option<u64>,
    /// Open the interface in CAN FD mode (implied by a CAN FD bus).
    pub fd: bool,
}

/// Parses `sea-sim`'s arguments (without the program name); `Ok(None)` for `--help`.
pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Option<Args>, String> {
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
                pacing = Some(parse_pacing(&value()?).map_err(|e| format!("--pacing {e}"))?)
            }
            "--fault" => faults.push(FaultSpec::parse(&value()?).map_err(|e| e.to_string())?),
            "--couple" => {
                coupled.push(parse_group(&value()?).map_err(|e| format!("--couple {e}"))?)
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
pub fn choose_bus(config: &RobotConfig, args: &Args) -> Result<String, String> {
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

/// `lockstep` or `realtime`.
pub fn parse_pacing(s: &str) -> Result<Pacing, String> {
    match s {
        "lockstep" => Ok(Pacing::Lockstep),
        "realtime" => Ok(Pacing::Realtime),
        other => Err(format!("{other:?}: expected lockstep or realtime")),
    }
}

/// A comma-separated group of at least two actuator names (`--couple`).
pub fn parse_group(s: &str) -> Result<Vec<String>, String> {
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

/// Emulates the drives of `args`' bus on its SocketCAN interface until `stop()` (checked
/// every 20 ms), printing a start line tagged `program`; returns the frame counters.
pub fn run(args: &Args, stop: &dyn Fn() -> bool, program: &str) -> Result<Counters, String> {
    let config = RobotConfig::from_file(&args.config).map_err(|e| e.to_string())?;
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
        format!(
            "cannot open {:?} ({mode:?}): {e}; create it (`ip link add dev {0} type vcan && ip link set {0} up`), or run `sead --sim` for emulated buses without CAN",
            args.interface
        )
    })?;
    let mut options = Options::new(args.pacing.unwrap_or(config.rt().pacing));
    // The drives' watchdogs on the wall clock: a master that falls silent sends no SYNC, and
    // lockstep time stands still without one. In lockstep on the master's SYNCs while they
    // come: its heartbeat period is lockstep time, which runs slower than wall time when the
    // master does (a loaded machine).
    options.drive_clock = match options.pacing {
        Pacing::Lockstep => DriveClock::Lockstep,
        Pacing::Realtime => DriveClock::Monotonic,
    };
    options.faults = args.faults.clone();
    options.coupled = args.coupled.clone();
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
        "{program}: bus {bus_name:?} on {} ({mode:?}, {pacing:?}, T = {} s): {}",
        args.interface,
        emulator.period(),
        nodes.join(", ")
    );
    // Slices of 20 ms: the exit latency after a stop. An interface taken down is ridden
    // out, as drives on a cut bus do (their timers run, what they send is lost), and said.
    let mut down = false;
    while !stop() {
        match emulator.run_until(Instant::now() + Duration::from_millis(20)) {
            Ok(()) => down = false,
            Err(BusError::InterfaceDown) => {
                if !down {
                    eprintln!(
                        "{program}: {}: {}; riding it out (the drives' timers run, what they send is lost)",
                        args.interface,
                        BusError::InterfaceDown
                    );
                    down = true;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => return Err(format!("{}: {e}", args.interface)),
        }
    }
    Ok(emulator.counters())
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
            "--fault",
            "node=1,at=2s,kind=reboot,for=500ms",
            "--fault",
            "node=1,at=3s,kind=stall,for=200ms",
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
        let kinds: Vec<&str> = a.faults.iter().map(|f| f.kind.name()).collect();
        assert_eq!(kinds, ["drop-tpdo", "flood", "reboot", "stall"]);
        assert_eq!((a.faults[2].at, a.faults[2].duration), (2.0, 0.5));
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
