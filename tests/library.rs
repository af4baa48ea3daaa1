//! The library surface a Rust user drives: one run loop with observers,
//! clamps, in-memory recording equal to the files `nsp run` writes,
//! batched stage reads, and the typed manifest.

mod common;

use common::cli::scratch;

use nsp::record::manifest::{Manifest, Status};
use nsp::record::npy::read_npy;
use nsp::run::{run, RunOptions};
use nsp::{engine, growth, Backend, Clamp, MemoryRecorder, Model, Schedule, Simulation, Stage};

fn sim_of(model: &Model) -> (nsp::Network, Simulation) {
    let net = growth::grow(model).unwrap();
    let (engine, _) = engine::select(Backend::Cpu, net.clone()).unwrap();
    (net, Simulation::new(model, engine))
}

#[test]
fn the_memory_recorder_equals_the_files_of_nsp_run() {
    let scratch_dir = scratch("files");
    let out = scratch_dir.join("files");
    run(&RunOptions {
        cycles: Some(45),
        backend: Backend::Cpu,
        out: Some(out.clone()),
        record: Some("visual,motor.output".into()),
        record_every: Some(3),
        no_frames: true,
        quiet: true,
        ..RunOptions::default()
    })
    .unwrap();
    let model = Model::load(None).unwrap();
    let (net, mut sim) = sim_of(&model);
    let items = nsp::model::parse_record_spec(&model, "visual,motor.output", "t").unwrap();
    let mut rec = MemoryRecorder::new(&items, Schedule::new(0, 3, None), &sim.world);
    assert!(sim.run_until(45, &mut [&mut rec], |_| true).unwrap());
    let cycles = read_npy::<i64>(&out.join("record/cycles.npy")).unwrap();
    assert_eq!(cycles.data, rec.cycles);
    for (item, frames) in &rec.items {
        let name = format!("{}.{}.npy", net.areas[item.area].name, item.stage);
        let disk = read_npy::<f32>(&out.join("record").join(&name)).unwrap();
        let same = disk
            .data
            .iter()
            .zip(frames)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same && disk.data.len() == frames.len(), "{name}");
    }
    let angles = read_npy::<f32>(&out.join("record/arm.angles.npy")).unwrap();
    assert_eq!(Some(&angles.data), rec.angles.as_ref());
    // The comparison can fail: another seed's recording differs.
    let mut other_model = model.clone();
    other_model.seed += 1;
    let (_, mut other) = sim_of(&other_model);
    let mut rec2 = MemoryRecorder::new(&items, Schedule::new(0, 3, None), &other.world);
    other.run_until(45, &mut [&mut rec2], |_| true).unwrap();
    assert_ne!(rec2.items[0].1, rec.items[0].1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_until_stops_when_told_and_goes_on_from_there() {
    let model = Model::load(None).unwrap();
    let (_, mut a) = sim_of(&model);
    let (_, mut b) = sim_of(&model);
    let mut seen = Vec::new();
    let reached = a
        .run_until::<nsp::EngineError>(100, &mut [], |c| {
            seen.push(c);
            c < 40
        })
        .unwrap();
    assert!(
        !reached && a.cycle >= 40 && a.cycle < 100,
        "stopped at {}",
        a.cycle
    );
    assert!(a
        .run_until::<nsp::EngineError>(100, &mut [], |_| true)
        .unwrap());
    b.run_until::<nsp::EngineError>(100, &mut [], |_| true)
        .unwrap();
    assert_eq!(a.engine.state().unwrap(), b.engine.state().unwrap());
}

#[test]
fn a_clamp_holds_outputs_and_feeds_the_links() {
    let model = Model::load(None).unwrap();
    let (net, mut free) = sim_of(&model);
    let (_, mut held) = sim_of(&model);
    let visual = net.area_index("visual").unwrap();
    let w = net.areas[visual].width;
    let nodes: Vec<usize> = (0..3)
        .flat_map(|y| (0..3).map(move |x| y * w + x))
        .collect();
    held.clamps
        .push(Clamp::new(&net, "visual", nodes.clone(), 0.875).unwrap());
    let items =
        nsp::model::parse_record_spec(&model, "visual.output,motor.net_input", "t").unwrap();
    let mut rf = MemoryRecorder::new(&items, Schedule::new(0, 1, None), &free.world);
    let mut rh = MemoryRecorder::new(&items, Schedule::new(0, 1, None), &held.world);
    free.run_until(30, &mut [&mut rf], |_| true).unwrap();
    held.run_until(30, &mut [&mut rh], |_| true).unwrap();
    let n = net.areas[visual].nodes();
    for (f, frame) in rh.items[0].1.chunks(n).enumerate() {
        for &i in &nodes {
            assert_eq!(frame[i], 0.875, "frame {f} node {i}");
        }
    }
    // The motor area, fed by the visual one, sees the difference.
    assert_ne!(rf.items[1].1, rh.items[1].1, "the clamp reached no link");
    // Checked on construction.
    assert!(Clamp::new(&net, "visul", vec![0], 1.0).is_err());
    assert!(Clamp::new(&net, "visual", vec![n], 1.0).is_err());
    assert!(Clamp::new(&net, "visual", vec![0], f32::NAN).is_err());
}

#[test]
fn batched_stage_reads_equal_single_reads_on_every_engine() {
    let model = Model::load(None).unwrap();
    let net = growth::grow(&model).unwrap();
    let items: Vec<(usize, Stage)> = (0..net.areas.len())
        .flat_map(|a| Stage::ALL.iter().map(move |&s| (a, s)))
        .collect();
    let mut engines: Vec<Box<dyn nsp::Engine>> =
        vec![engine::select(Backend::Cpu, net.clone()).unwrap().0];
    if let Some(g) = common::gpu_or_skip(net.clone(), Default::default()) {
        engines.push(Box::new(g));
    }
    for e in engines {
        let mut sim = Simulation::new(&model, e);
        sim.run_until::<nsp::EngineError>(25, &mut [], |_| true)
            .unwrap();
        let batch = sim.engine.read_stages(&items).unwrap();
        for (&(a, s), got) in items.iter().zip(&batch) {
            assert_eq!(
                got,
                &sim.engine.read_stage(a, s).unwrap(),
                "{} area {a} {s}",
                sim.engine.kind()
            );
        }
        // Twice, through the reused staging buffer, and a smaller read after.
        assert_eq!(sim.engine.read_stages(&items).unwrap(), batch);
        assert_eq!(
            sim.engine.read_stages(&items[..2]).unwrap(),
            batch[..2].to_vec()
        );
    }
}

#[test]
fn the_manifest_reads_back_typed() {
    let scratch_dir = scratch("manifest");
    let out = scratch_dir.join("manifest");
    run(&RunOptions {
        cycles: Some(12),
        backend: Backend::Cpu,
        out: Some(out.clone()),
        record: Some("visual.output".into()),
        no_frames: true,
        quiet: true,
        ..RunOptions::default()
    })
    .unwrap();
    let m = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(m.status, Status::Completed);
    assert_eq!((m.start_cycle, m.cycles, m.recorded.frames), (0, 12, 12));
    assert_eq!(m.recorded.items, vec!["visual.output".to_string()]);
    assert_eq!(m.model.name, "neurobot2");
    assert!(!m.interrupted && m.error.is_none());
    // Short floats: 0.1f32 is written as 0.1.
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(
        !text.contains("0.10000000149"),
        "widened f32 in the manifest"
    );
    // Not a manifest: refused with the file's name.
    std::fs::write(out.join("bad.json"), "{\"status\": 3}").unwrap();
    let e = Manifest::read(&out.join("bad.json")).unwrap_err();
    assert!(e.to_string().contains("bad.json"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn one_network_topology_is_shared_not_copied() {
    let model = Model::load(None).unwrap();
    let net = growth::grow(&model).unwrap();
    let copy = net.clone();
    let bare = net.without_weights();
    for ((a, b), c) in net.classes.iter().zip(&copy.classes).zip(&bare.classes) {
        assert!(
            std::sync::Arc::ptr_eq(&a.csr.row_ptr, &b.csr.row_ptr),
            "{}",
            a.name
        );
        assert!(
            std::sync::Arc::ptr_eq(&a.csr.col_idx, &c.csr.col_idx),
            "{}",
            a.name
        );
        assert!(c.csr.weights.is_empty() && c.csr.nnz() == a.csr.nnz());
    }
    assert_eq!(bare.memory_estimate(), net.memory_estimate());
    // A weight-less network still writes and names everything a run needs.
    let (mut engine, _) = engine::select(Backend::Cpu, net).unwrap();
    let scratch_dir = scratch("bare");
    let dir = scratch_dir.join("bare");
    nsp::run::write_weights(&dir, &bare, engine.as_mut()).unwrap();
    let w = nsp::record::npz::read_csr_npz(&dir.join("r2vc.exc.npz")).unwrap();
    assert_eq!(w.nnz(), bare.classes[0].csr.nnz());
    let _ = std::fs::remove_dir_all(&dir);
}
