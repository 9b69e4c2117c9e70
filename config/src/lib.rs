//! # sea-config
//!
//! **Responsibility:** reading the one file that describes a robot (instance, real-time
//! settings, buses, actuators with their physical parameters, limits and control laws) into
//! typed values in SI units, with errors that name the file, line, field, what is wrong and
//! what would be valid. The daemon, the emulator and the design tool all read this format,
//! so it lives in its own crate.
//!
//! **Allowed dependencies:** `toml`; `sea-model` (the design conversions of [`to_model`]),
//! `sea-protocol` (the actuator cap), `libc` (the flags of the bounded file read).
//!
//! Two stages, like ripgrep's `lowargs` → `hiargs`:
//! 1. *low* (`reader`, `raw`): the TOML document with a span for every key and value
//!    (`toml::de::DeTable`), read into raw structs whose values are type-checked but not
//!    validated; unknown keys are reported with a did-you-mean suggestion; where every field
//!    was written goes into a source map (field path → line/column);
//! 2. *high* (`validate`): ranges, required fields, the one-of rules (spring form, the kind's
//!    parameter section, gains or design targets) and the cross-references (bus names →
//!    [`BusIndex`], unique names and node ids, law ↔ kind) checked into [`RobotConfig`].
//!
//! Every error of a file is collected ([`ConfigErrors`]), each as
//! `file:line:column: field.path: what is wrong, what would be valid`. The validated config
//! keeps the source map, so checks made later elsewhere (the daemon's bus-load budget, the
//! model's stability check on gains) report against the same file and line with
//! [`RobotConfig::error_at`].
//!
//! ```
//! let config = sea_config::RobotConfig::parse(
//!     r#"
//! [instance]
//! name = "demo"
//! [rt]
//! rate_hz = 1000.0
//! [[bus]]
//! name = "leg"
//! interface = "can0"
//! [[actuator]]
//! name = "knee"
//! bus = "leg"
//! node_id = 1
//! kind = "velocity_source"
//! spring = { stiffness = 50000.0 }
//! velocity_source = { motor_gain = 1.0, force_limit = 500.0, velocity_limit = 0.2 }
//! limits = { force = 500.0, deflection = 0.012 }
//! control = { law = "p", kp = 0.0025 }
//! "#,
//!     "robot.toml",
//! )
//! .unwrap();
//! assert_eq!(config.actuators()[0].node_id, 1);
//! // A later check (here: a made-up one) reports against the same file and line.
//! let error = config.error_at("actuator[0].control.kp", "too large for the bus budget");
//! assert_eq!(
//!     error.to_string(),
//!     "robot.toml:17:29: actuator[0].control.kp: too large for the bus budget"
//! );
//! ```

pub mod eds;
mod error;
mod file;
pub mod profile;
mod raw;
mod reader;
mod source;
mod suggest;
pub mod to_model;
mod types;
mod validate;

use std::path::Path;

pub use error::{ConfigError, ConfigErrors, Location, MAX_ERRORS};
pub use file::MAX_FILE_BYTES;
pub use types::*;

/// Actuators one robot file describes at most: what one daemon serves (the width of the
/// shared-memory contract, [`sea_protocol::shm::MAX_ACTUATORS`]). Reading stops there, with
/// one error saying how many more the file has.
pub const MAX_ACTUATORS: usize = sea_protocol::shm::MAX_ACTUATORS;

/// Buses one robot file describes at most: as many as actuators (a bus serves at least one
/// to be of use). Reading stops there too.
pub const MAX_BUSES: usize = MAX_ACTUATORS;

use source::SourceMap;

/// A validated robot description: immutable, SI units, cross-references resolved.
///
/// Built only by [`RobotConfig::parse`] or [`RobotConfig::from_file`]; read through its
/// accessors.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    instance: Instance,
    rt: RtConfig,
    buses: Vec<Bus>,
    actuators: Vec<Actuator>,
    source: SourceMap,
}

impl RobotConfig {
    fn new(
        instance: Instance,
        rt: RtConfig,
        buses: Vec<Bus>,
        actuators: Vec<Actuator>,
        source: SourceMap,
    ) -> Self {
        Self {
            instance,
            rt,
            buses,
            actuators,
            source,
        }
    }

    /// Reads and validates the robot file at `path`; errors name the file as `path` shows.
    ///
    /// Only a regular file of at most [`MAX_FILE_BYTES`] is read; a FIFO, a device or a
    /// directory is refused without waiting and without reading it.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigErrors> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let source = file::read(path, &file)?;
        Self::parse(&source, &file)
    }

    /// Parses and validates `source`; `file` is the name errors will show.
    ///
    /// Returns every problem found: all syntax errors if the TOML is malformed, otherwise
    /// all unknown keys, type errors, missing fields, range and consistency violations; at
    /// most [`MAX_ERRORS`] of them, then one saying how many more. A source longer than
    /// [`MAX_FILE_BYTES`] is refused unread; actuators past [`MAX_ACTUATORS`] and buses past
    /// [`MAX_BUSES`] are not read (one error says how many there are).
    pub fn parse(source: &str, file: &str) -> Result<Self, ConfigErrors> {
        let (raw, map, mut errors) = reader::read_document(source, file, raw::read_robot)?;
        match validate::validate(raw, map) {
            Ok(config) if errors.is_empty() => Ok(config),
            Ok(_) => Err(ConfigErrors::collected(errors, file)),
            Err(more) => {
                errors.extend(more);
                Err(ConfigErrors::collected(errors, file))
            }
        }
    }

    /// The file name given when the config was read.
    pub fn file(&self) -> &str {
        self.source.file()
    }

    /// The instance section.
    pub fn instance(&self) -> &Instance {
        &self.instance
    }

    /// The real-time section.
    pub fn rt(&self) -> &RtConfig {
        &self.rt
    }

    /// The buses, in file order; [`BusIndex`] indexes this slice.
    pub fn buses(&self) -> &[Bus] {
        &self.buses
    }

    /// The bus an index refers to.
    pub fn bus(&self, index: BusIndex) -> Option<&Bus> {
        self.buses.get(index.0)
    }

    /// The actuators, in file order (index `i` is `actuator[i]` in field paths).
    pub fn actuators(&self) -> &[Actuator] {
        &self.actuators
    }

    /// The actuator called `name`, with its index.
    pub fn actuator(&self, name: &str) -> Option<(usize, &Actuator)> {
        self.actuators
            .iter()
            .enumerate()
            .find(|(_, a)| a.name == name)
    }

    /// Where the field `path` (e.g. `actuator[0].control.kp`, `bus[1]`,
    /// `actuator[0].spring.curve[2]`) was written, if it was; fields that took their
    /// default have no location.
    pub fn locate(&self, path: &str) -> Option<Location> {
        self.source.locate(path)
    }

    /// An error about the field `path` in this config's file, located at the field or, if
    /// it took its default, at its nearest enclosing table; for validators outside this
    /// crate. `message` says what is wrong and what would be valid.
    pub fn error_at(&self, path: &str, message: impl Into<String>) -> ConfigError {
        self.source.error(path, message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn messages(source: &str) -> Vec<String> {
        match RobotConfig::parse(source, "r.toml") {
            Ok(_) => panic!("expected errors"),
            Err(e) => e.into_iter().map(|e| e.to_string()).collect(),
        }
    }

    #[test]
    fn an_empty_file_names_every_missing_table() {
        assert_eq!(
            messages(""),
            [
                "r.toml:1:1: instance: missing; add an [instance] table with name = \"…\"",
                "r.toml:1:1: rt: missing; add an [rt] table with rate_hz = …",
                "r.toml:1:1: bus: missing; add at least one [[bus]] with name and interface",
                "r.toml:1:1: actuator: missing; add at least one [[actuator]]",
            ]
        );
    }

    #[test]
    fn errors_come_in_file_order() {
        let got = messages("[rt]\nrate_hz = 5.0\n[instance]\nname = \"X\"\n");
        let lines: Vec<&str> = got.iter().map(|m| &m[..9]).collect();
        assert_eq!(lines, ["r.toml:1:", "r.toml:1:", "r.toml:2:", "r.toml:4:"]);
    }

    #[test]
    fn unreadable_file_is_an_error_not_a_panic() {
        let e = RobotConfig::from_file("/nonexistent/robot.toml").unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("/nonexistent/robot.toml: cannot read it: "),
            "{text}"
        );
    }

    #[test]
    fn external_validators_report_against_the_file() {
        let source = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/minimal.toml"
        ))
        .unwrap();
        let config = RobotConfig::parse(&source, "examples/minimal.toml").unwrap();
        let (index, joint) = config.actuator("joint").unwrap();
        assert_eq!((index, joint.node_id), (0, 1));
        let at = config.locate("bus[0].interface").unwrap();
        let line = source.lines().nth(at.line as usize - 1).unwrap();
        assert_eq!(line, "interface = \"can0\"");
        let e = config.error_at(
            "bus[0]",
            "3 actuators at 1000 Hz exceed classic CAN at 1 Mbit/s",
        );
        assert_eq!(e.location(), config.locate("bus[0]"));
        assert_eq!(e.path(), "bus[0]");
        assert!(e.to_string().starts_with("examples/minimal.toml:"));
    }
}
