//! # sea-sim
//!
//! **Responsibility:** emulating series-elastic-actuator drives as CANopen/CiA 402 nodes that
//! speak the wire protocol, backed by `sea-model` plants, with fault injection; in-process on
//! the loopback bus or as the `sea-sim` process on a CAN interface.
//!
//! **Allowed dependencies:** `sea-protocol`, `sea-bus`, `sea-model`, `sea-config`, `clap` (the
//! `sea-sim` command line, `process::Args`). Never `sea-control`: the controller is never
//! checked against its own copy of the plant.
//!
//! ## Using it
//!
//! ```
//! use sea_bus::{BusMode, CanBus, LoopbackHub};
//! use sea_sim::{Emulator, Pacing};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/minimal.toml");
//! let config = sea_config::RobotConfig::from_file(path).unwrap();
//! let hub = LoopbackHub::default();
//! let mut master = hub.port(BusMode::Classic);
//! let mut emulator = Emulator::new(&config, "main", hub.port(BusMode::Classic), Pacing::Lockstep)
//!     .unwrap();
//! emulator.poll().unwrap(); // boots the node
//! let boot_up = master.try_recv().unwrap();
//! assert_eq!((boot_up.id().raw(), boot_up.data()), (0x701, &[0x00][..]));
//! ```
//!
//! Every node behaves as a drive of the reference SEA node (`sea_protocol::reference_node`):
//! see [`node`] for one SYNC's sequence and the objects, [`fault`] for what can be injected.
//! A node whose actuator's profile describes another drive (`[[actuator]] profile`) speaks
//! that drive's dictionary, units and default maps ([`dialect`]).

pub mod dialect;
pub mod eds;
pub mod emulator;
pub mod fault;
pub mod from_config;
pub mod node;
pub mod od;
pub mod process;
pub mod rng;
pub mod sensor;

pub use emulator::{Counters, DriveClock, Emulator, EmulatorError, Options, Pacing, Running};
pub use fault::{FaultKind, FaultParseError, FaultSpec};
pub use node::{Node, NodeCounters, NodeSnapshot};
