//! `nsp.Model`: load, inspect and change a model with the CLI's validation.

use crate::errors::{guarded, model_error, path_arg};
use pyo3::prelude::*;
use serde_json::Value;

/// A validated model. Changes go through :meth:`set`, which validates the
/// whole model again and raises ``nsp.ModelError`` (with ``.path``) on a
/// fault, leaving the model as it was.
#[pyclass(name = "Model", module = "nsp._nsp", from_py_object)]
#[derive(Clone)]
pub struct PyModel {
    pub inner: nsp::Model,
}

/// Python value -> JSON, through Python's own `json` module.
fn to_json_value(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    let text: String = py
        .import("json")?
        .call_method1("dumps", (value,))
        .map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "a model value must be a number, string, bool, None, list or dict (got {})",
                value
                    .get_type()
                    .name()
                    .map_or("?".into(), |n| n.to_string())
            ))
        })?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

/// JSON -> Python value.
fn to_python(py: Python<'_>, value: &Value) -> PyResult<Py<PyAny>> {
    Ok(py
        .import("json")?
        .call_method1("loads", (value.to_string(),))?
        .unbind())
}

#[pymethods]
impl PyModel {
    /// A model file (JSON), or a run's ``manifest.json``.
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
        guarded(py, || {
            let path = path_arg(py, "path", path)?;
            nsp::Model::load(Some(&path))
                .map(|inner| PyModel { inner })
                .map_err(|e| model_error(py, &e))
        })
    }

    /// The built-in Neurobot II.
    #[staticmethod]
    fn builtin(py: Python<'_>) -> PyResult<Self> {
        guarded(py, || {
            nsp::Model::load(None)
                .map(|inner| PyModel { inner })
                .map_err(|e| model_error(py, &e))
        })
    }

    /// A model from JSON text.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        guarded(py, || {
            nsp::Model::from_document(text)
                .map(|inner| PyModel { inner })
                .map_err(|e| model_error(py, &e))
        })
    }

    /// The model as JSON text; ``resolved=True`` fills in every default.
    #[pyo3(signature = (resolved = false))]
    fn to_json(&self, py: Python<'_>, resolved: bool) -> PyResult<String> {
        guarded(py, || {
            let m = if resolved {
                self.inner.resolved()
            } else {
                self.inner.clone()
            };
            serde_json::to_string_pretty(&m)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
        })
    }

    /// The value at a path, e.g. ``"areas.visual.calibration"`` or
    /// ``"links[0].classes[0].gain"``.
    fn get(&self, py: Python<'_>, path: &str) -> PyResult<Py<PyAny>> {
        guarded(py, || {
            let found = self.inner.get_path(path).map_err(|e| model_error(py, &e))?;
            to_python(py, &found)
        })
    }

    /// Sets the value at a path (areas, links and classes by name or
    /// index) and validates the model again; on a fault raises
    /// ``nsp.ModelError`` and keeps the model unchanged.
    fn set(&mut self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        guarded(py, || {
            let new = to_json_value(py, value)?;
            self.inner = self
                .inner
                .with_path(path, new)
                .map_err(|e| model_error(py, &e))?;
            Ok(())
        })
    }

    /// An independent copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    #[getter]
    fn cycles(&self) -> u64 {
        self.inner.cycles
    }

    /// The area names, in model order.
    #[getter]
    fn areas(&self) -> Vec<String> {
        self.inner.areas.iter().map(|a| a.name.clone()).collect()
    }

    /// The link classes as ``"LINK.CLASS"`` names, in model order.
    #[getter]
    fn classes(&self) -> Vec<String> {
        self.inner
            .links
            .iter()
            .flat_map(|l| {
                l.classes
                    .iter()
                    .map(move |c| format!("{}.{}", l.name, c.name))
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "nsp.Model({:?}: {} areas, {} link classes, seed {}, {} cycles)",
            self.inner.name,
            self.inner.areas.len(),
            self.classes().len(),
            self.inner.seed,
            self.inner.cycles
        )
    }
}
