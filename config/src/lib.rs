//! # sea-config
//!
//! **Responsibility:** reading the one file that describes a robot (instance, real-time
//! settings, buses, actuators with their physical parameters, limits and control laws) into
//! typed values in SI units, with errors that name the file, line, field, what is wrong and
//! what would be valid. The daemon, the emulator and the design tool all read this format,
//! so it lives in its own crate.
//!
//! **Allowed dependencies:** `serde`, `toml`.
