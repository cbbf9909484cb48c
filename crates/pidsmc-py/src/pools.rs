//! The worker pools of long calls, built once and lent out again.
//!
//! Building a rayon pool spawns its threads, and on the reference VM a
//! thread's spawn and join took about 70 us: with a pool built per call
//! and a thread spawned per call to run the work off the waiting one
//! ([`crate::interrupt::enter`]), a 10-step `run_batch` of one sample
//! took 0.24 ms, and a sixth of a 64-sample `validate_batch` was that.
//! A call now borrows an idle pool of its thread count ([`lease`]) and
//! gives it back when it ends: a sweep's calls all ask for the same
//! count, `simulate` for one thread. A pool is lent to one call at a
//! time, so calls from several Python threads (the GIL is released) run
//! side by side on pools of their own, as they did when each built one.
//!
//! After a fork (multiprocessing's default on Linux) the child holds the
//! parent's idle pools but none of their threads, so a pool is only lent
//! in the process that built it, and a parent's pool in a child is left
//! alone, never dropped (its drop would signal threads that are not
//! there).

use std::sync::Mutex;

use pyo3::PyResult;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// How many idle pools are kept (each holds sleeping threads).
const KEEP: usize = 4;

struct Idle {
    pid: u32,
    threads: usize,
    pool: ThreadPool,
}

/// The idle pools, least recently returned first.
static IDLE: Mutex<Vec<Idle>> = Mutex::new(Vec::new());

/// The idle pools, those of a parent process dropped from the list
/// without their drop.
fn idle(pid: u32) -> std::sync::MutexGuard<'static, Vec<Idle>> {
    let mut idle = IDLE.lock().unwrap_or_else(|e| e.into_inner());
    if idle.first().is_some_and(|p| p.pid != pid) {
        for p in idle.drain(..) {
            std::mem::forget(p);
        }
    }
    idle
}

/// A pool lent to one call; back to the idle ones when dropped.
pub struct Lease {
    threads: usize,
    pool: Option<ThreadPool>,
}

impl std::ops::Deref for Lease {
    type Target = ThreadPool;

    fn deref(&self) -> &ThreadPool {
        self.pool.as_ref().expect("a lease holds its pool until dropped")
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        let Some(pool) = self.pool.take() else { return };
        let pid = std::process::id();
        let mut idle = idle(pid);
        idle.push(Idle {
            pid,
            threads: self.threads,
            pool,
        });
        if idle.len() > KEEP {
            idle.remove(0);
        }
    }
}

/// A pool of `threads` workers (0: rayon's default, `RAYON_NUM_THREADS`
/// or one per CPU, as it was when the pool was built): an idle one if
/// there is one, else a new one (a `RuntimeError` if its threads cannot
/// be spawned).
pub fn lease(threads: usize) -> PyResult<Lease> {
    let pid = std::process::id();
    let found = {
        let mut idle = idle(pid);
        idle.iter()
            .rposition(|p| p.threads == threads)
            .map(|i| idle.remove(i).pool)
    };
    let pool = match found {
        Some(pool) => pool,
        // Built without the lock held, so a fork meanwhile cannot leave
        // the child a lock that nobody releases for long.
        None => ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?,
    };
    Ok(Lease {
        threads,
        pool: Some(pool),
    })
}
