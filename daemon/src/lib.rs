//! # sead
//!
//! **Responsibility:** the composition root of the daemon: configuration → validated RT
//! configuration, RT bring-up, the RT loop (`rt/`), and the non-RT threads (IPC control,
//! recorder, systemd notification).
//!
//! **Allowed dependencies:** `sea-protocol`, `sea-control`, `sea-bus`, `sea-config`,
//! `sea-sim` (for `--sim`), `sea-ipc`, `sea-record`, `sea-model`, `iceoryx2`, `thread-priority`,
//! `nix`, `tracing` (with `tracing-subscriber` and `tracing-journald`), `clap` (the command
//! line, `cli`).

/// Writes one status line to stderr, best effort: a closed stderr (the reader of a pipe gone,
/// as in `sead --sim 2>&1 | head`, or a log collector restarted) must not stop a daemon that
/// runs actuators, which `eprintln!` would do by panicking. Off the RT thread only (it locks
/// stderr and makes a syscall).
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($arg)*);
    }};
}

pub mod budget;
pub mod cli;
pub mod ipc;
pub mod log;
pub mod os;
pub mod ports;
pub mod record;
pub mod rt;
pub mod rtconfig;
pub mod sim_mode;
