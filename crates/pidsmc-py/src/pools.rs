//! The worker pool of batch calls, built once per thread count and kept.
//!
//! Building a rayon pool spawns its threads: 0.1-0.15 ms a call on the
//! reference VM, most of a small batch's call (a 10-step `run_batch` of
//! one sample took 0.24 ms) and a sixth of a 64-sample `validate_batch`.
//! The last pool is kept for the next call with the same thread count (a
//! sweep's calls all ask for the same). After a fork (multiprocessing's
//! default on Linux) the child holds the parent's pool but none of its
//! threads, so a pool is only used in the process that built it, and a
//! parent's pool in a child is left alone, never dropped (its drop would
//! signal threads that are not there).

use std::sync::{Arc, Mutex};

use rayon::{ThreadPool, ThreadPoolBuildError, ThreadPoolBuilder};

struct Kept {
    pid: u32,
    threads: usize,
    pool: Arc<ThreadPool>,
}

static KEPT: Mutex<Option<Kept>> = Mutex::new(None);

/// A pool of `threads` workers (0: rayon's default, `RAYON_NUM_THREADS`
/// or one per CPU), the kept one if it matches.
pub fn pool(threads: usize) -> Result<Arc<ThreadPool>, ThreadPoolBuildError> {
    let pid = std::process::id();
    let lock = || KEPT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(k) = lock().as_ref() {
        if k.pid == pid && k.threads == threads {
            return Ok(Arc::clone(&k.pool));
        }
    }
    // Built without the lock held, so a fork meanwhile cannot leave the
    // child a lock that nobody releases for long.
    let pool = Arc::new(ThreadPoolBuilder::new().num_threads(threads).build()?);
    let old = lock().replace(Kept {
        pid,
        threads,
        pool: Arc::clone(&pool),
    });
    if let Some(old) = old {
        if old.pid != pid {
            std::mem::forget(old);
        }
    }
    Ok(pool)
}
