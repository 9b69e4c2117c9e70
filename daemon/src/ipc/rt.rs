//! The RT thread's ports: the setpoint subscriber, the telemetry publisher and the cycle
//! notifier, created on the RT thread by [`RtIpc::open`].

use std::sync::Arc;
use std::sync::atomic::Ordering;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use sea_ipc::{Ipc, Service as Transport};
use sea_protocol::shm::FixedName;
use sea_protocol::shm::setpoint::SetpointFrame;
use sea_protocol::shm::telemetry::TelemetryFrame;

use super::{
    IpcCounters, IpcError, cycle_service, make_node, secure, setpoint_service, telemetry_service,
};
use crate::ports::{MAX_CLIENTS, SetpointSource, TelemetrySink};

/// The RT thread's part of the IPC layer before it is opened: `Send`, so it can be handed to
/// the RT thread, which then calls [`open`](Self::open) on itself.
pub struct RtIpc {
    transport: Ipc,
    instance: FixedName,
    epoch: u64,
    counters: Arc<IpcCounters>,
}

impl RtIpc {
    pub(super) fn new(
        transport: Ipc,
        instance: FixedName,
        epoch: u64,
        counters: Arc<IpcCounters>,
    ) -> Self {
        Self {
            transport,
            instance,
            epoch,
            counters,
        }
    }

    /// Creates the RT thread's node and ports; call it on the RT thread (the results are
    /// `!Send`), before the first cycle (it allocates).
    pub fn open(self) -> Result<(IpcSetpointSource, IpcTelemetrySink), IpcError> {
        let node = Arc::new(make_node(self.transport.config(), "sead-rt")?);
        let port_err = |name: &str, e: &dyn std::fmt::Debug| IpcError::Port {
            name: name.to_string(),
            reason: format!("{e:?}"),
        };
        let setpoints = setpoint_service(&node, &self.instance)?;
        let subscriber = setpoints
            .subscriber_builder()
            .create()
            .map_err(|e| port_err("setpoints", &e))?;
        let telemetry = telemetry_service(&node, &self.instance)?;
        let publisher = telemetry
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_err("telemetry", &e))?;
        let cycle = cycle_service(&node, &self.instance)?;
        let notifier = cycle
            .notifier_builder()
            .create()
            .map_err(|e| port_err("cycle", &e))?;
        // The files just created, group-only before the first cycle.
        secure(&self.transport, &self.counters);
        Ok((
            IpcSetpointSource {
                subscriber,
                newest: Box::new([SetpointFrame::new(0); MAX_CLIENTS]),
                origins: [0; MAX_CLIENTS],
                _node: Arc::clone(&node),
                counters: Arc::clone(&self.counters),
            },
            IpcTelemetrySink {
                publisher,
                notifier,
                epoch: self.epoch,
                _node: node,
                counters: self.counters,
            },
        ))
    }
}

/// The setpoint subscriber as a [`SetpointSource`]: each [`drain`](SetpointSource::drain)
/// receives every frame waiting (at most [`SETPOINT_BUFFER`](super::SETPOINT_BUFFER) per
/// publisher), keeps the newest per publisher port in preallocated slots, and hands those on
/// (at most [`MAX_CLIENTS`], the service's publisher limit; frames of further publishers are
/// dropped and counted in [`IpcCounters::setpoints_dropped`]). Per publisher, not per client
/// id: the id in a frame is the writer's claim, and another process's frame carrying the
/// owner's id must not replace the owner's (issue 13 finding 2; the RT loop checks which of
/// the two is authentic). `receive` does not allocate (measured by `ipc::alloc_tests`: 0
/// allocations per drain).
pub struct IpcSetpointSource {
    subscriber: Subscriber<Transport, SetpointFrame, ()>,
    newest: Box<[SetpointFrame; MAX_CLIENTS]>,
    /// The publisher port of each slot of `newest` (iceoryx2's id of the connection the
    /// sample came through, not anything the sender wrote).
    origins: [u128; MAX_CLIENTS],
    _node: Arc<Node<Transport>>,
    counters: Arc<IpcCounters>,
}

/// Upper bound on samples taken per drain (every publisher's full buffer).
const MAX_RECEIVES_PER_DRAIN: usize = MAX_CLIENTS * super::SETPOINT_BUFFER;

impl SetpointSource for IpcSetpointSource {
    fn drain(&mut self, f: &mut dyn FnMut(&SetpointFrame)) {
        let mut used = 0usize;
        for _ in 0..MAX_RECEIVES_PER_DRAIN {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    self.counters
                        .setpoints_received
                        .fetch_add(1, Ordering::Relaxed);
                    let frame: &SetpointFrame = sample.payload();
                    let origin = sample.origin().value();
                    let seen = self.origins.iter().take(used).position(|&o| o == origin);
                    if let Some(slot) = seen.and_then(|k| self.newest.get_mut(k)) {
                        *slot = *frame;
                    } else if let (Some(slot), Some(o)) =
                        (self.newest.get_mut(used), self.origins.get_mut(used))
                    {
                        *slot = *frame;
                        *o = origin;
                        used += 1;
                    } else {
                        self.counters
                            .setpoints_dropped
                            .fetch_add(1, Ordering::Relaxed);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    self.counters.receive_errors.fetch_add(1, Ordering::Relaxed);
                    break;
                }
            }
        }
        for frame in self.newest.iter().take(used) {
            f(frame);
        }
    }
}

/// The telemetry publisher and cycle notifier as a [`TelemetrySink`]. `publish` loans a
/// sample in shared memory, copies the frame into it (setting
/// [`daemon_epoch`](TelemetryFrame::daemon_epoch) to this run's epoch) and sends it; a failed
/// loan or send is counted in [`IpcCounters::publish_errors`], never waited on.
///
/// Allocation: iceoryx2 0.10's `loan_uninit` allocates one small object per sample (freed
/// when it is sent); `send` and `notify` allocate nothing. Measured by
/// `ipc::alloc_tests` (counting allocator, printed with `--nocapture`). The RT loop's
/// zero-allocation test therefore runs with the in-memory sink, and this one bounded,
/// constant-size allocation per cycle is the documented exception.
pub struct IpcTelemetrySink {
    publisher: Publisher<Transport, TelemetryFrame, ()>,
    notifier: Notifier<Transport>,
    epoch: u64,
    _node: Arc<Node<Transport>>,
    counters: Arc<IpcCounters>,
}

impl TelemetrySink for IpcTelemetrySink {
    fn publish(&mut self, frame: &TelemetryFrame) {
        let Ok(sample) = self.publisher.loan_uninit() else {
            self.counters.publish_errors.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let mut sample = sample.write_payload(*frame);
        sample.payload_mut().daemon_epoch = self.epoch;
        match sample.send() {
            Ok(_) => {
                self.counters
                    .telemetry_published
                    .fetch_add(1, Ordering::Relaxed);
            }
            Err(_) => {
                self.counters.publish_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    fn notify_cycle(&mut self) {
        if self.notifier.notify().is_err() {
            self.counters.notify_errors.fetch_add(1, Ordering::Relaxed);
        }
    }
}
