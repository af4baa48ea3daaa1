//! nsp: the Neurobotics Simulation Package (Saxon 1991) as a GPU/CPU neural
//! field simulator.
//!
//! A [`Model`] (JSON, or the built-in Neurobot II) is grown into a
//! [`Network`] of areas and link classes; an [`Engine`] (the CPU reference,
//! the multi-core CPU engine or the GPU engine, chosen by [`Backend`])
//! runs it; a [`Simulation`] couples the engine to the world (arm, eye,
//! oscillators) and runs cycles, calling [`Observer`]s (recorders, the
//! frame drawer, checkpoints, your own) after the cycles they ask for.
//!
//! ```
//! use nsp::{engine, growth, Backend, MemoryRecorder, Model, Schedule, Simulation, Stage};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = Model::load(None)?; // the built-in Neurobot II
//! let net = growth::grow(&model)?;
//! let (engine, _note) = engine::select(Backend::Cpu, net.clone())?;
//! let mut sim = Simulation::new(&model, engine);
//!
//! // Record the visual area's output every 10th cycle for 100 cycles.
//! let items = nsp::model::parse_record_spec(&model, "visual.output", "record")?;
//! let mut rec = MemoryRecorder::new(&items, Schedule::new(0, 10, None), &sim.world);
//! sim.run_until(100, &mut [&mut rec], |_| true)?;
//! assert_eq!(rec.cycles, (0..100).step_by(10).collect::<Vec<i64>>());
//!
//! // Read a stage directly after the run.
//! let visual = net.area_index("visual").unwrap();
//! let activation = sim.engine.read_stage(visual, Stage::Activation)?;
//! assert_eq!(activation.len(), net.areas[visual].nodes());
//! # Ok(())
//! # }
//! ```
//!
//! `nsp run` is this loop with the file recorder, the frame drawer, the
//! numeric guard and the checkpointer as observers ([`run::run`]).
//!
//! The modules, by what a user does with them: build and check models
//! ([`model`], [`growth`], [`resources`], [`inspect`]); run them
//! ([`engine`], [`simulation`], [`world`], [`run`], [`interrupt`]); keep
//! and read results ([`record`]: `.npy` recordings, `.npz` weights,
//! checkpoints, the manifest, the output directory's rules; [`render`] and
//! [`draw`]: pictures; [`metrics`]: measures of sheets and series); the
//! thesis' experiments ([`experiments`]), parameter sweeps ([`sweep`]) and
//! benchmarks ([`mod@bench`]). [`equations`] holds each equation of
//! docs/equations.md once, as the engines' reference.

pub mod bench;
pub mod csr;
pub mod draw;
pub mod engine;
pub mod equations;
pub mod experiments;
pub mod growth;
pub mod homeostasis;
pub mod inspect;
pub mod interrupt;
pub mod live;
pub mod metrics;
pub mod model;
pub mod network;
mod progress;
pub mod record;
pub mod render;
pub mod resources;
pub mod run;
pub mod schedule;
pub mod simulation;
pub mod state;
pub mod sweep;
pub mod world;

pub use engine::{Backend, Engine, EngineError};
pub use interrupt::StopFlag;
pub use model::{Model, ModelError};
pub use network::Network;
pub use record::memory::MemoryRecorder;
pub use record::recorder::Recorder;
pub use schedule::Schedule;
pub use simulation::{Clamp, Observer, Simulation};
pub use state::{Stage, State};
