//! The search behind docs/data/self_org_search*.tsv: runs the `self_org`
//! experiment for configurations changed from the shipped one and prints
//! one TSV row per configuration: its name, its changes, per seed
//! nn_accuracy/shuffled_accuracy/feedforward_removed_accuracy/
//! peak_over_half (counts of 16), then the four means and whether all four
//! marks hold (>= 14 / <= 8 / >= 12 / >= 14 of 16, scaled to the number of
//! images).
//!
//! ```sh
//! echo '{"name": "exc 12", "set": {"model/areas/1/calibration/excitatory": 12}}' |
//!     cargo run --release --example self_org_search -- 1 5
//! ```
//!
//! stdin: one JSON object a line, `{"name": ..., "set": {"a/b/0/c": value}}`
//! (paths into `assets/experiments/self_org.json`, applied in order, see
//! [`self_org::set_path`]); arguments: the first seed and the
//! number of seeds.
use nsp::engine::Backend;
use nsp::experiments::self_org;
use std::io::BufRead;

/// One seed's four marks (and the image count), or the error.
fn one_seed(v: &serde_json::Value, seed: u64) -> Result<[f64; 5], String> {
    let mut c = v.clone();
    c["model"]["seed"] = serde_json::json!(seed);
    let cfg: self_org::Config = serde_json::from_value(c).map_err(|e| e.to_string())?;
    let o = self_org::simulate(&cfg, Backend::Cpu).map_err(|e| e.to_string())?;
    Ok([
        o.comparison.nn_accuracy as f64,
        o.shuffled_comparison.nn_accuracy as f64,
        o.feedforward_removed.nn_accuracy as f64,
        self_org::peak_over_half_of(&o.responses[1]) as f64,
        o.images.len() as f64,
    ])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let first: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let n: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5);
    for line in std::io::stdin().lock().lines() {
        let line = line.unwrap();
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let spec: serde_json::Value = serde_json::from_str(&line).unwrap();
        let base = self_org::Config::builtin();
        let mut v = serde_json::to_value(&base).unwrap();
        for (k, x) in spec["set"].as_object().unwrap() {
            self_org::set_path(&mut v, k, x.clone()).unwrap();
        }
        // Two seeds at a time: each run is independent and deterministic.
        let seeds: Vec<u64> = (first..first + n).collect();
        let mut results = Vec::new();
        for pair in seeds.chunks(2) {
            let out: Vec<Result<[f64; 5], String>> = std::thread::scope(|s| {
                let hs: Vec<_> = pair
                    .iter()
                    .map(|&sd| {
                        let v = &v;
                        s.spawn(move || one_seed(v, sd))
                    })
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).collect()
            });
            results.extend(out);
        }
        let mut cells = Vec::new();
        let mut sums = [0.0f64; 4];
        let mut images = 16.0;
        let mut ok = true;
        for r in &results {
            match r {
                Ok(m) => {
                    cells.push(format!("{}/{}/{}/{}", m[0], m[1], m[2], m[3]));
                    for k in 0..4 {
                        sums[k] += m[k];
                    }
                    images = m[4];
                }
                Err(e) => {
                    ok = false;
                    cells.push(format!("ERR {e}"));
                }
            }
        }
        let mean: Vec<f64> = sums.iter().map(|s| s / n as f64).collect();
        let f = images / 16.0;
        let pass = ok
            && mean[0] >= 14.0 * f
            && mean[1] <= 8.0 * f
            && mean[2] >= 12.0 * f
            && mean[3] >= 14.0 * f;
        println!(
            "{}\t{}\t{}\t{:.1}\t{:.1}\t{:.1}\t{:.1}\t{}",
            spec["name"].as_str().unwrap_or("?"),
            serde_json::to_string(&spec["set"]).unwrap(),
            cells.join("\t"),
            mean[0],
            mean[1],
            mean[2],
            mean[3],
            if pass { "PASS" } else { "fail" }
        );
    }
}
