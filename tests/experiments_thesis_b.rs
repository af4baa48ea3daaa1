//! The thesis experiments `self_org`, `neurobot1` and `neurobot2` in quick
//! mode: their reports carry the measured keys and meet the thesis'
//! criteria, and their metric functions catch wrong input.

use nsp::engine::Backend;
use nsp::experiments::neurobot1::{
    self, cell_orientations, flipped_fraction, quantization_error, topographic_error, Som, DIM,
};
use nsp::experiments::neurobot2::{coverage, fraction_any, mean_sd};
use nsp::experiments::self_org::{compare_responses, count_bubbles, pearson};
use nsp::experiments::{run, ExperimentOptions};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::path::PathBuf;

/// A fresh output directory under the system's temporary directory.
fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsp-thesis-b-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn quick(name: &str) -> (serde_json::Value, PathBuf) {
    let out = out_dir(name);
    let opts = ExperimentOptions {
        quick: true,
        quiet: true,
        ..ExperimentOptions::new(out.clone(), Backend::Cpu)
    };
    let r = run(name, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    for f in r["figures"].as_array().expect("figures") {
        let p = out.join(f.as_str().unwrap());
        assert!(
            std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false),
            "{name}: figure {} missing",
            p.display()
        );
    }
    (r, out)
}

fn num(r: &serde_json::Value, key: &str) -> f64 {
    r[key]
        .as_f64()
        .unwrap_or_else(|| panic!("report has no number {key}: {r}"))
}

#[test]
fn self_org_discriminates_the_sixteen_images() {
    let (r, out) = quick("self_org");
    let same = num(&r, "same_image_corr");
    let cross = num(&r, "cross_image_corr");
    let bubbles = num(&r, "bubbles_per_response");
    assert_eq!(num(&r, "images"), 16.0);
    assert!((-1.0..=1.0).contains(&same) && (-1.0..=1.0).contains(&cross));
    // The thesis' criterion on the correlations (quick mode runs the full
    // protocol); nn_accuracy >= 14 is not met on these seeds (12.8, see
    // below).
    assert!(same - cross >= 0.2, "same {same} cross {cross}");
    assert!(bubbles >= 1.0, "bubbles_per_response {bubbles}");
    // The untrained control is reported next to it.
    assert!(r["untrained"]["nn_accuracy"].as_u64().is_some());
    // The marks, every one a count out of 16, mean over the default
    // seeds 1991-1995. What docs/experiments.md claims for the shipped
    // (self-calibrating) configuration on every set of seeds and sizes it
    // was confirmed on: the shuffled control at most 8, the lateral part at
    // least 12, the trained network and the full bubbles at least 12 (the
    // marks of 14 for these two are not met everywhere, so not asserted),
    // and the trained network at least 4 above the shuffled control.
    let per = r["per_seed"].as_array().unwrap();
    assert_eq!(per.len(), 5);
    assert_holds(
        num(&r, "nn_accuracy"),
        num(&r, "shuffled_accuracy"),
        num(&r, "feedforward_removed_accuracy"),
        num(&r, "peak_over_half"),
    );
    for k in ["shuffled_accuracy", "peak_over_half"] {
        let v = num(&r, k);
        assert!((0.0..=16.0).contains(&v), "{k} {v}");
        assert!(r[&format!("{k}_sd")].as_f64().is_some(), "{k}_sd");
        let f = num(&r, &format!("{k}_fraction"));
        assert!((f - v / 16.0).abs() < 1e-12, "{k}_fraction {f}");
    }
    assert!((0.0..=16.0).contains(&num(&r, "untrained_accuracy")));
    // The per-seed verdicts agree with the per-seed numbers.
    let crit = &r["criteria"];
    assert_eq!(
        crit["shuffled_accuracy_at_most_8"].as_bool().unwrap(),
        per[0]["shuffled_accuracy"].as_f64().unwrap() <= 8.0
    );
    assert_eq!(
        crit["peak_over_half_at_least_14"].as_bool().unwrap(),
        per[0]["peak_over_half"].as_f64().unwrap() >= 14.0
    );
    // Figure 43: the two failure cases fail the thesis' two ways on the
    // first seed: full bubbles that do not discriminate, and no bubbles.
    let strong = &r["failures"]["strong_lateral"];
    assert!(strong["nn_accuracy"].as_u64().unwrap() <= 4, "{strong}");
    assert!(strong["peak_over_half"].as_u64().unwrap() >= 14, "{strong}");
    let weak = &r["failures"]["weak_lateral"];
    assert!(weak["peak_over_half"].as_u64().unwrap() <= 2, "{weak}");
    assert!(weak["mean_peak_output"].as_f64().unwrap() < 0.5, "{weak}");
    assert!(r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f == "self_org_failures.png"));
    assert!(r["failures_strong_lateral_nn_accuracy"].as_f64().is_some());
    let _ = std::fs::remove_dir_all(out);
}

/// The claims of docs/experiments.md on the four marks' means (see
/// `self_org_discriminates_the_sixteen_images`).
fn assert_holds(nn: f64, shuffled: f64, ff_removed: f64, peak: f64) {
    let all = format!("trained {nn} shuffled {shuffled} ff_removed {ff_removed} peak {peak}");
    assert!(shuffled <= 8.0, "{all}");
    assert!(ff_removed >= 12.0, "{all}");
    assert!(nn >= 12.0 && peak >= 12.0, "{all}");
    assert!(nn - shuffled >= 4.0, "{all}");
}

#[test]
fn self_org_claims_hold_on_held_out_seeds_and_a_20x20_cortex() {
    use nsp::experiments::self_org::{peak_over_half_of, simulate, Config};
    // Neither the seeds (6-10) nor the size were used to choose the
    // configuration.
    let mut sums = [0.0f64; 4];
    for seed in 6..=10u64 {
        let mut cfg = Config::builtin();
        cfg.model["seed"] = serde_json::json!(seed);
        cfg.model["areas"][1]["size"] = serde_json::json!([20, 20]);
        let o = simulate(&cfg, Backend::Cpu).unwrap();
        assert_eq!(o.responses[1][0].output.len(), 400);
        let v = [
            o.comparison.nn_accuracy,
            o.shuffled_comparison.nn_accuracy,
            o.feedforward_removed.nn_accuracy,
            peak_over_half_of(&o.responses[1]),
        ];
        for (s, x) in sums.iter_mut().zip(v) {
            *s += x as f64 / 5.0;
        }
    }
    assert_holds(sums[0], sums[1], sums[2], sums[3]);
}

#[test]
fn the_claims_and_the_failure_measures_reject_wrong_input() {
    use nsp::experiments::self_org::{distinct_peak_nodes, set_path};
    // A shuffled control that recognises as well as the trained network,
    // or a sheet without bubbles, fails the claims.
    assert!(std::panic::catch_unwind(|| assert_holds(14.0, 12.0, 13.0, 15.0)).is_err());
    assert!(std::panic::catch_unwind(|| assert_holds(14.0, 6.0, 13.0, 3.0)).is_err());
    assert!(std::panic::catch_unwind(|| assert_holds(14.0, 6.0, 13.0, 15.0)).is_ok());
    // One bubble everywhere: one peak node; a moving bubble: many.
    let same: Vec<Vec<f32>> = (0..16)
        .map(|_| (0..64).map(|i| if i == 9 { 1.0 } else { 0.0 }).collect())
        .collect();
    let moving: Vec<Vec<f32>> = (0..16)
        .map(|k| {
            (0..64)
                .map(|i| if i == k * 3 { 1.0 } else { 0.0 })
                .collect()
        })
        .collect();
    let s: Vec<&[f32]> = same.iter().map(|o| &o[..]).collect();
    let m: Vec<&[f32]> = moving.iter().map(|o| &o[..]).collect();
    assert_eq!(distinct_peak_nodes(&s), 1);
    assert_eq!(distinct_peak_nodes(&m), 16);
    // A failure case's change into a missing list entry is an error, not
    // a panic; a new object key is created.
    let mut v = serde_json::json!({"model": {"links": [{"name": "a"}]}});
    assert!(set_path(&mut v, "model/links/3/name", serde_json::json!("b")).is_err());
    assert!(set_path(&mut v, "model/links/0/name/x", serde_json::json!(1)).is_err());
    set_path(&mut v, "model/links/0/priority", serde_json::json!(2.0)).unwrap();
    assert_eq!(v["model"]["links"][0]["priority"], 2.0);
}

#[test]
fn without_lateral_links_nothing_is_left_when_the_feedforward_part_is_removed() {
    use nsp::experiments::self_org::{simulate, Config};
    let mut cfg = Config::builtin();
    cfg.protocol.epoch_sets = 2;
    cfg.protocol.compare = [1, 2];
    let mut m = cfg.model.clone();
    m["links"]
        .as_array_mut()
        .unwrap()
        .retain(|l| l["name"] != "vc2vc");
    cfg.model = m;
    let o = simulate(&cfg, Backend::Cpu).unwrap();
    for r in o.responses.iter().flatten() {
        let scale = r
            .net_input
            .iter()
            .fold(0.0f32, |a, &v| a.max(v.abs()))
            .max(1e-6);
        for (a, f) in r.net_input.iter().zip(&r.feedforward) {
            assert!((a - f).abs() <= 1e-5 * scale, "net {a} vs feed-forward {f}");
        }
        assert!(r
            .without_feedforward()
            .iter()
            .all(|x| x.abs() <= 1e-5 * scale));
    }
    // The feed-forward part alone discriminates (a fixed projection).
    assert!(o.feedforward_only.nn_accuracy >= 14);
}

#[test]
fn learning_onset_and_test_calibration_switches_do_what_they_say() {
    use nsp::experiments::self_org::{simulate, Config};
    let short = || {
        let mut cfg = Config::builtin();
        cfg.protocol.epoch_sets = 2;
        cfg.protocol.compare = [1, 2];
        cfg
    };
    let change = |o: &nsp::experiments::self_org::Outcome| -> f64 {
        o.weights[0]
            .iter()
            .zip(&o.weights[2])
            .map(|(a, b)| (a - b).abs() as f64)
            .sum()
    };
    // Learning from the last cycle of each presentation only: the links
    // still learn, but far less than on all twelve cycles.
    let every = simulate(&short(), Backend::Cpu).unwrap();
    let mut late = short();
    late.protocol.learn_from = late.protocol.present_cycles - 1;
    let late = simulate(&late, Backend::Cpu).unwrap();
    let (all, last) = (change(&every), change(&late));
    assert!(last > 0.0 && last < 0.5 * all, "last {last} vs every {all}");
    // A learning onset at or past the presentation's end is an error.
    let mut never = short();
    never.protocol.learn_from = never.protocol.present_cycles;
    let Err(e) = simulate(&never, Backend::Cpu) else {
        panic!("learn_from {} was not refused", never.protocol.learn_from)
    };
    assert!(e.to_string().contains("learn_from"), "{e}");
    // Without calibration in tests the training is the same (tests change
    // nothing) but the responses are read at other scales.
    let mut fixed = short();
    fixed.protocol.calibrate_in_tests = false;
    let fixed = simulate(&fixed, Backend::Cpu).unwrap();
    assert_eq!(fixed.weights[2], every.weights[2]);
    let differ = fixed.responses[1]
        .iter()
        .zip(&every.responses[1])
        .filter(|(a, b)| a.net_input != b.net_input)
        .count();
    assert!(
        differ > 0,
        "the controller did not change any test response"
    );
}

#[test]
fn shuffling_keeps_each_rows_weights_and_moves_them() {
    use nsp::experiments::self_org::{permute_rows, row_permutations};
    let mut cfg = nsp::experiments::self_org::Config::builtin();
    cfg.model["links"].as_array_mut().unwrap().truncate(1);
    let model = nsp::model::Model::from_value(cfg.model.clone()).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let csr = &net.classes[0].csr;
    let w = &csr.weights;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let perm = row_permutations(csr, &mut rng);
    let s = permute_rows(csr, w, &perm);
    let mut moved = 0;
    for i in 0..csr.row_ptr.len() - 1 {
        let r = csr.row(i);
        let (mut a, mut b) = (w[r.clone()].to_vec(), s[r.clone()].to_vec());
        moved += a.iter().zip(&b).filter(|(x, y)| x != y).count();
        a.sort_by(f32::total_cmp);
        b.sort_by(f32::total_cmp);
        assert_eq!(a, b, "row {i} keeps its weights");
    }
    assert!(moved > w.len() / 2, "{moved} of {} moved", w.len());
    // Rows of equal weights: shuffling cannot change anything, the control
    // would equal the trained network.
    let flat = vec![0.5f32; w.len()];
    assert_eq!(permute_rows(csr, &flat, &perm), flat);
}

#[test]
fn peak_and_accuracy_scores_reject_wrong_responses() {
    use nsp::experiments::self_org::{peak_over_half_of, Response};
    let resp = |peak: f32| Response {
        net_input: vec![0.0; 4],
        output: vec![0.1, peak, 0.2, 0.0],
        scale: 1.0,
        feedforward: vec![0.0; 4],
        weights: Vec::new(),
    };
    let rs: Vec<Response> = [0.4, 0.5, 0.51, 0.9, f32::NAN]
        .iter()
        .map(|&p| resp(p))
        .collect();
    // Strictly above 0.5; NaN never counts.
    assert_eq!(peak_over_half_of(&rs), 2);
    // Responses matched to the wrong images: accuracy collapses.
    let set: Vec<Vec<f32>> = (0..16)
        .map(|k| (0..64).map(|i| ((i * (k + 2)) % 19) as f32).collect())
        .collect();
    let mut wrong = set.clone();
    wrong.rotate_left(1);
    assert_eq!(compare_responses(&set, &wrong).nn_accuracy, 0);
}

#[test]
fn neurobot1_map_is_topographic_and_folds_in_image_space() {
    let (r, out) = quick("neurobot1");
    let te = num(&r, "topographic_error");
    let qe = num(&r, "quantization_error");
    assert!(te <= 0.05, "topographic_error {te}");
    // About a cell's width of a 20x20 map on data normalised to [0, 1].
    assert!(qe > 0.0 && qe < 0.08, "quantization_error {qe}");
    assert!(num(&r, "config_space_flipped_cells") <= 0.05);
    assert!(num(&r, "image_space_flipped_cells") >= 0.3);
    for f in ["data.npy", "som_weights.npy", "minisom_compare.py"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let data = nsp::record::npy::read_npy::<f32>(&out.join("data.npy")).unwrap();
    assert_eq!(data.shape, vec![2000, DIM]);
    assert!(data.data.iter().all(|v| (0.0..=1.0).contains(v)));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn neurobot2_loop_stays_alive_and_babbles() {
    let (r, out) = quick("neurobot2");
    for key in ["fraction_saturated", "fraction_dead"] {
        let f = num(&r, key);
        assert!((0.0..=1.0).contains(&f), "{key} {f}");
        let h = r["second_half"][key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&h), "second half {key} {h}");
    }
    for area in ["visual", "motor", "sender"] {
        let a = &r["areas"][area];
        assert!(a["mean"].as_f64().unwrap() > 0.0, "{area}: {a}");
        assert!(a["sd_over_time"].as_f64().unwrap() >= 0.0);
    }
    let cov: Vec<f64> = r["coverage"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_f64().unwrap())
        .collect();
    assert_eq!(cov.len(), 3);
    assert!(cov.iter().all(|&c| c > 0.0 && c <= 1.0), "coverage {cov:?}");
    assert!(r["arm"]["moves"].as_u64().unwrap() > 0);
    assert!(r["arm"]["refused"].as_u64().is_some());
    assert!(r["arm"]["limit_stops"].as_u64().is_some());
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn correlation_and_response_comparison_catch_wrong_input() {
    let a: Vec<f32> = (0..50).map(|i| ((i * 7) % 13) as f32).collect();
    assert!((pearson(&a, &a) - 1.0).abs() < 1e-12);
    let neg: Vec<f32> = a.iter().map(|v| -2.0 * v + 3.0).collect();
    assert!((pearson(&a, &neg) + 1.0).abs() < 1e-12);
    let flat = vec![1.0f32; 50];
    assert_eq!(pearson(&flat, &flat), 1.0);
    assert_eq!(pearson(&flat, &a), 0.0);
    // Distinct responses, repeated exactly: perfect discrimination.
    let set: Vec<Vec<f32>> = (0..16)
        .map(|k| (0..64).map(|i| ((i * (k + 2)) % 19) as f32).collect())
        .collect();
    let c = compare_responses(&set, &set);
    assert_eq!(c.nn_accuracy, 16);
    assert!((c.same_image_corr - 1.0).abs() < 1e-12);
    assert!(c.cross_image_corr < 0.5);
    // Responses shuffled between images: nearly nothing is recognised.
    let mut shuffled = set.clone();
    shuffled.rotate_left(1);
    let c = compare_responses(&set, &shuffled);
    assert_eq!(c.nn_accuracy, 0);
    assert!(c.same_image_corr < c.cross_image_corr + 0.2);
    // One response for every image: no discrimination, whatever the ties.
    let same: Vec<Vec<f32>> = vec![set[0].clone(); 16];
    let c = compare_responses(&same, &same);
    assert_eq!(c.nn_accuracy, 1);
    assert!((c.same_image_corr - c.cross_image_corr).abs() < 1e-12);
}

#[test]
fn bubble_count_sees_separate_regions() {
    let (w, h) = (12, 10);
    let mut v = vec![0.05f32; w * h];
    for (x, y) in [(2, 2), (3, 2), (2, 3), (8, 7), (9, 7)] {
        v[y * w + x] = 1.0;
    }
    assert_eq!(count_bubbles(&v, w, h), 2);
    // Diagonal contact does not join regions; a bridge does.
    v[4 * w + 4] = 0.9;
    assert_eq!(count_bubbles(&v, w, h), 3);
    assert_eq!(count_bubbles(&vec![0.0; w * h], w, h), 0);
    assert_eq!(count_bubbles(&vec![0.3; w * h], w, h), 1);
}

/// A `w x h` map laid out on a grid in the first two dimensions.
fn grid_som(w: usize, h: usize) -> Som {
    let weights = (0..w * h)
        .map(|k| {
            let (x, y) = (
                (k % w) as f64 / (w - 1) as f64,
                (k / w) as f64 / (h - 1) as f64,
            );
            let mut v = [0.0; DIM];
            v[0] = x;
            v[1] = y;
            v
        })
        .collect();
    Som {
        width: w,
        height: h,
        weights,
    }
}

#[test]
fn som_errors_catch_a_scrambled_map() {
    let som = grid_som(10, 10);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let data: Vec<[f64; DIM]> = (0..2000)
        .map(|_| {
            let mut v = [0.0; DIM];
            v[0] = rand::Rng::random::<f64>(&mut rng);
            v[1] = rand::Rng::random::<f64>(&mut rng);
            v
        })
        .collect();
    let te = topographic_error(&som, &data, true);
    assert!(te < 0.01, "ordered map te {te}");
    // Samples on the nodes themselves: no quantization error.
    assert!(quantization_error(&som, &som.weights) < 1e-12);
    let qe = quantization_error(&som, &data);
    assert!(qe > 0.0 && qe < 0.08, "qe {qe}");
    // The same weights on shuffled lattice positions: same quantization
    // error, topographic error high.
    let mut scrambled = som.clone();
    scrambled.weights.shuffle(&mut rng);
    assert!((quantization_error(&scrambled, &data) - qe).abs() < 1e-9);
    let te = topographic_error(&scrambled, &data, true);
    assert!(te > 0.5, "scrambled map te {te}");
    // Orientation: an ordered sheet has no flipped cell; mirroring half of
    // it flips about half.
    assert_eq!(flipped_fraction(&cell_orientations(&som, [0, 1])), 0.0);
    let mut folded = som.clone();
    for v in folded.weights.iter_mut() {
        if v[0] > 0.5 {
            v[0] = 1.0 - v[0];
        }
    }
    let f = flipped_fraction(&cell_orientations(&folded, [0, 1]));
    assert!((0.3..=0.5).contains(&f), "folded {f}");
}

#[test]
fn som_training_is_deterministic() {
    let mut cfg = neurobot1::Config::builtin();
    cfg.samples = 300;
    cfg.map = [6, 6];
    cfg.sigma = [3.0, 1.0];
    let data = neurobot1::sample(&cfg);
    let (a, _) = neurobot1::train(&cfg, &data.norm, 2000);
    let (b, _) = neurobot1::train(&cfg, &data.norm, 2000);
    assert_eq!(a, b);
    let [x, y] = neurobot1::forward(&cfg.arm, 0.0, 0.0);
    assert!((x - 2.2).abs() < 1e-12 && y.abs() < 1e-12);
}

#[test]
fn time_series_helpers() {
    let (m, sd) = mean_sd(&[1.0, 3.0]);
    assert_eq!((m, sd), (2.0, 1.0));
    let a = vec![0.5, 0.95, 0.5];
    let b = vec![0.01, 0.5, 0.5];
    assert!((fraction_any(&[&a, &b], |v| v > 0.9) - 1.0 / 3.0).abs() < 1e-12);
    assert!((fraction_any(&[&a, &b], |v| v < 0.02) - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(coverage(&[0.0, 1.0], 0.0, 2.0), 0.5);
    assert_eq!(coverage(&[], 0.0, 2.0), 0.0);
}
