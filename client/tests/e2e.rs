//! End-to-end: sea-client against the real `sead --sim` binary (a child process with the
//! emulated actuators `em` and `hydro`, see tests/common): a force setpoint and the
//! telemetry against sea-model's prediction, two claimants, no daemon, a daemon SIGKILLed
//! and replaced under a running client, a client process SIGKILLed, and an adversary with
//! the owner's client id (issue 13 finding 2).
//!
//! Needs the sead binary: `cargo build -p sead` first (same CARGO_TARGET_DIR).

mod common;

use std::time::{Duration, Instant};

use common::adversary::Adversary;
use common::{
    ACTUATORS, IpcEnv, PATIENCE, SimDaemon, describe, describe_frame, wait_for, workspace_path,
};
use sea_client::cli::step::predicted_step;
use sea_client::{Client, ClientError, ConnectError};
use sea_config::RobotConfig;
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::control::ControlResult;
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags};

const EM: usize = 0;

fn em() -> ActuatorMask {
    ActuatorMask::single(EM).unwrap()
}

/// Enables em (claimed). Without RT priority (this machine) a late emulated TPDO can latch
/// SENSOR_TIMEOUT while the actuator idles: clear what latched, wait for Ready, retry.
fn enable_em(client: &mut Client) {
    let deadline = Instant::now() + PATIENCE;
    loop {
        match client.enable(em()) {
            Ok(()) => return,
            Err(ClientError::Refused {
                result: ControlResult::Faulted,
                ..
            }) if Instant::now() < deadline => {
                client.clear_faults(em()).unwrap();
                wait_for(client, None, "em ready after clearing", |t| {
                    t.actuators[EM].state() != Some(ActuatorState::Fault)
                });
            }
            Err(e) => panic!("enable em: {e}"),
        }
    }
}

#[test]
fn a_force_setpoint_shows_in_the_telemetry_as_the_model_predicts() {
    let mut sim = SimDaemon::start();
    let mut client = sim.connect();
    assert_eq!(client.info().actuator_count as usize, ACTUATORS.len());
    client.claim(em()).unwrap();
    enable_em(&mut client);
    // Hold 0 N until the loop runs, so the step starts from rest.
    let zero = ActuatorSetpoint::force(0.0);
    wait_for(&mut client, Some(zero), "em enabled", |t| {
        t.actuators[EM].state() == Some(ActuatorState::Enabled)
            && t.actuators[EM].desired_force == 0.0
    });
    // 200 N: 0.7 mm of spring deflection, far inside every limit of examples/sim-robot.toml.
    // Small enough for the loop to stay linear like the model: the PD command at the step
    // (F_d + K_p·e + the derivative kick, ≈ 220·step through the 200 Hz filter) stays under
    // the 1350 N clamp; a 200 N step saturates the motor and rises ~7× slower.
    let step = 5.0;
    let period = client.info().period_ns as f64 * 1e-9;
    let n = 300; // 0.3 s: the PD loop (ω_c = 30 Hz, ζ = 1) settles in ~50 ms.
    let mut samples: Vec<(u64, f64)> = Vec::new();
    let mut first_step_cycle = None;
    let deadline = Instant::now() + PATIENCE;
    while first_step_cycle.is_none_or(|k0| samples.last().is_none_or(|s| s.0 < k0 + n as u64)) {
        assert!(
            Instant::now() < deadline,
            "the step did not show in the telemetry"
        );
        client
            .publish(|frame| {
                frame.set(EM, ActuatorSetpoint::force(step));
            })
            .unwrap();
        client.wait_cycle(Duration::from_millis(100)).unwrap();
        let Some(t) = client.telemetry().unwrap() else {
            continue;
        };
        let a = t.actuators[EM];
        assert_eq!(
            a.state(),
            Some(ActuatorState::Enabled),
            "{}",
            describe_frame(&t)
        );
        if a.desired_force == step {
            first_step_cycle.get_or_insert(t.sequence);
            samples.push((t.sequence, a.measured_force));
        }
    }
    let k0 = first_step_cycle.unwrap();
    let config = RobotConfig::from_file(workspace_path("examples/sim-robot.toml")).unwrap();
    assert!(
        (config.rt().period_s - period).abs() < 1e-12,
        "the daemon runs the file's period"
    );
    let predicted = predicted_step(&config, EM, step, n + 2).unwrap();
    // Tolerance: the step cycle k0 is the first frame this client received with the step
    // applied; with history 1 the real first one may be up to a few frames earlier (missed
    // frames), and the emulated drive samples on its own thread (up to one period of phase
    // against the loop). So each measured sample is compared with the prediction over
    // k−1…k+1 (shifts of one period either way), with 3 % of the step plus 0.6 N beside
    // that for the sensor's quantisation (1 µm = 0.29 N, two counts).
    let tolerance = 0.03 * step + 0.6;
    let mut worst = 0.0f64;
    let mut checked = 0;
    for &(seq, measured) in &samples {
        let k = (seq - k0) as usize;
        if k >= n {
            break;
        }
        let lo = predicted[k.saturating_sub(1)..=k + 1]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = predicted[k.saturating_sub(1)..=k + 1]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let off = if measured < lo {
            lo - measured
        } else if measured > hi {
            measured - hi
        } else {
            0.0
        };
        worst = worst.max(off);
        checked += 1;
        assert!(
            off <= tolerance,
            "cycle {k} after the step: measured {measured:.2} N, predicted {lo:.2}…{hi:.2} N (±{tolerance} N)"
        );
    }
    // At least half the cycles were seen (a client waking on the cycle event keeps up on an
    // idle machine; half is the bound on a loaded one).
    assert!(checked >= n / 2, "only {checked} of {n} cycles received");
    // And the response settled where the model says: the last 100 ms within 2 % + 0.6 N.
    let tail: Vec<f64> = samples
        .iter()
        .filter(|(s, _)| s - k0 >= 200 && s - k0 < n as u64)
        .map(|s| s.1)
        .collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!(
        (mean - predicted[n - 1]).abs() <= 0.02 * step + 0.6,
        "settled at {mean:.2} N, predicted {:.2} N",
        predicted[n - 1]
    );
    eprintln!(
        "step {step} N on em: {checked} of {n} cycles received, worst distance from the prediction band {worst:.2} N, settled at {mean:.2} N (predicted {:.2} N)",
        predicted[n - 1]
    );
    drop(client);
    drop(sim);
}

#[test]
fn the_second_claimant_is_refused_and_told_by_whom() {
    let mut sim = SimDaemon::start();
    let mut first = sim.connect();
    let mut second = sim.connect();
    first.claim(em()).unwrap();
    let e = second.claim(em()).unwrap_err();
    assert_eq!(
        e,
        ClientError::Refused {
            result: ControlResult::OwnedByOtherClient,
            actuator: Some(EM as u32),
            owner: Some((first.client_id(), std::process::id())),
            gains: None,
            waiting_for: 0,
        }
    );
    // The CLI says it too, naming the process (this test binary) and its pid.
    let out = sim.sea(&["set", "em", "10", "--for", "1", "--json"]);
    assert_eq!(out.status.code(), Some(4), "{}", describe(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON error on stdout");
    assert_eq!(v["error"]["kind"], "owned_by_other_client", "{v}");
    assert_eq!(v["error"]["owner"]["pid"], std::process::id(), "{v}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("pid {}", std::process::id()))
            && stderr.contains("owned by another client"),
        "{stderr}"
    );
    // The other actuator is free for the second client.
    second.claim(ActuatorMask::single(1).unwrap()).unwrap();
    drop((first, second));
}

#[test]
fn no_daemon_is_a_clear_error() {
    let env = IpcEnv::new();
    match env.try_connect() {
        Err(ConnectError::DaemonAbsent { instance }) => assert_eq!(instance, "sim"),
        Err(e) => panic!("expected DaemonAbsent, got {e}"),
        Ok(_) => panic!("connected to no daemon"),
    }
    let out = env.sea(&["status"]);
    assert_eq!(out.status.code(), Some(3), "{}", describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("not running")
            && stderr.contains("sead --sim")
            && stderr.contains("systemctl start sead"),
        "the error says how to start it: {stderr}"
    );
    let out = env.sea(&["status", "--json"]);
    assert_eq!(out.status.code(), Some(3), "{}", describe(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["kind"], "daemon_absent");
    assert_eq!(v["error"]["instance"], "sim");
}

#[test]
fn a_daemon_killed_and_replaced_under_a_running_client_comes_back_safe() {
    let mut sim = SimDaemon::start();
    let mut client = sim.connect();
    let old_epoch = client.info().daemon_epoch;
    client.claim(em()).unwrap();
    enable_em(&mut client);
    let push = ActuatorSetpoint::force(50.0);
    wait_for(&mut client, Some(push), "em at 50 N", |t| {
        t.actuators[EM].state() == Some(ActuatorState::Enabled)
            && t.actuators[EM].desired_force == 50.0
    });
    sim.kill_hard();
    sim.restart();
    // The client keeps running its loop; it notices the new run through its telemetry (a
    // frame of another epoch) or, if its ports stayed on the dead run's services, through a
    // control request that times out and reconnects.
    let deadline = Instant::now() + PATIENCE;
    let mut quiet_since = Instant::now();
    let noticed = loop {
        assert!(
            Instant::now() < deadline,
            "the client never noticed the restart"
        );
        // Setpoints to the dead run go nowhere; the new run must not apply them either
        // (not claimed there).
        let _ = client.publish(|frame| {
            frame.set(EM, push);
        });
        match client.wait_cycle(Duration::from_millis(100)) {
            Ok(_) => {}
            Err(e) => break e,
        }
        match client.telemetry() {
            Ok(Some(_)) => quiet_since = Instant::now(),
            Ok(None) if quiet_since.elapsed() > Duration::from_millis(500) => {
                // No telemetry for 0.5 s: ask the daemon.
                match client.refresh_info().map(|i| i.daemon_epoch) {
                    Ok(new_epoch) if new_epoch != old_epoch => {
                        break ClientError::DaemonRestarted {
                            old_epoch,
                            new_epoch,
                        };
                    }
                    Ok(_) => quiet_since = Instant::now(),
                    Err(e) => break e,
                }
            }
            Ok(None) => {}
            Err(e) => break e,
        }
    };
    eprintln!("the client noticed the restart as: {noticed:?}");
    assert!(
        matches!(
            noticed,
            ClientError::DaemonRestarted { .. } | ClientError::Timeout
        ),
        "{noticed:?}"
    );
    assert_ne!(
        client.info().daemon_epoch,
        old_epoch,
        "reconnected to the new run"
    );
    assert!(client.claimed().is_empty(), "claims died with the old run");
    // The new run brought the actuators up safe: ready, not enabled, zero force, unowned,
    // even though this client keeps publishing 50 N.
    let t = wait_for(&mut client, Some(push), "a frame of the new run", |t| {
        t.daemon_epoch != old_epoch
    });
    for (i, a) in t.active().iter().enumerate() {
        assert_eq!(
            a.state(),
            Some(ActuatorState::Ready),
            "{}",
            describe_frame(&t)
        );
        assert_eq!(a.desired_force, 0.0, "actuator {i}: {}", describe_frame(&t));
        assert_eq!(a.owner_client_id, 0, "actuator {i}");
    }
    // And the client can claim again.
    client.claim(em()).unwrap();
    client.release(em()).unwrap();
}

#[test]
fn a_killed_client_s_actuator_goes_safe() {
    let mut sim = SimDaemon::start();
    let mut watcher = sim.connect();
    // A client of its own process: `sea set em 20` holds em enabled at 20 N until killed.
    // A late emulated TPDO (no RT priority here) may latch SENSOR_TIMEOUT: `sea set` is then
    // refused (exit 4); clear and retry, bounded.
    let deadline = Instant::now() + PATIENCE;
    let (mut child, held) = loop {
        assert!(Instant::now() < deadline, "`sea set em 20` never held em");
        let clear = sim.sea(&["clear", "em"]);
        assert!(clear.status.success(), "{}", describe(&clear));
        let mut child = sim.sea_command(&["set", "em", "20"]).spawn().unwrap();
        let seen = loop {
            if child.try_wait().unwrap().is_some() {
                break None;
            }
            watcher.wait_cycle(Duration::from_millis(100)).unwrap();
            if let Some(t) = watcher.telemetry().unwrap()
                && common::em_held_at(&t, 20.0)
            {
                break Some(*t);
            }
        };
        if let Some(t) = seen {
            break (child, t);
        }
    };
    let owner = held.actuators[EM].owner_client_id;
    child.kill().unwrap(); // SIGKILL: no release, no disable.
    child.wait().unwrap();
    let t = wait_for(&mut watcher, None, "em safe after its owner died", |t| {
        let a = &t.actuators[EM];
        a.owner_client_id == 0 && a.state() != Some(ActuatorState::Enabled)
    });
    let a = t.actuators[EM];
    assert_ne!(owner, 0);
    assert_eq!(a.desired_force, 0.0, "{}", describe_frame(&t));
    assert!(
        FaultFlags(a.faults).contains(FaultFlags::CLIENT_LOST),
        "CLIENT_LOST latched: {}",
        describe_frame(&t)
    );
    // The hydro actuator was never touched.
    assert_eq!(t.actuators[1].state(), Some(ActuatorState::Ready));
}

/// Issue 13 finding 2 against the real daemon: while the owner holds 100 N on em, a process
/// with ports of its own reads the owner's id from telemetry and the owner's frames from the
/// setpoints service, and sends 600 N under that id (unsigned, tampered copies of the
/// owner's signed frames) and the owner's own applied frames byte for byte. Each of its
/// frames is counted in em's foreign_setpoints (waited for one at a time, so the count is
/// exact), nothing of them is applied, and the owner's stream goes on.
#[test]
fn finding_2_an_adversary_with_the_owner_s_id_moves_nothing() {
    const ATTACKS: u64 = 30;
    let mut sim = SimDaemon::start();
    // Subscribed before the owner publishes: it sees every frame from the first.
    let adversary = Adversary::open(&sim.env().ipc_options(), &sim.env().instance);
    let mut owner = sim.connect();
    owner.claim(em()).unwrap();
    enable_em(&mut owner);
    let hold = ActuatorSetpoint::force(100.0);
    let start = wait_for(&mut owner, Some(hold), "em holding 100 N", |t| {
        let a = &t.actuators[EM];
        a.state() == Some(ActuatorState::Enabled) && a.desired_force == 100.0
    });
    let id = start.actuators[EM].owner_client_id;
    assert_eq!(id, owner.client_id(), "telemetry shows the owner's id");
    let base = start.actuators[EM];
    let mut observed: Vec<SetpointFrame> = Vec::new();
    let mut applied = base.setpoint_sequence;
    let mut peak = f64::NEG_INFINITY;
    let deadline = Instant::now() + PATIENCE;
    for k in 0..ATTACKS {
        observed.extend(adversary.observe());
        let newest = *observed
            .iter()
            .rev()
            .find(|f| f.client_id == id)
            .expect("the adversary reads the owner's frames");
        let attack = match k % 3 {
            // 600 N under the owner's id, unsigned, numbered ahead.
            0 => {
                let mut f = SetpointFrame::new(id);
                f.sequence = newest.sequence + 1;
                f.set(EM, ActuatorSetpoint::force(600.0));
                f
            }
            // The owner's newest frame with 600 N put in, its MAC kept.
            1 => {
                let mut f = newest;
                f.sequence += 1;
                f.actuators[EM].force_ff = 600.0;
                f
            }
            // A frame of the owner the daemon already applied, byte for byte.
            _ => *observed
                .iter()
                .rev()
                .find(|f| f.client_id == id && f.sequence <= applied)
                .expect("an applied owner frame was observed"),
        };
        adversary.publish(attack);
        // The owner keeps publishing every cycle until the daemon has taken the attack.
        loop {
            assert!(
                Instant::now() < deadline,
                "attack {k} never counted; sead log:\n{}",
                sim.log()
            );
            owner
                .publish(|frame| {
                    frame.set(EM, hold);
                })
                .unwrap();
            owner.wait_cycle(Duration::from_millis(100)).unwrap();
            let Some(t) = owner.telemetry().unwrap() else {
                continue;
            };
            let a = t.actuators[EM];
            assert_eq!(
                a.state(),
                Some(ActuatorState::Enabled),
                "{}",
                describe_frame(&t)
            );
            assert_eq!(a.desired_force, 100.0, "attack {k}: {}", describe_frame(&t));
            assert!(
                a.setpoint_sequence >= applied,
                "the owner's stream goes forward: {} after {applied}",
                a.setpoint_sequence
            );
            applied = a.setpoint_sequence;
            assert_eq!(a.rejected_setpoints, base.rejected_setpoints);
            peak = peak.max(a.measured_force);
            let foreign = a.foreign_setpoints - base.foreign_setpoints;
            assert!(
                foreign <= k + 1,
                "more foreign frames ({foreign}) than attacks"
            );
            if foreign == k + 1 {
                break;
            }
        }
    }
    // The owner's frames went on applying (its newest, seen by the adversary too, is the one
    // applied once the owner stops for a moment), and none was counted foreign.
    observed.extend(adversary.observe());
    let owners_last = observed.iter().rev().find(|f| f.client_id == id).unwrap();
    let t = wait_for(&mut owner, None, "the owner's last frame applied", |t| {
        t.actuators[EM].setpoint_sequence == owners_last.sequence
    });
    let a = t.actuators[EM];
    assert_eq!(a.foreign_setpoints - base.foreign_setpoints, ATTACKS);
    assert!(
        a.setpoint_sequence >= base.setpoint_sequence + ATTACKS,
        "at least one owner frame per attack: {} from {}",
        a.setpoint_sequence,
        base.setpoint_sequence
    );
    // Bounds: 600 N was never commanded, so the force stays far from it; 150 N leaves room
    // for any overshoot of the 0 → 100 N step, 10 N around 100 N for the loop's ripple on
    // the emulated drive (the model test above: 3 % + 0.6 N of a step).
    assert!(
        peak < 150.0 && (a.measured_force - 100.0).abs() < 10.0,
        "peak {peak:.1} N, now {:.1} N",
        a.measured_force
    );
    eprintln!(
        "{ATTACKS} attacks, all counted foreign; owner frames {}..{} applied; peak {peak:.1} N",
        base.setpoint_sequence, a.setpoint_sequence
    );
    drop(adversary);
    drop(owner);
    drop(sim);
}
