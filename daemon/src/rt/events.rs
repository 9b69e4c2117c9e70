//! The RT thread's events: what changed in a cycle, as fixed-size `Copy` values in a
//! preallocated ring for a non-RT thread to log (`crate::log`).
//!
//! The RT thread never formats or writes. After building a cycle's telemetry frame,
//! [`EventDetector::detect`] compares it with the previous cycle's and pushes one
//! [`RtEvent`] per change: a fault latched or cleared, an actuator's state, a bring-up step,
//! a bus's health, an overrun, setpoints refused. Detecting changes on the frame (rather
//! than at each place that latches a fault) sees every path that changes what telemetry
//! shows, and costs a few comparisons per actuator.
//!
//! Refused setpoints can come every cycle (a client writing out of bounds at the loop's
//! rate), and so can overruns on a loaded machine: each is reported at most once per
//! [`REPORT_INTERVAL_NS`] (refusals per actuator), with how many happened since the last
//! report, so a flood is one line a second.
//! A full ring drops the event and counts it ([`EventDetector::lost`], telemetry's
//! `timing.events_lost`); the RT thread never waits.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use sea_protocol::shm::MAX_ACTUATORS;
use sea_protocol::shm::setpoint::{SetpointFrameError, SetpointRejection};
use sea_protocol::shm::telemetry::TelemetryFrame;

use crate::ports::spsc;

/// Events the ring holds: at 1 kHz, 64 actuators each changing state twice in a cycle fill
/// an eighth of it; the drain thread empties it every [`crate::log::DRAIN_INTERVAL`].
pub const EVENT_RING_CAPACITY: usize = 1024;

/// The shortest time between two reports of refusals for one actuator, or of overruns, ns
/// (1 s).
pub const REPORT_INTERVAL_NS: u64 = 1_000_000_000;

/// The RT end of the event ring.
pub struct EventSender {
    ring: spsc::Sender<RtEvent>,
    lost: Arc<AtomicU64>,
}

/// The other end, for the thread that logs the events (`crate::log`).
pub struct EventReceiver {
    ring: spsc::Receiver<RtEvent>,
    lost: Arc<AtomicU64>,
}

impl EventReceiver {
    /// The oldest event not taken yet.
    pub fn recv(&mut self) -> Option<RtEvent> {
        self.ring.recv()
    }

    /// Events the RT thread dropped because the ring was full, since start.
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }
}

/// A ring of [`EVENT_RING_CAPACITY`] events, allocated now.
pub fn ring() -> (EventSender, EventReceiver) {
    ring_of(EVENT_RING_CAPACITY)
}

fn ring_of(capacity: usize) -> (EventSender, EventReceiver) {
    let (tx, rx) = spsc::channel(capacity);
    let lost = Arc::new(AtomicU64::new(0));
    (
        EventSender {
            ring: tx,
            lost: Arc::clone(&lost),
        },
        EventReceiver { ring: rx, lost },
    )
}

/// Why a setpoint entry was not applied (the last one of a report).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The frame's header is wrong (contract version, client id, mask).
    Frame(SetpointFrameError),
    /// The actuator is not claimed.
    NotClaimed,
    /// The entry is out of bounds, not finite or of an unknown mode.
    Invalid(SetpointRejection),
    /// Not from the claim's holder (another client, no or a wrong MAC, a replay).
    Foreign,
}

/// What happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// Faults were latched (`faults`: the new bits of telemetry's `faults`).
    FaultLatched {
        /// The actuator's index.
        actuator: u8,
        /// The newly latched `FaultFlags` bits.
        faults: u32,
        /// The last EMCY error code (0: none).
        emcy_code: u16,
    },
    /// Latched faults were cleared.
    FaultCleared {
        /// The actuator's index.
        actuator: u8,
        /// The cleared bits.
        faults: u32,
    },
    /// The actuator's `ActuatorState` changed.
    StateChanged {
        /// The actuator's index.
        actuator: u8,
        /// The state before (raw `ActuatorState`).
        from: u8,
        /// The state now.
        to: u8,
    },
    /// The drive's bring-up moved to another step (raw `BringUpPhase`).
    BringUpStep {
        /// The actuator's index.
        actuator: u8,
        /// The step before.
        from: u8,
        /// The step now.
        to: u8,
    },
    /// A bus's health changed (raw `BusHealth`).
    BusChanged {
        /// The bus's index.
        bus: u8,
        /// The health before.
        from: u8,
        /// The health now.
        to: u8,
    },
    /// Cycles ended after the next cycle's deadline. The event's cycle and time are the
    /// worst one's (the longest from its deadline to its end).
    Overrun {
        /// Overruns since the last report.
        count: u64,
        /// The worst one's time from its deadline to its end (wake-up latency plus compute
        /// time), ns: more than a period, or it would not have overrun.
        late_ns: u64,
        /// Its compute time, ns.
        compute_ns: u64,
        /// Its wake-up latency, ns.
        wake_latency_ns: u64,
        /// The period, ns.
        period_ns: u64,
        /// Overruns since start.
        overruns: u64,
    },
    /// Setpoint entries for the actuator were refused.
    SetpointRefused {
        /// The actuator's index.
        actuator: u8,
        /// Entries refused since the last report.
        count: u64,
        /// Why the last of them was.
        reason: Refusal,
    },
}

/// One event: when (the cycle and its CLOCK_MONOTONIC wake time) and what.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtEvent {
    /// The cycle it was seen in.
    pub cycle: u64,
    /// That cycle's telemetry timestamp, CLOCK_MONOTONIC ns.
    pub timestamp_ns: u64,
    /// What happened.
    pub kind: EventKind,
}

/// One actuator's values of the last cycle.
#[derive(Clone, Copy, Debug, Default)]
struct Seen {
    faults: u32,
    state: u8,
    phase: u8,
    refused: u64,
    /// Refusals counted but not yet reported.
    pending: u64,
    /// When the last refusal report went out (None: never).
    reported_ns: Option<u64>,
    /// The last refusal's reason.
    reason: Option<Refusal>,
}

/// Compares each cycle's telemetry with the last and pushes the differences into the ring
/// (see the module docs). Holds fixed arrays only: nothing allocates after [`new`](Self::new).
pub struct EventDetector {
    ring: EventSender,
    actuators: [Seen; MAX_ACTUATORS],
    buses: [u8; MAX_ACTUATORS],
    overruns: u64,
    /// Overruns not reported yet, the worst of them, and when the last report went out.
    overruns_pending: u64,
    worst: Option<Worst>,
    overrun_reported_ns: Option<u64>,
    lost: u64,
}

/// The worst overrun since the last report.
#[derive(Clone, Copy, Debug)]
struct Worst {
    at: (u64, u64),
    late_ns: u64,
    compute_ns: u64,
    wake_latency_ns: u64,
    period_ns: u64,
}

/// Whether a report last sent at `last` (None: never) may go out at `now_ns`.
fn report_due(last: Option<u64>, now_ns: u64) -> bool {
    last.is_none_or(|r| now_ns.saturating_sub(r) >= REPORT_INTERVAL_NS)
}

impl EventDetector {
    /// A detector pushing into `ring`.
    pub fn new(ring: EventSender) -> Self {
        Self {
            ring,
            actuators: [Seen::default(); MAX_ACTUATORS],
            buses: [0; MAX_ACTUATORS],
            overruns: 0,
            overruns_pending: 0,
            worst: None,
            overrun_reported_ns: None,
            lost: 0,
        }
    }

    /// Events dropped because the ring was full.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Notes why actuator `index`'s setpoint entry was just refused (the next report names
    /// the last reason).
    pub fn refused(&mut self, index: usize, reason: Refusal) {
        if let Some(a) = self.actuators.get_mut(index) {
            a.reason = Some(reason);
        }
    }

    /// Pushes this cycle's changes: `frame` is the telemetry just built (its
    /// `actuator_count` actuators), `buses` each bus's health (raw `BusHealth`) in bus order.
    pub fn detect(&mut self, frame: &TelemetryFrame, buses: impl IntoIterator<Item = u8>) {
        let at = (frame.timing.cycle, frame.timestamp_ns);
        let t = &frame.timing;
        if t.overruns > self.overruns {
            self.overruns_pending = self
                .overruns_pending
                .saturating_add(t.overruns - self.overruns);
            let late_ns = t.wake_latency_ns.saturating_add(t.compute_ns);
            if self.worst.is_none_or(|w| late_ns > w.late_ns) {
                self.worst = Some(Worst {
                    at,
                    late_ns,
                    compute_ns: t.compute_ns,
                    wake_latency_ns: t.wake_latency_ns,
                    period_ns: t.period_ns,
                });
            }
        }
        self.overruns = t.overruns;
        if report_due(self.overrun_reported_ns, frame.timestamp_ns) {
            self.report_overruns(frame.timestamp_ns);
        }
        for (i, health) in buses.into_iter().enumerate().take(MAX_ACTUATORS) {
            let Some(seen) = self.buses.get_mut(i) else {
                break;
            };
            let from = *seen;
            *seen = health;
            if from != health {
                let bus = i as u8;
                self.push(
                    at,
                    EventKind::BusChanged {
                        bus,
                        from,
                        to: health,
                    },
                );
            }
        }
        let actuators = frame.actuator_count as usize;
        for (i, a) in frame.actuators.iter().enumerate().take(actuators) {
            let Some(seen) = self.actuators.get(i).copied() else {
                break;
            };
            let actuator = i as u8;
            let latched = a.faults & !seen.faults;
            if latched != 0 {
                let emcy_code = a.last_emcy_code;
                self.push(
                    at,
                    EventKind::FaultLatched {
                        actuator,
                        faults: latched,
                        emcy_code,
                    },
                );
            }
            let cleared = seen.faults & !a.faults;
            if cleared != 0 {
                self.push(
                    at,
                    EventKind::FaultCleared {
                        actuator,
                        faults: cleared,
                    },
                );
            }
            if a.state != seen.state {
                self.push(
                    at,
                    EventKind::StateChanged {
                        actuator,
                        from: seen.state,
                        to: a.state,
                    },
                );
            }
            if a.bring_up_phase != seen.phase {
                self.push(
                    at,
                    EventKind::BringUpStep {
                        actuator,
                        from: seen.phase,
                        to: a.bring_up_phase,
                    },
                );
            }
            let refused = a.rejected_setpoints.saturating_add(a.foreign_setpoints);
            let mut pending = seen
                .pending
                .saturating_add(refused.saturating_sub(seen.refused));
            let mut reported_ns = seen.reported_ns;
            if pending > 0 && report_due(reported_ns, frame.timestamp_ns) {
                let reason = seen.reason.unwrap_or(Refusal::NotClaimed);
                self.push(
                    at,
                    EventKind::SetpointRefused {
                        actuator,
                        count: pending,
                        reason,
                    },
                );
                pending = 0;
                reported_ns = Some(frame.timestamp_ns);
            }
            if let Some(s) = self.actuators.get_mut(i) {
                *s = Seen {
                    faults: a.faults,
                    state: a.state,
                    phase: a.bring_up_phase,
                    refused,
                    pending,
                    reported_ns,
                    reason: seen.reason,
                };
            }
        }
    }

    /// Pushes the overruns not reported yet, if any (`now_ns`: the time of the report).
    fn report_overruns(&mut self, now_ns: u64) {
        let Some(w) = self.worst.take() else {
            return;
        };
        let count = core::mem::take(&mut self.overruns_pending);
        self.push(
            w.at,
            EventKind::Overrun {
                count,
                late_ns: w.late_ns,
                compute_ns: w.compute_ns,
                wake_latency_ns: w.wake_latency_ns,
                period_ns: w.period_ns,
                overruns: self.overruns,
            },
        );
        self.overrun_reported_ns = Some(now_ns);
    }

    /// Pushes what the once-a-second limit still holds back (overruns, refusals), as of
    /// `frame`: call it once the loop has ended, so its last events are not lost.
    pub fn flush(&mut self, frame: &TelemetryFrame) {
        let at = (frame.timing.cycle, frame.timestamp_ns);
        self.report_overruns(frame.timestamp_ns);
        for i in 0..MAX_ACTUATORS {
            let Some(seen) = self.actuators.get_mut(i) else {
                break;
            };
            if seen.pending == 0 {
                continue;
            }
            let count = core::mem::take(&mut seen.pending);
            seen.reported_ns = Some(frame.timestamp_ns);
            let reason = seen.reason.unwrap_or(Refusal::NotClaimed);
            self.push(
                at,
                EventKind::SetpointRefused {
                    actuator: i as u8,
                    count,
                    reason,
                },
            );
        }
    }

    fn push(&mut self, (cycle, timestamp_ns): (u64, u64), kind: EventKind) {
        let event = RtEvent {
            cycle,
            timestamp_ns,
            kind,
        };
        if self.ring.ring.send(event).is_err() {
            self.lost = self.lost.saturating_add(1);
            self.ring.lost.store(self.lost, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sea_protocol::shm::setpoint::SetpointField;
    use sea_protocol::shm::telemetry::FaultFlags;

    fn detector(capacity: usize) -> (EventDetector, EventReceiver) {
        let (tx, rx) = ring_of(capacity);
        (EventDetector::new(tx), rx)
    }

    fn drain(rx: &mut EventReceiver) -> Vec<EventKind> {
        std::iter::from_fn(|| rx.recv()).map(|e| e.kind).collect()
    }

    fn frame(cycle: u64) -> TelemetryFrame {
        let mut f = TelemetryFrame::new(2);
        f.timing.cycle = cycle;
        f.timestamp_ns = cycle * 1_000_000;
        f
    }

    #[test]
    fn a_change_is_one_event_and_no_change_is_none() {
        let (mut d, mut rx) = detector(16);
        let mut f = frame(1);
        d.detect(&f, [0]);
        assert!(
            drain(&mut rx).is_empty(),
            "nothing changed from the defaults"
        );
        f.timing.cycle = 2;
        f.actuators[1].faults = FaultFlags::SETPOINT_STALE | FaultFlags::EMCY;
        f.actuators[1].last_emcy_code = 0x2310;
        d.detect(&f, [0]);
        assert_eq!(
            drain(&mut rx),
            [EventKind::FaultLatched {
                actuator: 1,
                faults: FaultFlags::SETPOINT_STALE | FaultFlags::EMCY,
                emcy_code: 0x2310
            }]
        );
        d.detect(&f, [0]);
        assert!(
            drain(&mut rx).is_empty(),
            "a fault still latched is no new event"
        );
        f.actuators[1].faults = FaultFlags::EMCY;
        d.detect(&f, [2]);
        assert_eq!(
            drain(&mut rx),
            [
                EventKind::BusChanged {
                    bus: 0,
                    from: 0,
                    to: 2
                },
                EventKind::FaultCleared {
                    actuator: 1,
                    faults: FaultFlags::SETPOINT_STALE
                }
            ]
        );
    }

    #[test]
    fn overruns_are_reported_at_the_worst_cycle_once_a_second_and_flushed_at_the_end() {
        let (mut d, mut rx) = detector(16);
        let overrun = |d: &mut EventDetector, cycle: u64, overruns: u64, compute_ns: u64| {
            let mut f = frame(cycle);
            f.timing.overruns = overruns;
            f.timing.compute_ns = compute_ns;
            f.timing.wake_latency_ns = 100;
            f.timing.period_ns = 1_000_000;
            d.detect(&f, []);
            f
        };
        // The first at once, at its own cycle.
        overrun(&mut d, 1, 1, 1_500_000);
        let first: Vec<RtEvent> = std::iter::from_fn(|| rx.recv()).collect();
        assert_eq!(first.len(), 1);
        assert_eq!((first[0].cycle, first[0].timestamp_ns), (1, 1_000_000));
        // Three more within the second, the worst at cycle 300: held back...
        overrun(&mut d, 100, 2, 1_200_000);
        overrun(&mut d, 300, 3, 4_000_000);
        let last = overrun(&mut d, 600, 4, 1_100_000);
        assert!(
            drain(&mut rx).is_empty(),
            "held back by the once-a-second limit"
        );
        // ...until the loop ends: then one report, at the worst one's cycle.
        d.flush(&last);
        let held: Vec<RtEvent> = std::iter::from_fn(|| rx.recv()).collect();
        assert_eq!(held.len(), 1, "{held:?}");
        assert_eq!(held[0].cycle, 300);
        assert_eq!(
            held[0].kind,
            EventKind::Overrun {
                count: 3,
                late_ns: 4_000_100,
                compute_ns: 4_000_000,
                wake_latency_ns: 100,
                period_ns: 1_000_000,
                overruns: 4
            }
        );
        d.flush(&last);
        assert!(drain(&mut rx).is_empty(), "a second flush has nothing left");
    }

    #[test]
    fn a_refusal_flood_is_one_report_a_second_with_its_count() {
        let (mut d, mut rx) = detector(16);
        let reason = Refusal::Invalid(SetpointRejection::NotFinite(SetpointField::ForceFf));
        let mut reports = Vec::new();
        // 2.5 s at 1 kHz, one refused entry per cycle.
        for cycle in 1..=2500u64 {
            let mut f = frame(cycle);
            f.actuators[0].rejected_setpoints = cycle;
            d.refused(0, reason);
            d.detect(&f, []);
            reports.extend(drain(&mut rx));
        }
        let counts: Vec<u64> = reports
            .iter()
            .map(|k| match k {
                EventKind::SetpointRefused {
                    actuator: 0,
                    count,
                    reason: r,
                } if *r == reason => *count,
                other => panic!("unexpected {other:?}"),
            })
            .collect();
        // The first at once, then one per second with the refusals in between.
        assert_eq!(counts, [1, 1000, 1000]);
        // The last 499 are held back until the loop ends.
        let mut last = frame(2500);
        last.actuators[0].rejected_setpoints = 2500;
        d.flush(&last);
        assert!(matches!(
            drain(&mut rx)[..],
            [EventKind::SetpointRefused {
                actuator: 0,
                count: 499,
                ..
            }]
        ));
    }

    #[test]
    fn a_full_ring_counts_the_loss_and_does_not_block() {
        let (mut d, mut rx) = detector(1);
        let mut f = frame(1);
        d.detect(&f, []);
        f.actuators[0].state = 1;
        f.actuators[1].state = 1;
        d.detect(&f, []);
        assert_eq!(drain(&mut rx).len(), 1);
        assert_eq!((d.lost(), rx.lost()), (1, 1));
    }
}
