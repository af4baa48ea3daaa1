//! Training and testing (see the module documentation of [`super`]): one
//! [`Simulation`] of the grown network, run by [`Simulation::run_until`].
//! The protocol is its observers: a [`Trainer`] that starts every
//! presentation and tests after the compared epoch-sets, and a
//! [`ResponseProbe`] that reads a test's response.

use super::{
    compare_responses, count_bubbles, feedforward_input, permute_rows, row_permutations, Config,
    FeedForwardLinks, Outcome, Protocol, Reset, Response,
};
use crate::engine::{self, Engine};
use crate::equations::sigmoid;
use crate::experiments::ExperimentError;
use crate::model::Model;
use crate::network::Network;
use crate::simulation::{Observer, Simulation};
use crate::state::{AreaState, Stage, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

/// Indices the experiment needs from the grown network.
pub(super) struct Parts {
    pub retina: usize,
    pub visual: usize,
    pub r2vc: usize,
}

pub(super) fn parts(net: &Network) -> Result<Parts, ExperimentError> {
    let missing = |w: &str| ExperimentError::Failed(format!("self_org model has no {w}"));
    let retina = net.area_index("retina").ok_or_else(|| missing("retina"))?;
    let visual = net.area_index("visual").ok_or_else(|| missing("visual"))?;
    let r2vc = net
        .classes
        .iter()
        .position(|c| c.from == retina && c.to == visual && c.learn.is_some())
        .ok_or_else(|| missing("learning retina->visual class"))?;
    Ok(Parts {
        retina,
        visual,
        r2vc,
    })
}

/// The cortex area state a presentation starts from.
fn start_state(
    net: &Network,
    area: usize,
    how: Reset,
    amplitude: f32,
    rng: &mut ChaCha8Rng,
) -> Option<AreaState> {
    let a = &net.areas[area];
    let p = &a.neuron;
    match how {
        Reset::None => None,
        Reset::Rest => Some(AreaState::new(
            a.nodes(),
            sigmoid(0.0, p.theta_output, p.eps_output),
        )),
        Reset::Random => {
            let mut s = AreaState::new(a.nodes(), 0.0);
            for i in 0..a.nodes() {
                let act: f32 = amplitude * rng.random::<f32>();
                s.activation[i] = act;
                s.output[i] = sigmoid(act, p.theta_output, p.eps_output);
            }
            Some(s)
        }
    }
}

/// Replaces one area's state in the engine.
fn set_area(engine: &mut dyn Engine, area: usize, s: AreaState) -> Result<(), ExperimentError> {
    let mut state: State = engine.state().map_err(failed)?;
    state.areas[area] = s;
    engine.set_state(&state).map_err(failed)
}

/// Reads one test presentation's response: the retina->cortex weights and
/// the retina's output before the test's last cycle (what its neural
/// update uses), the cortex' net input and output after it.
struct ResponseProbe<'a> {
    net: &'a Network,
    ix: &'a Parts,
    /// The test's last cycle.
    last: u64,
    /// The weights, their class' scale and the retina's output the last
    /// update uses.
    inputs: Option<(Vec<f32>, f32, Vec<f32>)>,
    response: Option<Response>,
}

impl ResponseProbe<'_> {
    fn read_inputs(&mut self, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let w = sim.engine.read_weights(self.ix.r2vc)?;
        let scale = sim.engine.parameters().classes[self.ix.r2vc].scale;
        let pre = sim.engine.read_stage(self.ix.retina, Stage::Output)?;
        self.inputs = Some((w, scale, pre));
        Ok(())
    }
}

impl Observer for ResponseProbe<'_> {
    type Error = ExperimentError;

    fn fires(&self, t: u64) -> bool {
        t + 1 == self.last || t == self.last
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        if t + 1 == self.last {
            return self.read_inputs(sim);
        }
        let (w, scale, pre) = self.inputs.take().ok_or_else(|| {
            ExperimentError::Failed("self_org: a test ended before its inputs were read".into())
        })?;
        let mut v = sim.engine.read_stages(&[
            (self.ix.visual, Stage::NetInput),
            (self.ix.visual, Stage::Output),
        ])?;
        let output = v.pop().unwrap_or_default();
        let net_input = v.pop().unwrap_or_default();
        self.response = Some(Response {
            net_input,
            output,
            scale,
            feedforward: feedforward_input(&self.net.classes[self.ix.r2vc], scale, &w, &pre),
            weights: w,
        });
        Ok(())
    }
}

/// Passes the images through the network.
struct Tester<'a> {
    net: &'a Network,
    ix: &'a Parts,
    p: &'a Protocol,
    images: &'a [Vec<f32>],
}

impl Tester<'_> {
    /// Passes every image through the network from state `start` (see the
    /// module documentation of [`super`]), each test from the current
    /// cycle, and puts the simulation back as it was. The feed-forward part
    /// of each response is computed from the weights of the test's last
    /// neural update.
    fn test_from(
        &self,
        sim: &mut Simulation,
        rng: &mut ChaCha8Rng,
        start: &State,
    ) -> Result<Vec<Response>, ExperimentError> {
        // The scales too: a homeostatic area adjusts them during a test.
        let (saved, params) = (sim.engine.state()?, sim.engine.parameters());
        let (t, world) = (sim.cycle, sim.world.state());
        // Without calibration in tests the controller sits out, and comes
        // back with the saved state below.
        let controller = if self.p.calibrate_in_tests {
            None
        } else {
            Some(std::mem::take(&mut sim.homeostasis))
        };
        let mut out = Vec::with_capacity(self.images.len());
        for img in self.images {
            let mut s = start.clone();
            sim.engine.set_parameters(&params)?;
            let how = self.p.test_start;
            if let Some(a) =
                start_state(self.net, self.ix.visual, how, self.p.random_amplitude, rng)
            {
                s.areas[self.ix.visual] = a;
            }
            sim.engine.set_state(&s)?;
            sim.engine.set_output(self.ix.retina, img)?;
            sim.cycle = t;
            let mut probe = ResponseProbe {
                net: self.net,
                ix: self.ix,
                last: t + self.p.test_cycles.max(1) - 1,
                inputs: None,
                response: None,
            };
            if probe.last == t {
                probe.read_inputs(sim)?;
            }
            sim.run_until(probe.last + 1, &mut [&mut probe], |_| true)?;
            out.push(probe.response.ok_or_else(|| {
                ExperimentError::Failed("self_org: a test gave no response".into())
            })?);
        }
        if let Some(h) = controller {
            sim.homeostasis = h;
        }
        sim.engine.set_state(&saved)?;
        sim.engine.set_parameters(&params)?;
        sim.world.set_state(&world);
        sim.cycle = t;
        Ok(out)
    }

    /// [`Tester::test_from`] the current state.
    fn test_all(
        &self,
        sim: &mut Simulation,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Response>, ExperimentError> {
        let start = sim.engine.state()?;
        self.test_from(sim, rng, &start)
    }
}

/// The training protocol: presents each image for `present_cycles` cycles
/// after resetting the cortex, epoch-set after epoch-set; after each
/// epoch-set it traces the weights and, after the compared ones, tests.
struct Trainer<'a> {
    tester: Tester<'a>,
    rng: ChaCha8Rng,
    /// The shuffled control's permutations and its own random starts.
    shuffle_rng: ChaCha8Rng,
    perm: Vec<Vec<usize>>,
    /// The shuffled control's weights at each compared epoch-set.
    shuffled_weights: [Vec<f32>; 2],
    responses: [Vec<Response>; 2],
    shuffled: [Vec<Response>; 2],
    /// Grown, after `compare[0]`, after `compare[1]`.
    weights: [Vec<f32>; 3],
    weight_trace: Vec<[f64; 3]>,
}

impl Trainer<'_> {
    /// Presentations in the whole training.
    fn presentations(&self) -> u64 {
        self.tester.p.epoch_sets as u64 * self.tester.images.len() as u64
    }

    /// The cycles of the whole training.
    fn cycles(&self) -> u64 {
        self.presentations() * self.tester.p.present_cycles
    }

    /// Starts presentation `k` (counted over the whole training).
    fn begin(&mut self, k: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let Tester { net, ix, p, images } = self.tester;
        if let Some(s) = start_state(net, ix.visual, p.reset, p.random_amplitude, &mut self.rng) {
            set_area(sim.engine.as_mut(), ix.visual, s)?;
        }
        let img = &images[(k % images.len() as u64) as usize];
        sim.engine.set_output(ix.retina, img)?;
        if p.learn_from > 0 {
            sim.set_learning(ix.r2vc, false)?;
        }
        Ok(())
    }

    /// Whether cycle `t + 1` is the one of its presentation from which
    /// the links learn (only when that is not its first).
    fn learning_starts_after(&self, t: u64) -> bool {
        let p = self.tester.p;
        p.learn_from > 0 && (t + 1) % p.present_cycles == p.learn_from
    }

    /// After epoch-set `epoch`.
    fn end_epoch(&mut self, epoch: u32, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let (ix, p) = (self.tester.ix, self.tester.p);
        let w = sim.engine.read_weights(ix.r2vc)?;
        let n = w.len().max(1) as f64;
        self.weight_trace.push([
            w.iter().map(|&x| x as f64).sum::<f64>() / n,
            w.iter().filter(|&&x| x < 0.05).count() as f64 / n,
            w.iter().filter(|&&x| x > 0.95).count() as f64 / n,
        ]);
        if let Some(k) = p.compare.iter().position(|&e| e == epoch) {
            self.responses[k] = self.tester.test_all(sim, &mut self.rng)?;
            let mut start = sim.engine.state()?;
            let csr = &self.tester.net.classes[ix.r2vc].csr;
            let shuffled = permute_rows(csr, &w, &self.perm);
            start.weights[ix.r2vc] = shuffled.clone();
            self.shuffled_weights[k] = shuffled;
            self.shuffled[k] = self.tester.test_from(sim, &mut self.shuffle_rng, &start)?;
            self.weights[k + 1] = w;
        }
        Ok(())
    }
}

impl Observer for Trainer<'_> {
    type Error = ExperimentError;

    /// At the end of every presentation, and where its learning starts.
    fn fires(&self, t: u64) -> bool {
        (t + 1).is_multiple_of(self.tester.p.present_cycles) || self.learning_starts_after(t)
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        if self.learning_starts_after(t) {
            return Ok(sim.set_learning(self.tester.ix.r2vc, true)?);
        }
        // The presentations done.
        let done = (t + 1) / self.tester.p.present_cycles;
        let n = self.tester.images.len() as u64;
        if done.is_multiple_of(n) {
            self.end_epoch((done / n) as u32, sim)?;
        }
        if done < self.presentations() {
            self.begin(done, sim)?;
        }
        Ok(())
    }
}

/// Trains and tests (no figures). `backend` picks the engine.
pub fn simulate(cfg: &Config, backend: engine::Backend) -> Result<Outcome, ExperimentError> {
    let p = &cfg.protocol;
    p.check().map_err(ExperimentError::Failed)?;
    let model = Model::from_value(cfg.model.clone()).map_err(failed)?;
    let net = crate::growth::grow(&model).map_err(failed)?;
    let ix = parts(&net)?;
    let (rw, rh) = (net.areas[ix.retina].width, net.areas[ix.retina].height);
    let (vw, vh) = (net.areas[ix.visual].width, net.areas[ix.visual].height);
    let images = super::arm_images(p, rw, rh);
    let grown = net.classes[ix.r2vc].csr.weights.clone();
    let (engine, note) = engine::select(backend, net.clone()).map_err(failed)?;
    let mut sim = Simulation::new(&model, engine);
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(model.seed ^ 0x5bff_1ed0);
    let perm = row_permutations(&net.classes[ix.r2vc].csr, &mut shuffle_rng);
    let mut trainer = Trainer {
        tester: Tester {
            net: &net,
            ix: &ix,
            p,
            images: &images,
        },
        rng: ChaCha8Rng::seed_from_u64(model.seed ^ 0x05e1_f0e6),
        shuffle_rng,
        perm,
        responses: [Vec::new(), Vec::new()],
        shuffled: [Vec::new(), Vec::new()],
        shuffled_weights: [Vec::new(), Vec::new()],
        weights: [grown, Vec::new(), Vec::new()],
        weight_trace: Vec::new(),
    };
    // The control: two test sets before any training.
    let mut untrained = [Vec::new(), Vec::new()];
    for set in untrained.iter_mut() {
        *set = trainer.tester.test_all(&mut sim, &mut trainer.rng)?;
    }
    trainer.begin(0, &mut sim)?;
    let end = trainer.cycles();
    sim.run_until(end, &mut [&mut trainer], |_| true)?;
    let Trainer {
        responses,
        shuffled,
        weights,
        weight_trace,
        shuffled_weights,
        ..
    } = trainer;
    let class = &net.classes[ix.r2vc];
    let links = FeedForwardLinks {
        row_ptr: class.csr.row_ptr.to_vec(),
        col_idx: class.csr.col_idx.to_vec(),
        threshold: class.threshold,
        shuffled_weights,
    };
    let net_of =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(|r| r.net_input.clone()).collect() };
    let comparison = compare_responses(&net_of(&responses[0]), &net_of(&responses[1]));
    let shuffled_comparison = compare_responses(&net_of(&shuffled[0]), &net_of(&shuffled[1]));
    let lat =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(Response::without_feedforward).collect() };
    let feedforward_removed = compare_responses(&lat(&responses[0]), &lat(&responses[1]));
    let ff =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(|r| r.feedforward.clone()).collect() };
    let feedforward_only = compare_responses(&ff(&responses[0]), &ff(&responses[1]));
    let untrained = compare_responses(&net_of(&untrained[0]), &net_of(&untrained[1]));
    let all: Vec<&Response> = responses.iter().flatten().collect();
    let bubbles_per_response = all
        .iter()
        .map(|r| count_bubbles(&r.output, vw, vh) as f64)
        .sum::<f64>()
        / all.len().max(1) as f64;
    Ok(Outcome {
        images,
        responses,
        shuffled,
        weights,
        links,
        comparison,
        shuffled_comparison,
        feedforward_removed,
        feedforward_only,
        untrained,
        bubbles_per_response,
        weight_trace,
        engine: note,
        cycles: sim.cycle,
        cortex_size: (vw, vh),
    })
}
