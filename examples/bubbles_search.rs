//! The search behind docs/data/bubbles_search*.tsv: runs parts of the
//! uniform `bubbles` sheet for configurations changed from the shipped one
//! and prints one TSV row per configuration and seed.
//!
//! ```sh
//! echo '{"name": "L1", "part": "lattice", "set": {"protocol/lattice_cycles": 4000}}' |
//!     cargo run --release --example bubbles_search -- 1 5
//! ```
//!
//! stdin: one JSON object a line, `{"name": ..., "part": "lattice" | "predict" |
//! "kohonen", "set": {"a/b/0/c": value}}` (paths into
//! `assets/experiments/bubbles_uniform.json`); arguments: the first seed
//! and the number of seeds. `lattice` runs the weighted sheet at
//! `lattice_factor` x its *predicted* onset (the experiment uses the
//! measured one, within 0.4 % of it on every seed so far: the search skips
//! the 13 onset runs per seed) and prints its spacing, the hexagonal
//! prediction, psi6 and the stationary drift, then the torus' fastest
//! growing lattice (`Stability::torus_lattices`: its bubbles and spacing)
//! and the measured spacing's error against it; `predict` runs nothing and
//! prints the onset, the hexagonal spacing and the torus' five fastest
//! growing lattices; `kohonen` runs the
//! Kohonen-style network and prints its bubbles, winner size and contrast.
use nsp::engine::Backend;
use nsp::experiments::bubbles::uniform::{self, Config};
use nsp::experiments::self_org::set_path;
use nsp::model::GrowthMode;
use std::io::BufRead;

/// One seed's row (after the name and seed), or the error.
fn one_seed(cfg: &Config, part: &str, seed: u64) -> Result<String, String> {
    let e = |x: nsp::experiments::ExperimentError| x.to_string();
    match part {
        "lattice" => {
            let (cfg, scale) = if cfg.protocol.commensurate {
                let (c, fit) = cfg.commensurate(seed).map_err(e)?;
                (c, fit.scale)
            } else {
                (cfg.clone(), 1.0)
            };
            let (st, onset) = uniform::predict(&cfg, seed).map_err(e)?;
            let o = onset.ok_or("no predicted onset")?;
            let a = cfg.protocol.lattice_factor * o.a;
            let torus = st.torus_lattices(&st.uniform(a), 1);
            let t = torus.first().ok_or("no torus lattice")?;
            let m = cfg.sheet(seed, a, GrowthMode::Weighted).map_err(e)?;
            let (l, _) = uniform::lattice(&cfg, &m, Backend::Cpu).map_err(e)?;
            let hex = uniform::hex_spacing(&o);
            let err = l.spacing.map(|s| s / hex - 1.0);
            let pass = err.is_some_and(|x| x.abs() <= 0.05)
                && l.psi6.is_some_and(|p| p >= 0.8)
                && l.drift_per_100.is_some_and(|d| d <= 0.1);
            let f = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.4}"));
            Ok(format!(
                "{scale:.4}\t{:.4}\t{}\t{}\t{hex:.4}\t{}\t{}\t{}\t{}\t{}\t{:.4}\t{}",
                o.a,
                l.bubbles,
                f(l.spacing),
                f(err),
                f(l.psi6),
                f(l.drift_per_100),
                u8::from(pass),
                t.bubbles,
                t.spacing,
                f(l.spacing.map(|s| s / t.spacing - 1.0)),
            ))
        }
        "predict" => {
            // No simulation: the hexagonal prediction and the torus'
            // five fastest growing lattices at the lattice's calibration.
            let (st, onset) = uniform::predict(cfg, seed).map_err(e)?;
            let o = onset.ok_or("no predicted onset")?;
            let a = cfg.protocol.lattice_factor * o.a;
            let hex = uniform::hex_spacing(&o);
            let lattices: Vec<String> = st
                .torus_lattices(&st.uniform(a), 5)
                .iter()
                .map(|t| {
                    format!(
                        "{} bubbles {:.4} ({:+.1} %) mean lambda {:.5} modes {:?} x{}",
                        t.bubbles,
                        t.spacing,
                        100.0 * (t.spacing / hex - 1.0),
                        t.mean_growth,
                        t.modes,
                        t.orientations
                    )
                })
                .collect();
            Ok(format!("{:.4}\t{hex:.4}\t{}", o.a, lattices.join("\t")))
        }
        "kohonen" => {
            let (w, _) = uniform::kohonen(cfg, seed, Backend::Cpu).map_err(e)?;
            let pass = w.bubbles == 1 && w.contrast >= 0.9;
            Ok(format!(
                "{}\t{}\t{:.4}\t{}",
                w.bubbles,
                w.size,
                w.contrast,
                u8::from(pass)
            ))
        }
        _ => Err(format!("unknown part {part}")),
    }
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
        let mut v = serde_json::to_value(Config::builtin()).unwrap();
        for (k, x) in spec["set"].as_object().unwrap() {
            set_path(&mut v, k, x.clone()).unwrap();
        }
        let cfg: Config = serde_json::from_value(v).unwrap();
        let part = spec["part"].as_str().unwrap_or("lattice").to_string();
        let name = spec["name"].as_str().unwrap_or("?").to_string();
        // Two seeds at a time: each run is independent and deterministic.
        let seeds: Vec<u64> = (first..first + n).collect();
        for pair in seeds.chunks(2) {
            let out: Vec<(u64, Result<String, String>)> = std::thread::scope(|s| {
                let hs: Vec<_> = pair
                    .iter()
                    .map(|&sd| {
                        let (cfg, part) = (&cfg, &part);
                        s.spawn(move || (sd, one_seed(cfg, part, sd)))
                    })
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).collect()
            });
            for (sd, r) in out {
                match r {
                    Ok(row) => println!("{name}\t{part}\t{sd}\t{row}"),
                    Err(e) => println!("{name}\t{part}\t{sd}\terror: {e}"),
                }
            }
        }
    }
}
