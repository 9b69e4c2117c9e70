//! An adversary of issue 13 finding 2: a local process with iceoryx2 ports of its own on the
//! daemon's services (what any process that can open them has), no sea-client: it reads the
//! owner's id from telemetry, reads the owner's setpoint frames as the daemon does (a
//! subscriber of `setpoints` maps every publisher's data segment), publishes frames of its
//! own and sends raw control requests.

use std::time::{Duration, Instant};

use iceoryx2::port::client::Client as RrClient;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use sea_ipc::Service as Transport;
use sea_protocol::shm::control::{ControlRequest, ControlResponse};
use sea_protocol::shm::names::{MAX_SERVICE_NAME_LEN, Service, service_name};
use sea_protocol::shm::setpoint::SetpointFrame;
use sead::ipc::IpcOptions;

/// How long a raw request waits for its answer (an answer normally takes well under 1 ms).
const ANSWER_PATIENCE: Duration = Duration::from_secs(10);

/// The adversary's ports (drop them before the daemon stops).
pub struct Adversary {
    control: RrClient<Transport, ControlRequest, (), ControlResponse, ()>,
    setpoints: Publisher<Transport, SetpointFrame, ()>,
    observer: Subscriber<Transport, SetpointFrame, ()>,
    // Declared last: dropped after its ports.
    _node: Node<Transport>,
}

fn name(instance: &str, service: Service) -> ServiceName {
    let mut buf = [0u8; MAX_SERVICE_NAME_LEN];
    ServiceName::new(service_name(instance, service, &mut buf).unwrap()).unwrap()
}

impl Adversary {
    /// Opens the services of `instance` under `options` (the daemon must be serving).
    pub fn open(options: &IpcOptions, instance: &str) -> Self {
        let transport = options.transport().unwrap();
        let node = NodeBuilder::new()
            .config(transport.config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Transport>()
            .unwrap();
        let control = node
            .service_builder(&name(instance, Service::Control))
            .request_response::<ControlRequest, ControlResponse>()
            .open()
            .unwrap()
            .client_builder()
            .create()
            .unwrap();
        let setpoints = node
            .service_builder(&name(instance, Service::Setpoints))
            .publish_subscribe::<SetpointFrame>()
            .open()
            .unwrap();
        Self {
            control,
            setpoints: setpoints.publisher_builder().create().unwrap(),
            observer: setpoints.subscriber_builder().create().unwrap(),
            _node: node,
        }
    }

    /// Sends `request` as it is and waits for the answer.
    pub fn request(&self, request: ControlRequest) -> ControlResponse {
        let pending = self.control.send_copy(request).unwrap();
        let deadline = Instant::now() + ANSWER_PATIENCE;
        loop {
            if let Some(r) = pending.receive().unwrap() {
                return *r.payload();
            }
            assert!(Instant::now() < deadline, "no answer to {request:?}");
            // iceoryx2 0.10 has no blocking receive for responses: poll.
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// Publishes `frame` byte for byte.
    pub fn publish(&self, frame: SetpointFrame) {
        self.setpoints.send_copy(frame).unwrap();
    }

    /// The frames other publishers sent since the last call (as many as its buffer holds).
    pub fn observe(&self) -> Vec<SetpointFrame> {
        let own = self.setpoints.id().value();
        let mut frames = Vec::new();
        while let Some(sample) = self.observer.receive().unwrap() {
            if sample.origin().value() != own {
                frames.push(*sample.payload());
            }
        }
        frames
    }
}
