//! The Foxglove layout shipped beside the MCAP docs (`record/foxglove/sead-layout.json`):
//! every message path of every panel names a topic a recording carries and resolves, field by
//! field, in the schema the recorder writes for it (read back from a real recording), so
//! renaming or removing a field fails here; the panels' configs have what Foxglove needs
//! (the mosaic tree and `configById` name the same panels, variables exist, value types suit
//! the panel). Each kind of mistake is shown to fail on a mutated copy of the layout.
//!
//! The layout format is Foxglove Studio's (`LayoutData`: `configById`, `layout`,
//! `globalVariables`, `userNodes`, `playbackConfig`); the panel configs are those of its
//! panels' source (`packages/studio-base/src/panels/*`, MPL-2.0, foxglove/studio on GitHub).

mod common;
#[path = "support/message_path.rs"]
mod message_path;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::LazyLock;

use common::{T0_NS, fill, info};
use message_path::{MessagePath, Part, Shape, json_schema_shape, parse, resolve, ros2msg_shape};
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_record::cdr::{TELEMETRY_SCHEMA, TELEMETRY_SCHEMA_NAME};
use sea_record::{INFO_TOPIC, LOG_TOPIC, Recorder, RecorderConfig, TELEMETRY_TOPIC};
use serde_json::Value;

/// The shipped layout.
const LAYOUT: &str = include_str!("../foxglove/sead-layout.json");

/// The schema names Foxglove's Log panel shows (`isSupportedSchema` in
/// `panels/Log/LogPanel.tsx`).
const LOG_PANEL_SCHEMAS: [&str; 8] = [
    "foxglove_msgs/Log",
    "foxglove_msgs/msg/Log",
    "foxglove.Log",
    "foxglove::Log",
    "rcl_interfaces/msg/Log",
    "ros.rcl_interfaces.Log",
    "ros.rosgraph_msgs.Log",
    "rosgraph_msgs/Log",
];

/// The value types the State Transitions panel accepts (`transitionableRosTypes` in
/// `panels/StateTransitions/index.tsx`), with their JSON Schema equivalents: no floats.
const TRANSITIONABLE: [&str; 13] = [
    "bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
    "integer", "boolean", "json",
];

/// Numeric (and boolean) primitives a Plot can draw, ros2msg and JSON Schema names.
const PLOTTABLE: [&str; 15] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "integer", "number",
];

/// One topic of a recording: its schema name and the shape of its messages (or why there
/// is none).
#[derive(Clone)]
struct Topic {
    schema_name: String,
    shape: Result<Shape, String>,
}

/// The topics of a recording, by name.
type Topics = BTreeMap<String, Topic>;

/// The shape of an MCAP schema, by its encoding.
fn schema_shape(schema: &mcap::Schema<'_>) -> Result<Shape, String> {
    let text = std::str::from_utf8(&schema.data)
        .map_err(|e| format!("schema {} is not UTF-8: {e}", schema.name))?;
    match schema.encoding.as_str() {
        "ros2msg" => ros2msg_shape(&schema.name, text),
        "jsonschema" => {
            let json: Value = serde_json::from_str(text)
                .map_err(|e| format!("schema {} is not JSON: {e}", schema.name))?;
            json_schema_shape(&schema.name, &json)
        }
        other => Err(format!(
            "schema encoding `{other}` of {} not handled",
            schema.name
        )),
    }
}

/// The topics of [`record_topics`], recorded once for all tests of this binary (they run in
/// parallel and would otherwise share, and remove, each other's file).
fn recorded_topics() -> Topics {
    static TOPICS: LazyLock<Topics> = LazyLock::new(record_topics);
    TOPICS.clone()
}

/// Records a short file the way sead does and returns the topics its summary lists, with
/// the schemas written for them.
fn record_topics() -> Topics {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sea-record")
        .join("foxglove_layout");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("layout.mcap");
    let mut rec = Recorder::create(RecorderConfig::new(&path), &info(2), T0_NS).unwrap();
    let mut frame = TelemetryFrame::new(2);
    fill(&mut frame, 2, 0);
    rec.write(&frame).unwrap();
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished recording has a summary section");
    let mut topics = Topics::new();
    for channel in summary.channels.values() {
        let schema = channel
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("channel {} has no schema", channel.topic));
        topics.insert(
            channel.topic.clone(),
            Topic {
                schema_name: schema.name.clone(),
                shape: schema_shape(schema),
            },
        );
    }
    topics
}

/// What a panel does with a message path, which decides the values it may reach.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Use {
    /// A Plot series: one number per message.
    Plot,
    /// A State Transitions row: one integer, boolean or string per message.
    Transition,
    /// An Indicator: one primitive per message, and no variables (Foxglove's Indicator
    /// refuses paths with variables: "Message paths using variables are not currently
    /// supported", `panels/Indicator/Indicator.tsx`).
    Indicator,
    /// Raw Messages: anything.
    Inspect,
}

/// The message paths a panel's config holds, with their use; `None` for a panel type whose
/// paths this test does not know (it must be taught, not skipped).
fn message_paths<'v>(panel_type: &str, config: &'v Value) -> Option<Vec<(Use, &'v str)>> {
    let series = |use_: Use| {
        config["paths"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(move |p| p["value"].as_str().map(|v| (use_, v)))
    };
    let paths = match panel_type {
        "Plot" => series(Use::Plot)
            .chain(
                config["xAxisPath"]["value"]
                    .as_str()
                    .map(|v| (Use::Plot, v)),
            )
            .collect(),
        "StateTransitions" => series(Use::Transition).collect(),
        "Indicator" => config["path"]
            .as_str()
            .map(|v| (Use::Indicator, v))
            .into_iter()
            .collect(),
        "RawMessages" => [&config["topicPath"], &config["diffTopicPath"]]
            .into_iter()
            .filter_map(|v| v.as_str())
            .filter(|v| !v.is_empty())
            .map(|v| (Use::Inspect, v))
            .collect(),
        // The Log panel names a topic (`topicToRender`), the slider a variable: no paths.
        "RosOut" | "GlobalVariableSliderPanel" => Vec::new(),
        _ => return None,
    };
    Some(paths)
}

/// Checks a layout's text against a recording's topics; returns every problem found, each
/// a sentence naming the panel and what would be right.
fn check_layout(text: &str, topics: &Topics) -> Vec<String> {
    let layout: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return vec![format!("the layout is not JSON: {e}")],
    };
    let mut c = Checker {
        topics,
        variables: BTreeMap::new(),
        problems: Vec::new(),
    };
    for key in ["configById", "globalVariables", "userNodes"] {
        if !layout[key].is_object() {
            c.problem(format!(
                "`{key}` missing or not an object (Foxglove's LayoutData)"
            ));
        }
    }
    if let Some(vars) = layout["globalVariables"].as_object() {
        c.variables = vars.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    }
    let mut leaves = Vec::new();
    c.mosaic(&layout["layout"], "layout", &mut leaves);
    let mut seen = BTreeSet::new();
    for leaf in &leaves {
        if !seen.insert(leaf.as_str()) {
            c.problem(format!("panel `{leaf}` is twice in the layout tree"));
        }
    }
    let configs = layout["configById"].as_object();
    for leaf in &seen {
        if configs.is_none_or(|m| !m.contains_key(*leaf)) {
            c.problem(format!(
                "panel `{leaf}` is in the layout tree but has no config in configById"
            ));
        }
    }
    for (id, config) in configs.into_iter().flatten() {
        if !seen.contains(id.as_str()) {
            c.problem(format!(
                "panel `{id}` has a config but is not in the layout tree"
            ));
        }
        c.panel(id, config);
    }
    c.problems
}

/// The state of one layout check.
struct Checker<'t> {
    topics: &'t Topics,
    variables: BTreeMap<String, Value>,
    problems: Vec<String>,
}

impl Checker<'_> {
    fn problem(&mut self, p: String) {
        self.problems.push(p);
    }

    /// Collects the panel ids of a react-mosaic tree: a panel id, or a split
    /// `{direction: row|column, first, second, splitPercentage?}`.
    fn mosaic(&mut self, node: &Value, at: &str, leaves: &mut Vec<String>) {
        match node {
            Value::String(id) => leaves.push(id.clone()),
            Value::Object(split) => {
                if !matches!(
                    split.get("direction").and_then(Value::as_str),
                    Some("row" | "column")
                ) {
                    self.problem(format!("{at}: `direction` must be \"row\" or \"column\""));
                }
                if let Some(p) = split.get("splitPercentage")
                    && !p.as_f64().is_some_and(|p| (0.0..=100.0).contains(&p))
                {
                    self.problem(format!(
                        "{at}: `splitPercentage` {p} is not a number in 0..=100"
                    ));
                }
                for side in ["first", "second"] {
                    match split.get(side) {
                        Some(child) => self.mosaic(child, &format!("{at}.{side}"), leaves),
                        None => self.problem(format!("{at}: a split without `{side}`")),
                    }
                }
            }
            other => self.problem(format!(
                "{at}: {other} is neither a panel id nor a split {{direction, first, second}}"
            )),
        }
    }

    /// Checks one panel's config.
    fn panel(&mut self, id: &str, config: &Value) {
        let Some((panel_type, _)) = id.split_once('!') else {
            self.problem(format!("panel id `{id}` is not `Type!suffix`"));
            return;
        };
        let Some(paths) = message_paths(panel_type, config) else {
            self.problem(format!(
                "panel `{id}`: panel type `{panel_type}` is not one this test knows; teach \
                 `message_paths` where its config holds message paths"
            ));
            return;
        };
        for (use_, path) in paths {
            self.path(id, use_, path);
        }
        match panel_type {
            "Plot" => self.plot(id, config),
            "StateTransitions" => self.timestamp_methods(id, config),
            "Indicator" => self.indicator(id, config),
            "RosOut" => self.log(id, config),
            "GlobalVariableSliderPanel" => self.slider(id, config),
            _ => {}
        }
    }

    /// Checks one message path of panel `id`.
    fn path(&mut self, id: &str, use_: Use, text: &str) {
        let path = match parse(text) {
            Ok(p) => p,
            Err(e) => return self.problem(format!("panel `{id}`: {e}")),
        };
        let topics = self.topics;
        let Some(topic) = topics.get(&path.topic) else {
            let known: Vec<_> = topics.keys().cloned().collect();
            return self.problem(format!(
                "panel `{id}`: `{text}`: topic {} is not one the recorder writes ({})",
                path.topic,
                known.join(", ")
            ));
        };
        for (var, is_index) in path.variables() {
            match self.variables.get(var) {
                None => self.problem(format!(
                    "panel `{id}`: `{text}`: variable `${var}` is not in globalVariables"
                )),
                Some(v) if is_index && v.as_u64().is_none() => self.problem(format!(
                    "panel `{id}`: `{text}`: variable `${var}` indexes an array but its default \
                     {v} is not an integer ≥ 0"
                )),
                Some(_) => {}
            }
            if use_ == Use::Indicator {
                self.problem(format!(
                    "panel `{id}`: `{text}`: the Indicator panel does not accept variables"
                ));
            }
        }
        if path.modifier.is_some() && use_ != Use::Plot {
            self.problem(format!(
                "panel `{id}`: `{text}`: only a Plot takes a `.@` modifier"
            ));
        }
        if path.is_multi() && use_ != Use::Inspect {
            self.problem(format!(
                "panel `{id}`: `{text}`: a range or filter gives several values; index one element"
            ));
        }
        if path.parts.is_empty() {
            return;
        }
        let shape = match &topic.shape {
            Ok(s) => s,
            Err(e) => return self.problem(format!("panel `{id}`: `{text}`: {e}")),
        };
        let leaf = match resolve(shape, &path.parts) {
            Ok(l) => l,
            Err(e) => {
                return self.problem(format!(
                    "panel `{id}`: `{text}` does not resolve in {}: {e}",
                    topic.schema_name
                ));
            }
        };
        let (allowed, what): (&[&str], _) = match use_ {
            Use::Plot => (&PLOTTABLE, "a Plot draws numbers"),
            Use::Transition => (
                &TRANSITIONABLE,
                "State Transitions takes integers, booleans, strings",
            ),
            Use::Indicator => (&[], "an Indicator takes one primitive"),
            Use::Inspect => return,
        };
        match leaf {
            Shape::Primitive(p) if allowed.is_empty() || allowed.contains(&p.as_str()) => {}
            other => self.problem(format!(
                "panel `{id}`: `{text}` is {}: {what}",
                other.describe()
            )),
        }
    }

    /// A string field of a panel config.
    fn string<'v>(&mut self, id: &str, config: &'v Value, key: &str) -> Option<&'v str> {
        let s = config[key].as_str();
        if s.is_none() {
            self.problem(format!("panel `{id}`: `{key}` missing or not a string"));
        }
        s
    }

    /// `timestampMethod` of each entry of `paths`: `receiveTime` (the MCAP log time), or
    /// `headerStamp`, which needs a `header.stamp` in the message.
    fn timestamp_methods(&mut self, id: &str, config: &Value) {
        let Some(paths) = config["paths"].as_array() else {
            return self.problem(format!("panel `{id}`: `paths` missing or not an array"));
        };
        for p in paths {
            let Some(value) = p["value"].as_str() else {
                self.problem(format!(
                    "panel `{id}`: a series without a `value` message path"
                ));
                continue;
            };
            match p["timestampMethod"].as_str() {
                Some("receiveTime") => {}
                Some("headerStamp") => {
                    let header = [Part::Name("header".into()), Part::Name("stamp".into())];
                    let has_header = parse(value).is_ok_and(|MessagePath { topic, .. }| {
                        self.topics
                            .get(&topic)
                            .and_then(|t| t.shape.as_ref().ok())
                            .is_some_and(|s| resolve(s, &header).is_ok())
                    });
                    if !has_header {
                        self.problem(format!(
                            "panel `{id}`: `{value}`: timestampMethod headerStamp needs a \
                             header.stamp field; sead's messages have none: use receiveTime"
                        ));
                    }
                }
                other => self.problem(format!(
                    "panel `{id}`: `{value}`: timestampMethod {other:?} is not receiveTime or \
                     headerStamp"
                )),
            }
        }
    }

    fn plot(&mut self, id: &str, config: &Value) {
        self.timestamp_methods(id, config);
        for p in config["paths"].as_array().into_iter().flatten() {
            if !p["enabled"].is_boolean() {
                self.problem(format!(
                    "panel `{id}`: a series without `enabled` true/false"
                ));
            }
        }
        let x = config["xAxisVal"].as_str();
        if !matches!(x, Some("timestamp" | "index" | "custom" | "currentCustom")) {
            self.problem(format!(
                "panel `{id}`: xAxisVal {x:?} is not timestamp, index, custom or currentCustom"
            ));
        }
    }

    fn indicator(&mut self, id: &str, config: &Value) {
        for key in ["path", "fallbackColor", "fallbackLabel"] {
            self.string(id, config, key);
        }
        if !matches!(config["style"].as_str(), Some("bulb" | "background")) {
            self.problem(format!(
                "panel `{id}`: style must be \"bulb\" or \"background\""
            ));
        }
        let Some(rules) = config["rules"].as_array() else {
            return self.problem(format!("panel `{id}`: `rules` missing or not an array"));
        };
        for rule in rules {
            if !matches!(
                rule["operator"].as_str(),
                Some("=" | "<" | "<=" | ">" | ">=")
            ) {
                self.problem(format!(
                    "panel `{id}`: rule operator must be =, <, <=, > or >="
                ));
            }
            for key in ["rawValue", "color", "label"] {
                self.string(id, rule, key);
            }
        }
    }

    fn log(&mut self, id: &str, config: &Value) {
        if let Some(topic) = self.string(id, config, "topicToRender") {
            match self.topics.get(topic) {
                None => self.problem(format!(
                    "panel `{id}`: topicToRender {topic} is not a topic the recorder writes"
                )),
                Some(t) if !LOG_PANEL_SCHEMAS.contains(&t.schema_name.as_str()) => {
                    self.problem(format!(
                        "panel `{id}`: {topic} has schema {}, which the Log panel does not show \
                         (it shows {})",
                        t.schema_name,
                        LOG_PANEL_SCHEMAS.join(", ")
                    ))
                }
                Some(_) => {}
            }
        }
        if !config["minLogLevel"]
            .as_u64()
            .is_some_and(|l| (1..=5).contains(&l))
        {
            self.problem(format!(
                "panel `{id}`: minLogLevel must be 1 (debug) to 5 (fatal)"
            ));
        }
        if !config["searchTerms"].is_array() {
            self.problem(format!(
                "panel `{id}`: `searchTerms` missing or not an array"
            ));
        }
    }

    fn slider(&mut self, id: &str, config: &Value) {
        let props = &config["sliderProps"];
        let (min, max, step) = (
            props["min"].as_f64(),
            props["max"].as_f64(),
            props["step"].as_f64(),
        );
        let (Some(min), Some(max), Some(step)) = (min, max, step) else {
            return self.problem(format!(
                "panel `{id}`: sliderProps needs numbers min, max, step"
            ));
        };
        if min > max || step <= 0.0 {
            self.problem(format!(
                "panel `{id}`: sliderProps needs min ≤ max and step > 0"
            ));
        }
        let Some(name) = self.string(id, config, "globalVariableName") else {
            return;
        };
        match self.variables.get(name) {
            None => self.problem(format!(
                "panel `{id}`: the slider's variable `{name}` is not in globalVariables"
            )),
            Some(v) if !v.as_f64().is_some_and(|v| (min..=max).contains(&v)) => {
                self.problem(format!(
                    "panel `{id}`: the slider's variable `{name}` has default {v}, not a number \
                     in {min}..={max}"
                ))
            }
            Some(_) => {}
        }
    }
}

// ---- the shipped layout ----

#[test]
fn the_shipped_layout_matches_what_the_recorder_writes() {
    let problems = check_layout(LAYOUT, &recorded_topics());
    assert!(
        problems.is_empty(),
        "foxglove/sead-layout.json:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_recorded_schemas_give_the_expected_shapes() {
    // The checker's view of the schemas must be right for its verdicts to mean anything.
    let topics = recorded_topics();
    assert_eq!(
        topics.keys().map(String::as_str).collect::<Vec<_>>(),
        [INFO_TOPIC, LOG_TOPIC, TELEMETRY_TOPIC],
        "the topics a recording carries"
    );
    let telemetry = topics[TELEMETRY_TOPIC].shape.as_ref().unwrap();
    let at = |p: &str| {
        resolve(
            telemetry,
            &parse(&format!("{TELEMETRY_TOPIC}{p}")).unwrap().parts,
        )
        .cloned()
    };
    assert_eq!(
        at(".actuators[0].measured_force"),
        Ok(Shape::Primitive("float64".into()))
    );
    assert_eq!(
        at(".actuators[$i].bus_health"),
        Ok(Shape::Primitive("uint8".into()))
    );
    assert_eq!(
        at(".timing.overruns"),
        Ok(Shape::Primitive("uint64".into()))
    );
    let Ok(Shape::Array(element)) = at(".actuators") else {
        panic!("actuators is an array: {:?}", at(".actuators"));
    };
    let Shape::Message(name, fields) = element.as_ref() else {
        panic!("an array of messages: {element:?}");
    };
    assert_eq!(name, "sea_msgs/ActuatorTelemetry");
    assert_eq!(
        fields.len(),
        27,
        "the 27 fields of sea_msgs/ActuatorTelemetry"
    );
    assert!(
        at(".actuators[0].reserved").is_err(),
        "reserved fields are not recorded"
    );

    let info = topics[INFO_TOPIC].shape.as_ref().unwrap();
    let units = parse("/sea/info.actuators[0].units.effort").unwrap();
    assert_eq!(
        resolve(info, &units.parts),
        Ok(&Shape::Primitive("string".into()))
    );
}

#[test]
fn the_layout_shows_the_signals_the_issue_asks_for() {
    let layout: Value = serde_json::from_str(LAYOUT).unwrap();
    let mut shown = BTreeSet::new();
    let mut log_topics = BTreeSet::new();
    for (id, config) in layout["configById"].as_object().unwrap() {
        let panel_type = id.split_once('!').unwrap().0;
        for (use_, path) in message_paths(panel_type, config).unwrap() {
            shown.insert((use_, path.to_owned()));
        }
        if panel_type == "RosOut" {
            log_topics.insert(config["topicToRender"].as_str().unwrap().to_owned());
        }
    }
    let actuator = |f: &str| format!("{TELEMETRY_TOPIC}.actuators[$actuator].{f}");
    let timing = |f: &str| format!("{TELEMETRY_TOPIC}.timing.{f}");
    let mut wanted = vec![(Use::Inspect, INFO_TOPIC.to_owned())];
    for f in [
        "measured_force",
        "desired_force",
        "force_error",
        "command",
        "deflection",
    ] {
        wanted.push((Use::Plot, actuator(f)));
    }
    for f in ["motor_position", "load_position"] {
        wanted.push((Use::Plot, actuator(f)));
    }
    for f in ["compute_ns", "wake_latency_ns", "last_period_ns"] {
        wanted.push((Use::Plot, timing(f)));
    }
    for f in ["state", "mode", "faults", "bus_health"] {
        wanted.push((Use::Transition, actuator(f)));
    }
    wanted.push((Use::Transition, timing("overruns")));
    for w in &wanted {
        assert!(
            shown.contains(w),
            "the layout shows {w:?}; it has {shown:#?}"
        );
    }
    assert_eq!(
        log_topics,
        BTreeSet::from([LOG_TOPIC.to_owned()]),
        "a Log panel on /sea/log"
    );
    assert_eq!(
        layout["globalVariables"]["actuator"], 0,
        "actuator 0 by default"
    );
}

// ---- the checker fails on broken layouts ----

/// The shipped layout with the first `from` replaced by `to` (which must occur).
fn mutated(from: &str, to: &str) -> String {
    assert!(
        LAYOUT.contains(from),
        "the mutation's `{from}` is in the layout"
    );
    LAYOUT.replacen(from, to, 1)
}

/// Asserts that checking `text` finds a problem containing each of `needles`.
fn assert_fails(text: &str, topics: &Topics, needles: &[&str]) {
    let problems = check_layout(text, topics);
    for needle in needles {
        assert!(
            problems.iter().any(|p| p.contains(needle)),
            "a problem mentioning `{needle}`; found: {problems:#?}"
        );
    }
}

#[test]
fn a_misspelt_field_fails() {
    let text = mutated("].measured_force\"", "].measured_forc\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "Plot!force",
            "`measured_forc` is not a field of sea_msgs/ActuatorTelemetry",
        ],
    );
}

#[test]
fn a_field_renamed_in_the_schema_fails() {
    let mut topics = recorded_topics();
    let renamed =
        TELEMETRY_SCHEMA.replace("float64 motor_position\n", "float64 motor_position_m\n");
    assert_ne!(renamed, TELEMETRY_SCHEMA, "the rename matched the schema");
    topics.get_mut(TELEMETRY_TOPIC).unwrap().shape = ros2msg_shape(TELEMETRY_SCHEMA_NAME, &renamed);
    assert_fails(
        LAYOUT,
        &topics,
        &["Plot!position", "`motor_position` is not a field"],
    );
}

#[test]
fn a_topic_the_recorder_does_not_write_fails() {
    let text = mutated(
        "\"topicPath\": \"/sea/info\"",
        "\"topicPath\": \"/sea/infos\"",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "RawMessages!info",
            "topic /sea/infos is not one the recorder writes",
        ],
    );
    let text = mutated(
        "\"topicToRender\": \"/sea/log\"",
        "\"topicToRender\": \"/rosout\"",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &["RosOut!log", "/rosout is not a topic the recorder writes"],
    );
}

#[test]
fn the_log_panel_on_a_topic_that_is_not_a_log_fails() {
    let text = mutated(
        "\"topicToRender\": \"/sea/log\"",
        "\"topicToRender\": \"/sea/info\"",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &["schema sea.DaemonInfo, which the Log panel does not show"],
    );
}

#[test]
fn a_broken_structure_fails() {
    // The first occurrence is the configById key (configById comes first in the file).
    let text = mutated("\"Plot!period\"", "\"Plot!periods\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "panel `Plot!period` is in the layout tree but has no config",
            "panel `Plot!periods` has a config but is not in the layout tree",
        ],
    );
    let text = mutated("\"first\": \"Plot!latency\"", "\"first\": \"Plot!period\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &["panel `Plot!period` is twice in the layout tree"],
    );
    let text = mutated(
        "\"value\": \"/sea/telemetry.timing.period_ns\"",
        "\"path\": \"\"",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &["Plot!period", "a series without a `value`"],
    );
    let text = mutated("\"direction\": \"row\"", "\"direction\": \"diagonal\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &["`direction` must be \"row\" or \"column\""],
    );
}

#[test]
fn an_unknown_panel_type_fails() {
    let text = LAYOUT.replace("RawMessages!info", "Table!info");
    assert_fails(
        &text,
        &recorded_topics(),
        &["panel type `Table` is not one this test knows"],
    );
}

#[test]
fn variables_must_exist_and_suit_the_panel() {
    let text = mutated("\"actuator\": 0\n", "\"actuator_index\": 0\n");
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "variable `$actuator` is not in globalVariables",
            "the slider's variable `actuator` is not in globalVariables",
        ],
    );
    let text = mutated("\"actuator\": 0\n", "\"actuator\": \"knee\"\n");
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "its default \"knee\" is not an integer",
            "the slider's variable `actuator` has default \"knee\"",
        ],
    );
    let text = mutated(".timing.degraded\"", ".actuators[$actuator].state\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &["Indicator!degraded", "does not accept variables"],
    );
}

#[test]
fn values_the_panel_cannot_show_fail() {
    let text = mutated("].state\"", "].measured_force\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &[
            "StateTransitions!state",
            "is float64: State Transitions takes integers",
        ],
    );
    let text = mutated("].command\"", "]\"");
    assert_fails(
        &text,
        &recorded_topics(),
        &["is message sea_msgs/ActuatorTelemetry: a Plot draws numbers"],
    );
    let text = mutated("actuators[$actuator].command", "actuators.command");
    assert_fails(&text, &recorded_topics(), &["index it first"]);
    let text = mutated("actuators[$actuator].command", "actuators[:].command");
    assert_fails(&text, &recorded_topics(), &["gives several values"]);
    let text = mutated(
        "telemetry.timing.compute_ns",
        "telemetry.timing[0].compute_ns",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &["a slice on message sea_msgs/LoopTiming"],
    );
    let text = mutated(
        "\"timestampMethod\": \"receiveTime\"",
        "\"timestampMethod\": \"headerStamp\"",
    );
    assert_fails(
        &text,
        &recorded_topics(),
        &["headerStamp needs a header.stamp field"],
    );
}

#[test]
fn filters_resolve_in_the_element_they_filter() {
    let good = mutated(
        "\"topicPath\": \"/sea/info\"",
        "\"topicPath\": \"/sea/info.actuators[:]{name==\\\"knee\\\"}.units.effort\"",
    );
    assert_eq!(
        check_layout(&good, &recorded_topics()),
        Vec::<String>::new()
    );
    let bad = good.replace("{name==", "{nam==");
    assert_fails(
        &bad,
        &recorded_topics(),
        &["in a filter: `nam` is not a field"],
    );
}

#[test]
fn text_that_is_not_json_fails() {
    assert_fails(
        &LAYOUT[..LAYOUT.len() / 2],
        &recorded_topics(),
        &["the layout is not JSON"],
    );
}

#[test]
fn message_paths_parse_as_foxglove_writes_them() {
    use message_path::{FilterValue, Index};
    let p = parse("/sea/telemetry.actuators[$actuator].measured_force").unwrap();
    assert_eq!(p.topic, "/sea/telemetry");
    assert_eq!(
        p.parts,
        [
            Part::Name("actuators".into()),
            Part::Element(Index::Variable("actuator".into())),
            Part::Name("measured_force".into()),
        ]
    );
    let p = parse("/a/b.c[-1:]{d.e=='x'}.f.@derivative").unwrap();
    assert_eq!(
        p.parts,
        [
            Part::Name("c".into()),
            Part::Range(Some(Index::Literal(-1)), None),
            Part::Filter(vec!["d".into(), "e".into()], FilterValue::Text("x".into())),
            Part::Name("f".into()),
        ]
    );
    assert_eq!(p.modifier.as_deref(), Some("derivative"));
    for bad in [
        "sea/telemetry",
        "/a.",
        "/a.b[",
        "/a.b[x]",
        "/a.b{c=1}",
        "/a.@d.e",
        "/a b",
    ] {
        assert!(parse(bad).is_err(), "`{bad}` is refused");
    }
}
