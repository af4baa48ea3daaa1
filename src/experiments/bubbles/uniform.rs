//! The uniform-input sheet of the `bubbles` experiment: a wrap-bordered
//! visual sheet under a constant, uniform retina, its predicted and
//! measured onset of patterning, the lattice above the onset (spacing,
//! hexagonal order, drift under the stationary input), its probabilistic
//! twin, and a Kohonen-style winner-take-all network on the same input
//! (docs/experiments.md, `## bubbles`). The model and the protocol are
//! `assets/experiments/bubbles_uniform.json`.

use super::stability::{hexagonal_spacing, Onset, Stability};
use crate::engine::Backend;
use crate::experiments::metrics::{self, Region};
use crate::experiments::ExperimentError;
use crate::model::{GrowthMode, Model};
use crate::network::Network;
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The experiment's model and protocol.
pub const CONFIG_JSON: &str = include_str!("../../../assets/experiments/bubbles_uniform.json");

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

/// `assets/experiments/bubbles_uniform.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub protocol: Protocol,
    /// The sheet: `retina` (input) one-to-one into `visual`, whose lateral
    /// gross-link `vc2vc` makes the pattern.
    pub model: Value,
    /// The Kohonen-style network: the same areas and input, local
    /// excitation and global inhibition.
    pub kohonen: Value,
    /// The probabilistic twin's lateral gross-links (replacing the sheet's
    /// visual -> visual links; grown `probabilistic`).
    pub probabilistic_links: Value,
}

/// The protocol (see the module documentation).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// The retina's constant output.
    pub input: f32,
    /// The excitatory calibration range searched for the onset, and the
    /// scan's steps (then bisection).
    pub search: [f64; 2],
    pub scan_steps: usize,
    pub bisect_steps: usize,
    /// Cycles of each onset run.
    pub onset_cycles: u64,
    /// A run has patterned when max - min of the visual output exceeds it.
    pub pattern_contrast: f32,
    /// The lattice runs at this multiple of the measured onset.
    pub lattice_factor: f64,
    pub lattice_cycles: u64,
    /// Further cycles of the stationary-input drift control.
    pub drift_cycles: u64,
    /// When true, the lateral link's lengths are scaled so that the
    /// predicted hexagonal lattice fits the sheet ([`Config::commensurate`]):
    /// a lattice that does not fit a torus is strained, which moves its
    /// spacing off the prediction for a reason that is not the model's.
    #[serde(default)]
    pub commensurate: bool,
}

impl Protocol {
    /// Whether the protocol can run: every stretch of cycles at least one
    /// long, at least one scan step, an increasing search range.
    pub fn check(&self) -> Result<(), String> {
        for (key, n) in [
            ("onset_cycles", self.onset_cycles),
            ("lattice_cycles", self.lattice_cycles),
            ("drift_cycles", self.drift_cycles),
            ("scan_steps", self.scan_steps as u64),
        ] {
            if n == 0 {
                return Err(format!("protocol.{key} must be at least 1"));
            }
        }
        let [lo, hi] = self.search;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi) {
            return Err(format!(
                "protocol.search [{lo}, {hi}] must be two increasing positive calibrations"
            ));
        }
        Ok(())
    }

    /// The cycle after which the lattice (and the Kohonen-style network)
    /// is read: the last of `lattice_cycles`, which must be at least 1.
    pub fn last_lattice_cycle(&self) -> Result<u64, ExperimentError> {
        self.lattice_cycles
            .checked_sub(1)
            .ok_or_else(|| failed("protocol.lattice_cycles must be at least 1"))
    }
}

/// The hexagonal lattice that fits the sheet, and the kernel scale that
/// makes the prediction match it.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Fit {
    /// Bubbles across the width, and rows (even, so that the shifted rows
    /// close on the torus).
    pub columns: usize,
    pub rows: usize,
    /// `rows * (sqrt 3 / 2) * (width / columns) / height - 1`: how far the
    /// rows must be squeezed (< 0) or stretched to fit.
    pub strain: f64,
    /// `width / columns`, the spacing the prediction is brought to.
    pub target: f64,
    /// The factor on the lateral link's range and sigmas.
    pub scale: f64,
    /// The hexagonal spacing predicted with the scaled kernel.
    pub predicted: f64,
}

/// The fitting lattice for a predicted spacing `spacing` on a `width x
/// height` torus: `columns` such that `width / columns` lies in `[0.6, 1]
/// spacing` (the kernel is only ever shrunk, by at most 40 %), an even
/// number of rows, the least `|strain|`. `None` when no column count fits.
pub fn lattice_fit(width: usize, height: usize, spacing: f64) -> Option<(usize, usize, f64)> {
    let (w, h) = (width as f64, height as f64);
    let row = 3f64.sqrt() / 2.0;
    let mut best: Option<(usize, usize, f64)> = None;
    for n in 1..=width {
        let a = w / n as f64;
        if a > spacing || a < 0.6 * spacing {
            continue;
        }
        let rows = h / (row * a);
        for m in [
            2 * (rows / 2.0).floor() as usize,
            2 * (rows / 2.0).ceil() as usize,
        ] {
            if m == 0 {
                continue;
            }
            let strain = m as f64 * row * a / h - 1.0;
            if best.is_none_or(|b| strain.abs() < b.2.abs()) {
                best = Some((n, m, strain));
            }
        }
    }
    best
}

impl Config {
    pub fn builtin() -> Config {
        serde_json::from_str(CONFIG_JSON).expect("assets/experiments/bubbles_uniform.json parses")
    }

    /// The sheet's model with seed `seed`, excitatory calibration `a` and
    /// the lateral link grown in `mode`.
    pub fn sheet(&self, seed: u64, a: f64, mode: GrowthMode) -> Result<Model, ExperimentError> {
        self.sheet_of(self.model.clone(), seed, a, mode)
    }

    /// The probabilistic twin: the sheet with the lateral gross-links of
    /// `probabilistic_links`, grown `probabilistic`.
    pub fn twin(&self, seed: u64, a: f64) -> Result<Model, ExperimentError> {
        let mut v = self.model.clone();
        let links = v["links"].as_array().cloned().unwrap_or_default();
        let mut kept: Vec<Value> = links
            .into_iter()
            .filter(|l| !(l["from"] == "visual" && l["to"] == "visual"))
            .collect();
        let own = kept.len();
        kept.extend(
            self.probabilistic_links
                .as_array()
                .cloned()
                .unwrap_or_default(),
        );
        v["links"] = Value::Array(kept);
        self.sheet_of(v, seed, a, GrowthMode::Probabilistic)
            .map_err(|e| failed(twin_path(&e.to_string(), own)))
    }

    /// The sheet with the lengths of its lateral links (`range`, `sigma`,
    /// `sigma_e`, `sigma_i`) multiplied by `f`.
    pub fn scaled(&self, f: f64) -> Config {
        let mut c = self.clone();
        if let Some(links) = c.model["links"].as_array_mut() {
            for l in links
                .iter_mut()
                .filter(|l| l["from"] == "visual" && l["to"] == "visual")
            {
                for key in ["range", "sigma", "sigma_e", "sigma_i"] {
                    if let Some(x) = l["connectivity"][key].as_f64() {
                        l["connectivity"][key] = serde_json::json!(x * f);
                    }
                }
            }
        }
        c
    }

    /// The sheet whose predicted hexagonal lattice fits it: the shipped
    /// kernel's prediction picks the lattice ([`lattice_fit`]), then the
    /// kernel's lengths are scaled by bisection until the predicted
    /// hexagonal spacing is `width / columns` to 0.1 %. Only the
    /// prediction is used, never a simulated spacing; weighted growth has
    /// no draw, so the result is the same for every seed.
    pub fn commensurate(&self, seed: u64) -> Result<(Config, Fit), ExperimentError> {
        let spacing_at = |f: f64| -> Result<f64, ExperimentError> {
            let (_, onset) = predict(&self.scaled(f), seed)?;
            onset.map(|o| hex_spacing(&o)).ok_or_else(|| {
                ExperimentError::Failed(format!(
                    "bubbles: no predicted onset in the search range with the kernel scaled by {f}"
                ))
            })
        };
        let m = Model::from_value(self.model.clone()).map_err(failed)?;
        let v = &m.areas[visual_of(&m)?];
        let (w, h) = (v.size[0] as usize, v.size[1] as usize);
        let s1 = spacing_at(1.0)?;
        let (columns, rows, strain) = lattice_fit(w, h, s1).ok_or_else(|| {
            ExperimentError::Failed(format!(
                "bubbles: no hexagonal lattice of spacing 0.6-1 x {s1:.2} fits {w}x{h}"
            ))
        })?;
        let target = w as f64 / columns as f64;
        // The spacing grows with the kernel's lengths; bracket and bisect.
        let (mut lo, mut hi) = (0.5 * target / s1, 1.5 * target / s1);
        let (mut f, mut sp) = (target / s1, spacing_at(target / s1)?);
        for _ in 0..30 {
            if (sp / target - 1.0).abs() <= 1e-3 {
                break;
            }
            if sp > target {
                hi = f;
            } else {
                lo = f;
            }
            f = 0.5 * (lo + hi);
            sp = spacing_at(f)?;
        }
        let fit = Fit {
            columns,
            rows,
            strain,
            target,
            scale: f,
            predicted: sp,
        };
        Ok((self.scaled(f), fit))
    }

    fn sheet_of(
        &self,
        model: Value,
        seed: u64,
        a: f64,
        mode: GrowthMode,
    ) -> Result<Model, ExperimentError> {
        let mut m = Model::from_value(model).map_err(failed)?;
        m.seed = seed;
        let v = visual_of(&m)?;
        m.areas[v].calibration.excitatory = a as f32;
        for l in m
            .links
            .iter_mut()
            .filter(|l| l.from == "visual" && l.to == "visual")
        {
            l.growth = mode;
        }
        Ok(m)
    }
}

/// A fault of the twin model named by the configuration's path: the
/// twin's `links[N]` from `own` on are `probabilistic_links[N - own]`
/// (the model's own links keep their place, less its lateral ones).
fn twin_path(message: &str, own: usize) -> String {
    let index = message
        .strip_prefix("links[")
        .and_then(|rest| rest.split_once(']'))
        .and_then(|(n, rest)| Some((n.parse::<usize>().ok()?, rest)));
    match index {
        Some((n, rest)) if n >= own => format!("probabilistic_links[{}]{rest}", n - own),
        _ => message.to_string(),
    }
}

fn visual_of(m: &Model) -> Result<usize, ExperimentError> {
    m.area_index("visual").ok_or_else(|| {
        ExperimentError::Failed("the uniform bubbles model has no visual area".into())
    })
}

/// One run of a sheet: its grown network and the visual output at the
/// sampled cycles.
pub struct SheetRun {
    pub net: Network,
    pub width: usize,
    pub height: usize,
    /// `(cycle, visual output)` after each sampled cycle.
    pub samples: Vec<(u64, Vec<f32>)>,
    pub engine: String,
}

/// Reads the visual output after the given cycles.
struct Snapshots {
    visual: usize,
    at: Vec<u64>,
    out: Vec<(u64, Vec<f32>)>,
}

impl Observer for Snapshots {
    type Error = ExperimentError;
    fn fires(&self, t: u64) -> bool {
        self.at.contains(&t)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        self.out
            .push((t, sim.engine.read_stage(self.visual, Stage::Output)?));
        Ok(())
    }
}

/// Grows `model`, clamps the retina to `input` and runs it until the last
/// of `at`, reading the visual output after each cycle of `at`.
pub fn run_sheet(
    model: &Model,
    input: f32,
    backend: Backend,
    at: &[u64],
) -> Result<SheetRun, ExperimentError> {
    let net = crate::growth::grow(model).map_err(failed)?;
    let visual = visual_of(model)?;
    let retina = model
        .area_index("retina")
        .ok_or_else(|| ExperimentError::Failed("the uniform bubbles model has no retina".into()))?;
    let (width, height) = (net.areas[visual].width, net.areas[visual].height);
    let (engine, note) = crate::engine::select(backend, net.clone()).map_err(failed)?;
    let mut sim = Simulation::new(model, engine);
    sim.engine
        .set_output(retina, &vec![input; net.areas[retina].nodes()])?;
    let mut snaps = Snapshots {
        visual,
        at: at.to_vec(),
        out: Vec::new(),
    };
    let end = at.iter().max().map_or(0, |t| t + 1);
    sim.run_until(end, &mut [&mut snaps], |_| true)?;
    Ok(SheetRun {
        net,
        width,
        height,
        samples: snaps.out,
        engine: note,
    })
}

/// Max minus min of a sheet.
pub fn contrast(v: &[f32]) -> f32 {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let min = v.iter().copied().fold(f32::INFINITY, f32::min);
    max - min
}

/// The bubbles of a sheet ([`metrics::torus_bubbles`]); none when the
/// sheet's contrast is at most `limit` (a flat sheet is one region above
/// half its maximum, not a bubble).
pub fn bubbles_of(v: &[f32], width: usize, height: usize, limit: f32) -> Vec<Region> {
    if contrast(v) <= limit {
        return Vec::new();
    }
    metrics::torus_bubbles(v, width, height)
}

/// The linear-stability prediction for the weighted sheet of seed `seed`.
pub fn predict(cfg: &Config, seed: u64) -> Result<(Stability, Option<Onset>), ExperimentError> {
    let m = cfg.sheet(seed, cfg.protocol.search[1], GrowthMode::Weighted)?;
    predict_model(cfg, &m)
}

/// The prediction for the probabilistic twin of seed `seed` (from its own
/// grown links' mean kernel).
pub fn predict_twin(
    cfg: &Config,
    seed: u64,
) -> Result<(Stability, Option<Onset>), ExperimentError> {
    let m = cfg.twin(seed, cfg.protocol.search[1])?;
    predict_model(cfg, &m)
}

/// The prediction for a sheet model grown at the top of the search range.
fn predict_model(cfg: &Config, m: &Model) -> Result<(Stability, Option<Onset>), ExperimentError> {
    let p = &cfg.protocol;
    let a_ref = p.search[1];
    let net = crate::growth::grow(m).map_err(failed)?;
    let visual = visual_of(m)?;
    let classes_of = |name: &str| -> Vec<usize> {
        let l = m.links.iter().position(|l| l.name == name);
        (0..net.classes.len())
            .filter(|&k| Some(net.classes[k].link) == l)
            .collect()
    };
    // The lateral classes: every class of a self gross-link of the sheet.
    let lateral: Vec<usize> = (0..net.classes.len())
        .filter(|&k| net.classes[k].from == visual && net.classes[k].to == visual)
        .collect();
    let radius = m
        .links
        .iter()
        .filter(|l| l.from == "visual" && l.to == "visual")
        .filter_map(|l| lateral_range(&l.connectivity))
        .fold(0.0f32, f32::max);
    if lateral.is_empty() || radius <= 0.0 {
        return Err(ExperimentError::Failed(
            "the uniform sheet needs lateral (visual -> visual) gross-links with a range".into(),
        ));
    }
    let st = Stability::of(
        &net,
        visual,
        &classes_of("r2vc"),
        &lateral,
        p.input,
        radius.ceil() as usize,
        a_ref,
    );
    let onset = st.onset(p.search[0], p.search[1], 400);
    Ok((st, onset))
}

/// The range of a local connectivity.
fn lateral_range(c: &crate::model::Connectivity) -> Option<f32> {
    use crate::model::Connectivity as C;
    match *c {
        C::Gaussian { range, .. }
        | C::InhibitoryGaussian { range, .. }
        | C::LateralInhibition { range, .. }
        | C::LateralInhibitionRings { range, .. } => Some(range),
        _ => None,
    }
}

/// The measured onset: the calibrations run and whether each patterned.
#[derive(Clone, Debug, Serialize)]
pub struct MeasuredOnset {
    /// Midpoint of the last bracket; `None` when nothing in the range
    /// patterned (or everything did).
    pub onset: Option<f64>,
    pub bracket: Option<[f64; 2]>,
    /// `[a, contrast]` of every run, in the order run.
    pub runs: Vec<[f64; 2]>,
    /// The visual output at the end of every run, in the same order (for
    /// the measurement data; not in the report).
    #[serde(skip)]
    pub outputs: Vec<Vec<f32>>,
}

/// Scans the protocol's calibration range (weighted growth, seed `seed`)
/// for the first run that patterns, then bisects the bracket.
pub fn measure_onset(
    cfg: &Config,
    seed: u64,
    backend: Backend,
) -> Result<MeasuredOnset, ExperimentError> {
    let p = &cfg.protocol;
    let mut runs = Vec::new();
    let mut outputs = Vec::new();
    let mut patterns = |a: f64| -> Result<bool, ExperimentError> {
        let m = cfg.sheet(seed, a, GrowthMode::Weighted)?;
        let mut r = run_sheet(&m, p.input, backend, &[p.onset_cycles - 1])?;
        let out = r.samples.pop().map(|s| s.1).unwrap_or_default();
        let c = contrast(&out);
        runs.push([a, c as f64]);
        outputs.push(out);
        Ok(c > p.pattern_contrast)
    };
    let (lo, hi) = (p.search[0], p.search[1]);
    let steps = p.scan_steps.max(1);
    let mut bracket = None;
    if !patterns(lo)? {
        let mut prev = lo;
        for i in 1..=steps {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            if patterns(a)? {
                bracket = Some([prev, a]);
                break;
            }
            prev = a;
        }
    }
    if let Some([mut a0, mut a1]) = bracket {
        for _ in 0..p.bisect_steps {
            let mid = 0.5 * (a0 + a1);
            if patterns(mid)? {
                a1 = mid;
            } else {
                a0 = mid;
            }
        }
        bracket = Some([a0, a1]);
    }
    Ok(MeasuredOnset {
        onset: bracket.map(|[a, b]| 0.5 * (a + b)),
        bracket,
        runs,
        outputs,
    })
}

/// The lattice of one run: bubbles at the end of formation and after the
/// drift control.
#[derive(Clone, Debug, Serialize)]
pub struct Lattice {
    pub calibration: f64,
    pub bubbles: usize,
    pub spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
    pub psi6: Option<f64>,
    /// Mean bubble displacement per 100 cycles under the stationary input.
    pub drift_per_100: Option<f64>,
    pub drift_matched_fraction: Option<f64>,
    pub centroids: Vec<[f64; 2]>,
    pub engine: String,
    pub links: usize,
}

/// Runs a sheet model for the lattice and drift cycles; returns the
/// lattice and the outputs.
pub fn lattice(
    cfg: &Config,
    m: &Model,
    backend: Backend,
) -> Result<(Lattice, SheetRun), ExperimentError> {
    let p = &cfg.protocol;
    let a = m.areas[visual_of(m)?].calibration.excitatory as f64;
    let t1 = p.last_lattice_cycle()?;
    let t2 = t1 + p.drift_cycles;
    let r = run_sheet(m, p.input, backend, &[t1, t2])?;
    let (w, h) = (r.width, r.height);
    let cents = |v: &[f32]| -> Vec<[f64; 2]> {
        bubbles_of(v, w, h, p.pattern_contrast)
            .iter()
            .map(|r: &Region| r.centroid)
            .collect()
    };
    let first = cents(&r.samples[0].1);
    let last = cents(&r.samples[1].1);
    let sp = metrics::torus_spacing(&first, w, h);
    // A bubble that moved more than half the spacing is a different bubble.
    let max_step = sp.map_or(2.0, |s| 0.5 * s.mean);
    let disp = metrics::torus_displacement(&first, &last, w, h, max_step);
    let lat = Lattice {
        calibration: a,
        bubbles: first.len(),
        spacing: sp.map(|s| s.mean),
        spacing_cv: sp.map(|s| s.cv),
        psi6: metrics::psi6(&first, w, h),
        drift_per_100: disp.map(|d| 100.0 * d.0 / p.drift_cycles.max(1) as f64),
        drift_matched_fraction: disp.map(|d| d.1),
        centroids: first,
        engine: r.engine.clone(),
        links: r.net.synapses(),
    };
    Ok((lat, r))
}

/// The Kohonen-style network's sheet at the end of the lattice cycles.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Winner {
    /// Bubbles, counted as the lattice's are.
    pub bubbles: usize,
    /// Nodes of the largest bubble (0 when there is none).
    pub size: usize,
    /// `1 - mean(rest) / mean(winner)`: the rest of the sheet against the
    /// largest bubble (1: the rest silent; a flat sheet gives 0). The rest
    /// is every node outside that bubble, its flank included, so that a
    /// half-active sheet cannot pass; 0 when the bubble covers the sheet.
    pub contrast: f64,
}

/// [`Winner`] of a sheet's output.
pub fn winner_of(v: &[f32], width: usize, height: usize, limit: f32) -> Winner {
    let regions = bubbles_of(v, width, height, limit);
    let Some(best) = regions.iter().max_by_key(|r| r.size()) else {
        return Winner {
            bubbles: 0,
            size: 0,
            contrast: 0.0,
        };
    };
    let n = width * height;
    let inside: f64 = best.nodes.iter().map(|&i| v[i] as f64).sum();
    let total: f64 = v[..n].iter().map(|&x| x as f64).sum();
    // A "bubble" that covers the sheet has no rest to contrast with.
    let rest = (n - best.size()) as f64;
    let mean_in = inside / best.size() as f64;
    let contrast = if mean_in > 0.0 && rest > 0.0 {
        1.0 - ((total - inside) / rest) / mean_in
    } else {
        0.0
    };
    Winner {
        bubbles: regions.len(),
        size: best.size(),
        contrast,
    }
}

/// The Kohonen-style network on the same input: its winner at the end of
/// the lattice cycles, and its output.
pub fn kohonen(
    cfg: &Config,
    seed: u64,
    backend: Backend,
) -> Result<(Winner, SheetRun), ExperimentError> {
    let mut m = Model::from_value(cfg.kohonen.clone()).map_err(failed)?;
    m.seed = seed;
    let r = run_sheet(
        &m,
        cfg.protocol.input,
        backend,
        &[cfg.protocol.last_lattice_cycle()?],
    )?;
    let w = winner_of(
        &r.samples[0].1,
        r.width,
        r.height,
        cfg.protocol.pattern_contrast,
    );
    Ok((w, r))
}

/// The hexagonal spacing of a prediction.
pub fn hex_spacing(o: &Onset) -> f64 {
    hexagonal_spacing(o.k_star)
}
