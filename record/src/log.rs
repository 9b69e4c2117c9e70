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

/// One log line.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRecord {
    /// When it happened, CLOCK_MONOTONIC ns (the clock of the telemetry's timestamps).
    pub timestamp_ns: u64,
    /// Its level.
    pub level: LogLevel,
    /// Who logged it (`sead`, or a part such as `sead::rt`).
    pub name: String,
    /// The human-readable line.
    pub message: String,
    /// The source file that logged it (may be empty).
    pub file: String,
    /// Its line (0: none).
    pub line: u32,
    /// The structured fields, in order: name and value as text (numbers stay numbers in the
    /// JSON when they parse as such).
    pub fields: Vec<(String, String)>,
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
        if is_json_number(value) {
            out.push_str(value);
        } else {
            string_json(out, value);
        }
    }
    out.push_str("}}");
}

/// Whether `text` is a JSON number as written (an optional minus, digits, an optional
/// fraction and exponent): integers and finite floats as Rust prints them.
fn is_json_number(text: &str) -> bool {
    let digits = text.strip_prefix('-').unwrap_or(text);
    let (int, rest) = digits.split_at(digits.find(['.', 'e', 'E']).unwrap_or(digits.len()));
    let int_ok = int == "0" || (!int.is_empty() && !int.starts_with('0'));
    if !int_ok || !int.bytes().all(|b| b.is_ascii_digit()) {
        return false;
    }
    let (frac, exp) = match rest.find(['e', 'E']) {
        Some(i) => rest.split_at(i),
        None => (rest, ""),
    };
    let frac_ok = frac.is_empty()
        || (frac.len() > 1
            && frac.starts_with('.')
            && frac.bytes().skip(1).all(|b| b.is_ascii_digit()));
    let exp_digits = exp
        .get(1..)
        .map(|e| e.strip_prefix(['+', '-']).unwrap_or(e));
    let exp_ok = exp.is_empty()
        || exp_digits.is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
    frac_ok && exp_ok
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_foxglove_log_json_with_its_fields() {
        let record = LogRecord {
            timestamp_ns: 12_000_000_345,
            level: LogLevel::Warning,
            name: "sead".into(),
            message: "actuator \"a0\": fault latched".into(),
            file: "daemon/src/log.rs".into(),
            line: 7,
            fields: vec![
                ("actuator".into(), "a0".into()),
                ("node".into(), "2".into()),
                ("force".into(), "-1.5e3".into()),
                ("fault".into(), "setpoint_stale".into()),
                ("code".into(), "0x2310".into()),
                ("lead".into(), "007".into()),
            ],
        };
        let mut out = String::new();
        log_json(&record, &mut out);
        assert_eq!(
            out,
            "{\"timestamp\":{\"sec\":12,\"nsec\":345},\"level\":3,\
             \"message\":\"actuator \\\"a0\\\": fault latched\",\"name\":\"sead\",\
             \"file\":\"daemon/src/log.rs\",\"line\":7,\"fields\":{\"actuator\":\"a0\",\
             \"node\":2,\"force\":-1.5e3,\"fault\":\"setpoint_stale\",\"code\":\"0x2310\",\
             \"lead\":\"007\"}}"
        );
    }

    #[test]
    fn only_json_numbers_are_written_bare() {
        for yes in ["0", "-0", "12", "1.5", "-1.5e3", "2E+10", "0.25"] {
            assert!(is_json_number(yes), "{yes}");
        }
        for no in [
            "", "-", "01", "1.", ".5", "1e", "1e+", "NaN", "inf", "0x10", "1_000", "+1", "1.5.2",
        ] {
            assert!(!is_json_number(no), "{no}");
        }
    }
}
