//! # sea-model
//!
//! **Responsibility:** the physics and the analysis of series elastic actuators from
//! D. W. Robinson's thesis (MIT, 2000): plant models with their nonlinearities, their exact
//! and fixed-step simulation, the closed-form transfer functions and dimensionless groups,
//! the design rules for gains and springs, and the discrete-time closed-loop prediction of
//! the loop as sead runs it. SI units throughout.
//!
//! **Allowed dependencies:** `nalgebra`. Never `sea-control` (the controller must not be
//! checked against its own copy of the plant).

pub mod analysis;
pub mod design;
pub mod discrete;
pub mod expm;
pub mod params;
pub mod plant;
pub mod sim;
pub mod tf;
