//! The `node` experiment (thesis Section 5.1.1, Figures 23 and 40).
//!
//! 1. Figure 40: one node driven by an input ramp, computed twice: by a
//!    stand-alone implementation of the single-neuron equations written
//!    here from equations.md section 3 (it does not call
//!    [`crate::equations`]), and by the engines, where the node is a 1x1
//!    cortical area fed through a `one_to_one` link by a 1x1 input area
//!    whose output is clamped with [`crate::engine::Engine::set_output`]
//!    (each engine in a [`Simulation`] run by [`Simulation::run_until`]:
//!    an observer reads the node after each cycle and sets the next
//!    input). The report gives the largest absolute difference per engine
//!    over every cycle and the net-input, activation, output and
//!    depression stages.
//! 2. Figure 23: a row of nodes, each with its own constant input (a
//!    linearly varied input signal, as in the thesis), simulated on the
//!    engine; a heat map of activation over input and time and a plot of
//!    slices show where refractoriness makes the node oscillate.
//!    `oscillation_onset` is found by bisection on the stand-alone node
//!    (see [`oscillates`] for the definition).

use super::{round_to, ExperimentError, ExperimentOptions};
use crate::engine::{self, cpu::CpuEngine, gpu, Backend};
use crate::model::{Model, NeuronParams};
use crate::render::compose::stack_vertically;
use crate::render::{plot, HeatMap};
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use std::collections::BTreeMap;

mod figures;
mod report;
use figures::*;
pub use report::{AboveOnset, CharacterisationReport, EngineCheck, Link, Ramp, Report, StageDiffs};

/// The model: a 1x1 input area, a 1x1 cortical node, one link of weight 1
/// and gain 1, and the Neurobot II neuron parameters (with refractoriness).
pub const MODEL_JSON: &str = include_str!("../../../assets/experiments/node.json");

/// Cycles a constant input is held before its oscillation is judged.
pub const SETTLE_CYCLES: usize = 1000;
/// Cycles over which it is judged.
pub const WINDOW_CYCLES: usize = 200;
/// Peak-to-peak activation in the window above which a node oscillates.
pub const OSCILLATION_EPS: f64 = 1e-3;

/// One cycle of one node.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    pub net_input: f32,
    pub activation: f32,
    pub output: f32,
    pub depression: f32,
}

impl Sample {
    /// The largest absolute difference over the four stages.
    pub fn max_diff(&self, other: &Sample) -> f32 {
        [
            (self.net_input - other.net_input).abs(),
            (self.activation - other.activation).abs(),
            (self.output - other.output).abs(),
            (self.depression - other.depression).abs(),
        ]
        .into_iter()
        .fold(0.0, f32::max)
    }
}

/// The stand-alone single neuron: equations.md section 3 for one node whose
/// only input is one excitatory link of weight `c` and scale `w` from a
/// clamped sender with threshold `theta_e`, no inhibition, no noise. Plain
/// f32 arithmetic, written out here.
#[derive(Clone, Debug)]
pub struct StandaloneNode {
    p: NeuronParams,
    c: f32,
    w: f32,
    theta_e: f32,
    s: f32,
    d: f32,
    r: u32,
    avg: f32,
}

impl StandaloneNode {
    pub fn new(p: &NeuronParams, c: f32, w: f32, theta_e: f32) -> Self {
        StandaloneNode {
            p: p.clone(),
            c,
            w,
            theta_e,
            s: 0.0,
            d: 0.0,
            r: 0,
            avg: 0.0,
        }
    }

    /// The logistic `1 / (1 + exp((theta - x) / eps))`.
    fn logistic(x: f32, theta: f32, eps: f32) -> f32 {
        1.0 / (1.0 + ((theta - x) / eps).exp())
    }

    /// One update with the sender's output `u`.
    pub fn step(&mut self, u: f32) -> Sample {
        let p = &self.p;
        // Input: the link passes c (u - theta_E) when u is above threshold.
        let raw = if u > self.theta_e {
            self.c * (u - self.theta_e)
        } else {
            0.0
        };
        let a = self.w * raw;
        // No inhibitory input: the gate sits at its resting opening.
        let inh = 0.0f32;
        let gate = Self::logistic(inh, p.theta_inhibition, p.eps_inhibition);
        // Depression from the previous activation; refractory counter.
        let mut d = p.depression_growth * self.s + p.depression_decay * self.d;
        if self.r == 0 && d > p.depression_threshold {
            self.r = p.refractory_cycles;
        }
        let phi = if self.r > 0 {
            self.r -= 1;
            if self.r == 0 {
                d = 0.0;
            }
            p.refractory_gain.unwrap_or(p.depression_threshold)
        } else {
            1.0
        };
        let mut s = a * gate * phi + p.decay * self.s;
        if s < 0.0 {
            s = 0.0;
        }
        let o = Self::logistic(s, p.theta_output, p.eps_output);
        self.avg = p.average_damping * s + (1.0 - p.average_damping) * self.avg;
        self.s = s;
        self.d = d;
        Sample {
            net_input: a,
            activation: s,
            output: o,
            depression: d,
        }
    }

    /// The trace of a sequence of inputs from the resting state.
    pub fn trace(p: &NeuronParams, c: f32, w: f32, theta_e: f32, inputs: &[f32]) -> Vec<Sample> {
        let mut n = StandaloneNode::new(p, c, w, theta_e);
        inputs.iter().map(|&u| n.step(u)).collect()
    }
}

/// Whether a node held at constant input `u` oscillates: after
/// [`SETTLE_CYCLES`] cycles, the peak-to-peak range of its activation over
/// the next [`WINDOW_CYCLES`] cycles exceeds [`OSCILLATION_EPS`]. A node
/// that settles to a fixed point (or decays) has a range of zero there.
pub fn oscillates(trace: &[f32]) -> bool {
    peak_to_peak(trace) > OSCILLATION_EPS
}

/// The peak-to-peak activation in the judging window of a trace.
pub fn peak_to_peak(trace: &[f32]) -> f64 {
    let w =
        &trace[SETTLE_CYCLES.min(trace.len())..(SETTLE_CYCLES + WINDOW_CYCLES).min(trace.len())];
    let (lo, hi) = w
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v as f64), hi.max(v as f64))
        });
    if w.is_empty() {
        0.0
    } else {
        hi - lo
    }
}

/// The smallest period `p` (cycles) with `|a[t + p] - a[t]| < 1e-5` over the
/// judging window, if there is one up to 100.
pub fn period(trace: &[f32]) -> Option<usize> {
    let w =
        &trace[SETTLE_CYCLES.min(trace.len())..(SETTLE_CYCLES + WINDOW_CYCLES).min(trace.len())];
    (1..=100.min(w.len() / 2)).find(|&p| (0..w.len() - p).all(|t| (w[t + p] - w[t]).abs() < 1e-5))
}

/// The node's link parameters from the grown network: (c, w, theta_E).
fn link_of(net: &crate::network::Network) -> (f32, f32, f32) {
    let c = &net.classes[0];
    (c.csr.weights[0], c.scale, c.threshold)
}

/// The input area and the node's area of the node model.
const INPUT: usize = 0;
const NODE: usize = 1;

/// Feeds the node one input a cycle and reads its four stages after each
/// cycle: after reading cycle `t` it sets the input of cycle `t + 1`.
struct RampProbe<'a> {
    inputs: &'a [f32],
    samples: Vec<Sample>,
}

impl Observer for RampProbe<'_> {
    type Error = ExperimentError;

    fn fires(&self, _t: u64) -> bool {
        true
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let stages = [
            Stage::NetInput,
            Stage::Activation,
            Stage::Output,
            Stage::Depression,
        ];
        let asked: Vec<_> = stages.iter().map(|&s| (NODE, s)).collect();
        let v = sim.engine.read_stages(&asked)?;
        self.samples.push(Sample {
            net_input: v[0][0],
            activation: v[1][0],
            output: v[2][0],
            depression: v[3][0],
        });
        if let Some(&u) = self.inputs.get(t as usize + 1) {
            sim.engine.set_output(INPUT, &[u])?;
        }
        Ok(())
    }
}

/// Runs `inputs` through a simulation of the node network, one clamped
/// input per cycle, and reads the node's stages after each cycle.
fn engine_trace(sim: &mut Simulation, inputs: &[f32]) -> Result<Vec<Sample>, ExperimentError> {
    if let Some(&u) = inputs.first() {
        sim.engine.set_output(INPUT, &[u])?;
    }
    let mut probe = RampProbe {
        inputs,
        samples: Vec::with_capacity(inputs.len()),
    };
    sim.run_until(inputs.len() as u64, &mut [&mut probe], |_| true)?;
    Ok(probe.samples)
}

/// Largest differences, per stage.
fn diffs(a: &[Sample], b: &[Sample]) -> StageDiffs {
    let m = |f: fn(&Sample) -> f32| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (f(x) - f(y)).abs() as f64)
            .fold(0.0, f64::max)
    };
    StageDiffs {
        net_input: m(|s| s.net_input),
        activation: m(|s| s.activation),
        output: m(|s| s.output),
        depression: m(|s| s.depression),
    }
}

fn max_diff(a: &[Sample], b: &[Sample]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.max_diff(y) as f64)
        .fold(0.0, f64::max)
}

/// Bisection for the oscillation onset on `[lo, hi]` where `lo` does not
/// oscillate and `hi` does, to `tol`.
fn bisect_onset(osc: impl Fn(f32) -> bool, mut lo: f32, mut hi: f32, tol: f32) -> f32 {
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if osc(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &["max_abs_diff", "oscillation_onset"];

/// The node's neuron and link, as grown.
struct Node {
    p: NeuronParams,
    c: f32,
    w: f32,
    theta_e: f32,
}

impl Node {
    fn standalone(&self) -> StandaloneNode {
        StandaloneNode::new(&self.p, self.c, self.w, self.theta_e)
    }

    /// The activation of the stand-alone node held at input `u` over the
    /// settling and judging cycles.
    fn held(&self, u: f32) -> Vec<f32> {
        let mut n = self.standalone();
        (0..SETTLE_CYCLES + WINDOW_CYCLES)
            .map(|_| n.step(u).activation)
            .collect()
    }
}

/// Figure 40's ramp on every engine that runs, against the stand-alone
/// node.
struct EngineComparison {
    engines: BTreeMap<String, EngineCheck>,
    traces: Vec<(&'static str, Vec<Sample>)>,
    worst: f64,
}

impl EngineComparison {
    fn add(
        &mut self,
        key: &'static str,
        device: String,
        note: Option<String>,
        alone: &[Sample],
        tr: Vec<Sample>,
    ) {
        let d = max_diff(alone, &tr);
        self.worst = self.worst.max(d);
        self.engines.insert(
            key.into(),
            EngineCheck::ran(device, note, d, diffs(alone, &tr)),
        );
        self.traces.push((key, tr));
    }
}

fn compare_engines(
    model: &Model,
    net: &crate::network::Network,
    backend: Backend,
    inputs: &[f32],
    alone: &[Sample],
) -> Result<EngineComparison, ExperimentError> {
    let mut cmp = EngineComparison {
        engines: BTreeMap::new(),
        traces: Vec::new(),
        worst: 0.0,
    };
    {
        let mut sim = Simulation::new(model, Box::new(CpuEngine::new(net.clone())));
        let tr = engine_trace(&mut sim, inputs)?;
        cmp.add("cpu", sim.engine.device_name(), None, alone, tr);
    }
    if backend == Backend::Cpu {
        cmp.engines
            .insert("gpu".into(), EngineCheck::skipped("--backend cpu".into()));
    } else {
        match gpu::GpuEngine::new(net.clone(), gpu::GpuOptions::default()) {
            Ok(g) => {
                let mut sim = Simulation::new(model, Box::new(g));
                let tr = engine_trace(&mut sim, inputs)?;
                cmp.add("gpu", sim.engine.device_name(), None, alone, tr);
            }
            Err(e) => {
                cmp.engines
                    .insert("gpu".into(), EngineCheck::skipped(e.to_string()));
            }
        }
    }
    // The engine `--backend` selects (e.g. a multi-core CPU engine), when
    // it is not one of the two above.
    let (e, note) = engine::select(backend, net.clone()).map_err(ExperimentError::failed)?;
    let dev = e.device_name();
    let known =
        dev == "cpu reference" || cmp.traces.iter().any(|(k, _)| *k == "gpu") && e.kind() == "gpu";
    if !known {
        let mut sim = Simulation::new(model, e);
        let tr = engine_trace(&mut sim, inputs)?;
        cmp.add("selected", dev, Some(note), alone, tr);
    }
    Ok(cmp)
}

/// The oscillation onset, by a sweep and bisection on the stand-alone node.
fn oscillation(node: &Node) -> Oscillation {
    let sweep_levels = 241usize;
    let sweep_max = 1.5f32;
    let level = |k: usize| sweep_max * k as f32 / (sweep_levels - 1) as f32;
    let sweep: Vec<bool> = (0..sweep_levels)
        .map(|k| oscillates(&node.held(level(k))))
        .collect();
    let first = sweep.iter().position(|&o| o);
    let monotone = first.is_some_and(|k| sweep[k..].iter().all(|&o| o));
    let onset = first.map(|k| {
        if k == 0 {
            0.0
        } else {
            bisect_onset(|u| oscillates(&node.held(u)), level(k - 1), level(k), 1e-5)
        }
    });
    // Where the fixed point's depression reaches theta_D: D* = v_D s* /
    // (1 - omega_D), s* = w c u g0 / (1 - omega_S), g0 the resting gate.
    let p = &node.p;
    let g0 = 1.0 / (1.0 + ((p.theta_inhibition - 0.0) / p.eps_inhibition).exp()) as f64;
    let predicted =
        p.depression_threshold as f64 * (1.0 - p.depression_decay as f64) * (1.0 - p.decay as f64)
            / (p.depression_growth as f64 * g0 * (node.w * node.c) as f64)
            + node.theta_e as f64;
    let above = onset.map(|o| node.held((o + 0.05).min(sweep_max)));
    Oscillation {
        onset: onset.map(|o| round_to(o as f64, 5)),
        predicted: round_to(predicted, 6),
        definition: format!(
            "smallest constant input (the clamped sender output; net input = scale * weight * input) at which \
             the activation's peak-to-peak range over cycles {SETTLE_CYCLES}..{} exceeds {OSCILLATION_EPS}; \
             bisection to 1e-5 on the stand-alone node after a sweep of {sweep_levels} levels in [0, {sweep_max}]",
            SETTLE_CYCLES + WINDOW_CYCLES
        ),
        monotone,
        above: AboveOnset {
            input: onset.map(|o| round_to((o + 0.05).min(sweep_max) as f64, 5)),
            period: above.as_ref().and_then(|t| period(t)),
            peak_to_peak: above.as_ref().map(|t| peak_to_peak(t)),
        },
    }
}

/// The oscillation measures of the report.
struct Oscillation {
    onset: Option<f64>,
    predicted: f64,
    definition: String,
    monotone: bool,
    above: AboveOnset,
}

/// Reads one area's activation after every cycle into a heat map:
/// `values[node * cycles + t]`.
struct ActivationGrid {
    area: usize,
    cycles: usize,
    values: Vec<f32>,
}

impl Observer for ActivationGrid {
    type Error = ExperimentError;

    fn fires(&self, _t: u64) -> bool {
        true
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let a = sim.engine.read_stage(self.area, Stage::Activation)?;
        for (k, &v) in a.iter().enumerate() {
            self.values[k * self.cycles + t as usize] = v;
        }
        Ok(())
    }
}

/// Figure 23: a row of nodes, each at its own constant input.
struct Characterisation {
    levels: usize,
    cycles: usize,
    max: f32,
    /// `act[level * cycles + t]`.
    act: Vec<f32>,
    kind: &'static str,
    note: String,
    diff: f64,
}

/// Figure 23: a row of nodes with linearly varied constant inputs, on the
/// selected engine, against the stand-alone node.
fn characterise(
    model: &Model,
    node: &Node,
    opts: &ExperimentOptions,
) -> Result<Characterisation, ExperimentError> {
    let levels = if opts.quick { 31 } else { 61 };
    let cycles = if opts.quick { 80 } else { 120 };
    let max = 1.5f32;
    let inputs: Vec<f32> = (0..levels)
        .map(|k| max * k as f32 / (levels - 1) as f32)
        .collect();
    let mut row_model = model.clone();
    for a in &mut row_model.areas {
        a.size = [levels as u32, 1];
    }
    let row_net = crate::growth::grow(&row_model).map_err(ExperimentError::failed)?;
    let (eng, note) = engine::select(opts.backend, row_net).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(&row_model, eng);
    sim.engine.set_output(INPUT, &inputs)?;
    let mut grid = ActivationGrid {
        area: NODE,
        cycles,
        values: vec![0.0f32; levels * cycles],
    };
    sim.run_until(cycles as u64, &mut [&mut grid], |_| true)?;
    let act = grid.values;
    let mut diff = 0.0f64;
    for (k, &u) in inputs.iter().enumerate() {
        let mut n = node.standalone();
        for t in 0..cycles {
            let s = n.step(u);
            diff = diff.max((s.activation - act[k * cycles + t]).abs() as f64);
        }
    }
    Ok(Characterisation {
        levels,
        cycles,
        max,
        act,
        kind: sim.engine.kind(),
        note,
        diff,
    })
}

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// One seed's run, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let model_text = super::config::load(opts, "node", "node")?;
    let mut model = Model::from_value(model_text.clone()).map_err(ExperimentError::failed)?;
    model.seed = opts.seed_or(model.seed);
    let net = crate::growth::grow(&model).map_err(ExperimentError::failed)?;
    let (c, w, theta_e) = link_of(&net);
    let node = Node {
        p: net.areas[NODE].neuron.clone(),
        c,
        w,
        theta_e,
    };

    // ---- Figure 40: the ramp, stand-alone against each engine. ----------
    let ramp_cycles = if opts.quick { 240 } else { 600 };
    let u_max = 1.2f32;
    let inputs: Vec<f32> = (0..ramp_cycles)
        .map(|t| u_max * t as f32 / (ramp_cycles - 1) as f32)
        .collect();
    let alone = StandaloneNode::trace(&node.p, c, w, theta_e, &inputs);
    let cmp = compare_engines(&model, &net, opts.backend, &inputs, &alone)?;
    let osc = oscillation(&node);
    let ch = characterise(&model, &node, opts)?;

    let mut figures = vec![ramp_figure(opts, u_max, &alone, &cmp.traces)?];
    figures.extend(characterisation_figures(opts, &node, &ch)?);

    Ok(Report {
        experiment: "node",
        thesis: "Section 5.1.1, Figures 23 and 40",
        ramp: Ramp {
            cycles: ramp_cycles,
            input: [0.0, u_max],
        },
        link: Link {
            weight: c,
            scale: w,
            threshold: theta_e,
        },
        neuron: model_text["neuron"].clone(),
        engines_ran: cmp.traces.iter().map(|t| t.0.to_string()).collect(),
        engines: cmp.engines,
        max_abs_diff: cmp.worst,
        oscillation_onset: osc.onset,
        oscillation_onset_predicted: osc.predicted,
        oscillation_definition: osc.definition,
        oscillation_sweep_monotone: osc.monotone,
        oscillation_above_onset: osc.above,
        characterisation: CharacterisationReport {
            levels: ch.levels,
            cycles: ch.cycles,
            input: [0.0, ch.max],
            engine: ch.note,
            max_abs_diff_vs_standalone: ch.diff,
        },
        figures,
    })
}
