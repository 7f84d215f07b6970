//! Long computations with the GIL released that Ctrl-C stops promptly.
//!
//! The work runs on a worker thread; the calling thread waits for it with the GIL released
//! in slices of [`POLL`], and between slices reacquires the GIL to run Python's signal
//! handlers (`Python::check_signals`). When a handler raises (Ctrl-C: `KeyboardInterrupt`),
//! the cancel flag is set, which every run polls through `Observer::keep_going` once per PWM
//! period (5 ms of simulated time); the caller waits for the worker to wind down (a few
//! milliseconds) and re-raises the handler's exception. Other Python threads run freely
//! meanwhile: the GIL is only held for the signal check. [`run_with_poll`] also calls a hook
//! there (a sweep's progress callback); an exception it raises stops the work the same way.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use vlm_core::system::{Observer, Sample};

/// The name of the worker thread.
pub const WORKER_NAME: &str = "vlm-run";

/// How long the waiting thread sleeps between two signal checks.
const POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a worker thread ([`WORKER_NAME`]) with the GIL released; `work` gets the
/// cancel flag.
///
/// # Errors
///
/// The exception a signal handler raised (e.g. `KeyboardInterrupt`), after the work has
/// stopped; a `RuntimeError` if the worker thread could not be started or panicked.
pub fn run<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&AtomicBool) -> T + Send,
{
    run_with_poll(py, work, || Ok(()))
}

/// [`run`], calling `poll` (with the GIL) after each signal check while the work goes on.
///
/// # Errors
///
/// As [`run`]; also the error `poll` returned (the work is cancelled first, and `poll` is
/// not called again).
pub fn run_with_poll<T, F, P>(py: Python<'_>, work: F, mut poll: P) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&AtomicBool) -> T + Send,
    P: FnMut() -> PyResult<()>,
{
    let cancel = AtomicBool::new(false);
    let cancel = &cancel;
    std::thread::scope(|scope| {
        let (tx, mut rx) = mpsc::channel();
        // Named, so that the worker can be seen from outside (`/proc/PID/task/*/comm`): the
        // tests send Ctrl-C once it exists, i.e. once the work has started.
        let worker = std::thread::Builder::new()
            .name(WORKER_NAME.to_owned())
            .spawn_scoped(scope, move || {
                // The receiver may be gone if the caller bailed out; nothing to do then.
                let _ = tx.send(work(cancel));
            })
            .map_err(|e| PyRuntimeError::new_err(format!("vlm: cannot start the worker thread: {e}")))?;
        let mut interrupted: Option<PyErr> = None;
        loop {
            let (back, received) = py.detach(move || {
                let r = rx.recv_timeout(POLL);
                (rx, r)
            });
            rx = back;
            match received {
                Ok(value) => {
                    return match interrupted {
                        Some(e) => Err(e),
                        None => Ok(value),
                    };
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupted.is_none()
                        && let Err(e) = py.check_signals().and_then(|()| poll())
                    {
                        cancel.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    let message = match worker.join() {
                        Err(payload) => panic_message(payload.as_ref()),
                        Ok(()) => "worker thread ended without a result".to_owned(),
                    };
                    return Err(interrupted.unwrap_or_else(|| {
                        PyRuntimeError::new_err(format!("vlm internal error: {message}"))
                    }));
                }
            }
        }
    })
}

/// The message of a panic payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_owned()
    }
}

/// An observer that keeps nothing and stops when the flag is set.
pub struct Cancellable<'a> {
    /// The cancel flag.
    pub cancel: &'a AtomicBool,
}

impl Observer for Cancellable<'_> {
    fn sample(&mut self, _sample: &Sample) {}

    fn keep_going(&mut self) -> bool {
        !self.cancel.load(Ordering::Relaxed)
    }
}
