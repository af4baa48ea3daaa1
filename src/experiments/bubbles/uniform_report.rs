//! The uniform-input part of the `bubbles` report: prediction, measured
//! onset, lattice, drift, probabilistic twin and the Kohonen-style network
//! (see [`super::uniform`]), with its figure.

use super::marked_torus_plot;
use super::stability::{Stability, TorusLattice};
use super::uniform::{self, Config, Fit, Lattice, MeasuredOnset, Winner};
use crate::experiments::data::{DataIndex, MeasurementData};
use crate::experiments::round_to;
use crate::experiments::{ExperimentError, ExperimentOptions};
use crate::model::GrowthMode;
use crate::render::compose::image_grid;
use crate::render::plot;
use serde::Serialize;

/// The uniform state at the predicted onset.
#[derive(Clone, Debug, Serialize)]
pub struct OnsetState {
    pub output: f64,
    pub net_input: f64,
    pub inhibition: f64,
    pub lambda_0: f64,
    pub k_star: f64,
    pub k_sheet: f64,
}

/// `uniform` in report.json.
#[derive(Clone, Debug, Serialize)]
pub struct UniformReport {
    pub protocol: uniform::Protocol,
    pub sheet: [usize; 2],
    pub onset_state: Option<OnsetState>,
    pub measured: MeasuredOnset,
    pub weighted: Lattice,
    pub probabilistic: Lattice,
    /// The twin's onset predicted from its own grown links.
    pub probabilistic_onset_predicted: Option<f64>,
    /// The Kohonen-style network's winner on the same input.
    pub kohonen: Winner,
    pub kohonen_engine: String,
    /// The fitted lattice and kernel scale when the protocol asks for a
    /// commensurate kernel.
    pub fit: Option<Fit>,
    /// `[a, lambda_max]` of the prediction over the search range.
    pub lambda_curve: Vec<[f64; 2]>,
    /// The torus' five fastest growing lattices at the lattice's
    /// calibration, fastest first
    /// ([`super::stability::Stability::torus_lattices`]).
    pub torus_lattices: Vec<TorusLattice>,
}

/// The keys of the uniform part, and the part itself.
pub struct UniformOutcome {
    pub onset_predicted: Option<f64>,
    pub onset_measured: Option<f64>,
    pub spacing_hex_predicted: Option<f64>,
    pub report: UniformReport,
    pub figure: String,
    pub data: Option<DataIndex>,
}

/// The protocol of a `--quick` run: the onset bracketed at 0.9 and 1.1
/// times the prediction, shorter runs (tests use it).
fn quick(cfg: &mut Config, predicted: Option<f64>) {
    let p = &mut cfg.protocol;
    if let Some(a) = predicted {
        p.search = [0.9 * a, 1.1 * a];
    }
    p.scan_steps = 1;
    p.bisect_steps = 0;
    p.onset_cycles = p.onset_cycles.min(800);
    p.lattice_cycles = p.lattice_cycles.min(1600);
    p.drift_cycles = p.drift_cycles.min(400);
}

/// The builtin sheet, with its kernel scaled to fit the sheet when the
/// protocol says so.
fn commensurate(cfg: Config, seed: u64) -> Result<(Config, Option<Fit>), ExperimentError> {
    if !cfg.protocol.commensurate {
        return Ok((cfg, None));
    }
    let (c, fit) = cfg.commensurate(seed)?;
    Ok((c, Some(fit)))
}

/// Runs the uniform part for the seed of `opts` (see the module
/// documentation of [`super::uniform`]).
pub fn run(opts: &ExperimentOptions, default_seed: u64) -> Result<UniformOutcome, ExperimentError> {
    let seed = opts.seed_or(default_seed);
    let cfg = crate::experiments::config::load(opts, "bubbles", "bubbles_uniform")?;
    let cfg: Config = serde_json::from_value(cfg).map_err(ExperimentError::failed)?;
    cfg.protocol.check().map_err(ExperimentError::Failed)?;
    let (mut cfg, fit) = commensurate(cfg, seed)?;
    let (st, onset) = uniform::predict(&cfg, seed)?;
    let predicted = onset.map(|o| o.a);
    if opts.quick {
        quick(&mut cfg, predicted);
    }
    let measured = uniform::measure_onset(&cfg, seed, opts.backend)?;
    // The lattice sits above the measured onset (the prediction when none
    // was measured, so that the figures still show something).
    let base = measured
        .onset
        .or(predicted)
        .unwrap_or(cfg.protocol.search[1]);
    let a = cfg.protocol.lattice_factor * base;
    let torus_lattices = torus_prediction(&st, onset.is_some(), a);
    let m = cfg.sheet(seed, a, GrowthMode::Weighted)?;
    let (weighted, w_run) = uniform::lattice(&cfg, &m, opts.backend)?;
    // The twin sits as far above its own predicted onset.
    let (_, twin_onset) = uniform::predict_twin(&cfg, seed)?;
    let twin_a = cfg.protocol.lattice_factor * twin_onset.map_or(base, |o| o.a);
    let (probabilistic, p_run) = uniform::lattice(&cfg, &cfg.twin(seed, twin_a)?, opts.backend)?;
    let (kohonen, k_run) = uniform::kohonen(&cfg, seed, opts.backend)?;
    let p = &cfg.protocol;
    let lambda_curve: Vec<[f64; 2]> = (0..=60)
        .map(|i| {
            let a = p.search[0] + (p.search[1] - p.search[0]) * i as f64 / 60.0;
            [a, st.uniform(a).lambda_max]
        })
        .collect();
    let (w, h) = (w_run.width, w_run.height);
    let title = format!(
        "uniform input {} on a wrap-bordered {w}x{h} sheet, a_E = {a:.3}{} (red: bubble centres)",
        p.input,
        fit.map_or(String::new(), |f| format!(
            ", kernel x {:.3} to fit {} x {} bubbles",
            f.scale, f.columns, f.rows
        ))
    );
    let figure = "bubbles_uniform.png".to_string();
    let runs = [&w_run, &p_run, &k_run];
    let fig = draw(runs, &title, predicted, &measured, &lambda_curve)?;
    crate::draw::save_png(&fig, &opts.out.join(&figure)).map_err(ExperimentError::failed)?;
    let data = write_data(opts, &measured, [&w_run, &p_run, &k_run])?;
    let report = UniformReport {
        protocol: cfg.protocol.clone(),
        sheet: [w, h],
        onset_state: onset.map(|o| OnsetState {
            output: round_to(o.uniform.output, 5),
            net_input: round_to(o.uniform.net_input, 5),
            inhibition: round_to(o.uniform.inhibition, 5),
            lambda_0: round_to(o.uniform.lambda_0, 5),
            k_star: round_to(o.k_star, 5),
            k_sheet: round_to(o.k_sheet, 5),
        }),
        measured,
        weighted,
        probabilistic,
        probabilistic_onset_predicted: twin_onset.map(|o| round_to(o.a, 5)),
        kohonen,
        kohonen_engine: k_run.engine.clone(),
        lambda_curve,
        fit,
        torus_lattices,
    };
    Ok(UniformOutcome {
        onset_predicted: predicted,
        onset_measured: report.measured.onset,
        spacing_hex_predicted: onset.as_ref().map(uniform::hex_spacing),
        report,
        figure,
        data,
    })
}

/// The uniform sheet's figure: the three sheets as they formed (weighted and
/// probabilistic growth, the Kohonen-style network), bubble centres marked,
/// under `title`; below them lambda_max against the calibration with the
/// measured contrasts.
fn draw(
    runs: [&uniform::SheetRun; 3],
    title: &str,
    predicted: Option<f64>,
    measured: &MeasuredOnset,
    lambda_curve: &[[f64; 2]],
) -> Result<image::RgbaImage, ExperimentError> {
    // Each sheet as its formation ended: its first sample (a lattice run
    // takes a second after the drift control, which the figure leaves out).
    let formed = |r: &uniform::SheetRun| r.samples.first().map(|s| s.1.clone()).unwrap_or_default();
    // Each sheet at its own size: the Kohonen-style network keeps its
    // file's sheet when the thesis' sheet is set to another.
    let names = [
        "weighted growth",
        "probabilistic growth",
        "Kohonen-style network",
    ];
    let panels = runs
        .iter()
        .zip(names)
        .map(|(r, name)| marked_torus_plot(&formed(r), r.width, r.height, name))
        .collect();
    let curve = plot::line_plot_image(
        &format!(
            "onset: predicted {} (lambda_max = 1), measured {}",
            predicted.map_or("none".into(), |a| format!("{a:.3}")),
            measured.onset.map_or("none".into(), |a| format!("{a:.3}"))
        ),
        "excitatory calibration a_E",
        "lambda_max (line) / output contrast (points)",
        &[
            (
                "lambda_max of the uniform state".to_string(),
                lambda_curve.iter().map(|v| (v[0], v[1])).collect(),
            ),
            ("measured contrast (max - min output)".to_string(), {
                let mut r: Vec<(f64, f64)> = measured.runs.iter().map(|v| (v[0], v[1])).collect();
                r.sort_by(|a, b| a.0.total_cmp(&b.0));
                r
            }),
        ],
    )
    .map_err(ExperimentError::failed)?;
    Ok(image_grid(
        &[(Some(title.to_string()), panels), (None, vec![curve])],
        6,
    ))
}

/// The torus' five fastest growing lattices at calibration `a`, rounded
/// for the report; none without a predicted onset (the kernels then single
/// out no mode).
fn torus_prediction(st: &Stability, onset: bool, a: f64) -> Vec<TorusLattice> {
    if !onset {
        return Vec::new();
    }
    st.torus_lattices(&st.uniform(a), 5)
        .into_iter()
        .map(|t| TorusLattice {
            growth: t.growth.map(|g| round_to(g, 6)),
            mean_growth: round_to(t.mean_growth, 6),
            spacing: round_to(t.spacing, 4),
            ..t
        })
        .collect()
}

/// The sheets the uniform marks are computed from, as `.npy` (see
/// [`crate::experiments::data`]): the onset runs' last outputs, the
/// weighted lattice and its probabilistic twin at the end of formation and
/// of the drift control, and the Kohonen-style network's sheet.
fn write_data(
    opts: &ExperimentOptions,
    measured: &MeasuredOnset,
    [weighted, twin, kohonen]: [&uniform::SheetRun; 3],
) -> Result<Option<DataIndex>, ExperimentError> {
    let mut d = MeasurementData::new(opts);
    if !d.enabled() {
        return Ok(None);
    }
    let (w, h) = (weighted.width, weighted.height);
    let sheets = |r: &uniform::SheetRun| -> Vec<f32> {
        r.samples.iter().flat_map(|s| s.1.iter().copied()).collect()
    };
    let runs: Vec<f64> = measured.runs.iter().flatten().copied().collect();
    d.array(
        "onset_runs.npy",
        &[measured.runs.len(), 2],
        &runs,
        "onset run (in the order run) x [excitatory calibration a_E, max - min of the visual output]",
    )?;
    let outs: Vec<f32> = measured.outputs.iter().flatten().copied().collect();
    d.array(
        "onset_outputs.npy",
        &[measured.outputs.len(), h, w],
        &outs,
        "onset run x row x column: the visual output after the run's last cycle",
    )?;
    let lattice = "[end of formation, end of the drift control] x row x column: the visual output (wrap-bordered sheet)";
    d.array(
        "lattice.npy",
        &[weighted.samples.len(), h, w],
        &sheets(weighted),
        &format!("weighted growth, {lattice}"),
    )?;
    d.array(
        "probabilistic.npy",
        &[twin.samples.len(), twin.height, twin.width],
        &sheets(twin),
        &format!("the probabilistic twin, {lattice}"),
    )?;
    d.array(
        "kohonen.npy",
        &[kohonen.samples.len(), kohonen.height, kohonen.width],
        &sheets(kohonen),
        "[end of the lattice cycles] x row x column: the Kohonen-style network's output",
    )?;
    Ok(d.finish())
}

/// Whether a probabilistic lattice passes (cv <= 0.3 of at least seven
/// bubbles, so that a few scattered fragments do not count as a lattice).
pub fn probabilistic_ok(l: &Lattice) -> bool {
    l.bubbles >= 7 && l.spacing_cv.is_some_and(|c| c <= 0.3)
}
