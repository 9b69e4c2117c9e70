//! The part of a drive's EDS (CiA 306 electronic data sheet, an INI file) a profile is checked
//! against: which objects exist, their data type, access and whether they may be mapped.
//!
//! Object sections are named by their index in hex (`[6041]`) and sub-objects as
//! `[1018sub1]`; a `[6041]` section without sub-objects is the object's subindex 0 (a VAR).
//! Other sections (`[FileInfo]`, `[MandatoryObjects]`, …) are not needed here and skipped.

use std::collections::BTreeMap;

use sea_protocol::pdo_map::Width;
use sea_protocol::sdo::ObjectAddr;

/// What the EDS says of one (sub-)object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdsObject {
    /// Its `ParameterName`.
    pub name: String,
    /// Its `DataType` (CiA 301 table 44: 0x0002 INTEGER8 … 0x0007 UNSIGNED32).
    pub data_type: u16,
    /// Its `AccessType`, lower case (`ro`, `wo`, `rw`, `rwr`, `rww`, `const`).
    pub access: String,
    /// Its `PDOMapping`.
    pub pdo_mapping: bool,
}

impl EdsObject {
    /// Width and signedness of an integer data type, as a PDO entry carries it.
    pub fn width(&self) -> Option<(Width, bool)> {
        Some(match self.data_type {
            0x0002 => (Width::Bits8, true),
            0x0003 => (Width::Bits16, true),
            0x0004 => (Width::Bits32, true),
            0x0005 => (Width::Bits8, false),
            0x0006 => (Width::Bits16, false),
            0x0007 => (Width::Bits32, false),
            _ => return None,
        })
    }

    /// Whether the drive lets it be read.
    pub fn readable(&self) -> bool {
        self.access != "wo"
    }

    /// Whether the drive lets it be written.
    pub fn writable(&self) -> bool {
        matches!(self.access.as_str(), "rw" | "wo" | "rwr" | "rww")
    }
}

/// A drive's dictionary as its EDS describes it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Eds {
    objects: BTreeMap<ObjectAddr, EdsObject>,
}

/// `6041` → (0x6041, none); `1018sub1` → (0x1018, 1); anything else → none.
fn section_addr(name: &str) -> Option<(u16, Option<u8>)> {
    let lower = name.to_ascii_lowercase();
    let (index, sub) = match lower.split_once("sub") {
        Some((i, s)) => (i, Some(u8::from_str_radix(s, 16).ok()?)),
        None => (lower.as_str(), None),
    };
    if index.len() != 4 {
        return None;
    }
    Some((u16::from_str_radix(index, 16).ok()?, sub))
}

/// An EDS integer: `0x…` hex, or decimal (CiA 306 §4.6.2; `$NODEID+` forms are not types).
fn integer(text: &str) -> Option<u32> {
    let t = text.trim();
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

impl Eds {
    /// Parses an EDS's text; an error says which line is not INI.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut sections: Vec<(String, BTreeMap<String, String>)> = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with(';') || line.starts_with('#') {
                continue;
            }
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                sections.push((name.trim().to_owned(), BTreeMap::new()));
            } else if let (Some((key, value)), Some((_, keys))) =
                (line.split_once('='), sections.last_mut())
            {
                keys.insert(key.trim().to_ascii_lowercase(), value.trim().to_owned());
            } else {
                return Err(format!(
                    "line {}: neither a [section] nor key=value in a section",
                    n + 1
                ));
            }
        }
        let has_subs: Vec<u16> = sections
            .iter()
            .filter_map(|(name, _)| match section_addr(name) {
                Some((index, Some(_))) => Some(index),
                _ => None,
            })
            .collect();
        let mut objects = BTreeMap::new();
        for (name, keys) in &sections {
            let Some((index, sub)) = section_addr(name) else {
                continue;
            };
            let sub = match sub {
                Some(s) => s,
                // A record or array's own section describes no value.
                None if has_subs.contains(&index) => continue,
                None => 0,
            };
            let get = |k: &str| keys.get(k).map(String::as_str).unwrap_or("");
            objects.insert(
                ObjectAddr::new(index, sub),
                EdsObject {
                    name: get("parametername").to_owned(),
                    data_type: integer(get("datatype")).unwrap_or(0) as u16,
                    access: get("accesstype").to_ascii_lowercase(),
                    pdo_mapping: integer(get("pdomapping")).unwrap_or(0) != 0,
                },
            );
        }
        Ok(Self { objects })
    }

    /// The (sub-)object at `addr`, if the drive has it.
    pub fn object(&self, addr: ObjectAddr) -> Option<&EdsObject> {
        self.objects.get(&addr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EDS: &str = "\
[FileInfo]
FileName=x.eds

[1018]
ParameterName=Identity
ObjectType=0x9
SubNumber=2

[1018sub0]
ParameterName=Highest sub-index
DataType=0x0005
AccessType=ro

[1018sub1]
ParameterName=Vendor-ID
DataType=0x0007
AccessType=ro

[6041]
ParameterName=Statusword
ObjectType=0x7
DataType=0x0006
AccessType=ro
PDOMapping=1

[6071]
ParameterName=Target torque
DataType=0x0003
AccessType=rww
PDOMapping=1
";

    #[test]
    fn objects_subobjects_types_and_access() {
        let eds = Eds::parse(EDS).unwrap();
        let sw = eds.object(ObjectAddr::new(0x6041, 0)).unwrap();
        assert_eq!(sw.name, "Statusword");
        assert_eq!(sw.width(), Some((Width::Bits16, false)));
        assert!(sw.pdo_mapping && sw.readable() && !sw.writable());
        let tt = eds.object(ObjectAddr::new(0x6071, 0)).unwrap();
        assert_eq!(tt.width(), Some((Width::Bits16, true)));
        assert!(tt.writable());
        assert_eq!(
            eds.object(ObjectAddr::new(0x1018, 1)).unwrap().data_type,
            0x0007
        );
        // The record's own section is no value.
        assert_eq!(eds.object(ObjectAddr::new(0x1018, 2)), None);
        assert_eq!(eds.object(ObjectAddr::new(0x2000, 0)), None);
    }

    #[test]
    fn a_line_that_is_not_ini_is_named() {
        assert_eq!(
            Eds::parse("[6041]\nDataType=0x0006\nnonsense\n"),
            Err("line 3: neither a [section] nor key=value in a section".to_owned())
        );
    }
}
