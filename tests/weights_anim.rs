//! Weight maps over time: `nsp run --weights-every N` saves the weights of
//! the classes that learn on that schedule, whole and listed in the
//! manifest, and `nsp render weights DIR --animate` makes the
//! mesh-of-meshes flip-book of them.

mod common;

use common::cli::scratch;

use nsp::draw::weights_anim::animate_weights;
use nsp::engine::Backend;
use nsp::record::manifest::{Manifest, WeightsOverTime};
use nsp::record::npz::read_csr_npz;
use nsp::run::{run, RunOptions};
use std::path::{Path, PathBuf};

/// A small model with one class that learns (`r2v.exc`, every second
/// cycle) and two that do not.
const MODEL: &str = r#"{
  "name": "wot", "seed": 7,
  "areas": [
    {"name": "retina", "size": [6, 6], "kind": "input"},
    {"name": "visual", "size": [5, 4]},
    {"name": "sender", "size": [6, 1], "kind": "sender"},
    {"name": "osc", "size": [6, 1], "kind": "input"}
  ],
  "links": [
    {"name": "r2v", "from": "retina", "to": "visual",
     "connectivity": {"type": "gaussian", "range": 3, "sigma": 1.5},
     "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]},
                  "learn": {"schedule": {"every": 2}, "rate": 0.3}}]},
    {"name": "v2v", "from": "visual", "to": "visual",
     "connectivity": {"type": "lateral_inhibition", "range": 2, "sigma_e": 0.9, "sigma_i": 1.8},
     "classes": [{"name": "exc", "sign": "excitatory"}, {"name": "inh", "sign": "inhibitory"}]}
  ],
  "world": {"eye": {"retina": "retina"},
            "objects": [{"center": [1.0, 1.0], "radius": 1.5, "velocity": [-0.05, 0.03]}]}
}"#;

fn model_file(dir: &Path) -> PathBuf {
    let p = dir.join("model.json");
    std::fs::write(&p, MODEL).unwrap();
    p
}

fn opts(model: &Path, out: &Path, cycles: u64, every: Option<u64>) -> RunOptions {
    RunOptions {
        model: Some(model.to_path_buf()),
        cycles: Some(cycles),
        backend: Backend::Cpu,
        out: Some(out.to_path_buf()),
        no_frames: true,
        quiet: true,
        weights_every: every,
        ..RunOptions::default()
    }
}

fn weights(path: &Path) -> Vec<f32> {
    read_csr_npz(path).unwrap().data
}

#[test]
fn weights_are_saved_on_the_schedule_and_match_shorter_runs() {
    let dir = scratch("schedule");
    let model = model_file(&dir);
    let out = dir.join("run");
    run(&opts(&model, &out, 30, Some(10))).unwrap();
    let m = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(
        m.weights_over_time,
        Some(WeightsOverTime {
            every: 10,
            classes: vec!["r2v.exc".into()],
            cycles: vec![10, 20, 30],
        })
    );
    // Compact: only the class that learns, nothing half-written.
    for c in [10, 20, 30] {
        let names: Vec<String> = std::fs::read_dir(out.join(format!("links/cycle_{c:06}")))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["r2v.exc.npz".to_string()], "cycle {c}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(out.join("links"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // The weights saved at cycle 20 are those a 20-cycle run ends with,
    // bit for bit; and the saved ones change as the class learns.
    let short = dir.join("short");
    run(&opts(&model, &short, 20, None)).unwrap();
    let at = |c: u64| weights(&out.join(format!("links/cycle_{c:06}/r2v.exc.npz")));
    let short_final = weights(&short.join("links/final/r2v.exc.npz"));
    assert_eq!(at(20), short_final);
    // The comparison catches a wrong snapshot: cycle 10's is not cycle 20's.
    assert_ne!(at(10), short_final);
    assert_ne!(at(10), weights(&out.join("links/initial/r2v.exc.npz")));
    assert_eq!(at(30), weights(&out.join("links/final/r2v.exc.npz")));
    // Without the flag nothing is saved and the manifest says nothing.
    let m = Manifest::read(&short.join("manifest.json")).unwrap();
    assert_eq!(m.weights_over_time, None);
    assert!(!short.join("links/cycle_000010").exists());

    // --force replaces the snapshots of an earlier run with this one's.
    run(&RunOptions {
        force: true,
        ..opts(&model, &out, 15, Some(7))
    })
    .unwrap();
    let mut dirs: Vec<String> = std::fs::read_dir(out.join("links"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    dirs.sort();
    assert_eq!(dirs, ["cycle_000007", "cycle_000014", "final", "initial"]);
}

#[test]
fn weights_every_zero_is_bad_input() {
    let dir = scratch("zero");
    let model = model_file(&dir);
    let err = run(&opts(&model, &dir.join("run"), 5, Some(0))).unwrap_err();
    assert!(err.is_input(), "{err}");
    assert!(err.to_string().contains("--weights-every"), "{err}");
    assert!(!dir.join("run").exists());
}

/// The frames of a GIF, as RGBA images.
fn gif_frames(path: &Path) -> Vec<image::RgbaImage> {
    use image::AnimationDecoder;
    let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    image::codecs::gif::GifDecoder::new(f)
        .unwrap()
        .into_frames()
        .map(|f| f.unwrap().into_buffer())
        .collect()
}

#[test]
fn the_flip_book_has_a_frame_per_saved_cycle() {
    let dir = scratch("flip");
    let model = model_file(&dir);
    let out = dir.join("run");
    run(&opts(&model, &out, 25, Some(10))).unwrap();
    let made = animate_weights(&out, None, None).unwrap();
    assert_eq!(made.len(), 1);
    let a = &made[0];
    assert_eq!(a.class, "r2v.exc");
    // Initial, cycles 10 and 20, and the final weights of cycle 25.
    assert_eq!(a.cycles, vec![0, 10, 20, 25]);
    assert_eq!(a.gif, out.join("figures/r2v.exc.weights.gif"));
    let frames = gif_frames(&a.gif);
    assert_eq!(frames.len(), 4);
    // One size; learning changes the picture; the legend names the cycle,
    // so even equal weights would give different frames.
    assert!(frames
        .iter()
        .all(|f| f.dimensions() == frames[0].dimensions()));
    assert_ne!(frames[0], frames[3]);
    // Kept for a look (CARGO_TARGET_TMPDIR/weights-anim-flip-*/).
    frames[0].save(dir.join("frame0.png")).unwrap();
    frames[3].save(dir.join("frame3.png")).unwrap();

    // A class that was not saved, a run without snapshots, and an --out
    // that is not a GIF are refused; the file stays.
    let err = animate_weights(&out, Some("v2v.exc"), None).unwrap_err();
    assert!(err.to_string().contains("r2v.exc"), "{err}");
    let plain = dir.join("plain");
    run(&opts(&model, &plain, 5, None)).unwrap();
    let err = animate_weights(&plain, None, None).unwrap_err();
    assert!(err.to_string().contains("--weights-every"), "{err}");
    let notes = dir.join("notes.txt");
    std::fs::write(&notes, "mine").unwrap();
    assert!(animate_weights(&out, None, Some(&notes)).is_err());
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "mine");
}

#[test]
fn the_cli_saves_and_animates() {
    let dir = scratch("cli");
    let model = model_file(&dir);
    let out = dir.join("run");
    let nsp = |args: &[&str]| {
        assert_cmd::Command::cargo_bin("nsp")
            .unwrap()
            .args(args)
            .output()
            .unwrap()
    };
    let m = model.to_str().unwrap();
    let o = out.to_str().unwrap();
    let r = nsp(&[
        "run",
        m,
        "--cycles",
        "12",
        "--backend",
        "cpu",
        "--out",
        o,
        "--no-frames",
        "-q",
        "--weights-every",
        "4",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.join("links/cycle_000012/r2v.exc.npz").is_file());
    let gif = dir.join("flip.gif");
    let r = nsp(&[
        "render",
        "weights",
        o,
        "--animate",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(gif_frames(&gif).len(), 4);
    // Bad input is exit 2.
    let r = nsp(&[
        "run",
        m,
        "--out",
        o,
        "--force",
        "--weights-every",
        "0",
        "-q",
    ]);
    assert_eq!(r.status.code(), Some(2));
    let r = nsp(&["render", "weights", m, "--animate"]);
    assert_eq!(r.status.code(), Some(2));
    let r = nsp(&["render", "weights", o, "--class", "r2v.exc"]);
    assert_eq!(r.status.code(), Some(2));
    // A saved cycle that no longer reads, after the first frames: exit 2
    // naming it, and no half-written GIF or temporary file anywhere.
    let r = nsp(&[
        "run",
        m,
        "--cycles",
        "12",
        "--backend",
        "cpu",
        "--out",
        o,
        "--force",
        "--no-frames",
        "-q",
        "--weights-every",
        "4",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bad = out.join("links/cycle_000008/r2v.exc.npz");
    std::fs::write(&bad, b"not a zip").unwrap();
    let before = common::cli::listing(&dir);
    for _ in 0..2 {
        let r = nsp(&["render", "weights", o, "--animate"]);
        assert_eq!(r.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&r.stderr).contains("cycle_000008"));
    }
    assert_eq!(
        common::cli::listing(&dir),
        before,
        "a failed flip-book left files behind"
    );
}
