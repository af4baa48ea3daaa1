//! The runs of the `development` experiment: a retina of random blobs
//! feeding a map through broad gaussian links that learn, with and without
//! structural plasticity, through [`Simulation::run_until`].

use super::{ExperimentError, Protocol};
use crate::csr::Csr;
use crate::engine::{self, Backend};
use crate::model::Model;
use crate::simulation::{Observer, Simulation};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

/// The model: `retina` (input) and `map` (cortical), both `size x size`;
/// one learning gaussian class `r2m.exc`, plastic when `plastic`.
pub fn model_json(p: &Protocol, seed: u64, plastic: bool) -> serde_json::Value {
    let mut class = json!({
        "name": "exc",
        "priority": 1.0,
        "gain": p.gain,
        "weight": {"uniform": [0.3, 0.7]},
        "learn": {"rate": p.learn_rate, "theta_post": p.theta_post, "theta_pre": 0.1,
                  "rule": [1.0, -1.0, 0.0, 0.0]}
    });
    if plastic {
        class["plasticity"] = json!({
            "schedule": {"start": 0, "every": p.event_every, "end": p.cycles},
            "prune_below": p.prune_below,
            "for_cycles": p.for_cycles
        });
    }
    json!({
        "name": "development",
        "seed": seed,
        "neuron": {"decay": 0.3},
        "areas": [
            {"name": "retina", "size": [p.size, p.size], "kind": "input"},
            {"name": "map", "size": [p.size, p.size], "kind": "cortical",
             "calibration": {"mode": "manual"}}
        ],
        "links": [{
            "name": "r2m", "from": "retina", "to": "map", "border": "clip",
            "connectivity": {"type": "gaussian", "range": p.range, "sigma": p.sigma},
            "classes": [class]
        }]
    })
}

/// Presents a `blob x blob` square of output 1 at a random place of the
/// retina for `present` cycles, then a blank retina for `blank` cycles,
/// places drawn from the seed's own stream (the same for both runs).
struct Stimulus {
    retina: usize,
    size: usize,
    blob: usize,
    present: u64,
    period: u64,
    rng: ChaCha8Rng,
}

impl Stimulus {
    fn pattern(&mut self, t_next: u64) -> Vec<f32> {
        let mut out = vec![0.0; self.size * self.size];
        if t_next.is_multiple_of(self.period) {
            let span = (self.size - self.blob + 1) as u32;
            let x0 = (self.rng.next_u32() % span) as usize;
            let y0 = (self.rng.next_u32() % span) as usize;
            for y in y0..y0 + self.blob {
                for x in x0..x0 + self.blob {
                    out[y * self.size + x] = 1.0;
                }
            }
        }
        out
    }
}

impl Observer for Stimulus {
    type Error = ExperimentError;
    fn fires(&self, t: u64) -> bool {
        let next = t + 1;
        next.is_multiple_of(self.period) || next % self.period == self.present
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let values = self.pattern(t + 1);
        sim.engine.set_output(self.retina, &values)?;
        Ok(())
    }
}

/// One run's links before and after, and its link counts.
pub struct RunLinks {
    pub initial: Csr,
    pub last: Csr,
    pub link_counts: Vec<[u64; 2]>,
}

/// Runs the protocol on seed `seed`, with plasticity or without.
pub fn simulate(
    p: &Protocol,
    seed: u64,
    plastic: bool,
    backend: Backend,
) -> Result<RunLinks, ExperimentError> {
    let model = Model::from_value(model_json(p, seed, plastic)).map_err(ExperimentError::failed)?;
    let net = crate::growth::grow(&model).map_err(ExperimentError::failed)?;
    let initial = net.classes[0].csr.clone();
    let retina = net.area_index("retina").unwrap_or(0);
    let (engine, _) = engine::select(backend, net.clone())?;
    let mut sim = Simulation::new(&model, engine);
    let mut stim = Stimulus {
        retina,
        size: p.size,
        blob: p.blob,
        present: p.present,
        period: p.present + p.blank,
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0x626c_6f62),
    };
    let first = stim.pattern(0);
    sim.engine.set_output(retina, &first)?;
    sim.run_until(p.cycles, &mut [&mut stim], |_| true)?;
    let now = sim.network_now(&net).into_owned();
    let last = Csr {
        weights: sim.engine.read_weights(0)?,
        ..now.classes[0].csr.clone()
    };
    let link_counts = sim
        .plasticity
        .as_ref()
        .map(|pl| pl.classes[0].link_counts.clone())
        .unwrap_or_default();
    Ok(RunLinks {
        initial,
        last,
        link_counts,
    })
}
