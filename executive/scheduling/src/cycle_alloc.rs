//! The allocator of the real-time cycle: proves, and keeps, the cycle off the heap.
//!
//! Our cycle code allocates nothing. iceoryx2 0.10 does: every `loan`/`send_copy` boxes a small
//! reference-counted chunk state (one `Rc` per sample sent, freed when the send completes). So the
//! `executive` binary installs [`CycleAllocator`] as its global allocator: on a thread inside a
//! [`CycleGuard`] it serves small requests from a fixed, pre-faulted pool of blocks (an atomic
//! bitmap, no lock, no system call), and counts anything that would still reach the system heap.
//! Every run reports both counts; the tests assert that the heap count is zero and the pool never
//! runs dry. Outside a cycle, and on other threads, it is the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

const BLOCK: usize = 256;
const BLOCKS: usize = 64;

#[repr(C, align(64))]
struct Pool(UnsafeCell<[u8; BLOCK * BLOCKS]>);

// SAFETY: blocks are handed out exclusively through the `IN_USE` bitmap; no two owners ever
// share a block.
unsafe impl Sync for Pool {}

static POOL: Pool = Pool(UnsafeCell::new([0; BLOCK * BLOCKS]));
static IN_USE: AtomicU64 = AtomicU64::new(0);

static POOLED: AtomicU64 = AtomicU64::new(0);
static HEAP: AtomicU64 = AtomicU64::new(0);
static PEAK_IN_USE: AtomicU64 = AtomicU64::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

thread_local! {
    static IN_CYCLE: Cell<bool> = const { Cell::new(false) };
}

fn pool_base() -> usize {
    POOL.0.get() as usize
}

fn in_pool(ptr: *mut u8) -> Option<usize> {
    let offset = (ptr as usize).wrapping_sub(pool_base());
    (offset < BLOCK * BLOCKS).then_some(offset / BLOCK)
}

/// A free block, if one is left.
fn take_block() -> Option<*mut u8> {
    let mut used = IN_USE.load(Ordering::Acquire);
    loop {
        if used == u64::MAX {
            return None;
        }
        let i = (!used).trailing_zeros() as usize;
        match IN_USE.compare_exchange_weak(used, used | (1 << i), Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => {
                PEAK_IN_USE.fetch_max(u64::from((used | (1 << i)).count_ones()), Ordering::Relaxed);
                return Some((pool_base() + i * BLOCK) as *mut u8);
            }
            Err(now) => used = now,
        }
    }
}

#[inline]
fn in_cycle() -> bool {
    IN_CYCLE.try_with(Cell::get).unwrap_or(false)
}

/// Serves cycle threads from the pool; everything else from the system allocator.
#[derive(Debug)]
pub struct CycleAllocator;

// SAFETY: pool blocks are 256 bytes aligned to 64, handed to at most one owner at a time (the
// bitmap), and returned only by `dealloc` of a pointer inside the pool; all other requests are
// forwarded to `System` unchanged.
unsafe impl GlobalAlloc for CycleAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if in_cycle() {
            if layout.size() <= BLOCK
                && layout.align() <= 64
                && let Some(block) = take_block()
            {
                POOLED.fetch_add(1, Ordering::Relaxed);
                return block;
            }
            HEAP.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as this method's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match in_pool(ptr) {
            Some(i) => {
                IN_USE.fetch_and(!(1u64 << i), Ordering::AcqRel);
            }
            // SAFETY: not a pool block, so it came from `System` with this layout.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if in_pool(ptr).is_none() && !in_cycle() {
            // SAFETY: a system block, resized outside the cycle.
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        // SAFETY: `new_size` with the old alignment is a valid layout (the caller's contract).
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: allocate, copy the smaller of the two sizes, free the old block.
        unsafe {
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
            new
        }
    }
}

impl CycleAllocator {
    /// Called once by the binary that installs the allocator, so reports can trust the counts.
    pub fn mark_installed() {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

/// Marks the current thread as running the cycle while alive.
#[derive(Debug)]
pub struct CycleGuard(());

impl CycleGuard {
    pub fn enter() -> Self {
        IN_CYCLE.with(|c| c.set(true));
        Self(())
    }
}

impl Drop for CycleGuard {
    fn drop(&mut self) {
        IN_CYCLE.with(|c| c.set(false));
    }
}

/// Allocation counts of the cycles so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleAllocations {
    /// Requests that reached the system heap (the figure that must be zero).
    pub heap: u64,
    /// Requests served from the fixed pool (iceoryx2's per-sample chunk state).
    pub pooled: u64,
    /// Most pool blocks in use at once, of [`CycleAllocations::POOL_BLOCKS`].
    pub pool_peak: u64,
}

impl CycleAllocations {
    pub const POOL_BLOCKS: u64 = BLOCKS as u64;

    /// The counts since `earlier`.
    pub fn since(self, earlier: Self) -> Self {
        Self { heap: self.heap - earlier.heap, pooled: self.pooled - earlier.pooled, pool_peak: self.pool_peak }
    }
}

/// The counts so far, or `None` if the cycle allocator is not installed.
pub fn cycle_allocations() -> Option<CycleAllocations> {
    INSTALLED.load(Ordering::Relaxed).then(|| CycleAllocations {
        heap: HEAP.load(Ordering::Relaxed),
        pooled: POOLED.load(Ordering::Relaxed),
        pool_peak: PEAK_IN_USE.load(Ordering::Relaxed),
    })
}
