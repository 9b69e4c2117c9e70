//! # sead
//!
//! **Responsibility:** the composition root of the daemon: configuration → validated RT
//! configuration, RT bring-up, the RT loop (`rt/`), and the non-RT threads (IPC control,
//! recorder, systemd notification).
//!
//! **Allowed dependencies:** `sea-protocol`, `sea-control`, `sea-bus`, `sea-config`,
//! `sea-sim` (for `--sim`), `sea-ipc`, `iceoryx2`, `mcap`, `thread-priority`, `nix`, `tracing`.

pub mod budget;
pub mod ipc;
pub mod os;
pub mod ports;
pub mod record;
pub mod rt;
pub mod rtconfig;
pub mod sim_mode;
