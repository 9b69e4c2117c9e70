//! sead's logging, off the RT thread: `tracing` to the journal (under systemd) or to the
//! terminal, a copy of every line into the MCAP recording's `/sea/log` channel, and the
//! drain of the RT thread's event ring ([`crate::rt::events`]).
//!
//! [`init`] installs the subscriber once, before anything logs:
//!
//! - **Under systemd** (`JOURNAL_STREAM` names sead's stderr, as systemd sets it for a
//!   service whose output goes to the journal) lines go to journald's native socket with
//!   their priority and fields as journal fields: `ACTUATOR`, `NODE`, `FAULT`, `BUS`, … and
//!   `SYSLOG_IDENTIFIER=sead` (tracing-journald; INFO is priority 5, WARN 4, ERROR 3).
//! - **Otherwise** one line per event on stderr, `sead: [warning: |error: ]message` (best
//!   effort: a closed stderr loses the line and never stops the daemon).
//!
//! `SEAD_LOG` (`error`, `warn`, `info`, `debug`, `trace`; default `info`) sets the level.
//! While a recording runs ([`record_into`]) every event also becomes a `foxglove.Log`
//! record with the same fields; an RT event's record carries the cycle's own time.
//!
//! [`spawn_drain`] starts the `sead-log` thread, which every [`DRAIN_INTERVAL`] takes the
//! ring's events and logs each as one event: the actuator's name and node, the fault names,
//! the bus's name and interface, in words and as fields. Events the full ring dropped are
//! logged as one warning with their count (and shown in telemetry's `timing.events_lost`).

use std::fmt::Write as _;
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use sea_protocol::shm::telemetry::{ActuatorState, BringUpPhase, BusHealth, FaultFlags};
use sea_record::{LogLevel, LogRecord, LogSender, LogValue};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::layer::{Context, Layer, SubscriberExt as _};
use tracing_subscriber::util::SubscriberInitExt as _;

use crate::rt::events::{EventKind, EventReceiver, Refusal, RtEvent};

/// How often the `sead-log` thread takes the RT thread's events (the ring holds
/// [`crate::rt::events::EVENT_RING_CAPACITY`], many cycles' worth).
pub const DRAIN_INTERVAL: Duration = Duration::from_millis(10);

/// The environment variable of the log level.
pub const LEVEL_ENV: &str = "SEAD_LOG";

/// The tracing target of the RT thread's events (the MCAP record's `name`).
pub const RT_TARGET: &str = "sead::rt";

/// The field of an RT event's own time (CLOCK_MONOTONIC ns), which the MCAP copy uses as the
/// record's timestamp.
const TIME_FIELD: &str = "cycle_time_ns";

/// Where [`init`] sends the lines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// journald's native socket.
    Journal,
    /// stderr, which is the service's journal stream (the native socket could not be
    /// opened): the journal gets plain lines.
    JournalStream,
    /// stderr, a terminal or a file.
    Terminal,
}

impl Output {
    /// Whether a status line every second belongs here: on a terminal, not in a journal
    /// (the unit's STATUS= carries it there).
    pub fn wants_status_lines(self) -> bool {
        self == Self::Terminal
    }
}

/// The recording's log sender while one runs (set by [`record_into`]).
static RECORDING: Mutex<Option<LogSender>> = Mutex::new(None);

/// Installs the process's subscriber (see the module docs); returns where lines go and, if
/// the journal was wanted but could not be opened, why (the lines then go to stderr).
pub fn init() -> (Output, Option<String>) {
    let level = std::env::var(LEVEL_ENV)
        .ok()
        .and_then(|v| v.parse::<LevelFilter>().ok())
        .unwrap_or(LevelFilter::INFO);
    let mcap = McapLayer.with_filter(level);
    let registry = tracing_subscriber::registry().with(mcap);
    if stderr_is_journal() {
        match tracing_journald::layer() {
            Ok(journal) => {
                let journal = journal
                    .with_field_prefix(None)
                    .with_syslog_identifier("sead".into());
                let _ = registry.with(journal.with_filter(level)).try_init();
                return (Output::Journal, None);
            }
            Err(e) => {
                let _ = registry.with(TerminalLayer.with_filter(level)).try_init();
                return (
                    Output::JournalStream,
                    Some(format!("cannot open the journal ({e}): logging to stderr")),
                );
            }
        }
    }
    let _ = registry.with(TerminalLayer.with_filter(level)).try_init();
    (Output::Terminal, None)
}

/// From now on (until [`stop_recording`]) copies every line into `sender`'s recording.
pub fn record_into(sender: LogSender) {
    *RECORDING.lock().unwrap_or_else(PoisonError::into_inner) = Some(sender);
}

/// Stops copying lines into the recording.
pub fn stop_recording() {
    *RECORDING.lock().unwrap_or_else(PoisonError::into_inner) = None;
}

/// Whether stderr is the journal stream systemd gave the service: `JOURNAL_STREAM` is
/// `device:inode` of that stream, compared with stderr's (sd_journal_stream_fd(3)).
fn stderr_is_journal() -> bool {
    use std::os::unix::fs::MetadataExt as _;
    let Ok(stream) = std::env::var("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = stream.split_once(':') else {
        return false;
    };
    let Ok(meta) = std::fs::metadata("/proc/self/fd/2") else {
        return false;
    };
    dev.parse() == Ok(meta.dev()) && ino.parse() == Ok(meta.ino())
}

/// An event's message and fields, typed as logged.
#[derive(Default)]
struct Fields {
    message: String,
    fields: Vec<(String, LogValue)>,
}

impl Fields {
    fn push(&mut self, field: &Field, value: LogValue) {
        self.fields.push((field.name().into(), value));
    }
}

impl Visit for Fields {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            self.push(field, LogValue::Text(value.into()));
        }
    }

    fn record_u64(&mut self, field: &Field, value: u64) {
        self.push(field, LogValue::Uint(value));
    }

    fn record_i64(&mut self, field: &Field, value: i64) {
        self.push(field, LogValue::Int(value));
    }

    fn record_f64(&mut self, field: &Field, value: f64) {
        self.push(field, LogValue::Float(value));
    }

    fn record_bool(&mut self, field: &Field, value: bool) {
        self.push(field, LogValue::Bool(value));
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        } else {
            self.push(field, LogValue::Text(format!("{value:?}")));
        }
    }
}

fn fields_of(event: &Event<'_>) -> Fields {
    let mut f = Fields::default();
    event.record(&mut f);
    f
}

/// One line per event on stderr.
struct TerminalLayer;

impl<S: Subscriber> Layer<S> for TerminalLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let f = fields_of(event);
        let prefix = match *event.metadata().level() {
            Level::ERROR => "error: ",
            Level::WARN => "warning: ",
            Level::INFO => "",
            Level::DEBUG => "debug: ",
            Level::TRACE => "trace: ",
        };
        // The message says it all in words; the fields are for the journal and the recording.
        let line = format!("sead: {prefix}{}\n", f.message);
        // One write per line, so lines of two threads do not interleave; a closed stderr (a
        // pipe's reader gone) loses the line and nothing else.
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }
}

/// Copies each event into the recording's `/sea/log` channel while one runs.
struct McapLayer;

impl<S: Subscriber> Layer<S> for McapLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let recording = RECORDING.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(sender) = recording.as_ref() else {
            return;
        };
        let meta = event.metadata();
        let f = fields_of(event);
        let timestamp_ns = f
            .fields
            .iter()
            .find_map(|(n, v)| match v {
                LogValue::Uint(t) if n == TIME_FIELD => Some(*t),
                _ => None,
            })
            .unwrap_or_else(crate::rt::clock::now_ns);
        let level = match *meta.level() {
            Level::ERROR => LogLevel::Error,
            Level::WARN => LogLevel::Warning,
            Level::INFO => LogLevel::Info,
            Level::DEBUG | Level::TRACE => LogLevel::Debug,
        };
        // A full queue loses the line (the recorder is behind); the journal or the terminal
        // still has it.
        let _ = sender.send(LogRecord {
            timestamp_ns,
            level,
            name: meta.target().into(),
            message: f.message,
            file: meta.file().unwrap_or_default().into(),
            line: meta.line().unwrap_or(0),
            fields: f.fields,
        });
    }
}

/// What the drain names things by.
#[derive(Clone, Debug, Default)]
pub struct Names {
    /// Each actuator's name and CANopen node id, by index.
    pub actuators: Vec<(String, u8)>,
    /// Each bus's name and interface, by index.
    pub buses: Vec<(String, String)>,
}

/// The `sead-log` thread; stop it with [`Drain::stop`] after the RT thread ended.
pub struct Drain {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

impl Drain {
    /// Logs what is still in the ring and joins the thread.
    pub fn stop(self) {
        self.stop.store(true, Ordering::Release);
        let _ = self.thread.join();
    }
}

/// Starts the `sead-log` thread over `events` (see the module docs).
pub fn spawn_drain(mut events: EventReceiver, names: Names) -> std::io::Result<Drain> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let thread = std::thread::Builder::new()
        .name("sead-log".into())
        .spawn(move || {
            let mut lost = 0;
            loop {
                // Read the flag first: the events the RT thread pushed before it ended are
                // in the ring by then, and this pass takes them.
                let last = flag.load(Ordering::Acquire);
                while let Some(e) = events.recv() {
                    log_event(&e, &names);
                }
                let now_lost = events.lost();
                if now_lost > lost {
                    tracing::warn!(
                        target: RT_TARGET,
                        lost = now_lost - lost,
                        "{} RT events lost: the event ring was full (telemetry: events_lost)",
                        now_lost - lost
                    );
                    lost = now_lost;
                }
                if last {
                    return;
                }
                // Pacing of the drain, not synchronisation: the ring is lock-free.
                std::thread::sleep(DRAIN_INTERVAL);
            }
        })?;
    Ok(Drain { stop, thread })
}

/// Each bit of `faults` with its stable name (a bit without one by its value).
fn each_fault(faults: u32) -> Vec<(u32, String)> {
    (0..32)
        .map(|n| 1u32 << n)
        .filter(|bit| faults & bit != 0)
        .map(|bit| {
            let name = FaultFlags::NAMES
                .iter()
                .find(|(b, _)| *b == bit)
                .map_or_else(|| format!("{bit:#x}"), |(_, n)| (*n).to_owned());
            (bit, name)
        })
        .collect()
}

fn state_name(raw: u8) -> String {
    ActuatorState::from_raw(raw)
        .map_or_else(|| format!("state {raw}"), |s| snake(&format!("{s:?}")))
}

fn phase_name(raw: u8) -> String {
    BringUpPhase::from_raw(raw).map_or_else(|| format!("phase {raw}"), |p| snake(&format!("{p:?}")))
}

fn health_name(raw: u8) -> String {
    BusHealth::from_raw(raw).map_or_else(|| format!("health {raw}"), |h| snake(&format!("{h:?}")))
}

/// `BringingUp` → `bringing_up`.
fn snake(camel: &str) -> String {
    let mut out = String::with_capacity(camel.len() + 4);
    for (i, c) in camel.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

fn refusal_words(reason: &Refusal) -> String {
    match reason {
        Refusal::Frame(e) => format!("the frame's header is wrong ({e:?})"),
        Refusal::NotClaimed => "the actuator is not claimed".into(),
        Refusal::Invalid(r) => format!("the setpoint is invalid ({r:?})"),
        Refusal::Foreign => {
            "not from the claim's holder (another client, a missing or wrong MAC, or a replay)"
                .into()
        }
    }
}

/// A tracing event at `level`, WARN or INFO (tracing's macros take a constant level).
macro_rules! event_at {
    ($level:expr, $($rest:tt)+) => {
        if $level == Level::WARN {
            tracing::warn!($($rest)+)
        } else {
            tracing::info!($($rest)+)
        }
    };
}

/// Logs one RT event as one tracing event.
pub fn log_event(e: &RtEvent, names: &Names) {
    let t = e.timestamp_ns;
    let cycle = e.cycle;
    let actuator = |i: u8| {
        names
            .actuators
            .get(usize::from(i))
            .map_or((format!("#{i}"), 0), |(n, node)| (n.clone(), *node))
    };
    match e.kind {
        EventKind::FaultLatched {
            actuator: i,
            faults,
            emcy_code,
        } => {
            let (name, node) = actuator(i);
            // One event per fault, so that `journalctl FAULT=<name>` finds each of several
            // latched in the same cycle.
            for (bit, fault) in each_fault(faults) {
                let emcy = (bit == FaultFlags::EMCY && emcy_code != 0)
                    .then(|| format!("{emcy_code:#06x}"));
                tracing::warn!(
                    target: RT_TARGET,
                    actuator = name.as_str(),
                    node,
                    fault = fault.as_str(),
                    emcy_code = emcy.as_deref(),
                    cycle,
                    cycle_time_ns = t,
                    "actuator {name}: fault latched: {fault}"
                );
            }
        }
        EventKind::FaultCleared {
            actuator: i,
            faults,
        } => {
            let (name, node) = actuator(i);
            for (_, fault) in each_fault(faults) {
                tracing::info!(
                    target: RT_TARGET,
                    actuator = name.as_str(),
                    node,
                    fault = fault.as_str(),
                    cycle,
                    cycle_time_ns = t,
                    "actuator {name}: fault cleared: {fault}"
                );
            }
        }
        EventKind::StateChanged {
            actuator: i,
            from,
            to,
        } => {
            let (name, node) = actuator(i);
            let (from, to) = (state_name(from), state_name(to));
            tracing::info!(
                target: RT_TARGET,
                actuator = name.as_str(),
                node,
                from = from.as_str(),
                state = to.as_str(),
                cycle,
                cycle_time_ns = t,
                "actuator {name}: {from} -> {to}"
            );
        }
        EventKind::BringUpStep {
            actuator: i,
            from,
            to,
        } => {
            let (name, node) = actuator(i);
            let span = tracing::info_span!("bring_up", actuator = name.as_str(), node);
            let _entered = span.enter();
            let (from, to) = (phase_name(from), phase_name(to));
            tracing::debug!(
                target: RT_TARGET,
                actuator = name.as_str(),
                node,
                from = from.as_str(),
                step = to.as_str(),
                cycle,
                cycle_time_ns = t,
                "actuator {name}: bring-up {from} -> {to}"
            );
        }
        EventKind::BusChanged { bus, from, to } => {
            let (name, interface) = names
                .buses
                .get(usize::from(bus))
                .cloned()
                .unwrap_or_else(|| (format!("#{bus}"), String::new()));
            let (from_name, to_name) = (health_name(from), health_name(to));
            // Trouble is a warning, the way back an information.
            let level = if to == BusHealth::Ok.raw() {
                Level::INFO
            } else {
                Level::WARN
            };
            event_at!(
                level,
                target: RT_TARGET,
                bus = name.as_str(),
                interface = interface.as_str(),
                from = from_name.as_str(),
                health = to_name.as_str(),
                cycle,
                cycle_time_ns = t,
                "bus {name} ({interface}): {from_name} -> {to_name}"
            );
        }
        EventKind::Overrun {
            count,
            late_ns,
            compute_ns,
            wake_latency_ns,
            period_ns,
            overruns,
        } => {
            tracing::warn!(
                target: RT_TARGET,
                count,
                late_ns,
                compute_ns,
                wake_latency_ns,
                period_ns,
                overruns,
                cycle,
                cycle_time_ns = t,
                "{count} cycle(s) overran the {:.0} µs period ({overruns} since start); the \
                 worst, cycle {cycle}, took {:.1} µs from its deadline to its end: wake-up \
                 latency {:.1} µs + compute {:.1} µs",
                period_ns as f64 / 1e3,
                late_ns as f64 / 1e3,
                wake_latency_ns as f64 / 1e3,
                compute_ns as f64 / 1e3
            );
        }
        EventKind::SetpointRefused {
            actuator: i,
            count,
            reason,
        } => {
            let (name, node) = actuator(i);
            let why = refusal_words(&reason);
            tracing::warn!(
                target: RT_TARGET,
                actuator = name.as_str(),
                node,
                count,
                reason = why.as_str(),
                cycle,
                cycle_time_ns = t,
                "actuator {name}: {count} setpoint(s) refused: {why}"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sea_protocol::shm::setpoint::SetpointRejection;

    /// One event: its level, message and fields.
    type Logged = (Level, String, Vec<(String, LogValue)>);

    /// Every event, collected by a layer of the test's own.
    #[derive(Clone, Default)]
    struct Collect(Arc<Mutex<Vec<Logged>>>);

    impl<S: Subscriber> Layer<S> for Collect {
        fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
            let f = fields_of(event);
            if let Ok(mut v) = self.0.lock() {
                v.push((*event.metadata().level(), f.message, f.fields));
            }
        }
    }

    fn logged(kind: EventKind) -> Vec<Logged> {
        let names = Names {
            actuators: vec![("knee".into(), 3)],
            buses: vec![("leg".into(), "can0".into())],
        };
        let collect = Collect::default();
        let subscriber = tracing_subscriber::registry().with(collect.clone());
        tracing::subscriber::with_default(subscriber, || {
            log_event(
                &RtEvent {
                    cycle: 7,
                    timestamp_ns: 1234,
                    kind,
                },
                &names,
            );
        });
        collect.0.lock().map(|v| v.clone()).unwrap_or_default()
    }

    /// A field's value as text.
    fn value(fields: &[(String, LogValue)], name: &str) -> Option<String> {
        fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| match v {
                LogValue::Text(t) => t.clone(),
                LogValue::Uint(u) => u.to_string(),
                LogValue::Int(i) => i.to_string(),
                LogValue::Float(f) => f.to_string(),
                LogValue::Bool(b) => b.to_string(),
            })
    }

    #[test]
    fn each_event_is_one_tracing_event_with_the_names_and_fields() {
        let fault = logged(EventKind::FaultLatched {
            actuator: 0,
            faults: FaultFlags::EMCY | FaultFlags::SETPOINT_STALE,
            emcy_code: 0x2310,
        });
        // One event per fault, the EMCY code on the EMCY's.
        assert_eq!(fault.len(), 2, "{fault:?}");
        let (level, message, fields) = &fault[0];
        assert_eq!(*level, Level::WARN);
        assert_eq!(message, "actuator knee: fault latched: setpoint_stale");
        assert_eq!(value(fields, "emcy_code"), None);
        assert_eq!(fault[1].1, "actuator knee: fault latched: emcy");
        for (name, v) in [
            ("actuator", "knee"),
            ("node", "3"),
            ("fault", "emcy"),
            ("emcy_code", "0x2310"),
            ("cycle", "7"),
            (TIME_FIELD, "1234"),
        ] {
            assert_eq!(
                value(&fault[1].2, name).as_deref(),
                Some(v),
                "{name} in {fields:?}"
            );
        }
        assert_eq!(
            each_fault(FaultFlags::EMCY | 1 << 31),
            [
                (FaultFlags::EMCY, "emcy".into()),
                (1 << 31, "0x80000000".into())
            ]
        );
        let refused = logged(EventKind::SetpointRefused {
            actuator: 0,
            count: 12,
            reason: Refusal::Invalid(SetpointRejection::ReservedNotZero),
        });
        let (level, message, fields) = &refused[0];
        assert_eq!(*level, Level::WARN);
        assert!(
            message.starts_with("actuator knee: 12 setpoint(s) refused"),
            "{message}"
        );
        assert_eq!(value(fields, "count").as_deref(), Some("12"));
        let bus_down = logged(EventKind::BusChanged {
            bus: 0,
            from: BusHealth::Ok.raw(),
            to: BusHealth::BusOff.raw(),
        });
        let bus_back = logged(EventKind::BusChanged {
            bus: 0,
            from: BusHealth::BusOff.raw(),
            to: BusHealth::Ok.raw(),
        });
        assert_eq!(bus_down[0].0, Level::WARN);
        assert_eq!(bus_back[0].0, Level::INFO);
        assert_eq!(bus_down[0].1, "bus leg (can0): ok -> bus_off");
        assert_eq!(value(&bus_back[0].2, "health").as_deref(), Some("ok"));
        // An index the names do not know is said as such, not a panic.
        let unknown = logged(EventKind::StateChanged {
            actuator: 9,
            from: 0,
            to: 200,
        });
        assert_eq!(unknown[0].1, "actuator #9: off -> state 200");
    }
}
