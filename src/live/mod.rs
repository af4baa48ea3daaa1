//! `nsp live`: the simulation-time work environment (thesis 3.2, Figure
//! 20) in the browser. A session thread runs the model with the one run
//! loop ([`session`]); a local HTTP server ([`server`]) serves the page,
//! streams frames over a WebSocket at the rate each client takes, and
//! takes the controls as a JSON API ([`protocol`]; docs/live.md).
//! [`view`] writes the page that scrubs through a finished run.

pub mod protocol;
pub mod server;
pub mod session;
pub mod view;

use crate::engine::Backend;
use crate::model::Model;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize};
use std::sync::Arc;
use thiserror::Error;

/// An answer other than 200, with the message sent as `{"error": ...}`.
#[derive(Clone, Debug, Error, PartialEq)]
#[error("{message}")]
pub struct ApiError {
    pub status: u16,
    pub message: String,
}

impl ApiError {
    pub fn new(status: u16, message: impl Into<String>) -> Self {
        ApiError {
            status,
            message: message.into(),
        }
    }

    /// Whether it is the caller's fault (bad model or flags: exit 2).
    pub fn is_input(&self) -> bool {
        (400..500).contains(&self.status)
    }
}

/// How `nsp live` starts.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    pub model: Option<PathBuf>,
    pub seed: Option<u64>,
    pub backend: Backend,
    /// Address to listen on: 127.0.0.1 unless told otherwise.
    pub listen: IpAddr,
    /// 0: any free port.
    pub port: u16,
    /// Where checkpoints are written.
    pub out: PathBuf,
    /// Start paused at cycle 0.
    pub paused: bool,
}

/// A running live session.
pub struct Live {
    pub addr: SocketAddr,
    /// The URL to open (with the token when one is needed).
    pub url: String,
    pub token: Option<String>,
    server: Arc<server::Server>,
}

/// A random token of 128 bits, hex.
fn new_token() -> String {
    use rand::RngCore;
    let mut b = [0u8; 16];
    rand::rng().fill_bytes(&mut b);
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Loads and grows the model, starts the simulation and the server.
pub fn start(opts: &LiveOptions) -> Result<Live, ApiError> {
    let mut model =
        Model::load(opts.model.as_deref()).map_err(|e| ApiError::new(400, e.to_string()))?;
    if let Some(s) = opts.seed {
        model.seed = s;
    }
    let session = session::spawn(
        session::SessionConfig {
            model,
            backend: opts.backend,
            out: opts.out.clone(),
        },
        opts.paused,
    )?;
    let http = tiny_http::Server::http(SocketAddr::new(opts.listen, opts.port)).map_err(|e| {
        ApiError::new(
            400,
            format!("cannot listen on {}:{}: {e}", opts.listen, opts.port),
        )
    })?;
    let addr = http
        .server_addr()
        .to_ip()
        .ok_or_else(|| ApiError::new(500, "the server has no IP address"))?;
    let token = (!opts.listen.is_loopback()).then(new_token);
    let host = if opts.listen.is_unspecified() || opts.listen.is_loopback() {
        format!("127.0.0.1:{}", addr.port())
    } else {
        addr.to_string()
    };
    let url = match &token {
        Some(t) => format!("http://{host}/?token={t}"),
        None => format!("http://{host}/"),
    };
    let server = Arc::new(server::Server {
        http,
        gate: server::Gate::new(addr, token.clone()),
        session,
        clients: AtomicUsize::new(0),
        next_client: AtomicU64::new(1),
    });
    Ok(Live {
        addr,
        url,
        token,
        server,
    })
}

impl Live {
    /// Serves until the process ends.
    pub fn serve(self) {
        self.server.serve();
    }
}
