//! `nsp sweep`: rows equal single `nsp run`s of their points, shards
//! merged equal one process, a killed shard resumes, merge refuses missing
//! and duplicated runs, Slurm's variables pick the shard, bad specs exit 2
//! with the JSON path.

mod common;

use common::cli::scratch;
use nsp::sweep::measures::Accum;
use nsp::sweep::spec::Stat;
use nsp::Model;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn nsp(args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    nsp_in(Path::new("."), args, env)
}

/// `nsp` run in the working directory `cwd`.
fn nsp_in(cwd: &Path, args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let mut cmd = assert_cmd::Command::cargo_bin("nsp").unwrap();
    cmd.current_dir(cwd)
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A small sweep over two parameters and two seeds.
fn spec(dir: &Path, cycles: u64, seeds: &[u64]) -> PathBuf {
    let spec = serde_json::json!({
        "model": null,
        "mode": "grid",
        "parameters": {
            "areas.visual.calibration.excitatory": [1.5, 2.5],
            "neuron.decay": {"from": 0.4, "to": 0.5, "steps": 2}
        },
        "seeds": seeds,
        "cycles": cycles,
        "measures": [
            {"name": "visual_mean", "area": "visual", "stage": "output", "stat": "mean", "from": 10},
            {"name": "motor_std", "area": "motor", "stage": "activation", "stat": "std", "from": 0},
            {"name": "visual_max", "area": "visual", "stage": "output", "stat": "max", "from": 5},
            {"name": "motor_min", "area": "motor", "stage": "output", "stat": "min", "from": 3}
        ],
        "record": null
    });
    let p = dir.join("spec.json");
    std::fs::write(&p, spec.to_string()).unwrap();
    p
}

/// Writes `spec` to `dir/spec.json` and sweeps it on the CPU into
/// `dir/sweep`, asserting exit 0; returns the output folder.
fn run_spec(dir: &Path, spec: &serde_json::Value) -> PathBuf {
    let p = dir.join("spec.json");
    std::fs::write(&p, spec.to_string()).unwrap();
    let out = dir.join("sweep");
    let args = [
        "sweep",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ];
    let (code, err) = nsp(&args, &[]);
    assert_eq!(code, 0, "{err}");
    out
}

/// A results.csv as records, without the `seconds` column (timing).
fn table(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    nsp::sweep::table::parse_csv(&text)
        .into_iter()
        .map(|mut r| {
            r.pop();
            r
        })
        .collect()
}

/// A measure from a recording: the frames from cycle `from` on.
fn from_recording(rec: &Path, item: &str, from: i64, stat: Stat) -> f64 {
    let cycles = nsp::record::npy::read_npy::<i64>(&rec.join("cycles.npy"))
        .unwrap()
        .data;
    let a = nsp::record::npy::read_npy::<f32>(&rec.join(format!("{item}.npy"))).unwrap();
    let n: usize = a.shape[1..].iter().product();
    let mut acc = Accum::default();
    for (k, &c) in cycles.iter().enumerate() {
        if c >= from {
            acc.add(&a.data[k * n..(k + 1) * n]);
        }
    }
    acc.value(stat)
}

#[test]
fn each_row_equals_its_single_nsp_run() {
    let dir = scratch("sweep-single");
    let spec = spec(&dir, 60, &[3, 8]);
    let out = dir.join("sweep");
    let (code, err) = nsp(
        &[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let rows = table(&out);
    assert_eq!(
        rows[0][..7],
        [
            "areas.visual.calibration.excitatory",
            "neuron.decay",
            "seed",
            "visual_mean",
            "motor_std",
            "visual_max",
            "motor_min"
        ]
    );
    assert_eq!(rows.len(), 1 + 8);
    let base = Model::load(None).unwrap();
    let mut distinct = std::collections::HashSet::new();
    for (k, r) in rows[1..].iter().enumerate() {
        assert_eq!(r[7], "ok");
        distinct.insert(r[3].clone());
        // The point as a model file, run alone on the CPU engine.
        let m = base
            .with_path(
                "areas.visual.calibration.excitatory",
                serde_json::from_str(&r[0]).unwrap(),
            )
            .unwrap()
            .with_path("neuron.decay", serde_json::from_str(&r[1]).unwrap())
            .unwrap();
        let mfile = dir.join(format!("m{k}.json"));
        std::fs::write(&mfile, serde_json::to_string(&m).unwrap()).unwrap();
        let run = dir.join(format!("run{k}"));
        let (code, err) = nsp(
            &[
                "run",
                mfile.to_str().unwrap(),
                "--backend",
                "cpu",
                "--seed",
                &r[2],
                "--cycles",
                "60",
                "--record",
                "visual.output,motor.activation,motor.output",
                "--record-every",
                "1",
                "--no-frames",
                "-q",
                "--out",
                run.to_str().unwrap(),
            ],
            &[],
        );
        assert_eq!(code, 0, "{err}");
        let rec = run.join("record");
        let want = [
            from_recording(&rec, "visual.output", 10, Stat::Mean),
            from_recording(&rec, "motor.activation", 0, Stat::Std),
            from_recording(&rec, "visual.output", 5, Stat::Max),
            from_recording(&rec, "motor.output", 3, Stat::Min),
        ];
        for (j, w) in want.iter().enumerate() {
            let got: f64 = r[3 + j].parse().unwrap();
            assert_eq!(
                got.to_bits(),
                w.to_bits(),
                "row {k} measure {j}: sweep {got} vs nsp run {w}"
            );
        }
        // The comparison catches a wrong window (one cycle off).
        let wrong = from_recording(&rec, "visual.output", 11, Stat::Mean);
        assert_ne!(wrong.to_bits(), want[0].to_bits());
    }
    // The parameters matter: not every row is the same run.
    assert!(distinct.len() > 1, "{distinct:?}");
    // Each run's manifest is there and loads as its model.
    let manifest = out.join("runs/000005/manifest.json");
    let m = Model::load(Some(&manifest)).unwrap();
    assert_eq!(m.seed, 8);
    // results.parquet holds the same rows.
    let file = std::fs::File::open(out.join("results.parquet")).unwrap();
    use parquet::file::reader::FileReader;
    let reader = parquet::file::reader::SerializedFileReader::new(file).unwrap();
    assert_eq!(reader.metadata().file_metadata().num_rows(), 8);
    let names: Vec<String> = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    assert_eq!(
        names[..3],
        [
            "areas.visual.calibration.excitatory",
            "neuron.decay",
            "seed"
        ]
    );
    assert!(out.join("figure_visual_mean.png").is_file());
}

/// The number of 4-connected regions above half the sheet's maximum,
/// by a breadth-first fill written here (not nsp's).
fn regions_above_half_max(v: &[f32], w: usize, h: usize) -> usize {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if max <= 0.0 {
        return 0;
    }
    let on: Vec<bool> = v.iter().map(|&x| x > 0.5 * max).collect();
    let mut seen = vec![false; v.len()];
    let mut count = 0;
    for start in 0..v.len() {
        if !on[start] || seen[start] {
            continue;
        }
        count += 1;
        let mut queue = std::collections::VecDeque::from([start]);
        seen[start] = true;
        while let Some(i) = queue.pop_front() {
            let (x, y) = (i % w, i / w);
            let mut near = Vec::new();
            if x > 0 {
                near.push(i - 1)
            }
            if x + 1 < w {
                near.push(i + 1)
            }
            if y > 0 {
                near.push(i - w)
            }
            if y + 1 < h {
                near.push(i + w)
            }
            for j in near {
                if on[j] && !seen[j] {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
    }
    count
}

#[test]
fn built_in_measures_equal_their_recorded_definitions() {
    let dir = scratch("sweep-measures");
    let spec = serde_json::json!({
        "parameters": {"areas.visual.calibration.excitatory": [2.0]},
        "seeds": [5],
        "cycles": 80,
        "measures": [
            {"name": "visual_active", "area": "visual", "stat": "fraction_above", "threshold": 0.2, "from": 10},
            {"name": "motor_quiet", "area": "motor", "stat": "fraction_below", "threshold": 0.05},
            {"name": "visual_bubbles", "area": "visual", "stat": "bubbles", "from": 20},
            {"name": "r2vc_high", "class": "r2vc.exc", "stat": "fraction_above", "threshold": 0.6},
            {"name": "r2vc_mean", "class": "r2vc.exc", "stat": "mean"},
            {"name": "joint0", "joint": 0, "stat": "coverage", "from": 5}
        ]
    });
    let out = run_spec(&dir, &spec);
    let rows = table(&out);
    let col = |name: &str| -> f64 {
        let k = rows[0].iter().position(|c| c == name).unwrap();
        rows[1][k].parse().unwrap()
    };
    // The same point as one `nsp run`, recorded every cycle.
    let m = Model::load(None)
        .unwrap()
        .with_path(
            "areas.visual.calibration.excitatory",
            serde_json::json!(2.0),
        )
        .unwrap();
    let mfile = dir.join("m.json");
    std::fs::write(&mfile, serde_json::to_string(&m).unwrap()).unwrap();
    let run = dir.join("run");
    let (code, err) = nsp(
        &[
            "run",
            mfile.to_str().unwrap(),
            "--backend",
            "cpu",
            "--seed",
            "5",
            "--cycles",
            "80",
            "--record",
            "visual.output,motor.output",
            "--record-every",
            "1",
            "--no-frames",
            "-q",
            "--out",
            run.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let rec = run.join("record");
    let frames =
        |item: &str| nsp::record::npy::read_npy::<f32>(&rec.join(format!("{item}.npy"))).unwrap();
    let fraction = |item: &str, from: usize, keep: &dyn Fn(f32) -> bool| {
        let a = frames(item);
        let n: usize = a.shape[1..].iter().product();
        let window = &a.data[from * n..];
        window.iter().filter(|&&x| keep(x)).count() as f64 / window.len() as f64
    };
    let visual = fraction("visual.output", 10, &|x| x > 0.2);
    let motor = fraction("motor.output", 0, &|x| x < 0.05);
    assert_eq!(col("visual_active"), visual);
    assert_eq!(col("motor_quiet"), motor);
    // A wrong threshold gives a different fraction (the check can fail).
    assert_ne!(fraction("visual.output", 10, &|x| x > 0.25), visual);
    assert!(
        visual > 0.0 && visual < 1.0,
        "a fraction that tells something: {visual}"
    );

    let a = frames("visual.output");
    let (w, h) = (a.shape[2], a.shape[1]);
    let counts: Vec<f64> = (20..80)
        .map(|t| regions_above_half_max(&a.data[t * w * h..(t + 1) * w * h], w, h) as f64)
        .collect();
    let bubbles = counts.iter().sum::<f64>() / counts.len() as f64;
    assert_eq!(col("visual_bubbles"), bubbles);
    assert!(bubbles >= 1.0, "{bubbles}");

    let weights = nsp::record::npz::read_csr_npz(&run.join("links/final/r2vc.exc.npz")).unwrap();
    let data: Vec<f64> = weights.data.iter().map(|&x| x as f64).collect();
    let high = data.iter().filter(|&&x| x > 0.6).count() as f64 / data.len() as f64;
    assert_eq!(col("r2vc_high"), high);
    let mean = data.iter().sum::<f64>() / data.len() as f64;
    assert!(
        (col("r2vc_mean") - mean).abs() < 1e-9,
        "{} vs {mean}",
        col("r2vc_mean")
    );
    // The weights learned: the initial ones give another fraction.
    let initial = nsp::record::npz::read_csr_npz(&run.join("links/initial/r2vc.exc.npz")).unwrap();
    let high0 =
        initial.data.iter().filter(|&&x| x > 0.6).count() as f64 / initial.data.len() as f64;
    assert_ne!(high0, high);

    let angles = frames("arm.angles");
    let joints = angles.shape[1];
    let seen: Vec<f32> = (5..80).map(|t| angles.data[t * joints]).collect();
    let [lo, hi] = m.world.arm.as_ref().unwrap().limits[0];
    let (min, max) = seen
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let coverage = (((max - min) / (hi - lo)) as f64).clamp(0.0, 1.0);
    assert_eq!(col("joint0"), coverage);
    assert!(coverage > 0.0, "the arm moved");

    // Measures that cannot be computed are refused with their path.
    let bad = [
        (
            r#"{"name": "m", "area": "visual", "class": "r2vc.exc", "stat": "mean"}"#,
            "measures[0]",
        ),
        (
            r#"{"name": "m", "area": "visual", "stat": "fraction_above"}"#,
            "measures[0].threshold",
        ),
        (
            r#"{"name": "m", "class": "r2vc.nope", "stat": "mean"}"#,
            "measures[0].class",
        ),
        (
            r#"{"name": "m", "class": "r2vc.exc", "stat": "mean", "from": 3}"#,
            "measures[0].from",
        ),
        (
            r#"{"name": "m", "joint": 9, "stat": "coverage"}"#,
            "measures[0].joint",
        ),
        (
            r#"{"name": "m", "joint": 0, "stat": "mean"}"#,
            "measures[0].stat",
        ),
        (
            r#"{"name": "m", "area": "visual", "stat": "coverage"}"#,
            "measures[0].stat",
        ),
    ];
    for (k, (measure, path)) in bad.iter().enumerate() {
        let text = format!(
            r#"{{"parameters": {{"neuron.decay": [0.1]}}, "cycles": 5, "measures": [{measure}]}}"#
        );
        let p = dir.join(format!("bad{k}.json"));
        std::fs::write(&p, text).unwrap();
        let o = dir.join(format!("bad{k}"));
        let (code, err) = nsp(
            &[
                "sweep",
                p.to_str().unwrap(),
                "--out",
                o.to_str().unwrap(),
                "--backend",
                "cpu",
            ],
            &[],
        );
        assert_eq!(code, 2, "{measure}: {err}");
        assert!(err.contains(path), "{measure}: {err}");
    }
}

/// A swept area size is measured at each run's own size: the bubble count
/// of a 10x10 or a 20x14 visual cortex (the base model's is 16x16) equals
/// the count over that run's recorded frames (a run smaller than the base
/// panicked; a larger one was counted on its first 256 nodes).
#[test]
fn a_swept_area_size_is_measured_at_each_runs_size() {
    let dir = scratch("sweep-sizes");
    let spec = serde_json::json!({
        "parameters": {"areas.visual.size": [[10, 10], [20, 14]]},
        "seeds": [3],
        "cycles": 60,
        "measures": [{"name": "b", "area": "visual", "stat": "bubbles", "from": 20}],
        "record": "visual.output"
    });
    let out = run_spec(&dir, &spec);
    let rows = table(&out);
    let k = rows[0].iter().position(|c| c == "b").unwrap();
    for (run, row) in rows[1..].iter().enumerate() {
        let rec = out.join(format!("runs/{run:06}/record/visual.output.npy"));
        let a = nsp::record::npy::read_npy::<f32>(&rec).unwrap();
        let (h, w) = (a.shape[1], a.shape[2]);
        assert_ne!((w, h), (16, 16));
        let counts: Vec<f64> = (20..60)
            .map(|t| regions_above_half_max(&a.data[t * w * h..(t + 1) * w * h], w, h) as f64)
            .collect();
        let expected = counts.iter().sum::<f64>() / counts.len() as f64;
        assert_eq!(
            row[k].parse::<f64>().unwrap(),
            expected,
            "run {run} ({w}x{h})"
        );
    }
}

#[test]
fn shards_merge_to_one_process_and_a_killed_shard_resumes() {
    let dir = scratch("sweep-shards");
    let spec = spec(&dir, 3000, &[1, 2, 3]);
    let s = spec.to_str().unwrap();
    let one = dir.join("one");
    assert_eq!(
        nsp(
            &[
                "sweep",
                s,
                "--out",
                one.to_str().unwrap(),
                "--backend",
                "cpu",
                "-q"
            ],
            &[]
        )
        .0,
        0
    );
    let want = table(&one);
    assert_eq!(want.len(), 1 + 12);
    let shard = |i: usize| dir.join(format!("shard_{i}"));
    // Shard 0 by flag, shard 1 from Slurm's variables.
    assert_eq!(
        nsp(
            &[
                "sweep",
                s,
                "--out",
                shard(0).to_str().unwrap(),
                "--backend",
                "cpu",
                "--shard",
                "0/3"
            ],
            &[]
        )
        .0,
        0
    );
    let (code, err) = nsp(
        &[
            "sweep",
            s,
            "--out",
            shard(1).to_str().unwrap(),
            "--backend",
            "cpu",
        ],
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("shard 1/3"), "{err}");
    assert_eq!(table(&shard(1)).len(), 1 + 4);
    // Shard 2 is killed part-way, one run at a time, then rerun.
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args([
            "sweep",
            s,
            "--out",
            shard(2).to_str().unwrap(),
            "--backend",
            "cpu",
            "--shard",
            "2/3",
            "-q",
        ])
        .env("RAYON_NUM_THREADS", "1")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let csv = shard(2).join("results.csv");
    let rows_now =
        || std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count().saturating_sub(1));
    while rows_now() == 0 && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = rows_now();
    assert!(partial >= 1, "no row within 60 s");
    // Merging now is refused: runs are missing.
    let merged = dir.join("merged");
    let dirs = [shard(0), shard(1), shard(2)].map(|p| p.to_str().unwrap().to_string());
    let (code, err) = nsp(
        &[
            "sweep",
            "merge",
            &dirs[0],
            &dirs[1],
            &dirs[2],
            "--out",
            merged.to_str().unwrap(),
        ],
        &[],
    );
    assert!(partial < 4, "the shard finished before the kill");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing"), "{err}");
    let (code, err) = nsp(
        &[
            "sweep",
            s,
            "--out",
            &dirs[2],
            "--backend",
            "cpu",
            "--shard",
            "2/3",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains(&format!("({partial} from an earlier run)")),
        "{err}"
    );
    let (code, err) = nsp(
        &[
            "sweep",
            "merge",
            &dirs[0],
            &dirs[1],
            &dirs[2],
            "--out",
            merged.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(table(&merged), want);
    // A duplicated shard is refused, and so is a wrong table.
    let (code, err) = nsp(
        &[
            "sweep",
            "merge",
            &dirs[0],
            &dirs[0],
            &dirs[1],
            &dirs[2],
            "--out",
            dir.join("dup").to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("in both"), "{err}");
    let mut other = table(&one);
    other[1][3] = "0.123".into();
    assert_ne!(other, want);
}

#[test]
fn bad_specs_exit_2_with_their_path() {
    let dir = scratch("sweep-bad");
    let cases = [
        (
            r#"{"parameters": {"areas.nowhere.size": [3]}, "cycles": 5}"#,
            "parameters.areas.nowhere.size",
        ),
        (r#"{"parameters": {}, "cycles": 5, "colour": 1}"#, "colour"),
        // The seed is swept by `seeds`: as a parameter it made two `seed`
        // columns, and the rows never resumed or merged.
        (
            r#"{"parameters": {"seed": [1, 2]}, "cycles": 5}"#,
            "parameters.seed",
        ),
        (
            r#"{"parameters": {"neuron.decay": [0.1, 0.1]}, "cycles": 5}"#,
            "parameters.neuron.decay",
        ),
        (
            r#"{"parameters": {"neuron.decay": [0.1]}, "cycles": 5, "measures": [{"name": "m", "area": "nowhere", "stat": "mean"}]}"#,
            "measures[0].area",
        ),
        (
            r#"{"parameters": {"neuron.decay": {"uniform": [0, 1]}}, "cycles": 5}"#,
            "uniform",
        ),
        (
            r#"{"parameters": {"neuron.decay": ["fast"]}, "cycles": 5}"#,
            "parameters.neuron.decay",
        ),
        // More runs than a sweep may have: refused before any allocation.
        (
            r#"{"parameters": {"neuron.decay": {"from": 0.1, "to": 0.5, "steps": 18446744073709551615}}, "cycles": 3}"#,
            "parameters.neuron.decay.steps",
        ),
        (
            r#"{"parameters": {"neuron.decay": {"from": 0.1, "to": 0.5, "steps": 1000000000}}, "cycles": 3}"#,
            "parameters.neuron.decay.steps",
        ),
        (
            r#"{"parameters": {"neuron.decay": {"from": 0.1, "to": 0.5, "steps": 1000}, "neuron.theta_output": {"from": 0.1, "to": 0.5, "steps": 1000}, "neuron.eps_output": {"from": 0.1, "to": 0.5, "steps": 1000}}, "cycles": 3}"#,
            "parameters.neuron.theta_output.steps",
        ),
        (
            r#"{"mode": "random", "samples": 18446744073709551615, "parameters": {"neuron.decay": {"uniform": [0.1, 0.5]}}, "cycles": 3}"#,
            "samples",
        ),
        (
            r#"{"mode": "random", "samples": 1, "parameters": {"neuron.decay": {"from": 0.1, "to": 0.5, "steps": 18446744073709551615}}, "cycles": 3}"#,
            "parameters.neuron.decay.steps",
        ),
        (
            r#"{"parameters": {}, "seeds": [SEEDS], "cycles": 3}"#,
            "seeds",
        ),
        // Each value finite, but a step's product overflows.
        (
            r#"{"parameters": {"neuron.decay": {"from": 0, "to": 1e308, "steps": 3}}, "cycles": 3}"#,
            "parameters.neuron.decay",
        ),
        // A draw over a range wider than a double holds.
        (
            r#"{"mode": "random", "samples": 2, "parameters": {"neuron.decay": {"uniform": [-1e308, 1e308]}}, "cycles": 3}"#,
            "parameters.neuron.decay",
        ),
        // A value the model refuses: nothing written.
        (
            r#"{"parameters": {"neuron.decay": [2.0]}, "cycles": 3}"#,
            "parameters.neuron.decay",
        ),
    ];
    // 1,000,001 seeds, one run each.
    let seeds: Vec<String> = (0..1_000_001).map(|s| s.to_string()).collect();
    let seeds = seeds.join(",");
    for (k, (text, path)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{k}.json"));
        std::fs::write(&p, text.replace("SEEDS", &seeds)).unwrap();
        let out = dir.join(format!("out{k}"));
        let (code, err) = nsp(
            &[
                "sweep",
                p.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--backend",
                "cpu",
            ],
            &[],
        );
        assert_eq!(code, 2, "{text}: {err}");
        assert!(err.contains(path), "{text}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "{text}: a refused spec wrote {out:?}");
    }
    // A folder that is not nsp's is left alone.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let good = spec(&dir, 20, &[1]);
    let (code, err) = nsp(
        &[
            "sweep",
            good.to_str().unwrap(),
            "--out",
            mine.to_str().unwrap(),
            "--backend",
            "cpu",
            "--force",
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "keep"
    );
}

#[test]
fn slurm_script_runs_shards_from_the_array_variables() {
    let dir = scratch("sweep-slurm");
    let spec = spec(&dir, 20, &[1]);
    let out = dir.join("out");
    let (code, err) = nsp(
        &[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--slurm",
            "--tasks",
            "3",
            "--backend",
            "cpu",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-2"), "{script}");
    assert!(script.contains("sweep merge"), "{script}");
    // Run the script's tasks as Slurm would (bash, the array variables).
    for i in 0..3 {
        let st = Command::new("bash")
            .arg(out.join("sweep.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .status()
            .unwrap();
        assert!(st.success());
    }
    let dirs: Vec<String> = (0..3)
        .map(|i| out.join(format!("shard_{i}")).to_str().unwrap().to_string())
        .collect();
    let merged = out.join("merged");
    let (code, err) = nsp(
        &[
            "sweep",
            "merge",
            &dirs[0],
            &dirs[1],
            &dirs[2],
            "--out",
            merged.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(table(&merged).len(), 1 + 4);
}

/// Whatever bytes the output folder's name holds (a newline, quotes, `$()`,
/// backticks, a byte that is not UTF-8), the Slurm script passes it to
/// nsp exactly and runs nothing else; a second `--slurm` into the folder
/// needs `--force`, and an `--out` that is a file is exit 2.
#[cfg(unix)]
#[test]
fn a_slurm_script_carries_any_folder_name_exactly() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = scratch("sweep-slurm-names");
    let spec = spec(&dir, 12, &[1]);
    let marker = dir.join("pwned");
    let name = format!(
        "o ut'\"\n touch {m}\n$(touch {m})`touch {m}`;touch {m} %j \\x41",
        m = marker.display()
    );
    let mut bytes = name.into_bytes();
    bytes.push(0xff);
    let out = dir.join(OsStr::from_bytes(&bytes));
    let run = |force: bool| {
        let mut cmd = assert_cmd::Command::cargo_bin("nsp").unwrap();
        cmd.arg("sweep").arg(&spec).arg("--out").arg(&out);
        cmd.args(["--slurm", "--tasks", "1", "--backend", "cpu"]);
        if force {
            cmd.arg("--force");
        }
        cmd.output().unwrap()
    };
    let first = run(false);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let script = out.join("sweep.sbatch");
    let syntax = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .status()
        .unwrap();
    assert!(syntax.success());
    let st = Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("SLURM_ARRAY_TASK_COUNT", "1")
        .status()
        .unwrap();
    assert!(st.success());
    assert!(
        !marker.exists(),
        "the script ran a command from the folder's name"
    );
    assert!(
        out.join("shard_0/results.csv").is_file(),
        "the shard went elsewhere"
    );
    // No #SBATCH line holds the odd name (sbatch parses those itself).
    let text = String::from_utf8_lossy(&std::fs::read(&script).unwrap()).into_owned();
    assert!(
        !text.lines().any(|l| l.starts_with("#SBATCH --output")),
        "{text}"
    );
    // Again: refused without --force, replaced with it.
    let again = run(false);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert!(run(true).status.success());
    // A sweep.sbatch of the user's own stays, even with --force.
    std::fs::write(&script, "#!/bin/bash\n# mine\n").unwrap();
    let theirs = run(true);
    assert_eq!(theirs.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&theirs.stderr).contains("did not write"));
    assert_eq!(
        std::fs::read_to_string(&script).unwrap(),
        "#!/bin/bash\n# mine\n"
    );
    // An --out that is a file.
    let file = dir.join("a-file");
    std::fs::write(&file, "mine").unwrap();
    let (code, err) = nsp(
        &[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            file.to_str().unwrap(),
            "--slurm",
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--out"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
}

/// The files of a folder, name and bytes, sorted.
fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// `--force` replaces only a sweep nsp wrote: a folder holding the user's
/// own spec named `sweep.json`, a web app's `manifest.json`, a figure and
/// a table of theirs is refused by `sweep --force` and by `sweep merge
/// --force`, and nothing in it is removed; a merge into one of its own
/// shards is refused; a shard table that is a FIFO is refused, not waited
/// on.
#[cfg(unix)]
#[test]
fn force_never_takes_a_users_folder_for_a_sweeps() {
    let dir = scratch("sweep-force-users");
    let proj = dir.join("proj");
    std::fs::create_dir_all(&proj).unwrap();
    let spec_text = std::fs::read(spec(&dir, 12, &[1])).unwrap();
    std::fs::write(proj.join("sweep.json"), &spec_text).unwrap();
    std::fs::write(proj.join("manifest.json"), r#"{"name": "my web app"}"#).unwrap();
    std::fs::write(proj.join("figure_notes.png"), b"mine").unwrap();
    std::fs::write(proj.join("results.csv"), b"a,b\n1,2\n").unwrap();
    let before = files_of(&proj);
    let p = proj.to_str().unwrap();
    let spec_in = proj.join("sweep.json");
    let (code, err) = nsp(
        &[
            "sweep",
            spec_in.to_str().unwrap(),
            "--out",
            p,
            "--force",
            "-q",
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert_eq!(
        files_of(&proj),
        before,
        "sweep --force removed the user's files"
    );
    // Two real shards, merged --force into the user's folder: refused.
    let shard = |i: usize| dir.join(format!("sh{i}"));
    for i in 0..2 {
        let spec_path = dir.join("spec.json");
        let which = format!("{i}/2");
        let out = shard(i);
        let args = [
            "sweep",
            spec_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            &which,
            "--backend",
            "cpu",
            "-q",
        ];
        assert_eq!(nsp(&args, &[]).0, 0);
    }
    let (s0, s1) = (shard(0), shard(1));
    let merge = |out: &Path| {
        nsp(
            &[
                "sweep",
                "merge",
                s0.to_str().unwrap(),
                s1.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--force",
            ],
            &[],
        )
    };
    let (code, err) = merge(&proj);
    assert_eq!(code, 2, "{err}");
    assert_eq!(
        files_of(&proj),
        before,
        "merge --force removed the user's files"
    );
    // Into one of its own shards: refused, the shard's runs kept.
    let runs = std::fs::read_dir(s0.join("runs")).unwrap().count();
    let (code, err) = merge(&s0);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("shard"), "{err}");
    assert_eq!(std::fs::read_dir(s0.join("runs")).unwrap().count(), runs);
    // Into a file: exit 2 naming --out, the file kept.
    let file = dir.join("a-file");
    std::fs::write(&file, "mine").unwrap();
    let (code, err) = merge(&file);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--out"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
    // The merge itself works into a fresh folder.
    assert_eq!(merge(&dir.join("merged")).0, 0);
    // A shard whose results.csv is a FIFO: exit 2 at once.
    let csv = s1.join("results.csv");
    std::fs::remove_file(&csv).unwrap();
    assert!(Command::new("mkfifo").arg(&csv).status().unwrap().success());
    let t0 = Instant::now();
    let (code, err) = merge(&dir.join("merged2"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("results.csv"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(20));
}

/// A spec given by a relative path whose `model` is a file beside it: its
/// shards merge from any working directory (an earlier nsp kept that path
/// relative to where the shards ran, and a merge elsewhere failed).
#[test]
fn a_relative_model_path_merges_from_anywhere() {
    let dir = scratch("sweep-relative");
    let work = dir.join("work");
    std::fs::create_dir_all(work.join("specs")).unwrap();
    let model = Model::load(None).unwrap();
    std::fs::write(
        work.join("specs/model.json"),
        serde_json::to_string(&model).unwrap(),
    )
    .unwrap();
    let spec = serde_json::json!({
        "model": "model.json",
        "parameters": {"neuron.decay": [0.4, 0.5]},
        "cycles": 12,
        "measures": [{"name": "m", "area": "visual", "stat": "mean"}]
    });
    std::fs::write(work.join("specs/s.json"), spec.to_string()).unwrap();
    let run = |cwd: &Path, args: &[&str]| nsp_in(cwd, args, &[]);
    for i in 0..2 {
        let (code, err) = run(
            &work,
            &[
                "sweep",
                "specs/s.json",
                "--out",
                &format!("sh{i}"),
                "--shard",
                &format!("{i}/2"),
                "--backend",
                "cpu",
                "-q",
            ],
        );
        assert_eq!(code, 0, "{err}");
    }
    let (s0, s1, merged) = (work.join("sh0"), work.join("sh1"), dir.join("merged"));
    let (code, err) = run(
        &dir,
        &[
            "sweep",
            "merge",
            s0.to_str().unwrap(),
            s1.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(table(&merged).len(), 1 + 2);
}

/// A sweep folder holding a `manifest.json` nsp did not write is refused
/// on a resume and with `--force` (the sweep would write its own over
/// it); a folder whose `sweep.json` an earlier nsp wrote with the model's
/// path relative resumes (the same file, another spelling).
#[test]
fn a_sweep_folder_keeps_a_foreign_manifest_and_resumes_an_older_spelling() {
    let dir = scratch("sweep-foreign");
    let model = Model::load(None).unwrap();
    std::fs::write(dir.join("m.json"), serde_json::to_string(&model).unwrap()).unwrap();
    let spec = serde_json::json!({
        "model": "m.json",
        "parameters": {"neuron.decay": [0.4, 0.5]},
        "cycles": 12,
        "measures": [{"name": "m", "area": "visual", "stat": "mean"}]
    });
    std::fs::write(dir.join("s.json"), spec.to_string()).unwrap();
    let sweep = |args: &[&str]| {
        let all: Vec<&str> = ["sweep", "s.json", "--out", "out", "--backend", "cpu"]
            .into_iter()
            .chain(args.iter().copied())
            .collect();
        nsp_in(&dir, &all, &[])
    };
    assert_eq!(sweep(&[]).0, 0);
    let done = table(&dir.join("out"));
    // The spelling of an earlier nsp: the model path as the spec gave it.
    let sj = dir.join("out/sweep.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sj).unwrap()).unwrap();
    assert_ne!(v["spec"]["model"], "m.json");
    v["spec"]["model"] = "m.json".into();
    std::fs::write(&sj, v.to_string()).unwrap();
    let (code, err) = sweep(&[]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("2 from an earlier run"), "{err}");
    assert_eq!(table(&dir.join("out")), done);
    // A manifest.json of the user's in the sweep's folder.
    let mine = r#"{"name": "my web app"}"#;
    std::fs::write(dir.join("out/manifest.json"), mine).unwrap();
    for args in [&[][..], &["--force"]] {
        let (code, err) = sweep(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("manifest.json"), "{err}");
        assert_eq!(
            std::fs::read_to_string(dir.join("out/manifest.json")).unwrap(),
            mine
        );
    }
}
