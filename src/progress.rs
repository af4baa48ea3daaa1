//! A progress bar for runs longer than about a second: cycles done, cycles
//! per second, time left. Silent with `--quiet` and when stderr is not a
//! terminal.
//!
//! The rate and the time left are computed here ([`rate_and_eta`]), from
//! the cycles done since the run started and the time since then, not by
//! indicatif: the bar appears only after a second, with the cycles of that
//! second already done, and the engine reports cycles in batches, so
//! indicatif's own estimate (positions per second since the bar appeared)
//! showed millions of cycles per second and `eta 0s` throughout.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::cell::RefCell;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Cycles per second of a run that has done `done` cycles in `elapsed`,
/// and the time the `total - done` cycles left will take at that rate;
/// `None` before any cycle or any time has passed.
pub fn rate_and_eta(done: u64, total: u64, elapsed: Duration) -> Option<(f64, Duration)> {
    let secs = elapsed.as_secs_f64();
    if done == 0 || secs <= 0.0 {
        return None;
    }
    let rate = done as f64 / secs;
    let left = total.saturating_sub(done) as f64 / rate;
    Some((
        rate,
        Duration::try_from_secs_f64(left).unwrap_or(Duration::MAX),
    ))
}

/// A rate as the bar shows it: `0.52`, `8.3`, `1234`.
fn fmt_rate(rate: f64) -> String {
    if rate < 10.0 {
        format!("{rate:.2}")
    } else if rate < 100.0 {
        format!("{rate:.1}")
    } else {
        format!("{rate:.0}")
    }
}

/// A time left as the bar shows it: `7s`, `3m 05s`, `2h 03m`.
pub fn fmt_eta(d: Duration) -> String {
    // Round up: "0s" only when nothing is left.
    let s = d.as_secs() + u64::from(d.subsec_nanos() > 0);
    if s < 60 {
        format!("{s}s")
    } else if s < 3600 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    }
}

/// What the bar shows after its counter: `1234 cycles/s  eta 3m 05s`.
pub fn status_text(done: u64, total: u64, elapsed: Duration) -> String {
    match rate_and_eta(done, total, elapsed) {
        Some((rate, eta)) => format!("{} cycles/s  eta {}", fmt_rate(rate), fmt_eta(eta)),
        None => "- cycles/s  eta -".into(),
    }
}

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
        let elapsed = self.start.elapsed();
        let mut bar = self.bar.borrow_mut();
        if bar.is_none() {
            if elapsed < Duration::from_secs(1) {
                return;
            }
            let b = ProgressBar::with_draw_target(Some(self.total), ProgressDrawTarget::stderr());
            let style = ProgressStyle::with_template("{bar:40} {pos}/{len} cycles  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            b.set_style(style);
            *bar = Some(b);
        }
        if let Some(b) = bar.as_ref() {
            b.set_message(status_text(done, self.total, elapsed));
            b.set_position(done);
        }
    }

    pub fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_reports_cycles_per_second_of_the_run() {
        let s = Duration::from_secs_f64;
        let (rate, eta) = rate_and_eta(500, 2000, s(1.0)).unwrap();
        assert!((rate - 500.0).abs() < 1e-9, "{rate}");
        assert_eq!(eta, s(3.0));
        // The bar appears after a second with the first second's cycles done;
        // the rate is that of the run, not of the bar's first millisecond.
        let text = status_text(6000, 10000, s(1.2));
        assert!(text.contains("5000 cycles/s"), "{text}");
        assert!(text.contains("eta 1s"), "{text}");
        let (rate, _) = rate_and_eta(6000, 10000, s(1.2)).unwrap();
        assert!(rate < 1e4, "{rate}");
        // Slow runs: a fraction of a cycle per second, hours left.
        let text = status_text(3, 2000, s(10.0));
        assert!(text.contains("0.30 cycles/s"), "{text}");
        assert!(text.contains("eta 1h 50m"), "{text}");
        let text = status_text(100, 1000, s(10.0));
        assert!(
            text.contains("10.0 cycles/s") && text.contains("eta 1m 30s"),
            "{text}"
        );
        // Nothing left: 0s; nothing done yet: no guess.
        assert!(status_text(2000, 2000, s(4.0)).ends_with("eta 0s"));
        assert!(rate_and_eta(0, 2000, s(1.0)).is_none());
        assert!(rate_and_eta(10, 2000, Duration::ZERO).is_none());
        // The time left shrinks as the run goes on at a steady rate.
        let etas: Vec<Duration> = (1..=4)
            .map(|k| rate_and_eta(k * 250, 1000, s(k as f64)).unwrap().1)
            .collect();
        assert_eq!(etas, vec![s(3.0), s(2.0), s(1.0), s(0.0)]);
    }
}
