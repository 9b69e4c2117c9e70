//! RT bring-up: lock memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`), SCHED_FIFO priority and
//! CPU affinity for the RT thread, and a prefaulted stack.
//!
//! Each step that fails for lack of privilege (no `CAP_IPC_LOCK` / `LimitMEMLOCK`, no
//! `CAP_SYS_NICE` / `LimitRTPRIO`, a CPU outside the allowed set) becomes a warning and a
//! [`DegradedFlags`] bit, so a developer's laptop still runs the daemon; with `require_rt`
//! the first failure is an [`RtError`] instead.

use std::fmt;

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;
use sea_protocol::shm::telemetry::DegradedFlags;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// Bytes of stack [`prefault_stack`] touches (the RT thread's deepest call chain is far
/// below this; its stack must be larger: spawn it with at least [`RT_STACK_BYTES`]).
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;
/// Stack size to give the RT thread (`std::thread::Builder::stack_size`).
pub const RT_STACK_BYTES: usize = 2 * 1024 * 1024;

/// A bring-up step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtStep {
    /// `mlockall`.
    LockMemory,
    /// SCHED_FIFO priority.
    Priority,
    /// CPU affinity.
    Affinity,
    /// Stack prefault (only meaningful with memory locked).
    StackPrefault,
}

impl RtStep {
    /// Its [`DegradedFlags`] bit.
    pub const fn degraded_bit(self) -> u32 {
        match self {
            Self::LockMemory => DegradedFlags::NO_MLOCK,
            Self::Priority => DegradedFlags::NO_REALTIME_PRIORITY,
            Self::Affinity => DegradedFlags::NO_CPU_AFFINITY,
            Self::StackPrefault => DegradedFlags::NO_STACK_PREFAULT,
        }
    }
}

/// A bring-up step failed and `require_rt` was set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RtError {
    /// Which step.
    pub step: RtStep,
    /// What the OS said and what would fix it.
    pub reason: String,
}

impl fmt::Display for RtError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RT bring-up failed ({:?}): {}", self.step, self.reason)
    }
}

impl std::error::Error for RtError {}

/// What bring-up achieved: degraded bits and one warning per step that failed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RtBringUp {
    /// [`DegradedFlags`] bits (0: full RT).
    pub degraded: u32,
    /// Human-readable warnings, one per failed step (for the log and `STATUS=`).
    pub warnings: Vec<String>,
}

impl RtBringUp {
    fn fail(&mut self, step: RtStep, reason: String, require_rt: bool) -> Result<(), RtError> {
        if require_rt {
            return Err(RtError { step, reason });
        }
        self.degraded |= step.degraded_bit();
        self.warnings
            .push(format!("degraded: {reason} (continuing without it)"));
        Ok(())
    }

    /// Adds another bring-up's result (e.g. the RT thread's to the process's).
    pub fn merge(&mut self, other: RtBringUp) {
        self.degraded |= other.degraded;
        self.warnings.extend(other.warnings);
    }
}

/// Process-wide step, before any other thread starts: `mlockall(MCL_CURRENT | MCL_FUTURE)`.
pub fn lock_memory(require_rt: bool) -> Result<RtBringUp, RtError> {
    let mut out = RtBringUp::default();
    if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        out.fail(
            RtStep::LockMemory,
            format!("mlockall: {e} (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity in sead.service)"),
            require_rt,
        )?;
    }
    Ok(out)
}

/// RT-thread step, called on the RT thread itself: SCHED_FIFO at `priority` (1–99; 0 leaves
/// the thread's policy alone), pinned to `cpu` if given, stack prefaulted. `memory_locked`
/// says whether [`lock_memory`] succeeded (a prefaulted page that is not locked can be paged
/// out again, so then the prefault counts as degraded too).
pub fn bring_up_rt_thread(
    priority: u8,
    cpu: Option<u16>,
    memory_locked: bool,
    require_rt: bool,
) -> Result<RtBringUp, RtError> {
    let mut out = RtBringUp::default();
    if priority > 0
        && let Err(reason) = set_fifo(priority)
    {
        out.fail(RtStep::Priority, reason, require_rt)?;
    }
    if let Some(cpu) = cpu
        && let Err(reason) = pin_to(cpu)
    {
        out.fail(RtStep::Affinity, reason, require_rt)?;
    }
    prefault_stack();
    if !memory_locked {
        out.fail(
            RtStep::StackPrefault,
            "stack prefaulted but not locked (memory lock failed)".to_string(),
            require_rt,
        )?;
    }
    Ok(out)
}

/// Puts the calling thread under SCHED_FIFO at `priority` (1–99); the error says why not and
/// what grants it.
pub fn set_fifo(priority: u8) -> Result<(), String> {
    let value = ThreadPriorityValue::try_from(priority)
        .map_err(|e| format!("SCHED_FIFO priority {priority}: {e}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| {
        format!(
            "SCHED_FIFO priority {priority}: {e} (needs CAP_SYS_NICE or LimitRTPRIO in sead.service)"
        )
    })
}

fn pin_to(cpu: u16) -> Result<(), String> {
    let mut set = CpuSet::new();
    set.set(usize::from(cpu))
        .map_err(|e| format!("CPU affinity {cpu}: {e} (at most {} CPUs)", CpuSet::count()))?;
    // Pid 0: the calling thread.
    sched_setaffinity(Pid::from_raw(0), &set)
        .map_err(|e| format!("CPU affinity {cpu}: {e} (is CPU {cpu} online and allowed?)"))
}

/// Touches [`PREFAULT_STACK_BYTES`] of stack below the caller so those pages are mapped
/// (and, with `MCL_FUTURE`, locked) before the first cycle.
#[inline(never)]
pub fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    // One write per 4 KiB page; black_box keeps the compiler from dropping the writes.
    for i in (0..PREFAULT_STACK_BYTES).step_by(4096) {
        if let Some(b) = buf.get_mut(i) {
            *b = 1;
        }
    }
    std::hint::black_box(&mut buf);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy_is_fifo() -> bool {
        matches!(
            thread_priority::thread_schedule_policy(),
            Ok(ThreadSchedulePolicy::Realtime(
                RealtimeThreadSchedulePolicy::Fifo
            ))
        )
    }

    #[test]
    fn a_failed_step_degrades_or_with_require_rt_fails() {
        // CPU 1023 does not exist (fails everywhere, privileged or not).
        std::thread::spawn(|| {
            let soft = bring_up_rt_thread(0, Some(1023), true, false).unwrap();
            assert_eq!(soft.degraded, DegradedFlags::NO_CPU_AFFINITY);
            assert_eq!(soft.warnings.len(), 1);
            assert!(
                soft.warnings[0].contains("CPU affinity 1023"),
                "{:?}",
                soft.warnings
            );
            let hard = bring_up_rt_thread(0, Some(1023), true, true).unwrap_err();
            assert_eq!(hard.step, RtStep::Affinity);
            assert!(hard.to_string().contains("CPU affinity 1023"));
        })
        .join()
        .unwrap();
    }

    #[test]
    fn fifo_priority_is_set_or_reported() {
        // Runs on its own thread: the policy change must not leak into the test harness.
        std::thread::spawn(|| {
            let r = bring_up_rt_thread(10, Some(0), true, false).unwrap();
            if r.degraded & DegradedFlags::NO_REALTIME_PRIORITY == 0 {
                assert!(
                    policy_is_fifo(),
                    "no degraded bit, so the thread is SCHED_FIFO"
                );
            } else {
                assert!(
                    !policy_is_fifo(),
                    "degraded bit, so the thread is not SCHED_FIFO"
                );
                assert!(r.warnings.iter().any(|w| w.contains("SCHED_FIFO")));
            }
            let allowed = nix::sched::sched_getaffinity(Pid::from_raw(0)).unwrap();
            if r.degraded & DegradedFlags::NO_CPU_AFFINITY == 0 {
                assert!(allowed.is_set(0).unwrap(), "pinned to CPU 0");
                let others = (1..CpuSet::count()).filter(|&c| allowed.is_set(c).unwrap());
                assert_eq!(others.count(), 0, "and only CPU 0");
            }
        })
        .join()
        .unwrap();
    }

    #[test]
    fn unlocked_memory_degrades_the_prefault() {
        let r = bring_up_rt_thread(0, None, false, false).unwrap();
        assert_eq!(r.degraded, DegradedFlags::NO_STACK_PREFAULT);
        let e = bring_up_rt_thread(0, None, false, true).unwrap_err();
        assert_eq!(e.step, RtStep::StackPrefault);
    }

    #[test]
    fn lock_memory_reports_what_happened() {
        let r = lock_memory(false).unwrap();
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let locked_kb: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap();
        if r.degraded == 0 {
            assert!(locked_kb > 0, "mlockall succeeded, so VmLck > 0");
        } else {
            assert_eq!(r.degraded, DegradedFlags::NO_MLOCK);
        }
        // Undo it for the other tests of this process.
        nix::sys::mman::munlockall().unwrap();
    }
}
