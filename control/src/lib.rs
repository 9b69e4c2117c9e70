//! # sea-control
//!
//! **Responsibility:** the arithmetic of one actuator's force loop, as pure functions and
//! small state machines: force estimation from spring deflection (linear or calibrated
//! nonlinear spring, offset/scale calibration, filters), the force-control laws of the
//! thesis (P, PI with anti-windup and dither, PD with filtered derivative and feedforward,
//! impedance setpoints, gain scheduling) and the per-actuator supervisor (limits, timeouts,
//! faults). Time and inputs are passed in; there is no I/O.
//!
//! **Allowed dependencies:** none (`#![no_std]`, no `alloc`). It never depends on
//! `sea-model` or `sea-sim`: the controller is never checked against its own copy of the
//! plant.
#![no_std]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
