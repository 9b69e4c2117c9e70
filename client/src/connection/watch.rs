//! Noticing that the daemon went away (issue 13 finding 9). A client that only publishes
//! setpoints and reads telemetry never gets an error when the daemon dies: its ports stay on
//! the dead run's services, publishing succeeds and reading finds nothing new. So the client
//! measures how long no telemetry frame came, and when that is too long asks iceoryx2 about
//! the process behind the telemetry service: every node on a service records its process id,
//! and iceoryx2 knows whether that process still holds the node's monitoring token. The
//! daemon's own pid (from its info) picks its node among the clients'.

use std::time::Duration;

use iceoryx2::node::{NodeDetails, NodeView};
use iceoryx2::prelude::*;

use super::{Client, ClientError, SetpointBounds};

/// What iceoryx2 says of the daemon's process (the node on the telemetry service whose pid
/// is the daemon's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DaemonLiveness {
    /// Its node is alive.
    Alive,
    /// Its node is dead: the process died without cleaning up (SIGKILL, crash).
    Dead,
    /// No node of its process is on the service any more: it stopped (or a dead node was
    /// cleaned up by another process).
    Gone,
    /// iceoryx2 could not tell (no permission to read the node's state or details).
    Unknown,
}

impl Client {
    /// How long ago the last telemetry frame arrived ([`telemetry`](Self::telemetry) saw a
    /// new one), or the connection was made if none came since.
    pub fn telemetry_silence(&self) -> Duration {
        self.last_frame.elapsed()
    }

    /// Asks iceoryx2 whether the daemon's process still runs.
    pub fn daemon_liveness(&self) -> DaemonLiveness {
        let pid = i64::from(self.info.daemon_pid);
        // Whether a node's details name the daemon's process (`None`: no details to tell).
        let of_daemon = |details: &Option<NodeDetails>| {
            details
                .as_ref()
                .map(|d| i64::from(d.process_id().value()) == pid)
        };
        let (mut dead, mut unknown) = (false, false);
        let mut alive = false;
        let listed = self.ports.telemetry_service.nodes(|node| {
            match node {
                NodeState::Alive(view) => match of_daemon(view.details()) {
                    Some(true) => {
                        alive = true;
                        return CallbackProgression::Stop;
                    }
                    Some(false) => {}
                    None => unknown = true,
                },
                NodeState::Dead(view) => match of_daemon(view.details()) {
                    Some(true) => dead = true,
                    Some(false) => {}
                    None => unknown = true,
                },
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => unknown = true,
            }
            CallbackProgression::Continue
        });
        match (listed.is_ok(), alive, dead, unknown) {
            (false, ..) => DaemonLiveness::Unknown,
            (true, true, ..) => DaemonLiveness::Alive,
            (true, false, true, _) => DaemonLiveness::Dead,
            (true, false, false, true) => DaemonLiveness::Unknown,
            (true, false, false, false) => DaemonLiveness::Gone,
        }
    }

    /// Whether iceoryx2 shows the daemon's process dead or gone ([`DaemonLiveness`]).
    pub fn daemon_gone(&self) -> bool {
        matches!(
            self.daemon_liveness(),
            DaemonLiveness::Dead | DaemonLiveness::Gone
        )
    }

    /// [`ClientError::DaemonGone`] if the daemon's process is dead or gone, else `None`.
    pub fn gone_error(&self) -> Option<ClientError> {
        self.daemon_gone().then(|| ClientError::DaemonGone {
            instance: self.instance.clone(),
            pid: self.info.daemon_pid,
            silent_for: self.telemetry_silence(),
        })
    }

    /// Checks that the daemon still publishes: `Ok` while the last telemetry frame is at
    /// most `bound` old; then [`ClientError::DaemonGone`] if its process is dead or gone,
    /// [`ClientError::NoTelemetry`] if it lives (or iceoryx2 cannot tell). Call it in a
    /// loop that reads [`telemetry`](Self::telemetry); a frame of a restarted daemon is
    /// reported there ([`ClientError::DaemonRestarted`]).
    pub fn check_publishing(&self, bound: Duration) -> Result<(), ClientError> {
        let silent_for = self.telemetry_silence();
        if silent_for <= bound {
            return Ok(());
        }
        Err(self.gone_error().unwrap_or(ClientError::NoTelemetry {
            instance: self.instance.clone(),
            silent_for,
        }))
    }

    /// Sets the bounds [`publish`](Self::publish) checks actuator `index`'s setpoints
    /// against (by default only what holds for every actuator: finite fields, stiffness and
    /// damping ≥ 0). The daemon's info does not carry its bounds: give them when known (the
    /// robot file's limits). Returns false for an index ≥ 64.
    pub fn set_setpoint_bounds(&mut self, index: usize, bounds: SetpointBounds) -> bool {
        match self.setpoint_bounds.get_mut(index) {
            Some(b) => {
                *b = bounds;
                true
            }
            None => false,
        }
    }
}
