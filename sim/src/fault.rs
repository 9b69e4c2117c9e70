//! Fault injection: what can go wrong, on which node, when and for how long; the text form
//! the command line takes (`node=1,at=2.0s,kind=drop-tpdo,for=0.1s`).

use std::fmt;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The node's TPDOs are not sent.
    DropTpdo,
    /// The node's TPDOs are sent `delay` seconds late (in lockstep: at the first SYNC at or
    /// after that time, before that SYNC's own TPDO).
    DelayTpdo {
        /// s.
        delay: f64,
    },
    /// The deflection sensor repeats its last reading.
    FreezeSensor,
    /// The deflection sensor reads beyond its range: the TPDO's and 0x2000's deflection
    /// saturate at the largest count (+32767 × 0.5 µm).
    SensorOutOfRange,
    /// A drive fault: EMCY `code`, CiA 402 fault; the condition lasts `for` (a fault reset
    /// before then is refused).
    DriveFault {
        /// The EMCY error code.
        code: u16,
    },
    /// The node sends no heartbeats (it keeps working otherwise).
    HeartbeatStop,
    /// The drive reboots (a watchdog reset, a brown-out): it resets itself — dictionary back
    /// to its defaults, CiA 402 back to the start, power stage off — is silent for `for` (its
    /// boot time, 0 by default), then sends its boot-up message (0x700 + node, 0x00) and
    /// waits pre-operational in switch on disabled, as after power-on.
    Reboot,
    /// The drive stalls (its firmware hangs): it sends nothing and handles nothing (SYNC,
    /// NMT, SDO, RPDO) for `for`, then resumes where it was; meanwhile its plant goes on
    /// with the command it applied.
    Stall,
    /// Garbage frames at `rate` per second: half on random identifiers (never NMT 0x000 or
    /// SYNC 0x080) with random lengths, half on the node's own COB-IDs (TPDO1, EMCY,
    /// heartbeat, SDO response) with a length their strict decoders reject.
    Garbage {
        /// Frames per second.
        rate: f64,
    },
    /// A flood of 8-byte frames on identifier `id` at `rate` per second (a babbling node;
    /// identifier 0x001 wins every arbitration).
    Flood {
        /// Frames per second.
        rate: f64,
        /// 11-bit identifier.
        id: u16,
    },
}

impl FaultKind {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::DropTpdo => "drop-tpdo",
            Self::DelayTpdo { .. } => "delay-tpdo",
            Self::FreezeSensor => "freeze-sensor",
            Self::SensorOutOfRange => "sensor-out-of-range",
            Self::DriveFault { .. } => "drive-fault",
            Self::HeartbeatStop => "heartbeat-stop",
            Self::Reboot => "reboot",
            Self::Stall => "stall",
            Self::Garbage { .. } => "garbage",
            Self::Flood { .. } => "flood",
        }
    }

    /// Whether the fault belongs to one node (all but the flood).
    pub fn needs_node(&self) -> bool {
        !matches!(self, Self::Flood { .. })
    }
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// The node id it concerns (`None` only for a flood).
    pub node: Option<u8>,
    /// When it starts, s of emulator time.
    pub at: f64,
    /// How long it lasts, s (a drive fault's condition, 0 for a momentary drive fault; a
    /// reboot's boot time, 0 for an immediate boot-up).
    pub duration: f64,
    /// What goes wrong.
    pub kind: FaultKind,
}

impl FaultSpec {
    /// Whether the fault is active at time `t`.
    pub fn active_at(&self, t: f64) -> bool {
        t >= self.at && t < self.at + self.duration
    }

    /// Parses the command-line form: comma-separated `key=value` pairs, keys `node`, `at`,
    /// `for`, `kind` (required: `at`, `kind`; `node` for every kind but `flood`; `for` for
    /// every kind but `drive-fault` and `reboot`), and per kind `delay` (delay-tpdo), `code`
    /// (drive-fault, default 0x1000), `rate` (garbage, flood), `id` (flood, default 0x001).
    /// Times take a unit `s`, `ms` or `us`; integers may be hexadecimal (`0x2310`).
    pub fn parse(text: &str) -> Result<Self, FaultParseError> {
        let err = |message: String| FaultParseError {
            text: text.to_owned(),
            message,
        };
        let mut node = None;
        let mut at = None;
        let mut duration = None;
        let mut kind_name = None;
        let mut delay = None;
        let mut code = None;
        let mut rate = None;
        let mut id = None;
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| err(format!("{pair:?} is not key=value")))?;
            let (key, value) = (key.trim(), value.trim());
            match key {
                "node" => node = Some(integer(value, 1, 127).map_err(err)? as u8),
                "at" => at = Some(time(value).map_err(err)?),
                "for" => duration = Some(time(value).map_err(err)?),
                "kind" => kind_name = Some(value.to_owned()),
                "delay" => delay = Some(time(value).map_err(err)?),
                "code" => code = Some(integer(value, 1, 0xFFFF).map_err(err)? as u16),
                "rate" => rate = Some(positive(value).map_err(err)?),
                "id" => id = Some(integer(value, 0, 0x7FF).map_err(err)? as u16),
                other => {
                    return Err(err(format!(
                        "unknown key {other:?}; keys: node, at, for, kind, delay, code, rate, id"
                    )));
                }
            }
        }
        let kind_name = kind_name.ok_or_else(|| err("missing kind=…".into()))?;
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| err(format!("kind={kind_name} needs {key}=…")))
        };
        let kind = match kind_name.as_str() {
            "drop-tpdo" => FaultKind::DropTpdo,
            "delay-tpdo" => FaultKind::DelayTpdo {
                delay: need(delay, "delay")?,
            },
            "freeze-sensor" => FaultKind::FreezeSensor,
            "sensor-out-of-range" => FaultKind::SensorOutOfRange,
            "drive-fault" => FaultKind::DriveFault {
                code: code.unwrap_or(0x1000),
            },
            "heartbeat-stop" => FaultKind::HeartbeatStop,
            "reboot" => FaultKind::Reboot,
            "stall" => FaultKind::Stall,
            "garbage" => FaultKind::Garbage {
                rate: need(rate, "rate")?,
            },
            "flood" => FaultKind::Flood {
                rate: need(rate, "rate")?,
                id: id.unwrap_or(0x001),
            },
            other => {
                return Err(err(format!(
                    "unknown kind {other:?}; kinds: drop-tpdo, delay-tpdo, freeze-sensor, \
                     sensor-out-of-range, drive-fault, heartbeat-stop, reboot, stall, garbage, \
                     flood"
                )));
            }
        };
        if kind.needs_node() && node.is_none() {
            return Err(err(format!("kind={kind_name} needs node=…")));
        }
        let at = at.ok_or_else(|| err("missing at=…".into()))?;
        let duration = match kind {
            FaultKind::DriveFault { .. } | FaultKind::Reboot => duration.unwrap_or(0.0),
            _ => need(duration, "for")?,
        };
        Ok(Self {
            node,
            at,
            duration,
            kind,
        })
    }
}

/// A fault description that could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultParseError {
    /// The text given.
    pub text: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for FaultParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "bad fault {:?}: {}", self.text, self.message)
    }
}

impl std::error::Error for FaultParseError {}

fn time(value: &str) -> Result<f64, String> {
    let (number, scale) = if let Some(n) = value.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = value.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = value.strip_suffix('s') {
        (n, 1.0)
    } else {
        return Err(format!("time {value:?} needs a unit: s, ms or us"));
    };
    let v: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("time {value:?} is not a number"))?;
    if !v.is_finite() || v < 0.0 {
        return Err(format!("time {value:?} must be finite and not negative"));
    }
    Ok(v * scale)
}

fn integer(value: &str, lo: u32, hi: u32) -> Result<u32, String> {
    let parsed = match value
        .strip_prefix("0x")
        .or_else(|| value.strip_prefix("0X"))
    {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => value.parse(),
    };
    match parsed {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!("{value:?} must be an integer from {lo} to {hi}")),
    }
}

fn positive(value: &str) -> Result<f64, String> {
    let v = value.strip_suffix("/s").unwrap_or(value);
    match v.parse::<f64>() {
        Ok(r) if r.is_finite() && r > 0.0 => Ok(r),
        _ => Err(format!(
            "rate {value:?} must be a positive number (frames/s)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_example_parses() {
        let f = FaultSpec::parse("node=1,at=2.0s,kind=drop-tpdo,for=0.1s").unwrap();
        assert_eq!(
            f,
            FaultSpec {
                node: Some(1),
                at: 2.0,
                duration: 0.1,
                kind: FaultKind::DropTpdo
            }
        );
        assert!(f.active_at(2.05) && !f.active_at(2.1) && !f.active_at(1.999));
    }

    #[test]
    fn every_kind_with_its_keys() {
        let d = FaultSpec::parse("node=2, at=5ms, for=1ms, kind=delay-tpdo, delay=2ms").unwrap();
        assert_eq!(d.kind, FaultKind::DelayTpdo { delay: 0.002 });
        assert!((d.at - 0.005).abs() < 1e-15);
        let e = FaultSpec::parse("node=1,at=0s,kind=drive-fault,code=0x2310").unwrap();
        assert_eq!(
            (e.kind, e.duration),
            (FaultKind::DriveFault { code: 0x2310 }, 0.0)
        );
        let g = FaultSpec::parse("node=1,at=0s,for=1s,kind=garbage,rate=500/s").unwrap();
        assert_eq!(g.kind, FaultKind::Garbage { rate: 500.0 });
        let f = FaultSpec::parse("at=0s,for=10ms,kind=flood,rate=2000").unwrap();
        assert_eq!(
            f.kind,
            FaultKind::Flood {
                rate: 2000.0,
                id: 1
            }
        );
        assert_eq!(f.node, None);
        let r = FaultSpec::parse("node=2,at=1s,kind=reboot").unwrap();
        assert_eq!((r.kind, r.duration), (FaultKind::Reboot, 0.0));
        let r = FaultSpec::parse("node=2,at=1s,kind=reboot,for=300ms").unwrap();
        assert!((r.duration - 0.3).abs() < 1e-15);
        for k in [
            "freeze-sensor",
            "sensor-out-of-range",
            "heartbeat-stop",
            "stall",
        ] {
            let s = FaultSpec::parse(&format!("node=3,at=1us,for=1s,kind={k}")).unwrap();
            assert_eq!(s.kind.name(), k);
        }
    }

    #[test]
    fn bad_faults_say_what_is_wrong() {
        let msg = |t: &str| FaultSpec::parse(t).unwrap_err().message;
        assert_eq!(msg("node=1,at=1s,for=1s"), "missing kind=…");
        assert_eq!(
            msg("node=1,at=1,for=1s,kind=drop-tpdo"),
            "time \"1\" needs a unit: s, ms or us"
        );
        assert_eq!(
            msg("node=0,at=1s,for=1s,kind=drop-tpdo"),
            "\"0\" must be an integer from 1 to 127"
        );
        assert_eq!(
            msg("at=1s,for=1s,kind=drop-tpdo"),
            "kind=drop-tpdo needs node=…"
        );
        assert_eq!(
            msg("node=1,at=1s,kind=drop-tpdo"),
            "kind=drop-tpdo needs for=…"
        );
        assert_eq!(msg("node=1,at=1s,kind=stall"), "kind=stall needs for=…");
        assert_eq!(msg("at=1s,kind=reboot"), "kind=reboot needs node=…");
        assert_eq!(
            msg("node=1,at=1s,for=1s,kind=delay-tpdo"),
            "kind=delay-tpdo needs delay=…"
        );
        assert!(msg("node=1,at=1s,for=1s,kind=explode").starts_with("unknown kind \"explode\""));
        assert!(msg("nod=1").starts_with("unknown key \"nod\""));
        assert_eq!(msg("node"), "\"node\" is not key=value");
        let e = FaultSpec::parse("node=1").unwrap_err();
        assert_eq!(e.to_string(), "bad fault \"node=1\": missing kind=…");
    }
}
