//! The multi-core CPU engine: the reference engine's arithmetic, bit for
//! bit, with the rows of every area split across rayon's threads and the
//! passes arranged for memory bandwidth.
//!
//! What makes it the same as [`super::cpu::CpuEngine`], whatever the thread
//! count:
//! - every row's sum `S_k,i` is accumulated in CSR order from `+0.0`, every
//!   node adds its classes' `w_k S_k,i` in class order, and the node and
//!   learning updates are the expressions of [`crate::equations`];
//! - no row depends on another row of the same cycle: presynaptic values
//!   come from per-cycle buffers made before the rows run, so which thread
//!   takes which rows, and in what order, changes nothing.
//!
//! What makes it fast:
//! - the thresholded presynaptic value `t_j = (o_j - theta) [o_j > theta]`
//!   is made once per source area and class threshold per cycle, so a link
//!   costs one gather, one multiply and one add (`c * t_j` is the very
//!   product the reference forms; for `o_j <= theta` it is `+-0`, which
//!   leaves the sum unchanged, as the reference's `+ 0.0` does, because a
//!   sum started at `+0.0` never becomes `-0.0` when rounding to nearest;
//!   a class holding a NaN or
//!   infinite weight takes the reference's branch instead);
//! - rows are summed several at a time, each in its own order, so the
//!   additions of different rows overlap instead of waiting on each other:
//!   16 rows in the lanes of AVX-512 gathers, 8 with AVX2, 8 interleaved
//!   scalar rows elsewhere ([`Kernel`], chosen at run time; every kernel is
//!   tested against the reference), with software prefetch of the links
//!   ahead; with the vector kernels classes are read (and learning ones
//!   learn) from a sliced copy (`sliced.rs`: 16 rows' `j`-th links side by
//!   side, 16-bit columns where the source allows, no weights where they
//!   are all one value), so that only `t_j` is gathered;
//! - learning, whose links are independent, runs 16 (or 8) links at a
//!   time straight through a chunk's rows;
//! - one pass per cycle: a chunk of rows gets its input, its node update and
//!   then the learning of its rows while their links are still in cache
//!   (learning of row `i` needs only `s*_i`, just updated, and the
//!   start-of-phase presynaptic outputs), so a learning link costs one read
//!   from memory instead of two;
//! - no allocation per cycle; outputs are written in place, because the
//!   rows read the per-cycle buffers, not the outputs (only a neural area
//!   that feeds a learning class has its outputs copied at the start of a
//!   cycle in which both fire: learning needs the raw start-of-phase `o_j`).
//! - the cycles of one [`Engine::run`] run on one of rayon's threads, so
//!   no thread outside the pool hands each cycle's pass over and sleeps;
//! - the numeric guard's scan ([`Engine::find_non_finite`]) is one
//!   branch-free pass over the float stages when there is nothing to find.
//!
//! With [`ParallelEngine::set_profiling`] the engine counts where its time
//! goes ([`Profile`], `nsp bench --profile`).

use super::cpu::{
    check_state_shape, host_set_output, host_stage, host_state, host_weights, initial_state,
};
use super::{Engine, EngineError, NonFinite};
use crate::equations::{self, LearnParams, NodePrev};
use crate::model::Sign;
use crate::network::{Network, Parameters};
use crate::state::{AreaState, Stage, State};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

mod calibrate;
mod pass;
mod plan;
mod profile;
mod scalar;
mod sliced;
#[cfg(target_arch = "x86_64")]
mod x86;

pub use calibrate::{choose as choose_kernel, Calibration};
use plan::*;
use profile::*;
pub use profile::{AreaProfile, ClassProfile, Profile};
use scalar::*;
use sliced::{SliceView, Sliced, SlicedCols, SLICE};
#[cfg(target_arch = "x86_64")]
use x86::{update_blocks_avx2, update_blocks_avx512};

/// Tuning of the work split. None of it changes a result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParallelOptions {
    /// Links (over all classes into an area) a chunk of rows aims at: small
    /// enough for the chunk's links to stay in cache between its input and
    /// learning passes, large enough to amortise scheduling.
    pub chunk_links: usize,
    /// Most rows in one chunk (bounds the node-update work of a chunk).
    pub chunk_rows: usize,
    /// A cycle with less work than this (links plus nodes) runs on the
    /// calling thread: spreading it would cost more than it saves.
    pub sequential_below: usize,
    /// Which instruction set the link loops use.
    pub kernel: Kernel,
    /// With AVX2 or AVX-512: classes with at least this mean fan-in sum
    /// 8 rows at a time from contiguous loads of each row's links, one
    /// gather of `t_j` per 8 links and an 8x8 transpose of the products
    /// ([`Kernel`]'s gathers of columns and weights cost more load slots);
    /// sparser classes gather across rows. 0: always; `usize::MAX`: never.
    pub transpose_min_fan_in: usize,
    /// Read 16-bit columns where [`narrow_columns`] allows; `false` (the
    /// default): the network's 32-bit columns for every class. The tests
    /// run both (bit-identical); off by default because it was not
    /// measured faster (docs/benchmarks.md, "16-bit columns").
    pub narrow_columns: bool,
    /// With AVX2 or AVX-512: classes are summed (and learning ones learn)
    /// from a sliced copy of their links (`sliced.rs`), one gather (or 16
    /// scalar loads) per 16 links instead of three gathers; learning
    /// classes only where `chunk_rows` is a whole number of slices. `false`: the CSR kernels only (for A/B
    /// measurements and tests of both paths).
    pub sliced: bool,
    /// Sliced copies keep 16-bit columns where the source area has at
    /// most 65536 nodes: a link streams 6 bytes instead of 8 (or 2 where
    /// the class' weights are all one value and none are streamed).
    /// `false`: 32-bit columns in every copy (A/B and tests).
    pub narrow_slices: bool,
}

impl Default for ParallelOptions {
    fn default() -> Self {
        ParallelOptions {
            chunk_links: 24 * 1024,
            chunk_rows: 2048,
            sequential_below: 24 * 1024,
            kernel: Kernel::Auto,
            transpose_min_fan_in: 12,
            narrow_columns: false,
            sliced: true,
            narrow_slices: true,
        }
    }
}

/// The link loops' instruction set. Every kernel computes the same bits
/// (tests/parallel.rs runs each against the reference); they differ in
/// speed only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The engine: the fastest vector kernel this CPU has, measured on the
    /// network when the first engine for it is built (the widest unless
    /// another is clearly faster; see [`Calibration`]).
    Auto,
    /// Portable Rust.
    Scalar,
    /// x86-64 AVX2 (with FMA) gathers, 8 rows (input) or 8 links
    /// (learning) at once.
    Avx2,
    /// [`Kernel::Avx2`], the sliced copies' presynaptic values (the input
    /// pass' `t_j`, learning's outputs) fetched by one scalar load each
    /// instead of the gather instruction.
    Avx2Loads,
    /// x86-64 AVX-512F gathers, 16 at once.
    Avx512,
    /// [`Kernel::Avx512`], the sliced copies' presynaptic values (the
    /// input pass' `t_j`, learning's outputs) fetched by one scalar load
    /// each instead of the gather instruction: faster where the gather is
    /// microcoded (Zen 4: about a fifth off edelman's cycle).
    Avx512Loads,
}

impl Kernel {
    /// The vector kernels, widest first (the calibration's candidates, in
    /// the order it prefers them).
    pub const VECTOR: [Kernel; 4] = [
        Kernel::Avx512,
        Kernel::Avx512Loads,
        Kernel::Avx2,
        Kernel::Avx2Loads,
    ];

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self.isa() {
            Kernel::Auto | Kernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            // The node kernel's exponential fuses its multiply-adds.
            Kernel::Avx2 => {
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::is_x86_feature_detected!("avx512f"),
            _ => false,
        }
    }

    /// `Auto` resolved by the feature flags alone: the widest this CPU
    /// has. (The vector kernels read the same link layouts; which of them
    /// an engine runs it measures: [`Calibration`].)
    pub fn resolve(self) -> Kernel {
        match self {
            Kernel::Auto if Kernel::Avx512.available() => Kernel::Avx512,
            Kernel::Auto if Kernel::Avx2.available() => Kernel::Avx2,
            Kernel::Auto => Kernel::Scalar,
            k => k,
        }
    }

    /// The instruction set: the kernel with the gather instruction
    /// (`Avx512Loads` -> `Avx512`); every loop but the sliced copies'
    /// fetch of `t_j` runs this one.
    pub fn isa(self) -> Kernel {
        match self {
            Kernel::Avx2Loads => Kernel::Avx2,
            Kernel::Avx512Loads => Kernel::Avx512,
            k => k,
        }
    }

    /// Every kernel, `Auto` first: what [`Kernel::named`] looks among.
    pub const ALL: [Kernel; 6] = [
        Kernel::Auto,
        Kernel::Scalar,
        Kernel::Avx512,
        Kernel::Avx512Loads,
        Kernel::Avx2,
        Kernel::Avx2Loads,
    ];

    /// The kernel whose [`Kernel::name`] is `name`.
    pub fn named(name: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether the sliced copies' presynaptic values are fetched by scalar
    /// loads.
    pub fn loads(self) -> bool {
        matches!(self, Kernel::Avx2Loads | Kernel::Avx512Loads)
    }

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Auto => "auto",
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Avx2Loads => "avx2-loads",
            Kernel::Avx512 => "avx512",
            Kernel::Avx512Loads => "avx512-loads",
        }
    }
}

/// The multi-core engine. It owns the network; learning updates the CSR
/// weights in place, or a class' sliced copy (written back into the CSR
/// weights before they are read).
pub struct ParallelEngine {
    net: Network,
    opts: ParallelOptions,
    /// The resolved kernel.
    kernel: Kernel,
    /// What `Kernel::Auto` measured, if it was asked for.
    calibration: Option<Calibration>,
    /// Per class: whether the gather kernels can index it (links and
    /// source nodes below 2^31); otherwise it takes the scalar loops.
    gatherable: Vec<bool>,
    /// Per class: whether it takes the transposing kernel.
    transpose: Vec<bool>,
    /// Per class: the engine's 16-bit copy of the columns
    /// ([`narrow_columns`]), [`COL_PAD`] zeros longer; `None`: the
    /// network's `u32` columns.
    narrow_cols: Vec<Option<Vec<u16>>>,
    /// Per class: the sliced copy of its links the vector kernels read
    /// (and, for a learning class, write), or `None`.
    sliced: Vec<Option<Sliced>>,
    /// Per class: the network's CSR weights lag its sliced copy (a
    /// learning class learnt since they were last written back).
    stale: Vec<bool>,
    areas: Vec<AreaState>,
    chunks: Vec<Chunk>,
    /// Classes into each area, in class order.
    classes_into: Vec<Vec<usize>>,
    /// Learning classes into each area, in class order.
    learn_into: Vec<Vec<usize>>,
    /// Distinct (source area, threshold) pairs and their `t_j` buffers.
    pre_keys: Vec<PreKey>,
    pre_t: Vec<Vec<f32>>,
    class_pre: Vec<usize>,
    /// Start-of-phase outputs of neural areas that feed a learning class
    /// (their outputs are overwritten in place while learning reads them).
    /// Empty for other areas.
    snapshot: Vec<Vec<f32>>,
    /// Whether every weight of a class is finite (the fast input path).
    finite: Vec<bool>,
    /// Set by learning when a class got a NaN weight.
    nan_seen: Vec<AtomicBool>,
    learn_params: Vec<Option<LearnParams>>,
    // Per-cycle scratch, allocated once.
    area_fires: Vec<bool>,
    learn_fires: Vec<bool>,
    pre_needed: Vec<bool>,
    snap_needed: Vec<bool>,
    area_ptrs: Vec<AreaPtrs>,
    weight_ptrs: Vec<WeightPtr>,
    /// Per class the weights of its sliced copy (null: no copy, or one
    /// shared weight), made per cycle.
    sliced_w: Vec<WeightPtr>,
    /// Per class its copy's `kept` scratch where this cycle's input kernel
    /// keeps `t_j` for learning to read back (null: not this cycle).
    sliced_kept: Vec<WeightPtr>,
    /// Per area its ring of past snapshots (section 11).
    rings: Vec<Vec<Vec<f32>>>,
    /// Per area the eps its outputs are watched with (section 12).
    watch: Vec<Option<f32>>,
    /// Per area and subnode the cycle's `x_m,i` (section 10).
    sub_x: Vec<Vec<Vec<f32>>>,
    /// Per area and subnode: pointers to `x_m` and `u_m`, made per cycle.
    sub_ptrs: Vec<Vec<(WeightPtr, WeightPtr)>>,
    /// Nodes computed per area in the last cycle.
    awake: Vec<AtomicUsize>,
    /// Per watched area the largest `m_j + 1` (0: none moved): a class
    /// from it cannot wake a node asleep since s if `last + d <= s + 1`,
    /// so its links need not be looked at.
    last_move: Vec<u64>,
    /// Time counters while profiling ([`ParallelEngine::set_profiling`]);
    /// `None` (the default) costs one branch per chunk part.
    counters: Option<Box<Counters>>,
}

impl ParallelEngine {
    /// Builds the engine with the default work split. Panics on a network
    /// whose CSR arrays are inconsistent (growth never makes one); see
    /// [`ParallelEngine::try_new`].
    pub fn new(net: Network) -> Self {
        Self::try_new(net, ParallelOptions::default()).expect("a consistent network")
    }

    /// Builds the engine, checking the network's CSR arrays; with
    /// [`Kernel::Auto`] it first measures which vector kernel runs this
    /// network fastest ([`Calibration`]).
    pub fn try_new(net: Network, opts: ParallelOptions) -> Result<Self, EngineError> {
        let (kernel, calibration) = match opts.kernel {
            Kernel::Auto => {
                let c = calibrate::calibrate(&net, &opts)?;
                (c.chosen, Some(c))
            }
            k => (k, None),
        };
        let mut e = Self::build(net, opts, kernel)?;
        e.calibration = calibration;
        Ok(e)
    }

    /// Builds the engine with `kernel` (not `Auto`).
    fn build(mut net: Network, opts: ParallelOptions, kernel: Kernel) -> Result<Self, EngineError> {
        check_network(&net)?;
        // Growth builds the weights by appending, which can leave half as
        // much again unused; the engine holds them for the whole run. (The
        // shared topology is exact already.)
        for c in &mut net.classes {
            c.csr.weights.shrink_to_fit();
        }
        if !kernel.available() {
            return Err(EngineError::BadState(format!(
                "the {} kernel needs CPU features this machine lacks",
                kernel.name()
            )));
        }
        let gatherable: Vec<bool> = net.classes.iter().map(gatherable).collect();
        let transpose = net
            .classes
            .iter()
            .map(|c| c.csr.nnz() >= opts.transpose_min_fan_in.saturating_mul(c.csr.rows))
            .collect();
        let narrow_cols = (0..net.classes.len())
            .map(|k| {
                (opts.narrow_columns && narrow_columns(&net, k)).then(|| {
                    let cols = &net.classes[k].csr.col_idx;
                    let mut c16: Vec<u16> = Vec::with_capacity(cols.len() + COL_PAD);
                    c16.extend(cols.iter().map(|&j| j as u16));
                    c16.resize(cols.len() + COL_PAD, 0);
                    c16
                })
            })
            .collect();
        let n_areas = net.areas.len();
        let n_classes = net.classes.len();
        let Tables {
            classes_into,
            learn_into,
            pre_keys,
            pre_t,
            class_pre,
            snapshot,
            chunks,
        } = Tables::of(&net, &opts);
        let mut state = initial_state(&net);
        let rings = super::extras::initial_rings(&net, &state);
        for s in &mut state.areas {
            s.history = Vec::new();
        }
        let sub_x = net
            .areas
            .iter()
            .map(|a| vec![vec![0.0; a.nodes()]; a.subnodes.len()])
            .collect();
        let finite: Vec<bool> = net
            .classes
            .iter()
            .map(|c| all_finite(&c.csr.weights))
            .collect();
        let learn_params = learn_params_of(&net);
        let sliced = sliced_copies(&net, &opts, kernel, &finite, &gatherable);
        Ok(ParallelEngine {
            opts,
            kernel,
            calibration: None,
            gatherable,
            transpose,
            narrow_cols,
            sliced,
            areas: state.areas,
            chunks,
            classes_into,
            learn_into,
            pre_t,
            class_pre,
            snapshot,
            finite,
            nan_seen: (0..n_classes).map(|_| AtomicBool::new(false)).collect(),
            learn_params,
            area_fires: vec![false; n_areas],
            learn_fires: vec![false; n_classes],
            pre_needed: vec![false; pre_keys.len()],
            snap_needed: vec![false; n_areas],
            area_ptrs: vec![AreaPtrs::NULL; n_areas],
            weight_ptrs: vec![WeightPtr(std::ptr::null_mut()); n_classes],
            sliced_w: vec![WeightPtr(std::ptr::null_mut()); n_classes],
            sliced_kept: vec![WeightPtr(std::ptr::null_mut()); n_classes],
            stale: vec![false; n_classes],
            counters: None,
            pre_keys,
            rings,
            watch: net.watch_eps(),
            sub_x,
            sub_ptrs: net.areas.iter().map(|_| Vec::new()).collect(),
            awake: (0..n_areas).map(|_| AtomicUsize::new(0)).collect(),
            last_move: vec![0; n_areas],
            net,
        })
    }

    /// The network: its links and parameters; the weights of a learning
    /// class with a sliced copy may lag (it learns in the copy and writes
    /// them back when something reads or replaces them: its
    /// [`Engine::read_weights`], [`Engine::state`], `set_state`,
    /// `set_class_links`, or a NaN).
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The state of one area, borrowed.
    pub fn area(&self, area: usize) -> &AreaState {
        &self.areas[area]
    }

    /// Bytes this engine holds in its large arrays (by capacity): node
    /// stages, per-cycle presynaptic buffers, snapshots and the network's
    /// CSR arrays; what `nsp inspect` estimates with
    /// [`Network::memory_estimate`]. Per-area and per-class bookkeeping
    /// (a few words each) is left out.
    pub fn allocated_bytes(&self) -> usize {
        let f = |v: &Vec<f32>| v.capacity() * 4;
        let stages: usize = self
            .areas
            .iter()
            .map(|a| {
                f(&a.net_input)
                    + f(&a.inhibition)
                    + f(&a.activation)
                    + f(&a.output)
                    + f(&a.depression)
                    + f(&a.average)
                    + a.refractory.capacity() * 4
            })
            .sum();
        let pre: usize = self.pre_t.iter().map(f).sum();
        let snap: usize = self.snapshot.iter().map(f).sum();
        let links: usize = self
            .net
            .classes
            .iter()
            .map(|c| c.csr.allocated_bytes())
            .sum::<usize>()
            + self
                .narrow_cols
                .iter()
                .flatten()
                .map(|c| c.capacity() * 2)
                .sum::<usize>()
            + self
                .sliced
                .iter()
                .flatten()
                .map(Sliced::allocated_bytes)
                .sum::<usize>();
        let extras: usize = self
            .areas
            .iter()
            .map(|a| {
                a.subnodes.iter().map(f).sum::<usize>()
                    + a.asleep.capacity() * 8
                    + f(&a.rho)
                    + a.moved.capacity() * 8
            })
            .sum::<usize>()
            + self.rings.iter().flatten().map(f).sum::<usize>()
            + self.sub_x.iter().flatten().map(f).sum::<usize>();
        stages + pre + snap + links + extras
    }

    /// Number of chunks (for tests of the work split).
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// Switches the time counters of [`ParallelEngine::profile`] on (from
    /// zero) or off. They change no result; on, they cost two clock reads
    /// per chunk and class.
    pub fn set_profiling(&mut self, on: bool) {
        self.counters =
            on.then(|| Box::new(Counters::new(self.net.classes.len(), self.net.areas.len())));
    }
}

impl Engine for ParallelEngine {
    fn kind(&self) -> &'static str {
        "cpu"
    }

    fn device_name(&self) -> String {
        let sliced = self.sliced.iter().flatten().count();
        let narrow = self.narrow_cols.iter().flatten().count();
        let mut layout = String::new();
        if sliced > 0 {
            layout += &format!(", {sliced} classes sliced");
        }
        if narrow > 0 {
            layout += &format!(", {narrow} with 16-bit columns");
        }
        let measured = match &self.calibration {
            Some(c) if !c.s_per_cycle.is_empty() => {
                let each: Vec<String> = c
                    .s_per_cycle
                    .iter()
                    .map(|(k, s)| format!("{} {:.3}", k.name(), s * 1e3))
                    .collect();
                format!(" (measured: {} ms a cycle)", each.join(", "))
            }
            _ => String::new(),
        };
        format!(
            "cpu parallel ({} threads, {} kernel{measured}{layout})",
            rayon::current_num_threads(),
            self.kernel.name()
        )
    }

    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError> {
        host_set_output(&mut self.areas, &self.net, area, values)
    }

    /// Several cycles run on one of rayon's threads, the calling thread
    /// waiting for them all (`rayon::scope`): between two cycles the
    /// thread that prepares the next one is one of the pool's, already
    /// running, instead of a thread outside it that hands each cycle's pass
    /// to the pool and sleeps until it is done. Same cycles, same results;
    /// measured on this project's 2-core machine, block by block in one
    /// process: Neurobot II 36 -> 21-25 µs a cycle, darwin3 3% less,
    /// edelman unchanged (within 2%).
    fn run(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        if to > from + 1 {
            return rayon::scope(|_| (from..to).try_for_each(|t| self.step(t)));
        }
        (from..to).try_for_each(|t| self.step(t))
    }

    fn step(&mut self, t: u64) -> Result<(), EngineError> {
        let profiling = self.counters.is_some();
        let t0 = profiling.then(Instant::now);
        let work = self.prepare(t);
        let t1 = profiling.then(Instant::now);
        let this = &*self;
        let active = |c: &&Chunk| {
            this.area_fires[c.area] || this.learn_into[c.area].iter().any(|&k| this.learn_fires[k])
        };
        // SAFETY: chunks own disjoint rows, and `prepare` just made the
        // pointer tables for this cycle; nothing resizes the vectors behind
        // them until the loop ends.
        let parallel = work >= self.opts.sequential_below;
        if parallel {
            self.chunks
                .par_iter()
                .with_max_len(1)
                .filter(active)
                .for_each(|c| unsafe { this.run_chunk(c, t) });
        } else {
            for c in self.chunks.iter().filter(active) {
                unsafe { this.run_chunk(c, t) };
            }
        }
        let t2 = profiling.then(Instant::now);
        for (k, fired) in self.learn_fires.iter().enumerate() {
            self.stale[k] |= *fired && self.sliced[k].is_some();
        }
        for k in 0..self.nan_seen.len() {
            if self.nan_seen[k].swap(false, Ordering::Relaxed) {
                // Sums over a NaN take the non-finite loops, which read
                // the CSR arrays.
                self.finite[k] = false;
                self.store_sliced(k);
                self.sliced[k] = None;
            }
        }
        if let Some(c) = self.counters.as_deref_mut() {
            let pass = nanos(t1, t2);
            let threads = if parallel {
                rayon::current_num_threads() as u64
            } else {
                1
            };
            c.cycles += 1;
            c.sequential += u64::from(!parallel);
            c.step += nanos(t0, profiling.then(Instant::now));
            c.prepare += nanos(t0, t1);
            c.pass += pass;
            c.thread_pass += threads * pass;
        }
        Ok(())
    }

    fn parameters(&self) -> Parameters {
        self.net.parameters()
    }

    /// Takes the parameters into the network and rebuilds the tables
    /// derived from them (O(areas x rows), no link is touched).
    fn set_parameters(&mut self, p: &Parameters) -> Result<(), EngineError> {
        self.net.set_parameters(p)?;
        let t = Tables::of(&self.net, &self.opts);
        self.pre_needed = vec![false; t.pre_keys.len()];
        self.classes_into = t.classes_into;
        self.learn_into = t.learn_into;
        self.pre_keys = t.pre_keys;
        self.pre_t = t.pre_t;
        self.class_pre = t.class_pre;
        self.snapshot = t.snapshot;
        self.chunks = t.chunks;
        self.learn_params = learn_params_of(&self.net);
        self.refresh_sliced(&vec![false; self.net.classes.len()]);
        Ok(())
    }

    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        host_stage(&self.areas, area, stage)
    }

    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        if class < self.stale.len() {
            self.store_sliced(class);
        }
        host_weights(&self.net, class)
    }

    fn state(&mut self) -> Result<State, EngineError> {
        self.store_all_sliced();
        Ok(host_state(&self.areas, &self.rings, &self.net))
    }

    fn awake(&mut self) -> Result<Vec<usize>, EngineError> {
        Ok(self
            .awake
            .iter()
            .map(|a| a.load(Ordering::Relaxed))
            .collect())
    }

    fn set_state(&mut self, state: &State) -> Result<(), EngineError> {
        check_state_shape(&self.net, state)?;
        let mut state = state.clone();
        super::extras::complete(&self.net, &mut state);
        self.rings = super::extras::initial_rings(&self.net, &state);
        for s in &mut state.areas {
            s.history = Vec::new();
        }
        self.areas = state.areas;
        // Compared with the current weights, not lagging ones.
        self.store_all_sliced();
        let mut changed = vec![false; self.net.classes.len()];
        for (k, (c, w)) in self.net.classes.iter_mut().zip(&state.weights).enumerate() {
            // Bit for bit, so that a reset to the same weights (self_org's
            // presentations) keeps the sliced copy.
            changed[k] = !same_bits(&c.csr.weights, w);
            c.csr.weights.copy_from_slice(w);
            self.finite[k] = all_finite(w);
        }
        self.refresh_sliced(&changed);
        Ok(())
    }

    fn set_class_links(&mut self, class: usize, csr: &crate::csr::Csr) -> Result<(), EngineError> {
        super::check_class_links(&self.net, class, csr)?;
        self.store_all_sliced();
        // The work split, the transposed layouts and the per-class tables
        // all derive from the links: the engine is built again around the
        // new network (rare: once per plasticity event), keeping the node
        // state, the parameters (held in the network) and the profiling.
        let mut net = self.net.clone();
        net.classes[class].csr = csr.clone();
        let mut fresh = ParallelEngine::try_new(net, self.opts)?;
        fresh.areas = std::mem::take(&mut self.areas);
        fresh.counters = self.counters.take();
        *self = fresh;
        Ok(())
    }

    fn find_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        // `nsp run`'s guard asks this every 16 cycles, and nearly always
        // the answer is no: one branch-free pass over every float stage
        // says so (one parallel pass where the stages are large; a
        // parallel search per array, 6 per area, cost more than a cycle
        // of darwin3). Only when it finds something does the ordered
        // search below run.
        let weights_known_finite = self.finite.iter().all(|&f| f);
        if weights_known_finite && !any_non_finite_stage(&self.areas) {
            return Ok(None);
        }
        // The reference's search order: areas, float stages, nodes; then
        // classes and links. Each array is scanned in parallel.
        for (a, s) in self.areas.iter().enumerate() {
            for (stage, v) in s.float_stages() {
                if let Some(node) = v.par_iter().position_first(|x| !x.is_finite()) {
                    return Ok(Some(NonFinite::Stage {
                        area: a,
                        stage,
                        node,
                        value: v[node],
                    }));
                }
            }
        }
        for (k, c) in self.net.classes.iter().enumerate() {
            if self.finite[k] {
                // Learning never makes an infinity and flags every NaN it
                // makes; growth and set_state checked the rest.
                continue;
            }
            let w = &c.csr.weights;
            if let Some(l) = w.par_iter().position_first(|x| !x.is_finite()) {
                return Ok(Some(NonFinite::Weight {
                    class: k,
                    link: l,
                    value: w[l],
                }));
            }
        }
        Ok(None)
    }
}

/// Whether class `k` gets a sliced copy ([`sliced`]) for `kernel` (only
/// the vector kernels read them).
fn wants_sliced(
    net: &Network,
    opts: &ParallelOptions,
    kernel: Kernel,
    k: usize,
    finite: bool,
    gatherable: bool,
) -> bool {
    let aligned = opts.chunk_rows.is_multiple_of(SLICE);
    opts.sliced
        && matches!(kernel.isa(), Kernel::Avx512 | Kernel::Avx2)
        && sliced::sliceable(net, k, finite, gatherable, aligned)
}

/// The layout of class `c`'s sliced copy in an engine built with `opts`
/// (16-bit columns if asked, rows ordered in the windows its chunks end
/// on), for counting its bytes; [`copy_of`] builds it.
fn layout_of(c: &crate::network::ClassNet, opts: &ParallelOptions) -> Option<sliced::Layout> {
    let window = sliced::window(opts.chunk_rows);
    sliced::Layout::of(&c.csr, opts.narrow_slices, c.learn.is_some(), window)
}

/// Class `c`'s sliced copy as [`layout_of`] lays it out.
fn copy_of(c: &crate::network::ClassNet, opts: &ParallelOptions) -> Option<Sliced> {
    let window = sliced::window(opts.chunk_rows);
    Sliced::of(&c.csr, opts.narrow_slices, c.learn.is_some(), window)
}

/// The sliced copies of the classes that may have one.
fn sliced_copies(
    net: &Network,
    opts: &ParallelOptions,
    kernel: Kernel,
    finite: &[bool],
    gatherable: &[bool],
) -> Vec<Option<Sliced>> {
    (0..net.classes.len())
        .map(|k| {
            wants_sliced(net, opts, kernel, k, finite[k], gatherable[k])
                .then(|| copy_of(&net.classes[k], opts))
                .flatten()
        })
        .collect()
}

impl ParallelEngine {
    /// Makes the sliced copies match the network again: dropped (its
    /// weights written back) where a class may no longer have one, built
    /// where it may and has none, built again for the classes in `changed`
    /// (their weights were set) and for a class that now learns but whose
    /// copy held one shared weight. Others are kept: the homeostatic
    /// controller sets parameters every few cycles, and that touches no
    /// link.
    fn refresh_sliced(&mut self, changed: &[bool]) {
        for (k, &changed_k) in changed.iter().enumerate() {
            let want = wants_sliced(
                &self.net,
                &self.opts,
                self.kernel,
                k,
                self.finite[k],
                self.gatherable[k],
            );
            // A copy that multiplies by one shared weight has none of its
            // own to learn in: built again when the class starts learning.
            let learns = self.net.classes[k].learn.is_some();
            let shared = self.sliced[k].as_ref().is_some_and(|s| s.uniform.is_some());
            if !want {
                self.store_sliced(k);
                self.sliced[k] = None;
            } else if changed_k || self.sliced[k].is_none() || (learns && shared) {
                self.sliced[k] = copy_of(&self.net.classes[k], &self.opts);
                self.stale[k] = false;
            }
        }
    }

    /// Writes class `k`'s sliced weights back into the network where its
    /// CSR weights lag them.
    fn store_sliced(&mut self, k: usize) {
        if std::mem::take(&mut self.stale[k]) {
            if let Some(sl) = &self.sliced[k] {
                sl.store_into(&mut self.net.classes[k].csr);
            }
        }
    }

    /// [`ParallelEngine::store_sliced`] for every class.
    fn store_all_sliced(&mut self) {
        for k in 0..self.stale.len() {
            self.store_sliced(k);
        }
    }
}

/// Bytes the multi-core engine built with `opts` holds for `net` beyond
/// [`Network::memory_estimate`]: its 16-bit column copies and the sliced
/// copies of the classes the vector kernels read sliced (computed from
/// the links, without building them).
pub fn copy_bytes(net: &Network, opts: &ParallelOptions) -> usize {
    let kernel = opts.kernel.resolve();
    (0..net.classes.len())
        .map(|k| {
            let c = &net.classes[k];
            let narrow = if opts.narrow_columns && narrow_columns(net, k) {
                2 * (c.csr.nnz() + COL_PAD)
            } else {
                0
            };
            let finite = all_finite(&c.csr.weights);
            let sliced = if wants_sliced(net, opts, kernel, k, finite, gatherable(c)) {
                layout_of(c, opts).map_or(0, |l| l.bytes())
            } else {
                0
            };
            narrow + sliced
        })
        .sum()
}

/// Whether the gather kernels can index class `c` (links and source
/// nodes below 2^31); other classes take the scalar loops.
fn gatherable(c: &crate::network::ClassNet) -> bool {
    c.csr.nnz() < i32::MAX as usize && c.csr.cols < i32::MAX as usize
}

/// Whether the multi-core engine reads class `k`'s columns from a 16-bit
/// copy of its own: where its source area has at most 65536 nodes and its
/// target area does not sleep (a sleeping area's rows read the network's
/// columns). A link of such a class moves 6 bytes in the input pass
/// instead of 8 (10 instead of 12 with learning's write-back).
pub fn narrow_columns(net: &Network, k: usize) -> bool {
    let c = &net.classes[k];
    c.csr.cols <= 1 << 16 && net.areas[c.to].stable_difference.is_none()
}

/// Bytes of one link of class `k` as the multi-core engine with the
/// default options streams it in the input pass: what `nsp bench`'s
/// traffic model counts for the `cpu` engine.
pub fn link_bytes(net: &Network, k: usize) -> LinkBytes {
    link_bytes_with(net, k, &ParallelOptions::default())
}

/// [`link_bytes`] for an engine built with `opts`: a class with a sliced
/// copy streams its columns at the copy's width (2 bytes where
/// [`ParallelOptions::narrow_slices`] and the source allow) and no
/// weights where they are all one value; other classes their CSR columns
/// (or the 16-bit copy of [`narrow_columns`]) and weights.
pub fn link_bytes_with(net: &Network, k: usize, opts: &ParallelOptions) -> LinkBytes {
    let c = &net.classes[k];
    let kernel = opts.kernel.resolve();
    let finite = all_finite(&c.csr.weights);
    let layout = wants_sliced(net, opts, kernel, k, finite, gatherable(c))
        .then(|| layout_of(c, opts))
        .flatten();
    if let Some(l) = layout {
        return LinkBytes {
            column: l.column_bytes(),
            weight: l.weight_bytes(),
        };
    }
    let narrow = opts.narrow_columns && narrow_columns(net, k);
    LinkBytes {
        column: if narrow { 2 } else { 4 },
        weight: 4,
    }
}

/// Bytes an engine reads of one link in the input pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkBytes {
    /// Of its column index.
    pub column: usize,
    /// Of its weight (0 where the engine multiplies by one shared value).
    pub weight: usize,
}

impl LinkBytes {
    /// The network's CSR arrays as they are: 4 and 4.
    pub const CSR: LinkBytes = LinkBytes {
        column: 4,
        weight: 4,
    };
}

/// Whether two weight arrays hold the same bits (in parallel: they may be
/// large).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len()
        && a.par_chunks(1 << 16)
            .zip(b.par_chunks(1 << 16))
            .all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()))
}

/// Whether `v` holds a NaN or an infinity, without a branch per element
/// (so that it vectorises).
fn has_non_finite(v: &[f32]) -> bool {
    v.chunks(1024)
        .any(|c| c.iter().fold(false, |bad, x| bad | !x.is_finite()))
}

/// Whether any float stage of any area holds a NaN or an infinity: one
/// pass, spread over the threads in pieces of 64k values when there are
/// more than 256k of them.
fn any_non_finite_stage(areas: &[AreaState]) -> bool {
    const PIECE: usize = 1 << 16;
    let stages = || areas.iter().flat_map(|s| s.float_stages().map(|(_, v)| v));
    let total: usize = stages().map(|v| v.len()).sum();
    if total <= 4 * PIECE {
        return stages().any(has_non_finite);
    }
    let pieces: Vec<&[f32]> = stages().flat_map(|v| v.chunks(PIECE)).collect();
    pieces.par_iter().any(|v| has_non_finite(v))
}
