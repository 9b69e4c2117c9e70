//! What an adversary or a failing environment does to a running stack, from outside it:
//! frames written on a vcan interface by a raw socket of its own ([`CanInjector`]: forged
//! error frames, floods), the interface taken down and up (`ip link`, [`set_link`]), and
//! setpoint frames published on the daemon's setpoint service by a process that does not
//! hold the claim ([`Forger`]: it knows only what telemetry and `sea status` show, the
//! owner's client id).

use std::os::fd::{AsFd, AsRawFd};
use std::path::Path;
use std::process::Command;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use nix::errno::Errno;
use sea_protocol::shm::names::{MAX_SERVICE_NAME_LEN, Service as ServiceKind, service_name};
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::{CONTRACT_VERSION, MAX_ACTUATORS};
use socketcan::{CanFdSocket, Socket};

use crate::observer::ERR_FLAG;

/// A raw CAN socket that writes whatever it is told to, as any process on the host can.
pub struct CanInjector {
    socket: CanFdSocket,
}

impl CanInjector {
    /// Opens a raw socket on `interface`.
    pub fn open(interface: &str) -> Self {
        let socket = CanFdSocket::open(interface)
            .unwrap_or_else(|e| panic!("injector: cannot open {interface}: {e}"));
        Self { socket }
    }

    /// Writes one classic frame with raw identifier word `can_id` (flags included) and
    /// `data`; the `errno` when the kernel refuses it (a full queue: `ENOBUFS`).
    fn write(&self, can_id: u32, data: &[u8]) -> Result<(), Errno> {
        // struct can_frame: can_id (host order), len, pad, res0, len8_dlc, data[8].
        let mut raw = [0u8; 16];
        raw[..4].copy_from_slice(&can_id.to_ne_bytes());
        let n = data.len().min(8);
        raw[4] = n as u8;
        raw[8..8 + n].copy_from_slice(&data[..n]);
        let fd = self.socket.as_fd();
        match nix::unistd::write(fd, &raw) {
            Ok(16) => Ok(()),
            Ok(_) => Err(Errno::EIO),
            Err(e) => Err(e),
        }
    }

    /// Forges an error frame of class `class` (e.g. [`ERR_BUSOFF`](crate::observer::ERR_BUSOFF)):
    /// what a controller driver reports, written by an ordinary process.
    pub fn error_frame(&self, class: u32) -> Result<(), Errno> {
        self.write(ERR_FLAG | class, &[0; 8])
    }

    /// Writes a classic data frame on 11-bit identifier `id`.
    pub fn data_frame(&self, id: u16, data: &[u8]) -> Result<(), Errno> {
        self.write(u32::from(id & 0x7FF), data)
    }

    /// The socket's descriptor (for `poll`).
    pub fn raw_fd(&self) -> i32 {
        self.socket.as_raw_fd()
    }
}

/// Takes `interface` down (`up = false`) or up with `ip link set`, as root does; panics
/// with `ip`'s output when it fails.
pub fn set_link(interface: &str, up: bool) {
    let out = Command::new("ip")
        .args(["link", "set", interface, if up { "up" } else { "down" }])
        .output()
        .expect("run ip");
    assert!(
        out.status.success(),
        "ip link set {interface} {}: {}",
        if up { "up" } else { "down" },
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A publisher on the daemon's setpoint service that is not the claim's holder.
pub struct Forger {
    publisher: Publisher<sea_ipc::Service, SetpointFrame, ()>,
    // Declared last: dropped after its port.
    _node: Node<sea_ipc::Service>,
}

impl Forger {
    /// [`Forger::open`] on `rig`'s instance, root and prefix (what its clients are given).
    pub fn open_for(rig: &crate::rig::Rig) -> Result<Self, String> {
        let env = rig.client_env();
        let get = |k: &str| {
            env.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.clone())
                .unwrap_or_default()
        };
        Self::open(
            &get("SEA_INSTANCE"),
            Path::new(&get(sea_client::connection::ROOT_ENV)),
            &get(sea_client::connection::PREFIX_ENV),
        )
    }

    /// Opens `sea/<instance>/setpoints` under iceoryx2 root `root` and prefix `prefix` (what
    /// any process that can read the root directory can do).
    pub fn open(instance: &str, root: &Path, prefix: &str) -> Result<Self, String> {
        let ipc = sea_ipc::Ipc::new(Some(root), Some(prefix)).map_err(|e| e.to_string())?;
        let node = NodeBuilder::new()
            .config(ipc.config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<sea_ipc::Service>()
            .map_err(|e| format!("node: {e:?}"))?;
        let mut buf = [0u8; MAX_SERVICE_NAME_LEN];
        let name = service_name(instance, ServiceKind::Setpoints, &mut buf)
            .map_err(|e| format!("{e:?}"))?;
        let name = ServiceName::new(name).map_err(|e| format!("{e:?}"))?;
        let service = node
            .service_builder(&name)
            .publish_subscribe::<SetpointFrame>()
            .open()
            .map_err(|e| format!("open setpoints: {e:?}"))?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| format!("publisher: {e:?}"))?;
        Ok(Self {
            publisher,
            _node: node,
        })
    }

    /// Publishes one frame in `client_id`'s name: `setpoint` for `actuator`, with
    /// `sequence`, as the owner's library would fill it (version, timestamp).
    pub fn send(
        &mut self,
        client_id: u64,
        sequence: u64,
        actuator: usize,
        setpoint: ActuatorSetpoint,
    ) -> Result<(), String> {
        assert!(actuator < MAX_ACTUATORS);
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| format!("loan: {e:?}"))?;
        let mut frame = SetpointFrame::new(client_id);
        frame.set(actuator, setpoint);
        frame.version = CONTRACT_VERSION;
        frame.sequence = sequence;
        frame.timestamp_ns = monotonic_ns();
        sample
            .write_payload(frame)
            .send()
            .map(drop)
            .map_err(|e| format!("send: {e:?}"))
    }
}

/// CLOCK_MONOTONIC, ns (the clock of a setpoint frame's timestamp).
fn monotonic_ns() -> u64 {
    let ts = nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).expect("clock");
    ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
}
