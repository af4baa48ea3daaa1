//! Checkpoints: everything needed to continue a run, in a directory
//! `DIR/checkpoints/cycle_NNNNNN/`:
//!
//! ```text
//! checkpoint.json          format, version, next cycle, seed, resolved model,
//!                          world state, network shape
//! areas/AREA.STAGE.npy     every float stage (float32 [height, width])
//! areas/AREA.refractory.npy  the refractory counters (int64 [height, width])
//! links/LINK.CLASS.npz     every class' weights (SciPy CSR)
//! areas/AREA.subnode.npy   subnode states u (float32 [subnodes, height, width]), if any
//! areas/AREA.history.npy   delay ring (float32 [depth, height, width], o^(t-1) first), if any
//! areas/AREA.sleep.npy     sleeping nodes: 0 or 1 + cycle computed (int64 [height, width]), if any
//! areas/AREA.rho.npy, areas/AREA.moved.npy  watch references and 1 + cycle moved, if any
//! ```
//!
//! The directory is written under a temporary name and renamed when whole,
//! so a killed run leaves only complete checkpoints.

use super::npy::{self, NpyError};
use super::npz::{self, NpzError};
use crate::engine::{Engine, EngineError};
use crate::growth::plasticity::ClassState;
use crate::model::{Model, ModelError};
use crate::network::{Network, Parameters};
use crate::state::{AreaState, Stage, State};
use crate::world::WorldState;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The checkpoint format this build writes and reads.
pub const FORMAT: &str = "nsp-checkpoint";
pub const VERSION: u32 = 1;

#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Npy(#[from] NpyError),
    #[error(transparent)]
    Npz(#[from] NpzError),
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("checkpoint model: {0}")]
    Model(#[from] ModelError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn invalid(path: &Path, message: impl Into<String>) -> CheckpointError {
    CheckpointError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The shape of the network a checkpoint belongs to.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetworkShape {
    pub areas: Vec<(String, usize)>,
    pub classes: Vec<(String, usize)>,
}

impl NetworkShape {
    pub fn of(net: &Network) -> Self {
        NetworkShape {
            areas: net
                .areas
                .iter()
                .map(|a| (a.name.clone(), a.nodes()))
                .collect(),
            classes: net
                .classes
                .iter()
                .map(|c| (c.name.clone(), c.csr.nnz()))
                .collect(),
        }
    }
}

/// `checkpoint.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    pub version: u32,
    /// The next cycle to run.
    pub cycle: u64,
    pub seed: u64,
    pub model: serde_json::Value,
    pub world: WorldState,
    pub network: NetworkShape,
    /// The run-time switches (absent in older checkpoints: all on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switches: Option<Switches>,
    /// Each plastic class' index and link counts (equations.md section
    /// 13); its topology is its `links/` file, its counters
    /// `links/LINK.CLASS.below.npy`. Absent for models without plasticity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plasticity: Option<Vec<ClassState>>,
}

/// The run-time switches of a network (equations.md section 8), in
/// network order: per area whether it updates, per class whether it
/// learns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Switches {
    pub updating: Vec<bool>,
    pub learning: Vec<bool>,
    /// Every class' scale `w_k` as it stood (homeostatic calibration,
    /// equations.md section 14, changes them while a run goes); empty in
    /// older checkpoints: the scales calibration gives.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scales: Vec<f32>,
}

impl Switches {
    /// The switches of a parameter set.
    pub fn of(p: &Parameters) -> Switches {
        Switches {
            updating: p.areas.iter().map(|a| a.updating).collect(),
            learning: p.classes.iter().map(|c| c.learning).collect(),
            scales: p.classes.iter().map(|c| c.scale).collect(),
        }
    }

    /// The switches as a network holds them.
    pub fn of_network(net: &Network) -> Switches {
        Switches {
            updating: net.areas.iter().map(|a| a.updating).collect(),
            learning: net.classes.iter().map(|c| c.learning).collect(),
            scales: net.classes.iter().map(|c| c.scale).collect(),
        }
    }

    /// Every switch on, for a network of this shape.
    pub fn all_on(areas: usize, classes: usize) -> Switches {
        Switches {
            updating: vec![true; areas],
            learning: vec![true; classes],
            scales: Vec::new(),
        }
    }

    /// Sets the switches of `engine` to these (from its next cycle).
    pub fn apply(&self, engine: &mut dyn Engine) -> Result<(), EngineError> {
        let mut p = engine.parameters();
        let scales_fit = self.scales.is_empty() || self.scales.len() == p.classes.len();
        if p.areas.len() != self.updating.len()
            || p.classes.len() != self.learning.len()
            || !scales_fit
        {
            return Err(EngineError::BadState(format!(
                "switches for {} areas and {} classes, network has {} and {}",
                self.updating.len(),
                self.learning.len(),
                p.areas.len(),
                p.classes.len()
            )));
        }
        for (a, &on) in p.areas.iter_mut().zip(&self.updating) {
            a.updating = on;
        }
        for (c, &on) in p.classes.iter_mut().zip(&self.learning) {
            c.learning = on;
        }
        for (c, &w) in p.classes.iter_mut().zip(&self.scales) {
            c.scale = w;
        }
        engine.set_parameters(&p)
    }
}

/// A loaded checkpoint.
pub struct Checkpoint {
    pub cycle: u64,
    pub model: Model,
    pub world: WorldState,
    pub state: State,
    pub shape: NetworkShape,
    /// Each class' `(indptr, indices)`, to check it fits the re-grown network.
    pub structure: Vec<(Vec<u32>, Vec<u32>)>,
    /// The run-time switches when it was written; resuming applies them
    /// ([`Switches::apply`]).
    pub switches: Switches,
    /// The plastic classes' state (topology from `structure`, counters,
    /// link counts); empty without plasticity. Resuming hands each class'
    /// links to the engine and the rest to the simulation.
    pub plasticity: Vec<ClassState>,
}

/// The directory name of the checkpoint taken before cycle `cycle` in a
/// run that ends at `run_end`: zero-padded to the width of `run_end` (at
/// least six digits), so a run's checkpoints sort in cycle order.
pub fn dir_name(cycle: u64, run_end: u64) -> String {
    let width = super::cycle_digits(run_end);
    format!("cycle_{cycle:0width$}")
}

/// Writes a checkpoint of `state` (taken before cycle `cycle`) to
/// `parent/cycle_NNNNNN/` (see [`dir_name`]), whole or not at all.
pub fn write(
    parent: &Path,
    model: &Model,
    net: &Network,
    (cycle, run_end): (u64, u64),
    state: &State,
    world: &WorldState,
) -> Result<PathBuf, CheckpointError> {
    let dir = parent.join(dir_name(cycle, run_end));
    write_at(&dir, model, net, cycle, state, world)?;
    Ok(dir)
}

/// [`write()`] with the switches given (a run's engine holds the switches
/// as they stand: `Switches::of(&sim.engine.parameters())`), where `write`
/// takes them from `net`.
pub fn write_switched(
    parent: &Path,
    model: &Model,
    net: &Network,
    (cycle, run_end): (u64, u64),
    state: &State,
    world: &WorldState,
    switches: &Switches,
) -> Result<PathBuf, CheckpointError> {
    let dir = parent.join(dir_name(cycle, run_end));
    write_at_switched(&dir, model, net, cycle, state, world, switches)?;
    Ok(dir)
}

/// Writes a checkpoint into the new directory `dir` (its parent is
/// created), whole or not at all: the files go into a temporary directory
/// beside it, renamed when complete.
///
/// A state holding a NaN or infinity is refused: no checkpoint is ever
/// written that could not be resumed. An existing `dir` is never replaced
/// (it may hold someone's files). On any write error the partial directory
/// is removed.
pub fn write_at(
    dir: &Path,
    model: &Model,
    net: &Network,
    cycle: u64,
    state: &State,
    world: &WorldState,
) -> Result<(), CheckpointError> {
    let switches = Switches::of_network(net);
    write_at_switched(dir, model, net, cycle, state, world, &switches)
}

/// Whether `switches` holds a class scale other than the network's.
fn scales_moved(switches: &Switches, net: &Network) -> bool {
    switches
        .scales
        .iter()
        .zip(&net.classes)
        .any(|(&w, c)| w.to_bits() != c.scale.to_bits())
}

/// [`write_at`] with the switches given (see [`write_switched`]).
pub fn write_at_switched(
    dir: &Path,
    model: &Model,
    net: &Network,
    cycle: u64,
    state: &State,
    world: &WorldState,
    switches: &Switches,
) -> Result<(), CheckpointError> {
    write_at_plastic(dir, model, net, (cycle, state, world), switches, &[])
}

/// [`write_at_switched`] with the plastic classes' state (`net` then holds
/// their current topology: `Simulation::network_now`).
pub fn write_at_plastic(
    dir: &Path,
    model: &Model,
    net: &Network,
    (cycle, state, world): (u64, &State, &WorldState),
    switches: &Switches,
    plastic: &[ClassState],
) -> Result<(), CheckpointError> {
    if let Some(bad) = crate::engine::NonFinite::find(state) {
        return Err(invalid(
            dir,
            format!(
                "not written: the state holds {}",
                bad.describe(net, cycle.saturating_sub(1))
            ),
        ));
    }
    if dir.exists() {
        return Err(invalid(
            dir,
            "exists; a checkpoint is written into a new directory and replaces nothing",
        ));
    }
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| invalid(dir, "not a directory name"))?;
    let tmp = dir.with_file_name(format!(".{name}.tmp"));
    // Never removed: at an arbitrary path (the library, Python) it may be
    // someone's; in a run, `--force` has already cleared nsp's own.
    if tmp.exists() {
        return Err(invalid(
            &tmp,
            "exists; move it away (a checkpoint is written through this temporary name)",
        ));
    }
    let written = write_files(&tmp, model, net, (cycle, state, world), switches, plastic)
        .and_then(|_| std::fs::rename(&tmp, dir).map_err(io(dir)));
    if written.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    written
}

/// The files of a checkpoint, into `tmp`.
fn write_files(
    tmp: &Path,
    model: &Model,
    net: &Network,
    (cycle, state, world): (u64, &State, &WorldState),
    switches: &Switches,
    plastic: &[ClassState],
) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(tmp.join("areas")).map_err(io(tmp))?;
    std::fs::create_dir_all(tmp.join("links")).map_err(io(tmp))?;
    for (a, s) in net.areas.iter().zip(&state.areas) {
        let shape = [a.height, a.width];
        for (stage, v) in s.float_stages() {
            let p = tmp.join(format!("areas/{}.{}.npy", a.name, stage));
            npy::write_f32(&p, &shape, v)?;
        }
        let r: Vec<i64> = s.refractory.iter().map(|&r| r as i64).collect();
        npy::write_i64(
            &tmp.join(format!("areas/{}.refractory.npy", a.name)),
            &shape,
            &r,
        )?;
        write_extras(tmp, &a.name, &shape, s)?;
    }
    for (c, w) in net.classes.iter().zip(&state.weights) {
        let p = tmp.join(format!("links/{}.npz", c.name));
        npz::write_csr_npz(
            &p,
            c.csr.rows,
            c.csr.cols,
            &c.csr.row_ptr,
            &c.csr.col_idx,
            w,
        )?;
    }
    for c in plastic {
        let (name, n) = (&net.classes[c.class].name, net.classes[c.class].csr.nnz());
        // Before the first watched cycle no link has been counted yet.
        let z: Vec<i64> = if c.below.len() == n {
            c.below.iter().map(|&z| z as i64).collect()
        } else {
            vec![0; n]
        };
        npy::write_i64(&tmp.join(format!("links/{name}.below.npy")), &[n], &z)?;
    }
    let header = Header {
        plasticity: (!plastic.is_empty()).then(|| plastic.to_vec()),
        format: FORMAT.into(),
        version: VERSION,
        cycle,
        seed: model.seed,
        model: serde_json::to_value(model.resolved()).map_err(|e| invalid(tmp, e.to_string()))?,
        world: world.clone(),
        network: NetworkShape::of(net),
        // Written only when a switch is off or a scale is not what
        // calibration gave the network (homeostasis moved it): checkpoints
        // of runs that use neither stay as they were.
        switches: (switches
            .updating
            .iter()
            .chain(&switches.learning)
            .any(|&on| !on)
            || scales_moved(switches, net))
        .then(|| switches.clone()),
    };
    let text = serde_json::to_string_pretty(&header).map_err(|e| invalid(tmp, e.to_string()))?;
    npy::write_atomic(&tmp.join("checkpoint.json"), text.as_bytes()).map_err(io(tmp))
}

/// The state of subnodes, delays and sleeping nodes (equations.md sections
/// 10-12) of one area, each file only when the area has that part.
fn write_extras(
    tmp: &Path,
    name: &str,
    shape: &[usize; 2],
    s: &AreaState,
) -> Result<(), CheckpointError> {
    let path = |what: &str| tmp.join(format!("areas/{name}.{what}.npy"));
    for (what, rows) in [("subnode", &s.subnodes), ("history", &s.history)] {
        if !rows.is_empty() {
            let flat: Vec<f32> = rows.concat();
            npy::write_f32(&path(what), &[rows.len(), shape[0], shape[1]], &flat)?;
        }
    }
    for (what, v) in [("sleep", &s.asleep), ("moved", &s.moved)] {
        if !v.is_empty() {
            let v: Vec<i64> = v.iter().map(|&x| x as i64).collect();
            npy::write_i64(&path(what), shape, &v)?;
        }
    }
    if !s.rho.is_empty() {
        npy::write_f32(&path("rho"), shape, &s.rho)?;
    }
    Ok(())
}

/// Reads what [`write_extras`] wrote, where it is there (a missing file is
/// a part the area does not have; the engine checks the shapes).
fn read_extras(
    dir: &Path,
    name: &str,
    nodes: usize,
    s: &mut AreaState,
) -> Result<(), CheckpointError> {
    let path = |what: &str| dir.join(format!("areas/{name}.{what}.npy"));
    let rows = |p: &Path| -> Result<Vec<Vec<f32>>, CheckpointError> {
        let a = read_array::<f32>(p)?;
        if nodes == 0 || a.data.len() % nodes != 0 {
            return Err(invalid(
                p,
                format!("{} values, area has {nodes} nodes", a.data.len()),
            ));
        }
        finite(p, &a.data)?;
        Ok(a.data.chunks(nodes).map(|c| c.to_vec()).collect())
    };
    let counters = |p: &Path| -> Result<Vec<u64>, CheckpointError> {
        let a = read_array::<i64>(p)?;
        if a.data.len() != nodes || a.data.iter().any(|&x| x < 0) {
            return Err(invalid(p, "counters of the wrong size or range"));
        }
        Ok(a.data.into_iter().map(|x| x as u64).collect())
    };
    if path("subnode").exists() {
        s.subnodes = rows(&path("subnode"))?;
    }
    if path("history").exists() {
        s.history = rows(&path("history"))?;
    }
    if path("sleep").exists() {
        s.asleep = counters(&path("sleep"))?;
    }
    if path("moved").exists() {
        s.moved = counters(&path("moved"))?;
        let a = read_array::<f32>(&path("rho"))?;
        if a.data.len() != nodes {
            return Err(invalid(&path("rho"), "references of the wrong size"));
        }
        finite(&path("rho"), &a.data)?;
        s.rho = a.data;
    }
    Ok(())
}

/// Refuses a NaN or infinity in a checkpoint's values (nsp never writes
/// one), naming the file and the first such value.
fn finite(p: &Path, values: &[f32]) -> Result<(), CheckpointError> {
    match values.iter().position(|x| !x.is_finite()) {
        Some(k) => Err(invalid(p, format!("value {k} is {}", values[k]))),
        None => Ok(()),
    }
}

/// Refuses what is not a regular file (reading a FIFO would wait for a
/// writer) with the file's path, as bad input.
fn regular_file(path: &Path) -> Result<(), CheckpointError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(()),
        Ok(m) if m.is_dir() => Err(invalid(path, "is a directory, not a file")),
        Ok(m) => Err(invalid(
            path,
            format!("is {}, not a regular file", crate::model::special_kind(&m)),
        )),
        Err(e) => Err(invalid(path, e.to_string())),
    }
}

/// Reads one `.npy` file of a checkpoint; a missing, truncated or corrupt
/// file is bad input naming the file.
fn read_array<T: npy::NpyElement>(path: &Path) -> Result<npy::NpyArray<T>, CheckpointError> {
    regular_file(path)?;
    npy::read_npy::<T>(path).map_err(|e| match e {
        NpyError::Io { source, .. } => invalid(path, source.to_string()),
        e => invalid(path, e.to_string()),
    })
}

/// Whether `name` (an area or `LINK.CLASS`) can be part of a file name in
/// the checkpoint directory: `[a-z0-9_.]`, not starting with a dot.
fn is_file_stem(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '.')
}

/// Reads a checkpoint directory (or its `checkpoint.json`). Every fault of
/// its files (missing, truncated, corrupt, not a regular file) is
/// [`CheckpointError::Invalid`] naming the file.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let dir = checkpoint_dir(path)?;
    let hpath = dir.join("checkpoint.json");
    let header = read_checked_header(&hpath)?;
    let model = Model::from_value(header.model.clone()).map_err(|e| {
        let e = e.under("model");
        invalid(&hpath, format!("{}: {}", e.path, e.message))
    })?;
    // The names become file names below: nothing that leaves the directory.
    let mut names = header.network.areas.iter().chain(&header.network.classes);
    if let Some((name, _)) = names.find(|(n, _)| !is_file_stem(n)) {
        return Err(invalid(
            &hpath,
            format!("network: \"{name}\" is not an area or class name"),
        ));
    }
    // Each stage file is `[height, width]`, as `write` puts it. Where the
    // model's area has another node count the checkpoint is of another
    // model, which the resume's network check reports (saying what differs).
    let shape_of = |name: &str, nodes: usize| {
        let a = model.areas.iter().find(|a| a.name == name)?;
        let hw = [a.size[1] as usize, a.size[0] as usize];
        (hw[0].checked_mul(hw[1]) == Some(nodes)).then_some(hw)
    };
    let areas = (header.network.areas.iter())
        .map(|(name, nodes)| read_area(&dir, name, *nodes, shape_of(name, *nodes)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut weights = Vec::with_capacity(header.network.classes.len());
    let mut structure = Vec::with_capacity(header.network.classes.len());
    for (name, nnz) in &header.network.classes {
        let m = read_class(&dir, name, *nnz)?;
        weights.push(m.data);
        structure.push((m.indptr, m.indices));
    }
    let switches = read_switches(&hpath, &header)?;
    let plasticity = read_plasticity(&dir, &header, &structure)?;
    Ok(Checkpoint {
        plasticity,
        switches,
        cycle: header.cycle,
        model,
        world: header.world,
        state: State { areas, weights },
        shape: header.network,
        structure,
    })
}

/// The checkpoint directory `path` names: the directory itself or its
/// `checkpoint.json`.
fn checkpoint_dir(path: &Path) -> Result<PathBuf, CheckpointError> {
    if path.is_dir() {
        Ok(path.to_path_buf())
    } else if path.file_name() == Some("checkpoint.json".as_ref()) {
        Ok(path.parent().map(Path::to_path_buf).unwrap_or_default())
    } else if path.exists() {
        Err(invalid(
            path,
            "not a checkpoint directory (expected DIR/checkpoints/cycle_NNNNNN)",
        ))
    } else {
        Err(invalid(path, "no such checkpoint directory"))
    }
}

/// `checkpoint.json`, after checking its format and version (so that an
/// older or foreign file says so instead of a missing key).
fn read_checked_header(hpath: &Path) -> Result<Header, CheckpointError> {
    regular_file(hpath)?;
    let text = std::fs::read_to_string(hpath).map_err(|e| invalid(hpath, e.to_string()))?;
    let raw: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(hpath, format!("not valid JSON: {e}")))?;
    if raw.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(invalid(
            hpath,
            format!("not an nsp checkpoint (no \"format\": \"{FORMAT}\")"),
        ));
    }
    match raw.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == VERSION as u64 => {}
        v => {
            return Err(invalid(
                hpath,
                format!(
                    "checkpoint version {v:?} is not supported (this nsp reads version {VERSION})"
                ),
            ))
        }
    }
    // With the JSON path of the fault (`cycle`, `world.objects[0]`).
    serde_path_to_error::deserialize(&raw).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.inner().to_string();
        invalid(
            hpath,
            if path == "." {
                inner
            } else {
                format!("{path}: {inner}")
            },
        )
    })
}

/// Area `name`'s stages (`areas/NAME.STAGE.npy`, `nodes` values each, of
/// `shape` where the model names the area) and its added parts. A
/// non-finite value is corruption: nsp never checkpoints one (the run's
/// guard and the library refuse to).
fn read_area(
    dir: &Path,
    name: &str,
    nodes: usize,
    shape: Option<[usize; 2]>,
) -> Result<AreaState, CheckpointError> {
    let mut s = AreaState::new(nodes, 0.0);
    for stage in Stage::FLOAT {
        let p = dir.join(format!("areas/{name}.{stage}.npy"));
        let a = read_array::<f32>(&p)?;
        if a.data.len() != nodes {
            return Err(invalid(
                &p,
                format!("{} values, area has {nodes} nodes", a.data.len()),
            ));
        }
        if let Some(hw) = shape.filter(|hw| a.shape != hw[..]) {
            return Err(invalid(
                &p,
                format!("shape {:?}, the area is {hw:?} (height, width)", a.shape),
            ));
        }
        finite(&p, &a.data)?;
        if let Some(slot) = s.float_stage_mut(stage) {
            *slot = a.data;
        }
    }
    let p = dir.join(format!("areas/{name}.refractory.npy"));
    let r = read_array::<i64>(&p)?;
    if r.data.len() != nodes || r.data.iter().any(|&x| !(0..=u32::MAX as i64).contains(&x)) {
        return Err(invalid(
            &p,
            "refractory counters of the wrong size or range",
        ));
    }
    s.refractory = r.data.into_iter().map(|x| x as u32).collect();
    read_extras(dir, name, nodes, &mut s)?;
    Ok(s)
}

/// Class `name`'s links (`links/NAME.npz`), `nnz` of them.
fn read_class(dir: &Path, name: &str, nnz: usize) -> Result<npz::CsrFile, CheckpointError> {
    let p = dir.join(format!("links/{name}.npz"));
    regular_file(&p)?;
    let m = npz::read_csr_npz(&p).map_err(|e| {
        // Every NpzError starts with the file's path; say it once.
        let text = e.to_string();
        let prefix = format!("{}: ", p.display());
        invalid(&p, text.strip_prefix(&prefix).unwrap_or(&text))
    })?;
    if m.nnz() != nnz {
        return Err(invalid(
            &p,
            format!("{} links, checkpoint says {nnz}", m.nnz()),
        ));
    }
    if let Some(k) = m.data.iter().position(|w| !w.is_finite()) {
        return Err(invalid(&p, format!("weight {k} is {}", m.data[k])));
    }
    Ok(m)
}

/// The run-time switches (all on in a checkpoint written before they
/// existed), one per area and class of the network.
fn read_switches(hpath: &Path, header: &Header) -> Result<Switches, CheckpointError> {
    let (n_areas, n_classes) = (header.network.areas.len(), header.network.classes.len());
    let switches = header
        .switches
        .clone()
        .unwrap_or_else(|| Switches::all_on(n_areas, n_classes));
    let scales_fit = switches.scales.is_empty() || switches.scales.len() == n_classes;
    if switches.updating.len() != n_areas || switches.learning.len() != n_classes || !scales_fit {
        return Err(invalid(
            hpath,
            format!(
                "switches: {} areas and {} classes, the network {n_areas} and {n_classes}",
                switches.updating.len(),
                switches.learning.len()
            ),
        ));
    }
    Ok(switches)
}

/// The plastic classes' state of a checkpoint: counters from their
/// `.below.npy` files, topology from their links.
fn read_plasticity(
    dir: &Path,
    header: &Header,
    structure: &[(Vec<u32>, Vec<u32>)],
) -> Result<Vec<ClassState>, CheckpointError> {
    let hpath = dir.join("checkpoint.json");
    let mut out = Vec::new();
    for c in header.plasticity.iter().flatten() {
        let (Some((name, nnz)), Some((indptr, indices))) =
            (header.network.classes.get(c.class), structure.get(c.class))
        else {
            return Err(invalid(&hpath, format!("plasticity: no class {}", c.class)));
        };
        let p = dir.join(format!("links/{name}.below.npy"));
        let z = read_array::<i64>(&p)?;
        if z.data.len() != *nnz || z.data.iter().any(|&x| !(0..=u32::MAX as i64).contains(&x)) {
            return Err(invalid(&p, "counters of the wrong size or range"));
        }
        out.push(ClassState {
            class: c.class,
            // Its columns' range is the network's: the resuming run sets
            // `cols` from the grown class and the engine checks the links.
            topology: Some(crate::csr::Csr {
                rows: indptr.len().saturating_sub(1),
                cols: 0,
                row_ptr: indptr.clone().into(),
                col_idx: indices.clone().into(),
                weights: Vec::new(),
            }),
            below: z.data.into_iter().map(|x| x as u32).collect(),
            link_counts: c.link_counts.clone(),
        });
    }
    Ok(out)
}

/// The first difference between a checkpoint's network (`ck`) and the grown
/// one (`net`), in words: which area or class, and the sizes.
fn shape_difference(ck: &NetworkShape, net: &NetworkShape) -> Option<String> {
    let list = |v: &[(String, usize)]| {
        v.iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (what, whats, unit, a, b) in [
        ("area", "areas", "nodes", &ck.areas, &net.areas),
        ("class", "link classes", "links", &ck.classes, &net.classes),
    ] {
        for (i, ((na, sa), (nb, sb))) in a.iter().zip(b.iter()).enumerate() {
            if na != nb {
                return Some(format!(
                    "{what} {i} is \"{na}\" in the checkpoint, \"{nb}\" in the grown network"
                ));
            }
            if sa != sb {
                return Some(format!(
                    "{what} \"{na}\" has {sa} {unit} in the checkpoint, {sb} in the grown network"
                ));
            }
        }
        if a.len() != b.len() {
            return Some(format!(
                "the checkpoint has {} {whats} ({}), the grown network {} ({})",
                a.len(),
                list(a),
                b.len(),
                list(b)
            ));
        }
    }
    None
}

/// Checks that a checkpoint belongs to this (re-grown) network; the error
/// says what differs.
pub fn check_fits(ck: &Checkpoint, net: &Network, path: &Path) -> Result<(), CheckpointError> {
    // A plastic class' links are the checkpoint's own (rewired); its shape
    // is checked when the engine takes them.
    let plastic = |k: usize| ck.plasticity.iter().any(|c| c.class == k);
    let mut grown = NetworkShape::of(net);
    for (k, c) in grown.classes.iter_mut().enumerate() {
        if let (true, Some(x)) = (plastic(k), ck.shape.classes.get(k)) {
            c.1 = x.1;
        }
    }
    if let Some(d) = shape_difference(&ck.shape, &grown) {
        return Err(invalid(
            path,
            format!("the checkpoint belongs to another model: {d}"),
        ));
    }
    for (k, (c, (indptr, indices))) in net.classes.iter().zip(&ck.structure).enumerate() {
        if plastic(k) {
            continue;
        }
        if c.csr.row_ptr[..] != indptr[..] || c.csr.col_idx[..] != indices[..] {
            let rows = indptr.len().min(c.csr.row_ptr.len()).saturating_sub(1);
            let row = (0..rows)
                .find(|&r| {
                    let (a, b) = (indptr[r] as usize, indptr[r + 1] as usize);
                    let (x, y) = (c.csr.row_ptr[r] as usize, c.csr.row_ptr[r + 1] as usize);
                    indices.get(a..b) != c.csr.col_idx.get(x..y)
                })
                .unwrap_or(rows);
            return Err(invalid(
                path,
                format!(
                    "the links of class {} differ from the grown network (first at sink node {row}): the checkpoint belongs to another model or seed",
                    c.name
                ),
            ));
        }
    }
    Ok(())
}
