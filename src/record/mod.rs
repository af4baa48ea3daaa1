//! What a run leaves behind: `.npy` recordings, `.npz` weights, the manifest
//! and the output directory's rules.

pub mod checkpoint;
pub mod npy;
pub mod npz;
pub mod outdir;
pub mod recorder;
