//! Returning freed memory to the operating system between requests.
//!
//! Every request is planned on a thread of smol's blocking pool, and glibc gives each thread
//! its own malloc arena. A dp request allocates a few hundred MB there and frees it when it
//! ends, but glibc keeps freed memory of an arena mapped (it only gives back the top of a
//! heap), so without help the node's resident memory stays at the high-water mark of its
//! busiest moment, far above its live heap (the figures: docs/reliability.md, Soak).
//! [`Trimmer`] calls `malloc_trim(0)`, which
//! releases the free pages of every arena, whenever the node becomes idle (no request in
//! flight) and at least once a second under continuous load; [`limit_arenas`] keeps the
//! number of arenas (and so the pages pinned in them) small. It runs on a blocking thread
//! after the request's outcome exists, so it never delays a plan; a trim takes well under a
//! millisecond after ordinary requests and a few ms after dp ones.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Under continuous load (never idle), trim at least this often.
pub const BUSY_TRIM_PERIOD: Duration = Duration::from_secs(1);

/// Tracks requests in flight and trims the allocator when the node goes idle.
#[derive(Debug)]
pub struct Trimmer {
    in_flight: AtomicUsize,
    last_trim: Mutex<Instant>,
    trimming: Mutex<()>,
}

impl Default for Trimmer {
    fn default() -> Self {
        Trimmer { in_flight: AtomicUsize::new(0), last_trim: Mutex::new(Instant::now()), trimming: Mutex::new(()) }
    }
}

impl Trimmer {
    /// A request starts.
    pub fn begin(&self) {
        self.in_flight.fetch_add(1, Ordering::SeqCst);
    }

    /// A request has its outcome. True when the allocator should be trimmed now: no other
    /// request is in flight, or the last trim is older than [`BUSY_TRIM_PERIOD`].
    pub fn end(&self) -> bool {
        let left = self.in_flight.fetch_sub(1, Ordering::SeqCst) - 1;
        let mut last = self.last_trim.lock().unwrap_or_else(|e| e.into_inner());
        if left == 0 || last.elapsed() >= BUSY_TRIM_PERIOD {
            *last = Instant::now();
            true
        } else {
            false
        }
    }

    /// Requests in flight.
    pub fn in_flight(&self) -> usize {
        self.in_flight.load(Ordering::SeqCst)
    }

    /// Gives the free memory of all malloc arenas back to the OS (one trim at a time).
    /// Returns how long it took.
    pub fn trim(&self) -> Duration {
        let _one = self.trimming.lock().unwrap_or_else(|e| e.into_inner());
        let t = Instant::now();
        release_free_memory();
        t.elapsed()
    }
}

/// Malloc arenas the node may use (glibc's default is 8 per core).
pub const ARENAS: i32 = 2;

/// Caps glibc's malloc arenas at [`ARENAS`]; call before the node starts its threads. Every
/// arena that a planning thread has grown keeps pages pinned by small allocations that
/// outlive the request, which no trim can release, so fewer arenas pin less (measured in
/// docs/reliability.md, Soak). Threads share the arenas (each still has its own small-block
/// cache).
pub fn limit_arenas() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a glibc malloc parameter.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, ARENAS);
    }
}

/// Allocations of at least this size get their own `mmap` and go back to the OS when freed.
/// glibc's threshold starts at this value (128 KiB) but rises to the size of every mmapped
/// block freed (up to 32 MiB): once a dp request (whose search layers are such blocks) has
/// freed a few, later blocks of up to that size are carved out of the arenas' heaps, which
/// grow, and stay fragmented by the small blocks that outlive the request. A fixed threshold
/// keeps it where it starts (docs/reliability.md, Soak).
pub const MMAP_THRESHOLD: i32 = 128 * 1024;

/// Fixes glibc's mmap threshold at [`MMAP_THRESHOLD`] (setting it turns off the dynamic
/// adjustment); call before the node starts its threads.
pub fn fix_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a glibc malloc parameter.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
    }
}

/// The allocator's view of the heap, in bytes: (in use, free), glibc only. In use counts the
/// mmapped blocks too; free is every free chunk in the arenas, including the whole pages of
/// them that a trim has given back to the OS (so it is not resident memory).
pub fn heap_bytes() -> Option<(usize, usize)> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallinfo2 only reads glibc's statistics (taking the arena locks itself).
        let m = unsafe { libc::mallinfo2() };
        Some((m.uordblks + m.hblkhd, m.fordblks))
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    None
}

/// `malloc_trim(0)` with glibc; nothing elsewhere (other allocators return memory themselves
/// or have their own knobs).
pub fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only walks and madvises glibc's own free lists; it takes the arena
    // locks itself and is safe to call from any thread at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trims_when_the_last_request_ends() {
        let t = Trimmer::default();
        t.begin();
        t.begin();
        assert_eq!(t.in_flight(), 2);
        assert!(!t.end(), "another request is still in flight and the last trim is recent");
        assert!(t.end(), "idle now");
        assert_eq!(t.in_flight(), 0);
    }

    #[test]
    fn trims_at_least_once_a_period_under_load() {
        let t = Trimmer::default();
        *t.last_trim.lock().unwrap() = Instant::now() - BUSY_TRIM_PERIOD;
        t.begin();
        t.begin();
        assert!(t.end(), "the last trim is a period old");
        t.begin();
        assert!(!t.end(), "trimmed just now, one request still in flight");
    }
}
