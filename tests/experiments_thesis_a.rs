//! The thesis experiments `node`, `bubbles` and `tracing` in quick mode,
//! held against the thesis criteria that are cheap to check, and the
//! metric functions they rest on, on inputs with known answers.

use nsp::engine::Backend;
use nsp::experiments::metrics::{self, MeanKernel};
use nsp::experiments::{bubbles, node, tracing, ExperimentOptions};
use std::path::PathBuf;

/// A fresh output directory under the system temp dir, removed on drop.
struct TempOut(PathBuf);

impl TempOut {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("nsp-thesis-a-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempOut(p)
    }
}

impl Drop for TempOut {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn opts(out: &TempOut, backend: Backend) -> ExperimentOptions {
    ExperimentOptions {
        out: out.0.clone(),
        backend,
        quick: true,
        quiet: true,
    }
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("report key {key} is not a number: {}", v[key]))
}

fn figures_exist(report: &serde_json::Value, out: &TempOut) {
    let figs = report["figures"].as_array().expect("figures list");
    assert!(!figs.is_empty());
    for f in figs {
        let p = out.0.join(f.as_str().unwrap());
        let len = std::fs::metadata(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .len();
        assert!(len > 100, "{} is {len} bytes", p.display());
    }
}

// ---- node ----------------------------------------------------------------

#[test]
fn node_matches_the_engines_and_finds_the_oscillation_onset() {
    let out = TempOut::new("node");
    // Auto: the CPU engine always, the GPU engine where one can be made.
    let r = nsp::experiments::run("node", &opts(&out, Backend::Auto)).unwrap();
    assert!(num(&r, "max_abs_diff") <= 1e-6, "{}", r["max_abs_diff"]);
    assert_eq!(r["engines"]["cpu"]["ran"], true);
    for (name, e) in r["engines"].as_object().unwrap() {
        if e["ran"] == true {
            assert!(num(e, "max_abs_diff") <= 1e-6, "{name}: {e}");
        } else {
            assert!(e["why"].is_string(), "{name}: {e}");
        }
    }
    assert_eq!(r["characterisation"]["max_abs_diff_vs_standalone"], 0.0);
    let onset = num(&r, "oscillation_onset");
    let predicted = num(&r, "oscillation_onset_predicted");
    assert!(onset > 0.0 && onset < 1.5, "onset {onset}");
    assert!(
        (onset - predicted).abs() < 0.01,
        "onset {onset} vs {predicted}"
    );
    assert_eq!(r["oscillation_sweep_monotone"], true);
    assert!(r["oscillation_above_onset"]["period"].as_u64().unwrap() > 1);
    figures_exist(&r, &out);
}

#[test]
fn the_oscillation_test_tells_fixed_points_from_cycles() {
    let len = node::SETTLE_CYCLES + node::WINDOW_CYCLES;
    let settling: Vec<f32> = (0..len).map(|t| 1.0 - 0.5f32.powi(t as i32)).collect();
    assert!(!node::oscillates(&settling));
    let cycle: Vec<f32> = (0..len)
        .map(|t| if t % 7 < 4 { 1.0 } else { 0.3 })
        .collect();
    assert!(node::oscillates(&cycle));
    assert_eq!(node::period(&cycle), Some(7));
    // The stand-alone node below and above the analytic onset (0.9).
    let model = nsp::model::Model::from_json(node::MODEL_JSON).unwrap();
    let p = model.areas[1].neuron.apply(&model.neuron);
    let held = |u: f32| -> Vec<f32> {
        let mut n = node::StandaloneNode::new(&p, 1.0, 1.0, 0.0);
        (0..len).map(|_| n.step(u).activation).collect()
    };
    assert!(!node::oscillates(&held(0.89)));
    assert!(node::oscillates(&held(0.91)));
}

// ---- bubbles -------------------------------------------------------------

#[test]
fn bubbles_form_an_even_lattice_and_kohonen_gives_one() {
    let out = TempOut::new("bubbles");
    let r = bubbles::run(&opts(&out, Backend::Cpu)).unwrap();
    let n = r["bubbles"].as_u64().unwrap();
    let spacing = num(&r, "spacing");
    let predicted = num(&r, "predicted_spacing");
    let cv = num(&r, "spacing_cv");
    assert!(n >= 3, "{n} bubbles");
    assert!(cv <= 0.3, "spacing cv {cv}");
    assert!(
        (spacing / predicted - 1.0).abs() <= 0.25,
        "spacing {spacing} vs predicted {predicted}"
    );
    assert_eq!(r["kohonen_bubbles"], 1);
    // The probabilistic run is reported with the same keys.
    for k in ["bubbles", "spacing", "spacing_cv"] {
        assert!(!r["probabilistic"][k].is_null(), "probabilistic.{k}");
    }
    // The lattice moves with the input.
    let ratio = num(&r["drift"], "ratio_x");
    assert!(ratio > 0.3, "drift ratio {ratio}");
    assert!(r["targets"]
        .as_object()
        .unwrap()
        .values()
        .all(|v| v == true));
    figures_exist(&r, &out);
}

/// A sheet with Gaussian blobs of radius `sigma` at `centres`.
fn blobs(w: usize, h: usize, centres: &[[f64; 2]], sigma: f64) -> Vec<f32> {
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            centres
                .iter()
                .map(|c| (-((x - c[0]).powi(2) + (y - c[1]).powi(2)) / (2.0 * sigma * sigma)).exp())
                .sum::<f64>() as f32
                + 0.05
        })
        .collect()
}

#[test]
fn the_bubble_counter_counts_known_blobs() {
    let four = [[10.0, 10.0], [30.0, 10.0], [10.0, 30.0], [30.0, 30.0]];
    let img = blobs(40, 40, &four, 2.5);
    let regions = metrics::half_max_regions(&img, 40, 40);
    assert_eq!(regions.len(), 4);
    let mut found: Vec<[f64; 2]> = regions.iter().map(|r| r.centroid).collect();
    found.sort_by(|a, b| (a[1], a[0]).partial_cmp(&(b[1], b[0])).unwrap());
    for (f, c) in found.iter().zip(&four) {
        assert!(
            (f[0] - c[0]).abs() < 0.01 && (f[1] - c[1]).abs() < 0.01,
            "{f:?} vs {c:?}"
        );
    }
    let sp = metrics::spacing(&found).unwrap();
    assert!((sp.mean - 20.0).abs() < 0.01 && sp.cv < 1e-3, "{sp:?}");

    assert_eq!(
        metrics::count_bubbles(&blobs(40, 40, &[[17.0, 23.0]], 4.0), 40, 40),
        1
    );
    assert_eq!(metrics::count_bubbles(&vec![0.0; 100], 10, 10), 0);
    // Two blobs whose halves overlap are one region; far apart, two.
    assert_eq!(
        metrics::count_bubbles(&blobs(40, 20, &[[15.0, 10.0], [18.0, 10.0]], 2.5), 40, 20),
        1
    );
    assert_eq!(
        metrics::count_bubbles(&blobs(40, 20, &[[8.0, 10.0], [30.0, 10.0]], 2.5), 40, 20),
        2
    );
    // Uneven spacing shows in the coefficient of variation.
    let uneven = [[0.0, 0.0], [5.0, 0.0], [30.0, 0.0], [50.0, 0.0]];
    assert!(metrics::spacing(&uneven).unwrap().cv > 0.3);
}

#[test]
fn kohonen_gives_one_bubble_at_the_best_match() {
    let (w, h) = (32, 32);
    // Two input peaks; the higher one wins.
    let mut input = blobs(w, h, &[[8.0, 8.0]], 3.0);
    for (i, v) in blobs(w, h, &[[24.0, 20.0]], 3.0).iter().enumerate() {
        input[i] += 1.2 * v;
    }
    let out = bubbles::kohonen(&input, w, h, 2.4, 8.0);
    let r = metrics::half_max_regions(&out, w, h);
    assert_eq!(r.len(), 1);
    assert!((r[0].centroid[0] - 24.0).abs() < 0.5 && (r[0].centroid[1] - 20.0).abs() < 0.5);
    // A flat input: still one bubble, in the middle of the plateau.
    let flat = vec![1.0f32; w * h];
    let out = bubbles::kohonen(&flat, w, h, 2.4, 8.0);
    assert_eq!(metrics::count_bubbles(&out, w, h), 1);
}

#[test]
fn the_kernel_transform_peaks_where_the_analytic_one_does() {
    // A difference of Gaussians wide enough that truncation does not matter:
    // F(k) ~ se^2 exp(-k^2 se^2 / 2) - q si^2 exp(-k^2 si^2 / 2) with
    // q = (se/si)^2 peaks at k^2 = 2 ln(si^2 / se^2) / (si^2 - se^2).
    let (se, si, radius) = (1.5f64, 3.0f64, 18usize);
    let q = (se / si).powi(2);
    let side = 2 * radius + 1;
    let values = (0..side * side)
        .map(|i| {
            let dx = (i % side) as f64 - radius as f64;
            let dy = (i / side) as f64 - radius as f64;
            let d2 = dx * dx + dy * dy;
            (-d2 / (2.0 * se * se)).exp() - q * (-d2 / (2.0 * si * si)).exp()
        })
        .collect();
    let k = MeanKernel {
        radius,
        values,
        sinks: 1,
    };
    let (k_star, _, _) = metrics::spectrum_peak(&k, 300, 4);
    let want = (2.0 * (si * si / (se * se)).ln() / (si * si - se * se)).sqrt();
    assert!((k_star / want - 1.0).abs() < 0.03, "k* {k_star} vs {want}");
}

// ---- tracing -------------------------------------------------------------

#[test]
fn tracing_leaves_a_fading_trace() {
    let out = TempOut::new("tracing");
    let r = tracing::run(&opts(&out, Backend::Cpu)).unwrap();
    let h = num(&r, "trace_half_life");
    assert!(h.is_finite() && h > 0.0, "half-life {h}");
    // The recurrent term makes the trace: without it the activity falls
    // to half much sooner.
    let control = num(&r["control_no_feedback"], "trace_half_life");
    assert!(control < h, "control {control} vs {h}");
    assert_eq!(r["arm"]["direction"], "counter-clockwise");
    assert!(r["trace_half_life_stats"]["probes"].as_u64().unwrap() > 50);
    figures_exist(&r, &out);
}

#[test]
fn probe_half_lives_measure_a_known_decay() {
    // One node covered for cycles 2..5, then uncovered; its activation
    // decays by 0.8 a cycle from the first uncovered cycle (t0 = 5).
    let cycles = 5 + tracing::HOLD + 5;
    let retina: Vec<Vec<f32>> = (0..cycles)
        .map(|t| vec![if (2..5).contains(&t) { 1.0 } else { 0.0 }])
        .collect();
    let act: Vec<Vec<f32>> = (0..cycles)
        .map(|t| {
            vec![if t < 5 {
                1.0
            } else {
                0.8f32.powi(t as i32 - 5)
            }]
        })
        .collect();
    let (lives, failed) = tracing::probe_half_lives(&retina, &act);
    assert_eq!((lives, failed), (vec![4], 0));
    // Activity that never fades does not count as a half-life.
    let flat: Vec<Vec<f32>> = (0..cycles).map(|_| vec![1.0]).collect();
    assert_eq!(tracing::probe_half_lives(&retina, &flat), (vec![], 1));
}
