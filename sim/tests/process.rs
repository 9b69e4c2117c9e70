//! The `sea-sim` binary as a process of its own: its command-line errors, and (in the guest,
//! over SocketCAN vcan) a node brought up frame by frame from a second socket.

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sea_bus::{BusMode, CanBus, SocketCanBus};
use sea_protocol::frame::{CanId, Frame, FrameKind};

const BIN: &str = env!("CARGO_BIN_EXE_sea-sim");

fn example(name: &str) -> String {
    format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Runs `sea-sim args` to completion: (exit code, stderr).
fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(BIN).args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_arguments_exit_2_with_the_reason_and_the_usage() {
    let (code, err) = run(&["--bus", "vcan0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.starts_with(
            "error: the following required arguments were not provided:\n  --config <robot.toml>\n"
        ),
        "{err}"
    );
    assert!(
        err.contains("Usage: sea-sim --bus <ifname> --config <robot.toml>"),
        "{err}"
    );
    let (code, err) = run(&[
        "--bus",
        "vcan0",
        "--config",
        "x.toml",
        "--fault",
        "kind=boom",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("unknown kind \"boom\""), "{err}");
    let (code, out) = {
        let o = Command::new(BIN).arg("--help").output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
        )
    };
    assert_eq!(code, Some(0));
    assert!(out.contains("--pacing <mode>"), "{out}");
}

#[test]
fn a_bad_robot_file_or_interface_exits_1_saying_why() {
    let (code, err) = run(&["--bus", "vcan0", "--config", "/nonexistent/robot.toml"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.starts_with("sea-sim: ") && err.contains("/nonexistent/robot.toml"),
        "{err}"
    );
    let config = example("sim-robot.toml");
    let (code, err) = run(&["--bus", "vcan9", "--config", &config]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("choose one with --bus-name"), "{err}");
    // An interface that does not exist (on any kernel, with or without CAN).
    let config = example("minimal.toml");
    let (code, err) = run(&["--bus", "nosuchcan7", "--config", &config]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.starts_with("sea-sim: cannot open \"nosuchcan7\""),
        "{err}"
    );
}

fn interface(var: &str, default: &str) -> String {
    std::env::var(var).unwrap_or_else(|_| default.to_owned())
}

/// A `sea-sim` child process; killed if the test fails before it is stopped.
struct Sim {
    child: Option<Child>,
}

impl Sim {
    fn spawn(args: &[&str]) -> Self {
        let child = Command::new(BIN)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self { child: Some(child) }
    }

    /// SIGTERM, then the exit status and stderr (within a generous 30 s: TCG guest).
    fn terminate(mut self) -> (Option<i32>, String) {
        let mut child = self.child.take().unwrap();
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let status = child.wait();
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            let _ = tx.send((status.map(|s| s.code()), err));
        });
        let (status, err) = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("sea-sim exits within 30 s of SIGTERM");
        (status.unwrap(), err)
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn classic(id: u16, data: &[u8]) -> Frame {
    Frame::classic(CanId::standard(id).unwrap(), data).unwrap()
}

/// The master's side: send, then the next frame on the bus must be exactly `expected`.
struct Master {
    bus: SocketCanBus,
}

impl Master {
    /// The next frame, within `wait` (generous: the guest is emulated, not virtualised).
    fn next(&mut self, wait: Duration) -> Frame {
        self.bus
            .recv_until(Instant::now() + wait)
            .unwrap_or_else(|e| panic!("no frame within {wait:?}: {e:?}"))
    }

    fn expect(&mut self, expected: &Frame, what: &str) {
        let got = self.next(Duration::from_secs(10));
        assert_eq!(&got, expected, "{what}");
    }

    /// Sends `request`; the next frame.
    fn next_after(&mut self, request: &Frame) -> Frame {
        self.bus.send(request).unwrap();
        self.next(Duration::from_secs(10))
    }

    fn exchange(&mut self, request: &Frame, expected: &Frame, what: &str) {
        self.bus.send(request).unwrap();
        self.expect(expected, what);
    }
}

/// The master's socket on `ifname` (open before the process starts, so it sees the boot-up),
/// then `sea-sim --bus <ifname> --config examples/<config> <extra>...`, whose first frame
/// must be node 1's boot-up message (process start-up in the guest takes seconds).
fn start(ifname: &str, mode: BusMode, config: &str, extra: &[&str]) -> (Master, Sim) {
    let mut m = Master {
        bus: SocketCanBus::open(ifname, mode).unwrap(),
    };
    let config = example(config);
    let mut args = vec!["--bus", ifname, "--config", &config];
    args.extend_from_slice(extra);
    let sim = Sim::spawn(&args);
    assert_eq!(
        m.next(Duration::from_secs(60)),
        classic(0x701, &[0x00]),
        "boot-up"
    );
    (m, sim)
}

/// The velocity source node 1, operational, to operation enabled over RPDO1 [controlword,
/// target velocity 0], one SYNC each (lockstep), its TPDO checked at each.
fn enable_velocity_node(m: &mut Master) {
    for (cw, sw, state) in [
        (0x06, 0x31, "ready to switch on"),
        (0x07, 0x33, "switched on"),
        (0x0F, 0x37, "operation enabled"),
    ] {
        m.bus.send(&classic(0x201, &[cw, 0, 0, 0, 0, 0])).unwrap();
        m.exchange(
            &classic(0x080, &[]),
            &classic(0x181, &[sw, 0x02, 0, 0, 0, 0, 0, 0]),
            state,
        );
    }
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_sea_sim_process_brings_a_node_up_frame_by_frame() {
    let ifname = interface("SEA_VCAN_CLASSIC", "vcan0");
    // One velocity source, node 1, on bus "main".
    let (mut m, sim) = start(
        &ifname,
        BusMode::Classic,
        "minimal.toml",
        &["--pacing", "lockstep"],
    );
    // Identity over SDO, pre-operational.
    m.exchange(
        &classic(0x601, &[0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0]),
        &classic(0x581, &[0x43, 0x18, 0x10, 0x01, 0x41, 0x45, 0x53, 0x00]),
        "vendor id 0x00534541",
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0]),
        &classic(0x581, &[0x43, 0x18, 0x10, 0x02, 0x02, 0, 0, 0]),
        "product code 2: velocity source",
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x34, 0x12, 0x00, 0, 0, 0, 0]),
        &classic(0x581, &[0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06]),
        "abort 0x06020000: no object 0x1234",
    );
    m.exchange(
        &classic(0x601, &[0x2F, 0x60, 0x60, 0x00, 0x09, 0, 0, 0]),
        &classic(0x581, &[0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0]),
        "mode 9, cyclic synchronous velocity",
    );
    m.exchange(
        &classic(0x601, &[0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0]),
        &classic(0x581, &[0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06]),
        "abort 0x06090030: mode 10 is not this drive's",
    );
    // NMT start (unanswered: in lockstep no heartbeat falls due without SYNCs), then the
    // first SYNC brings the first TPDO: switch on disabled, at rest.
    m.bus.send(&classic(0x000, &[0x01, 0x01])).unwrap();
    m.exchange(
        &classic(0x080, &[]),
        &classic(0x181, &[0x40, 0x02, 0, 0, 0, 0, 0, 0]),
        "TPDO: switch on disabled",
    );
    enable_velocity_node(&mut m);
    // 10 mm/s (10000 µm/s) from the next SYNC: one period later the motor has moved 10 µm
    // into the fixed load: deflection 20 × 0.5 µm, position 100 × 0.1 µm.
    m.bus
        .send(&classic(0x201, &[0x0F, 0, 0x10, 0x27, 0, 0]))
        .unwrap();
    m.exchange(
        &classic(0x080, &[]),
        &classic(0x181, &[0x37, 0x02, 0, 0, 0, 0, 0, 0]),
        "the command acts from this SYNC",
    );
    m.exchange(
        &classic(0x080, &[]),
        &classic(0x181, &[0x37, 0x02, 0x14, 0x00, 0x64, 0x00, 0x00, 0x00]),
        "one period at 10 mm/s",
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]),
        &classic(0x581, &[0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0]),
        "statusword over SDO",
    );
    // Nothing else was sent: the next frame within a short wait would be a stray one.
    assert!(
        m.bus
            .recv_until(Instant::now() + Duration::from_millis(200))
            .is_err(),
        "no frame but the answers"
    );
    let (code, err) = sim.terminate();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("SIGTERM: stopping"), "{err}");
    assert!(err.contains("SYNCs 6,"), "{err}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_sea_sim_process_serves_a_can_fd_bus() {
    let ifname = interface("SEA_VCAN_FD", "vcan3");
    // hydro-bus: CAN FD, the valve drive, node 1.
    let (mut m, sim) = start(
        &ifname,
        BusMode::Fd,
        "sim-robot.toml",
        &["--bus-name", "hydro-bus", "--pacing", "lockstep"],
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0]),
        &classic(0x581, &[0x43, 0x18, 0x10, 0x02, 0x03, 0, 0, 0]),
        "product code 3: valve",
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x00, 0x1A, 0x00, 0, 0, 0, 0]),
        &classic(0x581, &[0x4F, 0x00, 0x1A, 0x00, 0x08, 0, 0, 0]),
        "the FD TPDO maps 8 objects",
    );
    m.bus.send(&classic(0x000, &[0x01, 0x01])).unwrap();
    m.bus.send(&classic(0x080, &[])).unwrap();
    let tpdo = m.next(Duration::from_secs(10));
    assert_eq!(tpdo.id().raw(), 0x181);
    assert_eq!(tpdo.kind(), FrameKind::Fd { brs: true }, "{tpdo:?}");
    let mut expected = [0u8; 24];
    expected[0] = 0x40; // switch on disabled + remote
    expected[1] = 0x02;
    assert_eq!(tpdo.data(), &expected, "at rest, no error");
    let (code, err) = sim.terminate();
    assert_eq!(code, Some(0), "{err}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_sea_sim_process_runs_realtime_with_a_command_line_fault() {
    let ifname = interface("SEA_VCAN_CLASSIC", "vcan0");
    // minimal.toml paces realtime: heartbeats every 100 ms of wall time (0x1017 default).
    let (mut m, sim) = start(
        &ifname,
        BusMode::Classic,
        "minimal.toml",
        &["--fault", "node=1,at=0s,kind=drive-fault,code=0x2310"],
    );
    m.expect(
        &classic(0x081, &[0x10, 0x23, 0x03, 0, 0, 0, 0, 0]),
        "EMCY 0x2310 (generic + current) at t = 0",
    );
    let first = m.next(Duration::from_secs(10));
    let t1 = Instant::now();
    let second = m.next(Duration::from_secs(10));
    let t2 = Instant::now();
    assert_eq!(first, classic(0x701, &[0x7F]), "heartbeat, pre-operational");
    assert_eq!(
        second,
        classic(0x701, &[0x7F]),
        "heartbeat, pre-operational"
    );
    // 100 ms apart by the emulator's clock; the guest is emulated, so only loosely here.
    let gap = t2 - t1;
    assert!(
        gap > Duration::from_millis(30) && gap < Duration::from_secs(2),
        "{gap:?}"
    );
    // The error code over SDO (heartbeats may come in between).
    m.bus
        .send(&classic(0x601, &[0x40, 0x3F, 0x60, 0x00, 0, 0, 0, 0]))
        .unwrap();
    let answer = loop {
        let f = m.next(Duration::from_secs(10));
        if f.id().raw() != 0x701 {
            break f;
        }
    };
    assert_eq!(
        answer,
        classic(0x581, &[0x4B, 0x3F, 0x60, 0x00, 0x10, 0x23, 0, 0]),
        "0x603F = 0x2310"
    );
    let (code, err) = sim.terminate();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("Realtime"), "{err}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_finding_1_sea_sim_faults_a_drive_whose_master_falls_silent() {
    // Lockstep pacing, yet the heartbeat consumer runs on the process's wall clock: once the
    // master stops (no heartbeat, no SYNC), the drive faults by itself.
    let ifname = interface("SEA_VCAN_CLASSIC", "vcan0");
    let (mut m, sim) = start(
        &ifname,
        BusMode::Classic,
        "minimal.toml",
        &["--pacing", "lockstep"],
    );
    // sead's bring-up writes: consumer heartbeat of node 127 at 100 ms, 0x6007 = 1, mode 9;
    // each confirmed.
    for (index, sub, data) in [
        (0x1016u16, 1u8, [0x23, 0x64, 0x00, 0x7F, 0x00]),
        (0x6007, 0, [0x2B, 0x01, 0x00, 0, 0]),
        (0x6060, 0, [0x2F, 0x09, 0, 0, 0]),
    ] {
        let [i0, i1] = index.to_le_bytes();
        let [cmd, d0, d1, d2, d3] = data;
        m.exchange(
            &classic(0x601, &[cmd, i0, i1, sub, d0, d1, d2, d3]),
            &classic(0x581, &[0x60, i0, i1, sub, 0, 0, 0, 0]),
            &format!("write {index:04X}:{sub:02X}"),
        );
    }
    m.bus.send(&classic(0x000, &[0x01, 0x01])).unwrap();
    enable_velocity_node(&mut m);
    // One heartbeat of the master, then nothing.
    m.bus.send(&classic(0x77F, &[0x05])).unwrap();
    let quiet = Instant::now();
    m.expect(
        &classic(0x081, &[0x30, 0x81, 0x11, 0, 0, 0, 0, 0]),
        "EMCY 0x8130 (generic + communication)",
    );
    let after = quiet.elapsed();
    assert!(after >= Duration::from_millis(100), "{after:?}");
    m.exchange(
        &classic(0x601, &[0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]),
        &classic(0x581, &[0x4B, 0x41, 0x60, 0x00, 0x08, 0x02, 0, 0]),
        "statusword: fault",
    );
    let (code, err) = sim.terminate();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("SYNCs 3,"), "{err}");
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_sea_sim_process_reboots_a_drive_from_the_command_line() {
    let ifname = interface("SEA_VCAN_CLASSIC", "vcan0");
    let (mut m, sim) = start(
        &ifname,
        BusMode::Classic,
        "minimal.toml",
        &[
            "--pacing",
            "lockstep",
            "--fault",
            "node=1,at=4.5ms,kind=reboot",
        ],
    );
    m.exchange(
        &classic(0x601, &[0x2B, 0x17, 0x10, 0x00, 0x32, 0x00, 0, 0]),
        &classic(0x581, &[0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]),
        "0x1017 = 50 ms",
    );
    m.bus.send(&classic(0x000, &[0x01, 0x01])).unwrap();
    // SYNCs at t = 0..4 ms bring TPDOs; the one at 5 ms finds the drive rebooted.
    for k in 0..5 {
        let f = m.next_after(&classic(0x080, &[]));
        assert_eq!(f.id().raw(), 0x181, "TPDO of SYNC {k}");
    }
    assert_eq!(
        m.next_after(&classic(0x080, &[])),
        classic(0x701, &[0x00]),
        "boot-up again"
    );
    m.exchange(
        &classic(0x601, &[0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0]),
        &classic(0x581, &[0x4B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0]),
        "0x1017 back to its default, 100 ms",
    );
    // Pre-operational: a SYNC brings no TPDO.
    m.bus.send(&classic(0x080, &[])).unwrap();
    assert!(
        m.bus
            .recv_until(Instant::now() + Duration::from_millis(200))
            .is_err(),
        "no TPDO before NMT start"
    );
    let (code, err) = sim.terminate();
    assert_eq!(code, Some(0), "{err}");
}
