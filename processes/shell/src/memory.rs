//! The heap of a graph process keeps what it frees: no trimming of the heap's top and no
//! `mmap` for large blocks (glibc's `M_TRIM_THRESHOLD` and `M_MMAP_MAX`), the memory setting of
//! a real-time Linux process. A solver that allocates and frees its matrices at every Newton
//! step (minimax-exact's barrier) otherwise has the kernel map and zero them again each time:
//! in a fresh process its N = 10 step took ~100 ms median with a quarter of the time in page
//! faults, against ~60 ms with freed memory kept (`cargo bench -p stack-mpc --bench minimax`
//! runs both). The price is that a process never hands memory back; the graph's processes have
//! working sets bounded by their config.

/// Keeps the memory this process frees from now on (all threads). False where the C library
/// has no such setting (not glibc) or refused it; the process then runs as before.
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; -1 is "never trim", 0 "never mmap".
        // Both set, whatever the first returns.
        let (trim, mmap) = unsafe {
            (
                libc::mallopt(libc::M_TRIM_THRESHOLD, -1),
                libc::mallopt(libc::M_MMAP_MAX, 0),
            )
        };
        trim == 1 && mmap == 1
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;

    /// Minor page faults of the calling thread so far.
    fn faults() -> i64 {
        // SAFETY: a zeroed rusage is valid, getrusage fills it.
        unsafe {
            let mut u: libc::rusage = std::mem::zeroed();
            libc::getrusage(libc::RUSAGE_THREAD, &mut u);
            u.ru_minflt
        }
    }

    /// Faults of five allocate-touch-free cycles of a 40 MiB block (above glibc's largest
    /// dynamic mmap threshold, 32 MiB, so by default each one is a fresh mapping).
    fn cycles() -> i64 {
        let f0 = faults();
        for _ in 0..5 {
            let mut v = vec![0u8; 40 << 20];
            for i in (0..v.len()).step_by(4096) {
                v[i] = 1;
            }
            std::hint::black_box(&v);
        }
        faults() - f0
    }

    /// Freed memory comes back without page faults. Negative control first, in this same
    /// process: by default every cycle maps its block afresh and faults it in (10 240 pages of
    /// 4 KiB each, fewer where the kernel backs it with huge pages; at least one per cycle).
    #[test]
    fn freed_memory_is_reused_without_page_faults() {
        let before = std::thread::spawn(cycles).join().unwrap();
        assert!(
            before >= 5,
            "the default allocator faulted only {before} pages"
        );
        assert!(keep_freed_memory());
        let after = std::thread::spawn(|| {
            cycles();
            cycles()
        })
        .join()
        .unwrap();
        assert!(
            after * 10 <= before,
            "{after} page faults with freed memory kept, {before} without"
        );
    }
}
