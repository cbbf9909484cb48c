//! The one way every long call runs: off the GIL, stoppable by Ctrl-C.
//!
//! As polars' `enter_polars`: the work runs on another thread with the GIL
//! released while the calling thread waits on a channel and, every
//! [`POLL`], asks Python for pending signals; a Ctrl-C sets the stop flag
//! that the core polls (per sample and every 8192 RK4 steps inside a run,
//! see `dynamics::sweep`), so the work ends early and the caller decides
//! what to keep. `simulate`, `run_batch` and `validate_batch` all use it.
//! The other thread is a worker of the pool lent to the call
//! ([`crate::pools`]), not a new one: a thread's spawn and join cost
//! about 70 us on the reference VM.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;
use rayon::ThreadPool;

/// How often the waiting thread checks for signals.
pub const POLL: Duration = Duration::from_millis(20);

/// Run `work(stop)` on a worker of `pool` with the GIL released; return
/// its result and whether a Ctrl-C (or another signal whose handler
/// raised) asked it to stop. The signal's exception is consumed here: the
/// caller raises `KeyboardInterrupt` itself once it has kept what
/// finished. Inside `work`, `pool.install` runs in place (it is already on
/// the pool).
pub fn enter<T: Send>(
    py: Python<'_>,
    pool: &ThreadPool,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> (T, bool) {
    let stop = AtomicBool::new(false);
    let out = py.detach(|| {
        pool.in_place_scope(|s| {
            // The result arrives on a channel, so the wait ends as soon as
            // the work does (a sleep loop would round every call up to POLL).
            let (tx, rx) = mpsc::channel();
            let (stop, work) = (&stop, work);
            s.spawn(move |_| {
                let _ = tx.send(work(stop));
            });
            loop {
                match rx.recv_timeout(POLL) {
                    Ok(out) => return out,
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if Python::attach(|py| py.check_signals().is_err()) {
                            stop.store(true, Ordering::Relaxed);
                        }
                    }
                    // rayon re-raises the worker's panic when the scope ends.
                    Err(mpsc::RecvTimeoutError::Disconnected) => panic!("worker thread panicked"),
                }
            }
        })
    });
    let stopped = stop.load(Ordering::Relaxed);
    (out, stopped)
}

/// [`enter`] on a lent one-thread pool: a single run (`simulate`).
pub fn enter_alone<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<(T, bool)> {
    let pool = crate::pools::lease(1)?;
    Ok(enter(py, &pool, work))
}

/// `KeyboardInterrupt` with a message.
pub fn interrupted(what: &str) -> PyErr {
    pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("{what} interrupted"))
}
