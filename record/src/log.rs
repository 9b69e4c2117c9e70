//! The `/sea/log` channel: the daemon's log lines (faults, state changes, overruns, refused
//! setpoints, …) as `foxglove.Log` messages in JSON, which Foxglove's Log panel shows.
//!
//! The schema is Foxglove's `foxglove.Log` (fields `timestamp` {sec, nsec}, `level`
//! (`foxglove.LogLevel`: 0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal),
//! `message`, `name`, `file`, `line`), written here as its JSON Schema, the encoding
//! Foxglove documents for JSON channels. Besides those fields each message carries the
//! event's own (`actuator`, `node`, `fault`, `bus`, …) in an object `fields`, which the Log
//! panel ignores and a script can read.

use core::fmt::Write as _;

use crate::info::string_json;

/// The topic of the log channel.
pub const LOG_TOPIC: &str = "/sea/log";

/// The schema name of [`LOG_TOPIC`] (Foxglove's, so its Log panel picks the channel up).
pub const LOG_SCHEMA_NAME: &str = "foxglove.Log";

/// The JSON Schema of [`LOG_SCHEMA_NAME`] (Foxglove's `foxglove.Log`, plus `fields`).
pub const LOG_SCHEMA: &str = r#"{
  "title": "foxglove.Log",
  "description": "A log message",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "title": "time",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "description": "Timestamp of log message"
    },
    "level": {
      "title": "foxglove.LogLevel",
      "description": "Log level",
      "oneOf": [
        { "title": "UNKNOWN", "const": 0 },
        { "title": "DEBUG", "const": 1 },
        { "title": "INFO", "const": 2 },
        { "title": "WARNING", "const": 3 },
        { "title": "ERROR", "const": 4 },
        { "title": "FATAL", "const": 5 }
      ]
    },
    "message": { "type": "string", "description": "Log message" },
    "name": { "type": "string", "description": "Process or node name" },
    "file": { "type": "string", "description": "Filename" },
    "line": { "type": "integer", "minimum": 0, "description": "Line number in the file" },
    "fields": {
      "type": "object",
      "description": "sead: the event's structured fields (actuator, node, fault, bus, ...)",
      "additionalProperties": { "type": ["string", "number", "boolean"] }
    }
  }
}"#;

/// `foxglove.LogLevel`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogLevel {
    /// 1.
    Debug = 1,
    /// 2.
    Info = 2,
    /// 3.
    Warning = 3,
    /// 4.
    Error = 4,
    /// 5.
    Fatal = 5,
}

/// A structured field's value, typed as it was logged.
#[derive(Clone, Debug, PartialEq)]
pub enum LogValue {
    /// Text (also what was logged with `Debug` formatting).
    Text(String),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer.
    Uint(u64),
    /// A float (NaN and ±∞ are written as the strings "NaN", "inf", "-inf").
    Float(f64),
    /// A boolean.
    Bool(bool),
}

/// One log line.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRecord {
    /// When it happened, CLOCK_MONOTONIC ns (the clock of the telemetry's timestamps).
    pub timestamp_ns: u64,
    /// Its level.
    pub level: LogLevel,
    /// Who logged it: the tracing target, the module (`sead`, `sead::ipc::control`; `sead::rt`
    /// for the RT thread's events).
    pub name: String,
    /// The human-readable line.
    pub message: String,
    /// The source file that logged it (may be empty).
    pub file: String,
    /// Its line (0: none).
    pub line: u32,
    /// The structured fields, in order.
    pub fields: Vec<(String, LogValue)>,
}

/// `record` as one JSON `foxglove.Log` message into `out` (cleared first).
pub fn log_json(record: &LogRecord, out: &mut String) {
    out.clear();
    let sec = record.timestamp_ns / 1_000_000_000;
    let nsec = record.timestamp_ns % 1_000_000_000;
    let _ = write!(
        out,
        "{{\"timestamp\":{{\"sec\":{sec},\"nsec\":{nsec}}},\"level\":{},\"message\":",
        record.level as u8
    );
    string_json(out, &record.message);
    out.push_str(",\"name\":");
    string_json(out, &record.name);
    out.push_str(",\"file\":");
    string_json(out, &record.file);
    let _ = write!(out, ",\"line\":{},\"fields\":{{", record.line);
    for (i, (name, value)) in record.fields.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        string_json(out, name);
        out.push(':');
        match value {
            LogValue::Text(text) => string_json(out, text),
            LogValue::Int(v) => {
                let _ = write!(out, "{v}");
            }
            LogValue::Uint(v) => {
                let _ = write!(out, "{v}");
            }
            // Display writes a finite f64 as a JSON number (`1000`, `0.0000001`, `-2.5`).
            LogValue::Float(v) if v.is_finite() => {
                let _ = write!(out, "{v}");
            }
            LogValue::Float(v) => string_json(out, &v.to_string()),
            LogValue::Bool(v) => out.push_str(if *v { "true" } else { "false" }),
        }
    }
    out.push_str("}}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_foxglove_log_json_with_its_typed_fields() {
        let record = LogRecord {
            timestamp_ns: 12_000_000_345,
            level: LogLevel::Warning,
            name: "sead::rt".into(),
            message: "actuator \"a0\": fault latched".into(),
            file: "daemon/src/log.rs".into(),
            line: 7,
            fields: vec![
                ("actuator".into(), LogValue::Text("12".into())),
                ("node".into(), LogValue::Uint(2)),
                ("offset".into(), LogValue::Int(-3)),
                ("force".into(), LogValue::Float(-1500.0)),
                ("small".into(), LogValue::Float(1e-7)),
                ("bad".into(), LogValue::Float(f64::NAN)),
                ("sim".into(), LogValue::Bool(true)),
            ],
        };
        let mut out = String::new();
        log_json(&record, &mut out);
        assert_eq!(
            out,
            "{\"timestamp\":{\"sec\":12,\"nsec\":345},\"level\":3,\
             \"message\":\"actuator \\\"a0\\\": fault latched\",\"name\":\"sead::rt\",\
             \"file\":\"daemon/src/log.rs\",\"line\":7,\"fields\":{\"actuator\":\"12\",\
             \"node\":2,\"offset\":-3,\"force\":-1500,\"small\":0.0000001,\"bad\":\"NaN\",\
             \"sim\":true}}"
        );
    }
}
