//! `sea top [--interval S] [--count N] [--json]`: a live view of the daemon (the content of
//! `sea status`) redrawn about 10 times a second until `q`, Ctrl-C or SIGTERM, or `--count`
//! frames (for tests and scripts). On a terminal it reads keys without Enter (non-canonical
//! mode, restored on exit); `--json` prints one status object per line instead of drawing.

use std::io::{IsTerminal, Read, Write};
use std::os::fd::AsFd;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{self, LocalFlags, SetArg, Termios};

use super::common::{CliError, InstanceArgs, StopSignal, finish};
use super::status::{next_frame, status_json, status_text};
use crate::validate;

/// Arguments of `sea top`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The instance.
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// Redraw period, s.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 0.1,
        allow_negative_numbers = true
    )]
    pub interval: f64,
    /// Stop after this many frames (default: until q or Ctrl-C).
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// One JSON status object per line (as `sea status --json`) instead of a drawn view.
    #[arg(long)]
    pub json: bool,
}

/// Stdin in non-canonical mode without echo while it lives (only when stdin is a terminal).
struct RawStdin {
    saved: Option<Termios>,
}

impl RawStdin {
    fn new() -> Self {
        let stdin = std::io::stdin();
        let fd = stdin.as_fd();
        if !stdin.is_terminal() {
            return Self { saved: None };
        }
        let Ok(saved) = termios::tcgetattr(fd) else {
            return Self { saved: None };
        };
        let mut raw = saved.clone();
        raw.local_flags
            .remove(LocalFlags::ICANON | LocalFlags::ECHO);
        if termios::tcsetattr(fd, SetArg::TCSANOW, &raw).is_err() {
            return Self { saved: None };
        }
        Self { saved: Some(saved) }
    }

    /// Whether `q` was typed, waiting up to `timeout` for a key (just sleeps the timeout
    /// when stdin is not a terminal: there are no keys to read then).
    fn quit_within(&self, timeout: Duration) -> bool {
        if self.saved.is_none() {
            std::thread::sleep(timeout);
            return false;
        }
        let stdin = std::io::stdin();
        let mut fds = [PollFd::new(stdin.as_fd(), PollFlags::POLLIN)];
        let ms = PollTimeout::try_from(timeout).unwrap_or(PollTimeout::MAX);
        match poll(&mut fds, ms) {
            Ok(n) if n > 0 => {
                let mut buf = [0u8; 16];
                match stdin.lock().read(&mut buf) {
                    Ok(0) => true, // EOF: nobody can type q any more.
                    Ok(n) => buf[..n].iter().any(|&b| b == b'q' || b == b'Q'),
                    Err(_) => false,
                }
            }
            _ => false,
        }
    }
}

impl Drop for RawStdin {
    fn drop(&mut self) {
        if let Some(saved) = &self.saved {
            let _ = termios::tcsetattr(std::io::stdin().as_fd(), SetArg::TCSANOW, saved);
        }
    }
}

fn top(args: &Args) -> Result<(), CliError> {
    let stop = StopSignal::install()?;
    let interval = validate::duration("--interval", args.interval, 0.0, 3600.0)?;
    if interval.is_zero() {
        return Err(CliError::Failed("--interval must be > 0 s".into()));
    }
    let mut client = args.instance.connect()?;
    let keys = (!args.json).then(RawStdin::new);
    let mut drawn = 0u64;
    let mut info_at = Instant::now();
    client.refresh_info()?;
    let mut out = std::io::stdout();
    while !stop.raised() && args.count.is_none_or(|n| drawn < n) {
        let started = Instant::now();
        // Owners and degraded flags change rarely: ask once a second.
        if info_at.elapsed() >= Duration::from_secs(1) {
            client.refresh_info()?;
            info_at = Instant::now();
        }
        let frame = next_frame(&mut client)?;
        let info = *client.info();
        let written = if args.json {
            writeln!(out, "{}", status_json(&info, &frame))
        } else {
            write!(
                out,
                "\x1b[H\x1b[2J{}\n(q or Ctrl-C to quit; refreshed every {:.0} ms)\n",
                status_text(&info, &frame),
                interval.as_secs_f64() * 1e3
            )
        };
        match written.and_then(|()| out.flush()) {
            Ok(()) => {}
            // The reader went away (`sea top | head`): like q.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => break,
            Err(e) => return Err(CliError::Failed(format!("cannot write to stdout: {e}"))),
        }
        drawn += 1;
        if args.count.is_some_and(|n| drawn >= n) {
            break;
        }
        let rest = interval.saturating_sub(started.elapsed());
        let quit = match &keys {
            Some(k) => k.quit_within(rest),
            None => {
                std::thread::sleep(rest);
                false
            }
        };
        if quit {
            break;
        }
    }
    Ok(())
}

/// Runs `sea top`.
pub fn run(args: &Args) -> ExitCode {
    finish(top(args), args.json)
}
