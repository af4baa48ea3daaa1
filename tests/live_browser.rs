//! Both pages in Debian's chromium, headless, driven over the DevTools
//! protocol (a small CDP client on tungstenite): the live page's cycle
//! count moves, a hidden area is not sent, a clamp dragged on the page
//! holds that node's recorded output, pause stops the count; `nsp view`'s
//! page scrubs a finished run with no network. Screenshots go to
//! NSP_SCREENSHOT_DIR when set. Skips without chromium unless
//! NSP_REQUIRE_BROWSER=1.

mod live_common;
use live_common::*;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Chromium, if installed; else the test skips (or fails when required).
fn chromium() -> Option<PathBuf> {
    let found = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists());
    if found.is_none() {
        assert!(
            std::env::var("NSP_REQUIRE_BROWSER").as_deref() != Ok("1"),
            "NSP_REQUIRE_BROWSER=1 but no chromium at /usr/bin/chromium"
        );
        eprintln!("skipped: no chromium at /usr/bin/chromium (apt-get install chromium)");
    }
    found
}

/// A headless chromium showing one page, and a CDP session to it.
struct Browser {
    child: Child,
    ws: tungstenite::WebSocket<TcpStream>,
    next_id: u64,
    _profile: PathBuf,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Browser {
    fn open(exe: &Path, url: &str) -> Browser {
        let profile = temp_dir("chromium-profile");
        let mut child = Command::new(exe)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--remote-debugging-port=0",
                "--window-size=1400,1000",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(url)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("chromium starts");
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/..."
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(u) = line.split("DevTools listening on ").nth(1) {
                    let _ = tx.send(u.trim().to_string());
                }
            }
        });
        let browser_ws = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("chromium's DevTools URL");
        let port: u16 = browser_ws
            .split(':')
            .nth(2)
            .unwrap()
            .split('/')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        // The page target's own socket.
        let t = Instant::now();
        let page_ws = loop {
            let (_, body) = raw(port, format!("GET /json/list HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n").as_bytes())
                .unwrap_or_default();
            let list: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
            if let Some(u) = list
                .as_array()
                .and_then(|a| a.iter().find(|t| t["type"] == "page"))
                .and_then(|t| t["webSocketDebuggerUrl"].as_str())
            {
                break u.to_string();
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "no page target: {body}"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        let (ws, _) = tungstenite::connect(page_ws).expect("CDP connects");
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
            s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        }
        let ws = plain(ws);
        Browser {
            child,
            ws,
            next_id: 1,
            _profile: profile,
        }
    }

    /// One CDP command; its result.
    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let msg = json!({"id": id, "method": method, "params": params});
        self.ws
            .send(tungstenite::Message::text(msg.to_string()))
            .unwrap();
        loop {
            let m = self.ws.read().expect("CDP answers");
            if let tungstenite::Message::Text(t) = m {
                let v: Value = serde_json::from_str(&t).unwrap();
                if v["id"] == id {
                    assert!(v.get("error").is_none(), "{method}: {v}");
                    return v["result"].clone();
                }
            }
        }
    }

    /// Evaluates `expr` in the page (awaiting a promise); its value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "awaitPromise": true, "returnByValue": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    /// Waits up to `secs` for `expr` to be true.
    fn wait(&mut self, expr: &str, secs: u64) {
        let t = Instant::now();
        while self.eval(expr) != Value::Bool(true) {
            assert!(
                t.elapsed() < Duration::from_secs(secs),
                "never true: {expr}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn mouse(&mut self, kind: &str, x: f64, y: f64) {
        self.call(
            "Input.dispatchMouseEvent",
            json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
        );
    }

    /// A PNG of the page into NSP_SCREENSHOT_DIR/name (when set).
    fn screenshot(&mut self, name: &str) {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        let data = r["data"].as_str().unwrap();
        assert!(data.len() > 1000, "a screenshot of something");
        if let Ok(dir) = std::env::var("NSP_SCREENSHOT_DIR") {
            let bytes = decode_b64(data);
            std::fs::write(Path::new(&dir).join(name), bytes).unwrap();
        }
    }
}

/// The CDP socket is plain TCP on loopback; unwrap the TLS-or-not enum.
fn plain(
    ws: tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>,
) -> tungstenite::WebSocket<TcpStream> {
    let config = *ws.get_config();
    match ws.into_inner() {
        tungstenite::stream::MaybeTlsStream::Plain(s) => tungstenite::WebSocket::from_raw_socket(
            s,
            tungstenite::protocol::Role::Client,
            Some(config),
        ),
        _ => panic!("not plain TCP"),
    }
}

fn decode_b64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let b: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for ch in b.chunks(4) {
        let n = ch
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &c)| n | (val(c) as u32) << (18 - 6 * i));
        for k in 0..ch.len().saturating_sub(1) {
            out.push((n >> (16 - 8 * k)) as u8);
        }
    }
    out
}

#[test]
fn live_page_runs_hides_clamps_and_pauses() {
    let Some(exe) = chromium() else { return };
    let s = start(&[]);
    let mut b = Browser::open(&exe, &s.url);
    b.wait("window.nsp && nsp.frames > 2", 30);
    let c1 = b.eval("nsp.last.cycle").as_u64().unwrap();
    b.wait(&format!("nsp.last.cycle > {c1}"), 20);
    let shown = b.eval("document.getElementById('cycle').textContent");
    assert!(
        shown.as_str().unwrap().parse::<u64>().unwrap() > 0,
        "{shown}"
    );

    // Hide the visual area: the frames that come stop carrying it.
    b.eval("document.querySelector('.panel[data-area=visual] button.hide').click()");
    let f = b.eval("nsp.frames").as_u64().unwrap();
    b.wait(
        &format!("nsp.frames > {f} + 3 && !('visual' in nsp.last.areas)"),
        20,
    );
    let n = b.eval("nsp.frames").as_u64().unwrap();
    b.wait(&format!("nsp.frames > {n} + 2"), 20);
    assert_eq!(b.eval("'visual' in nsp.last.areas"), Value::Bool(false));
    assert_eq!(
        b.eval("'motor' in nsp.last.areas"),
        Value::Bool(true),
        "the others still come"
    );

    // Clamp a rectangle of motor by dragging with the clamp tool.
    b.eval("document.getElementById('clamp-tool').checked = true; document.getElementById('clamp-value').value = '0.625'; true");
    let r = b.eval(
        "(() => { const c = document.querySelector('.panel[data-area=motor] canvas'); \
         const r = c.getBoundingClientRect(); const s = c.width / nsp.state.areas.find(a => a.name === 'motor').shape[1]; \
         return [r.left, r.top, s]; })()",
    );
    let (left, top, cell) = (
        r[0].as_f64().unwrap(),
        r[1].as_f64().unwrap(),
        r[2].as_f64().unwrap(),
    );
    let at = |x: f64, y: f64| (left + (x + 0.5) * cell, top + (y + 0.5) * cell);
    let (x0, y0) = at(1.0, 1.0);
    let (x1, y1) = at(2.0, 3.0);
    b.mouse("mousePressed", x0, y0);
    b.mouse("mouseMoved", x1, y1);
    b.mouse("mouseReleased", x1, y1);
    b.wait(
        "document.getElementById('message').textContent.startsWith('clamped 6')",
        10,
    );
    let (shape, out) = stage(s.port, "motor", "output");
    assert!(rect_held(&out, shape[1], [1, 1, 2, 3], 0.625), "{out:?}");
    assert!(
        !rect_held(&out, shape[1], [1, 1, 2, 2], 0.625),
        "the comparator sees a wrong rect"
    );

    // A click (clamp tool off) plots a node's history.
    b.eval("document.getElementById('clamp-tool').checked = false; true");
    let (hx, hy) = at(4.0, 4.0);
    b.mouse("mousePressed", hx, hy);
    b.mouse("mouseReleased", hx, hy);
    b.wait(
        "nsp.history && nsp.history.x === 4 && nsp.history.cycles.length > 20",
        20,
    );
    b.mouse("mouseMoved", hx, hy);
    b.wait(
        "document.getElementById('tip').textContent.startsWith('motor (4, 4)')",
        10,
    );
    b.screenshot("live.png");

    // Pause through the page: the count stops.
    b.eval("document.getElementById('pause').click()");
    let st = wait_state(s.port, 10.0, |v| v["running"] == false);
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(state(s.port)["cycle"], st["cycle"]);
    b.wait(
        "document.getElementById('running').textContent === 'paused'",
        10,
    );
}

#[test]
fn view_page_scrubs_a_finished_run() {
    let Some(exe) = chromium() else { return };
    let dir = temp_dir("view-run");
    let out = dir.join("run");
    let st = Command::new(NSP)
        .args([
            "run",
            "--cycles",
            "60",
            "--backend",
            "cpu",
            "--record",
            "all",
            "--record-every",
            "3",
            "-q",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let v = Command::new(NSP).arg("view").arg(&out).output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let page = out.join("view.html");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("src=\"http"),
        "nothing loaded from the network"
    );
    let mut b = Browser::open(&exe, &format!("file://{}", page.display()));
    b.wait("window.nspView !== undefined", 20);
    assert_eq!(
        b.eval("document.querySelectorAll('.area').length").as_u64(),
        Some(5)
    );
    b.eval("{ const s = document.getElementById('scrub'); s.value = s.max; s.oninput(); true }");
    assert_eq!(
        b.eval("document.getElementById('cycle').textContent"),
        json!("57")
    );
    // Click a node: its series is plotted.
    b.eval("document.querySelector('.area[data-area=visual] canvas').dispatchEvent(new MouseEvent('click', {clientX: document.querySelector('.area[data-area=visual] canvas').getBoundingClientRect().left + 3, clientY: document.querySelector('.area[data-area=visual] canvas').getBoundingClientRect().top + 3})); true");
    assert_eq!(b.eval("nspView.node && nspView.node.i"), json!(0));
    assert!(
        b.eval("document.getElementById('frame-img').src.startsWith('data:image/png')")
            == Value::Bool(true)
    );
    b.eval("{ const s = document.getElementById('scrub'); s.value = 7; s.oninput(); true }");
    b.screenshot("live_view.png");
}
