//! Growth (equations.md section 7): connectivity functions -> one CSR matrix
//! per link class, borders, initial weights, fan-in calibration.

use crate::model::Model;
use crate::network::Network;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum GrowthError {
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// Grows the network of a validated model from its seed.
pub fn grow(model: &Model) -> Result<Network, GrowthError> {
    let _ = model;
    todo!("growth")
}
