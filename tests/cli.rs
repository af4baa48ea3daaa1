//! The command line under bad flags: every subcommand, every flag, each
//! mistake gives exit code 2 and one clear `error: ` line on stderr, no
//! panic, and writes nothing. Plus `--help` / `--version` (exit 0) and the
//! happy paths of `run`, `inspect` and `resume`.

mod common;

use common::cli::{listing, scratch as scratch_dir};
use std::path::{Path, PathBuf};
use std::process::Command;

fn nsp_in(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .expect("run nsp");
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
    dir: PathBuf,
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
/// fresh output path) and checks: exit 2, one `error: ` line that contains
/// every `needles` item, no panic, nothing on stdout, `{OUT}` not created.
fn bad(fx: &Fixtures, args: &[&str], needles: &[&str]) -> Result<(), String> {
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
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let before = listing(&fx.dir);
    let (code, stdout, stderr) = nsp_in(&fx.dir, &argv);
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
    if !stdout.is_empty() {
        return Err(format!("{what}: printed to stdout: {stdout:?}"));
    }
    if out.exists() {
        return Err(format!("{what}: created {}", out.display()));
    }
    if listing(&fx.dir) != before {
        return Err(format!("{what}: changed the fixtures directory"));
    }
    Ok(())
}

fn check_all(fx: &Fixtures, cases: &[(&[&str], &[&str])]) {
    let problems: Vec<String> = cases
        .iter()
        .filter_map(|(args, needles)| bad(fx, args, needles).err())
        .collect();
    assert!(
        problems.is_empty(),
        "{} of {} cases failed:\n{}",
        problems.len(),
        cases.len(),
        problems.join("\n")
    );
}

#[test]
fn bad_run_flags_exit_2_with_one_line() {
    let fx = Fixtures::new();
    let usual: &[&[&str]] = &[
        &["--out", "{OUT}"],
        &["--backend", "cpu"],
        &["--no-frames"],
        &["-q"],
    ];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        let mut v = vec!["run"];
        v.extend_from_slice(extra);
        v
    };
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (with(&["--bogus"]), &["--bogus"]),
        (with(&["--cycle", "3"]), &["--cycle", "--cycles"]),
        (with(&["--cycles", "-1"]), &["--cycles", "-1"]),
        (with(&["--cycles", "abc"]), &["--cycles", "abc"]),
        (with(&["--cycles", "1.5"]), &["--cycles"]),
        (with(&["--cycles", ""]), &["--cycles"]),
        (
            with(&["--cycles", "99999999999999999999999"]),
            &["--cycles", "too large"],
        ),
        (with(&["--cycles"]), &["--cycles"]),
        (
            with(&["--backend", "xyz"]),
            &["--backend", "auto, gpu, cpu"],
        ),
        (with(&["--backend", "CPU"]), &["--backend"]),
        (with(&["--backend"]), &["--backend"]),
        (with(&["--seed", "-1"]), &["--seed", "-1"]),
        (
            with(&["--seed", "18446744073709551616"]),
            &["--seed", "too large"],
        ),
        (with(&["--seed", "1e3"]), &["--seed"]),
        (
            with(&["--record-every", "0"]),
            &["--record-every", "at least 1"],
        ),
        (with(&["--record-every", "-3"]), &["--record-every"]),
        (with(&["--record-every", "x"]), &["--record-every"]),
        (
            with(&["--checkpoint-every", "0"]),
            &["--checkpoint-every", "at least 1"],
        ),
        (with(&["--checkpoint-every", "-2"]), &["--checkpoint-every"]),
        (
            with(&["--record", "visul"]),
            &["--record", "visul", "visual"],
        ),
        (
            with(&["--record", "visual.outpt"]),
            &["--record", "outpt", "output"],
        ),
        (
            with(&["--record", "visual.output,motr"]),
            &["--record", "motr"],
        ),
        (with(&["--record", "all.output"]), &["--record", "all"]),
        (with(&["--record", ".output"]), &["--record"]),
        (with(&["--record"]), &["--record"]),
        (with(&["--quiet=yes"]), &["--quiet"]),
        (with(&["-x"]), &["-x"]),
        (with(&["{F}/nonexistent.json"]), &["nonexistent.json"]),
        (with(&["{F}/a_dir.json"]), &["a_dir.json", "directory"]),
        (
            with(&["{F}/small.json", "{F}/small.json"]),
            &["unexpected argument"],
        ),
        (with(&["{F}/bad.json"]), &["links[2].to", "visul", "visual"]),
        (with(&["{F}/empty.json"]), &["not valid JSON", "line 1"]),
        (
            with(&["{F}/truncated.json"]),
            &["areas[1]", "not valid JSON", "EOF"],
        ),
        (with(&["{F}/binary.json"]), &["name", "not UTF-8"]),
        (with(&["{F}/huge_area.json"]), &["areas[0].size[0]"]),
        (
            with(&["--out", "{F}/a_file"]),
            &["--out", "a_file", "not a directory"],
        ),
        (with(&["--out", "{F}/a_file/sub"]), &["--out", "a_file"]),
    ];
    // Every case also carries the usual flags (those it is not about), so
    // a case that wrongly succeeded would write {OUT}.
    let cases: Vec<(Vec<&str>, &[&str])> = cases
        .into_iter()
        .map(|(mut args, needles)| {
            let mut prefix: Vec<&str> = Vec::new();
            for flag in usual {
                if !args.contains(&flag[0]) {
                    prefix.extend_from_slice(flag);
                }
            }
            args.splice(1..1, prefix);
            (args, needles)
        })
        .collect();
    let refs: Vec<(&[&str], &[&str])> = cases.iter().map(|(a, n)| (a.as_slice(), *n)).collect();
    check_all(&fx, &refs);
}

#[test]
fn a_non_empty_out_without_force_is_refused_and_left_untouched() {
    let fx = Fixtures::new();
    let results = fx.dir.join("results");
    let before = listing(&results);
    let r = bad(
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
    assert_eq!(r, Ok(()));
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

#[test]
fn bad_flags_of_every_other_subcommand_exit_2_with_one_line() {
    let fx = Fixtures::new();
    let cases: &[(&[&str], &[&str])] = &[
        (&["bogus"], &["bogus"]),
        (&["--bogus"], &["--bogus"]),
        (&["rnu"], &["rnu"]),
        (&["inspect", "--bogus"], &["--bogus"]),
        (&["inspect", "--cycles", "3"], &["--cycles"]),
        (&["inspect", "--seed", "abc"], &["--seed", "abc"]),
        (&["inspect", "--seed", "-1"], &["--seed", "-1"]),
        (&["inspect", "--seed"], &["--seed"]),
        (&["inspect", "{F}/nonexistent.json"], &["nonexistent.json"]),
        (&["inspect", "{F}/a_dir.json"], &["a_dir.json", "directory"]),
        (
            &["inspect", "{F}/small.json", "{F}/small.json"],
            &["unexpected argument"],
        ),
        (&["inspect", "{F}/bad.json"], &["links[2].to", "visul"]),
        (&["inspect", "{F}/empty.json"], &["not valid JSON"]),
        (&["inspect", "{F}/binary.json"], &["not UTF-8"]),
        (&["inspect", "{F}/huge_area.json"], &["areas[0].size[0]"]),
        (&["resume"], &["CHECKPOINT"]),
        (
            &["resume", "{F}/nonexistent", "--out", "{OUT}"],
            &["nonexistent"],
        ),
        (&["resume", "{F}/a_file", "--out", "{OUT}"], &["a_file"]),
        (
            &["resume", "{F}/not_a_checkpoint", "--out", "{OUT}"],
            &["not_a_checkpoint"],
        ),
        (
            &["resume", "{F}/not_a_checkpoint", "--seed", "3"],
            &["--seed"],
        ),
        (
            &["resume", "{F}/not_a_checkpoint", "--cycles", "-1"],
            &["--cycles"],
        ),
        (
            &["resume", "{F}/not_a_checkpoint", "--backend", "xyz"],
            &["--backend"],
        ),
        (
            &["resume", "{F}/not_a_checkpoint", "--record-every", "0"],
            &["checkpoint"],
        ),
    ];
    check_all(&fx, cases);
    let more: &[(&[&str], &[&str])] = &[
        (&["experiment"], &["<NAME>"]),
        (
            &["experiment", "bogus", "--out", "{OUT}"],
            &["bogus", "neurobot2"],
        ),
        (&["experiment", "node", "--bogus"], &["--bogus"]),
        (&["experiment", "node", "--backend", "xyz"], &["--backend"]),
        (
            &["experiment", "node", "--quick", "-q", "--out", "{F}/a_file"],
            &["a_file"],
        ),
        (
            &[
                "experiment",
                "node",
                "--quick",
                "-q",
                "--out",
                "{F}/results",
            ],
            &["results", "--force"],
        ),
        (&["bench", "--bogus"], &["--bogus"]),
        (&["bench", "--cycles", "-1"], &["--cycles", "-1"]),
        (&["bench", "--cycles", "0"], &["--cycles"]),
        (&["bench", "--warmup", "abc"], &["--warmup"]),
        (&["bench", "--engines", "xyz"], &["--engines"]),
        (&["render"], &["subcommand", "usage"]),
        (&["render", "bogus"], &["bogus"]),
        (&["render", "weights"], &["<FILE>"]),
        (
            &["render", "weights", "{F}/nonexistent.npz", "--out", "{OUT}"],
            &["nonexistent.npz"],
        ),
        (
            &["render", "weights", "{F}/small.json", "--out", "{OUT}"],
            &["small.json"],
        ),
        (
            &["render", "weights", "{F}/small.json", "--source", "0x3"],
            &["--source", "0x3"],
        ),
        (
            &["render", "weights", "{F}/small.json", "--sink", "abc"],
            &["--sink", "abc"],
        ),
    ];
    check_all(&fx, more);
    #[cfg(target_os = "linux")]
    check_all(
        &fx,
        &[(
            &["inspect", "/dev/zero"],
            &["/dev/zero", "not a regular file"],
        )],
    );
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

/// A fresh, empty scratch directory for this binary.
fn scratch(tag: &str) -> std::path::PathBuf {
    scratch_dir(&format!("cli-{tag}"))
}
