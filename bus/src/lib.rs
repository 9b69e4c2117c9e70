//! # sea-bus
//!
//! **Responsibility:** moving [`sea_protocol::frame::Frame`]s on and off a CAN bus, and
//! reporting the bus's state. One trait, `CanBus`, with a SocketCAN implementation for
//! real and virtual interfaces and an in-memory loopback hub for in-process use; one
//! conformance suite runs against both.
//!
//! **Allowed dependencies:** `sea-protocol`, `socketcan` (without default features).
