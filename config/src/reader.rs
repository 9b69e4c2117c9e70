//! Typed access to the spanned TOML document: the low stage's only contact with `toml`.
//!
//! A [`Section`] is one TOML table being read. Every getter names a key the schema knows
//! (so [`Reader::finish`] can report the keys nobody asked for, with a suggestion), records
//! where the value was written in the [`SourceMap`], and reports a value of the wrong type
//! instead of returning it. Getters return `None` for absent or ill-typed values; the high
//! stage tells the two apart with [`SourceMap::locate`].

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::error::ConfigError;
use crate::source::{LineIndex, SourceMap};
use crate::suggest::closest;

/// One TOML table and the keys the schema has asked of it so far.
pub(crate) struct Section<'a> {
    table: &'a DeTable<'a>,
    path: String,
    known: Vec<&'static str>,
    /// Unknown keys of sub-tables, judged when this table's own keys are all known: a key
    /// of this table written after a sub-table's header lands in the sub-table (TOML).
    strays: Vec<Stray<'a>>,
}

/// An unknown key of a sub-table, waiting for its parent's verdict.
struct Stray<'a> {
    key: &'a str,
    is_table: bool,
    location: crate::error::Location,
    table_path: String,
    table_known: Vec<&'static str>,
}

impl Section<'_> {
    /// The field path of this table, e.g. `actuator[0].em`.
    pub(crate) fn path(&self) -> &str {
        &self.path
    }
}

/// Reads one document, collecting locations and errors.
pub(crate) struct Reader<'a> {
    lines: LineIndex<'a>,
    map: SourceMap,
    errors: Vec<ConfigError>,
    /// Lines with a syntax error reported (one per line).
    syntax_lines: std::collections::HashSet<u32>,
}

/// Reads one TOML file's document with `read` (the low stage of a robot file or a drive
/// profile), bounded in size: the raw value, where every field was written, and the errors
/// found so far; or, when `source` is not TOML, every syntax error.
pub(crate) fn read_document<T>(
    source: &str,
    file: &str,
    read: impl for<'a> FnOnce(&mut Reader<'a>, &mut Section<'a>) -> T,
) -> Result<(T, SourceMap, Vec<ConfigError>), crate::ConfigErrors> {
    crate::file::check_len(source.len(), file)?;
    let (document, syntax_errors) = toml::de::DeTable::parse_recoverable(source);
    let mut reader = Reader::new(source, file);
    if !syntax_errors.is_empty() {
        for e in &syntax_errors {
            reader.syntax_error(e.span().map(|s| s.start), e.message());
        }
        let (_, errors) = reader.into_parts();
        return Err(crate::ConfigErrors::collected(errors, file));
    }
    let mut root = reader.root(document.get_ref());
    let raw = read(&mut reader, &mut root);
    reader.finish(root);
    let (map, errors) = reader.into_parts();
    Ok((raw, map, errors))
}

/// Joins a table path and a key: `("", "rt")` → `rt`, `("rt", "rate_hz")` → `rt.rate_hz`.
pub(crate) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

fn type_name(value: &DeValue<'_>) -> &'static str {
    match value {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// A TOML number as `f64`: integers are welcome where a real number is expected.
fn as_number(value: &DeValue<'_>) -> Option<f64> {
    match value {
        DeValue::Float(f) => f.as_str().parse().ok(),
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|i| i as f64),
        _ => None,
    }
}

impl<'a> Reader<'a> {
    pub(crate) fn new(source: &'a str, file: &str) -> Self {
        Self {
            lines: LineIndex::new(source),
            map: SourceMap::new(file),
            errors: Vec::new(),
            syntax_lines: std::collections::HashSet::new(),
        }
    }

    /// The root table of the document as a section with an empty path.
    pub(crate) fn root(&mut self, table: &'a DeTable<'a>) -> Section<'a> {
        // Errors about missing top-level tables point at the start of the file.
        self.map.insert(String::new(), self.lines.locate(0));
        Section {
            table,
            path: String::new(),
            known: Vec::new(),
            strays: Vec::new(),
        }
    }

    /// Reports a TOML syntax error at byte `offset`, unless one was already reported on
    /// that line (the parser's recovery tends to cascade within a line).
    pub(crate) fn syntax_error(&mut self, offset: Option<usize>, message: &str) {
        // An error the parser gives no place (its recursion limit) is the whole file's: at
        // its start, so that every error of a file that was read has a location.
        let at = self.lines.locate(offset.unwrap_or(0));
        if !self.syntax_lines.insert(at.line) {
            return;
        }
        self.errors.push(ConfigError::new(
            self.map.file(),
            Some(at),
            "",
            format!("TOML syntax: {message}"),
        ));
    }

    /// The locations and errors collected so far.
    pub(crate) fn into_parts(self) -> (SourceMap, Vec<ConfigError>) {
        (self.map, self.errors)
    }

    fn record(&mut self, path: &str, value: &Spanned<DeValue<'_>>) {
        let location = self.lines.locate(value.span().start);
        self.map.insert(path.to_owned(), location);
    }

    fn wrong_type(&mut self, path: &str, expected: &str, value: &DeValue<'_>) {
        let message = format!("must be {expected}, got {}", type_name(value));
        self.errors.push(self.map.error(path, message));
    }

    /// The value of `key`, marking the key as known and recording where it was written.
    fn get(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
    ) -> Option<(String, &'a Spanned<DeValue<'a>>)> {
        section.known.push(key);
        let table: &'a DeTable<'a> = section.table;
        let value = table.get(key)?;
        let path = join(&section.path, key);
        self.record(&path, value);
        Some((path, value))
    }

    /// A real number (a TOML float or integer); infinities and NaN are rejected.
    pub(crate) fn number(&mut self, section: &mut Section<'a>, key: &'static str) -> Option<f64> {
        let (path, value) = self.get(section, key)?;
        self.number_value(&path, value)
    }

    fn number_value(&mut self, path: &str, value: &Spanned<DeValue<'_>>) -> Option<f64> {
        match as_number(value.get_ref()) {
            Some(x) if x.is_finite() => Some(x),
            Some(x) => {
                let message = format!("must be a finite number, got {x}");
                self.errors.push(self.map.error(path, message));
                None
            }
            None => {
                self.wrong_type(path, "a number", value.get_ref());
                None
            }
        }
    }

    /// A TOML integer.
    pub(crate) fn integer(&mut self, section: &mut Section<'a>, key: &'static str) -> Option<i64> {
        let (path, value) = self.get(section, key)?;
        match value.get_ref() {
            DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(i) => Some(i),
                Err(_) => {
                    let message = format!("must fit in a 64-bit integer, got {i}");
                    self.errors.push(self.map.error(&path, message));
                    None
                }
            },
            other => {
                self.wrong_type(&path, "an integer", other);
                None
            }
        }
    }

    /// A TOML string.
    pub(crate) fn string(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
    ) -> Option<String> {
        let (path, value) = self.get(section, key)?;
        match value.get_ref() {
            DeValue::String(s) => Some(s.to_string()),
            other => {
                self.wrong_type(&path, "a string", other);
                None
            }
        }
    }

    /// A TOML boolean.
    pub(crate) fn boolean(&mut self, section: &mut Section<'a>, key: &'static str) -> Option<bool> {
        let (path, value) = self.get(section, key)?;
        match value.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            other => {
                self.wrong_type(&path, "true or false", other);
                None
            }
        }
    }

    /// An array of numbers; each element's location is recorded as `key[i]`.
    pub(crate) fn numbers(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
    ) -> Option<Vec<f64>> {
        let (path, value) = self.get(section, key)?;
        let DeValue::Array(array) = value.get_ref() else {
            self.wrong_type(&path, "an array of numbers", value.get_ref());
            return None;
        };
        let mut numbers = Vec::with_capacity(array.len());
        for (i, element) in array.iter().enumerate() {
            let element_path = format!("{path}[{i}]");
            self.record(&element_path, element);
            numbers.push(self.number_value(&element_path, element));
        }
        numbers.into_iter().collect()
    }

    /// An array of strings; each element's location is recorded as `key[i]`.
    pub(crate) fn strings(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
    ) -> Option<Vec<String>> {
        let (path, value) = self.get(section, key)?;
        let DeValue::Array(array) = value.get_ref() else {
            self.wrong_type(&path, "an array of strings", value.get_ref());
            return None;
        };
        let mut strings = Vec::with_capacity(array.len());
        for (i, element) in array.iter().enumerate() {
            let element_path = format!("{path}[{i}]");
            self.record(&element_path, element);
            match element.get_ref() {
                DeValue::String(s) => strings.push(Some(s.to_string())),
                other => {
                    self.wrong_type(&element_path, "a string", other);
                    strings.push(None);
                }
            }
        }
        strings.into_iter().collect()
    }

    /// A two-element array of numbers, e.g. `[-0.1, 0.1]`.
    pub(crate) fn pair(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
        what: &str,
    ) -> Option<[f64; 2]> {
        let (path, value) = self.get(section, key)?;
        self.pair_value(&path, value, what)
    }

    fn pair_value(
        &mut self,
        path: &str,
        value: &Spanned<DeValue<'_>>,
        what: &str,
    ) -> Option<[f64; 2]> {
        let expected = format!("a pair of numbers {what}");
        let DeValue::Array(array) = value.get_ref() else {
            self.wrong_type(path, &expected, value.get_ref());
            return None;
        };
        if array.len() != 2 {
            let message = format!("must be {expected}, got an array of {}", array.len());
            self.errors.push(self.map.error(path, message));
            return None;
        }
        let first = self.number_value(path, &array[0]);
        let second = self.number_value(path, &array[1]);
        Some([first?, second?])
    }

    /// An array of pairs of numbers, e.g. a spring curve; element `i` is located as `key[i]`.
    pub(crate) fn pairs(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
        what: &str,
    ) -> Option<Vec<[f64; 2]>> {
        let (path, value) = self.get(section, key)?;
        let DeValue::Array(array) = value.get_ref() else {
            let expected = format!("an array of pairs {what}");
            self.wrong_type(&path, &expected, value.get_ref());
            return None;
        };
        let mut pairs = Vec::with_capacity(array.len());
        for (i, element) in array.iter().enumerate() {
            let element_path = format!("{path}[{i}]");
            self.record(&element_path, element);
            pairs.push(self.pair_value(&element_path, element, what));
        }
        pairs.into_iter().collect()
    }

    /// A sub-table, written as `[parent.key]` or inline as `key = { … }`.
    pub(crate) fn section(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
    ) -> Option<Section<'a>> {
        let (path, value) = self.get(section, key)?;
        match value.get_ref() {
            DeValue::Table(table) => Some(Section {
                table,
                path,
                known: Vec::new(),
                strays: Vec::new(),
            }),
            other => {
                self.wrong_type(&path, &format!("a table ([{}])", header(&path)), other);
                None
            }
        }
    }

    /// An array of tables (`[[key]]`); element `i` has the path `key[i]`. At most
    /// `at_most` are read: past them one error, at the first left unread, says how many
    /// there are and `why` there may be no more.
    pub(crate) fn sections(
        &mut self,
        section: &mut Section<'a>,
        key: &'static str,
        at_most: usize,
        why: &str,
    ) -> Vec<Section<'a>> {
        let Some((path, value)) = self.get(section, key) else {
            return Vec::new();
        };
        let DeValue::Array(array) = value.get_ref() else {
            self.wrong_type(
                &path,
                &format!("an array of tables ([[{path}]])"),
                value.get_ref(),
            );
            return Vec::new();
        };
        if let Some(first_unread) = array.get(at_most) {
            let unread_path = format!("{path}[{at_most}]");
            self.record(&unread_path, first_unread);
            let unread = match array.len() - at_most - 1 {
                0 => "this one was".to_owned(),
                n => format!("this one and the {n} after it were"),
            };
            let message = format!(
                "{} [[{path}]] tables, more than the {at_most} a robot file may have ({why}); \
                 {unread} not read",
                array.len(),
            );
            let error = self.map.error(&unread_path, message).stopped_reading();
            self.errors.push(error);
        }
        let mut sections = Vec::with_capacity(array.len().min(at_most));
        for (i, element) in array.iter().take(at_most).enumerate() {
            let element_path = format!("{path}[{i}]");
            self.record(&element_path, element);
            match element.get_ref() {
                DeValue::Table(table) => sections.push(Section {
                    table,
                    path: element_path,
                    known: Vec::new(),
                    strays: Vec::new(),
                }),
                other => self.wrong_type(&element_path, &format!("a table ([[{path}]])"), other),
            }
        }
        sections
    }

    /// Finishes a sub-table read through `parent`: its unknown keys wait for the parent's
    /// [`Reader::finish`], which knows whether they are the parent's keys in the wrong place.
    pub(crate) fn finish_child(&mut self, child: Section<'a>, parent: &mut Section<'a>) {
        for (key, value) in child.table.iter() {
            let name: &'a str = key.get_ref();
            if child.known.contains(&name) {
                continue;
            }
            parent.strays.push(Stray {
                key: name,
                is_table: value.get_ref().is_table(),
                location: self.lines.locate(key.span().start),
                table_path: child.path.clone(),
                table_known: child.known.clone(),
            });
        }
        parent.strays.extend(child.strays);
    }

    /// Reports every key of `section` the schema did not ask for, with a suggestion when a
    /// known key is close, or else the list of valid keys; and the strays of its sub-tables.
    pub(crate) fn finish(&mut self, section: Section<'a>) {
        for (key, value) in section.table.iter() {
            let name: &str = key.get_ref();
            if section.known.contains(&name) {
                continue;
            }
            let location = self.lines.locate(key.span().start);
            let is_table = value.get_ref().is_table();
            self.unknown(&section.path, &section.known, name, is_table, location);
        }
        for stray in section.strays {
            if section.known.contains(&stray.key) {
                self.misplaced(&section.path, stray);
            } else {
                let Stray {
                    key,
                    is_table,
                    location,
                    table_path,
                    table_known,
                } = stray;
                self.unknown(&table_path, &table_known, key, is_table, location);
            }
        }
    }

    /// An unknown key of the table at `table_path`. A suggested key that is absent is
    /// marked as written (at the typo), so it is not also reported missing.
    fn unknown(
        &mut self,
        table_path: &str,
        known: &[&'static str],
        key: &str,
        is_table: bool,
        location: crate::error::Location,
    ) {
        let what = if is_table {
            "unknown table"
        } else {
            "unknown key"
        };
        let message = match closest(key, known) {
            Some(suggestion) => {
                let suggested = join(table_path, suggestion);
                if self.map.locate(&suggested).is_none() {
                    self.map.insert(suggested, location);
                }
                format!("{what}, did you mean `{suggestion}`?")
            }
            None => format!("{what}; valid keys here: {}", known.join(", ")),
        };
        let path = join(table_path, key);
        self.errors.push(ConfigError::new(
            self.map.file(),
            Some(location),
            path,
            message,
        ));
    }

    /// A key of the table at `parent_path` written after a sub-table's header, so TOML put
    /// it into the sub-table. Marks the parent's key as written so it is not also missing.
    fn misplaced(&mut self, parent_path: &str, stray: Stray<'_>) {
        let parent_header = if parent_path.ends_with(']') {
            format!("[[{}]]", header(parent_path))
        } else {
            format!("[{}]", header(parent_path))
        };
        let child_header = format!("[{}]", header(&stray.table_path));
        let intended = join(parent_path, stray.key);
        if self.map.locate(&intended).is_none() {
            self.map.insert(intended, stray.location);
        }
        let message = format!(
            "belongs to {parent_header}, not to {child_header}: a key after a table header \
             goes into that table; move it above {child_header}"
        );
        let path = join(&stray.table_path, stray.key);
        self.errors.push(ConfigError::new(
            self.map.file(),
            Some(stray.location),
            path,
            message,
        ));
    }
}

/// The TOML header spelling of a table path: `actuator[0].spring` → `actuator.spring`.
fn header(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for ch in path.chars() {
        match ch {
            '[' => in_index = true,
            ']' => in_index = false,
            _ if !in_index => out.push(ch),
            _ => {}
        }
    }
    out
}
