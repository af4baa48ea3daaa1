//! Growth of a large link class: difference-of-Gaussians lateral links on
//! a 512x512 sheet (about 7 million links of two classes), and a
//! probabilistic Gaussian projection between two 512x512 sheets (about 4
//! million). `cargo bench --bench growth -- --quick`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nsp::model::Model;
use std::time::Duration;

fn model(connectivity: &str, growth: &str) -> Model {
    let lateral = connectivity.contains("lateral");
    let inh = if lateral {
        r#", {"name": "i", "sign": "inhibitory", "weight": {"constant": 0.3}}"#
    } else {
        ""
    };
    Model::from_json(&format!(
        r#"{{"name": "growth", "areas": [
              {{"name": "in", "size": [512, 512], "kind": "input"}},
              {{"name": "sheet", "size": [512, 512]}}],
            "links": [{{"name": "l", "from": "{from}", "to": "sheet", "border": "wrap",
              "growth": "{growth}", "connectivity": {connectivity},
              "classes": [{{"name": "e", "sign": "excitatory", "weight": {{"uniform": [0.3, 0.7]}}}}{inh}]}}]}}"#,
        from = if lateral { "sheet" } else { "in" },
    ))
    .expect("growth bench model")
}

fn growth(c: &mut Criterion) {
    let cases = [
        (
            "lateral_weighted_512",
            model(
                r#"{"type": "lateral_inhibition", "range": 3.0, "sigma_e": 0.9, "sigma_i": 1.8}"#,
                "weighted",
            ),
        ),
        (
            "gaussian_probabilistic_512",
            model(
                r#"{"type": "gaussian", "range": 3.0, "sigma": 1.8}"#,
                "probabilistic",
            ),
        ),
    ];
    let mut g = c.benchmark_group("growth");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    for (name, m) in &cases {
        let links = nsp::growth::grow(m).unwrap().synapses();
        g.throughput(Throughput::Elements(links as u64));
        g.bench_function(*name, |b| b.iter(|| nsp::growth::grow(m).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, growth);
criterion_main!(benches);
