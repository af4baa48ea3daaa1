//! `nsp view DIR` without a browser: the page holds the run's data (no
//! network), and a directory that is not a run is exit 2.

mod common;

use assert_cmd::Command;
use common::cli::scratch;
use predicates::prelude::*;
use serde_json::Value;

/// The built `nsp`, through `assert_cmd`.
fn nsp() -> Command {
    Command::cargo_bin("nsp").expect("the nsp binary")
}

/// The JSON embedded in a view page.
fn embedded(html: &str) -> Value {
    let start = html
        .find(r#"<script id="nsp-data" type="application/json">"#)
        .unwrap();
    let rest = &html[start..];
    let body = &rest[rest.find('>').unwrap() + 1..rest.find("</script>").unwrap()];
    serde_json::from_str(&body.replace("<\\/", "</")).unwrap()
}

#[test]
fn view_embeds_the_run() {
    let scratch_dir = scratch("view");
    let out = scratch_dir.join("run");
    nsp()
        .args([
            "run",
            "--cycles",
            "40",
            "--backend",
            "cpu",
            "--record",
            "visual.output,visual.activation,motor",
            "--record-every",
            "4",
            "-q",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    nsp().arg("view").arg(&out).assert().success();
    let html = std::fs::read_to_string(out.join("view.html")).unwrap();
    for net in ["src=\"http", "href=\"http", "src='http", "@import"] {
        assert!(!html.contains(net), "the page loads {net}");
    }
    let d = embedded(&html);
    let cycles: Vec<u64> = d["cycles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .collect();
    assert_eq!(cycles, (0..40).step_by(4).collect::<Vec<u64>>());
    let visual = &d["areas"]["visual"];
    let shape: Vec<u64> = visual["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    let frames = visual["stages"]["output"].as_array().unwrap();
    assert_eq!(frames.len(), cycles.len());
    assert_eq!(
        frames[0].as_array().unwrap().len() as u64,
        shape[0] * shape[1]
    );
    assert!(visual["stages"].get("activation").is_some());
    assert!(
        visual["stages"].get("depression").is_none(),
        "only what was recorded"
    );
    assert_eq!(d["areas"]["motor"]["stages"].as_object().unwrap().len(), 7);
    // The embedded values are the recording's, to four digits.
    let rec = nsp::record::npy::read_npy::<f32>(&out.join("record/visual.activation.npy")).unwrap();
    let last = d["areas"]["visual"]["stages"]["activation"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_array()
        .unwrap()
        .clone();
    let n = last.len();
    let want = &rec.data[rec.data.len() - n..];
    let close = |got: &[Value], want: &[f32]| {
        got.iter().zip(want).all(|(g, &w)| {
            (g.as_f64().unwrap() - w as f64).abs() <= 1e-3 * (w.abs() as f64).max(1e-3)
        })
    };
    assert!(close(&last, want));
    let wrong: Vec<f32> = want.iter().map(|w| w + 0.01).collect();
    assert!(!close(&last, &wrong), "the comparison catches other values");
    assert!(
        !d["frames"].as_array().unwrap().is_empty(),
        "environment frames"
    );
    assert!(d["frames"][0]["png"]
        .as_str()
        .unwrap()
        .starts_with("data:image/png;base64,"));
    assert!(d["weights"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.get("initial").is_some() && w.get("final").is_some()));
    // Written whole: no temporary file left beside it.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
}

#[test]
fn view_of_a_directory_that_is_not_a_run_is_exit_2() {
    let d = scratch("view-empty");
    nsp()
        .arg("view")
        .arg(&*d)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("manifest"));
    assert!(!d.join("view.html").exists());
    nsp().arg("view").arg(d.join("missing")).assert().code(2);
}

/// A corrupt or truncated recording is exit 2 naming its file, whichever
/// way it is broken, and no page is written.
#[test]
fn view_of_a_run_with_a_broken_recording_names_the_file() {
    let d = scratch("view-broken");
    let out = d.join("run");
    nsp()
        .args([
            "run",
            "--cycles",
            "8",
            "--backend",
            "cpu",
            "--record",
            "visual.output",
        ])
        .args(["--no-frames", "-q", "--out"])
        .arg(&out)
        .assert()
        .success();
    let file = out.join("record/visual.output.npy");
    let good = std::fs::read(&file).unwrap();
    for (what, bytes) in [
        ("not a .npy", b"garbage".to_vec()),
        ("truncated", good[..good.len() - 5].to_vec()),
        ("unknown type", {
            let mut b = good.clone();
            let at = b.windows(3).position(|w| w == b"<f4").unwrap();
            b[at..at + 3].copy_from_slice(b"<c8");
            b
        }),
    ] {
        std::fs::write(&file, bytes).unwrap();
        nsp()
            .arg("view")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(file.display().to_string()))
            .stderr(predicate::function(|e: &str| e.lines().count() == 1));
        assert!(
            !out.join("view.html").exists(),
            "{what}: a page was written"
        );
    }
}
