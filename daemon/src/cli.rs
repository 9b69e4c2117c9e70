//! sead's command line: one clap definition that both parses the arguments (`main.rs`) and
//! is the source of sead's man page and shell completions (`sea-dist`), so the documentation
//! cannot drift from the parser. Bad arguments are clap's usage errors: what is wrong, the
//! usage line, exit status 2.

use std::path::PathBuf;

use clap::Parser;

/// What `sead --help` and the man page say after the options.
// (Paragraphs without hanging indents: the man page fills each one.)
const AFTER_HELP: &str = "\
Exit status 0: stopped by SIGTERM or SIGINT after its shutdown sequence (zero force, drives
disabled, NMT stop); with --check, the robot file would run.

Exit status 1: a start-up step failed (a CAN interface that cannot be opened, the IPC,
memory locking with --require-rt).

Exit status 2: bad arguments, or a robot file (or drive profile) that is refused, every
error with file, line, field and what would be right.

Environment: SEA_IPC_ROOT (the directory of every IPC file; the unit sets /run/sea) and
SEA_IPC_PREFIX. Files: /etc/sead/sead.toml (sead.service), /etc/sead/<name>.toml
(sead@<name>.service).";

/// sead — the real-time daemon that runs the force-control loops of series elastic
/// actuators over SocketCAN (CANopen CiA 402 drives) and serves setpoints and telemetry to
/// client controllers through iceoryx2 shared memory.
///
/// Start-up: the robot file is validated (exit 2 with every error), memory is locked, the
/// buses are opened (SocketCAN, or with --sim in-process buses with emulated drives) and the
/// RT thread runs the loop at the file's rate with SCHED_FIFO. Without the privileges for
/// real time it warns and continues (the degraded flags show in `sea status`); --require-rt
/// makes that fatal. On SIGTERM or SIGINT every actuator goes to zero force and is disabled,
/// and sead exits 0. Clients (`sea`, libseaclient, the Python package) connect through the
/// services under sea/<instance>/.
#[derive(Debug, Clone, Parser)]
#[command(name = "sead", version, about, long_about, after_help = AFTER_HELP)]
// A flag given twice takes its last value, as sead's command line always did.
#[command(args_override_self = true)]
#[command(override_usage = "\
sead --config <ROBOT.toml> [--require-rt] [--lockstep] [--record <FILE.mcap>]
       sead --sim [--config <ROBOT.toml>] [--require-rt] [--lockstep] [--record <FILE.mcap>]
       sead --check --config <ROBOT.toml>")]
pub struct Cli {
    /// The robot file (TOML, SI units): buses, drives, springs, gains, rates.
    ///
    /// Required unless --sim, which runs the example robot of the source tree
    /// (examples/sim-robot.toml) without it.
    #[arg(long, value_name = "ROBOT.toml", required_unless_present = "sim")]
    pub config: Option<String>,
    /// Run on simulated drives: the robot's actuators as emulated CiA 402 drives on
    /// in-process buses, stepped by the RT thread. No CAN, no privileges.
    #[arg(long)]
    pub sim: bool,
    /// Validate the robot file as start-up would (the loops' stability included), print
    /// what would run and exit: 0 if it would start, 2 with the errors if not.
    ///
    /// Nothing is opened, locked or started, so it needs no privileges: run it after
    /// editing the file and before restarting the service.
    #[arg(long)]
    pub check: bool,
    /// Fail (exit 1) instead of warning when a real-time bring-up step (locked memory,
    /// SCHED_FIFO, CPU affinity) fails.
    #[arg(long)]
    pub require_rt: bool,
    /// Lockstep pacing whatever the file's rt.pacing says: each cycle starts when the
    /// previous one completed, not at a deadline of the clock (deterministic with emulated
    /// drives; for tests).
    #[arg(long)]
    pub lockstep: bool,
    /// Record every cycle's telemetry to this MCAP file, from the RT thread.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;
    use clap::error::ErrorKind;

    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("sead").chain(args.iter().copied()))
    }

    #[test]
    fn the_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn every_flag_parses() {
        let a = parse(&[
            "--config",
            "r.toml",
            "--check",
            "--require-rt",
            "--lockstep",
            "--record",
            "out.mcap",
        ])
        .unwrap();
        assert_eq!(a.config.as_deref(), Some("r.toml"));
        assert!(a.check && a.require_rt && a.lockstep && !a.sim);
        assert_eq!(a.record, Some(PathBuf::from("out.mcap")));
        let a = parse(&["--sim"]).unwrap();
        assert!(a.sim && a.config.is_none());
        // The last of a repeated flag wins.
        let a = parse(&["--config", "a.toml", "--config", "b.toml"]).unwrap();
        assert_eq!(a.config.as_deref(), Some("b.toml"));
    }

    #[test]
    fn bad_arguments_are_usage_errors_that_say_what_is_wrong() {
        let e = parse(&[]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::MissingRequiredArgument);
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("--config <ROBOT.toml>"), "{e}");
        let e = parse(&["--check"]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::MissingRequiredArgument);
        let e = parse(&["--sim", "--frobnicate"]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnknownArgument);
        assert!(e.to_string().contains("'--frobnicate'"), "{e}");
        let e = parse(&["--config"]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidValue);
        assert_eq!(e.exit_code(), 2);
        // --help is not an error: stdout, exit 0.
        let e = parse(&["--help"]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::DisplayHelp);
        assert_eq!(e.exit_code(), 0);
    }
}
