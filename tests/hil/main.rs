//! The hardware-in-the-loop suite: every scenario runs over SocketCAN vcan.
