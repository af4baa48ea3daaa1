//! `nsp live` without a browser: the JSON API drives the simulation and
//! its recorded state follows; the server survives hostile clients.

mod live_common;
use live_common::*;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

#[test]
fn state_step_pause_resume() {
    let s = start(&["--paused"]);
    let st = state(s.port);
    for k in ["cycle", "running", "cycles_per_second"] {
        assert!(st.get(k).is_some(), "no {k} in {st}");
    }
    assert_eq!(st["cycle"], 0);
    assert_eq!(st["running"], false);
    control(s.port, json!({"action": "step", "cycles": 7}));
    let st = wait_state(s.port, 20.0, |v| v["running"] == false && v["cycle"] == 7);
    assert_eq!(st["cycle"], 7);
    // A step of 7 runs 7, not 8: the check would catch an off-by-one.
    assert_ne!(st["cycle"], 8);
    control(s.port, json!({"action": "resume"}));
    wait_state(s.port, 20.0, |v| v["cycle"].as_u64().unwrap() > 20);
    control(s.port, json!({"action": "pause"}));
    let a = wait_state(s.port, 5.0, |v| v["running"] == false)["cycle"].clone();
    std::thread::sleep(Duration::from_millis(400));
    assert_eq!(state(s.port)["cycle"], a, "paused, the cycle count stands");
}

#[test]
fn clamp_holds_the_recorded_output_and_release_frees_it() {
    let s = start(&["--paused"]);
    let rect = [1usize, 2, 3, 4];
    let want = 0.625;
    let r = control(
        s.port,
        json!({"action": "clamp", "area": "visual", "rect": rect, "value": want}),
    );
    assert_eq!(r["clamped"], 9);
    control(s.port, json!({"action": "step", "cycles": 3}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 3 && v["running"] == false);
    let (shape, out) = stage(s.port, "visual", "output");
    assert_eq!(out.len(), shape[0] * shape[1]);
    assert!(rect_held(&out, shape[1], rect, want), "{out:?}");
    // The comparator catches a wrong value and a wrong rectangle.
    assert!(!rect_held(&out, shape[1], rect, want + 0.1));
    assert!(!rect_held(&out, shape[1], [1, 2, 3, 5], want));
    control(s.port, json!({"action": "release", "area": "visual"}));
    control(s.port, json!({"action": "step", "cycles": 3}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 6 && v["running"] == false);
    let (_, out) = stage(s.port, "visual", "output");
    assert!(
        !rect_held(&out, shape[1], rect, want),
        "released nodes run free again"
    );
    // Out-of-area clamps are refused with a message.
    let (st, v) = post(
        s.port,
        "/api/control",
        &json!({"action": "clamp", "area": "visual", "rect": [500, 500, 600, 600], "value": 1}),
    );
    assert_eq!(st, 400, "{v}");
    let (st, v) = post(
        s.port,
        "/api/control",
        &json!({"action": "clamp", "area": "nowhere", "rect": [0, 0, 0, 0], "value": 1}),
    );
    assert_eq!(st, 400);
    assert!(v["error"].as_str().unwrap().contains("nowhere"), "{v}");
}

#[test]
fn set_learning_restart_export_checkpoint() {
    let s = start(&["--paused"]);
    let model = control(s.port, json!({"action": "export"}))["model"].clone();
    let old = model["neuron"]["decay"].as_f64().unwrap();
    let new = if old == 0.25 { 0.5 } else { 0.25 };
    control(s.port, json!({"action": "step", "cycles": 4}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 4 && v["running"] == false);
    let r = control(
        s.port,
        json!({"action": "set", "path": "neuron.decay", "value": new}),
    );
    assert_eq!(r["value"].as_f64(), Some(new));
    let st = state(s.port);
    assert_eq!(
        st["cycle"], 4,
        "a parameter change carries on from the state"
    );
    let model = control(s.port, json!({"action": "export"}))["model"].clone();
    assert_eq!(model["neuron"]["decay"].as_f64(), Some(new));
    assert_ne!(model["neuron"]["decay"].as_f64(), Some(old));
    let (code, v) = post(
        s.port,
        "/api/control",
        &json!({"action": "set", "path": "neuron.nothing.x", "value": 1}),
    );
    assert_eq!(code, 400, "{v}");
    let (code, v) = post(
        s.port,
        "/api/control",
        &json!({"action": "set", "path": "neuron.decay", "value": "fast"}),
    );
    assert_eq!(code, 400, "{v}");

    // Learning of the first learning class off, then on again.
    let class = st["classes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["learning"] == true)
        .expect("a learning class")["name"]
        .as_str()
        .unwrap()
        .to_string();
    control(
        s.port,
        json!({"action": "learning", "class": class, "on": false}),
    );
    let learning = |st: &Value| {
        st["classes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == class.as_str())
            .unwrap()["learning"]
            .clone()
    };
    assert_eq!(learning(&state(s.port)), false);
    let m = control(s.port, json!({"action": "export"}))["model"].clone();
    let (link, cname) = class.split_once('.').unwrap();
    let learn_of = |m: &Value| {
        let l = m["links"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["name"] == link)
            .unwrap();
        l["classes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == cname)
            .unwrap()["learn"]
            .clone()
    };
    assert!(learn_of(&m).is_null(), "exported with learning off");
    control(
        s.port,
        json!({"action": "learning", "class": class, "on": true}),
    );
    assert_eq!(learning(&state(s.port)), true);
    let (code, _) = post(
        s.port,
        "/api/control",
        &json!({"action": "learning", "class": "no.such", "on": true}),
    );
    assert_eq!(code, 400);

    // A checkpoint into the session's out dir; the same cycle again is refused, not replaced.
    let r = control(s.port, json!({"action": "checkpoint"}));
    let dir = std::path::PathBuf::from(r["path"].as_str().unwrap());
    assert!(dir.starts_with(&s.out), "{dir:?}");
    assert!(dir.join("state.json").exists() || std::fs::read_dir(&dir).unwrap().count() > 0);
    let (code, v) = post(s.port, "/api/control", &json!({"action": "checkpoint"}));
    assert_eq!(code, 409, "{v}");

    // Restart with a seed: cycle 0, the new seed.
    control(s.port, json!({"action": "restart", "seed": 77}));
    let st = state(s.port);
    assert_eq!(
        (st["cycle"].as_u64(), st["seed"].as_u64()),
        (Some(0), Some(77))
    );
}

#[test]
fn switches_survive_a_parameter_change_and_reach_the_checkpoint() {
    let s = start(&["--paused"]);
    let class = "r2vc.exc";
    control(
        s.port,
        json!({"action": "learning", "class": class, "on": false}),
    );
    control(
        s.port,
        json!({"action": "cycling", "area": "motor", "on": false}),
    );
    control(
        s.port,
        json!({"action": "set", "path": "neuron.decay", "value": 0.4}),
    );
    let st = state(s.port);
    let of = |key: &str, list: &str, name: &str| {
        st[list]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()[key]
            .clone()
    };
    assert_eq!(
        of("learning", "classes", class),
        false,
        "a set keeps learning off"
    );
    assert_eq!(
        of("learns", "classes", class),
        true,
        "the class keeps its rule"
    );
    assert_eq!(
        of("cycling", "areas", "motor"),
        false,
        "a set keeps cycling off"
    );
    let r = control(s.port, json!({"action": "checkpoint"}));
    let dir = std::path::PathBuf::from(r["path"].as_str().unwrap());
    let header: Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    let learning = header["switches"]["learning"].as_array().unwrap();
    let updating = header["switches"]["updating"].as_array().unwrap();
    let off_classes = learning.iter().filter(|v| **v == false).count();
    let off_areas = updating.iter().filter(|v| **v == false).count();
    assert_eq!((off_classes, off_areas), (1, 1), "{}", header["switches"]);
    // Turned on again, the checkpoint would say so: the switch is the
    // engine's, not a copy the session keeps.
    control(
        s.port,
        json!({"action": "learning", "class": class, "on": true}),
    );
    control(s.port, json!({"action": "step", "cycles": 1}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 1 && v["running"] == false);
    let r = control(s.port, json!({"action": "checkpoint"}));
    let dir = std::path::PathBuf::from(r["path"].as_str().unwrap());
    let header: Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    let learning = header["switches"]["learning"].as_array().unwrap();
    assert!(
        learning.iter().all(|v| *v == true),
        "{}",
        header["switches"]
    );
}

#[test]
fn malformed_oversized_and_foreign_requests_are_refused() {
    let s = start(&["--paused"]);
    let p = s.port;
    for (body, why) in [
        ("{", "not JSON"),
        ("[]", "an array"),
        (r#"{"action":"fly"}"#, "unknown action"),
        (r#"{"action":"step","cycles":"many"}"#, "wrong type"),
        ("\u{0}\u{1}\u{2}", "binary"),
    ] {
        let (code, v) = request(p, "POST", "/api/control", &[], body);
        assert_eq!(code, 400, "{why}: {v}");
        assert!(
            serde_json::from_str::<Value>(&v).unwrap()["error"].is_string(),
            "{why}: {v}"
        );
    }
    let big = format!(r#"{{"action":"pause","x":"{}"}}"#, "a".repeat(200_000));
    let (code, _) = request(p, "POST", "/api/control", &[], &big);
    assert_eq!(code, 413);
    // Wrong Host (DNS rebinding) and a foreign Origin (another site's page).
    let (code, _) = raw(
        p,
        b"GET /api/state HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n",
    )
    .unwrap();
    assert_eq!(code, 403);
    let (code, _) = raw(p, b"GET /api/state HTTP/1.1\r\nConnection: close\r\n\r\n").unwrap();
    assert_eq!(code, 403, "no Host");
    let (code, _) = request(
        p,
        "POST",
        "/api/control",
        &[("Origin", "http://evil.example")],
        r#"{"action":"resume"}"#,
    );
    assert_eq!(code, 403);
    let own = format!("http://127.0.0.1:{p}");
    let (code, _) = request(
        p,
        "POST",
        "/api/control",
        &[("Origin", &own)],
        r#"{"action":"pause"}"#,
    );
    assert_eq!(code, 200, "the page's own origin may");
    let (code, _) = get(p, "/api/stage?area=visual");
    assert_eq!(code, 400);
    let (code, _) = get(p, "/api/stage?area=visual&stage=mood");
    assert_eq!(code, 400);
    let (code, _) = get(p, "/nothing");
    assert_eq!(code, 404);
    // Garbage on the socket and a client gone mid-request cost nothing.
    let _ = raw(p, b"\xff\xfe garbage\r\n\r\n");
    if let Ok(mut t) = TcpStream::connect(("127.0.0.1", p)) {
        let _ = t.write_all(
            b"POST /api/control HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 50\r\n\r\n{\"act",
        );
    }
    assert_eq!(state(p)["running"], false, "still answering");
}

/// The status of the answer to `request`, read up to the end of its head
/// (the server may keep the connection open).
fn status_of(port: u16, request: &[u8]) -> u16 {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request).unwrap();
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") && s.read(&mut byte).is_ok_and(|n| n == 1) {
        head.push(byte[0]);
    }
    let text = String::from_utf8_lossy(&head).into_owned();
    text.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

#[test]
fn a_declared_body_too_large_for_memory_is_refused_and_the_server_lives() {
    let s = start(&["--paused"]);
    let p = s.port;
    // More of them than the server has threads, with and without a good
    // Host: each is answered 413 and none costs the server its life.
    for k in 0..12 {
        let host = if k % 3 == 2 {
            "evil.example"
        } else {
            "127.0.0.1"
        };
        let length = if k % 2 == 0 {
            "1000000000000"
        } else {
            "18446744073709551615"
        };
        let req = format!(
            "POST /api/control HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {length}\r\n\r\n{{}}"
        );
        assert_eq!(status_of(p, req.as_bytes()), 413, "request {k}");
    }
    assert_eq!(state(p)["running"], false, "still answering");
    let (code, _) = request(p, "POST", "/api/control", &[], r#"{"action":"pause"}"#);
    assert_eq!(code, 200, "and acting");
}

#[test]
fn beyond_loopback_every_request_needs_the_token() {
    let s = start(&["--paused", "--listen", "0.0.0.0"]);
    let token = s.token.clone().expect("a token printed");
    assert!(s.url.contains(&token));
    let (code, _) = get(s.port, "/api/state");
    assert_eq!(code, 401);
    let (code, _) = get(s.port, "/api/state?token=wrong");
    assert_eq!(code, 401);
    let (code, v) = get(s.port, &format!("/api/state?token={token}"));
    assert_eq!(code, 200, "{v}");
    let auth = format!("Bearer {token}");
    let (code, _) = request(
        s.port,
        "POST",
        "/api/control",
        &[("Authorization", &auth)],
        r#"{"action":"step","cycles":1}"#,
    );
    assert_eq!(code, 200);
}

/// A WebSocket client of `/ws` on loopback.
fn ws(port: u16, origin: Option<&str>) -> Result<tungstenite::WebSocket<TcpStream>, String> {
    let stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://127.0.0.1:{port}/ws"
    ))
    .unwrap();
    if let Some(o) = origin {
        req.headers_mut().insert("Origin", o.parse().unwrap());
    }
    tungstenite::client(req, stream)
        .map(|(s, _)| s)
        .map_err(|e| e.to_string())
}

fn next_json(w: &mut tungstenite::WebSocket<TcpStream>) -> Value {
    loop {
        if let tungstenite::Message::Text(t) = w.read().expect("a message") {
            return serde_json::from_str(&t).unwrap();
        }
    }
}

#[test]
fn frames_stream_and_hidden_areas_are_not_sent() {
    let s = start(&[]);
    assert!(
        ws(s.port, Some("http://evil.example")).is_err(),
        "a foreign page may not watch"
    );
    let mut w = ws(s.port, None).unwrap();
    let hello = next_json(&mut w);
    assert_eq!(hello["type"], "hello");
    let client = hello["client"].as_u64().unwrap();
    // The frame in the slot when it joined was built for the others.
    let t = Instant::now();
    let f1 = loop {
        let f = next_json(&mut w);
        assert_eq!(f["type"], "frame");
        if f["areas"].get("visual").is_some() {
            break f;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "never sent visual");
    };
    let f2 = next_json(&mut w);
    assert!(
        f2["cycle"].as_u64() > f1["cycle"].as_u64(),
        "{} then {}",
        f1["cycle"],
        f2["cycle"]
    );
    assert_eq!(
        f1["areas"].as_object().unwrap().len(),
        5,
        "every area at first"
    );
    let r = post(
        s.port,
        "/api/view",
        &json!({"client": client, "areas": {"motor": "activation"}}),
    );
    assert_eq!(r.0, 200, "{}", r.1);
    // Frames built before the view changed may still come; then only motor.
    let t = Instant::now();
    loop {
        let f = next_json(&mut w);
        let names: Vec<&String> = f["areas"].as_object().unwrap().keys().collect();
        if names == ["motor"] {
            assert_eq!(f["areas"]["motor"]["stage"], "activation");
            break;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "still sent: {names:?}"
        );
    }
    for _ in 0..3 {
        let f = next_json(&mut w);
        assert!(f["areas"].get("visual").is_none(), "a hidden area was sent");
    }
    let (code, _) = post(
        s.port,
        "/api/view",
        &json!({"client": client, "areas": {"nowhere": "output"}}),
    );
    assert_eq!(code, 400);
    // A client that leaves mid-frame costs nothing: read a little, drop.
    let mut raw_ws = TcpStream::connect(("127.0.0.1", s.port)).unwrap();
    let port = s.port;
    raw_ws
        .write_all(format!("GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n").as_bytes())
        .unwrap();
    let mut some = [0u8; 64];
    let _ = raw_ws.read(&mut some);
    drop(raw_ws);
    drop(w);
    let c = state(s.port)["cycle"].as_u64().unwrap();
    wait_state(s.port, 10.0, |v| v["cycle"].as_u64().unwrap() > c);
}

/// 100 clients at once for NSP_LIVE_LOAD_S seconds (default 5; CI sets 30):
/// every answer a 200 or a 503 (too many WebSockets), the server alive after.
#[test]
fn a_hundred_clients_at_once() {
    let secs: u64 = std::env::var("NSP_LIVE_LOAD_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let s = start(&[]);
    let port = s.port;
    let end = Instant::now() + Duration::from_secs(secs);
    let threads: Vec<_> = (0..100)
        .map(|i| {
            std::thread::spawn(move || {
                let mut n = 0u64;
                let mut held = None;
                while Instant::now() < end {
                    let (code, _) = match i % 4 {
                        0 => request(port, "GET", "/api/state", &[], ""),
                        1 => request(port, "GET", "/api/stage?area=visual&stage=output", &[], ""),
                        2 => request(port, "POST", "/api/control", &[], r#"{"action":"resume"}"#),
                        _ => {
                            if held.is_none() {
                                held = ws(port, None).ok();
                            }
                            if let Some(w) = held.as_mut() {
                                let _ = next_json(w);
                            }
                            (200, String::new())
                        }
                    };
                    assert_eq!(code, 200, "client {i}");
                    n += 1;
                }
                n
            })
        })
        .collect();
    let total: u64 = threads
        .into_iter()
        .map(|t| t.join().expect("a client failed"))
        .sum();
    assert!(total >= 100, "{total} answers");
    let st = state(port);
    assert_eq!(st["running"], true, "{st}");
}

#[test]
fn cycling_off_freezes_an_area_and_on_lets_it_run() {
    let s = start(&["--paused"]);
    control(s.port, json!({"action": "step", "cycles": 5}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 5 && v["running"] == false);
    let all = |p: u16| -> Vec<Vec<f64>> {
        ["net_input", "activation", "average"]
            .iter()
            .map(|st| stage(p, "motor", st).1)
            .collect()
    };
    control(
        s.port,
        json!({"action": "cycling", "area": "motor", "on": false}),
    );
    let st = state(s.port);
    let motor = st["areas"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["name"] == "motor")
        .unwrap()
        .clone();
    assert_eq!(motor["cycling"], false);
    let before = all(s.port);
    control(s.port, json!({"action": "step", "cycles": 10}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 15 && v["running"] == false);
    assert_eq!(all(s.port), before, "a frozen area keeps its stages");
    control(
        s.port,
        json!({"action": "cycling", "area": "motor", "on": true}),
    );
    control(s.port, json!({"action": "step", "cycles": 10}));
    wait_state(s.port, 20.0, |v| v["cycle"] == 25 && v["running"] == false);
    // The same comparison catches an area that runs.
    assert_ne!(all(s.port), before, "cycling again, the area changes");
    let (code, _) = post(
        s.port,
        "/api/control",
        &json!({"action": "cycling", "area": "nowhere", "on": false}),
    );
    assert_eq!(code, 400);
}

#[test]
fn learning_off_keeps_the_weights_on_changes_them() {
    let s = start(&["--paused"]);
    let weights = |p: u16| -> Vec<f32> {
        let r = control(p, json!({"action": "checkpoint"}));
        let dir = std::path::PathBuf::from(r["path"].as_str().unwrap());
        nsp::record::npz::read_csr_npz(&dir.join("links/r2vc.exc.npz"))
            .expect("the class' weights in the checkpoint")
            .data
    };
    let step = |p: u16, n: u64| {
        let c = state(p)["cycle"].as_u64().unwrap();
        control(p, json!({"action": "step", "cycles": n}));
        wait_state(p, 30.0, |v| v["cycle"] == c + n && v["running"] == false);
    };
    step(s.port, 5);
    let w0 = weights(s.port);
    step(s.port, 40);
    let w1 = weights(s.port);
    assert_ne!(
        w0, w1,
        "learning on, the weights change (so the comparison can fail)"
    );
    control(
        s.port,
        json!({"action": "learning", "class": "r2vc.exc", "on": false}),
    );
    step(s.port, 40);
    assert_eq!(weights(s.port), w1, "learning off, the weights stay");
}
