//! The HTTP and WebSocket side of a live session (tiny_http for HTTP,
//! tungstenite for the frames): the page, the JSON API, and the checks
//! every request passes first (Host, Origin, token, sizes, counts).

use super::protocol::{parse_control, ViewRequest, MAX_BODY};
use super::session::{Frame, Request, SessionHandle};
use super::ApiError;
use crate::state::Stage;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Read;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tiny_http::{Header, Method, Response};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

/// WebSocket clients at once; one more is answered 503.
pub const MAX_CLIENTS: usize = 32;
/// Threads taking HTTP requests.
const WORKERS: usize = 8;
/// The longest URL taken (paths and queries of this API are short).
const MAX_URL: usize = 2048;

const PAGE: &str = include_str!("../../assets/live/index.html");
const SCRIPT: &str = include_str!("../../assets/live/live.js");
const STYLE: &str = include_str!("../../assets/live/live.css");

/// What every request is checked against.
pub struct Gate {
    /// `Host` values accepted (`host:port`).
    pub hosts: Vec<String>,
    /// Listening on every address (0.0.0.0): any Host, the token guards.
    pub any_host: bool,
    /// Needed on every request when listening beyond loopback.
    pub token: Option<String>,
}

impl Gate {
    /// The hosts a server on `addr` is reached by: loopback names, and the
    /// listening address itself.
    pub fn new(addr: SocketAddr, token: Option<String>) -> Gate {
        let p = addr.port();
        let mut hosts = vec![
            format!("127.0.0.1:{p}"),
            format!("localhost:{p}"),
            format!("[::1]:{p}"),
        ];
        let own = addr.to_string();
        if !hosts.contains(&own) && !addr.ip().is_unspecified() {
            hosts.push(own);
        }
        let any_host = addr.ip().is_unspecified() && token.is_some();
        Gate {
            hosts,
            any_host,
            token,
        }
    }

    /// Refuses a request from the wrong place: a `Host` not ours (DNS
    /// rebinding), an `Origin` of another site (a page elsewhere driving
    /// the controls), or a missing or wrong token.
    pub fn check(&self, req: &tiny_http::Request) -> Result<(), ApiError> {
        let host = header(req, "Host").unwrap_or_default();
        let ours = |h: &str| self.any_host || self.hosts.iter().any(|x| x.eq_ignore_ascii_case(h));
        if !ours(&host) {
            return Err(ApiError::new(
                403,
                format!("Host \"{host}\" is not this server"),
            ));
        }
        if let Some(origin) = header(req, "Origin") {
            // A page of this server sends its own Host as Origin.
            let ok = origin
                .strip_prefix("http://")
                .is_some_and(|o| ours(o) && o.eq_ignore_ascii_case(&host));
            if !ok {
                return Err(ApiError::new(
                    403,
                    format!("Origin \"{origin}\" may not use this server"),
                ));
            }
        }
        if let Some(token) = &self.token {
            let given = header(req, "Authorization")
                .and_then(|a| a.strip_prefix("Bearer ").map(str::to_string))
                .or_else(|| query(req.url()).remove("token"));
            if !given.is_some_and(|g| same(g.as_bytes(), token.as_bytes())) {
                return Err(ApiError::new(401, "this server needs the token it printed"));
            }
        }
        Ok(())
    }
}

/// Compares secrets in time independent of where they differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn header(req: &tiny_http::Request, name: &str) -> Option<String> {
    req.headers()
        .iter()
        .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
        .map(|h| h.value.as_str().to_string())
}

/// The query of a URL as a map (percent-decoded).
pub fn query(url: &str) -> BTreeMap<String, String> {
    let Some((_, q)) = url.split_once('?') else {
        return BTreeMap::new();
    };
    q.split('&')
        .filter_map(|kv| kv.split_once('=').or(Some((kv, ""))))
        .map(|(k, v)| (decode(k), decode(v)))
        .collect()
}

fn decode(s: &str) -> String {
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let pair = (b[i] == b'%' && i + 2 < b.len())
            .then(|| Some(hex(b[i + 1])? * 16 + hex(b[i + 2])?))
            .flatten();
        match (b[i], pair) {
            (_, Some(v)) => {
                out.push(v);
                i += 2;
            }
            (b'+', None) => out.push(b' '),
            (c, None) => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

type Resp = Response<std::io::Cursor<Vec<u8>>>;

fn typed(body: impl Into<Vec<u8>>, ctype: &str, status: u16) -> Resp {
    let body: Vec<u8> = body.into();
    Response::from_data(body)
        .with_status_code(status)
        .with_header(Header::from_bytes("Content-Type", ctype).unwrap())
        .with_header(Header::from_bytes("Cache-Control", "no-store").unwrap())
        .with_header(Header::from_bytes("X-Content-Type-Options", "nosniff").unwrap())
}

fn json_resp(v: &Value, status: u16) -> Resp {
    typed(v.to_string(), "application/json", status)
}

fn error_resp(e: &ApiError) -> Resp {
    json_resp(&json!({"error": e.message}), e.status)
}

/// Everything the request threads share.
pub struct Server {
    pub http: tiny_http::Server,
    pub gate: Gate,
    pub session: SessionHandle,
    pub clients: AtomicUsize,
    pub next_client: AtomicU64,
}

impl Server {
    /// Takes requests on `WORKERS` threads until the session stops.
    pub fn serve(self: Arc<Self>) {
        let workers: Vec<_> = (0..WORKERS)
            .map(|_| {
                let s = self.clone();
                std::thread::spawn(move || s.work())
            })
            .collect();
        for w in workers {
            let _ = w.join();
        }
    }

    fn work(self: Arc<Self>) {
        while !self.session.shared.stop.load(Ordering::SeqCst) {
            match self.http.recv_timeout(Duration::from_millis(200)) {
                Ok(Some(req)) => self.clone().handle(req),
                Ok(None) => {}
                Err(_) => break,
            }
        }
    }

    fn handle(self: Arc<Self>, mut req: tiny_http::Request) {
        if req.body_length().is_some_and(|n| n > DRAIN_AT_MOST) {
            refuse_oversized(req);
            return;
        }
        if let Err(e) = self.gate.check(&req) {
            let _ = req.respond(error_resp(&e));
            return;
        }
        if req.url().len() > MAX_URL {
            let _ = req.respond(error_resp(&ApiError::new(414, "URL too long")));
            return;
        }
        let path = req.url().split('?').next().unwrap_or("").to_string();
        if path == "/ws" && *req.method() == Method::Get {
            self.upgrade(req);
            return;
        }
        let resp = match (req.method().clone(), path.as_str()) {
            (Method::Get, "/") => typed(PAGE, "text/html; charset=utf-8", 200),
            (Method::Get, "/live.js") => typed(SCRIPT, "text/javascript; charset=utf-8", 200),
            (Method::Get, "/live.css") => typed(STYLE, "text/css; charset=utf-8", 200),
            (Method::Get, "/api/state") => {
                json_resp(&self.session.shared.state.lock().unwrap().clone(), 200)
            }
            (Method::Get, "/api/stage") => self.stage(req.url()),
            (Method::Get, "/api/history") => self.history(req.url()),
            (Method::Post, "/api/control") => match body(&mut req) {
                Ok(b) => self.control(&b),
                Err(e) => error_resp(&e),
            },
            (Method::Post, "/api/view") => match body(&mut req) {
                Ok(b) => self.view(&b),
                Err(e) => error_resp(&e),
            },
            (_, "/" | "/live.js" | "/live.css" | "/api/state" | "/api/stage" | "/api/history") => {
                error_resp(&ApiError::new(405, "only GET here"))
            }
            (_, "/api/control" | "/api/view") => error_resp(&ApiError::new(405, "only POST here")),
            _ => error_resp(&ApiError::new(404, format!("nothing at {path}"))),
        };
        let _ = req.respond(resp);
    }

    fn answer(&self, r: Result<Value, ApiError>) -> Resp {
        match r {
            Ok(v) => json_resp(&v, 200),
            Err(e) => error_resp(&e),
        }
    }

    fn stage(&self, url: &str) -> Resp {
        let q = query(url);
        let (Some(area), Some(stage)) = (q.get("area"), q.get("stage")) else {
            return error_resp(&ApiError::new(
                400,
                "/api/stage needs ?area=NAME&stage=STAGE",
            ));
        };
        let (area, stage) = (area.clone(), stage.clone());
        self.answer(
            self.session
                .ask(|reply| Request::Stage { area, stage, reply }),
        )
    }

    fn history(&self, url: &str) -> Resp {
        let q = query(url);
        let num = |k: &str| q.get(k).and_then(|v| v.parse::<i64>().ok());
        let (Some(area), Some(x), Some(y)) = (q.get("area").cloned(), num("x"), num("y")) else {
            return error_resp(&ApiError::new(400, "/api/history needs ?area=NAME&x=X&y=Y"));
        };
        self.answer(
            self.session
                .ask(|reply| Request::History { area, x, y, reply }),
        )
    }

    fn control(&self, body: &[u8]) -> Resp {
        match parse_control(body) {
            Ok(c) => self.answer(self.session.ask(|reply| Request::Control(c, reply))),
            Err(m) => error_resp(&ApiError::new(400, m)),
        }
    }

    /// A client's choice of shown areas and stages.
    fn view(&self, body: &[u8]) -> Resp {
        let v: ViewRequest = match serde_json::from_slice(body) {
            Ok(v) => v,
            Err(e) => return error_resp(&ApiError::new(400, format!("view: {e}"))),
        };
        let state = self.session.shared.state.lock().unwrap().clone();
        let names: Vec<String> = state["areas"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x["name"].as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let mut shown = BTreeMap::new();
        for (area, stage) in &v.areas {
            let Some(i) = names.iter().position(|n| n == area) else {
                return error_resp(&ApiError::new(
                    400,
                    format!("view: no area named \"{area}\""),
                ));
            };
            match stage.parse::<Stage>() {
                Ok(s) => shown.insert(i, s),
                Err(m) => return error_resp(&ApiError::new(400, format!("view: {m}"))),
            };
        }
        let mut views = self.session.shared.views.lock().unwrap();
        match views.get_mut(&v.client) {
            Some(slot) => {
                *slot = shown;
                self.session
                    .shared
                    .views_changed
                    .store(true, Ordering::SeqCst);
            }
            None => return error_resp(&ApiError::new(404, format!("no client {}", v.client))),
        }
        json_resp(&json!({"ok": true}), 200)
    }

    /// Turns `GET /ws` into a WebSocket that sends this client's frames.
    fn upgrade(self: Arc<Self>, req: tiny_http::Request) {
        let key = header(&req, "Sec-WebSocket-Key");
        let is_ws = header(&req, "Upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
        let Some(key) = key.filter(|_| is_ws) else {
            let _ = req.respond(error_resp(&ApiError::new(400, "/ws is a WebSocket")));
            return;
        };
        if self.clients.fetch_add(1, Ordering::SeqCst) >= MAX_CLIENTS {
            self.clients.fetch_sub(1, Ordering::SeqCst);
            let _ = req.respond(error_resp(&ApiError::new(503, "too many clients")));
            return;
        }
        let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
        let resp = Response::empty(101)
            .with_header(Header::from_bytes("Sec-WebSocket-Accept", accept).unwrap());
        let stream = req.upgrade("websocket", resp);
        let id = self.next_client.fetch_add(1, Ordering::SeqCst);
        let s = self.clone();
        std::thread::spawn(move || {
            s.stream_frames(id, stream);
            s.session.shared.views.lock().unwrap().remove(&id);
            s.clients.fetch_sub(1, Ordering::SeqCst);
        });
    }

    /// Sends the newest frame whenever one is newer than the last sent:
    /// a slow client gets fewer frames, never a queue.
    fn stream_frames(&self, id: u64, stream: Box<dyn tiny_http::ReadWrite + Send>) {
        let config = WebSocketConfig::default().max_message_size(Some(MAX_BODY));
        let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
        let shared = &self.session.shared;
        // Shown at first: every area's output.
        let all = shared.state.lock().unwrap()["areas"]
            .as_array()
            .map_or(0, |a| a.len());
        let first: BTreeMap<usize, Stage> = (0..all).map(|a| (a, Stage::Output)).collect();
        shared.views.lock().unwrap().insert(id, first);
        shared.views_changed.store(true, Ordering::SeqCst);
        let hello = json!({"type": "hello", "client": id});
        if ws.send(Message::text(hello.to_string())).is_err() {
            return;
        }
        let mut last = 0u64;
        while !shared.stop.load(Ordering::SeqCst) {
            let frame = {
                let mut slot = shared.latest.lock().unwrap();
                while slot.as_ref().is_none_or(|f| f.seq <= last) {
                    let (s, _) = shared
                        .fresh
                        .wait_timeout(slot, Duration::from_millis(500))
                        .unwrap();
                    slot = s;
                    if shared.stop.load(Ordering::SeqCst) {
                        return;
                    }
                }
                slot.clone().unwrap()
            };
            last = frame.seq;
            let shown = shared
                .views
                .lock()
                .unwrap()
                .get(&id)
                .cloned()
                .unwrap_or_default();
            let text = frame_json(&frame, &shown, shared);
            if ws.send(Message::text(text)).is_err() {
                return; // gone: nothing more to do for it
            }
        }
        let _ = ws.close(None);
    }
}

/// One client's frame: only the areas it shows, at the stage it chose.
fn frame_json(
    f: &Frame,
    shown: &BTreeMap<usize, Stage>,
    shared: &super::session::Shared,
) -> String {
    let state = shared.state.lock().unwrap();
    let names: Vec<&str> = state["areas"]
        .as_array()
        .map(|a| a.iter().filter_map(|x| x["name"].as_str()).collect())
        .unwrap_or_default();
    let mut areas = serde_json::Map::new();
    for (&a, &s) in shown {
        let Some(name) = names.get(a) else { continue };
        if let Some((_, shape, _, values)) = f
            .areas
            .iter()
            .find(|(n, _, st, _)| n.as_str() == *name && *st == s)
        {
            areas.insert(
                name.to_string(),
                json!({"stage": s.name(), "shape": shape, "values": values}),
            );
        }
    }
    json!({"type": "frame", "cycle": f.cycle, "running": f.running,
           "cycles_per_second": f.cycles_per_second, "world": f.world, "areas": areas})
    .to_string()
}

/// The longest declared body a dropped request may leave to tiny_http,
/// which drains it into one buffer of the declared size. Longer ones
/// are [`refuse_oversized`]; those up to this are answered as usual
/// (413 past [`MAX_BODY`]).
const DRAIN_AT_MOST: usize = 16 << 20;

/// Answers a request that declares a body longer than
/// [`DRAIN_AT_MOST`] with 413, and never drops its body reader.
/// tiny_http 0.12 drains an unread body when the request is dropped, into
/// a buffer the size of the declared `Content-Length` (`EqualReader::drop`;
/// tiny-http/tiny-http PR 290): a request declaring a terabyte would
/// abort the whole process whatever the answer, and one declaring 2^64 - 1
/// bytes panics a server thread. So the answer goes out through `upgrade`
/// (the only way to write it and keep the reader) and the connection is
/// leaked for the life of the server: its socket stays open and
/// tiny_http's thread for that connection waits for good. Each such
/// request costs a thread and a file descriptor, not the session.
fn refuse_oversized(req: tiny_http::Request) {
    let e = ApiError::new(413, format!("a body may be at most {MAX_BODY} bytes"));
    let stream = req.upgrade("close", error_resp(&e));
    std::mem::forget(stream);
}

/// A request's body, refused past [`MAX_BODY`] bytes.
fn body(req: &mut tiny_http::Request) -> Result<Vec<u8>, ApiError> {
    if req.body_length().is_some_and(|n| n > MAX_BODY) {
        return Err(ApiError::new(
            413,
            format!("a body may be at most {MAX_BODY} bytes"),
        ));
    }
    let mut b = Vec::new();
    req.as_reader()
        .take(MAX_BODY as u64 + 1)
        .read_to_end(&mut b)
        .map_err(|e| ApiError::new(400, format!("cannot read the body: {e}")))?;
    if b.len() > MAX_BODY {
        return Err(ApiError::new(
            413,
            format!("a body may be at most {MAX_BODY} bytes"),
        ));
    }
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_decodes_and_splits() {
        let q = query("/api/stage?area=v%20c&stage=output&x");
        assert_eq!(q["area"], "v c");
        assert_eq!(q["stage"], "output");
        assert_eq!(q["x"], "");
        assert_eq!(query("/x?a=%zz%4")["a"], "%zz%4");
        assert!(query("/x").is_empty());
    }

    #[test]
    fn secrets_compare_whole() {
        assert!(same(b"abc", b"abc"));
        assert!(!same(b"abc", b"abd"));
        assert!(!same(b"abc", b"ab"));
    }
}
