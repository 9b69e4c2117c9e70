//! The hardware-in-the-loop suite: every scenario runs over SocketCAN vcan. One module per
//! scenario file; this file only lists them.

mod s0_bringup;
mod s1_bode;
mod s2_large_force;
mod s3_impedance;
mod s4_inertial;
mod s5_hunting;
mod s5_stiction;
mod s6_drop;
mod s7_step;
mod s8_many;
mod wire;
