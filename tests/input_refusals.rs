//! "Lose nothing": input that cannot be meant is refused up front, with exit
//! code 2, one `error: ` line naming the JSON path or the file, no panic and
//! nothing written. Parameters that are fractions outside [0, 1]; names
//! whose files could not exist; a missing bench model; corrupt checkpoint
//! files; a checkpoint of another model; a FIFO given as a model. And what
//! nsp writes is accepted back: a run reruns from its own manifest, and
//! `nsp model dump` round-trips.

mod common;

use common::cli::{listing, scratch};
use rstest::rstest;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs nsp in `dir`, bounded: a run that has not ended after `limit` is
/// killed and reported as exit -9 (a FIFO must not block it).
fn nsp_bounded(dir: &Path, args: &[&str], limit: Duration) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env("NSP_BENCH_PROBE_MIB", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run nsp");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait for nsp").is_some() {
            break;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return (
                -9,
                String::new(),
                format!("killed after {limit:?}: nsp {}", args.join(" ")),
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("nsp output");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn nsp(dir: &Path, args: &[&str]) -> (i32, String, String) {
    nsp_bounded(dir, args, Duration::from_secs(300))
}

/// Every file under `dir` with its bytes, by path relative to `dir`.
fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    listing(dir)
        .into_iter()
        .filter(|(p, _)| p.is_file())
        .map(|(p, _)| {
            let bytes = std::fs::read(&p).unwrap();
            (p.strip_prefix(dir).unwrap().to_path_buf(), bytes)
        })
        .collect()
}

/// Checks the refusal of `nsp args` run in `dir`: exit 2, one `error: ` line
/// holding every needle, no panic, and nothing new under `dir`.
fn refused(dir: &Path, args: &[&str], needles: &[&str]) -> Result<(), String> {
    let before = listing(dir);
    let (code, _, stderr) = nsp_bounded(dir, args, Duration::from_secs(20));
    let what = format!("nsp {}", args.join(" "));
    let lines: Vec<&str> = stderr.lines().collect();
    if code != 2 {
        return Err(format!("{what}: exit {code}, expected 2; stderr: {stderr}"));
    }
    if stderr.contains("panicked") {
        return Err(format!("{what}: panicked: {stderr}"));
    }
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        return Err(format!(
            "{what}: expected one `error: ` line, got {stderr:?}"
        ));
    }
    for n in needles {
        if !lines[0].contains(n) {
            return Err(format!("{what}: {:?} does not mention {n:?}", lines[0]));
        }
    }
    let after = listing(dir);
    if after != before {
        let new: Vec<_> = after.iter().filter(|e| !before.contains(e)).collect();
        return Err(format!("{what}: wrote {new:?}"));
    }
    Ok(())
}

/// Asserts that `a/sub` and `b/sub` hold the same files with the same
/// content (weight files compared as matrices, not as zip bytes); returns
/// the file count.
fn same_outputs(a: &Path, b: &Path, sub: &str) -> usize {
    let (fa, fb) = (contents(&a.join(sub)), contents(&b.join(sub)));
    let names = |v: &[(PathBuf, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{sub}");
    for ((p, da), (_, db)) in fa.iter().zip(&fb) {
        if p.extension().is_some_and(|e| e == "npz") {
            let read = |d: &Path| nsp::record::npz::read_csr_npz(&d.join(sub).join(p)).unwrap();
            assert!(read(a) == read(b), "{sub}/{} differs", p.display());
        } else {
            assert!(da == db, "{sub}/{} differs", p.display());
        }
    }
    fa.len()
}

fn all_refused(dir: &Path, cases: &[(Vec<String>, Vec<String>)]) {
    let problems: Vec<String> = cases
        .iter()
        .filter_map(|(args, needles)| {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            let n: Vec<&str> = needles.iter().map(String::as_str).collect();
            refused(dir, &a, &n).err()
        })
        .collect();
    assert!(
        problems.is_empty(),
        "{} of {} cases failed:\n{}",
        problems.len(),
        cases.len(),
        problems.join("\n")
    );
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// A small model with a learning class, so weights change in a run.
const TINY: &str = r#"{"name": "tiny", "cycles": 5, "areas": [
  {"name": "retina", "size": [4, 4], "kind": "input"},
  {"name": "visual", "size": [4, 4]}],
 "links": [{"name": "r2v", "from": "retina", "to": "visual",
            "connectivity": {"type": "gaussian", "range": 1.5, "sigma": 1.0},
            "classes": [{"name": "exc", "weight": {"uniform": [0.2, 0.8]},
                         "learn": {"rate": 0.2}}]}],
 "neuron": {"decay": 0.5, "depression_growth": 0.5, "depression_decay": 0.5,
            "refractory_cycles": 2},
 "world": {"eye": {"retina": "retina"},
           "objects": [{"center": [0, 0], "velocity": [0.3, 0.1]}]}}"#;

/// A model with an arm: `ARM` goes inside `world.arm`.
fn arm_model(arm: &str) -> String {
    format!(
        r#"{{"areas": [{{"name": "retina", "size": [4, 4], "kind": "input"}},
                       {{"name": "motor", "size": [2, 1], "kind": "sender"}}],
            "links": [{{"name": "r2m", "from": "retina", "to": "motor",
                        "connectivity": {{"type": "full"}}, "classes": [{{"name": "c"}}]}}],
            "world": {{"arm": {{"sender": "motor", "lengths": [1.0], "angles": [0.0],
                                "limits": [[-1.0, 1.0]] {arm}}}}}}}"#
    )
}

/// `TINY` with `json` merged into the top level (objects merged key by key).
fn tiny_with(patch: serde_json::Value) -> String {
    fn merge(a: &mut serde_json::Value, b: serde_json::Value) {
        match (a, b) {
            (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
                for (k, v) in b {
                    merge(a.entry(k).or_insert(serde_json::Value::Null), v);
                }
            }
            (a, b) => *a = b,
        }
    }
    let mut m: serde_json::Value = serde_json::from_str(TINY).unwrap();
    merge(&mut m, patch);
    m.to_string()
}

/// Each case sets a parameter the docs call a fraction (decay terms: the
/// part of the previous value kept) or a probability outside [0, 1]: the
/// library names its JSON path, and `nsp inspect` and `nsp run` refuse
/// the file with exit 2, one line naming the path and the range, and write
/// nothing.
#[rstest]
#[case::decay_above_1(tiny_with(json!({"neuron": {"decay": 1.5}})), "neuron.decay")]
#[case::decay_below_0(tiny_with(json!({"neuron": {"decay": -0.25}})), "neuron.decay")]
#[case::area_decay_above_1(tiny_with(
                json!({"areas": [{"name": "retina", "size": [4, 4], "kind": "input"},
                {"name": "visual", "size": [4, 4], "neuron": {"decay": 2}}]}),
            ), "areas[1].neuron.decay")]
#[case::depression_decay_above_1(tiny_with(json!({"neuron": {"depression_decay": 1.01}})), "neuron.depression_decay")]
#[case::depression_decay_below_0(tiny_with(json!({"neuron": {"depression_decay": -1}})), "neuron.depression_decay")]
#[case::arm_decay_above_1(arm_model(r#", "decay": 1.5"#), "world.arm.decay")]
#[case::arm_decay_below_0(arm_model(r#", "decay": -0.5"#), "world.arm.decay")]
fn fractions_outside_0_1_are_refused_with_their_json_path(
    #[case] text: String,
    #[case] path: &str,
) {
    let dir = scratch("fractions");
    match nsp::model::Model::from_json(&text) {
        Ok(_) => panic!("{path}: accepted"),
        Err(e) => assert_eq!(e.path, path, "{path}: refused at {e}"),
    }
    std::fs::write(dir.join("m.json"), &text).unwrap();
    let needles = [path, "[0, 1]"];
    for args in [
        &["inspect", "m.json"][..],
        &["run", "m.json", "--out", "out", "-q"],
    ] {
        if let Err(p) = refused(&dir, args, &needles) {
            panic!("{p}");
        }
    }
}

#[test]
fn fractions_at_0_and_1_are_fine_and_every_shipped_model_validates() {
    // The edges are meant: 0 and 1 are fine.
    for text in [
        tiny_with(json!({"neuron": {"decay": 1, "depression_decay": 0}})),
        tiny_with(json!({"neuron": {"decay": 0, "depression_decay": 1}})),
        arm_model(r#", "decay": 1"#),
        arm_model(r#", "decay": 0"#),
    ] {
        nsp::model::Model::from_json(&text).unwrap();
    }
    // Every model nsp ships, and every model file of the tests, still
    // validates: the built-in Neurobot II and all of assets/ and tests/.
    nsp::model::Model::load(None).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = Vec::new();
    for sub in ["assets", "tests"] {
        files.extend(
            listing(&root.join(sub))
                .into_iter()
                .map(|(p, _)| p)
                .filter(|p| p.extension().is_some_and(|e| e == "json")),
        );
    }
    assert!(files.len() >= 13, "{files:?}");
    let mut models = 0;
    for f in &files {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
        // assets/experiments/self_org.json holds a protocol and a model;
        // neurobot1.json is the configuration of a Kohonen map, no model.
        let result = if v.get("areas").is_some() {
            nsp::model::Model::load(Some(f))
        } else if v["model"].get("areas").is_some() {
            nsp::model::Model::from_value(v["model"].clone())
        } else {
            assert!(f.ends_with("neurobot1.json"), "{}", f.display());
            continue;
        };
        if let Err(e) = result {
            panic!("{} no longer validates: {e}", f.display());
        }
        models += 1;
    }
    assert!(models >= 13, "{models} models");
}

/// A two-area model named by `area`, with link `link` and class `class`.
fn named(area: &str, link: &str, class: &str) -> String {
    format!(
        r#"{{"name": "names", "cycles": 2, "areas": [
          {{"name": "{area}", "size": [3, 3], "kind": "input"}},
          {{"name": "v", "size": [3, 3]}}],
         "links": [{{"name": "{link}", "from": "{area}", "to": "v",
                     "connectivity": {{"type": "lateral_inhibition", "range": 1.5,
                                       "sigma_e": 0.5, "sigma_i": 1.0}},
                     "classes": [{{"name": "{class}", "sign": "excitatory", "learn": {{}}}},
                                 {{"name": "i", "sign": "inhibitory"}}]}}],
         "world": {{"oscillators": [{{"area": "{area}", "period": 4}}]}}}}"#
    )
}

#[test]
fn names_whose_files_cannot_exist_are_refused_before_anything_is_written() {
    let dir = scratch("names");
    let long = |n: usize| "n".repeat(n);
    // The longest names nsp writes: AREA.refractory.npy (the longest stage)
    // and LINK.CLASS.initial.png, each beside a temporary
    // `.NAME.tmpPID` with room for a 10-digit pid, within 255 bytes.
    let area_max = 255 - ".".len() - ".tmp".len() - 10 - ".refractory.npy".len();
    let pair_max = 255 - ".".len() - ".tmp".len() - 10 - ".initial.png".len() - ".".len();
    assert_eq!((area_max, pair_max), (225, 227));
    let too_long = [
        (
            named(&long(area_max + 1), "l", "e"),
            "areas[0].name",
            "225 bytes",
        ),
        (
            named("a", &long(pair_max), "e"),
            "links[0].name",
            "226 bytes",
        ),
        (
            named("a", &long(200), &long(pair_max - 200 + 1)),
            "links[0].classes[0].name",
            "27 bytes",
        ),
        (named(&long(300), "l", "e"), "areas[0].name", "too long"),
    ];
    let mut cases = Vec::new();
    for (i, (text, path, most)) in too_long.iter().enumerate() {
        let e = nsp::model::Model::from_json(text)
            .err()
            .unwrap_or_else(|| panic!("case {i} ({path}) accepted"));
        assert_eq!(e.path, *path, "{e}");
        assert!(e.message.contains(most) && e.message.contains("255"), "{e}");
        let file = format!("long{i}.json");
        std::fs::write(dir.join(&file), text).unwrap();
        let out = format!("out{i}");
        let run = [
            "run",
            &file,
            "--out",
            &out,
            "--record",
            "all",
            "--checkpoint-every",
            "1",
            "-q",
        ];
        cases.push((strings(&run), strings(&[path, "too long"])));
        cases.push((strings(&["inspect", &file]), strings(&[path, "too long"])));
    }
    // Names that are no file names at all were refused already; still are.
    for bad in ["a/b", "..", ".", "a\\u0000b", ""] {
        let e = nsp::model::Model::from_json(&named(bad, "l", "e")).unwrap_err();
        assert_eq!(e.path, "areas[0].name", "{bad:?}: {e}");
        let e = nsp::model::Model::from_json(&named("a", bad, "e")).unwrap_err();
        assert_eq!(e.path, "links[0].name", "{bad:?}: {e}");
        let e = nsp::model::Model::from_json(&named("a", "l", bad)).unwrap_err();
        assert_eq!(e.path, "links[0].classes[0].name", "{bad:?}: {e}");
    }
    all_refused(&dir, &cases);
    // The longest names accepted do fit: a run that writes every kind of
    // file (recordings, checkpoints, figures, frames) succeeds.
    let text = named(&long(area_max), &long(100), &long(pair_max - 100));
    std::fs::write(dir.join("longest.json"), &text).unwrap();
    let (code, _, stderr) = nsp(
        &dir,
        &[
            "run",
            "longest.json",
            "--out",
            "ok",
            "--record",
            "all",
            "--checkpoint-every",
            "1",
            "--backend",
            "cpu",
            "-q",
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let names: Vec<usize> = listing(&dir.join("ok"))
        .iter()
        .map(|(p, _)| p.file_name().unwrap().len())
        .collect();
    assert!(names.iter().any(|&n| n == area_max + 15), "{names:?}");
    assert!(
        names
            .iter()
            .any(|&n| n == pair_max + 1 + ".initial.png".len()),
        "{names:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_of_a_model_that_cannot_be_read_is_exit_2() {
    let dir = scratch("bench");
    std::fs::write(dir.join("bad.json"), named("a/b", "l", "e")).unwrap();
    all_refused(
        &dir,
        &[
            (
                strings(&["bench", "missing.json", "--cycles", "1", "--warmup", "0"]),
                strings(&["missing.json", "No such file"]),
            ),
            (
                strings(&["bench", "bad.json", "--cycles", "1", "--warmup", "0"]),
                strings(&["bad.json", "areas[0].name"]),
            ),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `TINY` for 4 cycles with a checkpoint after cycle 2, in `dir/base`;
/// returns the checkpoint directory.
fn checkpointed(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("tiny.json"), TINY).unwrap();
    let (code, _, stderr) = nsp(
        dir,
        &[
            "run",
            "tiny.json",
            "--cycles",
            "4",
            "--checkpoint-every",
            "2",
            "--no-frames",
            "--backend",
            "cpu",
            "-q",
            "--out",
            "base",
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let mut cks: Vec<PathBuf> = std::fs::read_dir(dir.join("base/checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    cks.sort();
    assert_eq!(cks.len(), 2, "{cks:?}");
    cks.remove(0)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn truncate(path: &Path, keep: f64) {
    let bytes = std::fs::read(path).unwrap();
    let n = (bytes.len() as f64 * keep) as usize;
    std::fs::write(path, &bytes[..n]).unwrap();
}

#[test]
fn corrupt_checkpoint_files_are_exit_2_naming_the_file() {
    let dir = scratch("ckfiles");
    let ck = checkpointed(&dir);
    // (name of the copy, file to spoil, how): each resume is refused.
    type Spoil = fn(&Path);
    let spoils: Vec<(&str, &str, Spoil)> = vec![
        ("json_cut", "checkpoint.json", |p| truncate(p, 0.5)),
        ("npy_cut", "areas/visual.activation.npy", |p| {
            truncate(p, 0.6)
        }),
        ("npy_head", "areas/visual.output.npy", |p| truncate(p, 0.05)),
        ("npy_junk", "areas/retina.average.npy", |p| {
            std::fs::write(p, b"this is no npy file").unwrap()
        }),
        ("refr_cut", "areas/visual.refractory.npy", |p| {
            truncate(p, 0.9)
        }),
        ("refr_gone", "areas/visual.refractory.npy", |p| {
            std::fs::remove_file(p).unwrap()
        }),
        ("npz_cut", "links/r2v.exc.npz", |p| truncate(p, 0.5)),
        ("npz_junk", "links/r2v.exc.npz", |p| {
            std::fs::write(p, vec![0x50u8; 300]).unwrap()
        }),
        ("npz_dir", "links/r2v.exc.npz", |p| {
            std::fs::remove_file(p).unwrap();
            std::fs::create_dir(p).unwrap();
        }),
        ("npy_fifo", "areas/visual.depression.npy", |p| {
            std::fs::remove_file(p).unwrap();
            let ok = Command::new("mkfifo").arg(p).status().unwrap().success();
            assert!(ok, "mkfifo {}", p.display());
        }),
        // Values nsp never checkpoints: a NaN, an infinite weight, and a
        // stage of the right size in the wrong shape.
        ("npy_nan", "areas/visual.output.npy", |p| {
            let a = nsp::record::npy::read_npy::<f32>(p).unwrap();
            let mut v = a.data.clone();
            v[3] = f32::NAN;
            nsp::record::npy::write_f32(p, &a.shape, &v).unwrap();
        }),
        ("npy_shape", "areas/visual.activation.npy", |p| {
            let a = nsp::record::npy::read_npy::<f32>(p).unwrap();
            nsp::record::npy::write_f32(p, &[a.data.len()], &a.data).unwrap();
        }),
        ("npz_inf", "links/r2v.exc.npz", |p| {
            let m = nsp::record::npz::read_csr_npz(p).unwrap();
            let mut w = m.data.clone();
            w[0] = f32::INFINITY;
            nsp::record::npz::write_csr_npz(p, m.rows, m.cols, &m.indptr, &m.indices, &w).unwrap();
        }),
        // Header fields of the wrong type: the message names their path.
        ("cycle_text", "checkpoint.json", |p| {
            let mut v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
            v["cycle"] = serde_json::json!("5");
            std::fs::write(p, v.to_string()).unwrap();
        }),
        ("object_bad", "checkpoint.json", |p| {
            let mut v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
            v["world"]["objects"][0] = serde_json::json!({"radius": 1});
            std::fs::write(p, v.to_string()).unwrap();
        }),
        ("model_bad", "checkpoint.json", |p| {
            let mut v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
            v["model"]["neuron"]["decay"] = serde_json::json!(7);
            std::fs::write(p, v.to_string()).unwrap();
        }),
    ];
    let mut cases = Vec::new();
    for (name, file, spoil) in &spoils {
        let copy = dir.join(name);
        copy_dir(&ck, &copy);
        spoil(&copy.join(file));
        let base = Path::new(file).file_name().unwrap().to_str().unwrap();
        let mut needles = vec![name.to_string(), base.to_string()];
        match *name {
            "model_bad" => needles.push("model.neuron.decay".into()),
            "cycle_text" => needles.push("cycle: invalid type".into()),
            "object_bad" => needles.push("world.objects[0]".into()),
            _ => {}
        }
        cases.push((
            strings(&["resume", name, "--out", &format!("out_{name}"), "-q"]),
            needles,
        ));
    }
    all_refused(&dir, &cases);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_of_another_model_says_what_differs() {
    let dir = scratch("ckother");
    let ck = checkpointed(&dir);
    let edit = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let copy = dir.join(name);
        copy_dir(&ck, &copy);
        let p = copy.join("checkpoint.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        f(&mut v["model"]);
        std::fs::write(&p, v.to_string()).unwrap();
    };
    // The model in checkpoint.json no longer grows the network its files hold.
    edit("bigger", &|m| {
        m["areas"][1]["size"] = serde_json::json!([5, 4])
    });
    edit("denser", &|m| {
        m["links"][0]["connectivity"] = serde_json::json!({"type": "full"})
    });
    all_refused(
        &dir,
        &[
            (
                strings(&["resume", "bigger", "--out", "o1", "-q"]),
                strings(&["another model", "area \"visual\"", "16 nodes", "20"]),
            ),
            (
                strings(&["resume", "denser", "--out", "o2", "-q"]),
                strings(&["another model", "class \"r2v.exc\"", "256"]),
            ),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fifo_given_as_a_model_is_refused_at_once() {
    let dir = scratch("fifo");
    let ok = Command::new("mkfifo")
        .arg(dir.join("model.json"))
        .status()
        .expect("mkfifo")
        .success();
    assert!(ok, "mkfifo failed");
    let needles = strings(&["model.json", "FIFO", "not a regular file"]);
    let t0 = Instant::now();
    all_refused(
        &dir,
        &[
            (
                strings(&["run", "model.json", "--out", "o", "-q"]),
                needles.clone(),
            ),
            (strings(&["inspect", "model.json"]), needles.clone()),
            (strings(&["model", "dump", "model.json"]), needles.clone()),
            (strings(&["bench", "model.json", "--cycles", "1"]), needles),
        ],
    );
    assert!(t0.elapsed() < Duration::from_secs(60), "{:?}", t0.elapsed());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_finished_run_reruns_from_its_own_manifest() {
    let dir = scratch("manifest");
    std::fs::write(dir.join("tiny.json"), TINY).unwrap();
    let flags = ["--no-frames", "--quiet", "--backend", "cpu"];
    let run = |args: &[&str]| {
        let mut a = args.to_vec();
        a.extend_from_slice(&flags);
        let (code, _, stderr) = nsp(&dir, &a);
        assert_eq!(code, 0, "nsp {}: {stderr}", a.join(" "));
    };
    run(&[
        "run",
        "tiny.json",
        "--cycles",
        "5",
        "--record",
        "all",
        "--seed",
        "77",
        "--out",
        "X",
    ]);
    // Seed, cycles and what to record come from the manifest's model.
    run(&["run", "X/manifest.json", "--out", "Y"]);
    let manifest = |d: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(d).join("manifest.json")).unwrap())
            .unwrap()
    };
    let (x, y) = (manifest("X"), manifest("Y"));
    assert_eq!(x["model"], y["model"]);
    assert_eq!(
        (&y["seed"], &y["cycles"]),
        (&serde_json::json!(77), &serde_json::json!(5))
    );
    assert!(same_outputs(&dir.join("X"), &dir.join("Y"), "record") > 10);
    assert_eq!(same_outputs(&dir.join("X"), &dir.join("Y"), "links"), 2);
    // The initial and final weights differ: learning ran, and ran alike.
    let w = |f: &str| nsp::record::npz::read_csr_npz(&dir.join("X/links").join(f)).unwrap();
    assert!(w("initial/r2v.exc.npz").data != w("final/r2v.exc.npz").data);
    // Inspect and dump take a manifest too.
    let (code, out, stderr) = nsp(&dir, &["inspect", "X/manifest.json"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(out.contains("r2v.exc"), "{out}");
    let (code, out, stderr) = nsp(&dir, &["model", "dump", "X/manifest.json"]);
    assert_eq!(code, 0, "{stderr}");
    // The manifest writes each f32 widened to f64 (0.10000000149011612),
    // the dump its shortest form (0.1): the same f32 either way.
    let dumped: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(as_f32(&dumped), as_f32(&x["model"]));
    // A fault in a manifest's model names its path in the manifest.
    let mut bad = x.clone();
    bad["model"]["areas"][1]["neuron"]["decay"] = serde_json::json!(3);
    std::fs::write(dir.join("bad_manifest.json"), bad.to_string()).unwrap();
    let mut headless = x.clone();
    headless.as_object_mut().unwrap().remove("model");
    std::fs::write(dir.join("headless.json"), headless.to_string()).unwrap();
    all_refused(
        &dir,
        &[
            (
                strings(&["run", "bad_manifest.json", "--out", "Z", "-q"]),
                strings(&["model.areas[1].neuron.decay"]),
            ),
            (
                strings(&["inspect", "headless.json"]),
                strings(&["model", "manifest"]),
            ),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `v` with every number rounded to f32, as a model reads it.
fn as_f32(v: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => serde_json::json!(n.as_f64().unwrap() as f32),
        Value::Array(a) => Value::Array(a.iter().map(as_f32).collect()),
        Value::Object(m) => Value::Object(m.iter().map(|(k, x)| (k.clone(), as_f32(x))).collect()),
        x => x.clone(),
    }
}

#[test]
fn model_dump_round_trips() {
    let dir = scratch("dump");
    // The built-in model: its dump dumps to itself and grows the same network.
    let (code, builtin, stderr) = nsp(&dir, &["model", "dump"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&builtin).unwrap();
    assert_eq!(v["name"], "neurobot2");
    std::fs::write(dir.join("m.json"), &builtin).unwrap();
    let (code, again, stderr) = nsp(&dir, &["model", "dump", "m.json"]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(again, builtin);
    let (code, a, stderr) = nsp(&dir, &["inspect"]);
    assert_eq!(code, 0, "{stderr}");
    let (code, b, stderr) = nsp(&dir, &["inspect", "m.json"]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(a, b);
    // A small model: `nsp model dump > t.json && nsp run t.json` is the
    // same run as of the original, file for file.
    std::fs::write(dir.join("tiny.json"), TINY).unwrap();
    let (code, tiny, stderr) = nsp(&dir, &["model", "dump", "tiny.json"]);
    assert_eq!(code, 0, "{stderr}");
    std::fs::write(dir.join("t.json"), &tiny).unwrap();
    for (model, out) in [("tiny.json", "A"), ("t.json", "B")] {
        let (code, _, stderr) = nsp(
            &dir,
            &[
                "run",
                model,
                "--record",
                "all",
                "--out",
                out,
                "--backend",
                "cpu",
                "-q",
                "--no-frames",
            ],
        );
        assert_eq!(code, 0, "{model}: {stderr}");
    }
    assert!(same_outputs(&dir.join("A"), &dir.join("B"), "record") > 10);
    assert_eq!(same_outputs(&dir.join("A"), &dir.join("B"), "links"), 2);
    all_refused(
        &dir,
        &[(
            strings(&["model", "dump", "missing.json"]),
            strings(&["missing.json"]),
        )],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
