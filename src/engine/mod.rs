//! Engines: what computes the neural and learning phases of a cycle. The CPU
//! reference ([`cpu::CpuEngine`]) defines the behaviour; every other engine
//! is measured against it.

pub mod cpu;
pub(crate) mod extras;
pub mod gpu;
pub mod parallel;

use crate::network::Parameters;
use crate::state::{Stage, State};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum EngineError {
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    #[error("GPU device error: {0}")]
    Device(String),
    #[error("engine state mismatch: {0}")]
    BadState(String),
    #[error("numeric fault: {0}")]
    NonFinite(String),
}

/// Which engine a run asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    Auto,
    Gpu,
    Cpu,
}

/// The contract every engine implements. Area and class indices are those
/// of the [`crate::network::Network`] the engine was built from.
///
/// `Sync` as well as `Send`: a Python `nsp.Simulation` may be handed from
/// one Python thread to another (pyo3 requires its class to be `Sync`);
/// every change of an engine goes through `&mut self`.
pub trait Engine: Send + Sync {
    /// `"cpu"` or `"gpu"`.
    fn kind(&self) -> &'static str;
    /// A description of the device (the adapter's name on the GPU).
    fn device_name(&self) -> String;
    /// World input: set an input area's output (retina, oscillator, clamp).
    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError>;
    /// The neural and learning phases of cycle `t` (equations.md section 5).
    fn step(&mut self, t: u64) -> Result<(), EngineError>;
    /// Cycles `from..to` with no world exchange between them.
    fn run(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        for t in from..to {
            self.step(t)?;
        }
        Ok(())
    }
    /// One stage of one area, `nodes` floats, row-major.
    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError>;
    /// One class' weights in CSR order.
    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError>;
    /// Several stages at once, in the order asked (what an observer reads
    /// after a cycle). Engines with a device override it with one round
    /// trip.
    fn read_stages(&mut self, items: &[(usize, Stage)]) -> Result<Vec<Vec<f32>>, EngineError> {
        items
            .iter()
            .map(|&(area, stage)| self.read_stage(area, stage))
            .collect()
    }
    /// The full state.
    fn state(&mut self) -> Result<State, EngineError>;
    /// Replace the full state (shapes must match the network).
    fn set_state(&mut self, state: &State) -> Result<(), EngineError>;
    /// What may change between cycles (schedules, neuron parameters,
    /// class thresholds, priorities, scales, learning rules and the
    /// updating / learning switches), as the engine runs them.
    fn parameters(&self) -> Parameters;
    /// Replaces them, from the next cycle on; no regrowth and no state
    /// round trip. Errors (changing nothing) if they do not fit the
    /// network ([`Parameters::check`]).
    fn set_parameters(&mut self, p: &Parameters) -> Result<(), EngineError>;
    /// Per area, the nodes the last cycle computed (equations.md section
    /// 12: all of a firing area's nodes but the sleeping ones; 0 for an
    /// area that did not fire). Empty before the first cycle.
    fn awake(&mut self) -> Result<Vec<usize>, EngineError> {
        Ok(Vec::new())
    }

    /// Replaces class `class`' links, topology and weights, from the next
    /// cycle on (structural plasticity, equations.md section 13); the rest
    /// of the state is kept. `csr` must have the class' shape
    /// ([`check_class_links`]). Engines that cannot refuse.
    fn set_class_links(&mut self, class: usize, csr: &crate::csr::Csr) -> Result<(), EngineError> {
        let _ = (class, csr);
        Err(EngineError::BadState(format!(
            "the {} engine cannot replace a class' links",
            self.kind()
        )))
    }
    /// The first NaN or infinity in any stage or weight, if there is one.
    /// Engines override this with something cheaper than a full readback.
    fn find_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        Ok(NonFinite::find(&self.state()?))
    }
}

/// Checks that `csr` can replace class `class`' links in `net`: the same
/// rows and columns, consistent row pointers, columns in range, a weight
/// per link.
pub fn check_class_links(
    net: &crate::network::Network,
    class: usize,
    csr: &crate::csr::Csr,
) -> Result<(), EngineError> {
    let bad = |m: String| Err(EngineError::BadState(m));
    let Some(c) = net.classes.get(class) else {
        return bad(format!("no class {class}"));
    };
    if csr.rows != c.csr.rows || csr.cols != c.csr.cols {
        return bad(format!(
            "class {} is {}x{}, new links {}x{}",
            c.name, c.csr.rows, c.csr.cols, csr.rows, csr.cols
        ));
    }
    let rp = &csr.row_ptr;
    if rp.len() != csr.rows + 1 || rp[0] != 0 || rp.windows(2).any(|w| w[0] > w[1]) {
        return bad(format!("class {}: inconsistent row pointers", c.name));
    }
    let n = csr.nnz();
    if csr.col_idx.len() != n || csr.weights.len() != n {
        return bad(format!(
            "class {}: {n} links, {} columns, {} weights",
            c.name,
            csr.col_idx.len(),
            csr.weights.len()
        ));
    }
    if csr.col_idx.iter().any(|&j| j as usize >= csr.cols) {
        return bad(format!(
            "class {}: a column outside the source area",
            c.name
        ));
    }
    Ok(())
}

/// Where a NaN or infinity was found.
#[derive(Clone, Debug, PartialEq)]
pub enum NonFinite {
    /// `area` index, stage and node index.
    Stage {
        area: usize,
        stage: Stage,
        node: usize,
        value: f32,
    },
    /// `class` index and link index.
    Weight {
        class: usize,
        link: usize,
        value: f32,
    },
}

impl NonFinite {
    /// Scans a state.
    pub fn find(state: &State) -> Option<NonFinite> {
        for (a, s) in state.areas.iter().enumerate() {
            if let Some(f) = NonFinite::in_area(a, s) {
                return Some(f);
            }
        }
        for (k, w) in state.weights.iter().enumerate() {
            if let Some(l) = w.iter().position(|x| !x.is_finite()) {
                return Some(NonFinite::Weight {
                    class: k,
                    link: l,
                    value: w[l],
                });
            }
        }
        None
    }

    /// Scans one area's float stages.
    pub fn in_area(area: usize, s: &crate::state::AreaState) -> Option<NonFinite> {
        for (stage, v) in s.float_stages() {
            if let Some(node) = v.iter().position(|x| !x.is_finite()) {
                return Some(NonFinite::Stage {
                    area,
                    stage,
                    node,
                    value: v[node],
                });
            }
        }
        None
    }

    /// A message naming the area or class, stage, node (x, y) and cycle.
    pub fn describe(&self, net: &crate::network::Network, cycle: u64) -> String {
        match self {
            NonFinite::Stage {
                area,
                stage,
                node,
                value,
            } => {
                let a = &net.areas[*area];
                format!(
                    "{value} in area {} stage {stage} at node ({}, {}) after cycle {cycle}",
                    a.name,
                    node % a.width,
                    node / a.width
                )
            }
            NonFinite::Weight { class, link, value } => {
                let c = &net.classes[*class];
                let row = c
                    .csr
                    .row_ptr
                    .partition_point(|&p| p as usize <= *link)
                    .saturating_sub(1);
                let sink = &net.areas[c.to];
                format!(
                    "{value} in the weights of class {} (link {link}, sink node ({}, {})) after cycle {cycle}",
                    c.name,
                    row % sink.width,
                    row / sink.width
                )
            }
        }
    }
}

/// The CPU engine `--backend cpu` and `auto`'s fallbacks use: the
/// multi-core engine, bit for bit the reference's results on any thread
/// count (tests/parallel.rs); the reference stays for the tests.
fn cpu_engine(net: crate::network::Network) -> Result<Box<dyn Engine>, EngineError> {
    Ok(Box::new(parallel::ParallelEngine::try_new(
        net,
        parallel::ParallelOptions::default(),
    )?))
}

/// Builds the engine a run asked for. Returns the engine and a line saying
/// which one it is (and why, when `auto` fell back to the CPU).
pub fn select(
    backend: Backend,
    net: crate::network::Network,
) -> Result<(Box<dyn Engine>, String), EngineError> {
    match backend {
        Backend::Cpu => {
            let e = cpu_engine(net)?;
            let note = format!("engine: cpu ({})", e.device_name());
            Ok((e, note))
        }
        Backend::Gpu => {
            let e = gpu::GpuEngine::new(net, gpu::GpuOptions::default())?;
            let note = format!("engine: gpu ({})", e.device_name());
            Ok((Box::new(e), note))
        }
        Backend::Auto => match gpu::request_adapter() {
            // A software adapter (lavapipe) computes correctly but is much
            // slower than the CPU engine (docs/gpu.md), so `auto` takes it
            // only when asked to with NSP_AUTO_SOFTWARE=1.
            Ok((adapter, name))
                if adapter.get_info().device_type == wgpu::DeviceType::Cpu
                    && std::env::var_os("NSP_AUTO_SOFTWARE").is_none() =>
            {
                let e = cpu_engine(net)?;
                let note = format!(
                    "engine: cpu ({}; the only GPU adapter is the software one, {name}, which is slower \
                     than the CPU engine; --backend gpu runs on it)",
                    e.device_name()
                );
                Ok((e, note))
            }
            Ok((adapter, name)) => {
                let e =
                    gpu::GpuEngine::with_adapter(net, gpu::GpuOptions::default(), adapter, name)?;
                let note = format!("engine: gpu ({})", e.device_name());
                Ok((Box::new(e), note))
            }
            Err(EngineError::NoAdapter(why)) => {
                let e = cpu_engine(net)?;
                let note = format!("engine: cpu ({}; no GPU adapter: {why})", e.device_name());
                Ok((e, note))
            }
            Err(e) => Err(e),
        },
    }
}
