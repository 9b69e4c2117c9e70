//! # sea-hil
//!
//! **Responsibility:** the hardware-in-the-loop suite of sead (one integration binary,
//! `tests/hil/`) and what its scenarios share. Every test here needs SocketCAN vcan
//! interfaces; `tests/run` provides them natively or inside a QEMU guest.
//!
//! **Allowed dependencies:** every sead crate (it tests the real stack end to end).
