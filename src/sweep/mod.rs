//! Parameter sweeps (docs/sweeps.md): a spec names a base model,
//! parameters by JSON path, seeds, cycles and measures; every run is a
//! row of `DIR/results.csv` and `DIR/results.parquet`. Runs that grow the
//! same links grow once and run as a batch spread over the cores
//! ([`batch`]); each is bit for bit its own `nsp run --backend cpu`.
//! Shards (`--shard I/N`, Slurm arrays) split the runs; [`merge`] puts
//! them back together; a rerun skips finished rows.

pub mod batch;
pub mod figure;
pub mod measures;
pub mod merge;
pub mod points;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod table;

use std::path::{Path, PathBuf};
use thiserror::Error;

pub use points::Point;
pub use spec::{Checked, Spec};
pub use table::{Columns, Row};

#[derive(Debug, Error)]
pub enum SweepError {
    /// A fault in the spec, with its JSON path (exit code 2).
    #[error("sweep spec: {path}: {message}")]
    Spec { path: String, message: String },
    /// A bad flag or shard (exit code 2).
    #[error("{0}")]
    Input(String),
    /// A results table that does not read (exit code 2 for merge input).
    #[error("{}: line {line}: {message}", path.display())]
    Table {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(transparent)]
    OutDir(#[from] crate::record::outdir::OutDirError),
    #[error(transparent)]
    Growth(#[from] crate::growth::GrowthError),
    #[error(transparent)]
    Engine(#[from] crate::engine::EngineError),
    #[error("parquet: {0}")]
    Parquet(String),
    #[error("{0}")]
    Io(String),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
}

impl SweepError {
    pub fn io(path: &Path, e: std::io::Error) -> SweepError {
        SweepError::Io(format!("{}: {e}", path.display()))
    }

    /// Whether the fault is the user's input (exit code 2).
    pub fn is_input(&self) -> bool {
        match self {
            SweepError::Spec { .. } | SweepError::Input(_) | SweepError::Table { .. } => true,
            SweepError::OutDir(e) => e.is_input(),
            SweepError::Growth(crate::growth::GrowthError::Invalid { .. }) => true,
            _ => false,
        }
    }
}

/// Which share of the runs this process does: runs `i, i + n, ...`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `I/N` with I from 0 to N-1.
    pub fn parse(s: &str) -> Result<Shard, SweepError> {
        let bad = || {
            SweepError::Input(format!(
                "--shard: expected I/N with 0 <= I < N, got \"{s}\""
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        Shard::new(index, count).ok_or_else(bad)
    }

    pub fn new(index: usize, count: usize) -> Option<Shard> {
        (count > 0 && index < count).then_some(Shard { index, count })
    }

    /// The shard a Slurm array task is: `SLURM_ARRAY_TASK_ID` of
    /// `SLURM_ARRAY_TASK_COUNT` (ids from 0, as the script `--slurm`
    /// writes asks for). `None` outside an array.
    pub fn from_slurm() -> Result<Option<Shard>, SweepError> {
        let (Ok(id), Ok(count)) = (
            std::env::var("SLURM_ARRAY_TASK_ID"),
            std::env::var("SLURM_ARRAY_TASK_COUNT"),
        ) else {
            return Ok(None);
        };
        let bad = || {
            SweepError::Input(format!(
                "SLURM_ARRAY_TASK_ID={id} SLURM_ARRAY_TASK_COUNT={count}: expected 0 <= id < count"
            ))
        };
        let (i, n) = (
            id.parse().map_err(|_| bad())?,
            count.parse().map_err(|_| bad())?,
        );
        Shard::new(i, n).map(Some).ok_or_else(bad)
    }
}

/// Everything `nsp sweep` can be told.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub out: PathBuf,
    pub backend: crate::engine::Backend,
    pub shard: Shard,
    /// Replace an earlier sweep's output in `out` instead of resuming it.
    pub force: bool,
    pub quiet: bool,
    /// Raised, the runs not started yet are left for a rerun.
    pub stop: Option<crate::interrupt::StopFlag>,
}

/// What a finished sweep reports.
#[derive(Clone, Debug)]
pub struct SweepSummary {
    pub out: PathBuf,
    /// Runs in this shard, and how many of them an earlier run had done.
    pub runs: usize,
    pub resumed: usize,
    /// Growths done (one per topology).
    pub growths: usize,
    pub seconds: f64,
    /// The engine note of the first run.
    pub engine: String,
    pub complete: bool,
}

/// Runs a sweep's shard into `opts.out`; see [`runner::run`].
pub fn run(spec: Spec, opts: &SweepOptions) -> Result<SweepSummary, SweepError> {
    runner::run(spec.check()?, opts)
}
