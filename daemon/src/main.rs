//! `sead`: the real-time daemon.
//!
//! ```text
//! sead --config ROBOT.toml [--require-rt] [--lockstep] [--record FILE.mcap]
//! sead --sim [--config ROBOT.toml] [--require-rt] [--lockstep] [--record FILE.mcap]
//! sead --check --config ROBOT.toml
//! ```
//!
//! `--check` validates the robot file as start-up would (every check, the loops' stability
//! included), prints what it would run and exits: 0 if it would start, 2 with the errors if
//! not. Nothing is opened, locked or started, so it needs no privileges: run it after editing
//! the file and before restarting the service.
//!
//! Start-up, in order: the robot file → the validated RT plan (every error with file, line
//! and field; exit 2); SIGTERM/SIGINT handlers; `mlockall`; the buses (SocketCAN, or with
//! `--sim` in-process loopback hubs with the emulated drives of `sea-sim`, by default for
//! `examples/sim-robot.toml`); the RT thread (SCHED_FIFO, affinity, stack prefault, then the
//! loop). Without the privileges for RT it warns, continues and shows the degraded flags in
//! telemetry and status; `--require-rt` makes that fatal (exit 1). `--lockstep` overrides
//! the file's pacing. Clients connect through the iceoryx2 services under `sea/<instance>/`
//! (`SEA_IPC_ROOT`, `SEA_IPC_PREFIX`: see `sead::ipc`). On SIGTERM/SIGINT the RT thread runs the shutdown sequence (zero force,
//! disable, NMT stop) and the process exits 0. Once the robot file is valid, every line is
//! a `tracing` event ([`sead::log`]): to the journal under systemd, else to stderr, where a
//! status line comes every second from the main thread (under systemd it is the unit's
//! STATUS=); the RT thread's events (faults, state changes, overruns, refused setpoints)
//! come through its event ring and the `sead-log` thread. Usage and robot-file errors go to
//! stderr as plain text before that.

use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use sea_bus::{CanBus, SocketCanBus};
use sea_config::{Pacing, RobotConfig};
use sead::os;
use sead::ports::{self, LoopStatus, SetpointSource, TelemetrySink};
use sead::record::RecordingSink;
use sead::rt::{CoreOptions, RtCore};
use sead::rtconfig::RtPlan;
use sead::sim_mode;

/// The robot `--sim` runs without `--config`.
const SIM_ROBOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/sim-robot.toml");

/// sead's arguments: the clap definition its man page is made from (`sead::cli`).
type Args = sead::cli::Cli;

/// The arguments, or clap's error: a usage error (exit 2) or --help/--version (exit 0).
fn parse_args() -> Result<Args, clap::Error> {
    <Args as clap::Parser>::try_parse()
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            // Best effort, as say! (stderr for errors, stdout for --help).
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    // Absolute, so that clients shown the robot file (DaemonInfo) need not know sead's cwd.
    let path = args.config.clone().unwrap_or_else(|| SIM_ROBOT.to_string());
    let path = std::fs::canonicalize(&path).map_or(path, |p| p.display().to_string());
    let config = match RobotConfig::from_file(&path) {
        Ok(c) => c,
        Err(e) => {
            sead::say!("{e}");
            return ExitCode::from(2);
        }
    };
    let mut plan = match RtPlan::from_config(&config) {
        Ok(p) => p,
        Err(e) => {
            sead::say!("{e}");
            return ExitCode::from(2);
        }
    };
    if args.lockstep {
        plan.pacing = Pacing::Lockstep;
    }
    if args.check {
        // Best effort too: `sead --check | head` closes the pipe early.
        let _ = std::io::Write::write_all(&mut std::io::stdout(), plan.summary().as_bytes());
        return ExitCode::SUCCESS;
    }
    // From here on the daemon runs: its lines are log events (the journal under systemd).
    let (output, journal_problem) = sead::log::init();
    if let Some(p) = journal_problem {
        tracing::warn!("{p}");
    }
    let stop = match os::signals::install_stop_handlers() {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot install SIGTERM/SIGINT handlers: {e}");
            return ExitCode::from(1);
        }
    };
    let locked = match os::rt::lock_memory(args.require_rt) {
        Ok(b) => b,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(1);
        }
    };
    for w in &locked.warnings {
        tracing::warn!("{w}");
    }
    let names: Vec<String> = plan.actuators.iter().map(|a| a.name.clone()).collect();
    let instance = plan.instance.as_str().unwrap_or("?");
    tracing::info!(
        instance,
        config = path.as_str(),
        actuators = plan.actuators.len(),
        buses = plan.buses.len(),
        rate_hz = 1.0 / plan.period_s,
        sim = args.sim,
        "{instance} ({path}): {} actuators on {} buses at {:.0} Hz, {:?} pacing{}",
        plan.actuators.len(),
        plan.buses.len(),
        1.0 / plan.period_s,
        plan.pacing,
        if args.sim { ", simulated drives" } else { "" }
    );
    if args.sim {
        match sim_mode::start(&config, &plan) {
            Ok(buses) => run(&plan, buses, &names, locked, &args, stop, output),
            Err(e) => {
                tracing::error!("--sim: {e}");
                ExitCode::from(2)
            }
        }
    } else {
        let mut buses = Vec::with_capacity(plan.buses.len());
        for b in &plan.buses {
            match SocketCanBus::open(&b.interface, b.mode) {
                Ok(bus) => buses.push(bus),
                Err(e) => {
                    tracing::error!(
                        bus = b.name.as_str(),
                        interface = b.interface.as_str(),
                        "bus {:?}: cannot open CAN interface {:?}: {e} (is it up? try \
                         `sead --sim` to run without hardware)",
                        b.name,
                        b.interface
                    );
                    return ExitCode::from(1);
                }
            }
        }
        run(&plan, buses, &names, locked, &args, stop, output)
    }
}

/// What the log drain names actuators and buses by.
fn log_names(plan: &RtPlan) -> sead::log::Names {
    sead::log::Names {
        actuators: plan
            .actuators
            .iter()
            .map(|a| (a.name.clone(), a.node.get()))
            .collect(),
        buses: plan
            .buses
            .iter()
            .map(|b| (b.name.clone(), b.interface.clone()))
            .collect(),
    }
}

/// Runs the RT thread over `buses` until a stop signal and its shutdown sequence end.
fn run<B: CanBus + Send + 'static>(
    plan: &RtPlan,
    buses: Vec<B>,
    names: &[String],
    locked: os::rt::RtBringUp,
    args: &Args,
    stop: os::signals::StopFlag,
    output: sead::log::Output,
) -> ExitCode {
    let require_rt = args.require_rt;
    // The IPC layer (iceoryx2 services under sea/<instance>/, the control thread); the RT
    // thread opens its own ports on itself. Telemetry also feeds the status line's view.
    let (ipc_ports, rt_ports) = ports::ports(plan.description());
    let status: Arc<LoopStatus> = Arc::clone(&ipc_ports.status);
    let epoch = sead::ipc::new_epoch();
    let mut ipc = match sead::ipc::start(ipc_ports, &sead::ipc::IpcOptions::from_env(), epoch) {
        Ok(i) => i,
        Err(e) => {
            tracing::error!("IPC: {e}");
            return ExitCode::from(1);
        }
    };
    tracing::info!(root = %ipc.root(), "IPC root {}", ipc.root());
    let Some(rt_ipc) = ipc.take_rt() else {
        tracing::error!("IPC: the RT ports were already taken");
        return ExitCode::from(1);
    };
    let (status_sink, view) = sim_mode::status_telemetry();
    // Every cycle into the MCAP file, from the RT thread through preallocated buffers.
    let recording = match &args.record {
        Some(path) => {
            let info =
                plan.description()
                    .info(epoch, locked.degraded, &ports::Ownership::default());
            match RecordingSink::start(path, &info, sead::rt::clock::now_ns()) {
                Ok(r) => {
                    tracing::info!("recording telemetry to {}", path.display());
                    r
                }
                Err(e) => {
                    tracing::error!("--record: {e}");
                    ipc.shutdown();
                    return ExitCode::from(1);
                }
            }
        }
        None => RecordingSink::off(),
    };
    // The log lines into the recording's /sea/log channel too, the RT thread's events
    // among them.
    if let Some(sender) = recording.log_sender() {
        sead::log::record_into(sender);
    }
    let (event_tx, event_rx) = sead::rt::events::ring();
    let drain = match sead::log::spawn_drain(event_rx, log_names(plan)) {
        Ok(d) => d,
        Err(e) => {
            tracing::error!("cannot start the log thread: {e}");
            ipc.shutdown();
            return ExitCode::from(1);
        }
    };
    let notifier = match os::notify::Notifier::from_env() {
        Ok(n) => Some(Arc::new(n)),
        Err(e) => {
            tracing::warn!("sd_notify unavailable: {e}");
            None
        }
    };
    let notify = |f: &dyn Fn(&os::notify::Notifier) -> std::io::Result<()>| {
        if let Some(n) = &notifier {
            // systemd notices a missing notification itself; nothing to do here.
            let _ = f(n);
        }
    };
    let watchdog = notifier.as_ref().map(|n| {
        os::notify::spawn_watchdog(
            Arc::clone(n),
            Arc::clone(&status),
            os::notify::watchdog_interval_from_env(),
            stop,
        )
    });
    let plan_rt = plan.clone();
    let memory_locked =
        locked.degraded & sea_protocol::shm::telemetry::DegradedFlags::NO_MLOCK == 0;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<Vec<String>, String>>();
    let rt = std::thread::Builder::new()
        .name("sead-rt".into())
        .stack_size(os::rt::RT_STACK_BYTES)
        .spawn(move || {
            // The process step's warnings were printed already; its bits carry on.
            let mut bring_up = os::rt::RtBringUp {
                degraded: locked.degraded,
                warnings: Vec::new(),
            };
            match os::rt::bring_up_rt_thread(
                plan_rt.priority,
                plan_rt.cpu,
                memory_locked,
                require_rt,
            ) {
                Ok(b) => bring_up.merge(b),
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return None;
                }
            }
            let (setpoints, ipc_sink) = match rt_ipc.open() {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(format!("IPC: {e}")));
                    return None;
                }
            };
            let sink = sim_mode::BothSinks(sim_mode::BothSinks(ipc_sink, status_sink), recording);
            let mut core = match RtCore::new(
                &plan_rt,
                buses,
                setpoints,
                sink,
                rt_ports,
                CoreOptions {
                    daemon_epoch: epoch,
                    degraded: bring_up.degraded,
                },
            ) {
                Ok(c) => c,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return None;
                }
            };
            core.log_events_to(event_tx);
            let _ = ready_tx.send(Ok(bring_up.warnings));
            run_core(&mut core, stop);
            // The recording is finished by main, after the log drain took the last events.
            Some(std::mem::replace(
                &mut core.telemetry_mut().1,
                RecordingSink::off(),
            ))
        });
    let rt = match rt {
        Ok(h) => h,
        Err(e) => {
            tracing::error!("cannot start the RT thread: {e}");
            drain.stop();
            return ExitCode::from(1);
        }
    };
    match ready_rx.recv() {
        Ok(Ok(warnings)) => {
            for w in warnings {
                tracing::warn!("{w}");
            }
        }
        Ok(Err(e)) => {
            tracing::error!("{e}");
            let _ = rt.join();
            drain.stop();
            ipc.shutdown();
            return ExitCode::from(1);
        }
        Err(_) => {
            tracing::error!("the RT thread ended during start-up");
            drain.stop();
            return ExitCode::from(1);
        }
    }
    let degraded = status.degraded();
    if degraded != 0 {
        tracing::warn!(
            degraded,
            "running DEGRADED (flags {degraded:#x}): not hard real time"
        );
    }
    let mut announced = false;
    let mut failures_seen = vec![0u64; names.len()];
    let efforts: Vec<&str> = plan
        .actuators
        .iter()
        .map(|a| a.motion.units().effort)
        .collect();
    while !stop.is_set() && !rt.is_finished() {
        // Pacing of the status line, not synchronisation.
        std::thread::sleep(Duration::from_secs(1));
        report_bring_up_failures(&status, names, &mut failures_seen);
        if !announced && status.is_ready() {
            announced = true;
            notify(&|n| n.ready("drives up"));
        }
        let line = view.line(names, &efforts);
        // On a terminal a status line a second; under systemd it is the unit's STATUS=
        // (`systemctl status sead`), not 86 400 journal entries a day.
        if output.wants_status_lines() {
            tracing::info!("{line}{}", if degraded != 0 { " [degraded]" } else { "" });
        }
        notify(&|n| n.status(&line));
    }
    notify(&|n| n.stopping("shutting down: zero force, disable, NMT stop"));
    tracing::info!("stopping: zero force, disable, NMT stop");
    let recording = rt.join();
    // The RT thread's last events (the shutdown's state changes) into the log and the
    // recording, then the recording's end.
    drain.stop();
    let Ok(recording) = recording else {
        tracing::error!("the RT thread panicked");
        return ExitCode::from(1);
    };
    sead::log::stop_recording();
    if let Some(line) = recording.and_then(|mut r| r.finish()) {
        tracing::info!("{line}");
    }
    if let Some(Ok(Some(w))) = watchdog {
        let _ = w.join();
    }
    ipc.shutdown();
    tracing::info!("{}", view.line(names, &efforts));
    tracing::info!("stopped");
    ExitCode::SUCCESS
}

/// Names each bring-up failure the RT thread recorded since the last call, in plain words
/// (the object and the drive's abort code, or what did not answer).
fn report_bring_up_failures(status: &LoopStatus, names: &[String], seen: &mut [u64]) {
    for (i, (name, seen)) in names.iter().zip(seen.iter_mut()).enumerate() {
        let (count, words) = status.bring_up_failure(i);
        if count == *seen {
            continue;
        }
        *seen = count;
        if let Some(e) = sead::rt::drive::BringUpError::from_words(words) {
            tracing::error!(
                actuator = name.as_str(),
                "actuator {name}: bring-up failed: {e}"
            );
        }
    }
}

fn run_core<B: CanBus, S: SetpointSource, T: TelemetrySink>(
    core: &mut RtCore<B, S, T>,
    stop: os::signals::StopFlag,
) {
    core.run(&|| stop.is_set());
}
