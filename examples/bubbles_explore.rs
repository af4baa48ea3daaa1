//! Scratch exploration of the uniform bubbles sheet (not part of the experiment).
use nsp::engine::Backend;
use nsp::experiments::bubbles::uniform::{self, Config};
use nsp::experiments::metrics;
use nsp::model::GrowthMode;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("predict");
    let mut cfg = Config::builtin();
    if let Some(path) = args.get(2) {
        let text = std::fs::read_to_string(path).unwrap();
        cfg = serde_json::from_str(&text).unwrap();
    }
    let seed = 1991;
    let (st, onset) = uniform::predict(&cfg, seed).unwrap();
    println!("feed {:.4} Ke {:.4} Ki {:.4}", st.feed, st.exc.values.iter().sum::<f64>(), st.inh.values.iter().sum::<f64>());
    for i in 0..=20 {
        let a = cfg.protocol.search[0] + (cfg.protocol.search[1] - cfg.protocol.search[0]) * i as f64 / 20.0;
        let u = st.uniform(a);
        println!("a {a:.3} s {:.3} o {:.3} A {:.3} I {:.3} settled {} lmax {:.4} k {:.3} l0 {:.3} lmin {:.3}", u.activation, u.output, u.net_input, u.inhibition, u.settled, u.lambda_max, u.k_max, u.lambda_0, u.lambda_min);
    }
    println!("onset {:?}", onset);
    if let Some(o) = onset { println!("hex spacing {:.3}", uniform::hex_spacing(&o)); }
    if what == "scan" {
        let a_list: Vec<f64> = args[3].split(',').map(|x| x.parse().unwrap()).collect();
        for a in a_list {
            let t = std::time::Instant::now();
            let m = cfg.sheet(seed, a, GrowthMode::Weighted).unwrap();
            let r = uniform::run_sheet(&m, cfg.protocol.input, Backend::Cpu, &[499, 999, 1999]).unwrap();
            for (c, v) in &r.samples {
                let b = metrics::torus_bubbles(v, r.width, r.height);
                let cents: Vec<[f64;2]> = b.iter().map(|x| x.centroid).collect();
                println!("a {a:.3} t {c} contrast {:.3} mean {:.3} bubbles {} spacing {:?} psi6 {:?}", uniform::contrast(v), v.iter().sum::<f32>()/v.len() as f32, b.len(), metrics::torus_spacing(&cents, r.width, r.height), metrics::psi6(&cents, r.width, r.height));
            }
            println!("  {:.1}s links {}", t.elapsed().as_secs_f64(), r.net.synapses());
        }
    }
    if what == "lattice" {
        let a: f64 = args[3].parse().unwrap();
        for mode in [GrowthMode::Weighted, GrowthMode::Probabilistic] {
            let m = cfg.sheet(seed, a, mode).unwrap(); let (l, _) = uniform::lattice(&cfg, &m, Backend::Cpu).unwrap();
            println!("{mode:?} bubbles {} spacing {:?} cv {:?} psi6 {:?} drift {:?} {:?}", l.bubbles, l.spacing, l.spacing_cv, l.psi6, l.drift_per_100, l.drift_matched_fraction);
        }
    }
    if what == "kohonen" {
        let (n, r) = uniform::kohonen(&cfg, seed, Backend::Cpu).unwrap();
        let v = &r.samples[0].1;
        println!("kohonen bubbles {n} contrast {:.3} max {:.3}", uniform::contrast(v), v.iter().copied().fold(0.0f32, f32::max));
    }
}
