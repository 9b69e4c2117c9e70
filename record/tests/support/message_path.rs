//! Foxglove message paths and the shapes of the messages they point into, for checking a
//! Foxglove layout against what the recorder writes (tests/foxglove_layout.rs).
//!
//! The path grammar is Foxglove Studio's `packages/message-path/src/grammar.ne` (the same file
//! in its fork Lichtblick): `topic(.name[slice]{filter})*(.@modifier)?`, a slice being `[i]`,
//! `[$var]` or a range `[a:b]`, a filter `{a.b==value}` with an integer, quoted string,
//! `true`, `false` or `$var`. Quoted topic and field names (`"…"`) are not accepted here:
//! sead's names never need them, so one in a layout is a mistake worth a message.
//!
//! A [`Shape`] is a message type flattened into nested fields, built from either schema
//! encoding the recorder writes: ros2msg text (`sea_msgs/msg/Telemetry`) or a JSON Schema
//! (`/sea/info`).

use std::collections::BTreeMap;

/// An array index in a slice: a literal or a layout variable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Index {
    /// `[3]`, `[-1]`.
    Literal(i64),
    /// `[$name]`.
    Variable(String),
}

/// A value compared in a filter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FilterValue {
    /// An integer.
    Integer(i64),
    /// A quoted string.
    Text(String),
    /// `true` or `false`.
    Bool(bool),
    /// `$name`.
    Variable(String),
}

/// One element of a message path after its topic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Part {
    /// `.name`: a field.
    Name(String),
    /// `[i]`: one array element.
    Element(Index),
    /// `[a:b]`, `[:]`: several array elements (both ends optional).
    Range(Option<Index>, Option<Index>),
    /// `{a.b==value}`: keep the elements whose field `a.b` equals the value.
    Filter(Vec<String>, FilterValue),
}

/// A parsed message path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MessagePath {
    /// The topic, e.g. `/sea/telemetry`.
    pub topic: String,
    /// The fields, slices and filters after it.
    pub parts: Vec<Part>,
    /// A trailing `.@name` (Plot's `derivative` and math modifiers).
    pub modifier: Option<String>,
}

impl MessagePath {
    /// The names of the variables the path uses, with whether each is an array index.
    pub fn variables(&self) -> Vec<(&str, bool)> {
        let mut out = Vec::new();
        for part in &self.parts {
            let indexes: Vec<&Index> = match part {
                Part::Element(i) => vec![i],
                Part::Range(a, b) => a.iter().chain(b.iter()).collect(),
                Part::Filter(_, FilterValue::Variable(v)) => {
                    out.push((v.as_str(), false));
                    vec![]
                }
                Part::Name(_) | Part::Filter(..) => vec![],
            };
            for i in indexes {
                if let Index::Variable(v) = i {
                    out.push((v.as_str(), true));
                }
            }
        }
        out
    }

    /// Whether a range or a filter can make the path yield several values.
    pub fn is_multi(&self) -> bool {
        self.parts
            .iter()
            .any(|p| matches!(p, Part::Range(..) | Part::Filter(..)))
    }
}

/// Characters of an `id` in the grammar.
fn is_id(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// A cursor over the path text; errors name the offset.
struct Cursor<'a> {
    text: &'a str,
    pos: usize,
}

impl Cursor<'_> {
    fn rest(&self) -> &str {
        &self.text[self.pos..]
    }
    fn eat(&mut self, token: &str) -> bool {
        let found = self.rest().starts_with(token);
        if found {
            self.pos += token.len();
        }
        found
    }
    fn expect(&mut self, token: &str) -> Result<(), String> {
        if self.eat(token) {
            Ok(())
        } else {
            Err(self.error(&format!("`{token}` expected")))
        }
    }
    fn error(&self, what: &str) -> String {
        format!("{what} at byte {} of `{}`", self.pos, self.text)
    }
    fn id(&mut self) -> Result<String, String> {
        let len = self.rest().find(|c| !is_id(c)).unwrap_or(self.rest().len());
        if len == 0 {
            return Err(self.error("a name ([A-Za-z0-9_-]) expected"));
        }
        let id = self.rest()[..len].to_owned();
        self.pos += len;
        Ok(id)
    }
    fn integer(&mut self) -> Result<i64, String> {
        let start = self.pos;
        self.eat("-");
        let digits = self
            .rest()
            .find(|c: char| !c.is_ascii_digit())
            .unwrap_or(self.rest().len());
        self.pos += digits;
        self.text[start..self.pos]
            .parse()
            .map_err(|_| self.error("an integer expected"))
    }
    fn index(&mut self) -> Result<Index, String> {
        if self.eat("$") {
            Ok(Index::Variable(self.id()?))
        } else {
            Ok(Index::Literal(self.integer()?))
        }
    }
    fn slice(&mut self) -> Result<Part, String> {
        let start = if self.rest().starts_with(':') {
            None
        } else {
            Some(self.index()?)
        };
        if !self.eat(":") {
            self.expect("]")?;
            return start
                .map(Part::Element)
                .ok_or_else(|| self.error("an index expected"));
        }
        let end = if self.rest().starts_with(']') {
            None
        } else {
            Some(self.index()?)
        };
        self.expect("]")?;
        Ok(Part::Range(start, end))
    }
    fn filter(&mut self) -> Result<Part, String> {
        let mut path = vec![self.id()?];
        while self.eat(".") {
            path.push(self.id()?);
        }
        self.expect("==")?;
        let value = if self.eat("$") {
            FilterValue::Variable(self.id()?)
        } else if self.eat("true") {
            FilterValue::Bool(true)
        } else if self.eat("false") {
            FilterValue::Bool(false)
        } else if let Some(quote) = ['"', '\'']
            .into_iter()
            .find(|q| self.rest().starts_with(*q))
        {
            self.pos += 1;
            let len = self
                .rest()
                .find(quote)
                .ok_or_else(|| self.error("an unterminated string"))?;
            let text = self.rest()[..len].to_owned();
            self.pos += len + 1;
            FilterValue::Text(text)
        } else {
            FilterValue::Integer(self.integer()?)
        };
        self.expect("}")?;
        Ok(Part::Filter(path, value))
    }
}

/// Parses a message path; the error says what is wrong and where.
pub fn parse(text: &str) -> Result<MessagePath, String> {
    let mut c = Cursor { text, pos: 0 };
    if !c.rest().starts_with('/') {
        return Err(c.error("a topic starting with `/` expected (quoted topics not accepted)"));
    }
    let topic_len = c
        .rest()
        .find(|ch| !(is_id(ch) || ch == '/'))
        .unwrap_or(c.rest().len());
    let topic = c.rest()[..topic_len].to_owned();
    c.pos += topic_len;
    let mut parts = Vec::new();
    let mut modifier = None;
    while !c.rest().is_empty() {
        if c.eat(".@") {
            modifier = Some(c.id()?);
            if !c.rest().is_empty() {
                return Err(c.error("nothing may follow a `.@` modifier"));
            }
        } else if c.eat(".") {
            parts.push(Part::Name(c.id()?));
            if c.eat("[") {
                parts.push(c.slice()?);
            }
            if c.eat("{") {
                parts.push(c.filter()?);
            }
        } else if c.eat("{") {
            parts.push(c.filter()?);
        } else {
            return Err(c.error("`.name`, `{filter}` or `.@modifier` expected"));
        }
    }
    Ok(MessagePath {
        topic,
        parts,
        modifier,
    })
}

/// A field's type, flattened: what a path can reach.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A primitive, by its schema's name (`float64`, `uint8`, `integer`, `string`, …).
    Primitive(String),
    /// A nested message or object: its fields in order.
    Message(String, Vec<(String, Shape)>),
    /// An array of elements of one shape.
    Array(Box<Shape>),
}

impl Shape {
    /// A short description for messages.
    pub fn describe(&self) -> String {
        match self {
            Shape::Primitive(p) => p.clone(),
            Shape::Message(name, _) => format!("message {name}"),
            Shape::Array(e) => format!("array of {}", e.describe()),
        }
    }
}

/// The ros2msg primitive types (ROS 2 `rosidl` interface definition).
const ROS2_PRIMITIVES: [&str; 15] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// One field line of a ros2msg definition, before its type is resolved.
struct RawField {
    type_name: String,
    is_array: bool,
    name: String,
}

/// Parses one field line (comments already removed): `type name [default]`, the type with an
/// optional `[]`, `[N]` or `[<=N]` suffix and a string type with an optional `<=N` bound.
/// Constants (`type NAME=value`) give `None`.
fn ros2_field(line: &str) -> Result<Option<RawField>, String> {
    let mut words = line.split_whitespace();
    let (Some(ty), Some(name)) = (words.next(), words.next()) else {
        return Err(format!("`{line}`: `type name` expected"));
    };
    if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
        return Ok(None);
    }
    let (base, is_array) = match ty.find('[') {
        Some(open) => {
            let bound = &ty[open + 1..];
            let bound = bound
                .strip_suffix(']')
                .ok_or_else(|| format!("`{line}`: `]` expected after the array bound"))?;
            let n = bound.strip_prefix("<=").unwrap_or(bound);
            if !n.is_empty() && n.parse::<u64>().is_err() {
                return Err(format!("`{line}`: array bound `{bound}` is not a number"));
            }
            (&ty[..open], true)
        }
        None => (ty, false),
    };
    // Bounded strings: `string<=10`.
    let base = base.split("<=").next().unwrap_or(base);
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!(
            "`{line}`: field name `{name}` is not a ros2msg name"
        ));
    }
    Ok(Some(RawField {
        type_name: base.to_owned(),
        is_array,
        name: name.to_owned(),
    }))
}

/// `pkg/msg/Type` and `pkg/Type` name the same type: keep the short form.
fn short_type_name(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

/// Builds the shape of a ros2msg schema as rosbag2 and Foxglove write it: the top-level
/// definition, then each dependency after a line of `=` as `MSG: pkg/Type` and its fields.
/// `schema_name` (`pkg/msg/Type`) gives the package a bare type name is looked up in.
pub fn ros2msg_shape(schema_name: &str, text: &str) -> Result<Shape, String> {
    let mut sections: Vec<(String, Vec<RawField>)> = vec![(short_type_name(schema_name), vec![])];
    for (n, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            sections.push((String::new(), vec![]));
            continue;
        }
        let (name, fields) = sections.last_mut().expect("at least the top-level section");
        if let Some(dep) = line.strip_prefix("MSG:") {
            if !name.is_empty() || !fields.is_empty() {
                return Err(format!("line {}: `MSG:` must open a section", n + 1));
            }
            *name = short_type_name(dep.trim());
            continue;
        }
        if name.is_empty() {
            return Err(format!("line {}: a section without its `MSG:` line", n + 1));
        }
        if let Some(field) = ros2_field(line).map_err(|e| format!("line {}: {e}", n + 1))? {
            fields.push(field);
        }
    }
    let defs: BTreeMap<String, Vec<RawField>> = sections.into_iter().collect();
    expand(&short_type_name(schema_name), &defs, &mut Vec::new())
}

/// The shape of the ros2msg type `name` among `defs`; `stack` holds the types being
/// expanded, to refuse a type that contains itself.
fn expand(
    name: &str,
    defs: &BTreeMap<String, Vec<RawField>>,
    stack: &mut Vec<String>,
) -> Result<Shape, String> {
    if stack.iter().any(|s| s == name) {
        return Err(format!(
            "type {name} contains itself ({})",
            stack.join(" → ")
        ));
    }
    let fields = defs.get(name).ok_or_else(|| {
        format!(
            "type {name} is used but not defined (defined: {})",
            defs.keys().cloned().collect::<Vec<_>>().join(", ")
        )
    })?;
    let package = name.split('/').next().unwrap_or("");
    stack.push(name.to_owned());
    let mut out = Vec::new();
    for f in fields {
        let element = if ROS2_PRIMITIVES.contains(&f.type_name.as_str()) {
            Shape::Primitive(f.type_name.clone())
        } else {
            let full = if f.type_name.contains('/') {
                short_type_name(&f.type_name)
            } else {
                format!("{package}/{}", f.type_name)
            };
            expand(&full, defs, stack)?
        };
        let shape = if f.is_array {
            Shape::Array(Box::new(element))
        } else {
            element
        };
        out.push((f.name.clone(), shape));
    }
    stack.pop();
    Ok(Shape::Message(name.to_owned(), out))
}

/// Builds the shape of a JSON Schema (the subset the recorder writes: `type` a name or a list
/// of names with `null`, `properties`, `items`).
pub fn json_schema_shape(name: &str, schema: &serde_json::Value) -> Result<Shape, String> {
    let ty = match &schema["type"] {
        serde_json::Value::String(t) => t.as_str(),
        serde_json::Value::Array(types) => {
            let mut non_null = types
                .iter()
                .filter_map(|t| t.as_str())
                .filter(|t| *t != "null");
            match (non_null.next(), non_null.next()) {
                (Some(t), None) => t,
                _ => return Err(format!("{name}: `type` {types:?} is not one type or null")),
            }
        }
        other => return Err(format!("{name}: `type` missing or not a name ({other})")),
    };
    match ty {
        "object" => {
            let props = schema["properties"]
                .as_object()
                .ok_or_else(|| format!("{name}: an object without `properties`"))?;
            let fields = props
                .iter()
                .map(|(k, v)| Ok((k.clone(), json_schema_shape(&format!("{name}.{k}"), v)?)))
                .collect::<Result<Vec<_>, String>>()?;
            Ok(Shape::Message(name.to_owned(), fields))
        }
        "array" => Ok(Shape::Array(Box::new(json_schema_shape(
            &format!("{name}[]"),
            &schema["items"],
        )?))),
        "integer" | "number" | "boolean" | "string" => Ok(Shape::Primitive(ty.to_owned())),
        other => Err(format!("{name}: JSON Schema type `{other}` not handled")),
    }
}

/// The field `name` of a message shape.
fn field<'a>(shape: &'a Shape, name: &str) -> Result<&'a Shape, String> {
    match shape {
        Shape::Message(type_name, fields) => fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s)
            .ok_or_else(|| {
                format!(
                    "`{name}` is not a field of {type_name} (its fields: {})",
                    fields
                        .iter()
                        .map(|(n, _)| n.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }),
        Shape::Array(_) => Err(format!(
            "`.{name}` on an array: index it first (`[0]`, `[$variable]`)"
        )),
        other => Err(format!(
            "`.{name}` on {}, which has no fields",
            other.describe()
        )),
    }
}

/// What `parts` reach in a message of `shape`: the shape at the end of the path. A name
/// must be a field of the message it follows; a slice must follow an array (and an array
/// must be sliced before a name); a filter applies to the elements of a sliced array, and
/// its field path must reach a primitive.
pub fn resolve<'a>(shape: &'a Shape, parts: &[Part]) -> Result<&'a Shape, String> {
    let mut at = shape;
    for part in parts {
        at = match part {
            Part::Name(name) => field(at, name)?,
            Part::Element(_) | Part::Range(..) => match at {
                Shape::Array(element) => element,
                other => return Err(format!("a slice on {}, not an array", other.describe())),
            },
            Part::Filter(path, _) => {
                let mut target = at;
                for name in path {
                    target = field(target, name).map_err(|e| format!("in a filter: {e}"))?;
                }
                if !matches!(target, Shape::Primitive(_)) {
                    return Err(format!(
                        "filter field `{}` is {}, not a primitive",
                        path.join("."),
                        target.describe()
                    ));
                }
                at
            }
        };
    }
    Ok(at)
}
