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
        quick: true,
        quiet: true,
        ..ExperimentOptions::new(out.0.clone(), backend)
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
    // The drifting disc (Figures 1 and 2).
    let n = r["bubbles"].as_u64().unwrap();
    let spacing = num(&r, "disc_spacing");
    let predicted = num(&r, "predicted_spacing");
    let cv = num(&r, "spacing_cv");
    assert!(n >= 3, "{n} bubbles");
    assert!(cv <= 0.3, "spacing cv {cv}");
    assert!(
        (spacing / predicted - 1.0).abs() <= 0.25,
        "spacing {spacing} vs predicted {predicted}"
    );
    assert_eq!(r["kohonen_abstraction_bubbles"], 1);
    // The probabilistic run is reported with the same keys.
    for k in ["bubbles", "spacing", "spacing_cv"] {
        assert!(!r["probabilistic"][k].is_null(), "probabilistic.{k}");
    }
    // The lattice moves with the input.
    let ratio = num(&r["drift"], "ratio_x");
    assert!(ratio > 0.3, "drift ratio {ratio}");
    let t = &r["targets"];
    for k in [
        "bubbles_at_least_3",
        "spacing_cv_at_most_0.3",
        "spacing_within_25_percent_of_predicted",
        "kohonen_bubbles_is_1",
    ] {
        assert_eq!(t[k], true, "{k}");
    }

    // The uniform sheet. Quick mode runs the onset bracket 0.9 and 1.1 times
    // the prediction: the first must stay uniform, the second pattern.
    let u = &r["uniform"];
    let runs = u["measured"]["runs"].as_array().unwrap();
    let limit = u["protocol"]["pattern_contrast"].as_f64().unwrap();
    assert_eq!(runs.len(), 2, "{runs:?}");
    assert!(
        runs[0][1].as_f64().unwrap() < limit,
        "patterned below the predicted onset: {runs:?}"
    );
    assert!(
        runs[1][1].as_f64().unwrap() > limit,
        "uniform above the predicted onset: {runs:?}"
    );
    let onset = num(&r, "onset_measured") / num(&r, "onset_predicted") - 1.0;
    assert!(onset.abs() <= 0.1, "onset off by {onset}");
    let hex = num(&r, "spacing") / num(&r, "spacing_hex_predicted") - 1.0;
    assert!(
        hex.abs() <= 0.05,
        "spacing off the hexagonal prediction by {hex}"
    );
    assert!(num(&r, "psi6") >= 0.8, "psi6 {}", r["psi6"]);
    assert!(
        num(&r, "stationary_drift_per_100") <= 0.1,
        "drift {}",
        r["stationary_drift_per_100"]
    );
    assert!(u["weighted"]["bubbles"].as_u64().unwrap() >= 7);
    // The probabilistic keys are there (their mark is measured by the
    // full run, docs/experiments.md).
    assert!(r["probabilistic_seeds_ok"].as_u64().unwrap() <= 1);
    // The Kohonen-style network: one clean winner, where the thesis'
    // network on the same input forms a lattice.
    assert_eq!(r["kohonen_bubbles"], 1);
    let c = num(&r, "kohonen_contrast");
    assert!(c >= 0.9, "kohonen_contrast {c}");
    assert!(r["lattice_bubbles"].as_u64().unwrap() >= 7);
    for k in [
        "kohonen_network_bubbles_is_1",
        "kohonen_contrast_at_least_0.9",
        "lattice_bubbles_at_least_7",
    ] {
        assert_eq!(t[k], true, "{k}");
    }
    assert_eq!(r["lattice_bubbles"], u["weighted"]["bubbles"]);
    // The spacing the bubble count implies, recomputed from the count and
    // the sheet: a perfect triangular lattice's d with n d^2 sqrt(3) / 2 = W H.
    let sheet = u["sheet"].as_array().unwrap();
    let area = sheet[0].as_f64().unwrap() * sheet[1].as_f64().unwrap();
    let n = r["lattice_bubbles"].as_f64().unwrap();
    let d = (2.0 * area / (3f64.sqrt() * n)).sqrt();
    assert!((num(&r, "spacing_from_density") - d).abs() < 1e-3, "{d}");
    let e = d / num(&r, "spacing_hex_predicted") - 1.0;
    assert!((num(&r, "spacing_from_density_relative_error") - e).abs() < 1e-3);
    figures_exist(&r, &out);
}

/// The uniform sheet set larger than its file's Kohonen-style network
/// (66x66 against 64x64): each panel of the figure is drawn at its own
/// sheet's size (the Kohonen panel drawn at the thesis' sheet's size read
/// past its 4096 nodes), and the torus' lattices are those of 66x66.
#[test]
fn a_uniform_sheet_larger_than_the_kohonen_network_runs() {
    let out = TempOut::new("bubbles-66");
    let set = ["retina", "visual"]
        .iter()
        .map(|a| {
            nsp::experiments::config::Setting::parse(&format!(
                "bubbles_uniform:model.areas.{a}.size=[66,66]"
            ))
            .unwrap()
        })
        .collect();
    let o = ExperimentOptions {
        seeds: Some(1),
        set,
        ..opts(&out, Backend::Cpu)
    };
    let r = nsp::experiments::run("bubbles", &o).unwrap();
    assert_eq!(r["uniform"]["sheet"], serde_json::json!([66, 66]));
    assert!(out.0.join("bubbles_uniform.png").is_file());
    let t = &r["uniform"]["torus_lattices"][0];
    let [k1, k2] = [&t["modes"][0], &t["modes"][1]];
    let m = |v: &serde_json::Value, i: usize| v[i].as_i64().unwrap();
    let det = m(k1, 0) * m(k2, 1) - m(k1, 1) * m(k2, 0);
    assert_eq!(t["bubbles"].as_i64().unwrap(), det.abs());
    assert_eq!(
        r["lattice_bubbles_torus_predicted"].as_f64(),
        t["bubbles"].as_f64()
    );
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
fn tracing_separates_feedback_from_decay() {
    let out = TempOut::new("tracing");
    let r = tracing::run(&opts(&out, Backend::Cpu)).unwrap();
    for k in ["feedback_share", "decay_share", "feedback_share_with_decay"] {
        let v = num(&r, k);
        assert!((0.0..=1.0).contains(&v), "{k} {v}");
    }
    // Every condition is reported, with its own trace and probes.
    for c in [
        "feedback",
        "decay_only",
        "neither",
        "both",
        "feedback_at_drive_1",
    ] {
        let m = &r["conditions"][c];
        assert!(m["probes"].as_u64().unwrap() > 50, "{c}: {m}");
        assert!(m["trace_length"].as_f64().unwrap() >= 1.0, "{c}: {m}");
    }
    assert_eq!(r["conditions"]["feedback"]["visual_decay"], 0.0);
    assert_eq!(r["conditions"]["neither"]["feedback_gain"], 0.0);
    // The share is what the report's trace lengths say it is.
    let (fb, nei) = (num(&r, "trace_length"), num(&r, "neither_trace_length"));
    assert!((num(&r, "feedback_share") - tracing::share(fb, nei)).abs() < 1e-3);
    // Decay alone holds a longer trace than nothing at all.
    assert!(num(&r, "decay_only_trace_length") > nei);
    assert!(num(&r, "decay_only_half_life") > num(&r, "neither_half_life"));
    let sweep = r["feedback_gain_sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), tracing::SWEEP.len());
    assert_eq!(r["arm"]["direction"], "counter-clockwise");
    figures_exist(&r, &out);
}

#[test]
fn trace_lengths_and_shares_reject_wrong_traces() {
    let cycles = 5 + tracing::HOLD + 5;
    let retina: Vec<Vec<f32>> = (0..cycles)
        .map(|t| vec![if (2..5).contains(&t) { 1.0 } else { 0.0 }])
        .collect();
    let trace = |f: &dyn Fn(usize) -> f32| -> Vec<Vec<f32>> {
        (0..cycles)
            .map(|t| vec![if t < 5 { 1.0 } else { f(t - 5) }])
            .collect()
    };
    // A geometric fade by 0.9: sum_{d=0}^{40} 0.9^d.
    let p = tracing::probe_traces(&retina, &trace(&|d| 0.9f32.powi(d as i32)));
    assert_eq!(p.len(), 1);
    let want = (1.0 - 0.9f64.powi(tracing::HOLD as i32 + 1)) / 0.1;
    assert!(
        (p[0].length - want).abs() < 1e-3,
        "{} vs {want}",
        p[0].length
    );
    assert_eq!(p[0].half_life, Some(7));
    // Activity that vanishes at once is a trace of one cycle; activity that
    // never fades fills the window and has no half-life.
    let gone = tracing::probe_traces(&retina, &trace(&|d| if d == 0 { 1.0 } else { 0.0 }));
    assert!((gone[0].length - 1.0).abs() < 1e-9);
    let held = tracing::probe_traces(&retina, &trace(&|_| 1.0));
    assert!((held[0].length - (tracing::HOLD as f64 + 1.0)).abs() < 1e-9);
    assert_eq!(held[0].half_life, None);
    // A node the arm never covered is not a probe.
    let never: Vec<Vec<f32>> = (0..cycles).map(|_| vec![0.0]).collect();
    assert!(tracing::probe_traces(&never, &trace(&|_| 1.0)).is_empty());
    // Shares: a condition no longer than the control explains nothing, and
    // a wrong (non-positive or non-finite) length is not a share.
    assert_eq!(tracing::share(2.0, 2.0), 0.0);
    assert_eq!(tracing::share(1.5, 2.0), 0.0);
    assert!((tracing::share(10.0, 2.0) - 0.8).abs() < 1e-12);
    assert_eq!(tracing::share(0.0, 2.0), 0.0);
    assert_eq!(tracing::share(f64::NAN, 2.0), 0.0);
}

#[test]
fn the_feedback_condition_adds_the_link_the_others_lack() {
    let base: serde_json::Value = serde_json::from_str(tracing::MODEL_JSON).unwrap();
    let c = |decay, feedback, drive| tracing::Condition {
        decay,
        feedback,
        drive,
    };
    let fb = tracing::condition_model(&base, c(0.0, 0.72, 10.0)).unwrap();
    let none = tracing::condition_model(&base, c(0.0, 0.0, 10.0)).unwrap();
    assert!(fb.links.iter().any(|l| l.name == "vc2vc"));
    assert!(!none.links.iter().any(|l| l.name == "vc2vc"));
    // The retinal drive is the same with and without the feedback link:
    // the fan-in calibration shares the raised calibration by priority.
    let scale = |m: &nsp::model::Model, name: &str| {
        let net = nsp::growth::grow(m).unwrap();
        net.classes.iter().find(|k| k.name == name).unwrap().scale
    };
    let (a, b) = (scale(&fb, "r2vc.exc"), scale(&none, "r2vc.exc"));
    assert!((a / b - 1.0).abs() < 1e-5, "{a} vs {b}");
    let f = scale(&fb, "vc2vc.exc");
    assert!((f / a - 0.072).abs() < 1e-4, "feedback {f} vs drive {a}");
    // The gain rule: the open gate halves the loop, 0.9 * 4 * 0.1 / 0.5.
    let m = nsp::model::Model::from_json(tracing::MODEL_JSON).unwrap();
    let vi = m.area_index("visual").unwrap();
    let p = m.areas[vi].neuron.apply(&m.neuron);
    assert!((tracing::feedback_gain(&p) - 0.72).abs() < 1e-6);
}

// ---- seeds ---------------------------------------------------------------

#[test]
fn every_experiment_reports_its_marks_over_seeds() {
    let out = TempOut::new("seeds");
    let o = ExperimentOptions {
        seed: Some(7),
        seeds: Some(3),
        ..opts(&out, Backend::Cpu)
    };
    let r = nsp::experiments::run("thesis_calibration", &o).unwrap();
    assert_eq!(r["seeds"], serde_json::json!([7, 8, 9]));
    let per = r["per_seed"].as_array().unwrap();
    assert_eq!(per.len(), 3);
    let marks: Vec<String> = r["marks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_string())
        .collect();
    assert!(marks.contains(&"scale_factor".to_string()));
    for m in &marks {
        let vals: Vec<f64> = per.iter().map(|p| p[m].as_f64().unwrap()).collect();
        let mean = vals.iter().sum::<f64>() / 3.0;
        assert!((num(&r, m) - mean).abs() < 1e-12, "{m}");
        let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        assert!((num(&r, &format!("{m}_sd")) - sd).abs() < 1e-12, "{m}_sd");
    }
    // Each seed grows its own network: the values differ.
    assert!(num(&r, "scale_factor_sd") > 0.0);
    assert_eq!(per[1]["seed"], 8);
    assert!(r["seeds_note"].as_str().unwrap().contains("3 seeds"));
    // Zero seeds is refused.
    let zero = ExperimentOptions {
        seeds: Some(0),
        ..opts(&out, Backend::Cpu)
    };
    assert!(nsp::experiments::run("node", &zero).is_err());
}

#[test]
fn the_cli_takes_seed_and_seeds() {
    let out = TempOut::new("cli-seeds");
    let dir = out.0.join("run");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args([
            "experiment",
            "thesis_calibration",
            "-q",
            "--seed",
            "11",
            "--seeds",
            "2",
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(dir.join("report.json")).unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(r["seeds"], serde_json::json!([11, 12]));
    assert_eq!(r["per_seed"].as_array().unwrap().len(), 2);
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(["experiment", "node", "-q", "--seeds", "0", "--out"])
        .arg(out.0.join("bad"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

// ---- thesis_calibration --------------------------------------------------

#[test]
fn the_thesis_scale_factor_needs_the_inverse_formula() {
    use nsp::experiments::thesis_calibration as tc;
    let out = TempOut::new("calibration");
    let r = nsp::experiments::run("thesis_calibration", &opts(&out, Backend::Cpu)).unwrap();
    let s = num(&r, "scale_factor");
    assert_eq!(r["scale_factor_formula"], tc::BEST);
    for printed in [tc::FIGURE_26, tc::APPENDIX_C] {
        assert!(
            tc::relative_error(s, printed) <= tc::TOLERANCE,
            "{s} vs {printed}"
        );
    }
    // nsp's own fan_in mode is about 100x below the printed values, and is
    // rejected by the same tolerance.
    let f = num(&r, "fan_in_scale_factor");
    assert!(f < 0.02 * tc::APPENDIX_C, "{f}");
    assert!(!r["reproducing_candidates"]
        .as_array()
        .unwrap()
        .iter()
        .any(|c| c == "fan_in"));
    // A wrong set-up (no motor->visual link) is rejected too.
    let without = &r["assumption_sensitivity"]["without_motor_link"];
    assert!(without["relative_error_figure_26"].as_f64().unwrap() > tc::TOLERANCE);
    assert_eq!(r["reconstructed"], false);
    assert!(r["verdict"]
        .as_str()
        .unwrap()
        .contains("not a reconstruction"));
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
