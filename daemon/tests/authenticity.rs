//! Issue 13 finding 2 at the RT loop, in-process and lockstep: only frames of the claim
//! holder (the owner's id, a MAC under its claim key, a sequence above every one accepted)
//! reach the force loop; everything else for an owned actuator is counted in
//! `foreign_setpoints` and changes nothing the owner sees.

mod common;

use common::{CLIENT, CLIENT_KEY, Harness};
use sea_protocol::shm::auth::{ClaimKey, Signed};
use sea_protocol::shm::setpoint::{ActuatorSetpoint, SetpointFrame};
use sea_protocol::shm::telemetry::ActuatorState;

const EM: usize = 0;

/// The owner's frame number `sequence`: 100 N on em, signed with its key.
fn owners(sequence: u64) -> SetpointFrame {
    let mut f = SetpointFrame::new(CLIENT);
    f.sequence = sequence;
    f.timestamp_ns = sequence * 1_000_000;
    f.set(EM, ActuatorSetpoint::force(100.0));
    f.sign(&CLIENT_KEY);
    f
}

/// What an adversary that reads the telemetry (the owner's id) and the `setpoints` service
/// (the owner's frames) sends in cycle `k`, given the owner's frames so far.
fn adversary(k: usize, seen: &[SetpointFrame]) -> SetpointFrame {
    let newest = seen.last().copied().unwrap_or_else(|| owners(1));
    match k % 6 {
        // 600 N under the owner's id, unsigned, numbered ahead of the owner.
        0 => {
            let mut f = SetpointFrame::new(CLIENT);
            f.sequence = newest.sequence + 1;
            f.set(EM, ActuatorSetpoint::force(600.0));
            f
        }
        // The owner's newest frame with 600 N put in, MAC left as it was.
        1 => {
            let mut f = newest;
            f.sequence += 1;
            f.actuators[EM].force_ff = 600.0;
            f
        }
        // 600 N signed with a key of its own, numbered as far ahead as it goes (if it were
        // accepted, no later owner frame would be).
        2 => {
            let mut f = SetpointFrame::new(CLIENT);
            f.sequence = u64::MAX;
            f.set(EM, ActuatorSetpoint::force(600.0));
            f.sign(&ClaimKey::from_words(1, 2));
            f
        }
        // The owner's frames replayed byte for byte: the newest (already applied), and an
        // older one.
        3 => newest,
        4 => seen
            .get(seen.len().saturating_sub(5))
            .copied()
            .unwrap_or(newest),
        // Its own claim-less id: 600 N for an actuator it does not own.
        _ => {
            let mut f = SetpointFrame::new(CLIENT ^ 0xff);
            f.sequence = newest.sequence + 1;
            f.set(EM, ActuatorSetpoint::force(600.0));
            f.sign(&CLIENT_KEY);
            f
        }
    }
}

#[test]
fn finding_2_forged_and_replayed_frames_never_reach_the_force_loop() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(EM);
    let before = h.tele(EM);
    assert_eq!(before.owner_client_id, CLIENT);
    let mut seen: Vec<SetpointFrame> = Vec::new();
    let mut sent_by_adversary = 0u64;
    let mut max_measured = f64::NEG_INFINITY;
    // Owner frames from 1000 (above the harness's enable frames).
    for k in 0..600usize {
        let frame = owners(1000 + k as u64);
        // The adversary sends before and after the owner's frame in the same cycle, from
        // the second cycle on (it can only copy what the owner already published).
        if k > 0 {
            h.send_frame(adversary(k, &seen));
            sent_by_adversary += 1;
        }
        h.send_frame(frame);
        seen.push(frame);
        if k > 0 {
            h.send_frame(adversary(k + 3, &seen));
            sent_by_adversary += 1;
        }
        h.cycle();
        let t = h.tele(EM);
        assert_eq!(
            t.state(),
            Some(ActuatorState::Enabled),
            "cycle {k}: faults {:#x}",
            t.faults
        );
        assert_eq!(t.desired_force, 100.0, "cycle {k}: the owner's force");
        assert_eq!(
            t.setpoint_sequence, frame.sequence,
            "cycle {k}: every owner frame applied, in its cycle"
        );
        assert_eq!(
            t.foreign_setpoints - before.foreign_setpoints,
            sent_by_adversary,
            "cycle {k}: exactly the adversary's frames are foreign"
        );
        assert_eq!(
            t.rejected_setpoints, before.rejected_setpoints,
            "cycle {k}: no frame rejected as malformed"
        );
        assert_eq!(t.owner_client_id, CLIENT);
        max_measured = max_measured.max(t.measured_force);
    }
    // The loop tracked 100 N: it never pulled towards 600 N. Bound: the 100 N step of the
    // sim robot's critically damped force loop does not overshoot by more than a few
    // newtons (its rt tests); 150 N is far from 600 N either way.
    let settled = h.tele(EM).measured_force;
    assert!(
        (settled - 100.0).abs() < 5.0,
        "settled at {settled:.1} N (100 N within 5 N: sensor quantisation and the loop's residual)"
    );
    assert!(max_measured < 150.0, "peak {max_measured:.1} N");
    eprintln!(
        "{sent_by_adversary} adversary frames, all counted foreign; 600 owner frames all applied; peak {max_measured:.1} N, settled {settled:.1} N"
    );
}
