//! How the process keeps the memory that a slider move frees.
//!
//! A move allocates and frees tens of megabytes of per-pixel and per-patch vectors (the
//! direct light, the bounces' irradiance, albedo and exitance per patch, the image). glibc's
//! malloc hands every block over 128 kB back to the system when it is freed (its own mapping,
//! or the heap's free top trimmed), so each page of the next move's vectors faults in afresh;
//! on the 2-core VM of `docs/benchmarks.md` the faults and the TLB shootdowns between the
//! cores that come with them took a third of the demo's warm bounce move. The binaries (the
//! CLI, the viewer, the benches that time moves) call [`keep_freed_memory`] once at start.

/// Keeps freed memory in the process for the next allocation instead of returning it to the
/// system: with glibc, blocks up to 32 MB (its largest setting) come from the heap, whose free
/// top is never trimmed, and the heap grows 64 MB at a time. Larger blocks (a real model's
/// weight table) keep their own mappings and are recycled by their owners
/// ([`crate::pipeline::relight::Relighter::recycle`]). The resident size then stays at its peak
/// instead of falling between moves. Elsewhere (other C libraries, other systems) nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes malloc's tuning parameters; called before or between
    // allocations it is sound at any time.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}
