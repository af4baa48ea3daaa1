//! How the trained retina->cortex weights of `self_org` split their
//! variance (docs/experiments.md, self_org, search 3): the share of the
//! per-pixel means (structure every cortex node shares, which the
//! within-row shuffle destroys), of the per-node means (which it keeps),
//! and the rest (node-specific arrangement). One TSV row per configuration
//! and seed, with the trained and shuffled accuracies beside it.
//!
//! ```sh
//! echo '{"name": "shipped", "set": {}}' |
//!     cargo run --release --example self_org_weight_structure -- 1 3
//! ```
//!
//! stdin and arguments as for `self_org_search`.
use nsp::engine::Backend;
use nsp::experiments::self_org;
use std::io::BufRead;

/// The trained weights as a dense nodes x pixels matrix.
fn dense(cfg: &self_org::Config, w: &[f32]) -> Vec<Vec<f64>> {
    let model = nsp::model::Model::from_value(cfg.model.clone()).expect("model");
    let net = nsp::growth::grow(&model).expect("grows");
    let csr = &net.classes[0].csr;
    let mut m = vec![vec![0f64; csr.cols]; csr.rows];
    for (i, row) in m.iter_mut().enumerate() {
        for k in csr.row(i) {
            row[csr.col_idx[k] as usize] = w[k] as f64;
        }
    }
    m
}

/// Shares of the variance in the pixel means and in the node means.
fn shares(m: &[Vec<f64>]) -> (f64, f64) {
    let (rows, cols) = (m.len(), m[0].len());
    let n = (rows * cols) as f64;
    let mean = m.iter().flatten().sum::<f64>() / n;
    let total = m.iter().flatten().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let pixel = (0..cols)
        .map(|j| (m.iter().map(|r| r[j]).sum::<f64>() / rows as f64 - mean).powi(2))
        .sum::<f64>()
        / cols as f64;
    let node = m
        .iter()
        .map(|r| (r.iter().sum::<f64>() / cols as f64 - mean).powi(2))
        .sum::<f64>()
        / rows as f64;
    (pixel / total, node / total)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let first: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let n: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(3);
    println!(
        "name\tseed\tmean_weight\tbelow_0.05\tpixel_share\tnode_share\tnode_specific\tnn\tshuffled"
    );
    for line in std::io::stdin().lock().lines() {
        let line = line.expect("stdin");
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let spec: serde_json::Value = serde_json::from_str(&line).expect("a JSON line");
        for seed in first..first + n {
            let mut v = serde_json::to_value(self_org::Config::builtin()).expect("config");
            for (k, x) in spec["set"].as_object().expect("set") {
                self_org::set_path(&mut v, k, x.clone()).expect("path");
            }
            v["model"]["seed"] = serde_json::json!(seed);
            let cfg: self_org::Config = serde_json::from_value(v).expect("changed config");
            let o = self_org::simulate(&cfg, Backend::Cpu).expect("runs");
            let w = &o.weights[2];
            let m = dense(&cfg, w);
            let (pixel, node) = shares(&m);
            let mean = w.iter().map(|&x| x as f64).sum::<f64>() / w.len() as f64;
            let low = w.iter().filter(|&&x| x < 0.05).count() as f64 / w.len() as f64;
            println!(
                "{}\t{seed}\t{mean:.3}\t{low:.3}\t{pixel:.3}\t{node:.3}\t{:.3}\t{}\t{}",
                spec["name"].as_str().unwrap_or("?"),
                1.0 - pixel - node,
                o.comparison.nn_accuracy,
                o.shuffled_comparison.nn_accuracy
            );
        }
    }
}
