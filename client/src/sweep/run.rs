//! Running an excitation through the daemon with a [`Client`] and collecting its samples.

use std::time::{Duration, Instant};

use serde::Serialize;

use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

use super::excitation::Excitation;
use super::fit::{FitError, ResponsePoint, Sample};
use crate::{Client, ClientError};

/// Why a measurement stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepError {
    /// The client failed (IPC, daemon restarted, …).
    Client(ClientError),
    /// The actuator index is not one the daemon has.
    NoSuchActuator {
        /// The index asked for.
        index: usize,
        /// How many the daemon has.
        count: u32,
    },
    /// The excitation was made for another loop period than the daemon runs.
    PeriodMismatch {
        /// The excitation's, s.
        excitation_s: f64,
        /// The daemon's, s.
        daemon_s: f64,
    },
    /// The actuator stopped tracking the setpoints (not enabled, faulted, or owned by
    /// someone else).
    NotTracking {
        /// Its state (`None`: an invalid stored value).
        state: Option<ActuatorState>,
        /// Its latched faults.
        faults: FaultFlags,
        /// Its owner's client id.
        owner: u64,
        /// The cycle (from the excitation's start; 0 before it began) it was noticed.
        cycle: u64,
    },
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Client(e) => write!(f, "{e}"),
            Self::NoSuchActuator { index, count } => {
                write!(f, "actuator {index}: the daemon has {count} actuators")
            }
            Self::PeriodMismatch {
                excitation_s,
                daemon_s,
            } => write!(
                f,
                "the excitation is for a {excitation_s} s period, the daemon runs at {daemon_s} s"
            ),
            Self::NotTracking {
                state,
                faults,
                owner,
                cycle,
            } => write!(
                f,
                "the actuator stopped tracking at cycle {cycle}: state {state:?}, faults {:#x}, \
                 owner {owner:#x}",
                faults.0
            ),
        }
    }
}

impl std::error::Error for SweepError {}

impl From<ClientError> for SweepError {
    fn from(e: ClientError) -> Self {
        Self::Client(e)
    }
}

/// How [`measure`] waits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasureOptions {
    /// Give up when no telemetry frame arrives for this long.
    pub frame_timeout: Duration,
    /// How long the actuator may take to show it is enabled and owned before the excitation
    /// starts.
    pub enable_timeout: Duration,
}

impl Default for MeasureOptions {
    fn default() -> Self {
        Self {
            frame_timeout: Duration::from_secs(1),
            enable_timeout: Duration::from_secs(2),
        }
    }
}

/// What the client saw of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct RunStats {
    /// The daemon cycle (telemetry sequence) the excitation's cycle 0 was.
    pub start_sequence: u64,
    /// Cycles of the excitation.
    pub cycles: u64,
    /// Telemetry frames of those cycles the client received.
    pub received: u64,
    /// Frames of those cycles it never saw (history 1: it was late, a newer frame replaced
    /// them).
    pub missed: u64,
    /// Received cycles whose applied F_d was not the excitation's value for that cycle (the
    /// setpoint came late and the daemon held the previous one).
    pub held: u64,
    /// Setpoint frames published.
    pub published: u64,
}

/// A measured sweep: the samples, what the client saw, and the response per window.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Every received sample of the excitation, in cycle order.
    pub samples: Vec<Sample>,
    /// Counts.
    pub stats: RunStats,
    /// [`Excitation::analyse`] of the samples, one per window.
    pub points: Vec<Result<ResponsePoint, FitError>>,
}

/// Runs `excitation` on actuator `actuator`, which the caller has claimed and enabled, and
/// estimates its response.
///
/// In step with the daemon: at each telemetry frame (cycle k) it publishes the force for
/// cycle k + 1 (the daemon takes the newest setpoint at the start of each cycle) and records
/// the frame's applied F_d and measured F_l under the frame's own cycle index. Frames it
/// misses are missing samples; setpoints it sends late are held by the daemon and show up in
/// the applied F_d; neither biases the fit (see [`response_at`](super::response_at)).
/// Before cycle 0 and after the end it commands the excitation's offset. It stops with
/// [`SweepError::NotTracking`] as soon as the actuator is not enabled and owned by this
/// client (a fault, a lost claim), and with the client's error when no telemetry came for
/// [`MeasureOptions::frame_timeout`] (the daemon went away or its loop stalls). `progress`
/// is called with the index of each [`Excitation::windows`] entry as its first cycle is
/// reached (a frequency of a stepped sweep, an analysis window of a chirp).
pub fn measure(
    client: &mut Client,
    actuator: usize,
    excitation: &Excitation,
    options: &MeasureOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<Measurement, SweepError> {
    let count = client.info().actuator_count;
    if actuator >= count as usize {
        return Err(SweepError::NoSuchActuator {
            index: actuator,
            count,
        });
    }
    let daemon_s = client.info().period_ns as f64 / 1e9;
    if (daemon_s - excitation.period_s()).abs() > 1e-9 * daemon_s.max(1e-12) {
        return Err(SweepError::PeriodMismatch {
            excitation_s: excitation.period_s(),
            daemon_s,
        });
    }
    let me = client.client_id();
    let total = excitation.cycles();
    let tolerance = 1e-9 * excitation.amplitude_n().max(excitation.offset_n().abs());
    let mut samples = Vec::with_capacity(usize::try_from(total).unwrap_or(0));
    let mut stats = RunStats {
        cycles: total,
        ..RunStats::default()
    };
    let mut start: Option<u64> = None;
    let began = Instant::now();
    let mut next_window = 0;
    loop {
        client.wait_cycle(Duration::from_millis(50))?;
        let Some(t) = client.telemetry()? else {
            client.check_publishing(options.frame_timeout)?;
            continue;
        };
        let seq = t.sequence;
        let a = t.actuators[actuator];
        drop(t);
        let tracking = a.state() == Some(ActuatorState::Enabled) && a.owner_client_id == me;
        let not_tracking = |cycle| SweepError::NotTracking {
            state: a.state(),
            faults: a.faults(),
            owner: a.owner_client_id,
            cycle,
        };
        let start_seq = match start {
            Some(s) => s,
            None => {
                if !tracking {
                    if began.elapsed() > options.enable_timeout {
                        return Err(not_tracking(0));
                    }
                    client.publish(|f| {
                        f.set(actuator, ActuatorSetpoint::force(excitation.offset_n()));
                    })?;
                    stats.published += 1;
                    continue;
                }
                // Cycle 0 is two cycles on, so the first value goes out a cycle ahead.
                let s = seq + 2;
                start = Some(s);
                stats.start_sequence = s;
                s
            }
        };
        if !tracking {
            return Err(not_tracking(seq.saturating_sub(start_seq)));
        }
        if seq >= start_seq {
            let cycle = seq - start_seq;
            if cycle >= total {
                break;
            }
            while excitation
                .windows()
                .get(next_window)
                .is_some_and(|w| w.first_cycle <= cycle)
            {
                progress(next_window);
                next_window += 1;
            }
            if (a.desired_force - excitation.force_at(cycle)).abs() > tolerance {
                stats.held += 1;
            }
            samples.push(Sample {
                cycle,
                desired: a.desired_force,
                measured: a.measured_force,
            });
        }
        let next = (seq + 1).saturating_sub(start_seq);
        let force = if seq + 1 < start_seq {
            excitation.offset_n()
        } else {
            excitation.force_at(next)
        };
        client.publish(|f| {
            f.set(actuator, ActuatorSetpoint::force(force));
        })?;
        stats.published += 1;
    }
    stats.received = samples.len() as u64;
    stats.missed = total - stats.received;
    let points = excitation.analyse(&samples);
    Ok(Measurement {
        samples,
        stats,
        points,
    })
}
