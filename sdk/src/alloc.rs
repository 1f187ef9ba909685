//! The plugins' memory allocator in wasm (feature `cached-alloc`, on by default): freed blocks
//! of up to 64 KiB stay in free lists, one per power-of-two size class, and the next request
//! of that class takes one back — a few instructions instead of a trip through wasi-libc's
//! dlmalloc, which took about a tenth of the RBF policy's `moments` in the sandbox (its
//! matrices are fresh allocations on every call; `tests/examples/policy_calls.rs` counts it).
//!
//! Larger blocks and alignments above 16 bytes go to dlmalloc directly. Blocks in the lists
//! are not given back to dlmalloc, which never shrinks a wasm memory either: the memory a
//! plugin holds is at most twice its peak live bytes per class, and the sandbox's memory cap
//! bounds it as before. Only for wasm without threads (`wasm32-wasip2`), where the lists need
//! no lock; elsewhere (native tests) the system allocator stays. A plugin that brings its own
//! `#[global_allocator]` turns the feature off (`default-features = false`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::UnsafeCell;

/// Smallest class: 16 bytes (2^4), the largest alignment served.
const MIN_SHIFT: u32 = 4;
/// Largest class: 64 KiB.
const MAX_SHIFT: u32 = 16;
const CLASSES: usize = (MAX_SHIFT - MIN_SHIFT + 1) as usize;
const ALIGN: usize = 1 << MIN_SHIFT;

/// Free lists of blocks, one per size class 2^(MIN_SHIFT + c); each free block holds the
/// address of the next in its first word.
pub struct Cached {
    heads: UnsafeCell<[*mut u8; CLASSES]>,
}

// SAFETY: built only for wasm without the `atomics` feature, where a program has one thread.
unsafe impl Sync for Cached {}

impl Cached {
    pub const fn new() -> Self {
        Cached {
            heads: UnsafeCell::new([std::ptr::null_mut(); CLASSES]),
        }
    }
}

impl Default for Cached {
    fn default() -> Self {
        Self::new()
    }
}

/// The class of a request (None: served by the system allocator).
#[inline]
fn class(l: &Layout) -> Option<usize> {
    if l.align() > ALIGN || l.size() > 1 << MAX_SHIFT {
        return None;
    }
    let size = l.size().max(ALIGN).next_power_of_two();
    Some((size.trailing_zeros() - MIN_SHIFT) as usize)
}

/// The layout of a class's blocks.
#[inline]
fn block(c: usize) -> Layout {
    // SAFETY: a power of two up to 64 KiB with alignment 16 is a valid layout.
    unsafe { Layout::from_size_align_unchecked(1 << (c as u32 + MIN_SHIFT), ALIGN) }
}

unsafe impl GlobalAlloc for Cached {
    #[inline]
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let Some(c) = class(&l) else {
            // SAFETY: the caller's layout, as `GlobalAlloc::alloc` requires.
            return unsafe { System.alloc(l) };
        };
        // SAFETY: one thread (see `Sync`), and no call below re-enters this allocator while
        // the list is borrowed.
        let heads = unsafe { &mut *self.heads.get() };
        let p = heads[c];
        if p.is_null() {
            // SAFETY: a non-zero block layout.
            unsafe { System.alloc(block(c)) }
        } else {
            // SAFETY: a free block of this class holds the next one's address.
            heads[c] = unsafe { *(p as *mut *mut u8) };
            p
        }
    }

    #[inline]
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        let Some(c) = class(&l) else {
            // SAFETY: p came from `System.alloc(l)` above.
            return unsafe { System.dealloc(p, l) };
        };
        // SAFETY: one thread; p is a block of class c (at least 16 bytes, aligned to 16), which
        // the caller no longer uses.
        unsafe {
            let heads = &mut *self.heads.get();
            *(p as *mut *mut u8) = heads[c];
            heads[c] = p;
        }
    }

    #[inline]
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller guarantees a valid new size for this alignment.
        let new = unsafe { Layout::from_size_align_unchecked(new_size, l.align()) };
        let c = class(&l);
        if c.is_some() && c == class(&new) {
            return p;
        }
        if c.is_none() && class(&new).is_none() {
            // SAFETY: p came from `System.alloc(l)`; the new layout is again the system's.
            return unsafe { System.realloc(p, l, new_size) };
        }
        // SAFETY: as `GlobalAlloc::realloc`'s default: a fresh block, the common prefix
        // copied, the old block freed.
        unsafe {
            let q = self.alloc(new);
            if !q.is_null() {
                std::ptr::copy_nonoverlapping(p, q, l.size().min(new_size));
                self.dealloc(p, l);
            }
            q
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_cover_sizes_and_alignments() {
        let l = |s, a| Layout::from_size_align(s, a).unwrap();
        assert_eq!(class(&l(1, 1)), Some(0));
        assert_eq!(class(&l(16, 8)), Some(0));
        assert_eq!(class(&l(17, 8)), Some(1));
        assert_eq!(class(&l(2416, 8)), Some(8)); // 302 f64: 4 KiB
        assert_eq!(class(&l(1 << 16, 8)), Some(CLASSES - 1));
        assert_eq!(class(&l((1 << 16) + 1, 8)), None);
        assert_eq!(class(&l(64, 32)), None);
    }

    #[test]
    fn blocks_are_reused_and_keep_their_contents_through_realloc() {
        let a = Cached::new();
        let l = Layout::from_size_align(24, 8).unwrap();
        unsafe {
            let p = a.alloc(l);
            assert!(!p.is_null() && p as usize % ALIGN == 0);
            a.dealloc(p, l);
            let q = a.alloc(Layout::from_size_align(30, 8).unwrap());
            assert_eq!(p, q, "a freed block of the class is taken back");
            for i in 0..30 {
                *q.add(i) = i as u8;
            }
            // within the class: the same block; beyond it: a copy
            let l30 = Layout::from_size_align(30, 8).unwrap();
            assert_eq!(a.realloc(q, l30, 32), q);
            let r = a.realloc(q, Layout::from_size_align(32, 8).unwrap(), 5000);
            assert!((0..30).all(|i| *r.add(i) == i as u8));
            let big = a.realloc(r, Layout::from_size_align(5000, 8).unwrap(), 1 << 20);
            assert!((0..30).all(|i| *big.add(i) == i as u8));
            a.dealloc(big, Layout::from_size_align(1 << 20, 8).unwrap());
        }
    }
}
