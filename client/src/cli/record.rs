//! `sea record OUT.mcap [--duration S] [--rotate-mb MB] [--rotate-s S] [--json]`: a
//! telemetry subscriber of its own writing every frame it receives to MCAP with `sea-record`
//! (channels and Foxglove plot paths: see record/README.md), until Ctrl-C / SIGTERM or
//! `--duration`.
//!
//! Telemetry has history 1: a frame not read before the next one is published is gone. The
//! recorder wakes on the cycle event and writes on a thread of its own
//! ([`RecorderThread`]), so it keeps up at 1 kHz on an idle machine; the cycles it missed
//! (gaps in the frames' cycle numbers) and the frames its writer had no buffer for are
//! counted and reported, never hidden.
//!
//! A write that fails (a full disk: ENOSPC; EIO; a file size limit: EFBIG, with SIGXFSZ
//! ignored) ends the command at once with exit status 1 and a message naming the file, the
//! error and the frames on disk; the file is left a valid MCAP file up to its last complete
//! chunk (see `sea_record::FileLeft`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use sea_record::{RecordError, Recorder, RecorderConfig, RecorderThread, Rotation};
use serde_json::json;

use super::common::{CliError, InstanceArgs, StopSignal, finish, monotonic_ns, print_json};
use super::set::duration_arg;
use crate::ClientError;

/// Arguments of `sea record`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The instance.
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// The MCAP file (with rotation: the base of the numbered files OUT-0000.mcap, ...).
    pub out: PathBuf,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Start a new file once one holds this many megabytes (10⁶ bytes).
    #[arg(long, value_name = "MB")]
    pub rotate_mb: Option<u64>,
    /// Start a new file every this many seconds of telemetry.
    #[arg(long, value_name = "SECONDS")]
    pub rotate_s: Option<f64>,
    /// Print a JSON summary at the end instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Frame buffers of the writer thread: at 1 kHz, 1 s of stall (8.3 MB).
const WRITER_BUFFERS: usize = 1000;

/// Makes a write past the file size limit (RLIMIT_FSIZE, `ulimit -f`) fail with EFBIG, which
/// stops the recording with a message, instead of killing `sea` with SIGXFSZ.
fn ignore_file_size_signal() -> Result<(), CliError> {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: SIG_IGN installs no handler code; `sea` sets no other disposition for SIGXFSZ.
    unsafe { signal(Signal::SIGXFSZ, SigHandler::SigIgn) }
        .map(|_| ())
        .map_err(|e| CliError::Failed(format!("cannot ignore SIGXFSZ: {e}")))
}

fn record(args: &Args) -> Result<(), CliError> {
    let stop = StopSignal::install()?;
    ignore_file_size_signal()?;
    let duration = duration_arg("--duration", args.duration)?;
    let rotate = duration_arg("--rotate-s", args.rotate_s)?;
    let mut client = args.instance.connect()?;
    let mut config = RecorderConfig::new(&args.out);
    config.rotation = Rotation {
        max_bytes: args.rotate_mb.map(|mb| mb.saturating_mul(1_000_000)),
        max_duration_ns: rotate.map(|d| d.as_nanos().min(u128::from(u64::MAX)) as u64),
    };
    let info = *client.refresh_info()?;
    let recorder = Recorder::create(config, &info, monotonic_ns())
        .map_err(|e| CliError::Failed(format!("cannot create {}: {e}", args.out.display())))?;
    let mut writer = RecorderThread::spawn(recorder, WRITER_BUFFERS)
        .map_err(|e| CliError::Failed(format!("cannot start the writer thread: {e}")))?;
    if !args.json {
        eprintln!(
            "sea: recording {:?} to {} (Ctrl-C to stop)",
            client.instance(),
            args.out.display()
        );
    }
    let start = Instant::now();
    let mut received = 0u64;
    let mut missed = 0u64;
    let mut first: Option<u64> = None;
    let mut last: Option<u64> = None;
    let mut restarts = 0u64;
    let outcome = loop {
        // A write failed: finish() below returns why.
        if writer.stopped() || stop.raised() || duration.is_some_and(|d| start.elapsed() >= d) {
            break Ok(());
        }
        if let Err(e) = client.wait_cycle(Duration::from_millis(100)) {
            break Err(CliError::from(e));
        }
        match client.telemetry() {
            Ok(Some(t)) => {
                if let Some(prev) = last {
                    missed += t.sequence.saturating_sub(prev + 1);
                }
                first.get_or_insert(t.sequence);
                last = Some(t.sequence);
                received += 1;
                writer.push(&t);
            }
            Ok(None) => {}
            // A new daemon run: keep recording it (its description goes into the file).
            Err(ClientError::DaemonRestarted { .. }) => {
                restarts += 1;
                last = None;
                writer.set_info(client.info(), monotonic_ns());
            }
            Err(e) => break Err(e.into()),
        }
    };
    let dropped = writer.dropped();
    let summary = writer.finish().map_err(|e| {
        CliError::Failed(match e {
            // Names the file already.
            RecordError::Stopped { .. } => e.to_string(),
            _ => format!("recording to {}: {e}", args.out.display()),
        })
    })?;
    outcome?;
    let files: Vec<String> = summary
        .files
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    if args.json {
        print_json(&json!({
            "files": files,
            "frames_written": summary.frames,
            "frames_received": received,
            "missed_cycles": missed,
            "dropped_by_writer": dropped,
            "first_cycle": first,
            "last_cycle": last,
            "chunks": summary.chunks,
            "daemon_restarts": restarts,
            "duration_s": start.elapsed().as_secs_f64(),
        }))
    } else {
        println!(
            "{} frames written to {} ({} chunks); missed {} cycles (telemetry keeps 1 frame), writer dropped {}{}",
            summary.frames,
            files.join(", "),
            summary.chunks,
            missed,
            dropped,
            if restarts > 0 {
                format!("; the daemon restarted {restarts} times")
            } else {
                String::new()
            }
        );
        Ok(())
    }
}

/// Runs `sea record`.
pub fn run(args: &Args) -> ExitCode {
    finish(record(args), args.json)
}
