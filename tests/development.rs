//! The `development` experiment (docs/experiments.md, "development"): its
//! measures against a hand computation, its marks on a size and seeds the
//! protocol was not tuned on (it was set on 16x16, seeds 1991 and 1992),
//! and the CLI's report keys and figure.

mod common;

use nsp::csr::Csr;
use nsp::experiments::development::{measure, report_with, Protocol};
use nsp::experiments::ExperimentOptions;
use std::process::Command;

#[test]
fn measures_match_a_hand_computation() {
    // A 4x4 map on a 4x4 retina. Node 0 at (0, 0) links (0, 0) and (2, 0)
    // with weight 1: centroid (1, 0), RF size 1, error 1. Node 5 at (1, 1)
    // links (1, 1) w 0.5 and (1, 3) w 0.5 and (3, 1) w 0: centroid (1, 2),
    // size 1, error 1 (the zero weight counts for nothing). Others empty.
    let mut rows: Vec<Vec<(u32, f32)>> = vec![Vec::new(); 16];
    rows[0] = vec![(0, 1.0), (2, 1.0)];
    rows[5] = vec![(5, 0.5), (7, 0.0), (13, 0.5)];
    let csr = Csr::from_rows(16, &rows);
    let m = measure(&csr, 4);
    assert!((m.rf_size - 1.0).abs() < 1e-12, "{m:?}");
    assert!((m.topographic_error - 1.0).abs() < 1e-12, "{m:?}");
    assert_eq!((m.links, m.nodes_without_links), (5, 14));
    // The measure sees a wrong input: node 5's zero weight made 0.5 moves
    // its centroid and widens it.
    rows[5][1].1 = 0.5;
    let wrong = measure(&Csr::from_rows(16, &rows), 4);
    assert!(wrong.rf_size > m.rf_size + 0.1 && wrong.topographic_error != m.topographic_error);
}

#[test]
fn the_map_refines_on_other_sizes_and_seeds() {
    let out = common::cli::scratch("development_marks");
    for size in [12usize] {
        let p = Protocol::for_size(size);
        for seed in [21u64, 22] {
            let mut o = ExperimentOptions::new(&out, nsp::Backend::Cpu);
            o.seed = Some(seed);
            let r = report_with(&o, &p).unwrap();
            let what = format!(
                "size {size} seed {seed}: rf {} -> {} (control {}), error {} -> {} (control {})",
                r.rf_size_initial,
                r.rf_size_final,
                r.control_rf_size_final,
                r.topographic_error_initial,
                r.topographic_error_final,
                r.control_topographic_error_final
            );
            assert!(r.rf_shrinks, "{what}");
            assert!(r.topographic_error_falls, "{what}");
            assert!(r.control_refines_less, "{what}");
            assert!(r.links_final < r.links_initial, "{what}");
            assert_eq!(r.control.links_final, r.links_initial, "{what}");
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_cli_writes_the_report_keys_and_the_figure() {
    let out = common::cli::scratch("development_cli");
    let status = Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args([
            "experiment",
            "development",
            "--quick",
            "--seeds",
            "2",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("nsp runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "rf_size_initial",
        "rf_size_final",
        "topographic_error_initial",
        "topographic_error_final",
    ] {
        assert!(r[key].as_f64().is_some_and(f64::is_finite), "{key}: {text}");
        let per: Vec<f64> = r["per_seed"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s[key].as_f64().unwrap())
            .collect();
        assert_eq!(per.len(), 2);
        let mean = (per[0] + per[1]) / 2.0;
        assert!((r[key].as_f64().unwrap() - mean).abs() < 1e-9, "{key}");
    }
    assert!(r["control"]["rf_size_final"].as_f64().is_some());
    let png = std::fs::read(out.join("receptive_fields.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&out);
}
