//! # sea-hil
//!
//! **Responsibility:** the hardware-in-the-loop suite of sead (the integration binary
//! `tests/hil/`), the interoperability tests against python-canopen (`tests/interop/`), and
//! what they share: finding the workspace binaries ([`bins`]),
//! robot files ([`robot`]), the processes of a scenario ([`rig`]: `sea-sim` per bus and
//! `sead` on vcan, a `sea-client` in the loop), a frame sniffer ([`sniff`]), the model's
//! predictions ([`analysis`]) and the results (CSV, plots, summary; [`results`]). Every test
//! here needs SocketCAN vcan interfaces; `tests/run` provides them natively or inside a
//! QEMU guest.
//!
//! **Allowed dependencies:** every sead crate (it tests the real stack end to end).

pub mod analysis;
pub mod bins;
pub mod client_proc;
pub mod inject;
pub mod observer;
pub mod results;
pub mod rig;
pub mod robot;
pub mod sniff;
pub mod wire_state;

use std::sync::{Mutex, MutexGuard, PoisonError};

/// The classic-MTU vcan interface the scenarios use: `SEA_VCAN_CLASSIC`, default `vcan0`.
pub fn vcan_classic() -> String {
    std::env::var("SEA_VCAN_CLASSIC").unwrap_or_else(|_| "vcan0".to_owned())
}

/// The CAN FD vcan interface (MTU 72) the scenarios use: `SEA_VCAN_FD`, default `vcan3`.
pub fn vcan_fd() -> String {
    std::env::var("SEA_VCAN_FD").unwrap_or_else(|_| "vcan3".to_owned())
}

/// The four vcan interfaces of `tests/scripts/vcan-up`: vcan0–vcan2 classic, vcan3 CAN FD
/// (the many-actuator scenario uses all four as four buses).
pub const ALL_VCAN: [(&str, bool); 4] = [
    ("vcan0", false),
    ("vcan1", false),
    ("vcan2", false),
    ("vcan3", true),
];

static VCAN: Mutex<()> = Mutex::new(());

/// Exclusive use of the vcan interfaces within this test binary: every socket on an
/// interface hears every frame sent on it, so two scenarios running at once (the default
/// when the binary is run without `--test-threads=1`) would see each other's traffic.
/// Hold the guard for the whole scenario. A scenario that panicked does not poison it.
pub fn exclusive_vcan() -> MutexGuard<'static, ()> {
    VCAN.lock().unwrap_or_else(PoisonError::into_inner)
}
