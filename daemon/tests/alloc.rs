//! A counting global allocator proves that the RT core's cycle allocates nothing in steady
//! state (DESIGN.md §2): the allocations made on this thread while the core runs its three
//! phases are counted. The emulated drives' work between the phases is counted apart: it is
//! the drives, not the daemon, but `sead --sim` steps them on the RT thread
//! (sim_mode::SimBus), so it must allocate nothing in steady state too.

mod common;

use std::time::Instant;

use common::{CLIENT, Harness};
use sea_alloc_count::allocations_during;
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sead::ports::RtCommand;
use sead::rt::clock;

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

#[test]
fn steady_state_cycles_allocate_nothing() {
    let mut h = Harness::example("sim-robot.toml");
    h.bring_up();
    h.enable(0);
    h.enable(1);
    // Warm up: a few hundred cycles with setpoints, telemetry, commands.
    for _ in 0..200 {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(100.0)),
                (1, ActuatorSetpoint::force(50.0)),
            ],
        );
        h.cycle();
    }
    let cycles = 2000;
    let mut core = 0;
    // Counted apart: `sead --sim` steps the emulated drives on the RT thread
    // (sim_mode::SimBus), so they must not allocate either.
    let mut emulated = 0;
    for k in 0..cycles {
        h.send_setpoints(
            CLIENT,
            &[
                (0, ActuatorSetpoint::force(100.0 + (k % 7) as f64)),
                (1, ActuatorSetpoint::impedance(20.0, 1000.0, 10.0, 0.0, 0.0)),
            ],
        );
        if k % 100 == 0 {
            // A command through the SPSC queue, applied and answered inside the cycle.
            h.ipc
                .commands
                .send(RtCommand::Disable {
                    request_id: k,
                    actuators: sea_protocol::shm::ActuatorMask::EMPTY,
                })
                .unwrap();
        }
        core += allocations_during(|| h.core.begin_cycle(clock::now_ns())).1;
        emulated += allocations_during(|| {
            for e in &mut h.emulators {
                e.poll().unwrap();
            }
        })
        .1;
        core += allocations_during(|| {
            h.core.collect(Instant::now());
            h.core.end_cycle();
        })
        .1;
        while h.ipc.replies.recv().is_some() {}
    }
    assert_eq!(
        core, 0,
        "{core} allocations in {cycles} steady-state cycles of the RT core"
    );
    assert_eq!(
        emulated, 0,
        "{emulated} allocations in {cycles} cycles of the emulated drives (sead --sim steps \
         them on the RT thread)"
    );
    let t = h.tele(0);
    assert_eq!(
        t.state(),
        Some(sea_protocol::shm::telemetry::ActuatorState::Enabled)
    );
}
