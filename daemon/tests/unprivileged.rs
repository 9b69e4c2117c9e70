//! `sead --sim` as an ordinary user (issue 13 finding 8): no capabilities, the default
//! 8 MiB `RLIMIT_MEMLOCK`, no RT priority. It must start, run degraded with the reasons in
//! its log and its degraded flags, and stop cleanly on SIGTERM.
//!
//! The test runs as root (CI does): it creates the user [`USER`] if absent and starts sead
//! through `prlimit` (the limit) and `setpriv` (the user, no groups, no capabilities). Not
//! being able to do so fails the test, loudly: it is never skipped. Start-up is followed
//! through sd_notify (`NOTIFY_SOCKET`, an abstract socket the test binds): `READY=1` means
//! the drives are up and the loop runs; the exit is awaited by a thread, with a bound.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sea_protocol::shm::telemetry::DegradedFlags;

/// The unprivileged user the test runs sead as.
const USER: &str = "sea-unpriv";
/// An ordinary user's `RLIMIT_MEMLOCK` on current kernels (8 MiB since Linux 5.16, and the
/// limit of the report).
const MEMLOCK: u64 = 8 << 20;
/// Bound on start-up to READY and on the exit after SIGTERM. Generous: a debug build on two
/// cores shared by several agents; both waits end as soon as their event comes.
const PATIENCE: Duration = Duration::from_secs(60);

/// The uid and gid of `name`, if the user exists.
fn user_ids(name: &str) -> Option<(u32, u32)> {
    let ids = |flag: &str| {
        let out = Command::new("id").args([flag, name]).output().ok()?;
        if !out.status.success() {
            return None;
        }
        String::from_utf8_lossy(&out.stdout).trim().parse().ok()
    };
    Some((ids("-u")?, ids("-g")?))
}

/// [`USER`]'s ids, creating the user if absent (another test process may create it at the
/// same time: then `useradd` fails and the user is there).
fn unprivileged_user() -> (u32, u32) {
    // /proc/self belongs to the process's effective user.
    let euid = std::fs::metadata("/proc/self").map(|m| m.uid());
    assert!(
        matches!(euid, Ok(0)),
        "this test starts sead as another user: run it as root (CI does); euid {euid:?}"
    );
    if let Some(ids) = user_ids(USER) {
        return ids;
    }
    let created = Command::new("useradd")
        .args([
            "--system",
            "--no-create-home",
            "--shell",
            "/usr/sbin/nologin",
            USER,
        ])
        .output();
    user_ids(USER).unwrap_or_else(|| panic!("cannot create the user {USER}: {created:?}"))
}

/// A directory the user owns, with a copy of the sead binary and the robot file: the
/// checkout may sit where the user cannot read (e.g. under /root).
struct Sandbox {
    dir: PathBuf,
}

impl Sandbox {
    fn new(uid: u32, gid: u32) -> Self {
        let dir = std::env::temp_dir().join(format!("sead-finding8-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).expect("create the sandbox");
        let sead = dir.join("sead");
        std::fs::copy(sead_binary(), &sead).expect("copy sead");
        std::fs::set_permissions(&sead, std::fs::Permissions::from_mode(0o755))
            .expect("chmod sead");
        let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sim-robot.toml");
        std::fs::copy(robot, dir.join("sim-robot.toml")).expect("copy the robot file");
        std::fs::create_dir(dir.join("ipc")).expect("create the IPC root");
        for p in [dir.clone(), dir.join("ipc")] {
            std::os::unix::fs::chown(&p, Some(uid), Some(gid)).expect("chown to the user");
        }
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The sead binary built with this test (`target/<profile>/sead`).
fn sead_binary() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_sead"))
}

/// An abstract datagram socket for sd_notify, named after this process.
fn notify_socket() -> (UnixDatagram, String) {
    use std::os::linux::net::SocketAddrExt;
    let name = format!("sead-finding8-{}", std::process::id());
    let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())
        .expect("abstract socket address");
    let socket = UnixDatagram::bind_addr(&addr).expect("bind the notify socket");
    (socket, format!("@{name}"))
}

/// Waits for a notification containing `what` (`READY=1`), at most [`PATIENCE`].
fn wait_for(socket: &UnixDatagram, what: &str, child: &mut Child, log: &Path) {
    let deadline = Instant::now() + PATIENCE;
    let mut buf = [0u8; 4096];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(
            !left.is_zero(),
            "no {what} from sead within {PATIENCE:?}; its log:\n{}",
            read(log)
        );
        // Bounded receive: wakes at the notification or after a second to check the child.
        socket
            .set_read_timeout(Some(left.min(Duration::from_secs(1))))
            .expect("set the read timeout");
        if let Ok(n) = socket.recv(&mut buf)
            && String::from_utf8_lossy(&buf[..n]).contains(what)
        {
            return;
        }
        if let Some(status) = child.try_wait().expect("try_wait sead") {
            panic!(
                "sead exited with {status} before {what}; its log:\n{}",
                read(log)
            );
        }
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// What `/proc/<pid>/status` says in `field` (e.g. `VmLck`), in kB.
fn status_kib(pid: u32, field: &str) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("read status");
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or_else(|| panic!("no {field} in /proc/{pid}/status"))
}

#[test]
fn finding_8_sim_runs_unprivileged_under_the_default_memlock_limit() {
    let (uid, gid) = unprivileged_user();
    let sandbox = Sandbox::new(uid, gid);
    let (socket, address) = notify_socket();
    let log = sandbox.path("sead.log");
    let log_file = std::fs::File::create(&log).expect("create the log");
    let limit = MEMLOCK.to_string();
    let mut child = Command::new("prlimit")
        .arg(format!("--memlock={limit}:{limit}"))
        .args([
            "setpriv",
            "--reuid",
            &uid.to_string(),
            "--regid",
            &gid.to_string(),
        ])
        .args(["--clear-groups", "--inh-caps=-all", "--"])
        .arg(sandbox.path("sead"))
        .args(["--sim", "--config"])
        .arg(sandbox.path("sim-robot.toml"))
        .current_dir(&sandbox.dir)
        .env("NOTIFY_SOCKET", &address)
        .env("SEA_IPC_ROOT", sandbox.path("ipc"))
        .env("SEA_IPC_PREFIX", format!("f8x{}_", std::process::id()))
        .env_remove("WATCHDOG_USEC")
        .stdin(Stdio::null())
        .stdout(log_file.try_clone().expect("dup the log"))
        .stderr(log_file)
        .spawn()
        .expect("spawn prlimit setpriv sead (util-linux)");
    wait_for(&socket, "READY=1", &mut child, &log);

    // prlimit and setpriv exec sead: the child is sead itself, as the user, unprivileged.
    let pid = child.id();
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("status");
    assert!(
        status.lines().any(|l| l.starts_with("Uid:")
            && l.split_whitespace().skip(1).all(|id| id == uid.to_string())),
        "sead runs as {USER} ({uid}):\n{status}"
    );
    assert!(
        status.lines().any(|l| l == "CapEff:\t0000000000000000"),
        "sead has no capabilities:\n{status}"
    );
    let limits = std::fs::read_to_string(format!("/proc/{pid}/limits")).expect("limits");
    assert!(
        limits.lines().any(|l| l.starts_with("Max locked memory")
            && l.split_whitespace().filter(|w| *w == limit).count() == 2),
        "RLIMIT_MEMLOCK is {limit} bytes:\n{limits}"
    );
    // Nothing locked, so no later mapping can fail for the lock.
    assert_eq!(status_kib(pid, "VmLck"), 0, "no memory locked");

    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .expect("SIGTERM sead");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait());
    });
    let exit = rx
        .recv_timeout(PATIENCE)
        .unwrap_or_else(|_| panic!("sead did not exit within {PATIENCE:?} after SIGTERM"))
        .expect("wait for sead");
    let text = read(&log);
    assert!(exit.success(), "sead exited with {exit}; its log:\n{text}");
    assert!(
        !text.contains("os error 11") && !text.contains("cannot start"),
        "{text}"
    );
    // The reason, once, naming the limit and what grants the lock.
    let reason = "memory not locked: RLIMIT_MEMLOCK is 8 MiB and there is no CAP_IPC_LOCK";
    assert_eq!(text.matches(reason).count(), 1, "{text}");
    // The degraded flags the RT core was given (telemetry's `timing.degraded`, the status
    // service's view, this line) include NO_MLOCK.
    let flags = text
        .lines()
        .find_map(|l| l.strip_prefix("sead: warning: running DEGRADED (flags 0x"))
        .and_then(|rest| rest.split(')').next())
        .and_then(|hex| u32::from_str_radix(hex, 16).ok())
        .unwrap_or_else(|| panic!("no degraded flags in the log:\n{text}"));
    assert!(
        DegradedFlags(flags).contains(DegradedFlags::NO_MLOCK | DegradedFlags::NO_STACK_PREFAULT),
        "flags {flags:#x}:\n{text}"
    );
    assert!(text.contains("sead: stopped"), "{text}");
}
