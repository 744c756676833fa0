//! Large code buffers backed by transparent huge pages where the kernel allows it.
//!
//! An open query at a million shapes reads 432 MB of codes once; with 4 KiB pages one core
//! streams about 12 GB/s here, with 2 MiB pages about 15 GB/s (the TLB stops missing).
//! Linux's default THP mode is `madvise`, so the buffer has to ask. Elsewhere, or when the
//! kernel refuses, the buffer is an ordinary one: only speed depends on this.

/// Below this a buffer gains nothing from huge pages (a few of them at most).
const MIN_BYTES: usize = 8 << 20;

/// An empty `Vec<u8>` with room for `len` bytes, whose pages are asked to be huge before
/// anything touches them.
pub(crate) fn buffer(len: usize) -> Vec<u8> {
    let v: Vec<u8> = Vec::with_capacity(len);
    #[cfg(target_os = "linux")]
    if len >= MIN_BYTES {
        advise(v.as_ptr() as usize, v.capacity());
    }
    v
}

/// `madvise(MADV_HUGEPAGE)` on the whole 2 MiB pages inside `[start, start + len)`. The
/// result is ignored: a refusal (THP off, an old kernel) leaves ordinary pages.
#[cfg(target_os = "linux")]
fn advise(start: usize, len: usize) {
    const HUGE: usize = 2 << 20;
    let first = start.next_multiple_of(HUGE);
    let end = (start + len) / HUGE * HUGE;
    if end > first {
        // SAFETY: [first, end) lies inside the allocation just made, which this process
        // owns; MADV_HUGEPAGE only changes how the kernel backs it, never its contents.
        unsafe {
            libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_buffer_is_empty_with_the_room_asked() {
        for len in [0, 10, super::MIN_BYTES + 12345] {
            let mut v = super::buffer(len);
            assert!(v.is_empty() && v.capacity() >= len);
            v.resize(len, 7);
            assert!(v.iter().all(|&b| b == 7));
        }
    }
}
