//! What a controller's cycle costs in allocations through the C API (what a ros2_control
//! `read`/`write` would call every cycle): counted per call kind over many cycles against a
//! real `sead --sim`, in steady state (after connect, claim and enable).
//!
//! Waiting, reading telemetry and staging allocate nothing. Publishing allocates exactly as
//! often as a bare iceoryx2 publisher's `send_copy` on the same service does (iceoryx2 0.10's
//! loan allocates once per sample, the documented exception sead's own telemetry publish
//! has too): the C API and sea-client add no allocation of their own.

#[path = "../../client/tests/common/mod.rs"]
mod common;

use std::ptr;

use sea_alloc_count::allocations_during;
use sea_protocol::shm::setpoint::SetpointFrame;
use sea_protocol::shm::telemetry::TelemetryFrame;
use seaclient::*;

#[global_allocator]
static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;

const CYCLES: u64 = 500;

#[test]
fn a_steady_cycle_allocates_only_what_iceoryx2_s_own_publish_does() {
    let sim = common::SimDaemon::start();
    // SAFETY: single-threaded use of the test's environment variables, read by sea_connect.
    unsafe {
        std::env::set_var("SEA_IPC_ROOT", &sim.env().root);
        std::env::set_var("SEA_IPC_PREFIX", &sim.env().prefix);
    }
    let mut client = ptr::null_mut();
    // SAFETY: valid arguments; the handle is used on this thread and freed below.
    unsafe {
        assert_eq!(
            sea_connect(c"sim".as_ptr(), 5_000_000_000, &mut client),
            SeaStatus::SeaOk
        );
        assert_eq!(sea_claim(client, 1), SeaStatus::SeaOk);
        assert_eq!(sea_enable(client, 1), SeaStatus::SeaOk);
    }
    // The baseline: a bare iceoryx2 publisher on the same setpoints service (its frames,
    // from no claimant, are dropped and counted by the daemon).
    let bare = common::adversary::Adversary::open(&sim.env().ipc_options(), "sim");
    let (mut wait, mut telemetry, mut stage, mut publish, mut baseline) = (0, 0, 0, 0, 0);
    let mut frames = 0;
    for i in 0..CYCLES {
        let mut came = false;
        // SAFETY: a live handle and valid output pointers throughout.
        unsafe {
            let (s, n) = allocations_during(|| sea_wait_cycle(client, 100_000_000, &mut came));
            assert_eq!(s, SeaStatus::SeaOk);
            wait += n;
            let mut frame: *const TelemetryFrame = ptr::null();
            let (s, n) = allocations_during(|| sea_telemetry(client, &mut frame));
            assert_eq!(s, SeaStatus::SeaOk);
            telemetry += n;
            frames += u64::from(!frame.is_null());
            let target = 0.001 * (i as f64 * 0.01).sin();
            let (s, n) = allocations_during(|| {
                sea_stage_impedance(client, 0, 0.0, 2000.0, 20.0, target, 0.0)
            });
            assert_eq!(s, SeaStatus::SeaOk);
            stage += n;
            let (s, n) = allocations_during(|| sea_publish(client));
            assert_eq!(
                s,
                SeaStatus::SeaOk,
                "{}",
                std::ffi::CStr::from_ptr(sea_last_error_message()).to_string_lossy()
            );
            publish += n;
            let ((), n) = allocations_during(|| bare.publish(SetpointFrame::new(1)));
            baseline += n;
        }
    }
    eprintln!(
        "over {CYCLES} cycles ({frames} frames): wait {wait}, telemetry {telemetry}, stage {stage}, publish {publish} allocations; a bare iceoryx2 send_copy: {baseline}"
    );
    assert!(frames > CYCLES / 10, "the loop received frames ({frames})");
    assert_eq!((wait, telemetry, stage), (0, 0, 0));
    assert_eq!(
        publish, baseline,
        "publish allocates beyond iceoryx2's own loan"
    );
    // SAFETY: the handle from sea_connect, freed once.
    unsafe {
        assert_eq!(sea_release(client, 1), SeaStatus::SeaOk);
        sea_client_free(client);
    }
}
