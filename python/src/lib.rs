//! `nsp._nsp`: the Rust core of the Python package. The Python layer
//! (`python/nsp/__init__.py`) adds progress bars, chunked runs that Ctrl-C
//! can interrupt, SciPy and xarray conversions and notebook display.
//!
//! Every method catches Rust panics and raises `nsp.InternalError`; every
//! fault of the caller's input raises `nsp.ModelError` (with `.path`, the
//! JSON path) or another `nsp.NspError`.

mod errors;
mod model;
mod simulation;
mod sweep;

use pyo3::prelude::*;

#[pymodule]
fn _nsp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::PyModel>()?;
    m.add_class::<simulation::PySimulation>()?;
    m.add_function(wrap_pyfunction!(sweep::sweep_shard, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_merge, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_runs, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::stop_sweeps, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STAGES", nsp::state::Stage::names())?;
    Ok(())
}
