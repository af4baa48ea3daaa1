//! Rendering one environment frame of the default model (its world and
//! every area's output after 50 cycles), as `nsp run` draws it.
//! `cargo bench --bench render -- --quick`.

use criterion::{criterion_group, criterion_main, Criterion};
use nsp::engine::parallel::ParallelEngine;
use nsp::model::Model;
use nsp::render::frame::{environment_frame_styled, FrameStyle, PanelImage};
use nsp::simulation::Simulation;
use nsp::state::Stage;

fn render(c: &mut Criterion) {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let mut sim = Simulation::new(&model, Box::new(ParallelEngine::new(net.clone())));
    for _ in 0..50 {
        sim.step().unwrap();
    }
    let panels: Vec<PanelImage> = net
        .areas
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let v = sim.engine.read_stage(i, Stage::Output).unwrap();
            PanelImage::new(a.name.clone(), Stage::Output, a.width, a.height, v)
                .with_range(Some([0.0, 1.0]))
        })
        .collect();
    let scene = sim.world.scene();
    let style = FrameStyle::from_draw(&model.draw).with_title(model.name.clone());
    c.bench_function("render/environment_frame_neurobot2", |b| {
        b.iter(|| environment_frame_styled(&scene, &panels, 50, &style))
    });
}

criterion_group!(benches, render);
criterion_main!(benches);
