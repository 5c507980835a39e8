//! A counting allocator around the system's that bounds what one input may allocate: while an
//! input runs ("armed"), a single request above [`BOUND`] or live memory growing more than
//! [`BOUND`] above where the input started is refused. Before refusing, the hook set with
//! [`set_hook`] is called (the harness records the input there and exits: a refused allocation
//! would abort the process, which no `catch_unwind` can catch).
//!
//! A binary uses it with `#[global_allocator] static A: flakelab_fuzz::alloc::Counting = Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::sync::OnceLock;

/// The most one input may allocate: any single request, and its peak of live bytes.
pub const BOUND: usize = 256 << 20;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static BASE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);
static INSTALLED: AtomicBool = AtomicBool::new(false);
static HOOK: OnceLock<fn(Trip)> = OnceLock::new();

/// What went over the bound.
#[derive(Debug, Clone, Copy)]
pub struct Trip {
    /// The size of the refused request.
    pub request: usize,
    /// The input's live bytes had it been granted.
    pub live: usize,
}

impl std::fmt::Display for Trip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mib = |b: usize| b as f64 / (1 << 20) as f64;
        if self.request > BOUND {
            write!(f, "one allocation of {} bytes ({:.1} MiB; bound {} MiB)", self.request, mib(self.request), BOUND >> 20)
        } else {
            write!(f, "{:.1} MiB live for one input (bound {} MiB)", mib(self.live), BOUND >> 20)
        }
    }
}

/// Called once, disarmed, when an input goes over the bound; it may allocate.
pub fn set_hook(f: fn(Trip)) {
    HOOK.set(f).ok();
}

/// Whether this allocator is the process's global one (it has seen an allocation).
pub fn installed() -> bool {
    INSTALLED.load(Relaxed)
}

/// Starts counting one input.
pub fn arm() {
    let live = LIVE.load(Relaxed);
    BASE.store(live, Relaxed);
    PEAK.store(live, Relaxed);
    ARMED.store(true, Relaxed);
}

/// Stops counting; returns the input's peak of live bytes above where it started.
pub fn disarm() -> usize {
    ARMED.store(false, Relaxed);
    PEAK.load(Relaxed).saturating_sub(BASE.load(Relaxed))
}

pub struct Counting;

impl Counting {
    /// Whether a request of `size` that grows live memory by `grow` may go ahead.
    fn admit(size: usize, grow: usize) -> bool {
        INSTALLED.store(true, Relaxed);
        if !ARMED.load(Relaxed) {
            return true;
        }
        let live = LIVE.load(Relaxed).saturating_sub(BASE.load(Relaxed)).saturating_add(grow);
        if size <= BOUND && live <= BOUND {
            return true;
        }
        if ARMED.swap(false, Relaxed) {
            if let Some(hook) = HOOK.get() {
                hook(Trip { request: size, live });
            }
        }
        false
    }

    fn grew(by: usize) {
        let now = LIVE.fetch_add(by, Relaxed) + by;
        PEAK.fetch_max(now, Relaxed);
    }
}

// SAFETY: every call is passed on to the system allocator unchanged; the counting is atomics only,
// and a refused request returns null, which callers handle as an allocation failure.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if !Self::admit(l.size(), l.size()) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            Self::grew(l.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        if !Self::admit(l.size(), l.size()) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            Self::grew(l.size());
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Relaxed);
    }

    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if !Self::admit(new, new.saturating_sub(l.size())) {
            return std::ptr::null_mut();
        }
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            if new >= l.size() {
                Self::grew(new - l.size());
            } else {
                LIVE.fetch_sub(l.size() - new, Relaxed);
            }
        }
        q
    }
}
