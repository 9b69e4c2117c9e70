//! # sea-alloc-count
//!
//! **Responsibility:** the counting global allocator with which the tests prove the real-time
//! rule "no allocation on the RT thread" (DESIGN.md §2): each test binary that checks a path
//! installs [`CountingAllocator`] and wraps the path in [`allocations_during`].
//!
//! Counts are per thread, so tests running in parallel threads of one binary do not see each
//! other's allocations, and a region counts only what its own thread allocates.
//!
//! **Allowed dependencies:** none (std only). A dev-dependency of the crates whose paths run
//! on the RT thread; never a dependency of shipped code.
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: sea_alloc_count::CountingAllocator = sea_alloc_count::CountingAllocator;
//!
//! let ((), n) = sea_alloc_count::allocations_during(|| rt_cycle());
//! assert_eq!(n, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Allocations (alloc, alloc_zeroed, realloc) this thread has made.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Counts this thread's allocation (a thread being torn down, whose counter is gone, is not
/// counted: no region of it can be running).
fn count() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

/// The system allocator, counting every allocation, zeroed allocation and reallocation per
/// thread. Install it with `#[global_allocator]` in the test binary.
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches only a
// const-initialised thread-local Cell without destructor, which never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's pointer, layout and size.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// The allocations this thread has made so far (0 unless [`CountingAllocator`] is the global
/// allocator).
pub fn thread_allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Runs `f` and returns its result with the allocations this thread made during it.
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = thread_allocations();
    let r = f();
    (r, thread_allocations() - before)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_what_the_region_allocates_and_nothing_else() {
        let (v, n) = allocations_during(|| vec![1u8; 100]);
        assert_eq!(n, 1);
        let (_, n) = allocations_during(|| {
            let mut v = v;
            v.reserve_exact(10_000);
            v
        });
        assert_eq!(n, 1, "a realloc counts");
        let (_, n) = allocations_during(|| 2 + 2);
        assert_eq!(n, 0);
        // Another thread's allocations are its own.
        let (_, n) = allocations_during(|| {
            std::thread::scope(|s| {
                s.spawn(|| {
                    let (_, m) = allocations_during(|| vec![0u64; 10]);
                    assert_eq!(m, 1);
                });
            })
        });
        assert!(n >= 1, "spawning allocates on this thread");
    }
}
