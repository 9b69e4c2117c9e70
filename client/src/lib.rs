//! # sea-client
//!
//! **Responsibility:** what higher-level controllers link to talk to sead (claim, setpoints,
//! telemetry, control requests over iceoryx2) and the `sea` command-line tool built on it
//! (status, top, set, sweep, step, record, design, sim, doctor).
//!
//! **Allowed dependencies:** `sea-protocol`, `sea-ipc`, `sea-model`, `sea-config`,
//! `sea-plot`, `iceoryx2`, `mcap`.

pub mod cli;
pub mod connection;
pub mod design;
pub mod doctor;
pub mod sweep;
pub mod validate;

pub use connection::{
    Client, ClientError, ConnectError, ConnectOptions, DaemonLiveness, Telemetry,
};
