//! `nsp sweep merge DIR... --out DIR`: shard tables into one, checking
//! that they are shards of one sweep and that no run is missing or there
//! twice. The merged table is the one a single process writes (rows in
//! run order); its folder reads as that sweep's finished output.

use super::points;
use super::runner::{self, RESULTS_CSV, RESULTS_PARQUET, SWEEP_FILE};
use super::spec::Spec;
use super::table::{self, Row};
use super::{Shard, SweepError};
use crate::record::lock::OutputLock;
use crate::record::outdir;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The spec a shard folder was run with.
fn spec_of(dir: &Path) -> Result<Value, SweepError> {
    let p = dir.join(SWEEP_FILE);
    // Only a regular sweep.json nsp wrote: a FIFO would wait for a writer.
    let v = runner::nsp_sweep_file(dir).ok_or_else(|| {
        SweepError::Input(format!(
            "{}: no sweep.json that nsp wrote (not an nsp sweep folder?)",
            p.display()
        ))
    })?;
    Ok(v["spec"].clone())
}

/// An `--out` a merge may write: a folder (or none yet), and none of the
/// shard folders it reads.
fn check_out(dirs: &[PathBuf], out: &Path) -> Result<(), SweepError> {
    if out.symlink_metadata().is_ok() && !out.is_dir() {
        return Err(SweepError::Input(format!(
            "--out {}: is not a folder",
            out.display()
        )));
    }
    // Merging into one of the shards would clear the rows it reads.
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(d) = dirs.iter().find(|d| same(d, out)) {
        return Err(SweepError::Input(format!(
            "--out {} is the shard folder {}: merge into another folder",
            out.display(),
            d.display()
        )));
    }
    Ok(())
}

/// What a merge did.
#[derive(Clone, Debug)]
pub struct MergeSummary {
    pub out: PathBuf,
    pub runs: usize,
    pub shards: usize,
}

/// Merges the tables of `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<MergeSummary, SweepError> {
    let Some(first) = dirs.first() else {
        return Err(SweepError::Input(
            "merge needs at least one shard folder".into(),
        ));
    };
    check_out(dirs, out)?;
    let spec_value = spec_of(first)?;
    for d in &dirs[1..] {
        if !runner::same_spec(&spec_of(d)?, &spec_value) {
            return Err(SweepError::Input(format!(
                "{} and {} hold shards of different sweeps",
                first.display(),
                d.display()
            )));
        }
    }
    let spec: Spec = serde_json::from_value(spec_value)
        .map_err(|e| SweepError::Input(format!("{}: {e}", first.join(SWEEP_FILE).display())))?;
    let c = spec.check()?;
    let cols = runner::columns(&c);
    let all = points::points(&c);
    let by_key: HashMap<String, usize> = all
        .iter()
        .map(|p| (table::run_key(&p.values, p.seed), p.index))
        .collect();
    let mut rows: BTreeMap<usize, (Row, PathBuf)> = BTreeMap::new();
    for d in dirs {
        let csv = d.join(RESULTS_CSV);
        for r in table::read_csv(&csv, &cols)? {
            let Some(&i) = by_key.get(&r.key) else {
                return Err(SweepError::Input(format!(
                    "{}: a row ({}) that is no run of this sweep",
                    csv.display(),
                    r.key.replace('\u{1f}', ", ")
                )));
            };
            if let Some((_, other)) = rows.get(&i) {
                return Err(SweepError::Input(format!(
                    "run {i} is in both {} and {}",
                    other.display(),
                    csv.display()
                )));
            }
            let p = &all[i];
            let row = Row {
                index: i,
                values: p.values.clone(),
                seed: p.seed,
                measures: r.measures,
                status: r.status,
                seconds: r.seconds,
            };
            rows.insert(i, (row, csv.clone()));
        }
    }
    let missing: Vec<usize> = (0..all.len()).filter(|i| !rows.contains_key(i)).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(SweepError::Input(format!(
            "{} of {} runs are missing (runs {}{}): run or resume their shards first",
            missing.len(),
            all.len(),
            shown.join(", "),
            if missing.len() > 10 { ", ..." } else { "" }
        )));
    }
    let rows: Vec<Row> = rows.into_values().map(|(r, _)| r).collect();
    write_out(out, force, &c, &cols, &rows)?;
    Ok(MergeSummary {
        out: out.to_path_buf(),
        runs: rows.len(),
        shards: dirs.len(),
    })
}

fn write_out(
    out: &Path,
    force: bool,
    c: &super::Checked,
    cols: &table::Columns,
    rows: &[Row],
) -> Result<(), SweepError> {
    if outdir::is_non_empty(out) && !(force && runner::nsp_sweep_file(out).is_some()) {
        return Err(outdir::OutDirError::NotEmpty(out.to_path_buf()).into());
    }
    runner::foreign_manifest(out)?;
    let _lock = OutputLock::acquire(out)?;
    if force {
        runner::clear(out)?;
    }
    let id = serde_json::json!({"nsp_version": env!("CARGO_PKG_VERSION"), "spec": c.spec, "shard": Shard::WHOLE, "runs": rows.len()});
    outdir::write_whole(
        &out.join(SWEEP_FILE),
        serde_json::to_string_pretty(&id).expect("json").as_bytes(),
    )?;
    table::write_parquet(&out.join(RESULTS_PARQUET), cols, rows)?;
    outdir::write_whole(&out.join(RESULTS_CSV), table::to_csv(cols, rows).as_bytes())?;
    super::figure::draw(out, c, cols, rows)?;
    runner::write_manifest(out, c, Shard::WHOLE, "completed")
}
