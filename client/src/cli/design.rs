//! `sea design FILE [--actuator NAME] [--out DIR] [--json] [--freq HZ ...]`: the design
//! report of every actuator of a robot file (or the one named), its plots, and `--json`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::design::{self, JsonOutput, Options, plots, text};

/// Arguments of `sea design`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The robot file (TOML) with the actuators to design.
    pub file: PathBuf,
    /// Design only the actuator of this name.
    #[arg(long, value_name = "NAME")]
    pub actuator: Option<String>,
    /// Directory for the plots; each actuator's go into DIR/<actuator>/.
    #[arg(long, value_name = "DIR", default_value = "results/design")]
    pub out: PathBuf,
    /// Print the report as JSON (SI units, stable field names) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Frequency (Hz) at which to report the output impedance and the envelope; repeat it or
    /// give several (default: the file's analysis.impedance_frequencies_hz).
    #[arg(long = "freq", value_name = "HZ", num_args = 1.., allow_negative_numbers = true)]
    pub freq: Vec<f64>,
}

/// Runs `sea design`.
pub fn run(args: &Args) -> ExitCode {
    let options = Options {
        actuator: args.actuator.clone(),
        frequencies_hz: args.freq.clone(),
    };
    let mut designs = match design::design_file(&args.file, &options) {
        Ok(d) => d,
        Err(errors) => {
            for e in errors.errors() {
                eprintln!("error: {e}");
            }
            return ExitCode::FAILURE;
        }
    };
    for d in &mut designs {
        let dir = args.out.join(&d.report.actuator);
        match plots::write(&d.report, &d.curves, &dir) {
            Ok(files) => {
                d.report.plots = files.iter().map(|p| p.display().to_string()).collect();
            }
            Err(e) => {
                eprintln!("error: cannot write the plots into {}: {e}", dir.display());
                return ExitCode::FAILURE;
            }
        }
    }
    let mut out = std::io::stdout().lock();
    let written = if args.json {
        let doc = JsonOutput {
            file: designs.first().map_or("", |d| d.report.file.as_str()),
            actuators: designs.iter().map(|d| &d.report).collect(),
        };
        match serde_json::to_string_pretty(&doc) {
            Ok(s) => writeln!(out, "{s}"),
            Err(e) => {
                eprintln!("error: cannot write the JSON report: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        let texts: Vec<String> = designs.iter().map(|d| text::render(&d.report)).collect();
        writeln!(out, "{}", texts.join("\n"))
    };
    match written.and_then(|()| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot write the report: {e}");
            ExitCode::FAILURE
        }
    }
}
