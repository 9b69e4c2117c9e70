//! systemd notification over `$NOTIFY_SOCKET` (sd_notify(3)'s datagram protocol, spoken with
//! std's Unix datagram socket): `READY=1`, `STATUS=…`, `WATCHDOG=1` and `STOPPING=1`.
//!
//! [`Watchdog`] decides when to ping: only while [`LoopStatus::cycle`] advances, so systemd
//! restarts a daemon whose RT loop hangs even if its other threads still run.

use std::io;
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::ports::LoopStatus;

/// Where notifications go: `$NOTIFY_SOCKET`, or nowhere when the daemon was not started by
/// systemd (every send is then a successful no-op).
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, Target)>,
}

#[derive(Debug, Clone)]
enum Target {
    Path(PathBuf),
    /// Linux abstract socket name (`$NOTIFY_SOCKET` starting with `@`), without the `@`.
    Abstract(Vec<u8>),
}

impl Notifier {
    /// From `$NOTIFY_SOCKET` (absent or empty: a no-op notifier).
    pub fn from_env() -> io::Result<Self> {
        match std::env::var_os("NOTIFY_SOCKET") {
            Some(s) if !s.is_empty() => Self::to_socket(&s.to_string_lossy()),
            _ => Ok(Self { target: None }),
        }
    }

    /// To the socket `address` (a path, or `@name` for an abstract socket).
    pub fn to_socket(address: &str) -> io::Result<Self> {
        let target = match address.strip_prefix('@') {
            Some(name) => Target::Abstract(name.as_bytes().to_vec()),
            None => Target::Path(PathBuf::from(address)),
        };
        Ok(Self {
            target: Some((UnixDatagram::unbound()?, target)),
        })
    }

    /// Whether notifications go anywhere.
    pub fn is_enabled(&self) -> bool {
        self.target.is_some()
    }

    /// Sends one notification of `KEY=value` lines.
    pub fn send(&self, state: &str) -> io::Result<()> {
        let Some((socket, target)) = &self.target else {
            return Ok(());
        };
        let sent = match target {
            Target::Path(path) => socket.send_to(state.as_bytes(), path)?,
            Target::Abstract(name) => {
                use std::os::linux::net::SocketAddrExt;
                let addr = std::os::unix::net::SocketAddr::from_abstract_name(name)?;
                socket.send_to_addr(state.as_bytes(), &addr)?
            }
        };
        if sent != state.len() {
            return Err(io::Error::new(
                io::ErrorKind::WriteZero,
                "sd_notify datagram truncated",
            ));
        }
        Ok(())
    }

    /// `READY=1` with a status line.
    pub fn ready(&self, status: &str) -> io::Result<()> {
        self.send(&format!("READY=1\nSTATUS={}", one_line(status)))
    }

    /// `STATUS=…`.
    pub fn status(&self, status: &str) -> io::Result<()> {
        self.send(&format!("STATUS={}", one_line(status)))
    }

    /// `WATCHDOG=1`.
    pub fn watchdog(&self) -> io::Result<()> {
        self.send("WATCHDOG=1")
    }

    /// `STOPPING=1` with a status line.
    pub fn stopping(&self, status: &str) -> io::Result<()> {
        self.send(&format!("STOPPING=1\nSTATUS={}", one_line(status)))
    }
}

fn one_line(s: &str) -> String {
    s.replace('\n', " ")
}

/// The watchdog interval systemd asked for (`$WATCHDOG_USEC`, if `$WATCHDOG_PID` is unset or
/// this process), or `None` when there is no watchdog.
pub fn watchdog_interval_from_env() -> Option<Duration> {
    if let Some(pid) = std::env::var_os("WATCHDOG_PID")
        && pid.to_string_lossy().parse::<u32>().ok() != Some(std::process::id())
    {
        return None;
    }
    let usec: u64 = std::env::var("WATCHDOG_USEC").ok()?.parse().ok()?;
    (usec > 0).then(|| Duration::from_micros(usec))
}

/// Decides, from the RT loop's cycle counter, whether this watchdog tick may ping: only if
/// the loop completed a cycle since the previous tick.
#[derive(Debug)]
pub struct Watchdog {
    status: Arc<LoopStatus>,
    last_cycle: Option<u64>,
}

impl Watchdog {
    /// A watchdog over `status`; its first tick pings only if the loop has already cycled.
    pub fn new(status: Arc<LoopStatus>) -> Self {
        Self {
            status,
            last_cycle: None,
        }
    }

    /// Whether the loop advanced since the previous tick (then ping).
    pub fn tick(&mut self) -> bool {
        let cycle = self.status.cycle();
        let advanced = match self.last_cycle {
            None => cycle > 0,
            Some(last) => cycle != last,
        };
        self.last_cycle = Some(cycle);
        advanced
    }

    /// Pings `notifier` if [`tick`](Self::tick) says so; returns whether it pinged.
    pub fn tick_and_ping(&mut self, notifier: &Notifier) -> io::Result<bool> {
        if self.tick() {
            notifier.watchdog()?;
            Ok(true)
        } else {
            Ok(false)
        }
    }
}

/// Starts the watchdog thread: every `interval / 2` it pings `notifier` if the loop advanced,
/// until `stop` is set. `None` (no thread) when `interval` is `None` or nothing listens.
pub fn spawn_watchdog(
    notifier: Arc<Notifier>,
    status: Arc<LoopStatus>,
    interval: Option<Duration>,
    stop: crate::os::signals::StopFlag,
) -> io::Result<Option<std::thread::JoinHandle<()>>> {
    let Some(interval) = interval.filter(|_| notifier.is_enabled()) else {
        return Ok(None);
    };
    let mut watchdog = Watchdog::new(status);
    std::thread::Builder::new()
        .name("sead-watchdog".into())
        .spawn(move || {
            while !stop.is_set() {
                // Pacing, not synchronisation: systemd wants a ping within `interval`.
                std::thread::sleep(interval / 2);
                // A failed ping is systemd's to notice (it restarts us); nothing to do here.
                let _ = watchdog.tick_and_ping(&notifier);
            }
        })
        .map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recv(socket: &UnixDatagram) -> String {
        let mut buf = [0u8; 512];
        let n = socket.recv(&mut buf).unwrap();
        String::from_utf8(buf[..n].to_vec()).unwrap()
    }

    #[test]
    fn notifications_arrive_on_a_bound_socket() {
        let dir = std::env::temp_dir().join(format!("sead-notify-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let server = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::to_socket(path.to_str().unwrap()).unwrap();
        assert!(n.is_enabled());
        n.ready("serving 2 actuators\nat 1 kHz").unwrap();
        assert_eq!(
            recv(&server),
            "READY=1\nSTATUS=serving 2 actuators at 1 kHz",
            "a status stays one line"
        );
        n.status("degraded: no mlock").unwrap();
        assert_eq!(recv(&server), "STATUS=degraded: no mlock");
        n.watchdog().unwrap();
        assert_eq!(recv(&server), "WATCHDOG=1");
        n.stopping("SIGTERM").unwrap();
        assert_eq!(recv(&server), "STOPPING=1\nSTATUS=SIGTERM");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn abstract_socket_addresses_work() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("sead-notify-test-{}", std::process::id());
        let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
        let server = UnixDatagram::bind_addr(&addr).unwrap();
        let n = Notifier::to_socket(&format!("@{name}")).unwrap();
        n.watchdog().unwrap();
        assert_eq!(recv(&server), "WATCHDOG=1");
    }

    #[test]
    fn without_systemd_nothing_is_sent_and_nothing_fails() {
        let n = Notifier { target: None };
        assert!(!n.is_enabled());
        assert!(n.ready("x").is_ok());
    }

    #[test]
    fn the_watchdog_pings_only_while_the_loop_advances() {
        let status = Arc::new(LoopStatus::default());
        let mut w = Watchdog::new(Arc::clone(&status));
        assert!(!w.tick(), "no cycle yet: no ping");
        status.set_cycle(1);
        assert!(w.tick(), "advanced");
        assert!(
            !w.tick(),
            "stuck at 1: no ping, so systemd restarts a hung loop"
        );
        status.set_cycle(5);
        assert!(w.tick());
    }
}
