//! What one SYNC costs the emulator on a bus of three drives (EM, velocity source, valve),
//! all operational and commanded: three RPDOs in, physics (one sea-model period of 20 RK4
//! sub-steps per plant), state machines, sensors, three TPDOs out — against the bare
//! `Simulator::step` of the same three plants. Prints ns; `cargo bench -p sea-sim`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use common::{PDO_SENSOR, Rig, robot};
use sea_bus::CanBus;
use sea_model::sim::Simulator;
use sea_protocol::reference_node::DriveKind;
use sea_sim::{Options, Pacing};

const CYCLES: u32 = 20_000;

const NODES: [(u8, DriveKind, f64); 3] = [
    (1, DriveKind::EmTorque, 200.0),
    (2, DriveKind::VelocitySource, 0.001),
    (3, DriveKind::HydraulicValve, 0.0002),
];

/// ns per SYNC of the three-drive bus with `substeps` RK4 sub-steps per period.
fn emulator_per_sync(substeps: u32) -> f64 {
    let config = robot(false, PDO_SENSOR);
    let mut options = Options::new(Pacing::Lockstep);
    options.max_step_s = 1e-3 / f64::from(substeps);
    let mut rig = Rig::new(&config, options);
    rig.boot();
    for (id, kind, _) in NODES {
        rig.bring_up(id, kind);
    }
    // Commands reversing every 200 SYNCs, so the plants stay inside their travel windows.
    let rpdos: Vec<Vec<_>> = [1.0, -1.0]
        .iter()
        .map(|sign| {
            NODES
                .iter()
                .map(|&(id, kind, c)| rig.rpdo(id, kind, 0x0F, sign * c))
                .collect()
        })
        .collect();
    let sync = common::frame(0x080, &[]);
    let mut tpdos = 0u64;
    let start = Instant::now();
    for k in 0..CYCLES {
        for f in &rpdos[(k / 200 % 2) as usize] {
            rig.master.send(f).unwrap();
        }
        rig.master.send(&sync).unwrap();
        rig.emulator.poll().unwrap();
        while let Ok(f) = rig.master.try_recv() {
            // Heartbeats (every 100 ms of lockstep time) come too.
            tpdos += u64::from((0x181..=0x183).contains(&black_box(f).id().raw()));
        }
    }
    let per_sync = start.elapsed().as_nanos() as f64 / f64::from(CYCLES);
    assert_eq!(
        tpdos,
        3 * u64::from(CYCLES),
        "every SYNC brought three TPDOs"
    );
    per_sync
}

fn main() {
    let config = robot(false, PDO_SENSOR);
    let per_sync = emulator_per_sync(20);
    let one_substep = emulator_per_sync(1);
    println!(
        "sea-sim, {CYCLES} SYNCs of a 1 kHz bus with 3 drives (3 RPDOs + SYNC in, 3 TPDOs out, loopback):"
    );
    println!("  emulator, 20 RK4 sub-steps per plant (the default): {per_sync:.0} ns per SYNC");
    println!("  emulator, 1 sub-step per plant: {one_substep:.0} ns per SYNC");
    let mut bare_total = 0.0;
    for (id, kind, command) in NODES {
        let index = usize::from(id - 1);
        let actuator = sea_config::to_model::actuator_params(&config, index).unwrap();
        let (load, _) = sea_config::to_model::load(&config, index).unwrap();
        let mut sim = Simulator::new(actuator, load, 1e-3, 20).unwrap();
        let start = Instant::now();
        for _ in 0..CYCLES {
            black_box(sim.step(black_box(command), &Default::default()).unwrap());
        }
        let bare = start.elapsed().as_nanos() as f64 / f64::from(CYCLES);
        bare_total += bare;
        println!("  bare Simulator::step, {kind:?}: {bare:.0} ns");
    }
    println!(
        "  the rest (protocol, state machines, sensors, loopback bus): about {:.0} ns per SYNC",
        per_sync - bare_total
    );
}
