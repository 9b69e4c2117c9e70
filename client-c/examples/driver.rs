//! The Rust side of the cross-language scenarios (tests/languages.rs): reads commands on
//! stdin, runs each with `sea_client::Client` and prints one JSON line per command. The C
//! (`driver.c`) and Python (`python/tests/driver.py`) drivers take the same commands and
//! print the same answers through their own language's API, so one harness can hold all
//! three to one set of expectations.
//!
//! Commands (one per line; masks are bit masks, indices actuator indices):
//!
//! - `connect INSTANCE TIMEOUT_MS`
//! - `claim|release|enable|disable|clear MASK`
//! - `force I VALUE`, `impedance I FORCE_FF KP KD POSITION VELOCITY`: stage a setpoint
//! - `bounds I FORCE_MAX`: the client-side bound on |force| (`inf`: none)
//! - `publish`
//! - `hold I FORCE SECONDS`: publish FORCE every cycle for SECONDS (until an error)
//! - `watch I FORCE SECONDS`: as `hold`, and when no telemetry came for 0.5 s ask the
//!   daemon (a new run answers `daemon_restarted`, a dead one `timeout`); ends at the
//!   first error
//! - `quit`
//!
//! Answers: `{"cmd": …, "ok": true, "client_id": …}` or `{"cmd": …, "ok": false, "kind": …,
//! "message": …, "result": …, "owner_client_id": …, "owner_pid": …}`.

use std::io::BufRead;
use std::time::{Duration, Instant};

use sea_client::{Client, ClientError, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointBounds};
use seaclient::{SeaStatus, client_status, connect_status, sea_control_result_name};
use serde_json::{Value, json};

use sea_client::validate::UNBOUNDED_SETPOINT;

fn failure(status: SeaStatus, message: String, refusal: Option<seaclient::SeaRefusal>) -> Value {
    let mut v = json!({"ok": false, "kind": status.name(), "message": message});
    if let Some(r) = refusal.filter(|_| status == SeaStatus::SeaRefused) {
        // SAFETY: the library returns a static NUL-terminated name.
        let result = unsafe { std::ffi::CStr::from_ptr(sea_control_result_name(r.result)) };
        v["result"] = json!(result.to_string_lossy());
        v["owner_client_id"] = json!(r.owner_client_id);
        v["owner_pid"] = json!(r.owner_pid);
    }
    v
}

fn client_failure(e: &ClientError) -> Value {
    let (status, refusal) = client_status(e);
    failure(status, e.to_string(), Some(refusal))
}

fn num(words: &[&str], i: usize) -> f64 {
    words
        .get(i)
        .and_then(|w| w.parse().ok())
        .unwrap_or(f64::NAN)
}

struct Driver {
    client: Option<Client>,
    staged: Vec<(usize, ActuatorSetpoint)>,
}

impl Driver {
    fn client(&mut self) -> Result<&mut Client, Value> {
        self.client.as_mut().ok_or_else(
            || json!({"ok": false, "kind": "invalid_argument", "message": "not connected"}),
        )
    }

    fn run(&mut self, words: &[&str]) -> Value {
        match self.step(words) {
            Ok(()) => {
                let id = self.client.as_ref().map_or(0, Client::client_id);
                json!({"ok": true, "client_id": id})
            }
            Err(v) => v,
        }
    }

    fn step(&mut self, words: &[&str]) -> Result<(), Value> {
        let cmd = words.first().copied().unwrap_or("");
        let mask = || ActuatorMask {
            bits: words.get(1).and_then(|w| w.parse().ok()).unwrap_or(0),
        };
        let index = || {
            words
                .get(1)
                .and_then(|w| w.parse().ok())
                .unwrap_or(usize::MAX)
        };
        match cmd {
            "connect" => {
                let options = ConnectOptions {
                    timeout: Duration::from_millis(num(words, 2) as u64),
                    ..ConnectOptions::from_env()
                };
                let c = Client::connect(words.get(1).copied().unwrap_or(""), &options)
                    .map_err(|e| failure(connect_status(&e), e.to_string(), None))?;
                self.client = Some(c);
                Ok(())
            }
            "claim" => self.client()?.claim(mask()).map_err(|e| client_failure(&e)),
            "release" => self
                .client()?
                .release(mask())
                .map_err(|e| client_failure(&e)),
            "enable" => self
                .client()?
                .enable(mask())
                .map_err(|e| client_failure(&e)),
            "disable" => self
                .client()?
                .disable(mask())
                .map_err(|e| client_failure(&e)),
            "clear" => self
                .client()?
                .clear_faults(mask())
                .map_err(|e| client_failure(&e)),
            "force" => {
                self.staged
                    .push((index(), ActuatorSetpoint::force(num(words, 2))));
                Ok(())
            }
            "impedance" => {
                let s = ActuatorSetpoint::impedance(
                    num(words, 2),
                    num(words, 3),
                    num(words, 4),
                    num(words, 5),
                    num(words, 6),
                );
                self.staged.push((index(), s));
                Ok(())
            }
            "bounds" => {
                let force_max = num(words, 2).min(f64::MAX);
                let bounds = SetpointBounds {
                    force_max,
                    ..UNBOUNDED_SETPOINT
                };
                self.client()?.set_setpoint_bounds(index(), bounds);
                Ok(())
            }
            "publish" => {
                let staged = std::mem::take(&mut self.staged);
                self.client()?
                    .publish(|frame| {
                        for (i, s) in staged {
                            frame.set(i, s);
                        }
                    })
                    .map_err(|e| client_failure(&e))
            }
            "hold" | "watch" => self.hold(index(), num(words, 2), num(words, 3), cmd == "watch"),
            _ => Err(
                json!({"ok": false, "kind": "invalid_argument", "message": format!("unknown command {cmd:?}")}),
            ),
        }
    }

    fn hold(&mut self, i: usize, force: f64, seconds: f64, watch: bool) -> Result<(), Value> {
        let client = self.client()?;
        let end = Instant::now() + Duration::from_secs_f64(seconds);
        let mut quiet_since = Instant::now();
        while Instant::now() < end {
            let published = client.publish(|frame| {
                frame.set(i, ActuatorSetpoint::force(force));
            });
            if !watch {
                published.map_err(|e| client_failure(&e))?;
            }
            client
                .wait_cycle(Duration::from_millis(100))
                .map_err(|e| client_failure(&e))?;
            match client.telemetry().map_err(|e| client_failure(&e))? {
                Some(_) => quiet_since = Instant::now(),
                None if watch && quiet_since.elapsed() > Duration::from_millis(500) => {
                    // A new daemon run answers DaemonRestarted; a dead one times out.
                    client.refresh_info().map_err(|e| client_failure(&e))?;
                    quiet_since = Instant::now();
                }
                None => {}
            }
        }
        Ok(())
    }
}

fn main() {
    let mut driver = Driver {
        client: None,
        staged: Vec::new(),
    };
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.first() == Some(&"quit") {
            break;
        }
        let mut answer = driver.run(&words);
        answer["cmd"] = json!(words.first().copied().unwrap_or(""));
        println!("{answer}");
    }
}
