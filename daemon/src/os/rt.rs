//! RT bring-up: lock memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`), SCHED_FIFO priority and
//! CPU affinity for the RT thread, and a prefaulted stack.
//!
//! Each step that fails for lack of privilege (no `CAP_IPC_LOCK` / `LimitMEMLOCK`, no
//! `CAP_SYS_NICE` / `LimitRTPRIO`, a CPU outside the allowed set) becomes a warning and a
//! [`DegradedFlags`] bit, so a developer's laptop still runs the daemon; with `require_rt`
//! the first failure is an [`RtError`] instead.
//!
//! Memory is locked only where the lock cannot bite later: `MCL_FUTURE` makes every later
//! mapping (thread stacks, iceoryx2's shared memory, heap growth) count against
//! `RLIMIT_MEMLOCK`, so under a finite limit without `CAP_IPC_LOCK` (an ordinary user's
//! 8 MiB) the mlockall itself may succeed and a later `pthread_create` or `mmap` fail with
//! `EAGAIN`. [`lock_memory`] therefore locks nothing under a finite limit (it first raises
//! the soft limit to an infinite hard one) and says why: degraded, never a later failure.

use std::fmt;

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit, setrlimit};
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

/// What grants a full memory lock, for the messages.
const LOCK_GRANT: &str = "needs CAP_IPC_LOCK or LimitMEMLOCK=infinity in sead.service";

/// Whether memory can be locked for good, from what the process may lock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LockPlan {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no limit applies (`CAP_IPC_LOCK`, or an
    /// infinite `RLIMIT_MEMLOCK`).
    Everything,
    /// Lock nothing: the soft `RLIMIT_MEMLOCK` is this many bytes and the process has no
    /// `CAP_IPC_LOCK`, so locking future mappings would make a later mapping fail once
    /// they reach the limit, and locking only the current ones would make the main
    /// thread's locked stack unable to grow past it (`SIGSEGV`).
    Nothing {
        /// The soft limit, bytes.
        limit_bytes: u64,
    },
}

impl LockPlan {
    /// The plan for a soft `RLIMIT_MEMLOCK` of `soft_limit` bytes ([`RLIM_INFINITY`]: none)
    /// and whether the process holds `CAP_IPC_LOCK` (which ignores the limit).
    pub fn new(soft_limit: u64, cap_ipc_lock: bool) -> Self {
        if cap_ipc_lock || soft_limit == RLIM_INFINITY {
            Self::Everything
        } else {
            Self::Nothing {
                limit_bytes: soft_limit,
            }
        }
    }

    /// The plan for this process: raises a finite soft `RLIMIT_MEMLOCK` to an infinite hard
    /// one first (any process may), then reads the limit and the effective capabilities.
    pub fn for_this_process() -> Self {
        let (soft, hard) = getrlimit(Resource::RLIMIT_MEMLOCK).unwrap_or((0, 0));
        let soft = if soft != RLIM_INFINITY
            && hard == RLIM_INFINITY
            && setrlimit(Resource::RLIMIT_MEMLOCK, RLIM_INFINITY, RLIM_INFINITY).is_ok()
        {
            RLIM_INFINITY
        } else {
            soft
        };
        Self::new(soft, has_cap_ipc_lock())
    }
}

/// `CAP_IPC_LOCK` (capability 14) in the effective set, from `/proc/self/status`; `false`
/// when that cannot be read (the cautious answer: then nothing is locked).
fn has_cap_ipc_lock() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            let hex = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
            u64::from_str_radix(hex.trim(), 16).ok()
        })
        .is_some_and(|caps| caps & (1 << CAP_IPC_LOCK) != 0)
}

/// A byte count for a message: `8 MiB`, `64 KiB`, `1000 bytes`.
fn bytes_text(bytes: u64) -> String {
    match bytes {
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KiB", b >> 10),
        b => format!("{b} bytes"),
    }
}

/// Process-wide step, before any other thread starts: `mlockall(MCL_CURRENT | MCL_FUTURE)`
/// if [`LockPlan::for_this_process`] says no limit applies, else nothing (degraded, with
/// the limit in the warning).
pub fn lock_memory(require_rt: bool) -> Result<RtBringUp, RtError> {
    lock_memory_as(LockPlan::for_this_process(), require_rt)
}

/// [`lock_memory`] with a given plan.
pub fn lock_memory_as(plan: LockPlan, require_rt: bool) -> Result<RtBringUp, RtError> {
    let mut out = RtBringUp::default();
    match plan {
        LockPlan::Everything => {
            if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
                out.fail(
                    RtStep::LockMemory,
                    format!("mlockall: {e} ({LOCK_GRANT})"),
                    require_rt,
                )?;
            }
        }
        LockPlan::Nothing { limit_bytes } => out.fail(
            RtStep::LockMemory,
            format!(
                "memory not locked: RLIMIT_MEMLOCK is {} and there is no CAP_IPC_LOCK, so \
                 locking future mappings would make later thread stacks and shared memory \
                 fail once they reach it ({LOCK_GRANT})",
                bytes_text(limit_bytes)
            ),
            require_rt,
        )?,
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

    /// Held by the tests that lock or measure locked memory: the process's lock is shared
    /// by the test threads, so they take turns.
    static MEMORY_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn locked_kib() -> u64 {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap()
    }

    /// Issue 13 finding 8: under an ordinary user's finite RLIMIT_MEMLOCK (8 MiB) the old
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` could succeed and a later thread stack fail with
    /// EAGAIN; a finite limit without CAP_IPC_LOCK now locks nothing and says so.
    #[test]
    fn finding_8_a_finite_memlock_limit_locks_nothing_and_says_why() {
        const LIMIT: u64 = 8 << 20;
        let _turn = MEMORY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        assert_eq!(
            LockPlan::new(LIMIT, false),
            LockPlan::Nothing { limit_bytes: LIMIT }
        );
        assert_eq!(LockPlan::new(LIMIT, true), LockPlan::Everything);
        assert_eq!(LockPlan::new(RLIM_INFINITY, false), LockPlan::Everything);

        let before = locked_kib();
        let r = lock_memory_as(LockPlan::Nothing { limit_bytes: LIMIT }, false).unwrap();
        assert_eq!(r.degraded, DegradedFlags::NO_MLOCK);
        assert_eq!(r.warnings.len(), 1);
        assert!(
            r.warnings[0].contains("RLIMIT_MEMLOCK is 8 MiB")
                && r.warnings[0].contains("CAP_IPC_LOCK"),
            "{:?}",
            r.warnings
        );
        assert_eq!(locked_kib(), before, "nothing was locked");
        let e = lock_memory_as(LockPlan::Nothing { limit_bytes: LIMIT }, true).unwrap_err();
        assert_eq!(e.step, RtStep::LockMemory);
        assert!(e.reason.contains("RLIMIT_MEMLOCK is 8 MiB"), "{e}");
    }

    #[test]
    fn byte_counts_read_as_people_write_them() {
        assert_eq!(bytes_text(8 << 20), "8 MiB");
        assert_eq!(bytes_text(64 << 10), "64 KiB");
        assert_eq!(bytes_text(1000), "1000 bytes");
        assert_eq!(bytes_text((8 << 20) + 1), "8388609 bytes");
    }

    #[test]
    fn lock_memory_reports_what_happened() {
        let _turn = MEMORY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let r = lock_memory(false).unwrap();
        let locked_kb = locked_kib();
        if r.degraded == 0 {
            assert!(locked_kb > 0, "mlockall succeeded, so VmLck > 0");
        } else {
            assert_eq!(r.degraded, DegradedFlags::NO_MLOCK);
        }
        // Undo it for the other tests of this process.
        nix::sys::mman::munlockall().unwrap();
    }
}
