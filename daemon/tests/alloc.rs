//! A counting global allocator proves that the RT core's cycle allocates nothing in steady
//! state (DESIGN.md §2): the allocations made on this thread while the core runs its three
//! phases are counted. The emulated drives' work between the phases is counted apart: it is
//! the drives, not the daemon, but `sead --sim` steps them on the RT thread
//! (sim_mode::SimBus), so it must allocate nothing in steady state too.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use common::{CLIENT, Harness};
use sea_protocol::shm::setpoint::ActuatorSetpoint;
use sead::ports::RtCommand;
use sead::rt::clock;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is an
// atomic and the flag a const-initialised thread-local without destructor (no allocation).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<R>(f: impl FnOnce() -> R) -> R {
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    r
}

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
    ALLOCATIONS.store(0, Ordering::Relaxed);
    let cycles = 2000;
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
        counted(|| h.core.begin_cycle(clock::now_ns()));
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        counted(|| {
            for e in &mut h.emulators {
                e.poll().unwrap();
            }
        });
        emulated += ALLOCATIONS.load(Ordering::Relaxed) - before;
        counted(|| {
            h.core.collect(Instant::now());
            h.core.end_cycle();
        });
        while h.ipc.replies.recv().is_some() {}
    }
    let n = ALLOCATIONS.load(Ordering::Relaxed) - emulated;
    assert_eq!(
        n, 0,
        "{n} allocations in {cycles} steady-state cycles of the RT core"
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
