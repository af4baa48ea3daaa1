//! Checkpoints and crash safety: a run of 2N cycles and a run of N cycles
//! resumed for N more give bit-identical recordings and weights on the CPU
//! engine; a run killed at any moment leaves loadable files.

mod common;

use common::cli::scratch;

use nsp::engine::Backend;
use nsp::record::npy::read_npy;
use nsp::record::npz::read_csr_npz;
use nsp::run::{run, RunOptions};
use std::path::Path;

fn opts(out: &Path, cycles: u64) -> RunOptions {
    RunOptions {
        cycles: Some(cycles),
        backend: Backend::Cpu,
        out: Some(out.to_path_buf()),
        record: Some("all".into()),
        no_frames: true,
        quiet: true,
        ..RunOptions::default()
    }
}

/// A small model with every kind of state: learning, noise, refractoriness,
/// a moving object and the arm.
const MODEL: &str = r#"{
  "name": "ck", "seed": 5,
  "neuron": {"decay": 0.5, "depression_growth": 0.5, "depression_decay": 0.5,
             "depression_threshold": 0.3, "refractory_cycles": 3, "noise": {"sd": 0.05}},
  "areas": [
    {"name": "retina", "size": [8, 8], "kind": "input"},
    {"name": "visual", "size": [8, 8], "calibration": {"excitatory": 2.0, "inhibitory": 4.0}},
    {"name": "sender", "size": [6, 1], "kind": "sender"},
    {"name": "osc", "size": [6, 1], "kind": "input"}
  ],
  "links": [
    {"name": "r2v", "from": "retina", "to": "visual",
     "connectivity": {"type": "gaussian", "range": 3, "sigma": 1.5},
     "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}, "learn": {"schedule": {"every": 2}}}]},
    {"name": "v2v", "from": "visual", "to": "visual",
     "connectivity": {"type": "lateral_inhibition", "range": 3, "sigma_e": 0.9, "sigma_i": 1.8},
     "classes": [{"name": "exc", "sign": "excitatory"}, {"name": "inh", "sign": "inhibitory"}]},
    {"name": "o2s", "from": "osc", "to": "sender", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "exc"}]}
  ],
  "world": {"arm": {"sender": "sender", "gain": 0.3}, "eye": {"retina": "retina"},
            "oscillators": [{"area": "osc", "period": 40}],
            "objects": [{"center": [2.5, 2.5], "radius": 0.4, "velocity": [-0.02, 0.01]}]}
}"#;

#[test]
fn a_resumed_run_continues_bit_for_bit() {
    let scratch_dir = scratch("resume");
    let dir = scratch_dir.join("resume");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("model.json");
    std::fs::write(&model, MODEL).unwrap();
    let n = 30;
    let full = dir.join("full");
    run(&RunOptions {
        model: Some(model.clone()),
        ..opts(&full, 2 * n)
    })
    .unwrap();
    let half = dir.join("half");
    run(&RunOptions {
        model: Some(model.clone()),
        checkpoint_every: Some(n),
        ..opts(&half, n)
    })
    .unwrap();
    let ck = half.join(format!("checkpoints/cycle_{n:06}"));
    assert!(ck.join("checkpoint.json").exists());
    let resumed = dir.join("resumed");
    run(&RunOptions {
        resume: Some(ck.clone()),
        ..opts(&resumed, n)
    })
    .unwrap();

    let cycles = read_npy::<i64>(&resumed.join("record/cycles.npy")).unwrap();
    assert_eq!(cycles.data, (n as i64..2 * n as i64).collect::<Vec<_>>());
    let mut compared = 0;
    for entry in std::fs::read_dir(full.join("record")).unwrap() {
        let name = entry.unwrap().file_name();
        let name = name.to_string_lossy();
        if name == "cycles.npy" {
            continue;
        }
        let a = read_npy::<f32>(&full.join("record").join(&*name)).unwrap();
        let b = read_npy::<f32>(&resumed.join("record").join(&*name)).unwrap();
        let frame: usize = a.shape[1..].iter().product();
        let tail = &a.data[n as usize * frame..];
        assert_eq!(tail.len(), b.data.len(), "{name}");
        let same = tail
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "{name} differs after resuming");
        compared += 1;
    }
    assert!(compared >= 20, "compared only {compared} recordings");
    for entry in std::fs::read_dir(full.join("links/final")).unwrap() {
        let name = entry.unwrap().file_name();
        let a = read_csr_npz(&full.join("links/final").join(&name)).unwrap();
        let b = read_csr_npz(&resumed.join("links/final").join(&name)).unwrap();
        assert_eq!(a, b, "{name:?}");
    }
    // The comparison can fail: the first half of the full run is not the
    // resumed second half.
    let a = read_npy::<f32>(&full.join("record/visual.activation.npy")).unwrap();
    let b = read_npy::<f32>(&resumed.join("record/visual.activation.npy")).unwrap();
    assert!(a.data[..b.data.len()]
        .iter()
        .zip(&b.data)
        .any(|(x, y)| x.to_bits() != y.to_bits()));
    // An unknown checkpoint version is refused as bad input.
    let other = dir.join("other");
    let mut text = std::fs::read_to_string(ck.join("checkpoint.json")).unwrap();
    text = text.replacen("\"version\": 1", "\"version\": 99", 1);
    let bad = dir.join("badck");
    copy_dir(&ck, &bad);
    std::fs::write(bad.join("checkpoint.json"), text).unwrap();
    let e = run(&RunOptions {
        resume: Some(bad),
        ..opts(&other, n)
    })
    .unwrap_err();
    assert!(e.to_string().contains("version"), "{e}");
    assert!(e.is_input());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_of_another_model_is_refused() {
    let scratch_dir = scratch("other");
    let dir = scratch_dir.join("other");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("model.json");
    std::fs::write(&model, MODEL).unwrap();
    let a = dir.join("a");
    run(&RunOptions {
        model: Some(model.clone()),
        checkpoint_every: Some(5),
        ..opts(&a, 5)
    })
    .unwrap();
    let ck = a.join("checkpoints/cycle_000005");
    // Swap in the links of another seed: the structure no longer matches.
    let b = dir.join("b");
    let mut other = RunOptions {
        model: Some(model.clone()),
        checkpoint_every: Some(5),
        ..opts(&b, 5)
    };
    other.seed = Some(6);
    run(&other).unwrap();
    let mixed = dir.join("mixed");
    copy_dir(&ck, &mixed);
    for f in std::fs::read_dir(b.join("checkpoints/cycle_000005/links")).unwrap() {
        let f = f.unwrap();
        std::fs::copy(f.path(), mixed.join("links").join(f.file_name())).unwrap();
    }
    let e = run(&RunOptions {
        resume: Some(mixed),
        ..opts(&dir.join("c"), 5)
    });
    let msg = e.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        msg.contains("another model") || msg.contains("links"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &p);
        } else {
            std::fs::copy(e.path(), &p).unwrap();
        }
    }
}

#[test]
fn a_killed_run_leaves_only_whole_files() {
    let scratch_dir = scratch("kill");
    let dir = scratch_dir.join("kill");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("model.json");
    std::fs::write(&model, MODEL).unwrap();
    let bin = env!("CARGO_BIN_EXE_nsp");
    let mut checked_files = 0;
    for (i, delay_ms) in [150u64, 400, 700, 1100, 1600, 2300].iter().enumerate() {
        let out = dir.join(format!("run{i}"));
        let mut child = std::process::Command::new(bin)
            .args([
                "run",
                model.to_str().unwrap(),
                "--backend",
                "cpu",
                "--record",
                "all",
                "-q",
            ])
            .args([
                "--cycles",
                "100000000",
                "--checkpoint-every",
                "200",
                "--out",
                out.to_str().unwrap(),
            ])
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(*delay_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let rec = out.join("record");
        if rec.exists() {
            for f in std::fs::read_dir(&rec).unwrap() {
                let p = f.unwrap().path();
                let shape = nsp::record::npy::read_shape(&p).unwrap();
                if p.file_name().unwrap() == "cycles.npy" {
                    let c = read_npy::<i64>(&p).unwrap();
                    assert_eq!(c.data.len(), shape[0]);
                } else {
                    let a = read_npy::<f32>(&p).unwrap();
                    assert_eq!(a.data.len(), shape.iter().product::<usize>(), "{p:?}");
                }
                checked_files += 1;
            }
        }
        if let Ok(cks) = std::fs::read_dir(out.join("checkpoints")) {
            for c in cks {
                let p = c.unwrap().path();
                if p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("cycle_")
                {
                    nsp::record::checkpoint::read(&p).expect("a complete checkpoint loads");
                }
            }
        }
    }
    assert!(checked_files > 0, "no run got far enough to record");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The GPU engine resumes within the equivalence tolerance of an
/// uninterrupted GPU run (skipped without an adapter unless
/// `NSP_REQUIRE_GPU=1`).
#[test]
fn a_resumed_gpu_run_agrees_with_the_uninterrupted_one() {
    if let Err(nsp::engine::EngineError::NoAdapter(m)) = nsp::engine::gpu::request_adapter() {
        if std::env::var("NSP_REQUIRE_GPU").as_deref() != Ok("1") {
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED GPU test (no GPU adapter; NSP_REQUIRE_GPU=1 makes this a failure): {m}"
            );
            return;
        }
        panic!("NSP_REQUIRE_GPU=1 but no adapter: {m}");
    }
    let scratch_dir = scratch("gpu");
    let dir = scratch_dir.join("gpu");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("model.json");
    std::fs::write(&model, MODEL).unwrap();
    let n = 20;
    let gpu = |o: RunOptions| RunOptions {
        backend: Backend::Gpu,
        ..o
    };
    let full = dir.join("full");
    run(&gpu(RunOptions {
        model: Some(model.clone()),
        ..opts(&full, 2 * n)
    }))
    .unwrap();
    let half = dir.join("half");
    run(&gpu(RunOptions {
        model: Some(model.clone()),
        checkpoint_every: Some(n),
        ..opts(&half, n)
    }))
    .unwrap();
    let resumed = dir.join("resumed");
    let ck = half.join(format!("checkpoints/cycle_{n:06}"));
    run(&gpu(RunOptions {
        resume: Some(ck),
        ..opts(&resumed, n)
    }))
    .unwrap();
    for stage in ["activation", "output", "average", "net_input"] {
        let name = format!("visual.{stage}.npy");
        let a = read_npy::<f32>(&full.join("record").join(&name)).unwrap();
        let b = read_npy::<f32>(&resumed.join("record").join(&name)).unwrap();
        let tail = &a.data[a.data.len() - b.data.len()..];
        for (x, y) in tail.iter().zip(&b.data) {
            assert!((x - y).abs() <= 1e-5 + 1e-4 * x.abs(), "{name}: {x} vs {y}");
        }
    }
    let a = read_csr_npz(&full.join("links/final/r2v.exc.npz")).unwrap();
    let b = read_csr_npz(&resumed.join("links/final/r2v.exc.npz")).unwrap();
    for (x, y) in a.data.iter().zip(&b.data) {
        assert!((x - y).abs() <= 1e-5 + 1e-4 * x.abs(), "weights {x} vs {y}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
