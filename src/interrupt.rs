//! Asking a run to stop: a flag the run loop reads after every stretch of
//! cycles. `nsp run` raises it from SIGINT and SIGTERM; a library caller
//! (a notebook, a test) raises it from any thread with [`StopFlag::request`].

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Shared by the run and whoever may ask it to stop.
#[derive(Clone, Debug, Default)]
pub struct StopFlag {
    /// The signal number that asked, or [`NO_SIGNAL`] for a plain request.
    signal: Arc<AtomicUsize>,
    raised: Arc<AtomicBool>,
}

/// The signal number a [`StopFlag::request`] without a signal records.
const NO_SIGNAL: usize = 0;

impl StopFlag {
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the run to stop after its current cycle.
    pub fn request(&self) {
        self.raised.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn is_raised(&self) -> bool {
        self.raised.load(Ordering::SeqCst)
    }

    /// The signal that asked, if a signal did.
    pub fn signal(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            NO_SIGNAL => None,
            s => i32::try_from(s).ok(),
        }
    }

    /// A flag raised by SIGINT or SIGTERM. A second such signal ends the
    /// process at once with exit code 128 + signal; the files it leaves
    /// still load (every `.npy` header counts only frames already on disk).
    #[cfg(unix)]
    pub fn on_signals() -> std::io::Result<StopFlag> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        use signal_hook::flag;
        let f = StopFlag::new();
        // A file size limit (SIGXFSZ) then fails the write with EFBIG, which
        // the run handles like a full disk, instead of killing it half-way.
        flag::register(
            signal_hook::consts::SIGXFSZ,
            Arc::new(AtomicBool::new(false)),
        )?;
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as the previous signal
            // left it: the first signal only raises it.
            flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&f.raised))?;
            flag::register_usize(sig, Arc::clone(&f.signal), sig as usize)?;
            flag::register(sig, Arc::clone(&f.raised))?;
        }
        Ok(f)
    }

    #[cfg(not(unix))]
    pub fn on_signals() -> std::io::Result<StopFlag> {
        Ok(StopFlag::new())
    }
}
