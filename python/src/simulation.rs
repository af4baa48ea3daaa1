//! `nsp._nsp.Simulation`: a grown network on an engine, coupled to its
//! world; the Python layer drives it in chunks of cycles.

use crate::errors::{
    bad_input, checkpoint_error, detached, guarded, model_error, path_arg, simulation_error,
};
use crate::model::PyModel;
use nsp::record::checkpoint;
use nsp::{Backend, Clamp, MemoryRecorder, Model, Network, Schedule, Simulation, Stage};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Bytes a run may record in memory before it is refused (the caller can
/// raise it with ``max_bytes``).
const DEFAULT_MAX_RECORD_BYTES: u64 = 4 << 30;

#[pyclass(name = "Simulation", module = "nsp._nsp")]
pub struct PySimulation {
    model: Model,
    net: Network,
    sim: Simulation,
    note: String,
    recording: Option<MemoryRecorder>,
}

fn backend(py: Python<'_>, name: &str) -> PyResult<Backend> {
    match name {
        "auto" => Ok(Backend::Auto),
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        other => Err(bad_input(
            py,
            "backend",
            format!("unknown backend \"{other}\" (auto, cpu or gpu)"),
        )),
    }
}

/// Grows `model` and builds its engine, with the GIL released.
fn build(
    py: Python<'_>,
    model: &Model,
    backend: Backend,
) -> PyResult<(Network, Simulation, String)> {
    nsp::resources::check_fits(model, None).map_err(|e| model_error(py, &e))?;
    let m = model.clone();
    let built = detached(py, move || -> Result<_, String> {
        let net = nsp::growth::grow(&m).map_err(|e| e.to_string())?;
        // The engine takes the weights; the binding keeps the shared topology.
        let topology = net.without_weights();
        let (engine, note) = nsp::engine::select(backend, net).map_err(|e| e.to_string())?;
        Ok((topology, Simulation::new(&m, engine), note))
    })?;
    built.map_err(|e| simulation_error(py, e))
}

impl PySimulation {
    fn area(&self, py: Python<'_>, name: &str) -> PyResult<usize> {
        self.net.area_index(name).ok_or_else(|| {
            let names: Vec<_> = self.net.areas.iter().map(|a| a.name.as_str()).collect();
            bad_input(
                py,
                "area",
                format!("no area named \"{name}\" (areas: {})", names.join(", ")),
            )
        })
    }

    fn stage_of(py: Python<'_>, name: &str) -> PyResult<Stage> {
        name.parse::<Stage>().map_err(|m| bad_input(py, "stage", m))
    }

    /// Node indices of `nodes` ([(x, y), ...]) or `rect` (x0, y0, x1, y1),
    /// both inclusive, in area `a`.
    fn clamp_nodes(
        &self,
        py: Python<'_>,
        a: usize,
        nodes: Option<Vec<(i64, i64)>>,
        rect: Option<(i64, i64, i64, i64)>,
    ) -> PyResult<Vec<usize>> {
        let (w, h) = (
            self.net.areas[a].width as i64,
            self.net.areas[a].height as i64,
        );
        let inside = |x: i64, y: i64| (0..w).contains(&x) && (0..h).contains(&y);
        let index = |x: i64, y: i64| (y * w + x) as usize;
        match (nodes, rect) {
            (None, None) => Ok((0..self.net.areas[a].nodes()).collect()),
            (Some(_), Some(_)) => Err(bad_input(py, "clamp", "give nodes or rect, not both")),
            (Some(list), None) => list
                .into_iter()
                .map(|(x, y)| {
                    if inside(x, y) {
                        Ok(index(x, y))
                    } else {
                        Err(bad_input(
                            py,
                            "clamp.nodes",
                            format!("node ({x}, {y}) is outside the {w}x{h} area"),
                        ))
                    }
                })
                .collect(),
            (None, Some((x0, y0, x1, y1))) => {
                if !(inside(x0, y0) && inside(x1, y1) && x0 <= x1 && y0 <= y1) {
                    return Err(bad_input(
                        py,
                        "clamp.rect",
                        format!("rect ({x0}, {y0}, {x1}, {y1}) is not inside the {w}x{h} area with x0 <= x1, y0 <= y1"),
                    ));
                }
                Ok((y0..=y1)
                    .flat_map(|y| (x0..=x1).map(move |x| index(x, y)))
                    .collect())
            }
        }
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (model, backend = "auto", seed = None))]
    fn new(py: Python<'_>, model: &PyModel, backend: &str, seed: Option<u64>) -> PyResult<Self> {
        guarded(py, || {
            let mut m = model.inner.clone();
            if let Some(s) = seed {
                m.seed = s;
            }
            let b = self::backend(py, backend)?;
            let (net, sim, note) = build(py, &m, b)?;
            Ok(PySimulation {
                model: m,
                net,
                sim,
                note,
                recording: None,
            })
        })
    }

    /// Continues from a checkpoint directory (``nsp run --checkpoint-every``
    /// or :meth:`checkpoint`), bit for bit where it was taken.
    #[staticmethod]
    #[pyo3(signature = (path, backend = "auto"))]
    fn resume(py: Python<'_>, path: &Bound<'_, PyAny>, backend: &str) -> PyResult<Self> {
        guarded(py, || {
            let path = path_arg(py, "path", path)?;
            let b = self::backend(py, backend)?;
            let ck = checkpoint::read(&path).map_err(|e| checkpoint_error(py, e))?;
            let (net, mut sim, note) = build(py, &ck.model, b)?;
            checkpoint::check_fits(&ck, &net, &path).map_err(|e| checkpoint_error(py, e))?;
            sim.engine
                .set_state(&ck.state)
                .map_err(|e| simulation_error(py, e))?;
            ck.switches
                .apply(&mut *sim.engine)
                .map_err(|e| simulation_error(py, e))?;
            sim.world
                .try_set_state(&ck.world)
                .map_err(|e| checkpoint_error(py, e))?;
            sim.cycle = ck.cycle;
            Ok(PySimulation {
                model: ck.model,
                net,
                sim,
                note,
                recording: None,
            })
        })
    }

    /// The next cycle to run.
    #[getter]
    fn cycle(&self) -> u64 {
        self.sim.cycle
    }

    #[getter]
    fn engine(&self) -> String {
        self.sim.engine.kind().to_string()
    }

    /// Which engine runs, and why (a fallback to the CPU says so).
    #[getter]
    fn engine_note(&self) -> String {
        self.note.clone()
    }

    #[getter]
    fn model(&self) -> PyModel {
        PyModel {
            inner: self.model.clone(),
        }
    }

    /// ``{area: (height, width)}``.
    #[getter]
    fn shapes(&self) -> Vec<(String, (usize, usize))> {
        self.net
            .areas
            .iter()
            .map(|a| (a.name.clone(), (a.height, a.width)))
            .collect()
    }

    /// Starts recording ``spec`` (``"all"``, ``"AREA"``, ``"AREA.STAGE"``,
    /// comma-separated) every ``every`` cycles (from cycle 0, as
    /// ``nsp run --record-every``) for the next ``cycles`` cycles.
    #[pyo3(signature = (spec, every, cycles, max_bytes = DEFAULT_MAX_RECORD_BYTES))]
    fn start_recording(
        &mut self,
        py: Python<'_>,
        spec: &str,
        every: u64,
        cycles: u64,
        max_bytes: u64,
    ) -> PyResult<()> {
        guarded(py, || {
            if every == 0 {
                return Err(bad_input(py, "every", "must be at least 1 (got 0)"));
            }
            let items = nsp::model::parse_record_spec(&self.model, spec, "record")
                .map_err(|e| model_error(py, &e))?;
            let schedule = Schedule::new(0, every, None);
            let bytes =
                MemoryRecorder::bytes_for(&items, schedule, &self.net, self.sim.cycle, cycles);
            if bytes > max_bytes as u128 {
                return Err(bad_input(
                    py,
                    "record",
                    format!(
                        "recording {spec} for {cycles} cycles every {every} would hold {:.1} GiB in memory \
                         (max_bytes {:.1} GiB): record less, less often, or in several runs",
                        bytes as f64 / (1u64 << 30) as f64,
                        max_bytes as f64 / (1u64 << 30) as f64
                    ),
                ));
            }
            self.recording = Some(MemoryRecorder::new(&items, schedule, &self.sim.world));
            Ok(())
        })
    }

    /// Runs ``cycles`` cycles with the GIL released (recording if
    /// :meth:`start_recording` was called).
    fn advance(&mut self, py: Python<'_>, cycles: u64) -> PyResult<()> {
        guarded(py, || {
            let end = self
                .sim
                .cycle
                .checked_add(cycles)
                .ok_or_else(|| bad_input(py, "cycles", "too many cycles"))?;
            let (sim, recording) = (&mut self.sim, &mut self.recording);
            let result = detached(py, move || match recording {
                Some(r) => sim.run_until(end, &mut [r], |_| true).map(drop),
                None => sim
                    .run_until::<nsp::EngineError>(end, &mut [], |_| true)
                    .map(drop),
            })?;
            result.map_err(|e| simulation_error(py, e))
        })
    }

    /// Ends the recording: ``{"AREA.STAGE": float32 [frames, h, w],
    /// "cycles": int64 [frames], "arm.angles": float32 [frames, joints]}``.
    fn take_recording<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(py, || {
            let out = PyDict::new(py);
            let Some(rec) = self.recording.take() else {
                return Ok(out);
            };
            let frames = rec.frames();
            for (item, values) in rec.items {
                let a = &self.net.areas[item.area];
                let arr = values
                    .into_pyarray(py)
                    .reshape([frames, a.height, a.width])?;
                out.set_item(format!("{}.{}", a.name, item.stage), arr)?;
            }
            if let Some(angles) = rec.angles {
                // From the arm, not from angles.len() / frames: a recording
                // of no frame is still [0, joints].
                let joints = self.sim.world.arm().map_or(0, |arm| arm.angles().len());
                out.set_item(
                    "arm.angles",
                    angles.into_pyarray(py).reshape([frames, joints])?,
                )?;
            }
            out.set_item("cycles", rec.cycles.into_pyarray(py))?;
            Ok(out)
        })
    }

    /// One stage of an area now: float32 ``[height, width]``.
    fn stage<'py>(
        &mut self,
        py: Python<'py>,
        area: &str,
        stage: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(py, || {
            let a = self.area(py, area)?;
            let s = Self::stage_of(py, stage)?;
            let v = self
                .sim
                .engine
                .read_stage(a, s)
                .map_err(|e| simulation_error(py, e))?;
            let (h, w) = (self.net.areas[a].height, self.net.areas[a].width);
            Ok(v.into_pyarray(py).reshape([h, w])?.into_any())
        })
    }

    /// A class' weights as CSR parts: ``(data, indices, indptr, (rows, cols))``.
    fn weights_csr<'py>(&mut self, py: Python<'py>, class: &str) -> PyResult<Bound<'py, PyAny>> {
        guarded(py, || {
            let Some(k) = self.net.classes.iter().position(|c| c.name == class) else {
                let names: Vec<_> = self.net.classes.iter().map(|c| c.name.as_str()).collect();
                return Err(bad_input(
                    py,
                    "class",
                    format!("no link class \"{class}\" (classes: {})", names.join(", ")),
                ));
            };
            let w = self
                .sim
                .engine
                .read_weights(k)
                .map_err(|e| simulation_error(py, e))?;
            let c = &self.net.classes[k].csr;
            let parts = (
                w.into_pyarray(py),
                c.col_idx.to_vec().into_pyarray(py),
                c.row_ptr.to_vec().into_pyarray(py),
                (c.rows, c.cols),
            );
            Ok(parts.into_pyobject(py)?.into_any())
        })
    }

    /// Sets an area's output: float32 ``[height, width]`` or ``[nodes]``
    /// (C order); any other shape is refused.
    fn set_output(
        &mut self,
        py: Python<'_>,
        area: &str,
        values: PyReadonlyArrayDyn<'_, f32>,
    ) -> PyResult<()> {
        guarded(py, || {
            let a = self.area(py, area)?;
            let (h, w) = (self.net.areas[a].height, self.net.areas[a].width);
            let n = self.net.areas[a].nodes();
            let shape = values.shape();
            if shape != [h, w] && shape != [n] {
                let got: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
                let got = match got.len() {
                    1 => format!("({},)", got[0]),
                    _ => format!("({})", got.join(", ")),
                };
                return Err(bad_input(
                    py,
                    "values",
                    format!(
                        "values for area {area} ({h}x{w}) must have shape ({h}, {w}) or ({n},) (got shape {got})"
                    ),
                ));
            }
            let v: Vec<f32> = values.as_array().iter().copied().collect();
            if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                return Err(bad_input(
                    py,
                    "values",
                    format!("outputs must be finite (got {bad})"),
                ));
            }
            self.sim
                .engine
                .set_output(a, &v)
                .map_err(|e| simulation_error(py, e))
        })
    }

    /// Holds outputs at ``value``: the whole area, ``nodes=[(x, y), ...]``
    /// or ``rect=(x0, y0, x1, y1)`` (inclusive), until :meth:`release`.
    #[pyo3(signature = (area, value, nodes = None, rect = None))]
    fn clamp(
        &mut self,
        py: Python<'_>,
        area: &str,
        value: f32,
        nodes: Option<Vec<(i64, i64)>>,
        rect: Option<(i64, i64, i64, i64)>,
    ) -> PyResult<()> {
        guarded(py, || {
            let a = self.area(py, area)?;
            let idx = self.clamp_nodes(py, a, nodes, rect)?;
            let c = Clamp::new(&self.net, area, idx, value)
                .map_err(|e| bad_input(py, "clamp", e.to_string()))?;
            self.sim.clamps.push(c);
            Ok(())
        })
    }

    /// Releases the clamps of ``area`` (all clamps when ``None``).
    #[pyo3(signature = (area = None))]
    fn release(&mut self, py: Python<'_>, area: Option<&str>) -> PyResult<()> {
        guarded(py, || {
            match area {
                None => self.sim.clamps.clear(),
                Some(name) => {
                    let a = self.area(py, name)?;
                    self.sim.clamps.retain(|c| c.area != a);
                }
            }
            Ok(())
        })
    }

    /// Writes a checkpoint directory at ``path`` (which must not exist).
    fn checkpoint(&mut self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        guarded(py, || {
            let path = path_arg(py, "path", path)?;
            let state = self
                .sim
                .engine
                .state()
                .map_err(|e| simulation_error(py, e))?;
            let world = self.sim.world.state();
            let switches = checkpoint::Switches::of(&self.sim.engine.parameters());
            checkpoint::write_at_switched(
                &path,
                &self.model,
                &self.net,
                self.sim.cycle,
                &state,
                &world,
                &switches,
            )
            .map_err(|e| checkpoint_error(py, e))
        })
    }

    /// The environment frame of the current state (world and areas) as
    /// PNG bytes.
    fn frame_png<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        guarded(py, || {
            let layout = nsp::draw::FrameLayout::new(&self.model, &self.net);
            let t = self.sim.cycle.saturating_sub(1);
            let img = layout
                .render(t, self.sim.engine.as_mut(), &self.sim.world, &self.net)
                .map_err(|e| simulation_error(py, e))?;
            let png = nsp::render::encode_png(&img).map_err(|e| simulation_error(py, e))?;
            Ok(pyo3::types::PyBytes::new(py, &png))
        })
    }

    /// The environment frame as an RGB array ``uint8 [height, width, 3]``.
    fn frame<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(py, || {
            let layout = nsp::draw::FrameLayout::new(&self.model, &self.net);
            let t = self.sim.cycle.saturating_sub(1);
            let img = layout
                .render(t, self.sim.engine.as_mut(), &self.sim.world, &self.net)
                .map_err(|e| simulation_error(py, e))?;
            let (w, h) = img.dimensions();
            let rgb: Vec<u8> = img
                .pixels()
                .flat_map(|p| [p.0[0], p.0[1], p.0[2]])
                .collect();
            Ok(rgb
                .into_pyarray(py)
                .reshape([h as usize, w as usize, 3])?
                .into_any())
        })
    }
}
