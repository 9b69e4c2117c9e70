//! The handle's rules against a real `sead --sim`: a client belongs to the thread that
//! connected it (another thread's calls are refused, nothing done; any thread may free it),
//! a failed connect leaves `*out` null, `sea_daemon_gone` tells a dead daemon, and a failing
//! call while the thread's locals are torn down returns its status instead of aborting.

#[path = "../../client/tests/common/mod.rs"]
mod common;

use std::ffi::CStr;
use std::ptr;

use seaclient::*;

/// A client pointer that may cross threads (the test's own claim: only one thread uses it
/// at a time).
struct Handle(*mut SeaClient);
// SAFETY: the tests hand the pointer over and join before the owner uses it again.
unsafe impl Send for Handle {}

fn message() -> String {
    // SAFETY: the library returns a NUL-terminated string.
    unsafe { CStr::from_ptr(sea_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

fn connect(sim: &common::SimDaemon) -> *mut SeaClient {
    // SAFETY: single-threaded setup of the variables sea_connect reads.
    unsafe {
        std::env::set_var("SEA_IPC_ROOT", &sim.env().root);
        std::env::set_var("SEA_IPC_PREFIX", &sim.env().prefix);
    }
    let mut client = ptr::null_mut();
    // SAFETY: valid arguments.
    let status = unsafe { sea_connect(c"sim".as_ptr(), 5_000_000_000, &mut client) };
    assert_eq!(status, SeaStatus::SeaOk, "{}", message());
    client
}

#[test]
fn another_thread_is_refused_and_may_only_free() {
    let mut sim = common::SimDaemon::start();
    let client = connect(&sim);
    let handle = Handle(client);
    let (refused, fd, count, named) = std::thread::spawn(move || {
        let h = handle;
        // SAFETY: a live handle; the owner thread waits for this one.
        unsafe {
            let status = sea_claim(h.0, 1);
            let text = message();
            (
                (status, text),
                sea_cycle_fd(h.0),
                sea_actuator_count(h.0),
                sea_actuator_name(h.0, 0).is_null(),
            )
        }
    })
    .join()
    .expect("the other thread");
    assert_eq!(refused.0, SeaStatus::SeaInvalidArgument);
    assert!(refused.1.contains("another thread"), "{}", refused.1);
    assert_eq!((fd, count, named), (-1, 0, true), "getters refuse too");
    // Nothing was claimed: the owner thread still sees em unowned and can claim it.
    let mut watcher = sim.connect();
    watcher.refresh_info().expect("refresh");
    assert_eq!(watcher.info().owners[0], 0);
    // SAFETY: the owner thread, a live handle.
    unsafe {
        assert_eq!(sea_actuator_count(client), 2);
        assert_eq!(sea_claim(client, 1), SeaStatus::SeaOk, "{}", message());
    }
    // Freed on another thread: the claim is released.
    let handle = Handle(client);
    std::thread::spawn(move || {
        let h = handle;
        // SAFETY: the handle from sea_connect, freed once, nobody else uses it.
        unsafe { sea_client_free(h.0) };
    })
    .join()
    .expect("free on another thread");
    common::wait_for(&mut watcher, None, "em released by the free", |t| {
        t.actuators[0].owner_client_id == 0
    });
}

#[test]
fn a_failed_connect_leaves_out_null_and_a_dead_daemon_is_gone() {
    let mut sim = common::SimDaemon::start();
    let mut out = ptr::dangling_mut::<SeaClient>();
    // SAFETY: valid arguments; `out` is only written.
    let status = unsafe { sea_connect(c"absent".as_ptr(), 0, &mut out) };
    assert_eq!(status, SeaStatus::SeaDaemonAbsent);
    assert!(out.is_null(), "a failed connect leaves *out null");
    let client = connect(&sim);
    // SAFETY: a live handle on this thread.
    unsafe {
        assert!(!sea_daemon_gone(client));
        sim.kill_hard();
        assert!(sea_daemon_gone(client), "SIGKILLed and reaped: gone");
        sea_client_free(client);
    }
    sim.restart();
}

#[test]
fn a_failing_call_while_thread_locals_are_torn_down_returns_its_status() {
    struct CallsOnDrop;
    impl Drop for CallsOnDrop {
        fn drop(&mut self) {
            // SAFETY: a null handle is refused before anything is touched.
            let status = unsafe { sea_claim(ptr::null_mut(), 1) };
            assert_eq!(status, SeaStatus::SeaInvalidArgument);
            // The message is gone with the thread's locals: empty, never null.
            assert!(!sea_last_error_message().is_null());
        }
    }
    thread_local! {
        static PROBE: CallsOnDrop = const { CallsOnDrop };
    }
    std::thread::spawn(|| {
        // PROBE is registered first, so it is destroyed after the library's own locals
        // (destructors run in reverse order of registration).
        PROBE.with(|_| {});
        // SAFETY: a null handle: refused, and the library's locals come to life.
        assert_eq!(
            unsafe { sea_claim(ptr::null_mut(), 1) },
            SeaStatus::SeaInvalidArgument
        );
    })
    .join()
    .expect("the thread exits without aborting the process");
}
