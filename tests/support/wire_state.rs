//! One drive's life as the wire shows it, from an [`Observer`](crate::observer::Observer)'s
//! frames: what the drive reported (its statusword and spring force in TPDO1, its EMCYs,
//! boot-up and heartbeats), what sead sent it (RPDO1 controlwords) and the SYNCs of its
//! bus. The safety questions of the attack suite are asked here, of the drive's own
//! reports, not of sead's telemetry: was it in *operation enabled* when something happened,
//! and when did it first show that it no longer was.

use sea_protocol::cia402::DriveState;
use sea_protocol::heartbeat::NmtState;
use sea_protocol::message::{Message, decode};
use sea_protocol::pdo_map::PdoFormat;
use sea_protocol::reference_node::{Command, DriveKind, Feedback};
use sea_protocol::signal::SignalMap;

use crate::observer::Seen;

/// One piece of evidence about a drive, from one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Evidence {
    /// Its TPDO1: the CiA 402 state of its statusword (`None`: not a valid statusword), the
    /// spring force it measured, N (k_s · deflection), and its motor position, m.
    Tpdo {
        /// The statusword's state.
        state: Option<DriveState>,
        /// k_s · deflection, N.
        force: f64,
        /// Motor position, m.
        position: f64,
    },
    /// An EMCY with this error code (0: error reset).
    Emcy(u16),
    /// Its boot-up message (it reset or rebooted: power stage off).
    BootUp,
    /// A heartbeat in this NMT state.
    Heartbeat(NmtState),
    /// RPDO1 from sead: its controlword and command (SI unit of the drive kind).
    Rpdo {
        /// Controlword.
        controlword: u16,
        /// Command (N for an EM torque drive, A for a valve).
        command: f64,
    },
}

impl Evidence {
    /// Whether this frame is the drive saying it is *not* in operation enabled: a TPDO in
    /// any other state, an EMCY with an error, a boot-up. `None`: the frame says nothing
    /// about it (a heartbeat, sead's RPDO, an error reset, an operation-enabled TPDO is
    /// `Some(false)`).
    pub fn shows_safe(&self) -> Option<bool> {
        match *self {
            Self::Tpdo { state, .. } => Some(state != Some(DriveState::OperationEnabled)),
            Self::Emcy(code) => (code != 0).then_some(true),
            Self::BootUp => Some(true),
            Self::Heartbeat(_) | Self::Rpdo { .. } => None,
        }
    }

    /// A short name for the table.
    pub fn describe(&self) -> String {
        match *self {
            Self::Tpdo { state, force, .. } => match state {
                Some(s) => format!("TPDO {s:?} {force:.0} N"),
                None => format!("TPDO bad statusword {force:.0} N"),
            },
            Self::Emcy(code) => format!("EMCY {code:#06x}"),
            Self::BootUp => "boot-up".into(),
            Self::Heartbeat(s) => format!("heartbeat {s:?}"),
            Self::Rpdo { controlword, .. } => format!("RPDO cw {controlword:#06x}"),
        }
    }
}

/// One drive as seen on the wire.
#[derive(Clone, Debug, Default)]
pub struct DriveWire {
    /// Evidence in time order: (time, evidence).
    pub events: Vec<(f64, Evidence)>,
    /// Times of the SYNCs on its bus (sead's), in order.
    pub syncs: Vec<f64>,
    /// Times of its TPDO1s, in order.
    pub tpdos: Vec<f64>,
    /// Frames on its COB-IDs that the strict decoders reject (what sead counts in
    /// `rejected_frames`: a decode error naming the node — EMCY, heartbeat, SDO either way —
    /// or a TPDO1 its map refuses), with their times.
    pub rejected: Vec<f64>,
}

/// How to read one drive's frames.
#[derive(Clone, Copy, Debug)]
pub struct DriveSpec {
    /// Index of its bus among the observer's interfaces.
    pub bus: usize,
    /// Node id.
    pub node: u8,
    /// Drive kind (its TPDO map).
    pub kind: DriveKind,
    /// Classic or FD maps.
    pub format: PdoFormat,
    /// Spring stiffness, N/m (force = k_s · deflection).
    pub stiffness: f64,
}

impl DriveWire {
    /// Reads drive `spec` out of `seen` (any order: sorted by time here).
    pub fn of(seen: &[Seen], spec: DriveSpec) -> Self {
        let mut own: Vec<&Seen> = seen
            .iter()
            .filter(|s| s.bus == spec.bus && s.is_data())
            .collect();
        own.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut w = Self::default();
        let node = u32::from(spec.node);
        let map = spec.kind.tpdo(spec.format);
        let rpdo_map = spec.kind.rpdo(spec.format);
        let signals = SignalMap::reference(spec.kind);
        for s in own {
            let id = s.id;
            if id == 0x080 {
                w.syncs.push(s.t);
                continue;
            }
            let transmit = [0x180 + node, 0x080 + node, 0x700 + node, 0x580 + node];
            let mine = transmit.contains(&id) || id == 0x200 + node || id == 0x600 + node;
            if !mine {
                continue;
            }
            let Some(frame) = s.frame() else {
                w.rejected.push(s.t);
                continue;
            };
            let evidence =
                match decode(&frame) {
                    Ok(Message::Pdo(_)) if id == 0x180 + node => {
                        match Feedback::decode(&map, &signals, s.payload()) {
                            Ok(fb) => {
                                w.tpdos.push(s.t);
                                Some(Evidence::Tpdo {
                                    state: fb.statusword.state().ok(),
                                    force: spec.stiffness * fb.spring_deflection,
                                    position: fb.motor_position,
                                })
                            }
                            Err(_) => {
                                w.rejected.push(s.t);
                                None
                            }
                        }
                    }
                    Ok(Message::Pdo(_)) => Command::decode(&rpdo_map, &signals, s.payload())
                        .ok()
                        .map(|c| Evidence::Rpdo {
                            controlword: c.controlword.raw(),
                            command: c.command,
                        }),
                    Ok(Message::Emcy { emcy, .. }) => Some(Evidence::Emcy(emcy.error_code)),
                    Ok(Message::Heartbeat {
                        state: NmtState::BootUp,
                        ..
                    }) => Some(Evidence::BootUp),
                    Ok(Message::Heartbeat { state, .. }) => Some(Evidence::Heartbeat(state)),
                    Ok(_) => None,
                    Err(_) => {
                        w.rejected.push(s.t);
                        None
                    }
                };
            if let Some(e) = evidence {
                w.events.push((s.t, e));
            }
        }
        w
    }

    /// Whether the drive's last report at or before `t` said operation enabled (`None`: it
    /// had said nothing about it yet).
    pub fn enabled_at(&self, t: f64) -> Option<bool> {
        self.events
            .iter()
            .take_while(|(te, _)| *te <= t)
            .filter_map(|(_, e)| e.shows_safe())
            .last()
            .map(|safe| !safe)
    }

    /// The first report at or after `t` that the drive is not in operation enabled.
    pub fn first_safe_after(&self, t: f64) -> Option<(f64, Evidence)> {
        self.events
            .iter()
            .find(|(te, e)| *te >= t && e.shows_safe() == Some(true))
            .copied()
    }

    /// The first TPDO at or after `t` in operation enabled.
    pub fn first_enabled_after(&self, t: f64) -> Option<f64> {
        self.events
            .iter()
            .find(|(te, e)| *te >= t && e.shows_safe() == Some(false))
            .map(|(te, _)| *te)
    }

    /// The first sead RPDO at or after `t` whose controlword is not *enable operation*
    /// (0x000F): sead commanding the drive out of operation enabled.
    pub fn first_disable_command_after(&self, t: f64) -> Option<(f64, u16)> {
        self.events.iter().find_map(|(te, e)| match *e {
            Evidence::Rpdo { controlword, .. } if *te >= t && controlword & 0x000F != 0x000F => {
                Some((*te, controlword))
            }
            _ => None,
        })
    }

    /// SYNCs in `[t0, t1)`.
    pub fn syncs_between(&self, t0: f64, t1: f64) -> usize {
        self.syncs.iter().filter(|&&t| t >= t0 && t < t1).count()
    }

    /// The time of SYNC number `k` (0-based) the observer saw on this bus.
    pub fn sync(&self, k: usize) -> Option<f64> {
        self.syncs.get(k).copied()
    }

    /// SYNCs in `[t0, t1)` after which no TPDO1 of this drive came before the next SYNC:
    /// the sensor frames lost (the last SYNC seen is not judged: its TPDO may be on its way).
    pub fn lost_tpdos(&self, t0: f64, t1: f64) -> u64 {
        self.lost_syncs(t0, t1).len() as u64
    }

    /// The times of the SYNCs of [`lost_tpdos`](Self::lost_tpdos).
    pub fn lost_syncs(&self, t0: f64, t1: f64) -> Vec<f64> {
        let mut lost = Vec::new();
        let mut tp = self.tpdos.iter().peekable();
        for (i, &s) in self.syncs.iter().enumerate() {
            if s < t0 || s >= t1 {
                continue;
            }
            let Some(&next) = self.syncs.get(i + 1) else {
                break;
            };
            while tp.peek().is_some_and(|&&t| t < s) {
                tp.next();
            }
            if !tp.peek().is_some_and(|&&t| t < next) {
                lost.push(s);
            }
        }
        lost
    }

    /// The drive's heartbeats (any NMT state but boot-up), times.
    pub fn heartbeats(&self) -> Vec<f64> {
        self.events
            .iter()
            .filter(|(_, e)| matches!(e, Evidence::Heartbeat(_)))
            .map(|(t, _)| *t)
            .collect()
    }

    /// Its EMCYs with a non-zero code at or after `t`: (time, code).
    pub fn emcys_after(&self, t: f64) -> Vec<(f64, u16)> {
        self.events
            .iter()
            .filter_map(|(te, e)| match *e {
                Evidence::Emcy(code) if *te >= t && code != 0 => Some((*te, code)),
                _ => None,
            })
            .collect()
    }

    /// The spring forces the drive reported in `[t0, t1)`: (time, N).
    pub fn forces(&self, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        self.events
            .iter()
            .filter_map(|(t, e)| match *e {
                Evidence::Tpdo { force, .. } if *t >= t0 && *t < t1 => Some((*t, force)),
                _ => None,
            })
            .collect()
    }

    /// The drive's motor positions in `[t0, t1)`: (time, m).
    pub fn positions(&self, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        self.events
            .iter()
            .filter_map(|(t, e)| match *e {
                Evidence::Tpdo { position, .. } if *t >= t0 && *t < t1 => Some((*t, position)),
                _ => None,
            })
            .collect()
    }

    /// sead's commands in `[t0, t1)`: (time, controlword, command).
    pub fn commands(&self, t0: f64, t1: f64) -> Vec<(f64, u16, f64)> {
        self.events
            .iter()
            .filter_map(|(t, e)| match *e {
                Evidence::Rpdo {
                    controlword,
                    command,
                } if *t >= t0 && *t < t1 => Some((*t, controlword, command)),
                _ => None,
            })
            .collect()
    }

    /// The evidence of `[t0, t1]` as text, times relative to `t0` (at most 16 entries, the
    /// drive's TPDOs only where their state changes): for a failure message.
    pub fn describe_between(&self, t0: f64, t1: f64) -> String {
        let mut out = Vec::new();
        let mut last_state = None;
        for (t, e) in self.events.iter().filter(|(t, _)| *t >= t0 && *t <= t1) {
            if let Evidence::Tpdo { state, .. } = e {
                if last_state == Some(*state) {
                    continue;
                }
                last_state = Some(*state);
            }
            out.push(format!("+{:.3} {}", t - t0, e.describe()));
            if out.len() == 16 {
                out.push("…".into());
                break;
            }
        }
        out.join(", ")
    }

    /// Frames rejected in `[t0, t1)`.
    pub fn rejected_between(&self, t0: f64, t1: f64) -> u64 {
        self.rejected.iter().filter(|&&t| t >= t0 && t < t1).count() as u64
    }
}
