//! What the live tests share: a `nsp live` child process (killed on drop)
//! and a small HTTP client over loopback with time limits.
#![allow(dead_code)]

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const NSP: &str = env!("CARGO_BIN_EXE_nsp");

/// A `nsp live` server, killed when dropped.
pub struct LiveServer {
    pub child: Child,
    pub port: u16,
    pub url: String,
    pub token: Option<String>,
    pub out: PathBuf,
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A fresh empty directory under the target's temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "{name}-{}-{}",
        std::process::id(),
        Instant::now().elapsed().as_nanos()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Starts `nsp live --port 0 --backend cpu` with `extra` flags and reads
/// the URL (and the token) it prints.
pub fn start(extra: &[&str]) -> LiveServer {
    let out = temp_dir("live");
    let mut child = Command::new(NSP)
        .args(["live", "--port", "0", "--backend", "cpu", "--out"])
        .arg(&out)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("nsp live starts");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let url = lines.next().expect("a URL line").unwrap();
    let token = if url.contains("token=") {
        lines
            .next()
            .and_then(|l| l.ok())
            .and_then(|l| l.strip_prefix("token: ").map(String::from))
    } else {
        None
    };
    let port: u16 = url
        .trim_start_matches("http://")
        .split('/')
        .next()
        .and_then(|h| h.rsplit(':').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {url}"));
    LiveServer {
        child,
        port,
        url,
        token,
        out,
    }
}

/// One HTTP request; `(status, body)`. The request is written as given
/// (so tests can send wrong headers); a read waits at most 10 s.
pub fn raw(port: u16, request: &[u8]) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect(("127.0.0.1", port))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    s.set_write_timeout(Some(Duration::from_secs(10)))?;
    s.write_all(request)?;
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf).into_owned();
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map_or(String::new(), |(_, b)| b.to_string());
    Ok((status, body))
}

/// A request with our Host, `Connection: close`, and `headers` added.
pub fn request(
    port: u16,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> (u16, String) {
    let mut r = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        r.push_str(&format!("{k}: {v}\r\n"));
    }
    r.push_str("\r\n");
    r.push_str(body);
    raw(port, r.as_bytes()).expect("the server answers")
}

pub fn get(port: u16, path: &str) -> (u16, Value) {
    let (s, b) = request(port, "GET", path, &[], "");
    (s, serde_json::from_str(&b).unwrap_or(Value::Null))
}

pub fn post(port: u16, path: &str, body: &Value) -> (u16, Value) {
    let (s, b) = request(
        port,
        "POST",
        path,
        &[("Content-Type", "application/json")],
        &body.to_string(),
    );
    (s, serde_json::from_str(&b).unwrap_or(Value::Null))
}

pub fn control(port: u16, body: Value) -> Value {
    let (s, v) = post(port, "/api/control", &body);
    assert_eq!(s, 200, "{body} -> {v}");
    v
}

pub fn state(port: u16) -> Value {
    let (s, v) = get(port, "/api/state");
    assert_eq!(s, 200);
    v
}

/// Waits up to `secs` for `ok` on the state.
pub fn wait_state(port: u16, secs: f64, ok: impl Fn(&Value) -> bool) -> Value {
    let t = Instant::now();
    loop {
        let s = state(port);
        if ok(&s) {
            return s;
        }
        assert!(t.elapsed().as_secs_f64() < secs, "state never came: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The stage values of an area now.
pub fn stage(port: u16, area: &str, stage: &str) -> (Vec<usize>, Vec<f64>) {
    let (s, v) = get(port, &format!("/api/stage?area={area}&stage={stage}"));
    assert_eq!(s, 200, "{v}");
    let shape = v["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let values = v["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect();
    (shape, values)
}

/// Whether every node of `rect` (inclusive) is `want` and no other is.
pub fn rect_held(values: &[f64], width: usize, rect: [usize; 4], want: f64) -> bool {
    values.iter().enumerate().all(|(i, &v)| {
        let (x, y) = (i % width, i / width);
        let inside = (rect[0]..=rect[2]).contains(&x) && (rect[1]..=rect[3]).contains(&y);
        // Exactly the clamp's f32: a computed output near the value (seen:
        // 0.6250007 beside a clamp at 0.625) is not a clamped one.
        inside == (v as f32 == want as f32)
    })
}

pub fn path_exists(p: &Path) -> bool {
    std::fs::metadata(p).is_ok()
}
