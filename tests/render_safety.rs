//! `nsp render` never destroys or aborts, and the papercuts around it:
//!
//! * `--out` naming the input file (by any path: `./x/../x`, a hard link,
//!   a symlink, the default `FILE.png` of an input called `*.png`), a
//!   directory or an existing file that is not a PNG is refused, and the
//!   file is left as it was;
//! * weight files and recordings whose headers declare more than they hold
//!   or more than can be drawn (a 2 KB `.npz` of a 262144 x 262144 matrix,
//!   a zip member lying about its size, a frame of 20000 x 20000 nodes, a
//!   picture over 16384 pixels on a side) are refused with exit code 2
//!   before anything is allocated: on Linux they run under a 1 GiB
//!   address-space limit, which the old code's allocations broke (abort);
//! * `--range LO,HI` (and `LO HI`, and negative numbers), the progress
//!   bar's rate and time left, frame names that sort in cycle order past
//!   cycle 999,999, and `--help` texts for every flag.
//!
//! Every refusal must be exit code 2 with one `error: ` line on stderr.

mod common;

use assert_cmd::Command as Cmd;
use common::cli::scratch;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs nsp in `dir`: (exit code, stdout, stderr).
fn nsp_in(dir: &Path, args: &[&str]) -> (i32, String, String) {
    run(Cmd::cargo_bin("nsp").unwrap().args(args), dir)
}

/// Runs nsp in `dir` with at most 1 GiB of address space (on Linux), so an
/// allocation sized from a hostile header fails loudly (an abort) instead
/// of merely taking the memory.
fn nsp_limited(dir: &Path, args: &[&str]) -> (i32, String, String) {
    if cfg!(target_os = "linux") {
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg("ulimit -v 1048576 && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_nsp"))
            .args(args);
        run(&mut Cmd::from_std(c), dir)
    } else {
        nsp_in(dir, args)
    }
}

/// Runs `c` (through `assert_cmd`) in `dir` without colour or backtraces.
fn run(c: &mut Cmd, dir: &Path) -> (i32, String, String) {
    let out = c
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run nsp");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// What is wrong with a result that should be a refusal (exit code 2, one
/// `error: ` line naming every needle, no panic); `None` when it is one.
fn refusal_problem(code: i32, stderr: &str, needles: &[&str]) -> Option<String> {
    if code != 2 {
        return Some(format!("exit code {code}, not 2"));
    }
    let lines: Vec<&str> = stderr.lines().collect();
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        return Some("stderr is not one `error: ` line".into());
    }
    if stderr.contains("panicked") {
        return Some("a panic".into());
    }
    needles
        .iter()
        .find(|n| !stderr.contains(*n))
        .map(|n| format!("the message does not name {n:?}"))
}

#[track_caller]
fn assert_refused(what: &str, (code, _, stderr): &(i32, String, String), needles: &[&str]) {
    if let Some(p) = refusal_problem(*code, stderr, needles) {
        panic!("{what}: {p}; stderr:\n{stderr}");
    }
}

#[track_caller]
fn assert_ok(what: &str, (code, _, stderr): &(i32, String, String)) {
    assert_eq!(*code, 0, "{what}: {stderr}");
}

/// A recording `DIR/record/visual.output.npy` of 3 frames of a 4 x 2 sheet
/// (a different pattern in each, values 0 to 0.7) and its `cycles.npy`.
fn recording(dir: &Path) -> PathBuf {
    let rec = dir.join("record");
    std::fs::create_dir_all(&rec).unwrap();
    let data: Vec<f32> = (0..24)
        .map(|i| ((i % 8) * (i / 8 + 1) % 8) as f32 * 0.1)
        .collect();
    let p = rec.join("visual.output.npy");
    nsp::record::npy::write_f32(&p, &[3, 2, 4], &data).unwrap();
    nsp::record::npy::write_i64(&rec.join("cycles.npy"), &[3], &[0, 10, 20]).unwrap();
    p
}

/// A 4x4 sheet onto itself, each node linked to itself and its right
/// neighbour.
fn small_weights(path: &Path) {
    let indptr: Vec<u32> = (0..=16).map(|i| i * 2).collect();
    let indices: Vec<u32> = (0..16u32).flat_map(|i| [i, (i + 1) % 16]).collect();
    let data = vec![0.5f32; 32];
    nsp::record::npz::write_csr_npz(path, 16, 16, &indptr, &indices, &data).unwrap();
}

#[test]
fn the_refusal_check_catches_wrong_results() {
    assert!(refusal_problem(2, "error: x.npy: too large\n", &["x.npy"]).is_none());
    // Success, a panic's exit code, an abort, a second line, a panic
    // message, a missing name: each is caught.
    assert!(refusal_problem(0, "nsp: out.png\n", &[]).is_some());
    assert!(refusal_problem(101, "error: x\n", &[]).is_some());
    assert!(refusal_problem(-1, "", &[]).is_some());
    assert!(refusal_problem(2, "error: x\nmore\n", &[]).is_some());
    assert!(refusal_problem(2, "thread 'main' panicked at x\n", &[]).is_some());
    assert!(refusal_problem(2, "error: x.npy: too large\n", &["GiB"]).is_some());
}

#[test]
fn render_never_overwrites_its_input() {
    let d = scratch("same");
    let npy = recording(&d);
    let npz = d.join("l.exc.npz");
    small_weights(&npz);
    // A valid weight file whose default output (FILE with .png) is itself.
    let png_named = d.join("w.png");
    std::fs::copy(&npz, &png_named).unwrap();
    std::fs::create_dir_all(d.join("sub")).unwrap();
    std::fs::write(d.join("notes.txt"), "my notes").unwrap();
    let abs = npy.canonicalize().unwrap();
    let abs = abs.to_str().unwrap();
    let mut density_outs = vec![
        "record/visual.output.npy".to_string(),
        "./record/../record/visual.output.npy".into(),
        "sub/../record/visual.output.npy".into(),
        abs.to_string(),
    ];
    #[cfg(unix)]
    {
        std::fs::hard_link(&npy, d.join("hard.npy")).unwrap();
        std::os::unix::fs::symlink(&npy, d.join("sym.npy")).unwrap();
        density_outs.push("hard.npy".into());
        density_outs.push("sym.npy".into());
    }
    let before = |p: &Path| std::fs::read(p).unwrap();
    let (npy_bytes, npz_bytes, png_named_bytes) = (before(&npy), before(&npz), before(&png_named));
    for out in &density_outs {
        let r = nsp_in(
            &d,
            &[
                "render",
                "density",
                "record/visual.output.npy",
                "--out",
                out,
            ],
        );
        assert_refused(
            &format!("density --out {out}"),
            &r,
            &["--out", "input file"],
        );
        assert_eq!(
            std::fs::read(&npy).unwrap(),
            npy_bytes,
            "--out {out} changed the recording"
        );
    }
    for args in [
        &["render", "weights", "l.exc.npz", "--out", "l.exc.npz"][..],
        &[
            "render",
            "weights",
            "l.exc.npz",
            "--out",
            "./sub/../l.exc.npz",
        ],
        &["render", "weights", "w.png"],
    ] {
        let r = nsp_in(&d, args);
        assert_refused(&format!("{args:?}"), &r, &["input file"]);
    }
    assert_eq!(std::fs::read(&npz).unwrap(), npz_bytes);
    assert_eq!(std::fs::read(&png_named).unwrap(), png_named_bytes);
    // Nor a directory, nor a file that is not a picture.
    let r = nsp_in(
        &d,
        &[
            "render",
            "density",
            "record/visual.output.npy",
            "--out",
            "sub",
        ],
    );
    assert_refused("--out a directory", &r, &["sub", "directory"]);
    for out in ["notes.txt", "record/cycles.npy"] {
        let kept = std::fs::read(d.join(out)).unwrap();
        let r = nsp_in(
            &d,
            &[
                "render",
                "density",
                "record/visual.output.npy",
                "--out",
                out,
            ],
        );
        assert_refused(&format!("--out {out}"), &r, &[out, "not a PNG"]);
        assert_eq!(std::fs::read(d.join(out)).unwrap(), kept, "{out} changed");
    }
    // Other outputs work, and an earlier picture is replaced.
    for _ in 0..2 {
        let r = nsp_in(
            &d,
            &[
                "render",
                "density",
                "record/visual.output.npy",
                "--out",
                "p.png",
            ],
        );
        assert_ok("density --out p.png", &r);
        let r = nsp_in(&d, &["render", "weights", "l.exc.npz", "--out", "l.png"]);
        assert_ok("weights --out l.png", &r);
    }
    let r = nsp_in(&d, &["render", "density", "record/visual.output.npy"]);
    assert_ok("density with the default --out", &r);
    assert!(d.join("record/visual.output.png").is_file());
    assert_eq!(std::fs::read(&npy).unwrap(), npy_bytes);
}

/// Sets the uncompressed size the central directory states for `member`.
fn patch_declared_size(npz: &Path, member: &str, size: u32) {
    let mut b = std::fs::read(npz).unwrap();
    let mut patched = 0;
    let mut i = 0;
    while i + 46 <= b.len() {
        if b[i..i + 4] == [0x50, 0x4b, 0x01, 0x02] {
            let n = u16::from_le_bytes([b[i + 28], b[i + 29]]) as usize;
            if b.get(i + 46..i + 46 + n) == Some(member.as_bytes()) {
                b[i + 24..i + 28].copy_from_slice(&size.to_le_bytes());
                patched += 1;
            }
        }
        i += 1;
    }
    assert_eq!(patched, 1, "{member} in {}", npz.display());
    std::fs::write(npz, b).unwrap();
}

#[test]
fn weight_files_declaring_huge_matrices_are_refused_before_allocating() {
    use nsp::record::npz::{write_csr_npz, write_csr_npz_with, NpzCompression};
    let d = scratch("weights");
    // 262144 x 262144 with no links: the indptr of zeros deflates to ~1 KB.
    let n = 262_144;
    write_csr_npz(&d.join("huge.npz"), n, n, &vec![0; n + 1], &[], &[]).unwrap();
    let len = std::fs::metadata(d.join("huge.npz")).unwrap().len();
    assert!(len < 4096, "huge.npz is {len} bytes");
    let r = nsp_limited(&d, &["render", "weights", "huge.npz", "--out", "h.png"]);
    assert_refused(
        "262144 x 262144",
        &r,
        &["huge.npz", "262144 x 262144", "GiB"],
    );
    // 128x128 sheets onto themselves: the matrix fits, the mesh-of-meshes
    // picture (16511 pixels across) does not.
    let n = 16_384;
    write_csr_npz(&d.join("wide.npz"), n, n, &vec![0; n + 1], &[], &[]).unwrap();
    let r = nsp_limited(&d, &["render", "weights", "wide.npz", "--out", "w.png"]);
    assert_refused(
        "128x128 sheets",
        &r,
        &["wide.npz", "128x128", "16384 x 16384"],
    );
    // A member whose declared size (4 GiB) its compressed bytes cannot hold.
    for (name, compression) in [
        ("stored.npz", NpzCompression::Store),
        ("deflated.npz", NpzCompression::Deflate),
    ] {
        let p = d.join(name);
        write_csr_npz_with(&p, 1, 1, &[0, 1], &[0], &[1.0], compression).unwrap();
        patch_declared_size(&p, "data.npy", 0xFFFF_FFF0);
        let r = nsp_limited(&d, &["render", "weights", name, "--out", "x.png"]);
        assert_refused(name, &r, &[name, "data", "4.0 GiB"]);
    }
    assert!(!d.join("h.png").exists() && !d.join("w.png").exists() && !d.join("x.png").exists());
    // The limit is not what refuses them: a real file renders under it.
    small_weights(&d.join("l.exc.npz"));
    let r = nsp_limited(&d, &["render", "weights", "l.exc.npz", "--out", "l.png"]);
    assert_ok("a 16 x 16 weight file under the limit", &r);
}

/// A `.npy` file of `header` (for `shape`) followed by `data` bytes.
fn npy_file(path: &Path, descr: &str, shape: &[usize], data: &[u8]) {
    let mut b = nsp::record::npy::header(descr, shape);
    b.extend_from_slice(data);
    std::fs::write(path, b).unwrap();
}

#[test]
fn recordings_declaring_more_than_they_hold_are_refused() {
    let d = scratch("density");
    let zeros = vec![0u8; 64];
    // The header promises 4 GB, the file holds 64 bytes.
    npy_file(&d.join("trunc.npy"), "<f4", &[1000, 1000, 1000], &zeros);
    let r = nsp_limited(&d, &["render", "density", "trunc.npy", "--out", "o.png"]);
    assert_refused(
        "trunc.npy",
        &r,
        &["trunc.npy", "4000000000 bytes", "holds 64 bytes"],
    );
    // An element count that overflows (the old code wrapped it to 0 and
    // panicked slicing the frame).
    npy_file(&d.join("wrap.npy"), "<f4", &[1 << 32, 1 << 32, 1], &zeros);
    let r = nsp_limited(&d, &["render", "density", "wrap.npy", "--out", "o.png"]);
    assert_refused("wrap.npy", &r, &["wrap.npy", "4294967296"]);
    // A version-2 header claiming 4 GB of header in a 20-byte file.
    let mut b = nsp::record::npy::MAGIC.to_vec();
    b.extend_from_slice(&[2, 0]);
    b.extend_from_slice(&0xFFFF_FF00u32.to_le_bytes());
    b.extend_from_slice(&[b' '; 8]);
    std::fs::write(d.join("header.npy"), b).unwrap();
    let r = nsp_limited(&d, &["render", "density", "header.npy", "--out", "o.png"]);
    assert_refused("header.npy", &r, &["header.npy", "header"]);
    // A frame of 20000 x 20000 nodes the file does hold (sparse, 1.6 GB):
    // refused for its picture before the frame is read.
    let big = d.join("big.npy");
    npy_file(&big, "<f4", &[1, 20000, 20000], &[]);
    let f = std::fs::OpenOptions::new().write(true).open(&big).unwrap();
    let header_len = f.metadata().unwrap().len();
    f.set_len(header_len + 20000 * 20000 * 4).unwrap();
    drop(f);
    let r = nsp_limited(&d, &["render", "density", "big.npy", "--out", "o.png"]);
    assert_refused(
        "big.npy",
        &r,
        &["big.npy", "20000 x 20000", "16384 x 16384"],
    );
    std::fs::remove_file(&big).unwrap();
    // A picture over 16384 pixels across: a 20000 x 1 sheet.
    let row: Vec<u8> = (0..20000u32)
        .flat_map(|i| (i as f32).to_le_bytes())
        .collect();
    npy_file(&d.join("row.npy"), "<f4", &[1, 1, 20000], &row);
    let r = nsp_limited(&d, &["render", "density", "row.npy", "--out", "o.png"]);
    assert_refused(
        "row.npy",
        &r,
        &["row.npy", "20000 x 1", "pixels", "16384 x 16384"],
    );
    assert!(!d.join("o.png").exists());

    // Real recordings still render under the same limit: whole, and with
    // the trailing bytes of a run killed between frame and header writes.
    let npy = recording(&d);
    let r = nsp_limited(
        &d,
        &[
            "render",
            "density",
            "record/visual.output.npy",
            "--out",
            "a.png",
        ],
    );
    assert_ok("a recording", &r);
    let mut grown = std::fs::read(&npy).unwrap();
    grown.extend_from_slice(&[7u8; 20]);
    std::fs::write(d.join("record/grown.output.npy"), grown).unwrap();
    let r = nsp_limited(
        &d,
        &[
            "render",
            "density",
            "record/grown.output.npy",
            "--out",
            "g.png",
        ],
    );
    assert_ok("a recording with trailing bytes", &r);
    // The frame read is the frame asked for.
    let png = |name: &str, frame: &str| {
        let out = format!("{name}.png");
        let r = nsp_in(
            &d,
            &[
                "render",
                "density",
                "record/visual.output.npy",
                "--frame",
                frame,
                "--out",
                &out,
            ],
        );
        assert_ok(&format!("--frame {frame}"), &r);
        image::open(d.join(out)).unwrap().to_rgba8()
    };
    let (last, two, first) = (png("last", "-1"), png("two", "2"), png("first", "0"));
    assert_eq!(last, two, "--frame -1 is frame 2 of 3");
    assert_ne!(last, first, "frames 0 and 2 differ");
}

#[test]
fn range_takes_lo_comma_hi() {
    let d = scratch("range");
    recording(&d);
    let render = |range: &[&str], out: &str| -> Vec<u8> {
        let mut args = vec![
            "render",
            "density",
            "record/visual.output.npy",
            "--out",
            out,
        ];
        args.extend_from_slice(range);
        let r = nsp_in(&d, &args);
        assert_ok(&format!("{range:?}"), &r);
        std::fs::read(d.join(out)).unwrap()
    };
    let unit = render(&["--range", "0,1"], "a.png");
    assert_eq!(render(&["--range", "0", "1"], "b.png"), unit, "0 1 is 0,1");
    assert_eq!(render(&["--range=0,1"], "c.png"), unit);
    let signed = render(&["--range", "-1,1"], "d.png");
    assert_eq!(
        render(&["--range", "-1", "1"], "e.png"),
        signed,
        "-1 1 is -1,1"
    );
    assert_eq!(render(&["--range=-1,1"], "f.png"), signed);
    assert_eq!(
        render(&["--range", "-1,1", "--frame", "-1"], "g.png"),
        signed
    );
    // The range is applied: other ranges draw other pictures.
    assert_ne!(signed, unit);
    assert_ne!(
        render(&[], "h.png"),
        unit,
        "the frame's own range is not 0,1"
    );
    for bad in ["1,0", "0", "0,1,2", "a,b", "nan,1", "0,inf", ","] {
        let arg = format!("--range={bad}");
        let r = nsp_in(
            &d,
            &[
                "render",
                "density",
                "record/visual.output.npy",
                "--out",
                "x.png",
                &arg,
            ],
        );
        assert_refused(&arg, &r, &["--range"]);
    }
}

/// Whether frame file names sorted as text are in cycle order.
fn in_cycle_order(names: &[String]) -> bool {
    let mut sorted = names.to_vec();
    sorted.sort();
    let cycles: Vec<u64> = sorted
        .iter()
        .map(|n| {
            n.strip_prefix("frame_")
                .and_then(|r| r.strip_suffix(".png"))
                .and_then(|c| c.parse().ok())
                .unwrap_or_else(|| panic!("not a frame name: {n}"))
        })
        .collect();
    cycles.windows(2).all(|w| w[0] < w[1])
}

#[test]
fn frame_names_sort_in_cycle_order() {
    use nsp::draw::frame_file_name;
    assert_eq!(frame_file_name(4, 1999), "frame_000004.png");
    assert_eq!(frame_file_name(999_999, 999_999), "frame_999999.png");
    assert_eq!(frame_file_name(999_990, 1_000_009), "frame_0999990.png");
    assert_eq!(frame_file_name(1_000_000, 1_000_009), "frame_1000000.png");
    let cycles = [
        4u64, 999, 999_990, 1_000_000, 9_999_999, 10_000_000, 11_999_999,
    ];
    let names: Vec<String> = cycles
        .iter()
        .map(|&c| frame_file_name(c, 11_999_999))
        .collect();
    assert!(in_cycle_order(&names), "{names:?}");
    // The old names (six digits, more past 999,999) do not sort.
    let old: Vec<String> = cycles.iter().map(|c| format!("frame_{c:06}.png")).collect();
    assert!(!in_cycle_order(&old), "the check catches {old:?}");

    // A run past cycle 999,999 (a 1-node model runs a million cycles in a
    // fraction of a second): frames 999990 .. 1000005.
    let d = scratch("frames");
    std::fs::write(
        d.join("tiny.json"),
        r#"{"name": "tiny", "cycles": 1000010, "areas": [{"name": "a", "size": [1, 1]}],
            "links": [], "draw": {"schedule": {"start": 999990, "every": 5}}}"#,
    )
    .unwrap();
    let r = nsp_in(
        &d,
        &[
            "run",
            "tiny.json",
            "--backend",
            "cpu",
            "--out",
            "out",
            "--quiet",
        ],
    );
    assert_ok("the tiny run", &r);
    let mut names: Vec<String> = std::fs::read_dir(d.join("out/frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "frame_0999990.png",
            "frame_0999995.png",
            "frame_1000000.png",
            "frame_1000005.png"
        ]
    );
    assert!(in_cycle_order(&names));
    // The flip-book holds every frame, and one built from the frame files
    // in name order finds them all.
    let gif_frames = |p: &Path| {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut dec = opts.read_info(std::fs::File::open(p).unwrap()).unwrap();
        let mut n = 0;
        while dec.read_next_frame().unwrap().is_some() {
            n += 1;
        }
        n
    };
    assert_eq!(gif_frames(&d.join("out/animation.gif")), names.len());
    let paths: Vec<PathBuf> = names.iter().map(|n| d.join("out/frames").join(n)).collect();
    nsp::draw::write_gif(&paths, &d.join("again.gif"), 80).unwrap();
    assert_eq!(gif_frames(&d.join("again.gif")), names.len());
}

/// What `--help` says of `flag` (`--shape`, `-q`, `<FILE>`), without clap's
/// `[default: ...]` and `[possible values: ...]` notes.
fn description(help: &str, flag: &str) -> String {
    let spec = |w: &&str| w.starts_with('-') || w.starts_with('<');
    let is_flag_line = |l: &&str| {
        let t = l.trim_start();
        (t.starts_with('-') || t.starts_with('<'))
            && t.split_whitespace()
                .take_while(spec)
                .any(|w| w.trim_end_matches(',') == flag)
    };
    let mut lines = help.lines().skip_while(|l| !is_flag_line(l));
    let first = lines
        .next()
        .unwrap_or_else(|| panic!("no {flag} in:\n{help}"));
    let mut words: Vec<&str> = first.split_whitespace().skip_while(spec).collect();
    for l in lines {
        let t = l.trim();
        if t.is_empty() || t.starts_with('-') || t.starts_with('<') {
            break;
        }
        words.extend(t.split_whitespace());
    }
    let mut text = words.join(" ");
    for note in ["[default: ", "[possible values: "] {
        while let Some(i) = text.find(note) {
            let end = text[i..].find(']').map_or(text.len(), |j| i + j + 1);
            text.replace_range(i..end, "");
        }
    }
    text.trim().to_string()
}

#[test]
fn help_describes_every_flag() {
    // The parser itself: an undocumented flag gives nothing.
    let sample = "Options:\n  -q, --quiet              \n      --shape <SHAPE>  [default: circle] [possible values: circle, square]\n      --cycles <CYCLES>\n          Cycles to run\n  -h, --help  Print help\n";
    assert_eq!(description(sample, "-q"), "");
    assert_eq!(description(sample, "--shape"), "");
    assert_eq!(description(sample, "--cycles"), "Cycles to run");

    let d = scratch("help");
    let help = |args: &[&str]| {
        let (code, stdout, stderr) = nsp_in(&d, args);
        assert_eq!(code, 0, "{args:?}: {stderr}");
        stdout
    };
    let experiment = help(&["experiment", "--help"]);
    let q = description(&experiment, "-q");
    assert!(q.len() > 10, "experiment -q: {q:?}");
    let density = help(&["render", "density", "--help"]);
    for flag in [
        "<FILE>",
        "--shape",
        "--colormap",
        "--range",
        "--out",
        "--frame",
    ] {
        let text = description(&density, flag);
        assert!(text.len() > 10, "render density {flag}: {text:?}");
    }
    assert!(description(&density, "<FILE>").contains(".npy"));
    assert!(description(&density, "--range").contains("LO,HI"));
    let colormap = description(&density, "--colormap");
    assert!(
        colormap.contains("grey") && colormap.contains("viridis"),
        "{colormap}"
    );
    let engines = description(&help(&["bench", "--help"]), "--engines");
    assert!(engines.contains("auto"), "bench --engines: {engines:?}");
    for cmd in ["run", "resume"] {
        let cycles = description(&help(&[cmd, "--help"]), "--cycles");
        assert!(
            cycles.contains("default") && cycles.contains("2000"),
            "{cmd} --cycles: {cycles:?}"
        );
    }
}

#[test]
fn a_fifo_as_render_input_is_refused_at_once() {
    let dir = scratch("fifo");
    for name in ["rec.npy", "w.exc.npz"] {
        let fifo = dir.join(name);
        assert!(Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
    }
    for args in [
        ["render", "density", "rec.npy", "--out", "a.png"],
        ["render", "weights", "w.exc.npz", "--out", "b.png"],
    ] {
        // Bounded: a blocked open would hang; kill after 20 s.
        let mut child = Command::new(env!("CARGO_BIN_EXE_nsp"))
            .args(args)
            .current_dir(&dir)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t.elapsed() > std::time::Duration::from_secs(20) {
                let _ = child.kill();
                panic!("{args:?} blocked on a FIFO");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        assert_eq!(status.code(), Some(2), "{args:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
