//! The low-rate channel `/sea/info`: the daemon's static description as JSON, with its JSON
//! Schema.

use core::fmt::Write as _;

use sea_protocol::motion::{Motion, Units};
use sea_protocol::reference_node::DriveKind;
use sea_protocol::shm::control::DaemonInfo;
use sea_protocol::shm::{FixedName, MAX_ACTUATORS};

/// The schema name of the info channel.
pub const INFO_SCHEMA_NAME: &str = "sea.DaemonInfo";

/// The JSON Schema of the info messages.
pub const INFO_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "sea.DaemonInfo",
  "description": "sead's static description, written at the start of every file and on change",
  "type": "object",
  "properties": {
    "instance": { "type": ["string", "null"] },
    "robot_file": { "type": ["string", "null"], "description": "the robot file sead runs" },
    "contract_version": { "type": "integer" },
    "actuator_count": { "type": "integer" },
    "period_ns": { "type": "integer" },
    "daemon_epoch": { "type": "integer" },
    "daemon_pid": { "type": "integer" },
    "degraded": { "type": "integer" },
    "actuators": {
      "type": "array",
      "items": {
        "type": "object",
        "properties": {
          "index": { "type": "integer" },
          "name": { "type": ["string", "null"] },
          "kind": { "type": "string" },
          "kind_raw": { "type": "integer" },
          "motion": { "type": "string", "description": "linear, rotary or unknown" },
          "motion_raw": { "type": "integer", "description": "1 linear, 2 rotary" },
          "units": {
            "type": ["object", "null"],
            "description": "the SI unit of each of this actuator's quantities in /sea/telemetry (null: unknown motion)",
            "properties": {
              "effort_name": { "type": "string", "description": "force or torque" },
              "effort": { "type": "string", "description": "measured_force, desired_force, force_error" },
              "displacement": { "type": "string", "description": "deflection, motor_position, load_position" },
              "velocity": { "type": "string", "description": "motor_velocity, load_velocity" },
              "stiffness": { "type": "string" },
              "damping": { "type": "string" },
              "inertia": { "type": "string" }
            }
          },
          "owner_client_id": { "type": "integer" },
          "owner_pid": { "type": "integer", "description": "0: unowned or unknown" }
        }
      }
    }
  }
}"#;

/// A stored name, or JSON `null` if it is not valid (it may come from another process; a
/// valid name needs no escaping).
fn name_json(out: &mut String, name: &FixedName) {
    match name.as_str() {
        Ok(s) => {
            let _ = write!(out, "\"{s}\"");
        }
        Err(_) => out.push_str("null"),
    }
}

/// `text` as a JSON string literal into `out`.
pub(crate) fn string_json(out: &mut String, text: &str) {
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn kind_name(raw: u8) -> &'static str {
    match DriveKind::from_raw(raw) {
        Some(DriveKind::EmTorque) => "em_torque",
        Some(DriveKind::VelocitySource) => "velocity_source",
        Some(DriveKind::HydraulicValve) => "hydraulic_valve",
        None => "unknown",
    }
}

/// The units of a motion as a JSON object (every unit name is plain text: no escaping).
fn units_json(out: &mut String, u: &Units) {
    let _ = write!(
        out,
        "{{\"effort_name\":\"{}\",\"effort\":\"{}\",\"displacement\":\"{}\",\
         \"velocity\":\"{}\",\"stiffness\":\"{}\",\"damping\":\"{}\",\"inertia\":\"{}\"}}",
        u.effort_name, u.effort, u.displacement, u.velocity, u.stiffness, u.damping, u.inertia
    );
}

/// `info` as one line of JSON (the configured actuators only), into `out`.
pub fn info_json(info: &DaemonInfo, out: &mut String) {
    out.clear();
    out.push_str("{\"instance\":");
    name_json(out, &info.instance);
    out.push_str(",\"robot_file\":");
    match info.robot_file.as_str() {
        Some(path) => string_json(out, path),
        None => out.push_str("null"),
    }
    let _ = write!(
        out,
        ",\"contract_version\":{},\"actuator_count\":{},\"period_ns\":{},\"daemon_epoch\":{},\
         \"daemon_pid\":{},\"degraded\":{},\"actuators\":[",
        info.contract_version,
        info.actuator_count,
        info.period_ns,
        info.daemon_epoch,
        info.daemon_pid,
        info.degraded
    );
    let n = (info.actuator_count as usize).min(MAX_ACTUATORS);
    for i in 0..n {
        if i > 0 {
            out.push(',');
        }
        let _ = write!(out, "{{\"index\":{i},\"name\":");
        name_json(out, &info.actuator_names[i]);
        let _ = write!(
            out,
            ",\"kind\":\"{}\",\"kind_raw\":{},\"owner_client_id\":{},\"owner_pid\":{}",
            kind_name(info.actuator_kinds[i]),
            info.actuator_kinds[i],
            info.owners[i],
            info.owner_pids[i]
        );
        let motion = info.motion(i);
        let _ = write!(
            out,
            ",\"motion\":\"{}\",\"motion_raw\":{},\"units\":",
            motion.map_or("unknown", Motion::name),
            info.actuator_motions[i]
        );
        match motion {
            Some(m) => units_json(out, m.units()),
            None => out.push_str("null"),
        }
        out.push('}');
    }
    out.push_str("]}");
}

#[cfg(test)]
mod tests {
    use super::*;
    use sea_protocol::shm::FixedPath;

    #[test]
    fn json_lists_the_configured_actuators() {
        let mut info = DaemonInfo::EMPTY;
        info.instance = FixedName::new("bench").unwrap();
        info.actuator_count = 2;
        info.period_ns = 1_000_000;
        info.actuator_kinds[0] = DriveKind::EmTorque.raw();
        info.actuator_kinds[1] = 9;
        info.actuator_motions[0] = Motion::Rotary.raw();
        info.actuator_motions[1] = 7;
        info.actuator_names[0] = FixedName::new("knee").unwrap();
        info.actuator_names[2] = FixedName::new("unused").unwrap();
        info.owners[0] = 5;
        info.owner_pids[0] = 4321;
        info.robot_file = FixedPath::new("/etc/sead/a \"quoted\"\\path.toml");
        let mut s = String::new();
        info_json(&info, &mut s);
        assert_eq!(
            s,
            "{\"instance\":\"bench\",\"robot_file\":\"/etc/sead/a \\\"quoted\\\"\\\\path.toml\",\
             \"contract_version\":4,\"actuator_count\":2,\
             \"period_ns\":1000000,\"daemon_epoch\":0,\"daemon_pid\":0,\"degraded\":0,\
             \"actuators\":[{\"index\":0,\"name\":\"knee\",\"kind\":\"em_torque\",\"kind_raw\":1,\
             \"owner_client_id\":5,\"owner_pid\":4321,\"motion\":\"rotary\",\"motion_raw\":2,\
             \"units\":{\"effort_name\":\"torque\",\"effort\":\"N·m\",\"displacement\":\"rad\",\
             \"velocity\":\"rad/s\",\"stiffness\":\"N·m/rad\",\"damping\":\"N·m·s/rad\",\
             \"inertia\":\"kg·m²\"}},{\"index\":1,\"name\":null,\
             \"kind\":\"unknown\",\"kind_raw\":9,\"owner_client_id\":0,\"owner_pid\":0,\
             \"motion\":\"unknown\",\"motion_raw\":7,\"units\":null}]}"
        );
    }
}
