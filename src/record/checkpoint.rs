//! Checkpoints: everything needed to continue a run, in a directory
//! `DIR/checkpoints/cycle_NNNNNN/`:
//!
//! ```text
//! checkpoint.json          format, version, next cycle, seed, resolved model,
//!                          world state, network shape
//! areas/AREA.STAGE.npy     every float stage (float32 [height, width])
//! areas/AREA.refractory.npy  the refractory counters (int64 [height, width])
//! links/LINK.CLASS.npz     every class' weights (SciPy CSR)
//! ```
//!
//! The directory is written under a temporary name and renamed when whole,
//! so a killed run leaves only complete checkpoints.

use super::npy::{self, NpyError};
use super::npz::{self, NpzError};
use crate::model::{Model, ModelError};
use crate::network::Network;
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
}

/// The directory name of the checkpoint taken before cycle `cycle`.
pub fn dir_name(cycle: u64) -> String {
    format!("cycle_{cycle:06}")
}

const FLOAT_STAGES: [Stage; 6] = [
    Stage::NetInput,
    Stage::Inhibition,
    Stage::Activation,
    Stage::Output,
    Stage::Depression,
    Stage::Average,
];

/// Writes a checkpoint of `state` (taken before cycle `cycle`) to
/// `parent/cycle_NNNNNN/`, whole or not at all.
pub fn write(
    parent: &Path,
    model: &Model,
    net: &Network,
    cycle: u64,
    state: &State,
    world: &WorldState,
) -> Result<PathBuf, CheckpointError> {
    let final_dir = parent.join(dir_name(cycle));
    let tmp = parent.join(format!(".{}.tmp", dir_name(cycle)));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir_all(tmp.join("areas")).map_err(io(&tmp))?;
    std::fs::create_dir_all(tmp.join("links")).map_err(io(&tmp))?;
    for (a, s) in net.areas.iter().zip(&state.areas) {
        let shape = [a.height, a.width];
        for stage in FLOAT_STAGES {
            let p = tmp.join(format!("areas/{}.{}.npy", a.name, stage));
            npy::write_f32(&p, &shape, s.float_stage(stage))?;
        }
        let r: Vec<i64> = s.refractory.iter().map(|&r| r as i64).collect();
        npy::write_i64(
            &tmp.join(format!("areas/{}.refractory.npy", a.name)),
            &shape,
            &r,
        )?;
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
    let header = Header {
        format: FORMAT.into(),
        version: VERSION,
        cycle,
        seed: model.seed,
        model: serde_json::to_value(model.resolved()).map_err(|e| invalid(&tmp, e.to_string()))?,
        world: world.clone(),
        network: NetworkShape::of(net),
    };
    let text = serde_json::to_string_pretty(&header).map_err(|e| invalid(&tmp, e.to_string()))?;
    npy::write_atomic(&tmp.join("checkpoint.json"), text.as_bytes()).map_err(io(&tmp))?;
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir).map_err(io(&final_dir))?;
    }
    std::fs::rename(&tmp, &final_dir).map_err(io(&final_dir))?;
    Ok(final_dir)
}

/// Reads a checkpoint directory (or its `checkpoint.json`).
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let dir = if path.is_dir() {
        path.to_path_buf()
    } else if path.file_name() == Some("checkpoint.json".as_ref()) {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    } else if path.exists() {
        return Err(invalid(
            path,
            "not a checkpoint directory (expected DIR/checkpoints/cycle_NNNNNN)",
        ));
    } else {
        return Err(invalid(path, "no such checkpoint directory"));
    };
    let hpath = dir.join("checkpoint.json");
    let text = std::fs::read_to_string(&hpath).map_err(io(&hpath))?;
    let raw: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(&hpath, format!("not valid JSON: {e}")))?;
    if raw.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(invalid(
            &hpath,
            format!("not an nsp checkpoint (no \"format\": \"{FORMAT}\")"),
        ));
    }
    match raw.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == VERSION as u64 => {}
        v => {
            return Err(invalid(
                &hpath,
                format!(
                    "checkpoint version {v:?} is not supported (this nsp reads version {VERSION})"
                ),
            ))
        }
    }
    let header: Header = serde_json::from_value(raw).map_err(|e| invalid(&hpath, e.to_string()))?;
    let model = Model::from_value(header.model.clone())?;
    let mut areas = Vec::with_capacity(header.network.areas.len());
    for (name, nodes) in &header.network.areas {
        let mut s = AreaState::new(*nodes, 0.0);
        for stage in FLOAT_STAGES {
            let p = dir.join(format!("areas/{name}.{stage}.npy"));
            let a = npy::read_npy::<f32>(&p)?;
            if a.data.len() != *nodes {
                return Err(invalid(
                    &p,
                    format!("{} values, area has {nodes} nodes", a.data.len()),
                ));
            }
            let slot = match stage {
                Stage::NetInput => &mut s.net_input,
                Stage::Inhibition => &mut s.inhibition,
                Stage::Activation => &mut s.activation,
                Stage::Output => &mut s.output,
                Stage::Depression => &mut s.depression,
                _ => &mut s.average,
            };
            *slot = a.data;
        }
        let p = dir.join(format!("areas/{name}.refractory.npy"));
        let r = npy::read_npy::<i64>(&p)?;
        if r.data.len() != *nodes || r.data.iter().any(|&x| !(0..=u32::MAX as i64).contains(&x)) {
            return Err(invalid(
                &p,
                "refractory counters of the wrong size or range",
            ));
        }
        s.refractory = r.data.into_iter().map(|x| x as u32).collect();
        areas.push(s);
    }
    let mut weights = Vec::with_capacity(header.network.classes.len());
    let mut structure = Vec::with_capacity(header.network.classes.len());
    for (name, nnz) in &header.network.classes {
        let p = dir.join(format!("links/{name}.npz"));
        let m = npz::read_csr_npz(&p)?;
        if m.nnz() != *nnz {
            return Err(invalid(
                &p,
                format!("{} links, checkpoint says {nnz}", m.nnz()),
            ));
        }
        weights.push(m.data);
        structure.push((m.indptr, m.indices));
    }
    Ok(Checkpoint {
        cycle: header.cycle,
        model,
        world: header.world,
        state: State { areas, weights },
        shape: header.network,
        structure,
    })
}

/// Checks that a checkpoint belongs to this (re-grown) network.
pub fn check_fits(ck: &Checkpoint, net: &Network, path: &Path) -> Result<(), CheckpointError> {
    let shape = NetworkShape::of(net);
    if shape != ck.shape {
        return Err(invalid(
            path,
            "the checkpoint belongs to another model: its areas or link classes differ from the grown network",
        ));
    }
    for (c, (indptr, indices)) in net.classes.iter().zip(&ck.structure) {
        if &c.csr.row_ptr != indptr || &c.csr.col_idx != indices {
            return Err(invalid(
                path,
                format!("the links of class {} differ from the grown network: the checkpoint belongs to another model or seed", c.name),
            ));
        }
    }
    Ok(())
}
