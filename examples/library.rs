//! The Rust library driving Neurobot II: step it, clamp part of the
//! retina, record in memory, and read stages and weights.
//!
//! `cargo run --release --example library`

use nsp::{engine, growth, Backend, Clamp, MemoryRecorder, Model, Schedule, Simulation, Stage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = Model::load(None)?;
    let net = growth::grow(&model)?;
    let (engine, note) = engine::select(Backend::Auto, net.clone())?;
    println!("{note}");
    let mut sim = Simulation::new(&model, engine);

    // Hold the retina's top-left 4x4 corner at full output.
    let retina = &net.areas[net.area_index("retina").ok_or("no retina")?];
    let corner = (0..4)
        .flat_map(|y| (0..4).map(move |x| y * retina.width + x))
        .collect();
    sim.clamps.push(Clamp::new(&net, "retina", corner, 1.0)?);

    let items = nsp::model::parse_record_spec(&model, "visual.output,motor.output", "example")?;
    let mut rec = MemoryRecorder::new(&items, Schedule::new(0, 10, None), &sim.world);
    sim.run_until(500, &mut [&mut rec], |_| true)?;

    for ((item, frames), area) in rec.items.iter().zip(["visual", "motor"]) {
        let n = net.areas[item.area].nodes();
        let last = &frames[frames.len() - n..];
        let mean = last.iter().sum::<f32>() / n as f32;
        println!(
            "{area}.{}: {} frames, mean output at the end {mean:.3}",
            item.stage,
            rec.frames()
        );
    }
    let visual = net.area_index("visual").ok_or("no visual")?;
    let s = sim.engine.read_stage(visual, Stage::Average)?;
    println!(
        "visual running average, max {:.3}",
        s.iter().cloned().fold(f32::MIN, f32::max)
    );
    let k = net
        .classes
        .iter()
        .position(|c| c.name == "r2vc.exc")
        .ok_or("no r2vc.exc")?;
    let w = sim.engine.read_weights(k)?;
    println!(
        "r2vc.exc: {} links, mean weight {:.3}",
        w.len(),
        w.iter().sum::<f32>() / w.len() as f32
    );
    Ok(())
}
