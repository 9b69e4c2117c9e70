//! The hardware-in-the-loop suite: every scenario runs over SocketCAN vcan. One module per
//! scenario file; this file only lists them.

mod wire;
