//! Large arrays for the CPU path. A fresh 40 MB array costs ten thousand page faults when
//! first written; on Linux, asking for transparent huge pages (`madvise(MADV_HUGEPAGE)`,
//! which the kernel honours when THP is set to `madvise` or `always`) cuts that 512-fold.
//! Elsewhere, or when the kernel declines, this is an ordinary `vec!`.

/// A vector of `n` copies of `value`, backed by huge pages where the system allows.
pub fn filled<T: Copy>(n: usize, value: T) -> Vec<T> {
    let mut v = reserved(n);
    v.resize(n, value);
    v
}

/// An empty vector with room for `n` values, backed by huge pages where the system allows
/// (for a reader to fill without writing zeros first).
pub fn reserved<T>(n: usize) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(n);
    advise_huge(v.as_mut_ptr().cast::<u8>(), n * std::mem::size_of::<T>());
    v
}

#[cfg(target_os = "linux")]
fn advise_huge(ptr: *mut u8, bytes: usize) {
    const HUGE: usize = 2 << 20;
    if bytes < 4 * HUGE {
        return;
    }
    let start = (ptr as usize).next_multiple_of(HUGE);
    let end = (ptr as usize + bytes) / HUGE * HUGE;
    if end > start {
        // SAFETY: the range lies inside this vector's own allocation, not yet initialised;
        // madvise only changes how the kernel backs those pages.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_ptr: *mut u8, _bytes: usize) {}

/// Makes large blocks go back to the system when freed, and keeps small ones for reuse.
/// glibc's allocator raises its mmap threshold after the first large free (up to 32 MiB),
/// so later arrays below it come from the heap and stay resident after they are freed: a
/// job's grid, freed before its scores are copied, would still count in the peak. A fixed
/// threshold of 4 MiB keeps every large array in its own mapping. Below it, a reader's
/// batches (1.5 MiB of coordinates every 65,536 points) are reused from the heap instead
/// of being mapped, faulted in and unmapped again each time: the heap keeps up to 32 MiB
/// free at its top before trimming (an out-of-core run paid ~4 page faults a point for
/// them). Call once at start (the command line does); a no-op off glibc.
pub fn release_large_blocks() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before the work starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 4 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 32 << 20);
    }
}
