//! nsp: the Neurobotics Simulation Package (Saxon 1991) as a GPU/CPU neural
//! field simulator.

pub mod csr;
pub mod engine;
pub mod equations;
pub mod growth;
pub mod model;
pub mod network;
pub mod record;
pub mod render;
pub mod schedule;
pub mod state;
pub mod world;
pub mod draw;
pub mod inspect;
pub mod progress;
pub mod run;
pub mod simulation;
pub mod bench;
pub mod experiments;
pub mod resources;
