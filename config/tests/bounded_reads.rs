//! Issue 13 finding 11: robot-file reads are bounded. `/dev/zero` was read without end, a
//! FIFO without a writer blocked, a 30,000-actuator file printed 29,875 errors. Now only a
//! regular file of at most 1 MiB is read, nothing waits, reading stops at the actuator
//! cap with one error, and at most [`MAX_ERRORS`] errors are listed, then one more saying
//! how many were left out.
//!
//! A read that could hang runs on its own thread, bounded by [`PATIENCE`]: a hang fails the
//! test instead of stopping the suite.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sea_config::{ConfigErrors, MAX_ACTUATORS, MAX_ERRORS, MAX_FILE_BYTES, RobotConfig};

/// How long a read may take before the test calls it hung. Generous (a loaded two-core
/// machine, a debug build); a bounded read of these files takes milliseconds.
const PATIENCE: Duration = Duration::from_secs(20);

const EXAMPLE: &str = include_str!("../../examples/sim-robot.toml");

/// A fresh directory for one test's files, removed afterwards.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("sea-config-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the scratch directory");
        Self(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `RobotConfig::from_file(path)` on its own thread; the errors, or a failure when it
/// validated or did not return within [`PATIENCE`]. Also returns how long it took.
fn read_bounded(path: &Path) -> (ConfigErrors, Duration) {
    let (tx, rx) = mpsc::channel();
    let owned = path.to_owned();
    std::thread::spawn(move || {
        let start = Instant::now();
        let result = RobotConfig::from_file(&owned);
        let _ = tx.send((result, start.elapsed()));
    });
    match rx.recv_timeout(PATIENCE) {
        Ok((Err(errors), took)) => (errors, took),
        Ok((Ok(_), _)) => panic!("{} validated", path.display()),
        Err(_) => panic!(
            "reading {} did not return within {PATIENCE:?}",
            path.display()
        ),
    }
}

/// The one error of `errors`, as displayed.
fn only(errors: &ConfigErrors) -> String {
    assert_eq!(errors.errors().len(), 1, "{errors}");
    errors.to_string()
}

const EXPECTED: &str = "give the path of a robot description: a regular TOML file of at most 1 MiB";

#[test]
fn finding_11_dev_zero_is_refused_unread() {
    let (errors, _) = read_bounded(Path::new("/dev/zero"));
    assert_eq!(
        only(&errors),
        format!("/dev/zero: is a character device, not a regular file; {EXPECTED}")
    );
}

#[test]
fn finding_11_a_fifo_without_a_writer_is_refused_without_blocking() {
    let scratch = Scratch::new("fifo");
    let fifo = scratch.path("robot.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("run mkfifo (coreutils)");
    assert!(made.success(), "mkfifo {}: {made}", fifo.display());
    let (errors, _) = read_bounded(&fifo);
    assert_eq!(
        only(&errors),
        format!(
            "{}: is a FIFO (named pipe), not a regular file; {EXPECTED}",
            fifo.display()
        )
    );
}

#[test]
fn finding_11_a_directory_is_refused() {
    let scratch = Scratch::new("dir");
    let (errors, _) = read_bounded(&scratch.0);
    assert_eq!(
        only(&errors),
        format!(
            "{}: is a directory, not a regular file; {EXPECTED}",
            scratch.0.display()
        )
    );
}

#[test]
fn finding_11_a_symlink_to_a_device_is_refused_as_the_device() {
    let scratch = Scratch::new("link");
    let link = scratch.path("robot.toml");
    std::os::unix::fs::symlink("/dev/zero", &link).expect("symlink");
    let (errors, _) = read_bounded(&link);
    assert!(
        only(&errors).ends_with(&format!(
            "robot.toml: is a character device, not a regular file; {EXPECTED}"
        )),
        "{errors}"
    );
}

#[test]
fn finding_11_a_file_over_1_mib_is_refused_unread_and_one_of_1_mib_is_read() {
    let scratch = Scratch::new("size");
    // The example, padded with comment lines to exactly the limit: read and valid.
    let mut text = EXAMPLE.to_owned();
    let line = format!("# {}\n", "x".repeat(76));
    while text.len() + line.len() <= MAX_FILE_BYTES as usize {
        text.push_str(&line);
    }
    text.push_str(&"#".repeat(MAX_FILE_BYTES as usize - text.len() - 1));
    text.push('\n');
    assert_eq!(text.len() as u64, MAX_FILE_BYTES);
    let at_limit = scratch.path("at-limit.toml");
    std::fs::write(&at_limit, &text).expect("write");
    let config = RobotConfig::from_file(&at_limit).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(config.actuators().len(), 2);

    text.push('\n');
    let over = scratch.path("over.toml");
    std::fs::write(&over, &text).expect("write");
    let (errors, _) = read_bounded(&over);
    assert_eq!(
        only(&errors),
        format!(
            "{}: is 1048577 bytes, more than the 1 MiB (1048576 bytes) a robot file may have; \
             {EXPECTED}",
            over.display()
        )
    );
    // The same bound on text handed over directly.
    let errors = RobotConfig::parse(&text, "given.toml").unwrap_err();
    assert!(
        only(&errors).starts_with("given.toml: is 1048577 bytes, more than the 1 MiB"),
        "{errors}"
    );
}

#[test]
fn finding_11_a_30000_actuator_file_stops_at_the_actuator_cap() {
    // The example's two buses and actuators, then 29,998 actuators of one line each: the
    // most a 1 MiB file holds is of this kind (a complete actuator takes ~300 bytes).
    let mut text = EXAMPLE.to_owned();
    for i in 2..30_000 {
        text.push_str(&format!("[[actuator]]\nname = \"a{i}\"\n"));
    }
    assert!((text.len() as u64) < MAX_FILE_BYTES, "{} bytes", text.len());
    let scratch = Scratch::new("many");
    let path = scratch.path("robot.toml");
    std::fs::write(&path, &text).expect("write");
    let (errors, took) = read_bounded(&path);
    let lines: Vec<String> = errors.to_string().lines().map(str::to_owned).collect();
    assert_eq!(
        lines.len(),
        MAX_ERRORS + 1,
        "the first {MAX_ERRORS} and one more"
    );
    // The cap is reported at the first actuator not read, whatever the cut.
    let cap_line = EXAMPLE.lines().count() + 2 * (MAX_ACTUATORS - 2) + 1;
    let cap = format!(
        "{}:{cap_line}:1: actuator[64]: 30000 [[actuator]] tables, more than the 64 a robot \
         file may have (what one sead serves: give the others an instance and a file of their \
         own); this one and the 29935 after it were not read",
        path.display()
    );
    assert_eq!(lines.iter().filter(|l| **l == cap).count(), 1, "{lines:#?}");
    // Only actuators 2–63 were judged: nothing is said of any later one.
    assert!(
        !lines.iter().any(|l| l.contains("actuator[65]")),
        "{lines:#?}"
    );
    let last = lines.last().expect("lines");
    assert!(
        last.starts_with(&format!("{}: ", path.display()))
            && last.contains(" more errors not shown (")
            && last.ends_with(&format!(
                "in all, the first {MAX_ERRORS} above); fix these and check again"
            )),
        "{last}"
    );
    println!(
        "30,000 actuators: {} errors listed in {took:?}",
        lines.len()
    );
}

#[test]
fn finding_11_buses_stop_at_their_cap_too() {
    let mut text = EXAMPLE.to_owned();
    for i in 0..1000 {
        text.push_str(&format!(
            "[[bus]]\nname = \"b{i}\"\ninterface = \"vcan{i}\"\n"
        ));
    }
    let errors = RobotConfig::parse(&text, "r.toml").unwrap_err();
    let got: Vec<String> = errors.into_iter().map(|e| e.to_string()).collect();
    assert!(
        got.iter().any(|l| l
            .contains("bus[64]: 1002 [[bus]] tables, more than the 64 a robot file may have")
            && l.ends_with("this one and the 937 after it were not read")),
        "{got:#?}"
    );
}

#[test]
fn finding_11_error_lists_stop_at_max_errors_with_a_count_of_the_rest() {
    // 150 unknown keys in [instance]: 150 errors, of which the first MAX_ERRORS are listed.
    let extra: String = (0..150).map(|i| format!("x{i} = 0\n")).collect();
    let text = EXAMPLE.replacen("[instance]\n", &format!("[instance]\n{extra}"), 1);
    let errors = RobotConfig::parse(&text, "r.toml").unwrap_err();
    let got: Vec<String> = errors.into_iter().map(|e| e.to_string()).collect();
    assert_eq!(got.len(), MAX_ERRORS + 1);
    let header = 1 + EXAMPLE
        .lines()
        .position(|l| l == "[instance]")
        .expect("the example has [instance]");
    for (i, line) in got.iter().take(MAX_ERRORS).enumerate() {
        assert_eq!(
            *line,
            format!(
                "r.toml:{}:1: instance.x{i}: unknown key; valid keys here: name",
                header + 1 + i
            )
        );
    }
    assert_eq!(
        got[MAX_ERRORS],
        "r.toml: 50 more errors not shown (150 in all, the first 100 above); fix these and \
         check again"
    );
}

/// Files of at most 1 MiB made to cost the most: an error every few bytes, as syntax
/// errors (duplicate keys), unknown keys, unknown keys on one line, and the same on a line
/// of non-ASCII text (columns count characters).
fn dense_files() -> Vec<(&'static str, String)> {
    let n = MAX_FILE_BYTES as usize;
    let fill = |unit: &dyn Fn(usize) -> String, head: &str, tail: &str| {
        let mut text = head.to_owned();
        let mut i = 0;
        loop {
            let next = unit(i);
            if text.len() + next.len() + tail.len() > n {
                break;
            }
            text.push_str(&next);
            i += 1;
        }
        text.push_str(tail);
        text
    };
    vec![
        ("duplicate keys", fill(&|_| "a=1\n".to_owned(), "", "")),
        ("unknown keys", fill(&|i| format!("k{i}=1\n"), "", "")),
        (
            "unknown keys on one line",
            fill(&|i| format!("k{i}=1,"), "instance={", "z=1}\n"),
        ),
        (
            "unknown keys on one non-ASCII line",
            fill(&|i| format!("\"é{i}\"=1,"), "instance={", "z=1}\n"),
        ),
    ]
}

#[test]
fn finding_11_the_costliest_1_mib_files_are_judged_within_bounds() {
    let scratch = Scratch::new("dense");
    for (what, text) in dense_files() {
        assert!(text.len() as u64 <= MAX_FILE_BYTES);
        let path = scratch.path("robot.toml");
        std::fs::write(&path, &text).expect("write");
        let (errors, took) = read_bounded(&path);
        assert_eq!(errors.errors().len(), MAX_ERRORS + 1, "{what}");
        let last = errors.errors().last().expect("errors");
        assert!(
            last.message().contains("more errors not shown"),
            "{what}: {last}"
        );
        println!("{what}: {} bytes judged in {took:?}: {last}", text.len());
    }
}

#[test]
fn finding_11_text_that_is_not_utf8_is_located() {
    let scratch = Scratch::new("latin1");
    let path = scratch.path("robot.toml");
    let mut bytes = b"# robot\n# caf".to_vec();
    bytes.push(0xE9); // é in Latin-1
    bytes.extend_from_slice(b"\n");
    std::fs::write(&path, &bytes).expect("write");
    let (errors, _) = read_bounded(&path);
    assert_eq!(
        only(&errors),
        format!(
            "{}:2:6: not UTF-8 text (a TOML file is UTF-8): the byte here is not; save the \
             file as UTF-8",
            path.display()
        )
    );
}
