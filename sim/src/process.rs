//! The `sea-sim` process as a library: its command line and its run loop on a SocketCAN
//! interface, shared by the `sea-sim` binary and `sea sim` (sea-client's CLI), which differ
//! only in how they parse arguments and catch signals.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use sea_bus::{BusError, BusMode, SocketCanBus};
use sea_config::RobotConfig;

use crate::{Counters, DriveClock, Emulator, FaultSpec, Options, Pacing};

/// What `sea-sim --help` and its man page say after the options.
const AFTER_HELP: &str = "\
Exit status: 0 after SIGTERM or SIGINT (it prints its frame counters), 1 for a robot file
that is refused or an interface that cannot be opened, 2 for bad arguments.";

/// sea-sim — emulates the drives of one bus of a robot file on a SocketCAN interface
/// (CiA 402 SEA nodes backed by sea-model's physics), until SIGTERM or SIGINT.
///
/// It answers sead's bring-up (NMT, SDOs, PDO maps, as the drive's profile describes
/// them), its SYNCs and its RPDOs the way the drives would. `sea sim` takes the same
/// arguments.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "sea-sim", version, about, long_about, after_help = AFTER_HELP)]
#[command(override_usage = "sea-sim --bus <ifname> --config <robot.toml> [options]")]
pub struct Args {
    /// SocketCAN interface to attach to (e.g. vcan0).
    #[arg(long = "bus", value_name = "ifname")]
    pub interface: String,
    /// The robot file (the daemon's).
    #[arg(long, value_name = "robot.toml")]
    pub config: PathBuf,
    /// Which bus of the file to emulate (default: the bus whose interface is <ifname>, else
    /// the file's only bus).
    #[arg(long, value_name = "name")]
    pub bus_name: Option<String>,
    /// lockstep (one period of physics per SYNC) or realtime (the wall clock between
    /// SYNCs); default: the file's rt.pacing.
    #[arg(long, value_name = "mode", value_parser = parse_pacing)]
    pub pacing: Option<Pacing>,
    /// Inject a fault, e.g. node=1,at=2s,kind=drop-tpdo,for=100ms (kinds: drop-tpdo,
    /// delay-tpdo, freeze-sensor, sensor-out-of-range, drive-fault, heartbeat-stop, reboot,
    /// stall, garbage, flood); repeatable.
    #[arg(long = "fault", value_name = "spec", value_parser = parse_fault)]
    pub faults: Vec<FaultSpec>,
    /// These actuators push one shared load (the first one's); comma-separated,
    /// repeatable.
    #[arg(long = "couple", value_name = "a,b,...", value_parser = parse_group)]
    pub coupled: Vec<Vec<String>>,
    /// Seed of the garbage-frame generator (default 1).
    #[arg(long, value_name = "n")]
    pub seed: Option<u64>,
    /// Open the interface in CAN FD mode (implied by a CAN FD bus).
    #[arg(long)]
    pub fd: bool,
}

/// Parses `sea-sim`'s arguments (without the program name). The error is clap's: a usage
/// error saying what is wrong (exit status 2), or `--help`/`--version` (exit status 0), as
/// [`clap::Error::exit_code`] says.
pub fn parse<I, T>(args: I) -> Result<Args, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    <Args as clap::Parser>::try_parse_from(
        std::iter::once(std::ffi::OsString::from("sea-sim"))
            .chain(args.into_iter().map(Into::into)),
    )
}

/// `--fault`'s value: a [`FaultSpec`].
fn parse_fault(s: &str) -> Result<FaultSpec, String> {
    FaultSpec::parse(s).map_err(|e| e.to_string())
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
    use clap::error::ErrorKind;

    use super::*;

    fn args(list: &[&str]) -> Result<Args, clap::Error> {
        parse(list.iter().copied())
    }

    #[test]
    fn the_definition_is_consistent() {
        <Args as clap::CommandFactory>::command().debug_assert();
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
        let help = args(&["--help"]).unwrap_err();
        assert_eq!(help.kind(), ErrorKind::DisplayHelp);
        assert_eq!(help.exit_code(), 0);
    }

    #[test]
    fn bad_arguments_say_what_is_wrong() {
        // Each error: its kind, exit status 2, and the words that say what is wrong.
        let err = |l: &[&str], kind: ErrorKind, says: &str| {
            let e = args(l).unwrap_err();
            let text = e.to_string();
            assert_eq!((e.kind(), e.exit_code()), (kind, 2), "{text}");
            assert!(text.contains(says), "{l:?}: {text:?} does not say {says:?}");
        };
        let missing = ErrorKind::MissingRequiredArgument;
        err(&["--config", "r.toml"], missing, "--bus <ifname>");
        err(&["--bus", "vcan0"], missing, "--config <robot.toml>");
        err(&["--bus"], ErrorKind::InvalidValue, "'--bus <ifname>'");
        let invalid = ErrorKind::ValueValidation;
        err(
            &["--pacing", "fast"],
            invalid,
            "\"fast\": expected lockstep or realtime",
        );
        err(
            &["--frobnicate"],
            ErrorKind::UnknownArgument,
            "'--frobnicate'",
        );
        err(
            &["--fault", "node=1"],
            invalid,
            "bad fault \"node=1\": missing kind",
        );
        err(
            &["--couple", "a"],
            invalid,
            "\"a\": name at least two actuators, comma-separated",
        );
        err(&["--seed", "-1"], ErrorKind::UnknownArgument, "'-1'");
        err(&["--seed", "x"], invalid, "'--seed <n>'");
    }

    #[test]
    fn the_bus_is_chosen_by_name_interface_or_being_alone() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sim-robot.toml");
        let config = RobotConfig::from_file(path).unwrap();
        let a = |list: &[&str]| {
            let mut v = vec!["--config", path];
            v.extend_from_slice(list);
            args(&v).unwrap()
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
