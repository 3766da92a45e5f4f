//! The global allocator of the stack's real-time processes (the controller daemon, the bridge): the
//! real-time thread's small allocations come from a fixed, pre-faulted pool instead of the system
//! allocator.
//!
//! Why: our code allocates nothing on the controller's loop thread, but iceoryx2 0.10 allocates one small
//! reference-counted loan record per published sample (`Publisher::loan_uninit` ->
//! `ChunkMutSharedState::new`, freed on send) and per response. A system allocator may take a lock,
//! grow the heap or fault a page; the pool cannot: a slot is taken and given back with one atomic
//! operation on a bitmap, and every page of the pool was written before the loop started.
//!
//! Only threads that called [`serve_this_thread`] take slots; any thread may free one (the address
//! says where a block came from). An allocation the pool cannot serve (too large, over-aligned, or
//! the pool exhausted) goes to the inner allocator and is counted in [`fallbacks`], which the
//! daemon reports, so a regression is seen and not silent.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::Once;
use std::sync::atomic::{AtomicU64, Ordering};

/// Bytes per slot; also the largest alignment served. iceoryx2 0.10 allocates ~50 bytes per loan,
/// 328 bytes when a new request-response client connects and 960 bytes when a new peer joins a
/// publish-subscribe service; a page per slot leaves room for what other versions may need.
pub const SLOT_BYTES: usize = 4096;
/// Slots in the pool (two bitmap words, 512 KiB): a cycle holds a few records at once, and each
/// connection to a peer keeps a few for its lifetime.
pub const SLOTS: usize = 128;

const WORDS: usize = SLOTS / 64;
const PAGE: usize = 4096;

#[repr(C, align(4096))]
struct Arena(UnsafeCell<[u8; SLOT_BYTES * SLOTS]>);

// SAFETY: a slot's bytes are only touched by the holder of its bitmap bit.
unsafe impl Sync for Arena {}

static ARENA: Arena = Arena(UnsafeCell::new([0; SLOT_BYTES * SLOTS]));
static USED: [AtomicU64; WORDS] = [const { AtomicU64::new(0) }; WORDS];
static FALLBACKS: AtomicU64 = AtomicU64::new(0);
static FALLBACK_MAX_BYTES: AtomicU64 = AtomicU64::new(0);
static PREFAULT: Once = Once::new();

thread_local! {
    static SERVED: Cell<bool> = const { Cell::new(false) };
}

/// Makes the calling thread's small allocations come from the pool (call once, at start-up, on
/// the real-time thread, once its ports are open). The first call writes every page of the pool so
/// that no slot faults later.
pub fn serve_this_thread() {
    PREFAULT.call_once(|| {
        let base = ARENA.0.get().cast::<u8>();
        for offset in (0..SLOT_BYTES * SLOTS).step_by(PAGE) {
            // SAFETY: in bounds; no slot is in use yet (no thread is served before this returns),
            // and a volatile write keeps the store that faults the page in.
            unsafe { base.add(offset).write_volatile(0) };
        }
    });
    SERVED.with(|s| s.set(true));
}

/// Allocations on served threads that had to go to the inner allocator.
pub fn fallbacks() -> u64 {
    FALLBACKS.load(Ordering::Relaxed)
}

/// The largest allocation that went past the pool, bytes.
pub fn largest_fallback_bytes() -> u64 {
    FALLBACK_MAX_BYTES.load(Ordering::Relaxed)
}

/// Slots in use now.
pub fn slots_in_use() -> u32 {
    USED.iter().map(|w| w.load(Ordering::Relaxed).count_ones()).sum()
}

fn served() -> bool {
    // `try_with`: the allocator may run while thread-locals are being torn down.
    SERVED.try_with(Cell::get).unwrap_or(false)
}

fn base() -> usize {
    ARENA.0.get() as usize
}

fn slot_of(ptr: *mut u8) -> Option<usize> {
    let offset = (ptr as usize).wrapping_sub(base());
    (offset < SLOT_BYTES * SLOTS).then_some(offset / SLOT_BYTES)
}

fn take() -> Option<*mut u8> {
    for (w, word) in USED.iter().enumerate() {
        let mut cur = word.load(Ordering::Relaxed);
        while cur != u64::MAX {
            let bit = (!cur).trailing_zeros() as usize;
            match word.compare_exchange_weak(cur, cur | 1 << bit, Ordering::Acquire, Ordering::Relaxed) {
                Ok(_) => return Some((base() + (w * 64 + bit) * SLOT_BYTES) as *mut u8),
                Err(now) => cur = now,
            }
        }
    }
    None
}

fn give(slot: usize) {
    USED[slot / 64].fetch_and(!(1 << (slot % 64)), Ordering::Release);
}

/// The pool in front of an inner allocator (the system allocator in the daemon; tests wrap a
/// counting one to show that nothing reaches it).
pub struct PoolAllocator<A = System> {
    inner: A,
}

impl<A> PoolAllocator<A> {
    /// The pool in front of `inner`.
    pub const fn new(inner: A) -> Self {
        Self { inner }
    }
}

impl<A: GlobalAlloc> PoolAllocator<A> {
    fn pooled(&self, layout: Layout) -> Option<*mut u8> {
        if !served() {
            return None;
        }
        if layout.size() <= SLOT_BYTES
            && layout.align() <= SLOT_BYTES
            && let Some(p) = take()
        {
            return Some(p);
        }
        FALLBACKS.fetch_add(1, Ordering::Relaxed);
        FALLBACK_MAX_BYTES.fetch_max(layout.size() as u64, Ordering::Relaxed);
        None
    }
}

// SAFETY: pool blocks are SLOT_BYTES-aligned slots of SLOT_BYTES bytes owned through the bitmap
// until freed; everything else is the inner allocator's.
unsafe impl<A: GlobalAlloc> GlobalAlloc for PoolAllocator<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        match self.pooled(layout) {
            Some(p) => p,
            // SAFETY: forwarded with the caller's layout.
            None => unsafe { self.inner.alloc(layout) },
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        match self.pooled(layout) {
            Some(p) => {
                // SAFETY: the slot holds at least `layout.size()` bytes.
                unsafe { p.write_bytes(0, layout.size()) };
                p
            }
            // SAFETY: forwarded with the caller's layout.
            None => unsafe { self.inner.alloc_zeroed(layout) },
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match slot_of(ptr) {
            Some(slot) => give(slot),
            // SAFETY: not a pool block, so the inner allocator's, with the layout it was given.
            None => unsafe { self.inner.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let Some(slot) = slot_of(ptr) else {
            // The inner allocator's block stays with it (it may grow in place).
            if served() {
                FALLBACKS.fetch_add(1, Ordering::Relaxed);
                FALLBACK_MAX_BYTES.fetch_max(new_size as u64, Ordering::Relaxed);
            }
            // SAFETY: the inner allocator's block, forwarded unchanged.
            return unsafe { self.inner.realloc(ptr, layout, new_size) };
        };
        if new_size <= SLOT_BYTES {
            return ptr;
        }
        // A pool block growing out of its slot: move it.
        // SAFETY: `new_size` with the old alignment is a valid layout (the caller guarantees it).
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: a fresh block of the new layout; both are valid for the old, smaller length.
        unsafe {
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size());
                give(slot);
            }
            new
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    static POOL: PoolAllocator = PoolAllocator::new(System);

    /// The tests share the one pool: one at a time.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn taken(slot: usize) -> bool {
        USED[slot / 64].load(Ordering::Relaxed) & (1 << (slot % 64)) != 0
    }

    fn on_served_thread(f: impl FnOnce() + Send + 'static) {
        let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        std::thread::spawn(move || {
            serve_this_thread();
            f();
        })
        .join()
        .unwrap();
    }

    #[test]
    fn small_blocks_come_aligned_from_the_arena_and_go_back() {
        on_served_thread(|| {
            let l = Layout::from_size_align(48, 8).unwrap();
            // SAFETY: valid layouts; every block is freed with its layout.
            unsafe {
                let a = POOL.alloc(l);
                let b = POOL.alloc_zeroed(l);
                assert!(slot_of(a).is_some() && slot_of(b).is_some());
                assert_ne!(a, b);
                assert_eq!(a as usize % SLOT_BYTES, 0);
                assert!(std::slice::from_raw_parts(b, 48).iter().all(|&x| x == 0));
                a.write_bytes(0xAB, 48);
                let (sa, sb) = (slot_of(a).unwrap(), slot_of(b).unwrap());
                assert!(taken(sa) && taken(sb));
                POOL.dealloc(a, l);
                POOL.dealloc(b, l);
                assert!(!taken(sa) && !taken(sb), "freed slots are free again");
            }
        });
    }

    #[test]
    fn large_or_unserved_blocks_go_to_the_inner_allocator() {
        let small = Layout::from_size_align(16, 8).unwrap();
        // SAFETY: valid layout, freed with it.
        unsafe {
            let p = POOL.alloc(small);
            assert!(slot_of(p).is_none(), "an unserved thread never takes slots");
            POOL.dealloc(p, small);
        }
        on_served_thread(|| {
            let big = Layout::from_size_align(SLOT_BYTES + 1, 8).unwrap();
            let before = fallbacks();
            // SAFETY: valid layout, freed with it.
            unsafe {
                let p = POOL.alloc(big);
                assert!(slot_of(p).is_none());
                POOL.dealloc(p, big);
            }
            assert_eq!(fallbacks(), before + 1, "the fallback is counted");
        });
    }

    #[test]
    fn a_block_grows_out_of_its_slot_with_its_contents() {
        on_served_thread(|| {
            let l = Layout::from_size_align(64, 8).unwrap();
            // SAFETY: valid layouts; the block is freed with its last layout.
            unsafe {
                let p = POOL.alloc(l);
                for i in 0..64 {
                    p.add(i).write(i as u8);
                }
                let (inside, outside) = (SLOT_BYTES / 2, 2 * SLOT_BYTES);
                let same = POOL.realloc(p, l, inside);
                assert_eq!(same, p, "growing inside the slot keeps the block");
                let moved = POOL.realloc(same, Layout::from_size_align(inside, 8).unwrap(), outside);
                assert!(slot_of(moved).is_none());
                assert!((0..64).all(|i| *moved.add(i) == i as u8));
                POOL.dealloc(moved, Layout::from_size_align(outside, 8).unwrap());
            }
        });
    }
}
