//! What the daemon asks of the operating system outside the RT cycle: RT bring-up
//! ([`rt`]: memory lock, SCHED_FIFO, CPU affinity, stack prefault), systemd notification
//! ([`notify`]: READY, STATUS, WATCHDOG only while the loop advances, STOPPING) and the
//! SIGTERM/SIGINT stop flag ([`signals`]).

pub mod notify;
pub mod rt;
pub mod signals;
