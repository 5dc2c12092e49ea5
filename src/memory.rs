//! The process's allocator, and how it keeps memory between frame pairs.
//!
//! Every frame pair allocates and frees tens of megabytes (clouds, z-buffer,
//! label images). glibc's malloc handed that memory back to the kernel and
//! took the page faults again on the next pair (a tenth of the analysis
//! time); mimalloc keeps it in its arenas. Declared here, in the library, so
//! the daemon, its tests and its benchmarks all run on the same allocator.

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `mi_option_purge_delay` in mimalloc's `mi_option_e` (mimalloc.h): how
/// long freed memory stays committed before it is returned to the kernel.
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Never return freed memory to the kernel: the next frame pair needs the
/// same buffers again, and re-faulting them (the kernel clears each 2 MiB
/// transparent huge page first) cost 10-20% of the analysis and of the
/// threaded pipeline (`cargo bench --bench pipeline`, A/B against
/// mimalloc's default delay). The process then stays at its peak working
/// set, which a pipeline of bounded queues keeps bounded. Call it first
/// thing in `main`.
pub fn keep_freed_memory() {
    // SAFETY: mi_option_set only stores an integer in mimalloc's option table.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn purge_delay_is_the_option_set() {
        // SAFETY: reads an integer from mimalloc's option table.
        let get = || unsafe { libmimalloc_sys::mi_option_get(super::MI_OPTION_PURGE_DELAY) };
        // mimalloc 3's default purge delay is 1000 ms: reading it at this
        // index shows the index is the right option.
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
            assert_eq!(get(), 1000, "option 15 is not mimalloc's purge_delay");
        }
        super::keep_freed_memory();
        assert_eq!(get(), -1);
    }
}
