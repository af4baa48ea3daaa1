//! Resource guards: before growing, compare what a model may take with what
//! this host can give, so a model that cannot fit is a clear error naming
//! its largest parts, not an out-of-memory crash.

use crate::growth::estimate;
use crate::model::{Model, ModelError};

/// Bytes of memory the OS says are available (`MemAvailable`), if known.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

fn gib(b: f64) -> String {
    format!("{:.2} GiB", b / (1u64 << 30) as f64)
}

/// Whether `b` instances of `net` in one CPU batch fit the memory
/// available, by [`crate::sweep::batch::batch_bytes`] (the estimate `nsp
/// inspect --batch` prints): checked before any instance is built.
pub fn check_batch_fits(net: &crate::network::Network, b: usize) -> Result<(), String> {
    let Some(avail) = available_memory() else {
        return Ok(());
    };
    let total = crate::sweep::batch::batch_bytes(net, b) as f64;
    if total <= avail {
        return Ok(());
    }
    Err(format!(
        "--batch {b}: the batch may need up to {} of memory, more than the {} available",
        gib(total),
        gib(avail)
    ))
}

/// Checks a model against `available` bytes (the host's when `None`).
pub fn check_fits(model: &Model, available: Option<f64>) -> Result<(), ModelError> {
    let Some(avail) = available.or_else(available_memory) else {
        return Ok(());
    };
    let (total, parts) = estimate::max_bytes(model);
    if total <= avail {
        return Ok(());
    }
    let largest: Vec<String> = parts
        .iter()
        .take(3)
        .map(|(name, b)| format!("{name} ~{}", gib(*b)))
        .collect();
    Err(ModelError::new(
        parts
            .first()
            .map(|p| p.0.split(' ').next().unwrap_or("links").to_string())
            .unwrap_or_else(|| "links".into()),
        format!(
            "the model may need up to {} of memory, more than the {} available (largest parts: {})",
            gib(total),
            gib(avail),
            largest.join(", ")
        ),
    ))
}
