//! `sea-hil-client`: a sea-client controller as a process of its own, driven line by line
//! on stdin, so the attack suite can kill it with SIGKILL, stop it with SIGSTOP and let a
//! second process forge its frames. It connects to `$SEA_INSTANCE` (root and prefix from
//! `$SEA_IPC_ROOT`, `$SEA_IPC_PREFIX`, like `sea`), prints `ready <client_id> <pid>`, then
//! takes commands, one per line, answering each `ok` or `err <why>`:
//!
//! ```text
//! claim 0,1      release 0,1     enable 0,1     disable 0,1     clear 0,1
//! force 0 100.0  (publish a force setpoint for actuator 0 every cycle)
//! off 0          (stop publishing for actuator 0)
//! quit
//! ```
//!
//! Between commands it publishes its setpoints after every telemetry frame, as a controller
//! in step with the daemon does. End of input is `quit`.

use std::io::{BufRead, Write};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::time::Duration;

use sea_client::{Client, ClientError, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

fn mask(arg: &str) -> Result<ActuatorMask, String> {
    let mut m = ActuatorMask::EMPTY;
    for part in arg.split(',') {
        let i: usize = part
            .trim()
            .parse()
            .map_err(|_| format!("{part:?}: not an actuator index"))?;
        let one = ActuatorMask::single(i).ok_or_else(|| format!("{i}: out of range"))?;
        m.bits |= one.bits;
    }
    Ok(m)
}

struct Controller {
    client: Client,
    held: Vec<(usize, ActuatorSetpoint)>,
}

impl Controller {
    fn command(&mut self, line: &str) -> Result<bool, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        let err = |e: ClientError| e.to_string();
        match words.as_slice() {
            ["quit"] => return Ok(false),
            ["claim", m] => self.client.claim(mask(m)?).map_err(err)?,
            ["release", m] => self.client.release(mask(m)?).map_err(err)?,
            ["enable", m] => self.client.enable(mask(m)?).map_err(err)?,
            ["disable", m] => self.client.disable(mask(m)?).map_err(err)?,
            ["clear", m] => self.client.clear_faults(mask(m)?).map_err(err)?,
            ["force", i, f] => {
                let i: usize = i.parse().map_err(|_| format!("{i:?}: not an index"))?;
                let f: f64 = f.parse().map_err(|_| format!("{f:?}: not a number"))?;
                self.held.retain(|(j, _)| *j != i);
                self.held.push((i, ActuatorSetpoint::force(f)));
            }
            ["off", i] => {
                let i: usize = i.parse().map_err(|_| format!("{i:?}: not an index"))?;
                self.held.retain(|(j, _)| *j != i);
            }
            _ => return Err(format!("unknown command {line:?}")),
        }
        Ok(true)
    }

    fn publish(&mut self) -> Result<(), ClientError> {
        if self.held.is_empty() {
            return Ok(());
        }
        let held = &self.held;
        self.client.publish(|f| {
            for (i, sp) in held {
                f.set(*i, *sp);
            }
        })
    }
}

fn reply(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}");
    let _ = out.flush();
}

fn run(lines: &Receiver<String>) -> Result<(), String> {
    let instance = std::env::var("SEA_INSTANCE").map_err(|_| "SEA_INSTANCE is not set")?;
    let options = ConnectOptions {
        timeout: Duration::from_secs(5),
        ..ConnectOptions::from_env()
    };
    let client = Client::connect(&instance, &options).map_err(|e| e.to_string())?;
    reply(&format!(
        "ready {} {}",
        client.client_id(),
        std::process::id()
    ));
    let mut c = Controller {
        client,
        held: Vec::new(),
    };
    loop {
        match lines.try_recv() {
            Ok(line) => match c.command(&line) {
                Ok(true) => reply("ok"),
                Ok(false) => {
                    reply("ok");
                    return Ok(());
                }
                Err(e) => reply(&format!("err {e}")),
            },
            Err(TryRecvError::Disconnected) => return Ok(()),
            Err(TryRecvError::Empty) => {}
        }
        let _ = c
            .client
            .wait_cycle(Duration::from_millis(5))
            .map_err(|e| e.to_string())?;
        match c.client.telemetry() {
            Ok(Some(t)) => {
                drop(t);
                c.publish().map_err(|e| e.to_string())?;
            }
            Ok(None) => {}
            // A restarted daemon owns nothing for us: say so and go on (the suite claims
            // again).
            Err(ClientError::DaemonRestarted { .. }) => reply("event daemon-restarted"),
            Err(e) => return Err(e.to_string()),
        }
    }
}

fn main() -> std::process::ExitCode {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    match run(&rx) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            reply(&format!("fatal {e}"));
            std::process::ExitCode::FAILURE
        }
    }
}
