//! `nsp experiment NAME`: one thesis experiment into its output folder.

use super::InputError;
use crate::{CalibrationArg, ExperimentArgs};
use std::path::PathBuf;

/// Runs experiment NAME into its folder: manifest first, then the
/// experiment, then report.json (also printed on stdout).
pub fn experiment(a: ExperimentArgs) -> anyhow::Result<()> {
    let ExperimentArgs {
        name,
        out,
        backend,
        quick,
        seed,
        seeds,
        force,
        quiet,
        calibration,
        set,
    } = a;
    if !nsp::experiments::NAMES.contains(&name.as_str()) {
        return Err(
            InputError(nsp::experiments::ExperimentError::Unknown(name).to_string()).into(),
        );
    }
    if calibration.is_some() && name != "neurobot2" {
        return Err(InputError(format!(
            "--calibration: only neurobot2 takes it, not {name}"
        ))
        .into());
    }
    let explicit = out.is_some();
    let out = out.unwrap_or_else(|| PathBuf::from("nsp-out/experiments").join(&name));
    let opts = nsp::experiments::ExperimentOptions {
        out: out.clone(),
        backend: backend.into(),
        quick,
        quiet,
        seed,
        seeds: seeds.map(|n| usize::try_from(n).unwrap_or(usize::MAX)),
        calibration: calibration
            .map(|CalibrationArg::Homeostatic| nsp::model::CalibrationMode::Homeostatic),
        data: None,
        set: set
            .iter()
            .map(|s| nsp::experiments::config::Setting::parse(s))
            .collect::<Result<_, _>>()
            .map_err(InputError)?,
    };
    check_seeds(&name, &opts)?;
    nsp::experiments::config::check(&name, &opts.set).map_err(|e| InputError(e.to_string()))?;
    let text = run_into(&name, &opts, force || !explicit)?;
    super::out(&format!("{text}\n"))?;
    if !quiet {
        eprintln!(
            "nsp: experiment {name} -> {}",
            out.join("report.json").display()
        );
    }
    Ok(())
}

/// Runs experiment `name` into `opts.out` (an earlier output there
/// replaced only if `replace`): the folder checked and locked, its earlier
/// output set aside, the manifest first, then the experiment, then
/// report.json (its text returned); the earlier output removed once the
/// report is written.
fn run_into(
    name: &str,
    opts: &nsp::experiments::ExperimentOptions,
    replace: bool,
) -> anyhow::Result<String> {
    use nsp::record::outdir;
    let out = &opts.out;
    let input = |e: outdir::OutDirError| -> anyhow::Error {
        if e.is_input() {
            InputError(e.to_string()).into()
        } else {
            e.into()
        }
    };
    outdir::check(out, replace).map_err(input)?;
    let _lock = nsp::record::lock::OutputLock::acquire(out).map_err(input)?;
    outdir::check_held(out, replace).map_err(input)?;
    // The earlier output stays (set aside) until this run has completed.
    let previous = nsp::record::previous::set_aside(out)?;
    // The manifest marks the directory as nsp output from the start.
    let manifest = |status: &str| {
        let m = serde_json::json!({"nsp_version": env!("CARGO_PKG_VERSION"),
                                   "experiment": name, "quick": opts.quick, "status": status});
        outdir::write_whole(&out.join(outdir::MANIFEST), m.to_string().as_bytes())
    };
    let run = || -> anyhow::Result<String> {
        manifest("running")?;
        let report = run_quietly_under_settings(name, opts).map_err(|e| {
            let _ = manifest("failed");
            match e {
                nsp::experiments::ExperimentError::Input(m) => InputError(m).into(),
                other => anyhow::Error::from(other),
            }
        })?;
        let text = serde_json::to_string_pretty(&report)?;
        outdir::write_whole(&out.join("report.json"), text.as_bytes())?;
        manifest("completed")?;
        Ok(text)
    };
    let ended = run();
    match &ended {
        Ok(_) => previous.discard_after_success(),
        Err(_) => previous.say_kept(false),
    }
    ended
}

/// [`nsp::experiments::run`]; with settings, a panic is the settings'
/// fault and becomes one error line (experiments::run says so), so the
/// default hook's report is silenced meanwhile.
fn run_quietly_under_settings(
    name: &str,
    opts: &nsp::experiments::ExperimentOptions,
) -> Result<serde_json::Value, nsp::experiments::ExperimentError> {
    let hook = (!opts.set.is_empty()).then(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        previous
    });
    let result = nsp::experiments::run(name, opts);
    if let Some(previous) = hook {
        std::panic::set_hook(previous);
    }
    result
}

/// Seeds S .. S + N - 1, as the experiment will run them (its defaults
/// where a flag is absent), must all exist: checked before anything is
/// written.
fn check_seeds(name: &str, opts: &nsp::experiments::ExperimentOptions) -> Result<(), InputError> {
    let spec = nsp::experiments::spec_for(name, opts).map_err(|e| InputError(e.to_string()))?;
    let (first, n) = nsp::experiments::seeds_of(&spec, opts);
    if n == 0 {
        return Err(InputError("--seeds: must be at least 1".into()));
    }
    if first.checked_add(n as u64 - 1).is_none() {
        return Err(InputError(format!(
            "--seed {first} with {n} seeds: the last seed would be past 2^64 - 1 \
             (give a smaller --seed, or fewer --seeds)"
        )));
    }
    Ok(())
}
