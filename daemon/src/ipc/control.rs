//! The control thread: answers `sea/<instance>/control` requests, turns the validated ones
//! into [`RtCommand`]s, and releases the actuators of clients that died.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::{
    ControlRequest, ControlRequestKind, ControlResponse, ControlResult, DaemonInfo, NO_ACTUATOR,
};
use sea_protocol::shm::names::Service as ServiceKind;

use super::{
    IpcCounters, IpcError, MAX_CONTROL_CLIENTS, MAX_NODES, cycle_service, make_node, name_of,
    setpoint_service, telemetry_service,
};
use crate::ports::{IpcPorts, ReleaseReason, RtCommand, RtReply};

/// How long the RT thread may take to answer a command before the request is answered
/// `NotReady` (it answers within one cycle while it runs).
pub const RT_REPLY_TIMEOUT: Duration = Duration::from_secs(1);
/// How often owners are checked for liveness.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(50);
/// How often dead iceoryx2 nodes are cleaned up while running.
pub const CLEANUP_PERIOD: Duration = Duration::from_secs(1);
/// The control thread's polling period (iceoryx2 0.10's server has no blocking receive).
const POLL: Duration = Duration::from_micros(500);

type Request = ActiveRequest<ipc::Service, ControlRequest, (), ControlResponse, ()>;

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
    deadline: Instant,
}

struct Control {
    ports: IpcPorts,
    epoch: u64,
    counters: Arc<IpcCounters>,
    clients: HashMap<u64, Process>,
    pending: HashMap<u64, Pending>,
    deferred: std::collections::VecDeque<RtCommand>,
    next_id: u64,
}

pub(super) fn run(
    ports: IpcPorts,
    config: Config,
    epoch: u64,
    stop: Arc<AtomicBool>,
    counters: Arc<IpcCounters>,
    ready: Sender<Result<(), IpcError>>,
) {
    let setup = || -> Result<_, IpcError> {
        let node = make_node(&config, "sead-control")?;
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
    let _ = ready.send(Ok(()));
    let mut c = Control {
        ports,
        epoch,
        counters,
        clients: HashMap::new(),
        pending: HashMap::new(),
        deferred: Default::default(),
        next_id: 1,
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
        }
        std::thread::sleep(POLL);
    }
    // Nobody will answer the pending ones any more.
    let ids: Vec<u64> = c.pending.keys().copied().collect();
    for id in ids {
        if let Some(p) = c.pending.remove(&id) {
            c.respond(&p.request, &p.copy, ControlResult::NotReady, NO_ACTUATOR, 0);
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
            *pid = self.clients.get(&owner).map_or(0, |p| p.pid);
        }
        info
    }

    fn respond(
        &self,
        request: &Request,
        copy: &ControlRequest,
        result: ControlResult,
        actuator: u32,
        detail: u32,
    ) {
        let mut response = ControlResponse::new(copy, result, self.info());
        response.actuator = actuator;
        if result != ControlResult::VersionMismatch {
            response.detail = detail;
        }
        self.send(request, response);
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
                self.respond(&request, &copy, result, actuator, 0);
                return;
            }
        };
        let mask = copy.actuators;
        match kind {
            ControlRequestKind::GetInfo => {
                self.respond(&request, &copy, ControlResult::Ok, NO_ACTUATOR, 0)
            }
            ControlRequestKind::Claim => self.claim(&request, &copy),
            ControlRequestKind::Release => {
                if let Some(i) = self.first_not_owned(&copy) {
                    self.respond(&request, &copy, ControlResult::NotOwner, i, 0);
                    return;
                }
                self.release(copy.client_id, mask, ReleaseReason::Released);
                self.respond(&request, &copy, ControlResult::Ok, NO_ACTUATOR, 0);
            }
            ControlRequestKind::Enable
            | ControlRequestKind::Disable
            | ControlRequestKind::ClearFaults
            | ControlRequestKind::SetGains => {
                if let Some(i) = self.first_not_owned(&copy) {
                    self.respond(&request, &copy, ControlResult::NotOwner, i, 0);
                    return;
                }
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
                    self.respond(&request, &copy, ControlResult::NotReady, NO_ACTUATOR, 0);
                    return;
                }
                self.pending.insert(
                    id,
                    Pending {
                        request,
                        copy,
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
            self.respond(request, copy, ControlResult::NoClientId, NO_ACTUATOR, 0);
            return;
        }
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
                    response.owner_pid = self.clients.get(&owner).map_or(0, |p| p.pid);
                    self.send(request, response);
                    return;
                }
            }
        }
        self.clients
            .entry(copy.client_id)
            .or_insert_with(|| Process::of(copy.client_pid));
        self.respond(request, copy, ControlResult::Ok, NO_ACTUATOR, 0);
    }

    /// Safe state first, then ownership: the RT thread never sees an owned actuator whose
    /// owner is gone without also getting the command to make it safe.
    fn release(&mut self, client: u64, mask: ActuatorMask, reason: ReleaseReason) {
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
            self.clients.remove(&client);
        }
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
                self.respond(&p.request, &p.copy, result, actuator, detail);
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
                self.respond(&p.request, &p.copy, ControlResult::NotReady, NO_ACTUATOR, 0);
            }
        }
    }

    fn check_liveness(&mut self) {
        let dead: Vec<u64> = self
            .clients
            .iter()
            .filter(|(_, p)| !p.is_alive())
            .map(|(&id, _)| id)
            .collect();
        for client in dead {
            let owned = self.ports.ownership.owned_by(client);
            self.counters.clients_lost.fetch_add(1, Ordering::Relaxed);
            if owned.is_empty() {
                self.clients.remove(&client);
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
