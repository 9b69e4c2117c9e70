//! Issue 13 finding 1, the drive's side: an emulated drive protects itself when its master
//! goes quiet. The master configures the heartbeat consumer (0x1016:01), the abort connection
//! option (0x6007) and RPDO1's deadline (0x1400:05) as sead does at bring-up; then it falls
//! silent — no heartbeat, no SYNC — and the drive's own clock (a manual one here, advanced
//! by the test; the monotonic one in the last test) runs its watchdogs.

mod common;

use std::time::{Duration, Instant};

use common::{PDO_SENSOR, Rig, abort, emcys, frame, ok, robot, value};
use sea_bus::CanBus;
use sea_protocol::cia402::DriveState;
use sea_protocol::emcy;
use sea_protocol::frame::Frame;
use sea_protocol::nmt::NmtCommandSpecifier as Nmt;
use sea_protocol::reference_node::DriveKind;
use sea_protocol::sdo::SdoData;
use sea_sim::{DriveClock, Options, Pacing};

const EM: DriveKind = DriveKind::EmTorque;
/// The master's node id (sead's default would do as well: any id but the drives').
const MASTER: u8 = 127;
/// The consumer time the tests configure, ms.
const CONSUMER_MS: u32 = 100;
/// One tick of the drive clock, s: the resolution the tests observe the expiry with.
const TICK: f64 = 1e-3;
/// The command the drive holds when the master goes quiet, N.
const HELD: f64 = 100.0;

/// A rig whose drives run their watchdogs on a clock the test moves.
fn manual_rig() -> Rig {
    let mut options = Options::new(Pacing::Lockstep);
    options.drive_clock = DriveClock::Manual;
    Rig::new(&robot(false, PDO_SENSOR), options)
}

/// Node `from`'s heartbeat, operational (what sead sends as the master).
fn heartbeat(from: u8) -> Frame {
    frame(0x700 + u16::from(from), &[0x05])
}

/// sead's bring-up writes for node 1 (0x1016:01, 0x6007; then mode and start in
/// `bring_up`), the drive then enabled and holding `HELD` N.
fn configured(option: i16) -> Rig {
    let mut rig = manual_rig();
    rig.boot();
    let entry = (u32::from(MASTER) << 16) | CONSUMER_MS;
    assert_eq!(rig.write(1, 0x1016, 1, SdoData::u32(entry)), ok(0x1016, 1));
    assert_eq!(rig.write(1, 0x6007, 0, SdoData::i16(option)), ok(0x6007, 0));
    rig.bring_up(1, EM);
    rig.cycle(1, EM, 0x0F, HELD);
    rig.cycle(1, EM, 0x0F, HELD);
    assert_eq!(snapshot(&rig).applied_command, HELD);
    rig
}

fn snapshot(rig: &Rig) -> sea_sim::NodeSnapshot {
    rig.emulator.node(1).unwrap().snapshot()
}

/// Moves the drive clock on by `ticks` ticks, polling at each; returns the frames of each.
fn silence(rig: &mut Rig, ticks: usize) -> Vec<Vec<Frame>> {
    (0..ticks)
        .map(|_| {
            rig.emulator.advance_drive_clock(TICK).unwrap();
            rig.poll()
        })
        .collect()
}

/// The ticks (1-based: drive time in ms since the start of the silence) at which node 1
/// sent EMCY `code`.
fn emcy_ticks(per_tick: &[Vec<Frame>], code: u16) -> Vec<usize> {
    per_tick
        .iter()
        .enumerate()
        .filter(|(_, f)| emcys(f, 1).iter().any(|e| e.error_code == code))
        .map(|(i, _)| i + 1)
        .collect()
}

#[test]
fn finding_1_a_silent_master_faults_the_drive_within_its_consumer_time() {
    // 0x6007 = 1 (fault signal), sead's choice.
    let mut rig = configured(1);
    assert!(rig.exchange(heartbeat(MASTER)).is_empty(), "not answered");
    let per_tick = silence(&mut rig, 150);
    // Expired strictly after 100 ms without a heartbeat: at the first tick past it.
    assert_eq!(emcy_ticks(&per_tick, emcy::HEARTBEAT_ERROR), vec![101]);
    let e = emcys(&per_tick[100], 1)[0];
    assert_eq!(e.error_register.raw(), 0x11, "generic + communication");
    let s = snapshot(&rig);
    assert_eq!(s.drive_state, DriveState::Fault);
    assert_eq!(
        s.statusword & 0x004F,
        0x0008,
        "the statusword's fault state"
    );
    assert_eq!(s.applied_command, 0.0, "the command is zero");
    assert_eq!(s.error_code, emcy::HEARTBEAT_ERROR);
    assert_eq!(value(rig.read(1, 0x603F, 0)), 0x8130);
    // One EMCY per loss, and the other drives (no consumer configured) are untouched.
    assert_eq!(rig.emulator.node(1).unwrap().counters().emcys, 1);
    assert!(
        per_tick
            .iter()
            .flatten()
            .all(|f| emcys(&[*f], 2).is_empty())
    );
}

#[test]
fn finding_1_each_abort_connection_option_reacts_as_cia_402_says() {
    for (option, reaction, command) in [
        (0, DriveState::OperationEnabled, HELD),
        (1, DriveState::Fault, 0.0),
        (2, DriveState::SwitchOnDisabled, 0.0),
        (3, DriveState::QuickStopActive, 0.0),
    ] {
        let mut rig = configured(option);
        rig.exchange(heartbeat(MASTER));
        let per_tick = silence(&mut rig, 101);
        assert_eq!(
            emcy_ticks(&per_tick, emcy::HEARTBEAT_ERROR),
            vec![101],
            "0x6007 = {option}: the EMCY whatever the option"
        );
        let s = snapshot(&rig);
        assert_eq!(
            (s.drive_state, s.applied_command),
            (reaction, command),
            "0x6007 = {option}"
        );
        // The master's last controlword (enable operation, repeated by later SYNCs) does not
        // undo the reaction.
        rig.sync();
        assert_eq!(snapshot(&rig).drive_state, reaction, "0x6007 = {option}");
    }
}

#[test]
fn finding_1_no_reaction_while_the_heartbeats_keep_coming() {
    let mut rig = configured(1);
    // Every 99 ms for 2 s: never more than the consumer time apart.
    let mut sent = Vec::new();
    for k in 0..2000 {
        if k % 99 == 0 {
            sent.extend(rig.exchange(heartbeat(MASTER)));
        }
        sent.extend(silence(&mut rig, 1).concat());
    }
    assert!(emcys(&sent, 1).is_empty(), "{:?}", emcys(&sent, 1));
    assert_eq!(snapshot(&rig).drive_state, DriveState::OperationEnabled);
    assert_eq!(snapshot(&rig).applied_command, HELD);
    // And the first gap longer than that is caught.
    let per_tick = silence(&mut rig, 100);
    assert_eq!(emcy_ticks(&per_tick, emcy::HEARTBEAT_ERROR).len(), 1);
}

#[test]
fn finding_1_monitoring_starts_at_the_first_heartbeat() {
    let mut rig = configured(1);
    // Configured, but the master has not beaten yet: 10 s of silence is not a loss.
    let before = silence(&mut rig, 10_000);
    assert!(before.iter().all(|f| emcys(f, 1).is_empty()));
    assert_eq!(snapshot(&rig).drive_state, DriveState::OperationEnabled);
    rig.exchange(heartbeat(MASTER));
    let after = silence(&mut rig, 101);
    assert_eq!(emcy_ticks(&after, emcy::HEARTBEAT_ERROR), vec![101]);
}

#[test]
fn finding_1_only_the_configured_master_feeds_the_watchdog() {
    let mut rig = configured(1);
    // Heartbeats from another node, and a malformed one on the master's COB-ID (2 bytes),
    // neither start the monitor...
    for _ in 0..300 {
        rig.exchange(heartbeat(MASTER - 1));
        rig.exchange(frame(0x700 + u16::from(MASTER), &[0x05, 0x00]));
        silence(&mut rig, 1);
    }
    assert_eq!(snapshot(&rig).drive_state, DriveState::OperationEnabled);
    // ...nor keep a started one alive.
    rig.exchange(heartbeat(MASTER));
    let mut per_tick = Vec::new();
    for _ in 0..101 {
        let mut frames = rig.exchange(heartbeat(MASTER - 1));
        frames.extend(rig.exchange(heartbeat(3)));
        frames.extend(silence(&mut rig, 1).concat());
        per_tick.push(frames);
    }
    assert_eq!(emcy_ticks(&per_tick, emcy::HEARTBEAT_ERROR), vec![101]);
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
}

#[test]
fn finding_1_a_fault_reset_waits_for_the_master_to_come_back() {
    let mut rig = configured(1);
    rig.exchange(heartbeat(MASTER));
    silence(&mut rig, 101);
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
    // The master's RT path talks again (RPDO with a fault reset edge, SYNC) but its heartbeat
    // is still missing: refused.
    rig.cycle(1, EM, 0x00, 0.0);
    let frames = rig.cycle(1, EM, 0x80, 0.0);
    assert!(emcys(&frames, 1).is_empty(), "no error reset");
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
    // Its heartbeat is back: the same reset is accepted (EMCY 0x0000, switch on disabled),
    // and the drive can be enabled again.
    rig.exchange(heartbeat(MASTER));
    rig.cycle(1, EM, 0x00, 0.0);
    let frames = rig.cycle(1, EM, 0x80, 0.0);
    assert_eq!(emcys(&frames, 1)[0].error_code, 0x0000, "error reset");
    assert_eq!(snapshot(&rig).drive_state, DriveState::SwitchOnDisabled);
    assert_eq!(snapshot(&rig).error_code, 0);
    for cw in [0x06, 0x07, 0x0F] {
        rig.cycle(1, EM, cw, 0.0);
    }
    assert_eq!(snapshot(&rig).drive_state, DriveState::OperationEnabled);
    // Monitoring goes on from the heartbeat that came back.
    let per_tick = silence(&mut rig, 101);
    assert_eq!(emcy_ticks(&per_tick, emcy::HEARTBEAT_ERROR), vec![101]);
}

#[test]
fn finding_1_the_rpdo_deadline_is_monitored_once_operational() {
    let mut rig = manual_rig();
    rig.boot();
    assert_eq!(rig.write(1, 0x1400, 5, SdoData::u16(20)), ok(0x1400, 5));
    assert_eq!(value(rig.read(1, 0x1400, 0)), 5, "highest subindex");
    // Pre-operational, no RPDO: not monitored.
    assert!(
        silence(&mut rig, 100)
            .iter()
            .all(|f| emcys(f, 1).is_empty())
    );
    rig.bring_up(1, EM);
    // RPDO1 every 20 ms (the timer's length, not longer): no reaction.
    let mut sent = Vec::new();
    for k in 0..200 {
        if k % 20 == 0 {
            let rpdo = rig.rpdo(1, EM, 0x0F, HELD);
            sent.extend(rig.exchange(rpdo));
            sent.extend(rig.sync());
        } else {
            sent.extend(rig.sync());
        }
        sent.extend(silence(&mut rig, 1).concat());
    }
    assert!(emcys(&sent, 1).is_empty(), "{:?}", emcys(&sent, 1));
    assert_eq!(snapshot(&rig).applied_command, HELD);
    // SYNCs go on but RPDO1 stops: EMCY 0x8250 and the default reaction (0x6007 = 1).
    let f = rig.rpdo(1, EM, 0x0F, HELD);
    rig.exchange(f);
    let mut per_tick = Vec::new();
    for _ in 0..30 {
        let mut frames = silence(&mut rig, 1).concat();
        frames.extend(rig.sync());
        per_tick.push(frames);
    }
    assert_eq!(emcy_ticks(&per_tick, emcy::RPDO_TIMEOUT), vec![21]);
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
    assert_eq!(snapshot(&rig).applied_command, 0.0);
    // The RPDO carrying the fault reset is the cause's end: accepted.
    let frames = rig.cycle(1, EM, 0x80, 0.0);
    assert_eq!(emcys(&frames, 1)[0].error_code, 0x0000);
    assert_eq!(snapshot(&rig).drive_state, DriveState::SwitchOnDisabled);
    // Leaving operational stops the monitor.
    rig.nmt(Nmt::EnterPreOperational, 1);
    assert!(
        silence(&mut rig, 100)
            .iter()
            .all(|f| emcys(f, 1).is_empty())
    );
}

#[test]
fn finding_1_nmt_resets_clear_the_master_loss_objects() {
    let mut rig = configured(3);
    assert_eq!(rig.write(1, 0x1400, 5, SdoData::u16(50)), ok(0x1400, 5));
    rig.exchange(heartbeat(MASTER));
    // Reset communication: 0x1016 and 0x1400 back to their defaults, 0x6007 kept (an
    // application object); no more monitoring, although the master is silent from here.
    assert_eq!(
        rig.nmt(Nmt::ResetCommunication, 1),
        vec![frame(0x701, &[0x00])]
    );
    assert_eq!(value(rig.read(1, 0x1016, 1)), 0);
    assert_eq!(value(rig.read(1, 0x1400, 5)), 0);
    assert_eq!(value(rig.read(1, 0x6007, 0)), 3);
    assert!(
        silence(&mut rig, 1000)
            .iter()
            .all(|f| emcys(f, 1).is_empty())
    );
    // Reset node: 0x6007 back to 1 (fault signal) too.
    rig.nmt(Nmt::ResetNode, 1);
    assert_eq!(value(rig.read(1, 0x6007, 0)), 1);
    assert_eq!(value(rig.read(1, 0x1016, 0)), 1, "one consumer entry");
}

#[test]
fn finding_1_bad_master_loss_settings_are_refused() {
    let mut rig = manual_rig();
    rig.boot();
    use sea_protocol::sdo::SdoAbortCode as A;
    for (index, sub, data, code) in [
        (0x6007, 0, SdoData::i16(4), A::InvalidValue),
        (0x6007, 0, SdoData::i16(-1), A::InvalidValue),
        // Bits 24–31 of a consumer entry are reserved.
        (0x1016, 1, SdoData::u32(0x0100_0064), A::InvalidValue),
        (0x1016, 1, SdoData::u16(100), A::LengthTooLow),
        (0x1016, 2, SdoData::u32(0), A::SubindexDoesNotExist),
        (0x1400, 3, SdoData::u16(0), A::SubindexDoesNotExist),
        (0x1016, 0, SdoData::u8(2), A::ReadOnly),
    ] {
        assert_eq!(
            rig.write(1, index, sub, data),
            abort(index, sub, code),
            "{index:04X}:{sub:02X} = {data:?}"
        );
    }
    // The monotonic clock is not moved by hand.
    let mut monotonic = Rig::lockstep(&robot(false, PDO_SENSOR));
    let e = monotonic.emulator.advance_drive_clock(1.0).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("drive clock: it is the monotonic"),
        "{e}"
    );
    let e = rig.emulator.advance_drive_clock(-1.0).unwrap_err();
    assert!(e.to_string().contains("forward only"), "{e}");
}

/// Runs the emulator by itself (no frame, no SYNC arrives) until node 1 sends EMCY 0x8130;
/// how long after `sent` that was. Bound on the wait: on a loaded 2-core machine a wake can
/// be late by far more than the consumer times of these tests; two seconds are the failure,
/// not the expected time.
fn heartbeat_error_after(rig: &mut Rig, sent: Instant) -> Option<Duration> {
    let give_up = sent + Duration::from_secs(2);
    while Instant::now() < give_up {
        rig.emulator
            .run_until(Instant::now() + Duration::from_millis(50))
            .unwrap();
        while let Ok(f) = rig.master.try_recv() {
            if emcys(&[f], 1)
                .iter()
                .any(|e| e.error_code == emcy::HEARTBEAT_ERROR)
            {
                return Some(sent.elapsed());
            }
        }
    }
    None
}

#[test]
fn finding_1_the_monotonic_clock_expires_without_sync_in_lockstep() {
    // The sea-sim process's clock: lockstep pacing, yet the watchdog runs on wall time, and
    // the emulator wakes for it by itself (no frame, no SYNC arrives).
    let mut rig = Rig::lockstep(&robot(false, PDO_SENSOR));
    rig.boot();
    let consumer = Duration::from_millis(20);
    let entry = (u32::from(MASTER) << 16) | consumer.as_millis() as u32;
    rig.write(1, 0x1016, 1, SdoData::u32(entry));
    rig.bring_up(1, EM);
    rig.master.send(&heartbeat(MASTER)).unwrap();
    let after =
        heartbeat_error_after(&mut rig, Instant::now()).expect("EMCY 0x8130 without any SYNC");
    assert!(after >= consumer, "not before the consumer time: {after:?}");
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
    assert_eq!(
        rig.emulator.counters().syncs,
        3,
        "the bring-up's SYNCs only"
    );
}

/// A lockstep master slower than real time: SYNC every `wall_per_cycle` of wall time, its
/// heartbeat every `cycles_per_heartbeat` SYNCs (on its own, lockstep, time base), for
/// `beats` heartbeats, with RPDO1 holding the drive enabled; the frames node 1 sent.
fn slow_master(
    rig: &mut Rig,
    wall_per_cycle: Duration,
    cycles_per_heartbeat: usize,
    beats: usize,
) -> Vec<Frame> {
    let mut sent = Vec::new();
    for k in 0..cycles_per_heartbeat * beats {
        if k % cycles_per_heartbeat == 0 {
            sent.extend(rig.exchange(heartbeat(MASTER)));
        }
        std::thread::sleep(wall_per_cycle);
        let rpdo = rig.rpdo(1, EM, 0x0F, HELD);
        sent.extend(rig.exchange(rpdo));
        sent.extend(rig.sync());
    }
    sent
}

#[test]
fn lockstep_drive_clock_keeps_a_master_slower_than_real_time() {
    // sead in lockstep produces its heartbeat every consumer time / 4 of lockstep time; on a
    // loaded machine its cycles take several times T of wall time, and a drive watching
    // the heartbeat on wall time alone lost a master that was only slow (every drive of
    // the attack suite in the TCG guest faulted with EMCY 0x8130). The master here: 200 ms
    // consumer time, a heartbeat every 50 SYNCs (50 ms of lockstep time), a SYNC every
    // 5 ms of wall time (250 ms between heartbeats on the wall clock).
    let consumer = Duration::from_millis(200);
    let start = |clock: DriveClock| {
        let mut options = Options::new(Pacing::Lockstep);
        options.drive_clock = clock;
        let mut rig = Rig::new(&robot(false, PDO_SENSOR), options);
        rig.boot();
        let entry = (u32::from(MASTER) << 16) | consumer.as_millis() as u32;
        assert_eq!(rig.write(1, 0x1016, 1, SdoData::u32(entry)), ok(0x1016, 1));
        assert_eq!(rig.write(1, 0x6007, 0, SdoData::i16(1)), ok(0x6007, 0));
        rig.bring_up(1, EM);
        rig
    };
    let lost = |frames: &[Frame]| {
        emcys(frames, 1)
            .iter()
            .any(|e| e.error_code == emcy::HEARTBEAT_ERROR)
    };
    // The stimulus is real: on the wall clock the same master is lost.
    let mut wall = start(DriveClock::Monotonic);
    let frames = slow_master(&mut wall, Duration::from_millis(5), 50, 3);
    assert!(lost(&frames), "the wall clock loses the slow master");
    // On the lockstep clock it is kept: no EMCY, the drive holds its command.
    let mut rig = start(DriveClock::Lockstep);
    let frames = slow_master(&mut rig, Duration::from_millis(5), 50, 3);
    assert!(!lost(&frames), "a slow master is not a lost one");
    let s = snapshot(&rig);
    assert_eq!(
        (s.drive_state, s.applied_command),
        (DriveState::OperationEnabled, HELD)
    );
    // Silenced (no SYNC, no heartbeat after a last one), the lockstep clock runs on wall
    // time and the drive faults by itself after the consumer time.
    rig.exchange(heartbeat(MASTER));
    let after = heartbeat_error_after(&mut rig, Instant::now())
        .expect("EMCY 0x8130 once the master is silent");
    assert!(after >= consumer, "not before the consumer time: {after:?}");
    assert_eq!(snapshot(&rig).drive_state, DriveState::Fault);
}

#[test]
fn a_drive_whose_bus_is_down_still_runs_its_watchdogs() {
    // `ip link set can0 down` under a running emulator (the attack suite's bus down/up):
    // the emulator's receive and send fail, and it must ride that out as drives on a cut bus
    // do: their timers run (the master is lost, the power stage goes off), what they send
    // is lost; when the bus is back they answer again, in the state they reacted into.
    let mut rig = configured(1);
    rig.exchange(heartbeat(MASTER));
    let link = rig.emulator.bus().fault_injector();
    link.set_interface_up(false);
    rig.emulator.advance_drive_clock(0.150).unwrap();
    assert_eq!(
        rig.emulator.poll(),
        Err(sea_bus::BusError::InterfaceDown),
        "the poll says the bus is down"
    );
    let s = snapshot(&rig);
    assert_eq!(
        (s.drive_state, s.applied_command, s.error_code),
        (DriveState::Fault, 0.0, emcy::HEARTBEAT_ERROR),
        "the watchdog ran while the bus was down"
    );
    assert!(
        rig.master.try_recv().is_err(),
        "nothing got through, the EMCY neither"
    );
    link.set_interface_up(true);
    let fb = rig
        .sync_feedback(1, EM)
        .expect("a TPDO once the bus is back");
    assert_eq!(fb.statusword.state(), Ok(DriveState::Fault));
}
