//! What a run leaves behind: `.npy` recordings, `.npz` weights, the manifest
//! and the output directory's rules.

pub mod checkpoint;
pub mod lock;
pub mod manifest;
pub mod memory;
pub mod npy;
pub mod npz;
pub mod outdir;
pub mod previous;
pub mod recorder;

/// Digits of cycle numbers in the names of a run's files (frames,
/// checkpoints) that ends at `last`: at least six, so names sort in cycle
/// order within a run.
pub fn cycle_digits(last: u64) -> usize {
    (last.max(1).ilog10() as usize + 1).max(6)
}
