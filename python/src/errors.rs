//! Rust errors and panics as the Python exceptions `nsp.errors` defines.

use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// An exception of `nsp.errors` by class name, built with `args`.
fn raise<'py, A: pyo3::call::PyCallArgs<'py>>(py: Python<'py>, class: &str, args: A) -> PyErr {
    let made = py
        .import("nsp.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1(args));
    match made {
        Ok(value) => PyErr::from_value(value),
        Err(e) => e,
    }
}

/// `nsp.ModelError(message, path)`.
pub fn model_error(py: Python<'_>, e: &nsp::ModelError) -> PyErr {
    raise(py, "ModelError", (e.to_string(), e.path.clone()))
}

/// `nsp.ModelError` for a fault found outside the model's own validation.
pub fn bad_input(py: Python<'_>, path: &str, message: impl Into<String>) -> PyErr {
    model_error(py, &nsp::ModelError::new(path, message))
}

/// `nsp.SimulationError(message)`: an engine, growth or file fault.
pub fn simulation_error(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    raise(py, "SimulationError", (e.to_string(),))
}

/// `nsp.CheckpointError(message)`.
pub fn checkpoint_error(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    raise(py, "CheckpointError", (e.to_string(),))
}

/// The text of a panic's payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a Rust panic".into())
}

/// Runs `f`, turning a panic into `nsp.InternalError` (a bug of nsp's, with
/// its message) instead of the interpreter's crash or pyo3's PanicException.
pub fn guarded<T>(py: Python<'_>, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(internal_error(py, &*payload)),
    }
}

/// `nsp.InternalError` for a caught panic.
fn internal_error(py: Python<'_>, payload: &(dyn std::any::Any + Send)) -> PyErr {
    raise(
        py,
        "InternalError",
        (format!(
            "nsp internal error (please report): {}",
            panic_text(payload)
        ),),
    )
}

/// Runs `f` with the GIL released (other Python threads run meanwhile),
/// catching a panic inside it.
pub fn detached<T: Send, F: FnOnce() -> T + Send>(py: Python<'_>, f: F) -> PyResult<T> {
    let r = py.detach(move || catch_unwind(AssertUnwindSafe(f)));
    r.map_err(|p| internal_error(py, &*p))
}

/// A path argument, checked by `nsp._args.fspath` (the Python layer's own
/// check): a `str` or an `os.PathLike` giving one, not empty, no NUL;
/// `TypeError` or `nsp.ModelError` naming `name` otherwise.
pub fn path_arg(
    py: Python<'_>,
    name: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<std::path::PathBuf> {
    py.import("nsp._args")?
        .call_method1("fspath", (name, value))?
        .extract()
}

/// How often a long call polls for Ctrl-C while its work runs.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(20);

/// Runs `f` on a worker thread with the GIL released, like [`detached`],
/// while this thread checks for Ctrl-C (Python's signal handlers run only
/// here, on the main thread). On an exception from a signal handler
/// (`KeyboardInterrupt` for Ctrl-C) it raises `stop`, which `f` must read,
/// waits for `f` to end and returns that exception: a sweep stops its runs
/// under way without a row, keeps every finished one and can be resumed.
/// (A panic of `f` after the interrupt is dropped: the interrupt is what
/// the caller asked about.)
pub fn interruptible<T: Send, F: FnOnce() -> T + Send>(
    py: Python<'_>,
    stop: &nsp::interrupt::StopFlag,
    f: F,
) -> PyResult<T> {
    let (result, interrupt) = std::thread::scope(|s| {
        let worker = s.spawn(move || catch_unwind(AssertUnwindSafe(f)));
        let mut interrupt = None;
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(SIGNAL_POLL));
            if interrupt.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.request();
                    interrupt = Some(e);
                }
            }
        }
        // The worker caught its own panic, so join sees one only if the
        // catch itself failed.
        let result = worker.join().unwrap_or_else(Err);
        (result, interrupt)
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    result.map_err(|p| internal_error(py, &*p))
}
