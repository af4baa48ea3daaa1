//! `nsp._nsp.sweep_shard` and `sweep_merge`: one shard of a sweep, and the
//! merge of shard folders, for `nsp.sweep` (python/nsp/sweep.py), which
//! hands shards to any `concurrent.futures.Executor`. The GIL is released
//! while a shard runs, so threads of one process (a Dask cluster with
//! `processes=False`) run shards side by side.

use crate::errors::{bad_input, detached, guarded, interruptible, path_arg, simulation_error};
use nsp::record::outdir::OutDirError;
use nsp::sweep::{Shard, Spec, SweepError, SweepOptions};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyString};
use std::path::PathBuf;

/// The message of a fault for a Python caller: the shared Rust code words
/// some faults for the CLI (`--force`, `--out`), which `nsp.sweep` does not
/// have; those say what a Python caller can do instead.
fn python_message(e: &SweepError) -> String {
    match e {
        SweepError::OutDir(OutDirError::NotEmpty(p)) => format!(
            "output directory {} is not empty and holds no sweep: nsp.sweep writes into a new or \
             empty directory, or resumes the same sweep (same spec and shard) there; choose another \
             output directory",
            p.display()
        ),
        SweepError::OutDir(OutDirError::Busy { path, holder }) => format!(
            "output directory {} is in use by {holder}; wait for it to finish or choose another \
             output directory",
            path.display()
        ),
        SweepError::OutDir(OutDirError::NotNspOutput(p)) => format!(
            "{} does not look like nsp output (no manifest.json) and is not empty: choose another \
             output directory",
            p.display()
        ),
        SweepError::Input(m) if m.contains("holds another sweep or shard") => {
            let dir = m.split(" holds another sweep or shard").next().unwrap_or("");
            format!(
                "{dir} holds another sweep or shard (its sweep.json differs): nsp.sweep resumes only \
                 the same sweep (same spec and shard) and never replaces another one; choose another \
                 output directory, or remove that one first"
            )
        }
        e => e
            .to_string()
            .replace("use --force to replace it, or choose another --out", "choose another output directory")
            .replace("choose another --out", "choose another output directory"),
    }
}

/// A spec or shard fault as `nsp.ModelError` with its JSON path; anything
/// else as `nsp.SimulationError`.
fn to_py(py: Python<'_>, e: SweepError) -> PyErr {
    match &e {
        SweepError::Spec { path, message } => bad_input(py, path, message.clone()),
        e if e.is_input() => bad_input(py, "", python_message(e)),
        e => simulation_error(py, python_message(e)),
    }
}

fn backend(py: Python<'_>, name: &str) -> PyResult<nsp::Backend> {
    match name {
        "auto" => Ok(nsp::Backend::Auto),
        "cpu" => Ok(nsp::Backend::Cpu),
        "gpu" => Ok(nsp::Backend::Gpu),
        other => Err(bad_input(
            py,
            "backend",
            format!("expected auto, cpu or gpu, got {other:?}"),
        )),
    }
}

/// The number of runs the sweep `spec_json` makes (all shards together),
/// after the checks `nsp sweep` does; for `nsp.sweep` to bound `shards`.
#[pyfunction]
pub fn sweep_runs(py: Python<'_>, spec_json: &str) -> PyResult<usize> {
    guarded(py, || {
        let spec = Spec::from_json(spec_json).map_err(|e| to_py(py, e))?;
        let checked = spec.check().map_err(|e| to_py(py, e))?;
        Ok(nsp::sweep::points::points(&checked).len())
    })
}

/// Runs shard `index` of `count` of the sweep `spec_json` into `out`
/// (resuming an earlier run of it there). Returns the number of runs.
#[pyfunction]
#[pyo3(signature = (spec_json, out, index=0, count=1, backend_name="cpu"))]
pub fn sweep_shard(
    py: Python<'_>,
    spec_json: &str,
    out: &Bound<'_, PyAny>,
    index: usize,
    count: usize,
    backend_name: &str,
) -> PyResult<usize> {
    let out = path_arg(py, "out", out)?;
    let spec = Spec::from_json(spec_json).map_err(|e| to_py(py, e))?;
    let shard = Shard::new(index, count).ok_or_else(|| {
        bad_input(
            py,
            "shard",
            format!("shard {index} of {count}: expected 0 <= index < count"),
        )
    })?;
    // Ctrl-C stops the shard's runs under way (without a row); what finished
    // is kept and a second call resumes it.
    let stop = nsp::interrupt::StopFlag::new();
    let _running = Running::register(&stop);
    let opts = SweepOptions {
        out,
        backend: backend(py, backend_name)?,
        shard,
        force: false,
        quiet: true,
        stop: Some(stop.clone()),
    };
    let r = interruptible(py, &stop, || nsp::sweep::run(spec, &opts))?;
    Ok(r.map_err(|e| to_py(py, e))?.runs)
}

/// The stop flags of the shards running in this process, by id: Ctrl-C
/// reaches only Python's main thread, so `nsp.sweep` stops the shards its
/// executor runs on other threads through [`stop_sweeps`].
static RUNNING: std::sync::Mutex<Vec<(u64, nsp::interrupt::StopFlag)>> =
    std::sync::Mutex::new(Vec::new());

/// A shard's entry in [`RUNNING`], removed when the shard ends.
struct Running(u64);

impl Running {
    fn register(stop: &nsp::interrupt::StopFlag) -> Running {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        running().push((id, stop.clone()));
        Running(id)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        running().retain(|(id, _)| *id != self.0);
    }
}

/// [`RUNNING`], also after a panic elsewhere held its lock.
fn running() -> std::sync::MutexGuard<'static, Vec<(u64, nsp::interrupt::StopFlag)>> {
    RUNNING
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Asks every shard running in this process to stop (its runs under way
/// end without a row); returns how many were asked.
#[pyfunction]
pub fn stop_sweeps() -> usize {
    let all = running();
    all.iter().for_each(|(_, s)| s.request());
    all.len()
}

/// Merges shard folders into `out` (replacing an earlier merge there);
/// returns the number of runs. `dirs` is a list (any iterable but a
/// string) of paths.
#[pyfunction]
pub fn sweep_merge(
    py: Python<'_>,
    dirs: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
) -> PyResult<usize> {
    if dirs.is_instance_of::<PyString>()
        || dirs.is_instance_of::<PyBytes>()
        || dirs.is_instance_of::<PyByteArray>()
        || dirs.hasattr("__fspath__")?
    {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "dirs must be a list of shard folders, not one path",
        ));
    }
    let mut paths: Vec<PathBuf> = Vec::new();
    for (i, d) in dirs.try_iter()?.enumerate() {
        paths.push(path_arg(py, &format!("dirs[{i}]"), &d?)?);
    }
    let out = path_arg(py, "out", out)?;
    let r = detached(py, || nsp::sweep::merge::merge(&paths, &out, true))?;
    Ok(r.map_err(|e| to_py(py, e))?.runs)
}
