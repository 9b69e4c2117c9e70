//! A controller in a process of its own (`sea-hil-client`, `support/bin/hil_client.rs`):
//! spawned against a [`Rig`]'s sead, commanded line by line, and killable or stoppable by
//! signal — the client side of the attack suite's kill -9, SIGSTOP and forgery cases.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::bins::workspace_bin;
use crate::rig::Rig;

/// How long one command may take to be answered (bounds a failure only: the guest is slow
/// and a claim is a control round trip plus a cycle).
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(30);

/// A running `sea-hil-client`.
pub struct ClientProc {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
    /// Its client id (as the daemon's owner table shows it).
    pub client_id: u64,
    /// Its process id.
    pub pid: u32,
}

impl ClientProc {
    /// Starts one connected to `rig`'s sead and waits (bounded) for its `ready` line.
    pub fn spawn(rig: &Rig) -> Self {
        let mut cmd = Command::new(workspace_bin("sea-hil-client"));
        cmd.envs(rig.client_env())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("start sea-hil-client");
        let stdout = child.stdout.take().expect("stdout");
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stdin = child.stdin.take();
        let mut p = Self {
            child,
            stdin,
            lines,
            client_id: 0,
            pid: 0,
        };
        let ready = p.next_line().expect("sea-hil-client's ready line");
        let words: Vec<&str> = ready.split_whitespace().collect();
        match words.as_slice() {
            ["ready", id, pid] => {
                p.client_id = id.parse().expect("client id");
                p.pid = pid.parse().expect("pid");
            }
            _ => panic!("sea-hil-client: {ready}"),
        }
        p
    }

    fn next_line(&mut self) -> Result<String, String> {
        loop {
            match self.lines.recv_timeout(REPLY_TIMEOUT) {
                Ok(l) if l.starts_with("event ") => continue,
                Ok(l) => return Ok(l),
                Err(RecvTimeoutError::Timeout) => {
                    return Err(format!("no answer within {REPLY_TIMEOUT:?}"));
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(format!("exited ({:?})", self.child.try_wait()));
                }
            }
        }
    }

    /// Sends one command line and waits for its answer: `Ok` for `ok`, the reason for
    /// `err …` (a refusal), a timeout or the process's end.
    pub fn cmd(&mut self, line: &str) -> Result<(), String> {
        let stdin = self.stdin.as_mut().ok_or("stdin closed")?;
        writeln!(stdin, "{line}").map_err(|e| e.to_string())?;
        stdin.flush().map_err(|e| e.to_string())?;
        let answer = self.next_line()?;
        if answer == "ok" { Ok(()) } else { Err(answer) }
    }

    /// [`cmd`](Self::cmd) that must succeed.
    pub fn must(&mut self, line: &str) {
        self.cmd(line)
            .unwrap_or_else(|e| panic!("sea-hil-client: {line}: {e}"));
    }

    /// Sends it `signal`.
    pub fn signal(&self, signal: Signal) {
        kill(Pid::from_raw(self.pid as i32), signal).expect("signal the client");
    }

    /// Kills it with SIGKILL and reaps it.
    pub fn kill9(mut self) {
        self.signal(Signal::SIGKILL);
        let _ = self.child.wait();
        self.stdin = None;
    }

    /// Asks it to quit (it releases what it holds) and reaps it.
    pub fn quit(mut self) {
        let _ = self.cmd("quit");
        self.stdin = None;
        let _ = self.child.wait();
    }
}

impl Drop for ClientProc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
