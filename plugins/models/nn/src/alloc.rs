//! The model plugins' own caching allocator (with the `mimalloc` feature, on in both model
//! plugins by default).
//!
//! Training churns through many large temporaries per step; glibc's malloc serves each from fresh
//! `mmap`ed pages and returns them on free, so much of a step went to page faults. Declared here,
//! the allocator is the global one of every cdylib that links this crate; each plugin gets its
//! own instance, which is fine because the ABI copies everything that crosses it and each side
//! frees its own memory. `local_dynamic_tls`: mimalloc's thread-locals must work in a `dlopen`ed
//! library. mimalloc v2, not v3: v3 crashes in a `dlopen`ed library once the thread that first
//! used it has exited (SIGSEGV in `_mi_subproc` from `mi_thread_init`).

#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `mi_option_purge_delay` in mimalloc v2's option enum (the crate exports no constant for it).
#[cfg(feature = "mimalloc")]
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Turns off mimalloc's purging of freed memory back to the OS (which otherwise still refaults
/// most large temporaries: the heap keeps its peak size), unless the environment variable
/// `MIMALLOC_PURGE_DELAY` set it. Idempotent and cheap; a no-op without the feature. The model
/// factories call it.
pub fn tune_allocator() {
    #[cfg(feature = "mimalloc")]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            // SAFETY: plain option getters/setters of the statically linked mimalloc. 10 ms is
            // v2's default for this option: a guard against a renumbered enum in another version.
            unsafe {
                if libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) == 10 {
                    libmimalloc_sys::mi_option_set_default(MI_OPTION_PURGE_DELAY, -1);
                }
            }
        });
    }
}
