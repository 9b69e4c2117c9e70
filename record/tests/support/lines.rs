//! A child's output read line by line on a thread of its own, each line with the time it
//! arrived, for tests that wait for what a process says (`#[path]`, the finding-7 tests of
//! sead and the CLI).

#![allow(dead_code)] // Each test binary uses a different part.

use std::io::{BufRead, BufReader, Read};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// The lines of one stream, and those seen so far.
pub struct Lines {
    rx: Receiver<(Instant, String)>,
    seen: Vec<String>,
}

impl Lines {
    /// Starts reading `stream` (until its end).
    pub fn read(stream: impl Read + Send + 'static) -> Self {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines() {
                let Ok(line) = line else { return };
                if tx.send((Instant::now(), line)).is_err() {
                    return;
                }
            }
        });
        Self {
            rx,
            seen: Vec::new(),
        }
    }

    /// The next line that `matches` and when it arrived, within `patience`; panics with
    /// everything seen if none comes or the stream ends first.
    pub fn wait(
        &mut self,
        what: &str,
        patience: Duration,
        matches: impl Fn(&str) -> bool,
    ) -> (Instant, String) {
        let deadline = Instant::now() + patience;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok((at, line)) => {
                    self.seen.push(line.clone());
                    if matches(&line) {
                        return (at, line);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "no {what} within {patience:?}; the output:\n{}",
                        self.text()
                    )
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("the output ended before {what}:\n{}", self.text())
                }
            }
        }
    }

    /// Collects the rest, up to the stream's end (the writer exited) or `patience`.
    pub fn rest(&mut self, patience: Duration) -> String {
        while let Ok((_, line)) = self.rx.recv_timeout(patience) {
            self.seen.push(line);
        }
        self.text()
    }

    /// Every line seen so far.
    pub fn text(&self) -> String {
        self.seen.join("\n")
    }
}

/// The number right after `prefix` in `line`.
pub fn number_after(line: &str, prefix: &str) -> u64 {
    let i = line
        .find(prefix)
        .unwrap_or_else(|| panic!("no {prefix:?} in {line:?}"))
        + prefix.len();
    let digits: String = line[i..].chars().take_while(char::is_ascii_digit).collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number after {prefix:?} in {line:?}"))
}
