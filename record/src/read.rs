//! Reading a recording back: every message of [`TELEMETRY_TOPIC`] decoded into a
//! [`TelemetryFrame`], every [`INFO_TOPIC`] and [`LOG_TOPIC`] message as its JSON text, in
//! file order. A file cut
//! short (the recorder was killed) reads up to its last complete chunk; the damage is
//! reported in [`ReadSummary::tail_error`], not as an error.

use std::path::Path;

use sea_protocol::shm::telemetry::TelemetryFrame;

use crate::cdr::{DecodeError, TELEMETRY_SCHEMA, TELEMETRY_SCHEMA_NAME, decode_telemetry};
use crate::log::LOG_TOPIC;
use crate::writer::{INFO_TOPIC, TELEMETRY_TOPIC};

/// One recorded message.
#[derive(Clone, Copy, Debug)]
pub enum Recorded<'a> {
    /// A telemetry frame.
    Telemetry {
        /// The MCAP log time (the frame's publish time), ns.
        log_time: u64,
        /// The decoded frame (entries past the recorded actuators are empty).
        frame: &'a TelemetryFrame,
    },
    /// A daemon description.
    Info {
        /// The MCAP log time, ns.
        log_time: u64,
        /// The JSON text.
        json: &'a str,
    },
    /// A log line (`foxglove.Log`).
    Log {
        /// The MCAP log time, ns.
        log_time: u64,
        /// The JSON text.
        json: &'a str,
    },
}

/// What a read found.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct ReadSummary {
    /// Telemetry messages read.
    pub telemetry_messages: u64,
    /// Info messages read.
    pub info_messages: u64,
    /// Log messages read.
    pub log_messages: u64,
    /// Messages on other topics (skipped).
    pub other_messages: u64,
    /// Why reading stopped before a proper end of file (a truncated tail), if it did.
    pub tail_error: Option<String>,
}

/// Why a recording could not be read.
#[derive(Debug)]
pub enum ReadError {
    /// The file could not be read.
    Io(std::io::Error),
    /// Not an MCAP file (no start magic).
    NotMcap,
    /// A telemetry channel with another schema or encoding.
    WrongSchema {
        /// The schema name found (empty: none).
        schema: String,
        /// The message encoding found.
        encoding: String,
    },
    /// A telemetry channel of the right schema name whose definition is not this reader's
    /// (a recording by another version of sea-record, with other fields).
    OtherDefinition,
    /// A telemetry message that does not decode.
    Decode {
        /// Its MCAP sequence number.
        sequence: u32,
        /// Why.
        error: DecodeError,
    },
    /// An info message that is not UTF-8.
    InfoNotUtf8 {
        /// Its MCAP sequence number.
        sequence: u32,
    },
    /// A log message that is not UTF-8.
    LogNotUtf8 {
        /// Its MCAP sequence number.
        sequence: u32,
    },
}

impl core::fmt::Display for ReadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Io(e) => write!(f, "cannot read the recording: {e}"),
            Self::NotMcap => write!(f, "not an MCAP file (no MCAP magic at its start)"),
            Self::WrongSchema { schema, encoding } => write!(
                f,
                "{TELEMETRY_TOPIC} has schema '{schema}' / encoding '{encoding}', \
                 expected '{TELEMETRY_SCHEMA_NAME}' / 'cdr'"
            ),
            Self::OtherDefinition => write!(
                f,
                "{TELEMETRY_TOPIC}'s {TELEMETRY_SCHEMA_NAME} definition differs from this \
                 reader's: the file was recorded by another version of sea; read it with that \
                 version's `sea record`/sea-record"
            ),
            Self::Decode { sequence, error } => {
                write!(f, "telemetry message {sequence} does not decode: {error}")
            }
            Self::InfoNotUtf8 { sequence } => write!(f, "info message {sequence} is not UTF-8"),
            Self::LogNotUtf8 { sequence } => write!(f, "log message {sequence} is not UTF-8"),
        }
    }
}

impl std::error::Error for ReadError {}

/// Reads the MCAP bytes `bytes`, calling `on` for every telemetry and info message in file
/// order.
pub fn read_back(bytes: &[u8], mut on: impl FnMut(Recorded<'_>)) -> Result<ReadSummary, ReadError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(ReadError::NotMcap);
    }
    let stream = mcap::MessageStream::new(bytes).map_err(|_| ReadError::NotMcap)?;
    let mut summary = ReadSummary::default();
    let mut frame = TelemetryFrame::new(0);
    for message in stream {
        let message = match message {
            Ok(m) => m,
            Err(e) => {
                summary.tail_error = Some(e.to_string());
                break;
            }
        };
        match message.channel.topic.as_str() {
            TELEMETRY_TOPIC => {
                let schema = message
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                if schema != TELEMETRY_SCHEMA_NAME || message.channel.message_encoding != "cdr" {
                    return Err(ReadError::WrongSchema {
                        schema,
                        encoding: message.channel.message_encoding.clone(),
                    });
                }
                let definition = message.channel.schema.as_ref().map(|s| &s.data[..]);
                if definition != Some(TELEMETRY_SCHEMA.as_bytes()) {
                    return Err(ReadError::OtherDefinition);
                }
                decode_telemetry(&message.data, &mut frame).map_err(|error| ReadError::Decode {
                    sequence: message.sequence,
                    error,
                })?;
                summary.telemetry_messages += 1;
                on(Recorded::Telemetry {
                    log_time: message.log_time,
                    frame: &frame,
                });
            }
            INFO_TOPIC => {
                let json =
                    core::str::from_utf8(&message.data).map_err(|_| ReadError::InfoNotUtf8 {
                        sequence: message.sequence,
                    })?;
                summary.info_messages += 1;
                on(Recorded::Info {
                    log_time: message.log_time,
                    json,
                });
            }
            LOG_TOPIC => {
                let json =
                    core::str::from_utf8(&message.data).map_err(|_| ReadError::LogNotUtf8 {
                        sequence: message.sequence,
                    })?;
                summary.log_messages += 1;
                on(Recorded::Log {
                    log_time: message.log_time,
                    json,
                });
            }
            _ => summary.other_messages += 1,
        }
    }
    Ok(summary)
}

/// [`read_back`] on the file at `path` (read whole into memory).
pub fn read_file(path: &Path, on: impl FnMut(Recorded<'_>)) -> Result<ReadSummary, ReadError> {
    let bytes = std::fs::read(path).map_err(ReadError::Io)?;
    read_back(&bytes, on)
}
