//! `nsp live` (a run with a browser view) and `nsp view` (the page of a
//! finished run).

use super::{out, InputError};
use crate::LiveArgs;
use std::path::PathBuf;

/// Serves a live run until the process is stopped.
pub fn live(a: LiveArgs) -> anyhow::Result<()> {
    let opts = nsp::live::LiveOptions {
        model: a.model,
        seed: a.seed,
        backend: a.backend.into(),
        listen: a.listen.unwrap_or(std::net::Ipv4Addr::LOCALHOST.into()),
        port: a.port,
        out: a.out.unwrap_or_else(|| PathBuf::from("nsp-live")),
        paused: a.paused,
    };
    let live = nsp::live::start(&opts).map_err(|e| {
        if e.is_input() {
            anyhow::Error::from(InputError(e.to_string()))
        } else {
            anyhow::Error::from(e)
        }
    })?;
    // The first line is the URL (scripts and tests read it).
    out(&format!("{}\n", live.url))?;
    if let Some(t) = &live.token {
        out(&format!("token: {t}\n"))?;
    }
    live.serve();
    Ok(())
}

/// Writes DIR/view.html and prints its path.
pub fn view(dir: PathBuf) -> anyhow::Result<()> {
    match nsp::live::view::write(&dir) {
        Ok(path) => {
            out(&format!("{}\n", path.display()))?;
            Ok(())
        }
        Err(e) if e.is_input() => Err(InputError(e.to_string()).into()),
        Err(e) => Err(e.into()),
    }
}
