//! Where each field of the robot file is: byte offsets to lines and columns, and the map
//! from field paths (`actuator[0].em.motor_mass`) to locations kept in the validated config.

use std::collections::BTreeMap;

use crate::error::{ConfigError, Location};

/// Turns byte offsets into 1-based line/column positions, each in O(log lines): the
/// characters before every byte are counted once, so a file with many errors on one long
/// line costs no more than one with them spread out.
pub(crate) struct LineIndex<'s> {
    source: &'s str,
    line_starts: Vec<usize>,
    /// `chars_before[i]`: characters in `source[..i]`, for every byte offset `i` (and the
    /// end). 4 bytes per byte of a file of at most [`crate::MAX_FILE_BYTES`].
    chars_before: Vec<u32>,
}

impl<'s> LineIndex<'s> {
    pub(crate) fn new(source: &'s str) -> Self {
        let line_starts = std::iter::once(0)
            .chain(source.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        let mut chars_before = Vec::with_capacity(source.len() + 1);
        let mut count = 0u32;
        for &b in source.as_bytes() {
            chars_before.push(count);
            // Every byte but a UTF-8 continuation byte starts a character.
            if b & 0xC0 != 0x80 {
                count = count.saturating_add(1);
            }
        }
        chars_before.push(count);
        Self {
            source,
            line_starts,
            chars_before,
        }
    }

    /// The location of byte `offset` (clamped to the source; snapped back to a char boundary).
    pub(crate) fn locate(&self, offset: usize) -> Location {
        let mut offset = offset.min(self.source.len());
        while !self.source.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.line_starts.partition_point(|&start| start <= offset);
        let start = self.line_starts[line - 1];
        let column = self.chars_before[offset] - self.chars_before[start] + 1;
        Location {
            line: to_u32(line),
            column,
        }
    }
}

fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// Field path → location of its value (or of its table header), for one file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub(crate) struct SourceMap {
    file: String,
    locations: BTreeMap<String, Location>,
}

impl SourceMap {
    pub(crate) fn new(file: &str) -> Self {
        Self {
            file: file.to_owned(),
            locations: BTreeMap::new(),
        }
    }

    pub(crate) fn file(&self) -> &str {
        &self.file
    }

    pub(crate) fn insert(&mut self, path: String, location: Location) {
        self.locations.insert(path, location);
    }

    /// The location of exactly this path, if it was written in the file.
    pub(crate) fn locate(&self, path: &str) -> Option<Location> {
        self.locations.get(path).copied()
    }

    /// The location of this path, or of the nearest enclosing table or array element that
    /// was written in the file (a missing key is reported at its table's header).
    pub(crate) fn locate_nearest(&self, path: &str) -> Option<Location> {
        let mut path = path;
        loop {
            if let Some(location) = self.locate(path) {
                return Some(location);
            }
            path = parent(path)?;
        }
    }

    /// An error about `path`, located at it or at its nearest written ancestor.
    pub(crate) fn error(&self, path: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::new(&self.file, self.locate_nearest(path), path, message)
    }
}

/// `a.b[2].c` → `a.b[2]` → `a.b` → `a` → `` (the file itself) → none.
fn parent(path: &str) -> Option<&str> {
    if path.is_empty() {
        return None;
    }
    if let Some(stripped) = path.strip_suffix(']') {
        let open = stripped.rfind('[')?;
        return Some(&path[..open]);
    }
    Some(path.rfind('.').map_or("", |dot| &path[..dot]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_index_counts_lines_and_characters() {
        let index = LineIndex::new("ab\nµx = 1\n");
        assert_eq!(index.locate(0), Location { line: 1, column: 1 });
        assert_eq!(index.locate(3), Location { line: 2, column: 1 });
        // 'µ' is two bytes: byte 5 is the 'x', the second character of line 2.
        assert_eq!(index.locate(5), Location { line: 2, column: 2 });
        // Inside 'µ' snaps back to its start; past the end clamps.
        assert_eq!(index.locate(4), Location { line: 2, column: 1 });
        assert_eq!(index.locate(99), Location { line: 3, column: 1 });
    }

    #[test]
    fn nearest_location_walks_up_the_path() {
        let mut map = SourceMap::new("f.toml");
        let at = Location { line: 4, column: 1 };
        map.insert("actuator[1]".into(), at);
        assert_eq!(map.locate("actuator[1].em.motor_mass"), None);
        assert_eq!(map.locate_nearest("actuator[1].em.motor_mass"), Some(at));
        assert_eq!(map.locate_nearest("actuator[0].em"), None);
        assert_eq!(parent("a.b[2]"), Some("a.b"));
        assert_eq!(parent("a"), Some(""));
        assert_eq!(parent(""), None);
    }
}
