//! A progress bar for runs longer than about a second: cycles done, cycles
//! per second, time left. Silent with `--quiet` and when stderr is not a
//! terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::cell::RefCell;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Shows itself only once a run has taken a second.
pub struct Progress {
    total: u64,
    enabled: bool,
    start: Instant,
    bar: RefCell<Option<ProgressBar>>,
}

impl Progress {
    pub fn new(total: u64, quiet: bool) -> Self {
        Progress {
            total,
            enabled: !quiet && std::io::stderr().is_terminal(),
            start: Instant::now(),
            bar: RefCell::new(None),
        }
    }

    /// Reports `done` cycles.
    pub fn tick(&self, done: u64) {
        if !self.enabled {
            return;
        }
        let mut bar = self.bar.borrow_mut();
        if bar.is_none() {
            if self.start.elapsed() < Duration::from_secs(1) {
                return;
            }
            let b = ProgressBar::with_draw_target(Some(self.total), ProgressDrawTarget::stderr());
            let style =
                ProgressStyle::with_template("{bar:40} {pos}/{len} cycles  {per_sec}  eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar());
            b.set_style(style);
            *bar = Some(b);
        }
        if let Some(b) = bar.as_ref() {
            b.set_position(done);
        }
    }

    pub fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}
