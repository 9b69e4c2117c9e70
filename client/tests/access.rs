//! Access control of sead's IPC files (issue 13, findings 5 and 6), with real users:
//! `sead --sim` runs as a daemon user whose primary group is the test's group (as
//! `sead.service` runs as `User=sead Group=sead`), a member of that group runs the `sea` CLI
//! and a client (this test binary's `zz_child_member`), and an outsider attacks
//! (`zz_child_outsider`). The root directory is made as `systemd/tmpfiles.d/sead.conf`
//! makes `/run/sea`: `2770`, owned by the daemon user and the group.
//!
//! These tests create users and groups, so they must run as root (CI does): as any other
//! user they fail saying so rather than skip. Every account, file and process they create
//! is removed when they end, also when they fail.

mod common;

use std::collections::BTreeSet;
use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Output, Stdio};
use std::time::{Duration, Instant};

use sea_client::{Client, ClientError, ConnectError, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use serde_json::Value;

use common::PATIENCE;

/// Poll interval of the waits (each re-checks its condition; not a synchronisation).
const POLL: Duration = Duration::from_millis(50);
/// Where the shared-memory objects of iceoryx2's `ipc::Service` live (and sead's do not).
const DEV_SHM: &str = "/dev/shm";

/// Runs a system command (useradd, …) to success.
fn system(args: &[&str]) {
    let out = Command::new(args[0])
        .args(&args[1..])
        .output()
        .unwrap_or_else(|e| panic!("run {args:?}: {e}"));
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        common::describe(&out)
    );
}

/// `id -u NAME` / `id -g NAME`.
fn id_of(flag: &str, name: &str) -> u32 {
    let out = Command::new("id")
        .args([flag, name])
        .output()
        .expect("run id");
    assert!(
        out.status.success(),
        "id {flag} {name}: {}",
        common::describe(&out)
    );
    String::from_utf8_lossy(&out.stdout)
        .trim()
        .parse()
        .expect("id prints a number")
}

/// A user made for the test.
struct Account {
    name: String,
    uid: u32,
    /// Its primary group.
    gid: u32,
}

/// The test's group and its three users; removed on drop.
struct Accounts {
    group: String,
    gid: u32,
    /// Runs sead; the group is its primary group.
    daemon: Account,
    /// In the group (a supplementary group, as `usermod -aG sead` makes it).
    member: Account,
    /// Not in the group.
    outsider: Account,
}

impl Accounts {
    fn create(tag: &str) -> Self {
        assert!(
            nix::unistd::geteuid().is_root(),
            "the access-control tests create users and groups (useradd): run them as root, as CI \
             does (they do not skip)"
        );
        let base = format!("sa{}{tag}", std::process::id());
        let group = format!("{base}g");
        // Whatever a failed earlier run with the same pid left.
        for user in ["d", "m", "o"] {
            let _ = Command::new("userdel")
                .arg(format!("{base}{user}"))
                .output();
        }
        let _ = Command::new("groupdel").arg(&group).output();
        system(&["groupadd", &group]);
        let nologin = "/usr/sbin/nologin";
        let daemon = format!("{base}d");
        system(&["useradd", "-M", "-N", "-s", nologin, "-g", &group, &daemon]);
        let member = format!("{base}m");
        system(&["useradd", "-M", "-U", "-s", nologin, "-G", &group, &member]);
        let outsider = format!("{base}o");
        system(&["useradd", "-M", "-U", "-s", nologin, &outsider]);
        let account = |name: String| Account {
            uid: id_of("-u", &name),
            gid: id_of("-g", &name),
            name,
        };
        Self {
            gid: id_of("-g", &daemon),
            group,
            daemon: account(daemon),
            member: account(member),
            outsider: account(outsider),
        }
    }
}

impl Drop for Accounts {
    /// userdel refuses a user with a running process: retried while the test's children
    /// finish exiting (bounded); what remains is reported.
    fn drop(&mut self) {
        let deadline = Instant::now() + PATIENCE;
        for a in [&self.daemon, &self.member, &self.outsider] {
            while !Command::new("userdel")
                .arg(&a.name)
                .output()
                .is_ok_and(|o| o.status.success())
            {
                if Instant::now() >= deadline {
                    eprintln!("access tests: could not remove user {}", a.name);
                    break;
                }
                std::thread::sleep(POLL);
            }
        }
        if !Command::new("groupdel")
            .arg(&self.group)
            .output()
            .is_ok_and(|o| o.status.success())
        {
            eprintln!("access tests: could not remove group {}", self.group);
        }
    }
}

/// The test's directory: the robot file, the logs and the IPC root; removed on drop, with
/// anything of the test's prefix in /dev/shm.
struct Site {
    dir: PathBuf,
    root: PathBuf,
    robot: PathBuf,
    prefix: String,
}

impl Site {
    fn new(tag: &str, accounts: &Accounts) -> Self {
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("sea-access-{pid}-{tag}"));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir(&dir).expect("create the test directory");
        fs::set_permissions(&dir, fs::Permissions::from_mode(0o755)).unwrap();
        let robot = dir.join("sim-robot.toml");
        fs::write(&robot, common::sim_robot_for_tests()).expect("write the robot file");
        fs::set_permissions(&robot, fs::Permissions::from_mode(0o644)).unwrap();
        // As systemd/tmpfiles.d/sead.conf makes /run/sea.
        let root = dir.join("root");
        fs::create_dir(&root).unwrap();
        std::os::unix::fs::chown(&root, Some(accounts.daemon.uid), Some(accounts.gid)).unwrap();
        fs::set_permissions(&root, fs::Permissions::from_mode(0o2770)).unwrap();
        Self {
            dir,
            root,
            robot,
            prefix: format!("sa{pid}{tag}_"),
        }
    }

    /// The environment of every process of the test (`XDG_RUNTIME_DIR` is root's: not
    /// theirs).
    fn apply(&self, c: &mut Command) {
        c.env("SEA_IPC_ROOT", &self.root)
            .env("SEA_IPC_PREFIX", &self.prefix)
            .env("SEA_INSTANCE", common::INSTANCE)
            .env_remove("XDG_RUNTIME_DIR");
    }

    /// Everything under the root, as root sees it.
    fn tree(&self) -> Vec<(PathBuf, fs::Metadata)> {
        let mut out = Vec::new();
        let mut pending = vec![self.root.clone()];
        while let Some(dir) = pending.pop() {
            let Ok(entries) = fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.flatten() {
                let Ok(meta) = fs::symlink_metadata(entry.path()) else {
                    continue;
                };
                if meta.is_dir() {
                    pending.push(entry.path());
                }
                out.push((entry.path(), meta));
            }
        }
        out
    }

    /// What in /dev/shm bears this test's prefix, or belongs to the daemon or the member.
    fn in_dev_shm(&self, accounts: &Accounts) -> Vec<String> {
        fs::read_dir(DEV_SHM)
            .expect("read /dev/shm")
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let meta = fs::symlink_metadata(e.path()).ok()?;
                let ours = [accounts.daemon.uid, accounts.member.uid].contains(&meta.uid());
                (name.starts_with(&self.prefix) || ours)
                    .then(|| format!("{name} (uid {}, mode {:o})", meta.uid(), meta.mode()))
            })
            .collect()
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
        if let Ok(entries) = fs::read_dir(DEV_SHM) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&self.prefix) {
                    let _ = fs::remove_file(e.path());
                }
            }
        }
    }
}

/// A command run as `user` with its groups, as a login would have them (`setpriv` execs
/// the program in its own process: the child's pid is the program's).
fn as_user(user: &Account, program: &Path, site: &Site) -> Command {
    let mut c = Command::new("setpriv");
    c.arg(format!("--reuid={}", user.uid))
        .arg(format!("--regid={}", user.gid))
        .arg("--init-groups")
        .arg("--")
        .arg(program);
    site.apply(&mut c);
    c.stdin(Stdio::null());
    c
}

/// `sea ARGS` as `user`, to completion.
fn sea(user: &Account, site: &Site, args: &[&str]) -> Output {
    as_user(user, &common::sea_binary(), site)
        .args(args)
        .output()
        .expect("run sea")
}

/// `sead --sim` as the daemon user (primary group: the test's group, no other groups).
struct Daemon {
    child: Option<Child>,
    log: PathBuf,
}

impl Daemon {
    fn start(accounts: &Accounts, site: &Site, run: u32) -> Self {
        let log = site.dir.join(format!("sead-{run}.log"));
        let file = fs::File::create(&log).expect("create the sead log");
        let mut c = Command::new(common::sead_binary());
        c.arg("--sim")
            .arg("--config")
            .arg(&site.robot)
            .uid(accounts.daemon.uid)
            .gid(accounts.gid)
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file);
        site.apply(&mut c);
        Self {
            child: Some(c.spawn().expect("spawn sead --sim")),
            log,
        }
    }

    fn log(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn check_alive(&mut self, what: &str) {
        let child = self.child.as_mut().expect("sead runs");
        if let Some(status) = child.try_wait().expect("try_wait sead") {
            panic!("sead exited ({status}) {what}; its log:\n{}", self.log());
        }
    }

    /// Waits until the member's `sea status` succeeds (both actuators up).
    fn wait_serving(&mut self, accounts: &Accounts, site: &Site) {
        let deadline = Instant::now() + PATIENCE;
        loop {
            self.check_alive("before serving");
            let out = sea(&accounts.member, site, &["status", "--json"]);
            if out.status.success() {
                let doc: Value = serde_json::from_slice(&out.stdout).expect("status JSON");
                let states: Vec<&str> = doc["actuators"]
                    .as_array()
                    .expect("actuators")
                    .iter()
                    .map(|a| a["state"].as_str().unwrap_or("?"))
                    .collect();
                if states.len() == common::ACTUATORS.len() && states.iter().all(|s| *s != "off") {
                    return;
                }
            }
            assert!(
                Instant::now() < deadline,
                "sead did not serve the member within {PATIENCE:?}; last `sea status`: {}\nsead log:\n{}",
                common::describe(&out),
                self.log()
            );
            std::thread::sleep(POLL);
        }
    }

    fn kill_hard(&mut self) {
        let mut child = self.child.take().expect("sead runs");
        child.kill().expect("SIGKILL sead");
        child.wait().expect("reap sead");
    }

    /// SIGTERM and a bounded wait; the exit status.
    fn stop(&mut self) -> std::process::ExitStatus {
        let mut child = self.child.take().expect("sead runs");
        common::terminate(&mut child, PATIENCE)
            .unwrap_or_else(|| panic!("sead did not exit after SIGTERM; its log:\n{}", self.log()))
    }
}

impl Drop for Daemon {
    /// SIGTERM first: a SIGKILLed daemon leaves nodes that the member's client then cleans
    /// up (with iceoryx2's warnings that it cannot chmod another user's files first).
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = common::terminate(&mut child, PATIENCE);
        }
    }
}

/// This test binary running `entry` as `user`, with stdin and stdout piped.
struct ChildProcess {
    child: Child,
    stdin: Option<ChildStdin>,
    out: BufReader<ChildStdout>,
}

impl ChildProcess {
    fn start(user: &Account, site: &Site, entry: &str, extra: &[(&str, String)]) -> Self {
        let exe = std::env::current_exe().unwrap();
        let mut c = as_user(user, &exe, site);
        c.args([
            "--exact",
            entry,
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("SEA_TEST_CHILD", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
        for (k, v) in extra {
            c.env(k, v);
        }
        let mut child = c.spawn().expect("spawn the child");
        let stdin = child.stdin.take();
        let out = BufReader::new(child.stdout.take().unwrap());
        Self { child, stdin, out }
    }

    /// Reads lines until one contains `tag`; what follows it. (libtest prints `test NAME
    /// ... ` without a newline before the child's first line.)
    fn expect(&mut self, tag: &str) -> String {
        let mut line = String::new();
        loop {
            line.clear();
            let n = self.out.read_line(&mut line).unwrap();
            assert!(n > 0, "the child exited before printing {tag}");
            if let Some(at) = line.find(tag) {
                return line[at + tag.len()..].trim().to_string();
            }
        }
    }

    /// Every line until the child exits.
    fn rest(&mut self) -> Vec<String> {
        let mut lines = Vec::new();
        let mut line = String::new();
        while self.out.read_line(&mut line).unwrap() > 0 {
            lines.push(line.trim().to_string());
            line.clear();
        }
        lines
    }

    fn send(&mut self, command: &str) {
        let stdin = self.stdin.as_mut().expect("stdin open");
        writeln!(stdin, "{command}").expect("write to the child");
        stdin.flush().unwrap();
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        drop(self.stdin.take());
        let deadline = Instant::now() + PATIENCE;
        while self.child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
            std::thread::sleep(POLL);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// What is wrong with the modes and groups under the root (empty: nothing): every entry in
/// the root's group, directories 2770, files and sockets 0660 (0440 read-only), nothing
/// for others.
fn mode_violations(site: &Site, accounts: &Accounts) -> Vec<String> {
    let mut bad = Vec::new();
    let root = fs::metadata(&site.root).unwrap();
    if root.mode() & 0o7777 != 0o2770 || root.gid() != accounts.gid {
        bad.push(format!(
            "the root: mode {:o}, gid {}",
            root.mode(),
            root.gid()
        ));
    }
    for (path, meta) in site.tree() {
        let mode = meta.mode() & 0o7777;
        let ok_mode = if meta.is_dir() {
            mode == 0o2770
        } else {
            mode == 0o660 || mode == 0o440
        };
        if !ok_mode || meta.gid() != accounts.gid {
            bad.push(format!(
                "{}: mode {mode:04o}, uid {}, gid {} (want group {}, {})",
                path.display(),
                meta.uid(),
                meta.gid(),
                accounts.gid,
                if meta.is_dir() {
                    "2770"
                } else {
                    "0660 or 0440"
                }
            ));
        }
    }
    bad
}

/// Waits (bounded) until [`mode_violations`] is empty: sead gives its files their modes
/// every second, a client when it connects.
fn assert_group_only(site: &Site, accounts: &Accounts, daemon: &Daemon) -> usize {
    let deadline = Instant::now() + PATIENCE;
    loop {
        let bad = mode_violations(site, accounts);
        if bad.is_empty() {
            return site.tree().len();
        }
        assert!(
            Instant::now() < deadline,
            "after {PATIENCE:?}, {} entries under the root are not group-only:\n{}\nsead log:\n{}",
            bad.len(),
            bad.join("\n"),
            daemon.log()
        );
        std::thread::sleep(POLL);
    }
}

/// The owner of actuator 0 in the member's `sea status --json`.
fn owner_of_first(accounts: &Accounts, site: &Site) -> Option<u64> {
    let out = sea(&accounts.member, site, &["status", "--json"]);
    assert!(
        out.status.success(),
        "member's sea status: {}",
        common::describe(&out)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).expect("status JSON");
    doc["actuators"][0]["owner"]["client_id"].as_u64()
}

/// A daemon serving and the member's client owning actuator 0 (fields in drop order: the
/// processes first, the accounts last; bind them in the reverse order when destructuring).
struct Scene {
    member: ChildProcess,
    daemon: Daemon,
    /// The member's client id.
    id: u64,
    _slot: fs::File,
    site: Site,
    accounts: Accounts,
}

impl Scene {
    fn serving(tag: &str) -> Self {
        let accounts = Accounts::create(tag);
        let site = Site::new(tag, &accounts);
        let slot = common::serial_slot();
        let mut daemon = Daemon::start(&accounts, &site, 1);
        daemon.wait_serving(&accounts, &site);
        let mut member = ChildProcess::start(&accounts.member, &site, "zz_child_member", &[]);
        let id: u64 = member.expect("CLAIMED").parse().unwrap();
        member.send("check");
        member.expect("OK");
        Self {
            member,
            daemon,
            id,
            _slot: slot,
            site,
            accounts,
        }
    }
}

#[test]
fn finding_5_an_outsider_can_neither_read_write_create_nor_delete_and_cannot_block_ipc() {
    // Bound in reverse drop order: the processes go first.
    let Scene {
        accounts,
        site,
        _slot,
        id,
        mut daemon,
        mut member,
    } = Scene::serving("a");

    // Every attack of the outsider on what exists now.
    let tree = site.tree();
    assert!(
        tree.len() > 20,
        "the daemon and the member created their files under the root: {tree:?}"
    );
    let list = site.dir.join("targets");
    let paths: Vec<String> = tree.iter().map(|(p, _)| p.display().to_string()).collect();
    fs::write(&list, paths.join("\n")).unwrap();
    fs::set_permissions(&list, fs::Permissions::from_mode(0o644)).unwrap();
    let mut outsider = ChildProcess::start(
        &accounts.outsider,
        &site,
        "zz_child_outsider",
        &[("SEA_TEST_TARGETS", list.display().to_string())],
    );
    let lines = outsider.rest();
    let allowed: Vec<&String> = lines.iter().filter(|l| l.contains("ALLOWED")).collect();
    assert!(
        allowed.is_empty(),
        "the outsider could:\n{allowed:#?}\nall:\n{lines:#?}"
    );
    let denied: usize = lines
        .iter()
        .find_map(|l| l.split("DENIED ").nth(1))
        .unwrap_or_else(|| panic!("the outsider's summary: {lines:#?}"))
        .parse()
        .unwrap();
    // Per target: read, write, delete, rename, hard link, create in; plus listing and
    // creating in the root, and connecting.
    assert_eq!(
        denied,
        6 * tree.len() + 3,
        "every attack was tried and refused: {lines:#?}"
    );
    let planted: Vec<&String> = lines.iter().filter(|l| l.starts_with("PLANTED")).collect();
    assert!(
        planted.len() > 5,
        "the outsider pre-created the old /dev/shm names: {lines:#?}"
    );
    let connect = lines
        .iter()
        .find_map(|l| l.split("CONNECT ").nth(1))
        .expect("the outsider tried to connect");
    assert!(
        connect.contains("is not open to this user"),
        "the outsider's connection is refused, naming the root: {connect}"
    );

    // Nothing changed for the daemon and the member: same files, still served.
    let after: BTreeSet<PathBuf> = site.tree().into_iter().map(|(p, _)| p).collect();
    for (p, _) in &tree {
        assert!(after.contains(p), "{} still exists", p.display());
    }
    daemon.check_alive("after the outsider's attacks");
    member.send("check");
    member.expect("OK");
    assert_eq!(
        owner_of_first(&accounts, &site),
        Some(id),
        "the member still owns em"
    );

    // A restart with the outsider's objects under every old /dev/shm name still starts,
    // and the member is served again.
    let status = daemon.stop();
    assert!(
        status.success(),
        "sead stopped cleanly: {status}\n{}",
        daemon.log()
    );
    let mut again = ChildProcess::start(
        &accounts.outsider,
        &site,
        "zz_child_outsider",
        &[("SEA_TEST_TARGETS", list.display().to_string())],
    );
    again.rest();
    let mut daemon = Daemon::start(&accounts, &site, 2);
    daemon.wait_serving(&accounts, &site);
    member.send("check");
    member.expect("RECLAIMED");
    member.expect("OK");
    daemon.check_alive("after the restart");
    assert!(
        !daemon.log().contains("IPC:"),
        "no IPC error: {}",
        daemon.log()
    );

    // The outsider's private root cannot be planted for the member: the member refuses a
    // /dev/shm/sea-<uid> that is not its own rather than use it.
    let trap = Path::new(DEV_SHM).join(format!("sea-{}", accounts.member.uid));
    let _ = fs::remove_dir_all(&trap);
    let out = as_user(&accounts.outsider, Path::new("/bin/mkdir"), &site)
        .args(["-m", "0777"])
        .arg(&trap)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "outsider's mkdir: {}",
        common::describe(&out)
    );
    let out = as_user(&accounts.member, &common::sea_binary(), &site)
        .env_remove("SEA_IPC_ROOT")
        .args(["status"])
        .output()
        .unwrap();
    let trap_entries = fs::read_dir(&trap).map(|d| d.count()).unwrap_or(0);
    let _ = fs::remove_dir_all(&trap);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("not this user"),
        "the member refuses the outsider's directory: {}",
        common::describe(&out)
    );
    assert_eq!(trap_entries, 0, "the member wrote nothing into it");
}

#[test]
fn finding_6_a_member_works_when_its_client_starts_before_sead_and_every_file_is_group_only() {
    let accounts = Accounts::create("b");
    let site = Site::new("b", &accounts);
    let _slot = common::serial_slot();
    // The member first: `sea status` finds no daemon, a client waits for it.
    let out = sea(&accounts.member, &site, &["status"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "no daemon yet: exit 3: {}",
        common::describe(&out)
    );
    let mut member = ChildProcess::start(&accounts.member, &site, "zz_child_member", &[]);
    member.expect("WAITING");
    let mut daemon = Daemon::start(&accounts, &site, 1);
    daemon.wait_serving(&accounts, &site);
    let id: u64 = member.expect("CLAIMED").parse().unwrap();
    member.send("check");
    member.expect("OK");
    assert_eq!(
        owner_of_first(&accounts, &site),
        Some(id),
        "the member owns em"
    );

    let entries = assert_group_only(&site, &accounts, &daemon);
    let owners: BTreeSet<u32> = site.tree().iter().map(|(_, m)| m.uid()).collect();
    assert!(
        owners.contains(&accounts.daemon.uid) && owners.contains(&accounts.member.uid),
        "both the daemon and the member created files ({entries} entries, owners {owners:?})"
    );
    assert_eq!(
        site.in_dev_shm(&accounts),
        Vec::<String>::new(),
        "nothing of sead's in /dev/shm"
    );
    println!(
        "{entries} entries under the root, all group {} and 2770/0660/0440",
        accounts.group
    );
}

#[test]
fn finding_6_sead_restarts_after_sigkill_while_a_member_client_holds_its_services() {
    let Scene {
        accounts,
        site,
        _slot,
        id: first,
        mut daemon,
        mut member,
    } = Scene::serving("c");
    daemon.kill_hard();

    let mut daemon = Daemon::start(&accounts, &site, 2);
    daemon.wait_serving(&accounts, &site);
    member.send("check");
    let again: u64 = member.expect("RECLAIMED").parse().unwrap();
    member.expect("OK");
    assert_eq!(again, first, "the same client claimed again");
    assert_eq!(owner_of_first(&accounts, &site), Some(first));
    assert!(
        !daemon.log().contains("IPC:"),
        "the second sead started without an IPC error: {}",
        daemon.log()
    );
    assert_group_only(&site, &accounts, &daemon);
}

fn is_child() -> bool {
    std::env::var_os("SEA_TEST_CHILD").is_some()
}

/// Claims actuator 0, retrying while the drives bring up.
fn claim_first(client: &mut Client) {
    let deadline = Instant::now() + PATIENCE;
    loop {
        match client.claim(ActuatorMask::first(1)) {
            Ok(()) => return,
            Err(ClientError::Refused {
                result: ControlResult::NotReady,
                ..
            }) if Instant::now() < deadline => std::thread::sleep(POLL),
            Err(e) => panic!("claim: {e}"),
        }
    }
}

/// Not a test on its own: the group member's client. Prints `WAITING` while no daemon
/// serves, `CLAIMED <id>` once it owns actuator 0; then answers each `check` line with
/// `OK` once a telemetry frame shows it as the owner (publishing zero-force setpoints
/// meanwhile), after `RECLAIMED <id>` if the daemon restarted since.
#[test]
#[ignore = "child process of the finding_5/finding_6 tests (the group member)"]
fn zz_child_member() {
    if !is_child() {
        return;
    }
    let options = ConnectOptions {
        timeout: Duration::from_secs(5),
        ..ConnectOptions::from_env()
    };
    let deadline = Instant::now() + PATIENCE;
    let mut said_waiting = false;
    let mut client = loop {
        match Client::connect(common::INSTANCE, &options) {
            Ok(c) => break c,
            Err(ConnectError::DaemonAbsent { .. } | ConnectError::DaemonStarting { .. })
                if Instant::now() < deadline =>
            {
                if !said_waiting {
                    println!("WAITING");
                    said_waiting = true;
                }
                std::thread::sleep(POLL);
            }
            Err(e) => panic!("connect: {e}"),
        }
    };
    claim_first(&mut client);
    println!("CLAIMED {}", client.client_id());
    let mut line = String::new();
    while std::io::stdin().read_line(&mut line).unwrap_or(0) > 0 {
        let deadline = Instant::now() + PATIENCE;
        loop {
            assert!(
                Instant::now() < deadline,
                "no frame showed this client as owner"
            );
            // While the daemon is away publishing may fail; the telemetry below tells.
            let _ = client.publish(|f| {
                assert!(f.set(0, ActuatorSetpoint::force(0.0)), "index 0 fits");
            });
            let _ = client.wait_cycle(Duration::from_millis(100));
            match client.telemetry() {
                Ok(Some(t)) if t.actuators[0].owner_client_id == client.client_id() => break,
                Ok(_) => {}
                Err(ClientError::DaemonRestarted { .. }) => {
                    claim_first(&mut client);
                    println!("RECLAIMED {}", client.client_id());
                }
                Err(ClientError::Disconnected(_)) => {
                    std::thread::sleep(POLL);
                    let _ = client.reconnect();
                }
                Err(e) => panic!("telemetry: {e}"),
            }
        }
        println!("OK");
        line.clear();
    }
}

/// One attack: prints `ALLOWED …` if it succeeded; true if refused.
fn refused<T>(what: &str, path: &Path, r: std::io::Result<T>) -> bool {
    match r {
        Ok(_) => {
            println!("ALLOWED {what} {}", path.display());
            false
        }
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => true,
        Err(e) => {
            println!("ALLOWED? {what} {} failed otherwise: {e}", path.display());
            false
        }
    }
}

/// Not a test on its own: the outsider. For every path in `$SEA_TEST_TARGETS` it tries to
/// read, write, delete, rename, hard-link it and create in it; it tries to list the root and
/// create in it, and to connect as a client; and it pre-creates, in
/// /dev/shm, every name iceoryx2's `ipc::Service` gives its shared memory (0666, garbage:
/// finding 5). Prints `PLANTED`, `CONNECT <error>`, `ALLOWED` lines and `DENIED <n>`.
#[test]
#[ignore = "child process of the finding_5 test (the outsider)"]
fn zz_child_outsider() {
    if !is_child() {
        return;
    }
    let root = PathBuf::from(std::env::var("SEA_IPC_ROOT").unwrap());
    let targets = fs::read_to_string(std::env::var("SEA_TEST_TARGETS").unwrap()).unwrap();
    let mut denied = 0usize;
    let mut count = |ok: bool| denied += usize::from(ok);
    count(refused("list", &root, fs::read_dir(&root)));
    count(refused(
        "create in",
        &root,
        fs::write(root.join("planted"), b"x"),
    ));
    let stray = std::env::temp_dir().join(format!("sea-outsider-{}", std::process::id()));
    fs::write(&stray, b"x").unwrap();
    for target in targets.lines().map(Path::new) {
        count(refused("read", target, fs::read(target)));
        count(refused(
            "write",
            target,
            fs::OpenOptions::new().write(true).open(target),
        ));
        count(refused("delete", target, fs::remove_file(target)));
        count(refused(
            "rename",
            target,
            fs::rename(target, target.with_extension("moved")),
        ));
        count(refused("link into", target, fs::hard_link(&stray, target)));
        // Directory or not: the outsider cannot even tell.
        count(refused(
            "create in",
            target,
            fs::write(target.join("planted"), b"x"),
        ));
        // The name the same object has in /dev/shm under iceoryx2's ipc::Service.
        if let Some(name) = target.file_name() {
            let shm = Path::new(DEV_SHM).join(name);
            let planted = fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .mode(0o666)
                .open(&shm)
                .and_then(|mut f| f.write_all(&[0xa5; 64]));
            if planted.is_ok() {
                let _ = fs::set_permissions(&shm, fs::Permissions::from_mode(0o666));
                println!("PLANTED {}", shm.display());
            }
        }
    }
    let _ = fs::remove_file(&stray);
    match Client::connect(common::INSTANCE, &ConnectOptions::from_env()) {
        Ok(_) => println!("ALLOWED connect {}", root.display()),
        Err(e) => {
            println!("CONNECT {e}");
            denied += 1;
        }
    }
    println!("DENIED {denied}");
}
