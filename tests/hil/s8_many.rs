//! Scenario 8: many actuators — 12 on 4 buses at 1 kHz (three EM prototypes on each of the
//! three classic buses, three hydro-elastic prototypes on the CAN FD bus), each bus's drives
//! a `sea-sim` process of its own, one `sead`, one client commanding all twelve. The
//! daemon's bus budget (DESIGN.md §3) admits 3 nodes per classic 1 Mbit/s bus at 1 kHz with
//! a 0.5 ms sync window (a 4th does not fit); the FD bus carries its three with room.
//!
//! One node's sensor frames stop (`sea-sim --fault kind=drop-tpdo` on node 2 of bus 1):
//! it must fault (SENSOR_TIMEOUT) within the configured `sensor_missing_cycles` and alone —
//! the other eleven stay Enabled, unfaulted, and keep tracking their setpoints.

use sea_hil::results::Results;
use sea_hil::rig::{Rig, SimSpec, claim_and_enable, drive};
use sea_hil::robot::{self, BusDef};
use sea_hil::{ALL_VCAN, exclusive_vcan};
use sea_plot::{Marker, Series, TimePlot};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sea_protocol::shm::telemetry::{ActuatorState, FaultFlags, TelemetryFrame};

/// When the faulted node's TPDOs stop, s of emulator time (lockstep: SYNC count × T, the
/// daemon's cycle index × T). Late enough for bring-up and enabling; checked below.
const FAULT_AT_S: f64 = 6.0;
/// The faulted actuator: bus 1 (vcan1), node 2 → index 3·1 + 1.
const FAULTED: usize = 4;
/// `timeouts.sensor_missing_cycles` of the robot file (robot::TIMEOUTS).
const MISSING_CYCLES: u64 = 3;

/// Actuator i's setpoint: a distinct force, so a crossed wire would show.
fn force(i: usize) -> f64 {
    50.0 + 20.0 * i as f64
}

#[test]
#[ignore = "needs SocketCAN vcan: tests/run runs it in the VM"]
fn vcan_s8_twelve_actuators_on_four_buses_one_faults_alone() {
    let _vcan = exclusive_vcan();
    let buses: Vec<BusDef> = ALL_VCAN
        .iter()
        .enumerate()
        .map(|(b, (ifname, fd))| BusDef::new(&format!("bus{b}"), ifname, *fd))
        .collect();
    let mut text = robot::header("hil-s8", 1000.0, &buses);
    for (b, bus) in buses.iter().enumerate() {
        for n in 1..=3u8 {
            let name = format!("a{b}{n}");
            text += &if bus.fd {
                robot::hydro(
                    &name,
                    &bus.name,
                    n,
                    robot::HYDRO_PI,
                    "kind = \"fixed\"",
                    1.2903e-4,
                    "",
                )
            } else {
                robot::em(&name, &bus.name, n, robot::EM_PD, "kind = \"fixed\"", "")
            };
        }
    }
    let sims: Vec<SimSpec> = buses
        .iter()
        .enumerate()
        .map(|(b, bus)| SimSpec {
            bus: bus.name.clone(),
            faults: if b == 1 {
                vec![format!("node=2,at={FAULT_AT_S}s,kind=drop-tpdo,for=2s")]
            } else {
                vec![]
            },
        })
        .collect();
    let mut rig = Rig::start("s8_many", &text, &sims);
    let mut client = rig.client();
    let ready = rig.wait_ready(&mut client);
    let period = rig.config().rt().period_s;
    let fault_cycle = (FAULT_AT_S / period).round() as u64;
    let mask = ActuatorMask::first(12);
    claim_and_enable(&mut client, mask);
    let setpoints = |_: u64, _: &TelemetryFrame| {
        Some(
            (0..12)
                .map(|i| (i, ActuatorSetpoint::force(force(i))))
                .collect::<Vec<_>>(),
        )
    };
    let first = drive(&mut client, 0, setpoints);
    let start = first[0].cycle;
    assert!(
        start + 300 < fault_cycle,
        "bring-up and enabling took until cycle {start} (Ready at {ready}): too late for the \
         fault at cycle {fault_cycle}; raise FAULT_AT_S"
    );
    let samples = drive(&mut client, fault_cycle + 500 - start, setpoints);
    drop(client);
    let stopped = rig.stop();
    assert!(
        !stopped.sead_output.contains("does not fit"),
        "sead refused the bus budget: {}",
        stopped.sead_output
    );

    let mut results = Results::new("s8_many");
    // The faulted node: last frame seen unfaulted, first frame seen faulted.
    let mut last_ok = None;
    let mut first_fault = None;
    for s in &samples {
        let a = &s.actuators[FAULTED];
        match a.state() {
            Some(ActuatorState::Fault) => {
                if first_fault.is_none() {
                    first_fault = Some((s.cycle, a.faults));
                }
            }
            Some(ActuatorState::Enabled) if first_fault.is_none() => last_ok = Some(s.cycle),
            other => panic!("faulted node in {other:?} at cycle {}", s.cycle),
        }
    }
    let (fault_seen, faults) = first_fault.expect("the node whose TPDOs stopped faulted");
    let last_ok = last_ok.expect("it was Enabled before");
    assert!(
        FaultFlags(faults).contains(FaultFlags::SENSOR_TIMEOUT),
        "SENSOR_TIMEOUT latched: {faults:#x}"
    );
    // Cycles from the first missing TPDO to the fault: the latch lies in (last_ok,
    // fault_seen]; the measured value is its upper bound.
    let unseen = fault_seen - last_ok - 1;
    eprintln!(
        "s8: TPDOs of node 2 on vcan1 stop at cycle {fault_cycle}; last Enabled frame {last_ok}, \
         first Fault frame {fault_seen} (faults {faults:#x}); {} frames received over {} cycles",
        samples.len(),
        samples.last().map_or(0, |s| s.cycle - start)
    );
    // Not before its sensor frames had been missing MISSING_CYCLES cycles: a frame showing
    // the fault earlier than that (with the 1-cycle SYNC-count alignment) is an early latch.
    // (A guest run: TPDOs stop at SYNC 6000, last Enabled frame 6002, first Fault 6003.)
    assert!(
        fault_seen + 1 >= fault_cycle + MISSING_CYCLES,
        "faulted before its sensor frames had been missing {MISSING_CYCLES} cycles"
    );
    results.check(
        "DESIGN §5 supervisor",
        "cycles from the first missing TPDO to the fault (upper bound)",
        "—",
        MISSING_CYCLES as f64,
        (fault_seen - fault_cycle) as f64,
        // One cycle for where the emulator's SYNC count sits against the daemon's cycle
        // index, plus the cycles the client did not see between the last frame without the
        // fault and the first with it (the latch is somewhere in between).
        1.0 + unseen as f64,
        "1 cycle (SYNC count vs cycle index) + the frames the client missed around the latch",
    );
    // The other eleven: never faulted, Enabled in every frame, tracking once settled.
    let mut worst = 0.0f64;
    let mut worst_at = (0, 0);
    for s in &samples {
        for i in (0..12).filter(|&i| i != FAULTED) {
            let a = &s.actuators[i];
            assert_eq!(
                a.state(),
                Some(ActuatorState::Enabled),
                "actuator {i} at cycle {} (faults {:#x})",
                s.cycle,
                a.faults
            );
            if s.cycle >= start + 300 {
                let e = ((a.measured_force - force(i)) / force(i)).abs();
                if e > worst {
                    worst = e;
                    worst_at = (i, s.cycle);
                }
            }
        }
    }
    eprintln!(
        "s8: the other 11: worst relative tracking error {:.4} (actuator {}, cycle {})",
        worst, worst_at.0, worst_at.1
    );
    results.check(
        "DESIGN §7 (many actuators)",
        "11 healthy actuators: worst |F_l − F_d|/F_d after settling",
        "—",
        0.0,
        worst,
        // 3 %: each loop is settled 0.3 s after its step (PD ζ_c = 1 at 30 Hz; PI zero at
        // 8 Hz); what is left is sensor quantisation (0.14 N at 50 N is 0.3 %).
        0.03,
        "3 %: settled loops, 0.5 µm sensor quanta; a cross-talk of the fault would exceed it",
    );
    let plot = TimePlot {
        title: "12 actuators on 4 buses: node 2 of bus 1 loses its TPDOs".into(),
        y_label: "F_l (N)".into(),
        series: (0..12)
            .map(|i| {
                Series::markers(
                    format!("a{}{}", i / 3, i % 3 + 1),
                    samples
                        .iter()
                        .filter(|s| s.cycle + 200 >= fault_cycle)
                        .map(|s| ((s.cycle as f64) * period, s.actuators[i].measured_force))
                        .collect(),
                )
            })
            .collect(),
        markers: vec![Marker::new(FAULT_AT_S, "TPDOs stop")],
        ..TimePlot::default()
    };
    results.time_plot("forces", &plot);
    results.csv(
        "trace",
        &[
            "cycle",
            "actuator",
            "state",
            "faults",
            "desired_n",
            "measured_n",
        ],
        samples.iter().flat_map(|s| {
            (0..12).map(move |i| {
                let a = &s.actuators[i];
                vec![
                    s.cycle as f64,
                    i as f64,
                    f64::from(a.state),
                    f64::from(a.faults),
                    a.desired_force,
                    a.measured_force,
                ]
            })
        }),
    );
    results.finish();
}
