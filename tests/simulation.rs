//! `Simulation::advance` runs the cycles the world leaves alone as one
//! `Engine::run` and gives exactly what as many `step`s give.

use nsp::engine::cpu::CpuEngine;
use nsp::engine::{Engine, EngineError};
use nsp::model::Model;
use nsp::simulation::Simulation;
use nsp::state::{Stage, State};
use std::sync::{Arc, Mutex};

/// The engine calls made, as (from, to) cycle ranges.
// Engines are Send (a simulation may run on another thread), so the log
// is shared through a mutex.
type Calls = Arc<Mutex<Vec<(u64, u64)>>>;

/// The reference engine, logging every `run` and `step` as (from, to).
struct Logged {
    inner: CpuEngine,
    log: Calls,
}

impl Engine for Logged {
    fn kind(&self) -> &'static str {
        "logged"
    }
    fn device_name(&self) -> String {
        "test".into()
    }
    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError> {
        self.inner.set_output(area, values)
    }
    fn step(&mut self, t: u64) -> Result<(), EngineError> {
        self.log.lock().unwrap().push((t, t + 1));
        self.inner.step(t)
    }
    fn run(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        self.log.lock().unwrap().push((from, to));
        self.inner.run(from, to)
    }
    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        self.inner.read_stage(area, stage)
    }
    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        self.inner.read_weights(class)
    }
    fn state(&mut self) -> Result<State, EngineError> {
        self.inner.state()
    }
    fn set_state(&mut self, state: &State) -> Result<(), EngineError> {
        self.inner.set_state(state)
    }
    fn parameters(&self) -> nsp::network::Parameters {
        self.inner.parameters()
    }
    fn set_parameters(&mut self, p: &nsp::network::Parameters) -> Result<(), EngineError> {
        self.inner.set_parameters(p)
    }
}

fn simulation(model: &Model) -> (Simulation, Calls) {
    let net = nsp::growth::grow(model).unwrap();
    let log = Arc::new(Mutex::new(Vec::new()));
    let engine = Logged {
        inner: CpuEngine::new(net),
        log: log.clone(),
    };
    (Simulation::new(model, Box::new(engine)), log)
}

/// Runs `cycles` by `advance` (observing every `observe`-th cycle) and by
/// `step`, checks both end in the same engine state, world and arm
/// events, and returns the engine calls `advance` made.
fn compare(model: &Model, cycles: u64, observe: u64) -> Vec<(u64, u64)> {
    let (mut a, log) = simulation(model);
    let (mut b, _) = simulation(model);
    let mut moves_a = Vec::new();
    while a.cycle < cycles {
        let ev = a.advance(cycles, |t| (t + 1) % observe == 0).unwrap();
        if let Some(m) = ev.arm {
            moves_a.push((a.cycle - 1, format!("{m:?}")));
        }
        // Observed cycles end a batch.
        let t = a.cycle - 1;
        assert!(
            t + 1 == cycles
                || (t + 1) % observe == 0
                || a.world.arm_fires(t)
                || a.world.input_fires(t + 1)
        );
    }
    let mut moves_b = Vec::new();
    for t in 0..cycles {
        if let Some(m) = b.step().unwrap().arm {
            moves_b.push((t, format!("{m:?}")));
        }
    }
    assert_eq!(a.cycle, cycles);
    assert_eq!(a.engine.state().unwrap(), b.engine.state().unwrap());
    assert_eq!(a.world.state(), b.world.state());
    assert_eq!(moves_a, moves_b);
    let calls = log.lock().unwrap().clone();
    // The calls cover 0..cycles, in order, without gaps.
    let mut at = 0;
    for &(from, to) in &calls {
        assert_eq!(from, at);
        assert!(to > from);
        at = to;
    }
    assert_eq!(at, cycles);
    calls
}

fn neurobot2(edit: impl FnOnce(&mut serde_json::Value)) -> Model {
    let mut v: serde_json::Value = serde_json::from_str(nsp::model::NEUROBOT2_JSON).unwrap();
    edit(&mut v);
    Model::from_json(&v.to_string()).unwrap()
}

#[test]
fn the_default_model_steps_every_cycle_and_matches() {
    // Its oscillator writes the engine every cycle: no batches.
    let calls = compare(&neurobot2(|_| {}), 120, 1000);
    assert_eq!(calls.len(), 120);
}

#[test]
fn a_sparser_world_batches_and_matches() {
    // Eye, oscillator and arm every fifth cycle; the disc moves every cycle.
    let model = neurobot2(|v| {
        let w = &mut v["world"];
        w["eye"]["schedule"] = serde_json::json!({"start": 0, "every": 5});
        w["arm"]["schedule"] = serde_json::json!({"start": 4, "every": 5});
        w["oscillators"][0]["schedule"] = serde_json::json!({"start": 0, "every": 5});
    });
    let calls = compare(&model, 300, 1000);
    assert_eq!(calls.len(), 60, "{calls:?}");
    assert!(calls.iter().all(|&(f, t)| t - f == 5));
    // An observer every 7th cycle cuts batches there too.
    let calls = compare(&model, 300, 7);
    assert!(calls.len() > 60 && calls.len() < 120, "{}", calls.len());
}

#[test]
fn a_model_without_a_world_runs_in_observed_batches() {
    let model = Model::from_json(
        r#"{"name": "noworld", "seed": 5,
            "areas": [{"name": "in", "size": [8, 8], "kind": "input"},
                      {"name": "a", "size": [8, 8]}],
            "links": [{"name": "in2a", "from": "in", "to": "a",
                       "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0},
                       "classes": [{"name": "exc", "weight": {"uniform": [0.2, 0.8]},
                                    "learn": {}}]},
                      {"name": "a2a", "from": "a", "to": "a",
                       "connectivity": {"type": "lateral_inhibition", "range": 3.0, "sigma_e": 0.8, "sigma_i": 1.6},
                       "classes": [{"name": "exc", "priority": 0.5, "weight": {"constant": 0.9}},
                                   {"name": "inh", "sign": "inhibitory", "priority": 0.5, "weight": {"constant": 0.3}}]}]}"#,
    )
    .unwrap();
    let calls = compare(&model, 300, 50);
    assert_eq!(
        calls,
        (0..6).map(|i| (50 * i, 50 * i + 50)).collect::<Vec<_>>()
    );
}
