//! The shipped EDS files (`profiles/sea-reference-<kind>.eds`): equal to what sea-sim
//! generates from the dictionary it emulates (so they cannot drift), and read by an
//! independent parser, python-canopen's `import_od`, as describing exactly the objects
//! sea-sim answers: index, subindex, data type (the length of the value uploaded), access
//! (a read-only object refuses a write, a writable one takes its own value back, the
//! write-only one refuses a read), default value and PDO mappability (a TPDO1 map of the
//! object is accepted, or refused with 0x0604_0041).

mod common;
#[path = "../../tests/interop/py_canopen.rs"]
mod py_canopen;

use std::path::PathBuf;
use std::process::Command;

use common::{PDO_SENSOR, Rig, robot};
use sea_protocol::reference_node::{self as rn, DriveKind, Value};
use sea_protocol::sdo::{ObjectAddr, SdoAbortCode as A};
use sea_protocol::sdo_segmented::{Client, TransferError};
use sea_sim::eds;
use serde_json::Value as Json;

fn profiles() -> PathBuf {
    py_canopen::repo().join("profiles")
}

#[test]
fn shipped_eds_files_are_the_generated_ones() {
    for kind in DriveKind::ALL {
        let path = profiles().join(eds::file_name(kind));
        let generated = eds::eds(kind);
        if std::env::var_os("SEA_WRITE_EDS").is_some() {
            std::fs::create_dir_all(profiles()).unwrap();
            std::fs::write(&path, &generated).unwrap();
        }
        let shipped =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            shipped == generated,
            "{} is not what sea-sim generates from its dictionary; write it again with \
             `SEA_WRITE_EDS=1 cargo test -p sea-sim --test eds`",
            path.display()
        );
    }
}

/// Values set per node from the robot file (the EDS gives the reference defaults): their
/// type and access are checked, not their value.
const NODE_SPECIFIC: [ObjectAddr; 5] = [
    rn::SERIAL,
    rn::CYCLE_PERIOD,
    rn::SPRING_STIFFNESS,
    rn::RATED_VALVE_CURRENT,
    rn::MAX_TORQUE,
];

/// Bytes of a value of CiA 301 data type `code` (the integer types of the node).
fn type_len(code: u64) -> Option<usize> {
    match code {
        0x2 | 0x5 => Some(1),
        0x3 | 0x6 => Some(2),
        0x4 | 0x7 => Some(4),
        _ => None,
    }
}

fn upload(rig: &mut Rig, id: u8, addr: ObjectAddr) -> Result<Vec<u8>, TransferError> {
    let mut client = Client::new();
    let first = client.start_upload(addr);
    rig.transfer(id, &mut client, first)
        .0
        .map(|()| client.data().to_vec())
}

fn download(rig: &mut Rig, id: u8, addr: ObjectAddr, data: &[u8]) -> Result<(), TransferError> {
    let mut client = Client::new();
    let first = client.start_download(addr, data).unwrap();
    rig.transfer(id, &mut client, first).0
}

#[test]
fn python_canopen_reads_every_eds_as_sea_sim_answers() {
    let nodes = [
        (1u8, DriveKind::EmTorque),
        (2, DriveKind::VelocitySource),
        (3, DriveKind::HydraulicValve),
    ];
    let mut cmd = Command::new(py_canopen::python());
    cmd.arg(py_canopen::script("eds_dump.py"));
    for (id, kind) in nodes {
        cmd.arg(id.to_string())
            .arg(profiles().join(eds::file_name(kind)));
    }
    let out = py_canopen::run_ok(&mut cmd, "python-canopen loading the shipped EDS files");
    let dump: Json = serde_json::from_slice(&out.stdout).expect("eds_dump.py's JSON");
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    for (id, kind) in nodes {
        let path = profiles().join(eds::file_name(kind));
        let objects = dump[path.to_str().unwrap()].as_array().expect("objects");
        assert!(
            objects.len() > 40,
            "{}: {} objects",
            path.display(),
            objects.len()
        );
        let mut mappable = Vec::new();
        for o in objects {
            let addr = ObjectAddr::new(
                o["index"].as_u64().unwrap() as u16,
                o["subindex"].as_u64().unwrap() as u8,
            );
            let what = format!(
                "{} {:04X}:{:02X}",
                path.display(),
                addr.index,
                addr.subindex
            );
            let access = o["access"].as_str().unwrap();
            let code = o["data_type"].as_u64().unwrap();
            let value = upload(&mut rig, id, addr);
            if access == "wo" {
                assert_eq!(value, Err(TransferError::Aborted(A::WriteOnly)), "{what}");
                continue;
            }
            let value = value.unwrap_or_else(|e| panic!("{what}: upload {e:?}"));
            // The value: an integer of the type's length, or the string itself.
            let live = rn::find_object(addr).is_some_and(|e| e.value == Value::Live);
            match (type_len(code), &o["default"]) {
                (Some(len), default) => {
                    assert_eq!(value.len(), len, "{what}: length of type {code:#x}");
                    let mut le = [0u8; 8];
                    le[..len].copy_from_slice(&value);
                    let raw = u64::from_le_bytes(le);
                    let signed = matches!(code, 0x2..=0x4);
                    let shift = 64 - 8 * len as u32;
                    let v = if signed {
                        ((raw << shift) as i64 >> shift) as i128
                    } else {
                        raw as i128
                    };
                    let expected = default
                        .as_i64()
                        .unwrap_or_else(|| panic!("{what}: {default}"));
                    if !live && !NODE_SPECIFIC.contains(&addr) {
                        assert_eq!(v, i128::from(expected), "{what}: default");
                    }
                    if o["pdo_mappable"].as_bool().unwrap() {
                        mappable.push((addr, len));
                    }
                }
                (None, Json::String(s)) => {
                    assert_eq!(code, 0x9, "{what}: VISIBLE_STRING");
                    assert_eq!(std::str::from_utf8(&value).unwrap(), s, "{what}");
                }
                (None, other) => panic!("{what}: type {code:#x}, default {other}"),
            }
            let mapping_entry =
                matches!(addr.index, 0x1600..=0x17FF | 0x1A00..=0x1BFF) && addr.subindex > 0;
            match access {
                "ro" | "const" => assert_eq!(
                    download(&mut rig, id, addr, &value),
                    Err(TransferError::Aborted(A::ReadOnly)),
                    "{what}: written"
                ),
                // Mapping entries are written below, with the count at 0 (CiA 301).
                "rw" if mapping_entry => {}
                "rw" => assert_eq!(download(&mut rig, id, addr, &value), Ok(()), "{what}"),
                other => panic!("{what}: access {other}"),
            }
        }
        // Every mappable object maps into TPDO1 (read-only or writable), and an object the
        // EDS says is not mappable is refused; then the default map is restored.
        let tpdo = ObjectAddr::new(0x1A00, 0);
        let defaults: Vec<Vec<u8>> = (0..=kind
            .tpdo(sea_protocol::pdo_map::PdoFormat::Classic)
            .entries()
            .len() as u8)
            .map(|s| upload(&mut rig, id, ObjectAddr::new(0x1A00, s)).unwrap())
            .collect();
        assert_eq!(download(&mut rig, id, tpdo, &[0]), Ok(()));
        let entry = ObjectAddr::new(0x1A00, 1);
        let map_of = |addr: ObjectAddr, len: usize| {
            ((u32::from(addr.index) << 16) | (u32::from(addr.subindex) << 8) | (8 * len as u32))
                .to_le_bytes()
        };
        for (addr, len) in &mappable {
            assert_eq!(
                download(&mut rig, id, entry, &map_of(*addr, *len)),
                Ok(()),
                "{addr:?}"
            );
        }
        assert!(
            mappable.len() >= 5,
            "{}: {} mappable",
            path.display(),
            mappable.len()
        );
        for refused in [rn::DEVICE_TYPE, rn::CYCLE_PERIOD] {
            assert_eq!(
                download(&mut rig, id, entry, &map_of(refused, 4)),
                Err(TransferError::Aborted(A::NotMappable))
            );
        }
        for (sub, value) in defaults.iter().enumerate().skip(1) {
            assert_eq!(
                download(&mut rig, id, ObjectAddr::new(0x1A00, sub as u8), value),
                Ok(())
            );
        }
        assert_eq!(download(&mut rig, id, tpdo, &defaults[0]), Ok(()));
        assert_eq!(upload(&mut rig, id, tpdo).unwrap(), defaults[0]);
    }
}
