//! EDS files (CiA 306 electronic data sheets, the INI format every CANopen tool reads) of the
//! drives sea-sim emulates, generated from the node's object dictionary: the reference
//! dictionary ([`sea_protocol::reference_node::OBJECT_DICTIONARY`], the objects of the kind
//! as [`rn::has_object`] says), the string objects ([`od::string_objects`]) and the emulator's
//! fault injection object ([`od::INJECT_FAULT`]). Shipped as
//! `profiles/sea-reference-<kind>.eds`; a test keeps the shipped files equal to these.
//!
//! Classic CAN only: an EDS of CiA 306 4.0 has no notion of a CAN FD frame. On a CAN FD bus
//! the same node differs only in its default maps: TPDO1 carries more entries (0x1A00
//! subindices up to 8, [`DriveKind::tpdo`] with [`PdoFormat::Fd`]) and RPDO1 its FD map.
//!
//! Values: constants and parameters their reference default; the PDO COB-IDs relative to
//! the node id (`$NODEID+0x180`); the drive's live values (statusword, positions, …) 0, the
//! value of a drive that has not started; the serial number (0x1018:04) 0, as each emulated
//! node's comes from its actuator's name. The robot file also sets 0x1006, 0x2003, 0x2102 and
//! 0x6072 per node; the EDS gives the reference defaults.

use std::fmt::Write as _;

use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::{
    self as rn, Access, DataType, DriveKind, OBJECT_DICTIONARY, REFERENCE_REVISION,
    REFERENCE_VENDOR_ID, Value,
};
use sea_protocol::sdo::ObjectAddr;

use crate::od;

/// The file name of the EDS of `kind`: `sea-reference-<kind>.eds`.
pub fn file_name(kind: DriveKind) -> String {
    format!("sea-reference-{}.eds", od::kind_slug(kind))
}

/// One object as the EDS describes it.
struct Object {
    addr: ObjectAddr,
    name: String,
    /// CiA 301 data type code.
    data_type: u16,
    access: &'static str,
    mappable: bool,
    default: String,
}

/// A name in ASCII (EDS files are read as ASCII or Latin-1 by many tools): µ as u, ‰ as
/// "permille".
fn ascii(name: &str) -> String {
    name.replace('µ', "u").replace('‰', "permille")
}

/// CiA 301 table 44 codes of the types the node uses.
const fn type_code(data_type: DataType) -> u16 {
    match data_type {
        DataType::Integer8 => 0x0002,
        DataType::Integer16 => 0x0003,
        DataType::Integer32 => 0x0004,
        DataType::Unsigned8 => 0x0005,
        DataType::Unsigned16 => 0x0006,
        DataType::Unsigned32 => 0x0007,
    }
}

/// VISIBLE_STRING.
const VISIBLE_STRING: u16 = 0x0009;

/// Every object of a node of `kind` (classic CAN), sorted by address.
fn objects(kind: DriveKind) -> Vec<Object> {
    let format = PdoFormat::Classic;
    let mut out: Vec<Object> = OBJECT_DICTIONARY
        .iter()
        .filter(|e| rn::has_object(kind, format, e.addr))
        .map(|e| {
            let unsigned32 = e.data_type == DataType::Unsigned32;
            let default = match e.value {
                Value::NodeIdPlus(base) => format!("$NODEID+0x{base:X}"),
                Value::Live => "0".to_string(),
                Value::Fixed(_) | Value::PerKind => {
                    let v = rn::default_value(kind, format, 0, e.addr).unwrap_or(0);
                    if unsigned32 {
                        format!("0x{v:08X}")
                    } else {
                        v.to_string()
                    }
                }
            };
            Object {
                addr: e.addr,
                name: ascii(e.name),
                data_type: type_code(e.data_type),
                access: match e.access {
                    Access::ReadOnly => "ro",
                    Access::ReadWrite => "rw",
                    Access::Const => "const",
                },
                mappable: e.pdo_mappable,
                default,
            }
        })
        .collect();
    for (addr, name, value) in od::string_objects(kind) {
        out.push(Object {
            addr,
            name: name.to_string(),
            data_type: VISIBLE_STRING,
            access: "const",
            mappable: false,
            default: value,
        });
    }
    out.push(Object {
        addr: od::INJECT_FAULT,
        name: "inject drive fault: EMCY code (sea-sim only)".to_string(),
        data_type: type_code(DataType::Unsigned16),
        access: "wo",
        mappable: false,
        default: "0".to_string(),
    });
    out.sort_by_key(|o| o.addr);
    out
}

fn variable(out: &mut String, section: &str, o: &Object) {
    let _ = write!(
        out,
        "[{section}]\nParameterName={}\nObjectType=0x7\nDataType=0x{:04X}\nAccessType={}\n\
         DefaultValue={}\nPDOMapping={}\n\n",
        o.name,
        o.data_type,
        o.access,
        o.default,
        u8::from(o.mappable)
    );
}

fn list(out: &mut String, section: &str, indices: &[u16]) {
    let _ = writeln!(out, "[{section}]\nSupportedObjects={}", indices.len());
    for (n, index) in indices.iter().enumerate() {
        let _ = writeln!(out, "{}=0x{index:04X}", n + 1);
    }
    out.push('\n');
}

/// The EDS of a node of `kind` on a classic CAN bus.
pub fn eds(kind: DriveKind) -> String {
    let objects = objects(kind);
    let mut indices: Vec<u16> = objects.iter().map(|o| o.addr.index).collect();
    indices.dedup();
    let count =
        |range: std::ops::RangeInclusive<u16>| indices.iter().filter(|i| range.contains(i)).count();
    let slug = od::kind_slug(kind);
    let mut out = String::new();
    let _ = write!(
        out,
        "; Generated by sea-sim (sim/src/eds.rs) from the object dictionary it emulates: do not\n\
         ; edit; `SEA_WRITE_EDS=1 cargo test -p sea-sim --test eds` writes it again.\n\
         [FileInfo]\nFileName={}\nFileVersion=1\nFileRevision=0\nEDSVersion=4.0\n\
         Description=sead reference SEA drive, {} kind (classic CAN), as sea-sim emulates it\n\
         CreatedBy=sea-sim\n\n\
         [DeviceInfo]\nVendorName=sead reference node\nVendorNumber=0x{REFERENCE_VENDOR_ID:08X}\n\
         ProductName=sea-reference-{slug}\nProductNumber=0x{:08X}\n\
         RevisionNumber=0x{REFERENCE_REVISION:08X}\nOrderCode=sea-reference-{slug}\n\
         BaudRate_10=0\nBaudRate_20=0\nBaudRate_50=0\nBaudRate_125=0\nBaudRate_250=0\n\
         BaudRate_500=1\nBaudRate_800=0\nBaudRate_1000=1\nSimpleBootUpMaster=0\n\
         SimpleBootUpSlave=1\nGranularity=8\nDynamicChannelsSupported=0\nGroupMessaging=0\n\
         NrOfRXPDO={}\nNrOfTXPDO={}\nLSS_Supported=0\n\n\
         [DummyUsage]\nDummy0001=0\nDummy0002=0\nDummy0003=0\nDummy0004=0\nDummy0005=0\n\
         Dummy0006=0\nDummy0007=0\n\n",
        file_name(kind),
        slug,
        u32::from(kind.raw()),
        count(0x1400..=0x15FF),
        count(0x1800..=0x19FF),
    );
    let mandatory = [0x1000, 0x1001, 0x1018];
    let (manufacturer, optional): (Vec<u16>, Vec<u16>) = indices
        .iter()
        .filter(|i| !mandatory.contains(i))
        .partition(|i| (0x2000..=0x5FFF).contains(*i));
    list(&mut out, "MandatoryObjects", &mandatory);
    list(&mut out, "OptionalObjects", &optional);
    list(&mut out, "ManufacturerObjects", &manufacturer);
    for index in &indices {
        let subs: Vec<&Object> = objects.iter().filter(|o| o.addr.index == *index).collect();
        match subs.as_slice() {
            [only] if only.addr.subindex == 0 => variable(&mut out, &format!("{index:04X}"), only),
            _ => {
                // A record: its name from subindex 0's ("identity: highest subindex").
                let name = subs
                    .first()
                    .and_then(|o| o.name.split(':').next())
                    .unwrap_or("record");
                let _ = write!(
                    out,
                    "[{index:04X}]\nParameterName={name}\nObjectType=0x9\nSubNumber={}\n\n",
                    subs.len()
                );
                for o in subs {
                    variable(&mut out, &format!("{index:04X}sub{:X}", o.addr.subindex), o);
                }
            }
        }
    }
    out
}
