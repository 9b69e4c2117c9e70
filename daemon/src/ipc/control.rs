//! The control thread: answers `sea/<instance>/control` requests, turns the validated ones
//! into [`RtCommand`]s, and releases the actuators of clients that died.
//!
//! Claims carry credentials (issue 13 finding 2, `sea_protocol::shm::auth`): a client's first
//! claim agrees on its claim key by X25519 (the key goes into [`Ownership`], where the RT
//! thread checks every setpoint frame against it); every later request of that client must
//! carry a MAC under the key and a request id above its last one, or it is refused with
//! `BadCredential`, whatever client id it names. The key is dropped when the client holds
//! nothing any more. No key is logged, shown or sent.
//!
//! [`Ownership`]: crate::ports::Ownership

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use sea_ipc::{Ipc, Service as Transport};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::auth::{ClaimKey, KeyAgreementError, KeyPair, Role, Signed};
use sea_protocol::shm::control::{
    ControlRequest, ControlRequestKind, ControlResponse, ControlResult, CredentialRejection,
    DaemonInfo, NO_ACTUATOR, PUBLIC_KEY_LEN,
};
use sea_protocol::shm::names::Service as ServiceKind;

use super::{
    IpcCounters, IpcError, MAX_CONTROL_CLIENTS, MAX_NODES, cycle_service, make_node, name_of,
    secure, setpoint_service, telemetry_service,
};
use crate::ports::{IpcPorts, ReleaseReason, RtCommand, RtReply};

/// How long the RT thread may take to answer a command before the request is answered
/// `NotReady` (it answers within one cycle while it runs).
pub const RT_REPLY_TIMEOUT: Duration = Duration::from_secs(1);
/// How often owners are checked for liveness.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(50);
/// How often dead iceoryx2 nodes are cleaned up, and the daemon's files given group-only
/// modes ([`sea_ipc::secure`]), while running.
pub const CLEANUP_PERIOD: Duration = Duration::from_secs(1);
/// The control thread's polling period (iceoryx2 0.10's server has no blocking receive).
const POLL: Duration = Duration::from_micros(500);

type Request = ActiveRequest<Transport, ControlRequest, (), ControlResponse, ()>;

/// A claimant's process, identified by pid and start time (so a reused pid is not mistaken
/// for the same process).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Process {
    pid: u32,
    start_time: Option<u64>,
}

impl Process {
    fn of(pid: u32) -> Self {
        Self {
            pid,
            start_time: start_time(pid),
        }
    }

    fn is_alive(&self) -> bool {
        match (start_time(self.pid), self.start_time) {
            (None, _) => false,
            (Some(now), Some(then)) => now == then,
            (Some(_), None) => true,
        }
    }
}

/// Field 22 of `/proc/<pid>/stat` (start time in clock ticks since boot), or `None` if the
/// process does not exist (or /proc is not readable).
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may contain spaces.
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(19)?.parse().ok()
}

struct Pending {
    request: Request,
    copy: ControlRequest,
    /// The requester's claim key, to sign the answer.
    key: ClaimKey,
    deadline: Instant,
}

/// A claim holder: its process (for liveness) and the request id of its last accepted signed
/// request (a signed request must be newer).
#[derive(Clone, Copy, Debug)]
struct Holder {
    process: Process,
    last_request: u64,
}

struct Control {
    ports: IpcPorts,
    epoch: u64,
    counters: Arc<IpcCounters>,
    /// Every client that holds a claim (and so a key in the ownership table).
    clients: HashMap<u64, Holder>,
    pending: HashMap<u64, Pending>,
    deferred: std::collections::VecDeque<RtCommand>,
    next_id: u64,
    /// Refused credentials not logged yet, and when the last were (see [`Control::refuse_credential`]).
    refusals_unlogged: u64,
    refusals_logged_at: Option<Instant>,
}

/// The shortest time between two log lines about refused credentials: a process flooding
/// forged requests is one line a second (every refusal is counted in the IPC counters).
const REFUSAL_LOG_INTERVAL: Duration = Duration::from_secs(1);

pub(super) fn run(
    ports: IpcPorts,
    transport: Ipc,
    epoch: u64,
    stop: Arc<AtomicBool>,
    counters: Arc<IpcCounters>,
    ready: Sender<Result<(), IpcError>>,
) {
    let setup = || -> Result<_, IpcError> {
        let node = make_node(transport.config(), "sead-control")?;
        // Stale resources of dead nodes (a daemon killed with SIGKILL, crashed clients).
        let cleaned = node.try_cleanup_dead_nodes();
        counters
            .dead_nodes_cleaned
            .fetch_add(cleaned.cleanups, Ordering::Relaxed);
        let instance = ports.description.instance;
        // Data services first, control last: a client that finds `control` finds the rest.
        let setpoints = setpoint_service(&node, &instance)?;
        let telemetry = telemetry_service(&node, &instance)?;
        let cycle = cycle_service(&node, &instance)?;
        let name = name_of(&instance, ServiceKind::Control)?;
        let control = node
            .service_builder(&name)
            .request_response::<ControlRequest, ControlResponse>()
            .max_servers(1)
            .max_clients(MAX_CONTROL_CLIENTS)
            .max_nodes(MAX_NODES)
            .max_active_requests_per_client(2)
            .open_or_create()
            .map_err(|e| IpcError::Service {
                name: name.to_string(),
                reason: format!("{e:?}"),
            })?;
        let server = control.server_builder().create().map_err(|e| match e {
            // The service has room for one server: a live daemon of this instance holds it
            // (a dead one's port was cleaned above).
            iceoryx2::service::port_factory::server::ServerCreateError::ExceedsMaxSupportedServers => {
                IpcError::AlreadyRunning {
                    instance: instance.as_str().unwrap_or("?").to_string(),
                }
            }
            e => IpcError::Port {
                name: name.to_string(),
                reason: format!("{e:?}"),
            },
        })?;
        Ok((node, (setpoints, telemetry, cycle, control), server))
    };
    let (node, _services, server) = match setup() {
        Ok(v) => v,
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    // Before a client is told the services exist.
    secure(&transport, &counters);
    let _ = ready.send(Ok(()));
    let mut c = Control {
        ports,
        epoch,
        counters,
        clients: HashMap::new(),
        pending: HashMap::new(),
        deferred: Default::default(),
        next_id: 1,
        refusals_unlogged: 0,
        refusals_logged_at: None,
    };
    let mut last_liveness = Instant::now();
    let mut last_cleanup = Instant::now();
    while !stop.load(Ordering::Acquire) {
        c.flush_deferred();
        c.take_replies();
        while let Ok(Some(request)) = server.receive() {
            c.handle(request);
        }
        c.expire(Instant::now());
        if last_liveness.elapsed() >= LIVENESS_PERIOD {
            last_liveness = Instant::now();
            c.check_liveness();
        }
        if last_cleanup.elapsed() >= CLEANUP_PERIOD {
            last_cleanup = Instant::now();
            let cleaned = node.try_cleanup_dead_nodes();
            c.counters
                .dead_nodes_cleaned
                .fetch_add(cleaned.cleanups, Ordering::Relaxed);
            // What the RT thread's ports and new connections created since.
            secure(&transport, &c.counters);
        }
        std::thread::sleep(POLL);
    }
    // Nobody will answer the pending ones any more.
    let ids: Vec<u64> = c.pending.keys().copied().collect();
    for id in ids {
        if let Some(p) = c.pending.remove(&id) {
            c.respond_signed(&p, ControlResult::NotReady, NO_ACTUATOR, 0);
        }
    }
}

impl Control {
    fn info(&self) -> DaemonInfo {
        let mut info = self.ports.description.info(
            self.epoch,
            self.ports.status.degraded(),
            &self.ports.ownership,
        );
        for (pid, owner) in info.owner_pids.iter_mut().zip(info.owners) {
            *pid = self.clients.get(&owner).map_or(0, |h| h.process.pid);
        }
        info
    }

    fn response(
        &self,
        copy: &ControlRequest,
        result: ControlResult,
        actuator: u32,
        detail: u32,
    ) -> ControlResponse {
        let mut response = ControlResponse::new(copy, result, self.info());
        response.actuator = actuator;
        if result != ControlResult::VersionMismatch {
            response.detail = detail;
        }
        response
    }

    /// Answers `request`; signed with `key` when the request's credential was accepted.
    fn respond(
        &self,
        request: &Request,
        copy: &ControlRequest,
        result: ControlResult,
        actuator: u32,
        detail: u32,
        key: Option<&ClaimKey>,
    ) {
        let mut response = self.response(copy, result, actuator, detail);
        if let Some(key) = key {
            response.sign(key);
        }
        self.send(request, response);
    }

    /// Answers a request the RT thread answered (its credential was accepted: signed).
    fn respond_signed(&self, p: &Pending, result: ControlResult, actuator: u32, detail: u32) {
        self.respond(&p.request, &p.copy, result, actuator, detail, Some(&p.key));
    }

    fn refuse_credential(
        &mut self,
        request: &Request,
        copy: &ControlRequest,
        why: CredentialRejection,
    ) {
        self.counters
            .credentials_refused
            .fetch_add(1, Ordering::Relaxed);
        self.refusals_unlogged += 1;
        let due = self
            .refusals_logged_at
            .is_none_or(|t| t.elapsed() >= REFUSAL_LOG_INTERVAL);
        if due {
            tracing::warn!(
                client = format!("{:#x}", copy.client_id).as_str(),
                pid = copy.client_pid,
                reason = ?why,
                count = self.refusals_unlogged,
                "{} control request(s) refused for a bad credential, the last naming client \
                 {:#x} (pid {}): {why:?}",
                self.refusals_unlogged,
                copy.client_id,
                copy.client_pid
            );
            self.refusals_unlogged = 0;
            self.refusals_logged_at = Some(Instant::now());
        }
        self.respond(
            request,
            copy,
            ControlResult::BadCredential,
            NO_ACTUATOR,
            why.raw(),
            None,
        );
    }

    /// The claim key of `copy.client_id` if `copy` proves it holds it (MAC under the key, a
    /// request id above its last accepted one); otherwise answers `BadCredential`.
    fn authenticate(&mut self, request: &Request, copy: &ControlRequest) -> Option<ClaimKey> {
        let key = self.ports.ownership.key(copy.client_id);
        let holder = self.clients.get_mut(&copy.client_id);
        let why = match (key, holder) {
            (Some(key), Some(holder)) if copy.verify(&key) => {
                if copy.request_id > holder.last_request {
                    holder.last_request = copy.request_id;
                    return Some(key);
                }
                CredentialRejection::Replayed
            }
            _ => CredentialRejection::WrongMac,
        };
        self.refuse_credential(request, copy, why);
        None
    }

    fn send(&self, request: &Request, response: ControlResponse) {
        self.counters.requests.fetch_add(1, Ordering::Relaxed);
        // A client that went away cannot be answered; nothing else to do.
        if let Ok(loan) = request.loan_uninit() {
            let _ = loan.write_payload(response).send();
        }
    }

    fn handle(&mut self, request: Request) {
        let copy = *request.payload();
        let count = self.ports.description.actuators.len();
        let kind = match copy.check(count) {
            Ok(kind) => kind,
            Err((result, actuator)) => {
                self.respond(&request, &copy, result, actuator, 0, None);
                return;
            }
        };
        let mask = copy.actuators;
        match kind {
            ControlRequestKind::GetInfo => {
                self.respond(&request, &copy, ControlResult::Ok, NO_ACTUATOR, 0, None)
            }
            ControlRequestKind::Claim => self.claim(&request, &copy),
            ControlRequestKind::Release => {
                if let Some(i) = self.first_not_owned(&copy) {
                    self.respond(&request, &copy, ControlResult::NotOwner, i, 0, None);
                    return;
                }
                let Some(key) = self.authenticate(&request, &copy) else {
                    return;
                };
                self.release(copy.client_id, mask, ReleaseReason::Released);
                self.respond(
                    &request,
                    &copy,
                    ControlResult::Ok,
                    NO_ACTUATOR,
                    0,
                    Some(&key),
                );
            }
            ControlRequestKind::Enable
            | ControlRequestKind::Disable
            | ControlRequestKind::ClearFaults
            | ControlRequestKind::SetGains => {
                if let Some(i) = self.first_not_owned(&copy) {
                    self.respond(&request, &copy, ControlResult::NotOwner, i, 0, None);
                    return;
                }
                let Some(key) = self.authenticate(&request, &copy) else {
                    return;
                };
                if kind == ControlRequestKind::SetGains {
                    for i in mask.iter() {
                        let Some(a) = self.ports.description.actuators.get(i) else {
                            continue;
                        };
                        if let Err(why) = copy.gains.validate(&a.gain_bounds) {
                            self.respond(
                                &request,
                                &copy,
                                ControlResult::InvalidGains,
                                i as u32,
                                why.detail(),
                                Some(&key),
                            );
                            return;
                        }
                    }
                }
                let id = self.next_id;
                self.next_id += 1;
                let command = match kind {
                    ControlRequestKind::Enable => RtCommand::Enable {
                        request_id: id,
                        actuators: mask,
                    },
                    ControlRequestKind::Disable => RtCommand::Disable {
                        request_id: id,
                        actuators: mask,
                    },
                    ControlRequestKind::ClearFaults => RtCommand::ClearFaults {
                        request_id: id,
                        actuators: mask,
                    },
                    _ => RtCommand::SetGains {
                        request_id: id,
                        actuators: mask,
                        gains: copy.gains,
                    },
                };
                if self.ports.commands.send(command).is_err() {
                    // The RT thread is not draining its queue (not running yet or stuck).
                    self.respond(
                        &request,
                        &copy,
                        ControlResult::NotReady,
                        NO_ACTUATOR,
                        0,
                        Some(&key),
                    );
                    return;
                }
                self.pending.insert(
                    id,
                    Pending {
                        request,
                        copy,
                        key,
                        deadline: Instant::now() + RT_REPLY_TIMEOUT,
                    },
                );
            }
        }
    }

    fn first_not_owned(&self, copy: &ControlRequest) -> Option<u32> {
        copy.actuators
            .iter()
            .find(|&i| self.ports.ownership.owner(i) != copy.client_id)
            .map(|i| i as u32)
    }

    fn claim(&mut self, request: &Request, copy: &ControlRequest) {
        if copy.client_pid == 0 {
            // Without a pid the daemon could not notice the client's death.
            self.respond(
                request,
                copy,
                ControlResult::NoClientId,
                NO_ACTUATOR,
                0,
                None,
            );
            return;
        }
        // A holder proves its key; a newcomer agrees on one (its answer carries the daemon's
        // public key, and is signed with the new key: the client's check that both hold it).
        let first = self.ports.ownership.key(copy.client_id).is_none();
        let (key, public_key) = if first {
            match Self::agree(copy) {
                Ok(agreed) => agreed,
                Err(KeyAgreementError::NotContributory) => {
                    self.refuse_credential(request, copy, CredentialRejection::NoPublicKey);
                    return;
                }
                Err(KeyAgreementError::NoRandomness) => {
                    self.respond(request, copy, ControlResult::NotReady, NO_ACTUATOR, 0, None);
                    return;
                }
            }
        } else {
            match self.authenticate(request, copy) {
                Some(key) => (key, [0; PUBLIC_KEY_LEN]),
                None => return,
            }
        };
        let mut taken = ActuatorMask::EMPTY;
        for i in copy.actuators.iter() {
            let before = self.ports.ownership.owner(i);
            match self.ports.ownership.try_claim(i, copy.client_id) {
                Ok(()) => {
                    if before == 0 {
                        taken.insert(i);
                    }
                }
                Err(owner) => {
                    // All or nothing: give back what this request took.
                    for j in taken.iter() {
                        self.ports.ownership.release(j, copy.client_id);
                    }
                    let mut response =
                        ControlResponse::new(copy, ControlResult::OwnedByOtherClient, self.info());
                    response.actuator = i as u32;
                    response.owner_client_id = owner;
                    response.owner_pid = self.clients.get(&owner).map_or(0, |h| h.process.pid);
                    if !first {
                        response.sign(&key);
                    }
                    self.send(request, response);
                    return;
                }
            }
        }
        if first {
            if !self.ports.ownership.register_key(copy.client_id, key) {
                // Cannot happen (a slot per actuator, an owner owns one at least): refuse
                // rather than leave actuators owned without a key.
                for j in taken.iter() {
                    self.ports.ownership.release(j, copy.client_id);
                }
                self.respond(request, copy, ControlResult::NotReady, NO_ACTUATOR, 0, None);
                return;
            }
            self.clients.insert(
                copy.client_id,
                Holder {
                    process: Process::of(copy.client_pid),
                    last_request: copy.request_id,
                },
            );
        }
        if !taken.is_empty() {
            let names = self.names(taken);
            tracing::info!(
                client = format!("{:#x}", copy.client_id).as_str(),
                pid = copy.client_pid,
                actuators = names.as_str(),
                "client {:#x} (pid {}) claimed {names}",
                copy.client_id,
                copy.client_pid
            );
        }
        let mut response = ControlResponse::new(copy, ControlResult::Ok, self.info());
        response.public_key = public_key;
        response.sign(&key);
        self.send(request, response);
    }

    /// The names of `mask`'s actuators, comma-separated.
    fn names(&self, mask: ActuatorMask) -> String {
        let names: Vec<String> = mask
            .iter()
            .map(|i| {
                self.ports
                    .description
                    .actuators
                    .get(i)
                    .and_then(|a| a.name.as_str().ok().map(str::to_owned))
                    .unwrap_or_else(|| format!("#{i}"))
            })
            .collect();
        names.join(",")
    }

    /// A first claim's key agreement: the claim key and the daemon's public key.
    fn agree(copy: &ControlRequest) -> Result<(ClaimKey, [u8; PUBLIC_KEY_LEN]), KeyAgreementError> {
        if copy.public_key == [0; PUBLIC_KEY_LEN] {
            return Err(KeyAgreementError::NotContributory);
        }
        let pair = KeyPair::generate()?;
        let public = pair.public_key();
        Ok((pair.claim_key(&copy.public_key, Role::Daemon)?, public))
    }

    /// Safe state first, then ownership: the RT thread never sees an owned actuator whose
    /// owner is gone without also getting the command to make it safe.
    fn release(&mut self, client: u64, mask: ActuatorMask, reason: ReleaseReason) {
        let names = self.names(mask);
        let pid = self.clients.get(&client).map_or(0, |h| h.process.pid);
        let id = format!("{client:#x}");
        match reason {
            ReleaseReason::ClientLost => tracing::warn!(
                client = id.as_str(),
                pid,
                actuators = names.as_str(),
                "client {id} (pid {pid}) is gone while holding {names}: they go to their safe \
                 state (client_lost latched until cleared)"
            ),
            _ => tracing::info!(
                client = id.as_str(),
                pid,
                actuators = names.as_str(),
                "client {id} (pid {pid}) released {names}"
            ),
        }
        let command = RtCommand::ReleaseToSafe {
            request_id: 0,
            actuators: mask,
            reason,
        };
        self.deferred.push_back(command);
        self.flush_deferred();
        for i in mask.iter() {
            self.ports.ownership.release(i, client);
        }
        if self.ports.ownership.owned_by(client).is_empty() {
            self.forget(client);
        }
    }

    /// `client` holds nothing any more: its key goes (its next claim agrees on a new one).
    fn forget(&mut self, client: u64) {
        self.clients.remove(&client);
        self.ports.ownership.forget_key(client);
    }

    /// Safety commands are never dropped: if the queue is full they wait here.
    fn flush_deferred(&mut self) {
        while let Some(command) = self.deferred.pop_front() {
            if let Err(command) = self.ports.commands.send(command) {
                self.deferred.push_front(command);
                break;
            }
        }
    }

    fn take_replies(&mut self) {
        while let Some(reply) = self.ports.replies.recv() {
            let (id, result, actuator, detail) = match reply {
                RtReply::Done { request_id } => (request_id, ControlResult::Ok, NO_ACTUATOR, 0),
                RtReply::Refused {
                    request_id,
                    result,
                    actuator,
                    detail,
                } => (request_id, result, actuator, detail),
            };
            if let Some(p) = self.pending.remove(&id) {
                self.respond_signed(&p, result, actuator, detail);
            }
        }
    }

    fn expire(&mut self, now: Instant) {
        let late: Vec<u64> = self
            .pending
            .iter()
            .filter(|(_, p)| p.deadline <= now)
            .map(|(&id, _)| id)
            .collect();
        for id in late {
            if let Some(p) = self.pending.remove(&id) {
                self.respond_signed(&p, ControlResult::NotReady, NO_ACTUATOR, 0);
            }
        }
    }

    fn check_liveness(&mut self) {
        let dead: Vec<u64> = self
            .clients
            .iter()
            .filter(|(_, h)| !h.process.is_alive())
            .map(|(&id, _)| id)
            .collect();
        for client in dead {
            let owned = self.ports.ownership.owned_by(client);
            self.counters.clients_lost.fetch_add(1, Ordering::Relaxed);
            if owned.is_empty() {
                self.forget(client);
            } else {
                self.release(client, owned, ReleaseReason::ClientLost);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_process_is_alive_and_a_reused_pid_is_not() {
        let me = Process::of(std::process::id());
        assert!(me.start_time.is_some(), "/proc/self/stat is readable");
        assert!(me.is_alive());
        let reused = Process {
            start_time: me.start_time.map(|t| t + 1),
            ..me
        };
        assert!(
            !reused.is_alive(),
            "same pid, other start time: another process"
        );
        // Pids are below 2^22 on Linux (pid_max), so this one never exists.
        assert!(!Process::of(u32::MAX - 1).is_alive());
    }
}
