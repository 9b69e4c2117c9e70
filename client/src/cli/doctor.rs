//! `sea doctor [--config ROBOT.toml] [--user NAME] [--unit NAME] [--json]`: whether this
//! host can run the hard-real-time loop the robot file asks for — kernel preemption, the RT
//! CPU's isolation and frequency governor, the service user's RLIMIT_RTPRIO and
//! RLIMIT_MEMLOCK, each bus's CAN interface (present, CAN, up, bit rates, restart-ms,
//! transmit queue) and the iceoryx2 root — one line per finding with what to do
//! ([`crate::doctor`]), then a summary.
//!
//! Exit status: 0 when no check fails (warnings allowed), 1 when any fails, 2 for a robot
//! file that does not validate or bad arguments.
//!
//! `--root DIR` (hidden; for the tests) reads the host from a fake tree under DIR instead
//! of `/`: every file below DIR as if at `/`, and iproute2's JSON for interface IF from
//! `DIR/ip-details/IF.json`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use sea_config::RobotConfig;
use serde_json::{Value, json};

use super::common::{EXIT_FAILED, EXIT_OK, EXIT_USAGE, print_json};
use crate::doctor::{self, Finding, Host, Verdict, Wants};

/// Arguments of `sea doctor`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Exit codes: 0 fit (no check fails; warnings allowed), 1 a check fails, \
                        2 the robot file does not validate or bad arguments."
)]
pub struct Args {
    /// The robot file (the daemon's).
    #[arg(long, value_name = "FILE", default_value = "/etc/sead/sead.toml")]
    pub config: PathBuf,
    /// The user the service runs as.
    #[arg(long, value_name = "NAME", default_value = "sead")]
    pub user: String,
    /// The systemd unit that runs the daemon (e.g. sead@left.service for an instance).
    #[arg(long, value_name = "NAME", default_value = "sead.service")]
    pub unit: String,
    /// Print one JSON object (the findings and the summary) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Read the host under this directory instead of / (tests: a fake tree).
    #[arg(long, value_name = "DIR", default_value = "/", hide = true)]
    pub root: PathBuf,
}

/// A finding as one line: verdict, check, subject, what was found, what to do.
pub fn finding_line(f: &Finding) -> String {
    let subject = if f.subject.is_empty() {
        String::new()
    } else {
        format!(" {}", f.subject)
    };
    let fix = if f.fix.is_empty() {
        String::new()
    } else {
        format!(" -> {}", f.fix)
    };
    format!(
        "{:<4}  {}{subject}: {}{fix}",
        f.verdict.name().to_uppercase(),
        f.check,
        f.found
    )
}

/// The findings and their summary as JSON.
pub fn report_json(config: &str, findings: &[Finding]) -> Value {
    let (ok, warn, fail) = doctor::tally(findings);
    json!({
        "config": config,
        "findings": findings.iter().map(|f| json!({
            "check": f.check,
            "subject": f.subject,
            "verdict": f.verdict.name(),
            "found": f.found,
            "fix": f.fix,
        })).collect::<Vec<_>>(),
        "summary": { "ok": ok, "warn": warn, "fail": fail },
        "fit": fail == 0,
    })
}

/// The summary line.
pub fn summary_line(findings: &[Finding]) -> String {
    let (ok, warn, fail) = doctor::tally(findings);
    let verdict = if fail == 0 {
        "this host can run the loop as the file asks"
    } else {
        "this host cannot run the loop as the file asks"
    };
    format!("sea doctor: {ok} ok, {warn} warn, {fail} fail: {verdict}")
}

/// Runs `sea doctor`.
pub fn run(args: &Args) -> ExitCode {
    let config = match RobotConfig::from_file(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sea doctor: the robot file does not validate:\n{e}");
            if args.json {
                let error = json!({ "error": {
                    "kind": "invalid_config",
                    "message": e.to_string(),
                    "exit_code": EXIT_USAGE,
                }});
                let _ = print_json(&error);
            }
            return ExitCode::from(EXIT_USAGE);
        }
    };
    let wants = Wants::from_config(&config, &args.user, &args.unit);
    let findings = doctor::inspect(&Host::new(&args.root), &wants);
    let name = args.config.display().to_string();
    let printed = if args.json {
        print_json(&report_json(&name, &findings)).is_ok()
    } else {
        let mut out = std::io::stdout().lock();
        let mut text = format!(
            "sea doctor: this host against {name} (instance {}, {} bus(es)), service {} as user {}\n",
            config.instance().name,
            wants.buses.len(),
            wants.unit,
            wants.user
        );
        for f in &findings {
            text.push_str(&finding_line(f));
            text.push('\n');
        }
        text.push_str(&summary_line(&findings));
        text.push('\n');
        out.write_all(text.as_bytes())
            .and_then(|()| out.flush())
            .is_ok()
    };
    if !printed {
        eprintln!("sea doctor: cannot write to stdout");
        return ExitCode::from(EXIT_FAILED);
    }
    if findings.iter().any(|f| f.verdict == Verdict::Fail) {
        ExitCode::from(EXIT_FAILED)
    } else {
        ExitCode::from(EXIT_OK)
    }
}
