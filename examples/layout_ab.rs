//! A/B timing of the multi-core engine's link layouts in one process, for
//! hosts whose speed drifts between runs: one engine per layout on the
//! same grown network, stepped in alternating blocks of cycles, so that
//! every layout sees the same machine conditions; prints each block's ms
//! a cycle and the medians, and checks that all layouts end in the same
//! state bit for bit.
//!
//! `cargo run --release --example layout_ab -- assets/bench/edelman.json [rounds] [cycles]`
//! (defaults: 7 rounds of 100 cycles a layout).

use nsp::engine::parallel::{ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use std::time::Instant;

fn with_chunk_rows(chunk_rows: usize) -> ParallelOptions {
    ParallelOptions {
        chunk_rows,
        ..ParallelOptions::default()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: layout_ab MODEL.json [rounds] [cycles]")?;
    let rounds: usize = args.get(1).map_or(Ok(7), |s| s.parse())?;
    let cycles: u64 = args.get(2).map_or(Ok(100), |s| s.parse())?;
    let model = nsp::Model::load(Some(std::path::Path::new(path)))?;
    let net = nsp::growth::grow(&model)?;
    let inputs = nsp::bench::bench_inputs(&model, &net);
    let layouts = [
        (
            "csr",
            ParallelOptions {
                sliced: false,
                ..ParallelOptions::default()
            },
        ),
        (
            "sliced-wide",
            ParallelOptions {
                narrow_slices: false,
                ..ParallelOptions::default()
            },
        ),
        // The sliced copies' window follows the chunk size (the largest
        // power of two up to 128 that divides it): 2064 rows give
        // windows of 16 (each slice keeps its own 16 rows, so it pads as
        // the copies did before windows; only the lanes' order differs),
        // 2080 of 32, 2112 of 64, the default 2048 of 128.
        ("sliced-w16", with_chunk_rows(2064)),
        ("sliced-w32", with_chunk_rows(2080)),
        ("sliced-w64", with_chunk_rows(2112)),
        ("sliced", ParallelOptions::default()),
    ];
    let mut engines = Vec::new();
    for (name, opts) in layouts {
        let mut e = ParallelEngine::try_new(net.clone(), opts)?;
        for (a, v) in &inputs {
            e.set_output(*a, v)?;
        }
        e.run(0, 20)?;
        engines.push((name, e, Vec::new()));
    }
    for round in 0..rounds as u64 {
        let from = 20 + round * cycles;
        for (name, e, times) in engines.iter_mut() {
            let t0 = Instant::now();
            e.run(from, from + cycles)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3 / cycles as f64;
            println!("round {round} {name:<12} {ms:.3} ms/cycle");
            times.push(ms);
        }
    }
    let states: Vec<_> = engines
        .iter_mut()
        .map(|(_, e, _)| e.state())
        .collect::<Result<_, _>>()?;
    // Debug text tells -0.0 from +0.0 and shows NaNs (`==` would not).
    let text: Vec<String> = states.iter().map(|s| format!("{s:?}")).collect();
    let same = text.windows(2).all(|w| w[0] == w[1]);
    println!("same final state on every layout: {same}");
    for (name, _, times) in &mut engines {
        times.sort_by(f64::total_cmp);
        println!("median {name:<12} {:.3} ms/cycle", times[times.len() / 2]);
    }
    if !same {
        return Err("the layouts' states differ".into());
    }
    Ok(())
}
