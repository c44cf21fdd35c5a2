//! The system allocator, asking Linux for transparent huge pages on large
//! blocks (the particle and pair arrays of a big system).
//!
//! The pair loop reads the second particle of every pair and adds onto its
//! force at effectively random places in arrays of tens to hundreds of
//! megabytes. With 4 KiB pages the processor's translation cache covers a
//! few megabytes, so at 30,000 spheres and beyond most of those accesses
//! also miss it; a 2 MiB page covers 512 times as much. This machine's
//! kernel gives huge pages only where the program asks (`madvise` mode of
//! `/sys/kernel/mm/transparent_hugepage/enabled`), so every block of at
//! least [`HUGE_BLOCK`] bytes is advised with `MADV_HUGEPAGE` (its whole
//! 2 MiB-aligned interior) as soon as it is allocated, before it is
//! touched. Where the kernel has no transparent huge pages the advice is
//! refused and nothing changes; the values computed never depend on it.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks from this size on are advised (bytes).
pub const HUGE_BLOCK: usize = 4 << 20;
/// A transparent huge page (bytes, x86-64 and aarch64 with 4 KiB base pages).
const HUGE_PAGE: usize = 2 << 20;

/// [`System`], with `MADV_HUGEPAGE` on large blocks (module doc).
pub struct HugePageAllocator;

/// The whole huge pages inside the block `[start, start + size)` (byte
/// addresses, `begin..end`), or `None` for a block below [`HUGE_BLOCK`].
pub fn advised_range(start: usize, size: usize) -> Option<std::ops::Range<usize>> {
    if size < HUGE_BLOCK {
        return None;
    }
    let begin = start.next_multiple_of(HUGE_PAGE);
    let end = (start + size) / HUGE_PAGE * HUGE_PAGE;
    (end > begin).then_some(begin..end)
}

/// Advise the huge pages inside a block just allocated.
fn advise(block: *mut u8, size: usize) {
    if block.is_null() {
        return;
    }
    if let Some(range) = advised_range(block as usize, size) {
        // SAFETY: the range lies inside a block this allocator just handed
        // out; madvise with MADV_HUGEPAGE changes no contents, and a
        // failure (no THP in this kernel) is harmless and ignored.
        unsafe {
            libc::madvise(
                range.start as *mut libc::c_void,
                range.len(),
                libc::MADV_HUGEPAGE,
            );
        }
    }
}

// SAFETY: every call is forwarded to `System` unchanged; `advise` only
// gives the kernel a hint about pages of the block returned.
unsafe impl GlobalAlloc for HugePageAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let block = unsafe { System.alloc(layout) };
        advise(block, layout.size());
        block
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let block = unsafe { System.alloc_zeroed(layout) };
        advise(block, layout.size());
        block
    }

    unsafe fn dealloc(&self, block: *mut u8, layout: Layout) {
        unsafe { System.dealloc(block, layout) }
    }

    unsafe fn realloc(&self, block: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let moved = unsafe { System.realloc(block, layout, new_size) };
        advise(moved, new_size);
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The advised range is whole huge pages inside the block, and a block
    /// of at least two huge pages always holds one whatever its alignment.
    #[test]
    fn the_advised_range_is_whole_huge_pages_inside_the_block() {
        for start in [
            0,
            1,
            4096,
            HUGE_PAGE - 16,
            HUGE_PAGE,
            3 * HUGE_PAGE + 12_345,
        ] {
            for size in [HUGE_BLOCK, HUGE_BLOCK + 1, 5 * HUGE_PAGE + 77] {
                let range = advised_range(start, size).expect("a large block");
                assert_eq!(range.start % HUGE_PAGE, 0);
                assert_eq!(range.end % HUGE_PAGE, 0);
                assert!(range.start >= start && range.end <= start + size);
                // at most one partial page is left at each end
                assert!(range.start - start < HUGE_PAGE && start + size - range.end < HUGE_PAGE);
            }
            assert_eq!(advised_range(start, HUGE_BLOCK - 1), None);
        }
    }

    /// A large vector from the allocator holds what was written to it,
    /// across a growth (realloc) of the advised block.
    #[test]
    fn large_blocks_keep_their_contents() {
        let layout = Layout::array::<u64>(HUGE_BLOCK / 8 + 100).expect("layout");
        let allocator = HugePageAllocator;
        unsafe {
            let block = allocator.alloc_zeroed(layout) as *mut u64;
            assert!(!block.is_null());
            let n = layout.size() / 8;
            assert!((0..n).all(|k| *block.add(k) == 0));
            for k in 0..n {
                *block.add(k) = k as u64 * 3;
            }
            let grown = allocator.realloc(block as *mut u8, layout, 2 * layout.size()) as *mut u64;
            assert!((0..n).all(|k| *grown.add(k) == k as u64 * 3));
            let grown_layout =
                Layout::from_size_align(2 * layout.size(), layout.align()).expect("layout");
            allocator.dealloc(grown as *mut u8, grown_layout);
        }
    }
}
