//! The search behind docs/data/self_org_search_seeds_1-5.tsv: runs the
//! `self_org` experiment for configurations changed from the shipped one
//! and prints, per seed, nn_accuracy/shuffled_accuracy/
//! feedforward_removed_accuracy/peak_over_half, the untrained control (u)
//! and the mean peak output (p).
//!
//! ```sh
//! echo '{"name": "exc 12", "set": {"model/areas/1/calibration/excitatory": 12}}' |
//!     cargo run --release --example self_org_search -- 1 5
//! ```
//!
//! stdin: one JSON object a line, `{"name": ..., "set": {"a/b/0/c": value}}`
//! (paths into `assets/experiments/self_org.json`); arguments: the first
//! seed and the number of seeds.
use nsp::engine::Backend;
use nsp::experiments::{self_org, ExperimentOptions};
use std::io::BufRead;

fn set(v: &mut serde_json::Value, path: &str, x: serde_json::Value) {
    let mut cur = v;
    for part in path.split('/') {
        cur = if let Ok(i) = part.parse::<usize>() {
            &mut cur[i]
        } else {
            &mut cur[part]
        };
    }
    *cur = x;
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let first: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let n: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5);
    let out = std::env::temp_dir().join(format!("nsp-self-org-search-{}", std::process::id()));
    for line in std::io::stdin().lock().lines() {
        let line = line.unwrap();
        if line.trim().is_empty() {
            continue;
        }
        let spec: serde_json::Value = serde_json::from_str(&line).unwrap();
        let base = self_org::Config::builtin();
        let mut v = serde_json::to_value(&base).unwrap();
        for (k, x) in spec["set"].as_object().unwrap() {
            set(&mut v, k, x.clone());
        }
        let mut rows = Vec::new();
        for s in first..first + n {
            let mut c = v.clone();
            c["model"]["seed"] = serde_json::json!(s);
            let cfg: self_org::Config = serde_json::from_value(c).unwrap();
            let _ = std::fs::remove_dir_all(&out);
            std::fs::create_dir_all(&out).unwrap();
            let opts = ExperimentOptions {
                quiet: true,
                ..ExperimentOptions::new(&out, Backend::Cpu)
            };
            match self_org::run_with(&opts, &cfg) {
                Ok(r) => rows.push(format!(
                    "{}/{}/{}/{} u{} p{:.2}",
                    r["nn_accuracy"],
                    r["shuffled_accuracy"],
                    r["feedforward_removed_accuracy"],
                    r["peak_over_half"],
                    r["untrained_accuracy"],
                    r["mean_peak_output"].as_f64().unwrap()
                )),
                Err(e) => rows.push(format!("ERR {e}")),
            }
        }
        println!(
            "{:40} {}",
            spec["name"].as_str().unwrap_or("?"),
            rows.join("  ")
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
