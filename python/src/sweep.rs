//! `nsp._nsp.sweep_shard` and `sweep_merge`: one shard of a sweep, and the
//! merge of shard folders, for `nsp.sweep` (python/nsp/sweep.py), which
//! hands shards to any `concurrent.futures.Executor`. The GIL is released
//! while a shard runs, so threads of one process (a Dask cluster with
//! `processes=False`) run shards side by side.

use crate::errors::{bad_input, detached, simulation_error};
use nsp::sweep::{Shard, Spec, SweepError, SweepOptions};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A spec or shard fault as `nsp.ModelError` with its JSON path; anything
/// else as `nsp.SimulationError`.
fn to_py(py: Python<'_>, e: SweepError) -> PyErr {
    match &e {
        SweepError::Spec { path, message } => bad_input(py, path, message.clone()),
        e if e.is_input() => bad_input(py, "", e.to_string()),
        e => simulation_error(py, e),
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

/// Runs shard `index` of `count` of the sweep `spec_json` into `out`
/// (resuming an earlier run of it there). Returns the number of runs.
#[pyfunction]
#[pyo3(signature = (spec_json, out, index=0, count=1, backend_name="cpu"))]
pub fn sweep_shard(
    py: Python<'_>,
    spec_json: &str,
    out: PathBuf,
    index: usize,
    count: usize,
    backend_name: &str,
) -> PyResult<usize> {
    let spec = Spec::from_json(spec_json).map_err(|e| to_py(py, e))?;
    let shard = Shard::new(index, count).ok_or_else(|| {
        bad_input(
            py,
            "shard",
            format!("shard {index} of {count}: expected 0 <= index < count"),
        )
    })?;
    let opts = SweepOptions {
        out,
        backend: backend(py, backend_name)?,
        shard,
        force: false,
        quiet: true,
        stop: None,
    };
    let r = detached(py, || nsp::sweep::run(spec, &opts))?;
    Ok(r.map_err(|e| to_py(py, e))?.runs)
}

/// Merges shard folders into `out` (replacing an earlier merge there);
/// returns the number of runs.
#[pyfunction]
pub fn sweep_merge(py: Python<'_>, dirs: Vec<PathBuf>, out: PathBuf) -> PyResult<usize> {
    let r = detached(py, || nsp::sweep::merge::merge(&dirs, &out, true))?;
    Ok(r.map_err(|e| to_py(py, e))?.runs)
}
