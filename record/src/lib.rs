//! sea-record: MCAP recording of sead's per-cycle telemetry, and reading it back.
//!
//! One responsibility: turn [`TelemetryFrame`]s (and the daemon's [`DaemonInfo`]) into MCAP
//! files that Foxglove Studio opens without plugins, and decode such files back into the same
//! values. Where the frames come from (an iceoryx2 subscriber in `sea record`, or a recorder
//! thread of the daemon) is the caller's business; the [`Recorder`] does blocking file I/O and
//! must never run on the RT thread.
//!
//! Channels (see README.md): `/sea/telemetry`, ros2msg `sea_msgs/msg/Telemetry` in CDR, one
//! message per cycle with the configured actuators only ([`cdr`]); `/sea/info`, JSON with a
//! JSON Schema, the static description at the start of every file and on change ([`info`]);
//! `/sea/log`, `foxglove.Log` in JSON, the daemon's log lines ([`log`]).
//! zstd chunks, finished at least every [`RecorderConfig::flush_interval_ns`] or
//! [`RecorderConfig::flush_frames`] so a crash loses at most one chunk; rotation into
//! numbered files by size or time ([`Rotation`]).
//!
//! [`RecorderThread`] runs a recorder on its own thread behind a pool of frame buffers, so the
//! receiving side only copies each frame.
//!
//! Allowed dependencies: `sea-protocol` (the input types) and `mcap` (the container; zstd
//! through its feature). Nothing else.
//!
//! [`TelemetryFrame`]: sea_protocol::shm::telemetry::TelemetryFrame
//! [`DaemonInfo`]: sea_protocol::shm::control::DaemonInfo

pub mod cdr;
pub mod info;
pub mod log;
mod read;
mod spool;
mod thread;
mod writer;

pub use log::{LOG_TOPIC, LogLevel, LogRecord, LogValue};
pub use read::{ReadError, ReadSummary, Recorded, read_back, read_file};
pub use spool::FileLeft;
pub use thread::{LogSender, RecorderThread};
pub use writer::{
    INFO_TOPIC, RecordError, Recorder, RecorderConfig, RecordingSummary, Rotation, TELEMETRY_TOPIC,
    numbered_path,
};
