//! # sea-sim
//!
//! **Responsibility:** emulating series-elastic-actuator drives as CANopen/CiA 402 nodes that
//! speak the wire protocol, backed by `sea-model` plants, with fault injection; in-process on
//! the loopback bus or as the `sea-sim` process on a CAN interface.
//!
//! **Allowed dependencies:** `sea-protocol`, `sea-bus`, `sea-model`, `sea-config`. Never
//! `sea-control`.
