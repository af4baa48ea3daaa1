//! nsp: the Neurobotics Simulation Package (Saxon 1991) as a GPU/CPU neural
//! field simulator.

pub mod bench;
pub mod csr;
pub mod draw;
pub mod engine;
pub mod equations;
pub mod experiments;
pub mod growth;
pub mod inspect;
pub mod interrupt;
pub mod model;
pub mod network;
pub mod progress;
pub mod record;
pub mod render;
pub mod resources;
pub mod run;
pub mod schedule;
pub mod simulation;
pub mod state;
pub mod world;
