//! The command line under bad flags: every subcommand, every flag, each
//! mistake gives exit code 2 and one clear `error: ` line on stderr, no
//! panic, and writes nothing. Plus `--help` / `--version` (exit 0) and the
//! happy paths of `run`, `inspect` and `resume`.

mod common;

use assert_cmd::Command;
use common::cli::{listing, scratch, Scratch};
use predicates::prelude::*;
use rstest::rstest;
use std::path::Path;

/// The built `nsp` (through `assert_cmd`), run in `dir` without colour.
fn nsp_cmd(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("nsp").expect("the nsp binary");
    c.current_dir(dir).env("NO_COLOR", "1");
    c
}

fn nsp_in(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = nsp_cmd(dir).args(args).output().expect("run nsp");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const BAD_MODEL: &str = r#"{"areas": [
  {"name": "retina", "size": [4, 4], "kind": "input"},
  {"name": "visual", "size": [4, 4]},
  {"name": "motor", "size": [4, 4]}],
 "links": [
  {"name": "a", "from": "retina", "to": "visual", "connectivity": {"type": "full"}, "classes": [{"name": "c"}]},
  {"name": "b", "from": "visual", "to": "motor", "connectivity": {"type": "full"}, "classes": [{"name": "c"}]},
  {"name": "c", "from": "motor", "to": "visul", "connectivity": {"type": "full"}, "classes": [{"name": "c"}]}]}"#;

const SMALL_MODEL: &str = r#"{"name": "small", "cycles": 5, "areas": [
  {"name": "retina", "size": [4, 4], "kind": "input"},
  {"name": "visual", "size": [4, 4]}],
 "links": [{"name": "r2v", "from": "retina", "to": "visual",
            "connectivity": {"type": "gaussian", "range": 1.5, "sigma": 1.0},
            "classes": [{"name": "exc", "weight": {"uniform": [0.2, 0.8]}}]}],
 "world": {"eye": {"retina": "retina"}, "objects": [{"center": [0, 0]}]}}"#;

/// The fixtures the bad-flag cases refer to, in one scratch directory.
struct Fixtures {
    dir: Scratch,
}

impl Fixtures {
    fn new() -> Self {
        let dir = scratch("fixtures");
        std::fs::write(dir.join("bad.json"), BAD_MODEL).unwrap();
        std::fs::write(dir.join("small.json"), SMALL_MODEL).unwrap();
        std::fs::write(dir.join("empty.json"), "").unwrap();
        std::fs::write(dir.join("truncated.json"), &SMALL_MODEL[..120]).unwrap();
        std::fs::write(dir.join("binary.json"), b"{\"name\": \"\xff\xfe\"}").unwrap();
        std::fs::write(
            dir.join("huge_area.json"),
            r#"{"areas": [{"name": "a", "size": [1000000, 1000000]}]}"#,
        )
        .unwrap();
        std::fs::write(dir.join("a_file"), "not a directory").unwrap();
        std::fs::create_dir_all(dir.join("a_dir.json")).unwrap();
        std::fs::create_dir_all(dir.join("not_a_checkpoint")).unwrap();
        std::fs::create_dir_all(dir.join("results")).unwrap();
        std::fs::write(dir.join("results/my_notes.txt"), "precious").unwrap();
        Fixtures { dir }
    }

    fn p(&self, name: &str) -> String {
        self.dir.join(name).to_str().unwrap().to_string()
    }
}

/// Runs `args` (`{F}` stands for the fixtures directory, `{OUT}` for a
/// fresh output path) and asserts: exit 2, one `error: ` line that
/// contains every `needles` item, no panic, nothing on stdout, `{OUT}` not
/// created, the fixtures untouched.
fn bad(fx: &Fixtures, args: &[&str], needles: &[&str]) {
    let out = fx.dir.join(format!(
        "out-{}",
        args.join("_").replace(['/', ' ', '.'], "")
    ));
    let out_s = out.to_str().unwrap().to_string();
    let dir = fx.dir.to_str().unwrap();
    let args: Vec<String> = args
        .iter()
        .map(|a| a.replace("{F}", dir).replace("{OUT}", &out_s))
        .collect();
    let before = listing(&fx.dir);
    let what = format!("nsp {}", args.join(" "));
    let one_error_line = predicate::function(|s: &str| {
        let lines: Vec<&str> = s.lines().collect();
        lines.len() == 1 && lines[0].starts_with("error: ")
    })
    .and(predicate::str::contains("panicked").not());
    let stderr = needles.iter().fold(one_error_line.boxed(), |p, n| {
        p.and(predicate::str::contains(*n)).boxed()
    });
    nsp_cmd(&fx.dir)
        .args(&args)
        .assert()
        .code(2)
        .stdout(predicate::str::is_empty())
        .stderr(stderr);
    assert!(!out.exists(), "{what}: created {}", out.display());
    assert_eq!(
        listing(&fx.dir),
        before,
        "{what}: changed the fixtures directory"
    );
}

/// The refusal check catches what is not a refusal: a command that
/// succeeds, and a refusal that does not name the needle.
#[rstest]
#[case::success(&["--version"], &[])]
#[case::wrong_needle(&["run", "--bogus"], &["--cycles"])]
#[should_panic]
fn the_refusal_check_catches_wrong_results(#[case] args: &[&str], #[case] needles: &[&str]) {
    bad(&Fixtures::new(), args, needles);
}

/// The flags a `run` case carries besides its own (those it is not about),
/// so that a case that wrongly succeeded would write {OUT}.
const USUAL: &[&[&str]] = &[
    &["--out", "{OUT}"],
    &["--backend", "cpu"],
    &["--no-frames"],
    &["-q"],
];

/// Each case is `nsp run` with the usual flags and its own, which must be
/// refused with exit 2 and one `error: ` line naming every needle.
#[rstest]
#[case(&["--bogus"], &["--bogus"])]
#[case(&["--cycle", "3"], &["--cycle", "--cycles"])]
#[case(&["--cycles", "-1"], &["--cycles", "-1"])]
#[case(&["--cycles", "abc"], &["--cycles", "abc"])]
#[case(&["--cycles", "1.5"], &["--cycles"])]
#[case(&["--cycles", ""], &["--cycles"])]
#[case(&["--cycles", "99999999999999999999999"], &["--cycles", "too large"])]
#[case(&["--cycles"], &["--cycles"])]
#[case(&["--backend", "xyz"], &["--backend", "auto, gpu, cpu"])]
#[case(&["--backend", "CPU"], &["--backend"])]
#[case(&["--backend"], &["--backend"])]
#[case(&["--seed", "-1"], &["--seed", "-1"])]
#[case(&["--seed", "18446744073709551616"], &["--seed", "too large"])]
#[case(&["--seed", "1e3"], &["--seed"])]
#[case(&["--record-every", "0"], &["--record-every", "at least 1"])]
#[case(&["--record-every", "-3"], &["--record-every"])]
#[case(&["--record-every", "x"], &["--record-every"])]
#[case(&["--checkpoint-every", "0"], &["--checkpoint-every", "at least 1"])]
#[case(&["--checkpoint-every", "-2"], &["--checkpoint-every"])]
#[case(&["--record", "visul"], &["--record", "visul", "visual"])]
#[case(&["--record", "visual.outpt"], &["--record", "outpt", "output"])]
#[case(&["--record", "visual.output,motr"], &["--record", "motr"])]
#[case(&["--record", "all.output"], &["--record", "all"])]
#[case(&["--record", ".output"], &["--record"])]
#[case(&["--record"], &["--record"])]
#[case(&["--quiet=yes"], &["--quiet"])]
#[case(&["-x"], &["-x"])]
#[case(&["{F}/nonexistent.json"], &["nonexistent.json"])]
#[case(&["{F}/a_dir.json"], &["a_dir.json", "directory"])]
#[case(&["{F}/small.json", "{F}/small.json"], &["unexpected argument"])]
#[case(&["{F}/bad.json"], &["links[2].to", "visul", "visual"])]
#[case(&["{F}/empty.json"], &["not valid JSON", "line 1"])]
#[case(&["{F}/truncated.json"], &["areas[1]", "not valid JSON", "EOF"])]
#[case(&["{F}/binary.json"], &["name", "not UTF-8"])]
#[case(&["{F}/huge_area.json"], &["areas[0].size[0]"])]
#[case(&["--out", "{F}/a_file"], &["--out", "a_file", "not a directory"])]
#[case(&["--out", "{F}/a_file/sub"], &["--out", "a_file"])]
fn bad_run_flags_exit_2_with_one_line(#[case] own: &[&str], #[case] needles: &[&str]) {
    let fx = Fixtures::new();
    let mut args = vec!["run"];
    for flag in USUAL {
        if !own.contains(&flag[0]) {
            args.extend_from_slice(flag);
        }
    }
    args.extend_from_slice(own);
    bad(&fx, &args, needles);
}

#[test]
fn a_non_empty_out_without_force_is_refused_and_left_untouched() {
    let fx = Fixtures::new();
    let results = fx.dir.join("results");
    let before = listing(&results);
    bad(
        &fx,
        &[
            "run",
            "{F}/small.json",
            "--out",
            "{F}/results",
            "--cycles",
            "1",
            "--backend",
            "cpu",
            "-q",
        ],
        &["results", "not empty", "--force"],
    );
    assert_eq!(listing(&results), before);
    assert_eq!(
        std::fs::read_to_string(results.join("my_notes.txt")).unwrap(),
        "precious"
    );
    // --force replaces only nsp output: a directory without a manifest is
    // refused too (tests/run_safety.rs has --force over a real run).
    let (code, _, stderr) = nsp_in(
        &fx.dir,
        &[
            "run",
            &fx.p("small.json"),
            "--out",
            &fx.p("results"),
            "--cycles",
            "1",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
            "--force",
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("does not look like nsp output"), "{stderr}");
    assert_eq!(listing(&results), before);
}

/// Each case is one mistake with a subcommand other than `run` (or with
/// none): exit 2 and one `error: ` line naming every needle.
#[rstest]
#[case(&["bogus"], &["bogus"])]
#[case(&["--bogus"], &["--bogus"])]
#[case(&["rnu"], &["rnu"])]
#[case(&["inspect", "--bogus"], &["--bogus"])]
#[case(&["inspect", "--cycles", "3"], &["--cycles"])]
#[case(&["inspect", "--seed", "abc"], &["--seed", "abc"])]
#[case(&["inspect", "--seed", "-1"], &["--seed", "-1"])]
#[case(&["inspect", "--seed"], &["--seed"])]
#[case(&["inspect", "{F}/nonexistent.json"], &["nonexistent.json"])]
#[case(&["inspect", "{F}/a_dir.json"], &["a_dir.json", "directory"])]
#[case(&["inspect", "{F}/small.json", "{F}/small.json"], &["unexpected argument"])]
#[case(&["inspect", "{F}/bad.json"], &["links[2].to", "visul"])]
#[case(&["inspect", "{F}/empty.json"], &["not valid JSON"])]
#[case(&["inspect", "{F}/binary.json"], &["not UTF-8"])]
#[case(&["inspect", "{F}/huge_area.json"], &["areas[0].size[0]"])]
#[case(&["resume"], &["CHECKPOINT"])]
#[case(&["resume", "{F}/nonexistent", "--out", "{OUT}"], &["nonexistent"])]
#[case(&["resume", "{F}/a_file", "--out", "{OUT}"], &["a_file"])]
#[case(&["resume", "{F}/not_a_checkpoint", "--out", "{OUT}"], &["not_a_checkpoint"])]
#[case(&["resume", "{F}/not_a_checkpoint", "--seed", "3"], &["--seed"])]
#[case(&["resume", "{F}/not_a_checkpoint", "--cycles", "-1"], &["--cycles"])]
#[case(&["resume", "{F}/not_a_checkpoint", "--backend", "xyz"], &["--backend"])]
#[case(&["resume", "{F}/not_a_checkpoint", "--record-every", "0"], &["checkpoint"])]
#[case(&["experiment"], &["<NAME>"])]
#[case(&["experiment", "bogus", "--out", "{OUT}"], &["bogus", "neurobot2"])]
#[case(&["experiment", "node", "--bogus"], &["--bogus"])]
#[case(&["experiment", "node", "--backend", "xyz"], &["--backend"])]
#[case(&["experiment", "node", "--quick", "-q", "--out", "{F}/a_file"], &["a_file"])]
#[case(&[
                "experiment",
                "node",
                "--quick",
                "-q",
                "--out",
                "{F}/results",
            ], &["results", "--force"])]
#[case(&["experiment", "self_org", "--set", "model.areas.nowhere.size=[20,20]", "--out", "{OUT}"], &["model.areas", "nowhere"])]
#[case(&["experiment", "self_org", "--set", "model.areas.visual.size=big", "--out", "{OUT}"], &["model.areas[1].size", "big"])]
#[case(&["experiment", "bubbles", "--set", "nope:protocol.input=1", "--out", "{OUT}"], &["nope", "bubbles_uniform"])]
#[case(&["experiment", "bubbles", "--set", "bubbles_uniform:protocol.input=\"x\"", "--out", "{OUT}"], &["protocol.input"])]
#[case(&["experiment", "neurobot1", "--set", "a=1", "--out", "{OUT}"], &["neurobot1", "takes no settings"])]
#[case(&["experiment", "neurobot2", "--set", "areas.motor.size=[17]", "--out", "{OUT}"], &["areas[2].size"])]
#[case(&["experiment", "tracing", "--set", "seed=3", "--out", "{OUT}"], &["--seed"])]
#[case(&["experiment", "node", "--set", "garbage", "--out", "{OUT}"], &["PATH=VALUE"])]
#[case(&["experiment", "node", "--set", "model[seed]=5", "--out", "{OUT}"], &["--seed"])]
#[case(&["experiment", "self_org", "--set", "protocol.epoch_sets=0", "--out", "{OUT}"], &["protocol.compare"])]
#[case(&["experiment", "bubbles", "--set", "bubbles_uniform:protocol.drift_cycles=0", "--out", "{OUT}"], &["drift_cycles"])]
#[case(&["experiment", "tracing", "--set", "areas.visual.size=[16,16]", "--out", "{OUT}"], &["retina", "alike in size"])]
#[case(&["experiment", "tracing", "--set", "cycles=0", "--out", "{OUT}"], &["cycles", "Figure 41"])]
#[case(&["experiment", "tracing", "--set", "areas[3].neuron.decay=0.5", "--out", "{OUT}"], &["areas.visual.neuron.decay", "no effect"])]
#[case(&["experiment", "tracing", "--set", "links.r2vc.classes.exc.priority=2", "--out", "{OUT}"], &["priority", "no effect"])]
#[case(&["experiment", "node", "--set", "cycles=50", "--out", "{OUT}"], &["node:cycles", "no effect"])]
#[case(&["experiment", "neurobot2", "--set", "neurobot2:cycles=50", "--out", "{OUT}"], &["cycles", "no effect"])]
#[case(&["experiment", "self_org", "--set", "model.cycles=50", "--out", "{OUT}"], &["model.cycles", "no effect"])]
#[case(&["experiment", "bubbles", "--set", "bubbles_uniform:kohonen.cycles=50", "--out", "{OUT}"], &["kohonen.cycles", "no effect"])]
#[case(&["bench", "--bogus"], &["--bogus"])]
#[case(&["bench", "--cycles", "-1"], &["--cycles", "-1"])]
#[case(&["bench", "--cycles", "0"], &["--cycles"])]
#[case(&["bench", "--warmup", "abc"], &["--warmup"])]
#[case(&["bench", "--engines", "xyz"], &["--engines"])]
#[case(&["render"], &["subcommand", "usage"])]
#[case(&["render", "bogus"], &["bogus"])]
#[case(&["render", "weights"], &["<FILE>"])]
#[case(&["render", "weights", "{F}/nonexistent.npz", "--out", "{OUT}"], &["nonexistent.npz"])]
#[case(&["render", "weights", "{F}/small.json", "--out", "{OUT}"], &["small.json"])]
#[case(&["render", "weights", "{F}/small.json", "--source", "0x3"], &["--source", "0x3"])]
#[case(&["render", "weights", "{F}/small.json", "--sink", "abc"], &["--sink", "abc"])]
fn bad_flags_of_every_other_subcommand_exit_2_with_one_line(
    #[case] args: &[&str],
    #[case] needles: &[&str],
) {
    bad(&Fixtures::new(), args, needles);
}

#[cfg(target_os = "linux")]
#[test]
fn inspect_of_a_device_exits_2_with_one_line() {
    bad(
        &Fixtures::new(),
        &["inspect", "/dev/zero"],
        &["/dev/zero", "not a regular file"],
    );
}

/// Seeds past 2^64 - 1: exit 2 before the experiment's folder is made,
/// whether the count is given (`--seeds 2`) or the experiment's default
/// (5, or its quick count under `--quick`).
#[test]
fn experiment_seeds_past_the_last_are_refused_before_anything_is_written() {
    let dir = scratch("cli-seeds");
    let last = "18446744073709551615";
    for (extra, count) in [
        (&["--quick", "--seeds", "2"][..], "2 seeds"),
        (&["--quick"], "with 2 seeds"),
        (&[], "5 seeds"),
    ] {
        let mut args = vec!["experiment", "node", "--backend", "cpu", "--seed", last];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", "eo"]);
        let (code, _, err) = nsp_in(dir.path(), &args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(count) && err.contains("2^64"), "{err}");
        assert!(
            !dir.path().join("eo").exists(),
            "{extra:?}: the refused run wrote eo/"
        );
    }
    // One seed, the last there is, runs.
    let (code, _, err) = nsp_in(
        dir.path(),
        &[
            "experiment",
            "node",
            "--quick",
            "--backend",
            "cpu",
            "--seed",
            last,
            "--seeds",
            "1",
            "--out",
            "eo",
        ],
    );
    assert_eq!(code, 0, "{err}");
}

/// A full disk on standard output (`> /dev/full`): exit 1 with one line,
/// never the panic of `println!`.
#[test]
fn a_stdout_that_cannot_take_the_output_exits_1_with_one_line() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("no /dev/full here: skipped");
        return;
    };
    let dir = scratch("cli-full");
    for args in [
        &["model", "dump"][..],
        &["inspect", "--json"],
        &["inspect"],
        &["bench", "--cycles", "1", "--warmup", "0"],
    ] {
        let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("nsp"))
            .args(args)
            .current_dir(dir.path())
            .stdout(full.try_clone().unwrap())
            .output()
            .expect("run nsp");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("cannot write to standard output"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn help_and_version_exit_0() {
    let dir = scratch("help");
    for args in [
        &["--help"][..],
        &["-h"],
        &["help"],
        &["help", "run"],
        &["run", "--help"],
        &["inspect", "--help"],
        &["resume", "--help"],
        &["experiment", "--help"],
        &["bench", "--help"],
        &["render", "weights", "--help"],
        &["--version"],
    ] {
        let (code, stdout, stderr) = nsp_in(&dir, args);
        assert_eq!(code, 0, "nsp {args:?}: {stderr}");
        assert!(!stdout.is_empty(), "nsp {args:?} printed nothing");
    }
    let (_, stdout, _) = nsp_in(&dir, &["--help"]);
    assert!(
        stdout.contains("run") && stdout.contains("inspect"),
        "{stdout}"
    );
    let (_, stdout, _) = nsp_in(&dir, &["run", "--help"]);
    for flag in [
        "--cycles",
        "--backend",
        "--seed",
        "--out",
        "--record",
        "--record-every",
        "--no-frames",
        "--force",
    ] {
        assert!(stdout.contains(flag), "run --help lacks {flag}");
    }
    assert!(listing(&dir).is_empty(), "help wrote files");
}

#[test]
fn run_inspect_and_resume_work() {
    let dir = scratch("happy");
    let out = dir.join("out");
    let (code, _, stderr) = nsp_in(
        &dir,
        &[
            "run",
            "--cycles",
            "3",
            "--backend",
            "cpu",
            "--no-frames",
            "--record",
            "all",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("panicked"));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["cycles"], 3, "{manifest}");
    assert!(out.join("record/cycles.npy").is_file());
    assert!(out.join("record/visual.output.npy").is_file());

    let (code, stdout, stderr) = nsp_in(&dir, &["inspect"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("visual"), "{stdout}");

    // Resume from a checkpoint; then a non-empty --out is refused there too.
    let a = dir.join("a");
    let (code, _, stderr) = nsp_in(
        &dir,
        &[
            "run",
            "--cycles",
            "4",
            "--checkpoint-every",
            "2",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
            "--out",
            a.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let ck = a.join("checkpoints/cycle_000002");
    assert!(ck.is_dir(), "no checkpoint at {}", ck.display());
    let b = dir.join("b");
    let (code, _, stderr) = nsp_in(
        &dir,
        &[
            "resume",
            ck.to_str().unwrap(),
            "--cycles",
            "2",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
            "--out",
            b.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(b.join("manifest.json").is_file());
    let before = listing(&b);
    let (code, _, stderr) = nsp_in(
        &dir,
        &[
            "resume",
            ck.to_str().unwrap(),
            "--cycles",
            "2",
            "--backend",
            "cpu",
            "-q",
            "--out",
            b.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("error: ") && stderr.contains("not empty"),
        "{stderr}"
    );
    assert_eq!(listing(&b), before);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An `--out` whose name is not UTF-8 runs (the lock file's record of the
/// command line panicked on it).
#[cfg(unix)]
#[test]
fn an_output_folder_whose_name_is_not_utf8_works() {
    use std::os::unix::ffi::OsStrExt;
    let dir = scratch("cli-non-utf8");
    let out = dir
        .path()
        .join(std::ffi::OsStr::from_bytes(b"run-\xff\xfe"));
    let st = std::process::Command::new(assert_cmd::cargo::cargo_bin("nsp"))
        .args([
            "run",
            "--cycles",
            "3",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(out.join("manifest.json").is_file());
}

/// `--set` runs an experiment on a changed configuration: the change
/// reaches the run (thesis_calibration's scale factor follows the sheet's
/// fan-in; self_org's cortex has 20 x 20 nodes) and the report says what
/// was run.
#[test]
fn experiment_set_changes_the_configuration_it_runs() {
    let dir = scratch("experiment-set");
    let run = |extra: &[&str], out: &str| -> serde_json::Value {
        let mut args = vec!["experiment"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--seeds", "1", "--backend", "cpu", "-q", "--out", out]);
        let (code, _, err) = nsp_in(&dir, &args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_slice(&std::fs::read(dir.join(out).join("report.json")).unwrap()).unwrap()
    };
    let base = run(&["thesis_calibration"], "tc");
    let wide = run(
        &[
            "thesis_calibration",
            "--set",
            "links.r2vc.connectivity.range=3.0",
        ],
        "tc-wide",
    );
    let (a, b) = (
        base["scale_factor"].as_f64().unwrap(),
        wide["scale_factor"].as_f64().unwrap(),
    );
    assert!(a > 0.0 && b > 0.0 && (a - b).abs() > 1e-3 * a, "{a} {b}");
    assert_eq!(
        wide["settings"][0],
        "thesis_calibration:links.r2vc.connectivity.range=3.0"
    );
    let so = run(
        &["self_org", "--set", "model.areas.visual.size=[20,20]"],
        "so",
    );
    let shape = so["data"]["files"]["net_input.npy"].as_str().unwrap();
    assert!(shape.contains("[2, 16, 400]"), "{shape}");
    // A setting only the run can find wrong (no link for the node to
    // read) is the setting's fault: exit 2 and one error line, no panic.
    let (code, _, err) = nsp_in(
        &dir,
        &[
            "experiment",
            "node",
            "--set",
            "links=[]",
            "--quick",
            "-q",
            "--out",
            "node",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: with --set node:links=[]"), "{err}");
}

/// Later seeds draw their figures in a scratch folder under the system's
/// temporary folder: none is left once the run ends.
#[test]
fn later_seeds_leave_no_scratch_folder() {
    let dir = scratch("cli-scratch");
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let out = nsp_cmd(dir.path())
        .env("TMPDIR", &tmp)
        .args([
            "experiment",
            "node",
            "--quick",
            "--backend",
            "cpu",
            "--seeds",
            "2",
            "--out",
            "eo",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let left: Vec<_> = std::fs::read_dir(&tmp).unwrap().collect();
    assert!(left.is_empty(), "left in TMPDIR: {left:?}");
}
