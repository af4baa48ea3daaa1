//! Nothing lost (docs/reliability.md): `resume` never removes its source,
//! `--force` removes only nsp's own files and refuses system, home and
//! non-nsp directories, one writer per output directory, SIGINT/SIGTERM end
//! a run cleanly, a write error leaves consistent recordings, and the
//! numeric guard names the first bad cycle and never checkpoints a NaN.

mod common;

use common::cli::scratch;
use nsp::record::npy::read_npy;
use rstest::rstest;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const NSP: &str = env!("CARGO_BIN_EXE_nsp");

/// The built `nsp` (through `assert_cmd`), run in `dir`.
fn nsp_cmd(dir: &Path) -> assert_cmd::Command {
    let mut c = assert_cmd::Command::cargo_bin("nsp").expect("the nsp binary");
    c.current_dir(dir);
    c
}

fn nsp_in(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = nsp_cmd(dir).args(args).output().expect("run nsp");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A child process killed when dropped, so a failing test leaves no run
/// behind filling the disk.
struct Running(Option<Child>);

impl Running {
    fn id(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn spawn_in(dir: &Path, args: &[&str]) -> Running {
    Running(Some(
        Command::new(NSP)
            .args(args)
            .current_dir(dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn nsp"),
    ))
}

/// Every file under `dir` with its bytes: to show a tree untouched.
fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
                out.insert(p, Vec::new());
            } else {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Frame counts of every recording; all must equal `cycles.npy`'s.
fn frame_counts(record: &Path) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    for e in std::fs::read_dir(record).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if !name.ends_with(".npy") {
            continue; // a user's file, or a temporary one (see temp_files)
        }
        let frames = if name == "cycles.npy" {
            read_npy::<i64>(&p).unwrap().shape[0]
        } else {
            let a = read_npy::<f32>(&p).unwrap();
            assert_eq!(a.data.len(), a.shape.iter().product::<usize>(), "{name}");
            a.shape[0]
        };
        counts.insert(name, frames);
    }
    counts
}

fn assert_consistent(record: &Path) -> usize {
    let counts = frame_counts(record);
    let cycles = counts["cycles.npy"];
    for (name, n) in &counts {
        assert_eq!(
            *n, cycles,
            "{name} has {n} frames, cycles.npy {cycles}: {counts:?}"
        );
    }
    cycles
}

fn temp_files(dir: &Path) -> Vec<PathBuf> {
    contents(dir)
        .into_keys()
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.contains(".tmp")
        })
        .collect()
}

/// Waits (bounded) until `cond` holds.
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Running, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

/// Waits for a child with a bound; its exit code and stderr.
fn finish(mut running: Running) -> (i32, String) {
    let mut child = running.0.take().expect("a running child");
    let t = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code().unwrap_or(-1), err);
        }
        if t.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("nsp did not end within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn run_with_checkpoints(dir: &Path, out: &str) {
    let (code, err) = nsp_in(
        dir,
        &[
            "run",
            "--cycles",
            "100",
            "--checkpoint-every",
            "50",
            "--record",
            "visual",
            "--no-frames",
            "--backend",
            "cpu",
            "-q",
            "--out",
            out,
        ],
    );
    assert_eq!(code, 0, "{err}");
}

#[test]
fn resume_without_out_writes_beside_the_run_and_keeps_it() {
    let dir = scratch("resume");
    run_with_checkpoints(&dir, "nsp-out");
    let before = contents(&dir.join("nsp-out"));
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            "nsp-out/checkpoints/cycle_000050",
            "--backend",
            "cpu",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("resuming"),
        "the resume says what it does: {err}"
    );
    assert_eq!(
        contents(&dir.join("nsp-out")),
        before,
        "the resumed run was changed"
    );
    let new = dir.join("nsp-out-resumed-000050");
    let m = manifest(&new);
    assert_eq!(m["status"], "completed");
    assert_eq!(m["start_cycle"], 50);
    assert_eq!(m["cycles"], 50);
    let from = PathBuf::from(m["resumed_from"].as_str().unwrap());
    assert!(
        from.join("checkpoint.json").is_file(),
        "resumed_from {from:?} must exist"
    );
    assert_eq!(assert_consistent(&new.join("record")), 50);
    // A second resume of the same checkpoint takes the next free name.
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            "nsp-out/checkpoints/cycle_000050",
            "-q",
            "--no-frames",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("nsp-out-resumed-000050-2/manifest.json").is_file());
    assert_eq!(contents(&dir.join("nsp-out")), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_into_the_run_that_holds_the_checkpoint_is_refused() {
    let dir = scratch("resume-into");
    run_with_checkpoints(&dir, "run");
    let before = contents(&dir);
    for out in [
        "run",
        "run/checkpoints",
        "run/checkpoints/cycle_000050",
        "./run/../run",
    ] {
        for force in [false, true] {
            let mut args = vec!["resume", "run/checkpoints/cycle_000050", "-q", "--out", out];
            if force {
                args.push("--force");
            }
            let (code, err) = nsp_in(&dir, &args);
            assert_eq!(code, 2, "--out {out} force {force}: {err}");
            assert!(err.contains("holds the checkpoint"), "{err}");
            assert_eq!(
                contents(&dir),
                before,
                "--out {out} force {force} changed files"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resuming_the_last_checkpoint_without_cycles_says_what_to_do() {
    let dir = scratch("resume-end");
    run_with_checkpoints(&dir, "run");
    let before = contents(&dir);
    let (code, err) = nsp_in(&dir, &["resume", "run/checkpoints/cycle_000100", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--cycles") && err.contains("nothing is left"),
        "{err}"
    );
    assert_eq!(contents(&dir), before);
    // Cycles past 2^64 - 1: refused, not wrapped round to a run of none.
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            "run/checkpoints/cycle_000100",
            "--cycles",
            "18446744073709551615",
            "-q",
            "--out",
            "past",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--cycles") && err.contains("2^64"), "{err}");
    assert_eq!(contents(&dir), before);
    // With --cycles it continues, and its own end is where the next resume
    // of its checkpoints finishes.
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            "run/checkpoints/cycle_000100",
            "--cycles",
            "20",
            "-q",
            "--no-frames",
            "--checkpoint-every",
            "10",
            "--out",
            "more",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(manifest(&dir.join("more"))["model"]["cycles"], 120);
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            "more/checkpoints/cycle_000110",
            "-q",
            "--no-frames",
            "--out",
            "rest",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(manifest(&dir.join("rest"))["cycles"], 10);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn force_removes_only_what_nsp_wrote() {
    let dir = scratch("force");
    let args = [
        "run",
        "--cycles",
        "40",
        "--checkpoint-every",
        "20",
        "--record",
        "visual",
        "--backend",
        "cpu",
        "-q",
        "--out",
        "out",
    ];
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 0, "{err}");
    let out = dir.join("out");
    let mine = [
        "notes.txt",
        "record/analysis.csv",
        "record/visual.output.npy.bak",
        "frames/holiday.jpg",
        "figures/my_plot.png",
        "links/final/README",
        "checkpoints/keep/checkpoint.json",
        "subdir/manifest.json",
        // Hidden names like nsp's temporary ones (`.NAME.tmpPID`), but a
        // user's: no process id, nothing before `.tmp`, or a target nsp
        // never writes.
        ".notes.tmp",
        ".tmp",
        "record/.x.tmp",
        "figures/.draft.tmp",
        "record/.analysis.csv.tmp123",
    ];
    for (k, f) in mine.iter().enumerate() {
        let p = out.join(f);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, format!("user data {k}")).unwrap();
    }
    // A temporary file an interrupted nsp left beside one of its files.
    let leftover = out.join("record/.visual.output.npy.tmp99999");
    std::fs::write(&leftover, "half-written").unwrap();
    let mut force = args.to_vec();
    force.push("--force");
    force[2] = "30";
    let (code, err) = nsp_in(&dir, &force);
    assert_eq!(code, 0, "{err}");
    assert!(!leftover.exists(), "nsp's own temporary file stayed");
    for (k, f) in mine.iter().enumerate() {
        assert_eq!(
            std::fs::read_to_string(out.join(f)).unwrap_or_default(),
            format!("user data {k}"),
            "{f} was removed or changed"
        );
    }
    // nsp's own files of the first run are gone: the 40-cycle checkpoint.
    assert!(!out.join("checkpoints/cycle_000040").exists());
    assert_eq!(manifest(&out)["cycles"], 30);
    assert_eq!(assert_consistent(&out.join("record")), 30);
    // A user's file inside a checkpoint folder: refused before anything
    // is removed (a new checkpoint could not take that folder's place).
    std::fs::write(out.join("checkpoints/cycle_000020/my_note.txt"), "mine").unwrap();
    let before = contents(&dir);
    let (code, err) = nsp_in(&dir, &force);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("my_note.txt"), "{err}");
    assert_eq!(contents(&dir), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_experiment_writes_every_seeds_data_and_force_replaces_only_that() {
    let dir = scratch("experiment-data");
    let args = [
        "experiment",
        "tracing",
        "--quick",
        "--seeds",
        "2",
        "--backend",
        "cpu",
        "--out",
        "out",
    ];
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 0, "{err}");
    let out = dir.join("out");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["data"]["dir"], "data/seed_1991");
    let files: Vec<String> = report["data"]["files"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    // One retina (the arm moves alike in every condition) and six
    // conditions' activations.
    assert_eq!(files.len(), 7, "{files:?}");
    for seed in ["seed_1991", "seed_1992"] {
        for f in &files {
            let a = nsp::record::npy::read_npy::<f32>(&out.join("data").join(seed).join(f));
            assert!(a.is_ok_and(|a| a.shape.len() == 2), "{seed}/{f}");
        }
    }
    let mine = [
        "data/notes.txt",
        "data/seed_1991/mine.csv",
        "data/seed_1991/my_analysis.npy",
    ];
    for f in mine {
        std::fs::write(out.join(f), "user data").unwrap();
    }
    let again = [
        "experiment",
        "tracing",
        "--quick",
        "--seed",
        "5",
        "--seeds",
        "1",
        "--backend",
        "cpu",
        "--out",
        "out",
        "--force",
    ];
    let (code, err) = nsp_in(&dir, &again);
    assert_eq!(code, 0, "{err}");
    for f in mine {
        assert_eq!(
            std::fs::read_to_string(out.join(f)).unwrap(),
            "user data",
            "{f}"
        );
    }
    // The earlier run's arrays are gone, the new seed's are there.
    assert!(!out.join("data/seed_1992").exists());
    assert!(!out.join("data/seed_1991").join(&files[0]).exists());
    assert!(out.join("data/seed_5").join(&files[0]).exists());
    // A seed folder that links elsewhere: refused, nothing removed there.
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(elsewhere.join(&files[0]), "user data").unwrap();
    std::fs::remove_dir_all(out.join("data/seed_5")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("data/seed_5")).unwrap();
    let (code, err) = nsp_in(&dir, &again);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(
        std::fs::read_to_string(elsewhere.join(&files[0])).unwrap(),
        "user data"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every file below `dir` (its relative path) with its bytes, leaving out
/// the folder `skip` and nsp's lock file.
fn files_below(dir: &Path, skip: &str) -> BTreeMap<PathBuf, Vec<u8>> {
    contents(dir)
        .into_iter()
        .filter_map(|(p, bytes)| {
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            let skipped = rel.starts_with(skip) || rel.ends_with(".nsp.lock");
            (!skipped && p.is_file()).then_some((rel, bytes))
        })
        .collect()
}

#[test]
fn a_run_that_fails_or_is_killed_keeps_the_output_it_replaces() {
    let dir = scratch("previous");
    let out = dir.join("out");
    run_with_checkpoints(&dir, "out");
    let earlier = files_below(&out, ".nsp-previous");
    assert!(earlier.len() > 20, "{}", earlier.len());
    let kept = out.join(".nsp-previous");
    // A run that fails (the numeric guard) under --force: the earlier
    // output is kept, byte for byte, and stderr says where.
    let bad = dir.join("overflow.json");
    let text = OVERFLOW.replace("GAIN", "1e37").replace("PERIOD", "20");
    std::fs::write(&bad, text).unwrap();
    let failing = [
        "run",
        bad.to_str().unwrap(),
        "--cycles",
        "200",
        "--backend",
        "cpu",
        "-q",
        "--no-frames",
        "--force",
        "--out",
        "out",
    ];
    let (code, err) = nsp_in(&dir, &failing);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(".nsp-previous"), "{err}");
    assert_eq!(manifest(&out)["status"], "failed");
    assert_eq!(files_below(&kept, "-"), earlier);
    // A run killed outright (SIGKILL) under --force: still kept; the
    // failed run's partial output is what it replaced.
    let mut long = LONG.to_vec();
    long.extend(["--force", "--out", "out"]);
    let long_run_stopped_by = |sig: &str| {
        let child = spawn_in(&dir, &long);
        let cycles = out.join("record/cycles.npy");
        // Its own recording, not one an earlier run left: it holds the
        // lock and has written its manifest after setting that aside.
        let holder = format!("pid {} ", child.id());
        wait_for("the run to start recording", || {
            let lock = std::fs::read_to_string(out.join(".nsp.lock")).unwrap_or_default();
            let running = std::fs::read_to_string(out.join("manifest.json"))
                .is_ok_and(|m| m.contains("\"running\""));
            lock.starts_with(&holder)
                && running
                && read_npy::<i64>(&cycles).is_ok_and(|c| c.shape[0] > 10)
        });
        signal(&child, sig);
        finish(child)
    };
    long_run_stopped_by("-KILL");
    assert_eq!(manifest(&out)["status"], "running");
    assert_eq!(files_below(&kept, "-"), earlier);
    // Killed before it wrote its own manifest (or the disk was full): the
    // directory is still nsp output by the one set aside, and a file of
    // the user's at the top does not change that.
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    // Interrupted (SIGINT): it ended with output of its own, to resume
    // from, yet the earlier output is kept until a run completes.
    let (code, err) = long_run_stopped_by("-INT");
    assert_eq!(code, 130, "{err}");
    assert!(
        err.contains(".nsp-previous") && err.contains("until the next run"),
        "{err}"
    );
    assert_eq!(manifest(&out)["status"], "interrupted");
    assert_eq!(files_below(&kept, "-"), earlier);
    // A manifest at the top that nsp did not write is refused even so.
    let interrupted = std::fs::read(out.join("manifest.json")).unwrap();
    std::fs::write(out.join("manifest.json"), r#"{"name": "my web app"}"#).unwrap();
    let (code, err) = nsp_in(&dir, &failing);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("does not look like nsp output"), "{err}");
    std::fs::write(out.join("manifest.json"), interrupted).unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    // A checkpoint of the earlier output resumes beside the directory, not
    // inside the one a later run replaces.
    let ck = kept.join("checkpoints/cycle_000050");
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            ck.to_str().unwrap(),
            "--cycles",
            "5",
            "-q",
            "--no-frames",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        manifest(&dir.join("out-previous-resumed-000050"))["cycles"],
        5
    );
    assert_eq!(files_below(&kept, "-"), earlier);
    // The next run, as stderr said, keeps the interrupted run's output
    // (resumable) in place of the older one, here when it fails.
    let (code, err) = nsp_in(&dir, &failing);
    assert_eq!(code, 1, "{err}");
    assert_eq!(manifest(&kept)["status"], "interrupted");
    assert!(kept.join("checkpoints").is_dir());
    // A run that completes: the earlier output goes.
    let (code, err) = nsp_in(
        &dir,
        &[
            "run",
            "--cycles",
            "10",
            "--backend",
            "cpu",
            "-q",
            "--no-frames",
            "--force",
            "--out",
            "out",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        !kept.exists(),
        "the earlier output stayed after a completed run"
    );
    assert_eq!(manifest(&out)["cycles"], 10);
    assert!(!out.join("record").exists() && !out.join("checkpoints").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_experiment_killed_under_force_keeps_the_output_it_replaces() {
    let dir = scratch("previous-experiment");
    let out = dir.join("out");
    let quick = [
        "experiment",
        "tracing",
        "--quick",
        "--seeds",
        "1",
        "--backend",
        "cpu",
        "-q",
        "--out",
        "out",
    ];
    let (code, err) = nsp_in(&dir, &quick);
    assert_eq!(code, 0, "{err}");
    let earlier = files_below(&out, ".nsp-previous");
    assert!(earlier.contains_key(Path::new("report.json")));
    let full = [
        "experiment",
        "tracing",
        "--seeds",
        "5",
        "--backend",
        "cpu",
        "-q",
        "--out",
        "out",
    ];
    let child = spawn_in(&dir, &[&full[..], &["--force"]].concat());
    wait_for("the experiment to start", || {
        out.join(".nsp-previous/report.json").exists()
            && std::fs::read_to_string(out.join("manifest.json"))
                .is_ok_and(|m| m.contains("running"))
    });
    signal(&child, "-KILL");
    let _ = finish(child);
    let kept = out.join(".nsp-previous");
    assert_eq!(files_below(&kept, "-"), earlier);
    // Without --force, a folder holding an earlier output set aside is
    // still refused.
    let (code, err) = nsp_in(&dir, &full);
    assert_eq!(code, 2, "{err}");
    assert_eq!(files_below(&kept, "-"), earlier);
    let (code, err) = nsp_in(&dir, &[&quick[..], &["--seed", "7", "--force"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(!kept.exists());
    assert!(out.join("data/seed_7").is_dir() && !out.join("data/seed_1991").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A working directory `a/b` under `dir` whose parent holds a manifest, a
/// "home" that looks like nsp output, and a user's directory with a GIF.
fn force_fixtures(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let work = dir.join("a/b");
    std::fs::create_dir_all(&work).unwrap();
    // A "home" that looks like nsp output is still never cleared.
    let home = dir.join("home");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::write(home.join("manifest.json"), "{}").unwrap();
    std::fs::write(home.join("animation.gif"), "mine").unwrap();
    std::fs::write(dir.join("a/manifest.json"), "{}").unwrap();
    let user = dir.join("user");
    std::fs::create_dir_all(&user).unwrap();
    std::fs::write(user.join("animation.gif"), "mine").unwrap();
    (work, home, user)
}

/// Each case is an `--out` that `--force` must never clear (`{HOME}` and
/// `{USER}` stand for the fixtures' home and user directories): exit 2
/// naming why, and no file changed.
#[rstest]
#[case::root("/", "root")]
#[case::home("{HOME}", "home")]
#[case::parent("..", "current directory")]
#[case::grandparent("../..", "current directory")]
#[case::not_nsp_output("{USER}", "does not look like nsp output")]
fn force_refuses_root_home_parents_and_directories_that_are_not_nsp_output(
    #[case] out: &str,
    #[case] why: &str,
) {
    let dir = scratch("force-refuse");
    let (work, home, user) = force_fixtures(&dir);
    let before = contents(&dir);
    let out = out
        .replace("{HOME}", home.to_str().unwrap())
        .replace("{USER}", user.to_str().unwrap());
    nsp_cmd(&work)
        .args([
            "run",
            "--cycles",
            "2",
            "-q",
            "--no-frames",
            "--force",
            "--out",
            &out,
        ])
        .env("HOME", &home)
        .assert()
        .code(2)
        .stderr(predicates::str::contains(why));
    assert_eq!(contents(&dir), before, "--out {out} changed files");
}

#[test]
fn force_over_an_empty_directory_without_a_manifest_is_fine() {
    let dir = scratch("force-empty");
    let (work, _, _) = force_fixtures(&dir);
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, err) = nsp_in(
        &work,
        &[
            "run",
            "--cycles",
            "2",
            "-q",
            "--no-frames",
            "--force",
            "--out",
            empty.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
}

/// Long enough never to end by itself within a test (about 20 minutes),
/// recording every stage of every area every 4th cycle (a few MB a second).
const LONG: &[&str] = &[
    "run",
    "--cycles",
    "2000000",
    "--backend",
    "cpu",
    "--no-frames",
    "-q",
    "--record",
    "all",
    "--record-every",
    "4",
];

fn long_run(dir: &Path, out: &str) -> Running {
    let mut args = LONG.to_vec();
    args.extend(["--out", out]);
    let child = spawn_in(dir, &args);
    let lock = dir.join(out).join(".nsp.lock");
    let cycles = dir.join(out).join("record/cycles.npy");
    wait_for("the run to start recording", || {
        lock.exists() && read_npy::<i64>(&cycles).is_ok_and(|c| c.shape[0] > 10)
    });
    child
}

#[test]
fn a_second_writer_into_a_directory_in_use_fails_at_once() {
    let dir = scratch("lock");
    let first = long_run(&dir, "out");
    for force in [false, true] {
        let mut args = vec!["run", "--cycles", "5", "-q", "--no-frames", "--out", "out"];
        if force {
            args.push("--force");
        }
        let t = Instant::now();
        let (code, err) = nsp_in(&dir, &args);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("in use") && err.contains(&format!("pid {}", first.id())),
            "{err}"
        );
        assert!(t.elapsed() < Duration::from_secs(20), "it waited");
    }
    signal(&first, "-TERM");
    let (code, err) = finish(first);
    assert_eq!(code, 143, "SIGTERM gives 143: {err}");
    let out = dir.join("out");
    assert!(
        !out.join(".nsp.lock").exists(),
        "the lock file is removed at the end"
    );
    assert_eq!(manifest(&out)["status"], "interrupted");
    // A lock file left by a dead process does not stop the next run.
    std::fs::write(out.join(".nsp.lock"), "pid 999999999 (`nsp run`)\n").unwrap();
    let (code, err) = nsp_in(
        &dir,
        &[
            "run",
            "--cycles",
            "5",
            "-q",
            "--no-frames",
            "--force",
            "--out",
            "out",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(manifest(&out)["status"], "completed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigint_stops_after_the_current_cycle_and_leaves_a_whole_run() {
    let dir = scratch("sigint");
    let child = long_run(&dir, "out");
    signal(&child, "-INT");
    let (code, err) = finish(child);
    assert_eq!(code, 130, "{err}");
    assert!(err.contains("nsp resume"), "says how to continue: {err}");
    let out = dir.join("out");
    let m = manifest(&out);
    assert_eq!(m["status"], "interrupted", "{m}");
    assert_eq!(m["interrupted"], true);
    assert_eq!(m["signal"], 2);
    let last = m["last_cycle"].as_u64().unwrap();
    let frames = assert_consistent(&out.join("record"));
    let cycles = read_npy::<i64>(&out.join("record/cycles.npy"))
        .unwrap()
        .data;
    assert_eq!(
        frames as u64,
        last / 4 + 1,
        "every recorded cycle up to the stop is kept"
    );
    assert_eq!(*cycles.last().unwrap() as u64, last - last % 4);
    assert_eq!(m["cycles"].as_u64().unwrap(), last + 1);
    assert!(temp_files(&out).is_empty(), "{:?}", temp_files(&out));
    assert!(out.join("links/final").is_dir());
    // The checkpoint written at the stop continues the run.
    let ck = m["resume_from"].as_str().unwrap().to_string();
    let (code, err) = nsp_in(
        &dir,
        &[
            "resume",
            &ck,
            "--cycles",
            "3",
            "-q",
            "--no-frames",
            "--out",
            "next",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        manifest(&dir.join("next"))["start_cycle"].as_u64(),
        Some(last + 1)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A model whose recording grows fast: a 64x64 area fed one to one.
const WIDE: &str = r#"{
  "name": "wide",
  "areas": [
    {"name": "input", "size": [64, 64], "kind": "input"},
    {"name": "sheet", "size": [64, 64]}
  ],
  "links": [{"name": "is", "from": "input", "to": "sheet", "connectivity": {"type": "one_to_one"},
             "classes": [{"name": "exc"}]}],
  "world": {"oscillators": [{"area": "input", "period": 10}]}
}"#;

/// Runs the WIDE model under a 1 MiB file size limit in `dir/out`, the
/// fault a full disk gives the big files first; `shell_ignores` also has
/// the shell ignore SIGXFSZ. Exit code and stderr.
fn run_wide_under_a_size_limit(dir: &Path, shell_ignores: bool) -> (Option<i32>, String) {
    std::fs::write(dir.join("wide.json"), WIDE).unwrap();
    let trap = if shell_ignores { "trap '' XFSZ; " } else { "" };
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "{trap}ulimit -f 1024; exec {NSP} run wide.json --cycles 500 --record all --no-frames -q --backend cpu --out out"
        ))
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_write_error_leaves_recordings_that_agree() {
    let dir = scratch("efbig");
    let (code, err) = run_wide_under_a_size_limit(&dir, true);
    assert_eq!(code, Some(1), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_default();
    assert!(line.contains("File too large"), "{err}");
    let file = line
        .split_whitespace()
        .find(|w| w.contains(".npy"))
        .expect("names the file");
    assert_eq!(
        line.matches(file.trim_end_matches(':')).count(),
        1,
        "names it once: {line}"
    );
    assert_eq!(
        line.matches("File too large").count(),
        1,
        "says it once: {line}"
    );
    let frames = assert_consistent(&dir.join("out/record"));
    assert!(frames > 0 && frames < 500, "{frames} frames");
    assert!(
        temp_files(&dir.join("out")).is_empty(),
        "{:?}",
        temp_files(&dir.join("out"))
    );
    let m = manifest(&dir.join("out"));
    assert_eq!(m["status"], "failed", "{m}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sheet that keeps all its activation (decay 1) and integrates a large
/// input each cycle until it overflows to infinity: later for a smaller
/// gain.
const OVERFLOW: &str = r#"{
  "name": "overflow",
  "neuron": {"decay": 1.0},
  "areas": [
    {"name": "input", "size": [3, 3], "kind": "input"},
    {"name": "hot", "size": [3, 3], "calibration": {"mode": "manual"}}
  ],
  "links": [{"name": "ih", "from": "input", "to": "hot", "connectivity": {"type": "full"},
             "classes": [{"name": "exc", "gain": GAIN}]}],
  "world": {"oscillators": [{"area": "input", "period": PERIOD}]}
}"#;

/// The first cycle after which the state holds a non-finite value, found
/// by stepping one cycle at a time and scanning after each.
fn first_bad_cycle_by_stepping(model: &nsp::model::Model) -> u64 {
    let net = nsp::growth::grow(model).unwrap();
    let (engine, _) = nsp::engine::select(nsp::engine::Backend::Cpu, net).unwrap();
    let mut sim = nsp::simulation::Simulation::new(model, engine);
    for _ in 0..1000 {
        sim.step().unwrap();
        if sim.engine.find_non_finite().unwrap().is_some() {
            return sim.cycle - 1;
        }
    }
    panic!("the model never went non-finite");
}

#[test]
fn the_guard_names_the_first_bad_cycle_and_never_checkpoints_it() {
    let dir = scratch("guard");
    let mut off_boundary = 0;
    for (gain, period) in [("1e37", 20), ("5e36", 20), ("2e36", 13), ("1e36", 31)] {
        let text = OVERFLOW
            .replace("GAIN", gain)
            .replace("PERIOD", &period.to_string());
        let model = nsp::model::Model::from_json(&text).unwrap();
        let truth = first_bad_cycle_by_stepping(&model);
        if !(truth + 1).is_multiple_of(16) {
            off_boundary += 1;
        }
        let path = dir.join(format!("m{gain}-{period}.json"));
        std::fs::write(&path, &text).unwrap();
        let out = format!("out{gain}-{period}");
        let (code, err) = nsp_in(
            &dir,
            &[
                "run",
                path.to_str().unwrap(),
                "--cycles",
                "200",
                "--checkpoint-every",
                "5",
                "--record",
                "hot",
                "--backend",
                "cpu",
                "-q",
                "--no-frames",
                "--out",
                &out,
            ],
        );
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains(&format!("after cycle {truth}")),
            "truth {truth}: {err}"
        );
        assert!(err.contains("area hot"), "{err}");
        // Every checkpoint left loads and holds only finite values; none is
        // from after the bad cycle.
        let cks = dir.join(&out).join("checkpoints");
        for e in std::fs::read_dir(&cks).into_iter().flatten() {
            let p = e.unwrap().path();
            let ck = nsp::record::checkpoint::read(&p).unwrap();
            assert!(
                ck.cycle <= truth,
                "checkpoint {} after the bad cycle {truth}",
                ck.cycle
            );
            assert!(
                nsp::engine::NonFinite::find(&ck.state).is_none(),
                "{}",
                p.display()
            );
        }
        assert_eq!(manifest(&dir.join(&out))["status"], "failed");
    }
    // The marks above could fail: most true cycles are not scan cycles.
    assert!(
        off_boundary >= 2,
        "only {off_boundary} cases off the guard's 16-cycle scans"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_of_a_non_finite_state_is_refused() {
    let model = nsp::model::Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let (mut engine, _) = nsp::engine::select(nsp::engine::Backend::Cpu, net.clone()).unwrap();
    let mut state = engine.state().unwrap();
    state.areas[1].activation[3] = f32::NAN;
    let dir = scratch("nan-ck");
    let world = nsp::world::World::new(&model).state();
    let e =
        nsp::record::checkpoint::write(&dir, &model, &net, (7, 10), &state, &world).unwrap_err();
    assert!(e.to_string().contains("NaN"), "{e}");
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "nothing written"
    );
    // The same state, finite, is written.
    state.areas[1].activation[3] = 0.0;
    nsp::record::checkpoint::write(&dir, &model, &net, (7, 10), &state, &world).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn force_never_follows_links_or_trusts_a_foreign_manifest() {
    let dir = scratch("force-links");
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(elsewhere.join("visual.output.npy"), "not nsp's").unwrap();
    std::fs::write(elsewhere.join("precious.txt"), "mine").unwrap();
    run_with_checkpoints(&dir, "out");
    let out = dir.join("out");
    // A folder of the output that is a link to somewhere else.
    std::fs::remove_dir_all(out.join("record")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("record")).unwrap();
    let before = contents(&elsewhere);
    let args = [
        "run",
        "--cycles",
        "3",
        "--record",
        "visual",
        "-q",
        "--no-frames",
        "--force",
        "--out",
        "out",
    ];
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(
        contents(&elsewhere),
        before,
        "files behind the link were touched"
    );
    std::fs::remove_file(out.join("record")).unwrap();
    // The folder an earlier output is set aside in, or one of its own
    // folders, as a link: nsp would move files behind it.
    for link in [".nsp-previous", ".nsp-previous/record"] {
        std::fs::create_dir_all(out.join(".nsp-previous")).unwrap();
        if link != ".nsp-previous" {
            std::fs::write(
                out.join(".nsp-previous/manifest.json"),
                r#"{"nsp_version": "0"}"#,
            )
            .unwrap();
        } else {
            std::fs::remove_dir_all(out.join(link)).unwrap();
        }
        std::os::unix::fs::symlink(&elsewhere, out.join(link)).unwrap();
        let (code, err) = nsp_in(&dir, &args);
        assert_eq!(code, 2, "{link}: {err}");
        assert!(err.contains("symbolic link"), "{link}: {err}");
        assert_eq!(contents(&elsewhere), before, "{link}: behind the link");
        std::fs::remove_file(out.join(link)).unwrap();
        let _ = std::fs::remove_dir_all(out.join(".nsp-previous"));
    }
    // Links named like nsp's files or folders, which nsp would write
    // through, at the top or below an earlier output set aside.
    for link in [
        "record/visual.output.npy",
        "checkpoints/cycle_000050",
        ".nsp-previous/checkpoints/cycle_000050",
    ] {
        let at = out.join(link);
        std::fs::create_dir_all(at.parent().unwrap()).unwrap();
        let _ = std::fs::remove_dir_all(&at);
        let _ = std::fs::remove_file(&at);
        if link.starts_with(".nsp-previous") {
            std::fs::write(
                out.join(".nsp-previous/manifest.json"),
                r#"{"nsp_version": "0"}"#,
            )
            .unwrap();
        }
        let target = if link.ends_with(".npy") {
            elsewhere.join("visual.output.npy")
        } else {
            elsewhere.clone()
        };
        std::os::unix::fs::symlink(&target, &at).unwrap();
        let (code, err) = nsp_in(&dir, &args);
        assert_eq!(code, 2, "{link}: {err}");
        assert!(err.contains("symbolic link"), "{link}: {err}");
        assert_eq!(contents(&elsewhere), before, "{link}: behind the link");
        std::fs::remove_file(&at).unwrap();
        let _ = std::fs::remove_dir_all(out.join(".nsp-previous"));
    }
    // A manifest in .nsp-previous that nsp did not write: a move would
    // replace it.
    std::fs::create_dir_all(out.join(".nsp-previous")).unwrap();
    let web_manifest = r#"{"name": "my web app"}"#;
    std::fs::write(out.join(".nsp-previous/manifest.json"), web_manifest).unwrap();
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not nsp's"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join(".nsp-previous/manifest.json")).unwrap(),
        web_manifest
    );
    std::fs::remove_dir_all(out.join(".nsp-previous")).unwrap();
    // A lock file that is a link (opening it would overwrite the target)
    // or a FIFO (opening it would block).
    std::os::unix::fs::symlink(elsewhere.join("precious.txt"), out.join(".nsp.lock")).unwrap();
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 2, "{err}");
    assert_eq!(
        std::fs::read_to_string(elsewhere.join("precious.txt")).unwrap(),
        "mine"
    );
    std::fs::remove_file(out.join(".nsp.lock")).unwrap();
    assert!(Command::new("mkfifo")
        .arg(out.join(".nsp.lock"))
        .status()
        .unwrap()
        .success());
    let t = Instant::now();
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 2, "{err}");
    assert!(t.elapsed() < Duration::from_secs(20), "blocked on the FIFO");
    std::fs::remove_file(out.join(".nsp.lock")).unwrap();
    // A file where one of nsp's folders would be: refused as not nsp
    // output (exit 2), not an I/O error.
    let force_into = |out: &str| {
        nsp_in(
            &dir,
            &[
                "run",
                "--cycles",
                "3",
                "-q",
                "--no-frames",
                "--force",
                "--out",
                out,
            ],
        )
    };
    let plain = dir.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    std::fs::write(plain.join("data"), "mine").unwrap();
    let (code, err) = force_into("plain");
    assert_eq!(code, 2, "{err}");
    assert_eq!(std::fs::read_to_string(plain.join("data")).unwrap(), "mine");
    // A web app's manifest.json does not make a folder nsp output.
    let web = dir.join("web");
    std::fs::create_dir_all(web.join("record")).unwrap();
    std::fs::write(web.join("manifest.json"), r#"{"name": "my pwa"}"#).unwrap();
    std::fs::write(web.join("record/survey.npy"), "mine").unwrap();
    let before = contents(&web);
    let (code, err) = force_into("web");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("does not look like nsp output"), "{err}");
    assert_eq!(contents(&web), before);
    // The real run is still forceable.
    let (code, err) = nsp_in(&dir, &args);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_never_writes_inside_the_run_it_continues() {
    let dir = scratch("resume-inside");
    run_with_checkpoints(&dir, "run");
    std::os::unix::fs::symlink(dir.join("run"), dir.join("alias")).unwrap();
    let before = contents(&dir.join("run"));
    let ck = "run/checkpoints/cycle_000050";
    for out in [
        "run/new",
        "run/checkpoints/cycle_000200",
        "alias",
        "alias/sub",
    ] {
        let (code, err) = nsp_in(
            &dir,
            &["resume", ck, "-q", "--no-frames", "--force", "--out", out],
        );
        assert_eq!(code, 2, "--out {out}: {err}");
        assert_eq!(
            contents(&dir.join("run")),
            before,
            "--out {out} changed the run"
        );
    }
    let (code, err) = nsp_in(&dir, &["resume", ck, "--cycles", "0", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--cycles"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_size_limit_fails_the_run_cleanly_even_unhandled() {
    let dir = scratch("xfsz");
    // SIGXFSZ left at its default, which kills a process that does not
    // handle it: nsp does, so the write fails and the run ends whole.
    let (code, err) = run_wide_under_a_size_limit(&dir, false);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("File too large"), "{err}");
    assert_consistent(&dir.join("out/record"));
    assert!(temp_files(&dir.join("out")).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
