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
//!   ahead;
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
}

impl Default for ParallelOptions {
    fn default() -> Self {
        ParallelOptions {
            chunk_links: 24 * 1024,
            chunk_rows: 2048,
            sequential_below: 24 * 1024,
            kernel: Kernel::Auto,
            transpose_min_fan_in: 12,
        }
    }
}

/// The link loops' instruction set. Every kernel computes the same bits
/// (tests/parallel.rs runs each against the reference); they differ in
/// speed only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The widest this CPU has.
    Auto,
    /// Portable Rust.
    Scalar,
    /// x86-64 AVX2 gathers, 8 rows (input) or 8 links (learning) at once.
    Avx2,
    /// x86-64 AVX-512F gathers, 16 at once.
    Avx512,
}

impl Kernel {
    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Auto | Kernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// `Auto` resolved for this CPU.
    pub fn resolve(self) -> Kernel {
        match self {
            Kernel::Auto if Kernel::Avx512.available() => Kernel::Avx512,
            Kernel::Auto if Kernel::Avx2.available() => Kernel::Avx2,
            Kernel::Auto => Kernel::Scalar,
            k => k,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Auto => "auto",
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }
}

/// Rows `rows` of area `area`: the unit of parallel work.
#[derive(Clone, Debug)]
struct Chunk {
    area: usize,
    rows: std::ops::Range<usize>,
    /// Links of these rows over all classes into the area.
    links: usize,
}

/// Raw views of one area's stages, handed to the threads. Chunks of the
/// same area own disjoint row ranges, so no element is written by two
/// threads or written by one while another reads it.
#[derive(Clone, Copy)]
struct AreaPtrs {
    net_input: *mut f32,
    inhibition: *mut f32,
    activation: *mut f32,
    output: *mut f32,
    depression: *mut f32,
    average: *mut f32,
    refractory: *mut u32,
    /// The asleep flags (section 12); null for an area without them.
    asleep: *mut u64,
}

impl AreaPtrs {
    const NULL: AreaPtrs = AreaPtrs {
        net_input: std::ptr::null_mut(),
        inhibition: std::ptr::null_mut(),
        activation: std::ptr::null_mut(),
        output: std::ptr::null_mut(),
        depression: std::ptr::null_mut(),
        average: std::ptr::null_mut(),
        refractory: std::ptr::null_mut(),
        asleep: std::ptr::null_mut(),
    };
}

// SAFETY: the pointers are only dereferenced inside one cycle's parallel
// region, under the disjointness rule above, and are rebuilt from the
// owning vectors at the start of every cycle.
unsafe impl Send for AreaPtrs {}
unsafe impl Sync for AreaPtrs {}

/// A class' weight array, for the same use as [`AreaPtrs`]: a chunk reads
/// and writes only the links of its own rows.
#[derive(Clone, Copy)]
struct WeightPtr(*mut f32);

// SAFETY: as for `AreaPtrs`.
unsafe impl Send for WeightPtr {}
unsafe impl Sync for WeightPtr {}

/// Which buffer a class reads its presynaptic values from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PreKey {
    from: usize,
    threshold_bits: u32,
    /// The class' delay: row `delay` of the source's ring (section 11).
    delay: u32,
}

/// The multi-core engine. It owns the network; learning updates the CSR
/// weights in place.
pub struct ParallelEngine {
    net: Network,
    opts: ParallelOptions,
    /// The resolved kernel.
    kernel: Kernel,
    /// Per class: whether the gather kernels can index it (links and
    /// source nodes below 2^31); otherwise it takes the scalar loops.
    gatherable: Vec<bool>,
    /// Per class: whether it takes the transposing kernel.
    transpose: Vec<bool>,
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

/// Where the time of the profiled cycles went
/// ([`ParallelEngine::set_profiling`], `nsp bench --profile`). Times are
/// seconds summed over the profiled cycles; the parts of the pass
/// (`busy_s` and the per-area and per-class times) are thread time, summed
/// over the threads.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Profile {
    /// Cycles profiled.
    pub cycles: u64,
    /// rayon's threads.
    pub threads: usize,
    /// Wall time of `step`, in all.
    pub step_s: f64,
    /// Of it, before the pass over the chunks: what fires, the presynaptic
    /// buffers `t_j`, the snapshots, the pointer tables.
    pub prepare_s: f64,
    /// Of it, the pass over the chunks (wall time).
    pub pass_s: f64,
    /// Of it, the rest: the NaN flags after the pass.
    pub finish_s: f64,
    /// Cycles whose pass ran on the calling thread (less work than
    /// `sequential_below`).
    pub sequential_cycles: u64,
    /// Thread time inside the chunks (input, node update, learning and the
    /// little around them).
    pub busy_s: f64,
    /// Threads x pass wall time - busy: threads waiting for the last chunk
    /// of a pass (imbalance, the barrier at its end) and rayon's handing out
    /// of chunks.
    pub idle_s: f64,
    pub areas: Vec<AreaProfile>,
    pub classes: Vec<ClassProfile>,
}

/// One area's part of a [`Profile`] (thread time).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct AreaProfile {
    pub name: String,
    pub nodes: usize,
    /// Input sums of every class into the area.
    pub input_s: f64,
    /// Node updates (steps 2-6).
    pub update_s: f64,
    /// Learning of every class into the area.
    pub learn_s: f64,
}

/// One class' part of a [`Profile`] (thread time).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ClassProfile {
    pub name: String,
    pub links: usize,
    /// The input kernel the class takes: `transposed`, `avx512`, `avx2`,
    /// `scalar`, or `exact` (non-finite weights: the reference's branch).
    pub kernel: &'static str,
    pub input_s: f64,
    pub learn_s: f64,
}

/// The engine's time counters, in nanoseconds.
struct Counters {
    class_input: Vec<AtomicU64>,
    class_learn: Vec<AtomicU64>,
    area_update: Vec<AtomicU64>,
    busy: AtomicU64,
    cycles: u64,
    sequential: u64,
    step: u64,
    prepare: u64,
    pass: u64,
    /// Sum over cycles of threads used x pass wall time.
    thread_pass: u64,
}

impl Counters {
    fn new(classes: usize, areas: usize) -> Counters {
        let z = |n: usize| (0..n).map(|_| AtomicU64::new(0)).collect();
        Counters {
            class_input: z(classes),
            class_learn: z(classes),
            area_update: z(areas),
            busy: AtomicU64::new(0),
            cycles: 0,
            sequential: 0,
            step: 0,
            prepare: 0,
            pass: 0,
            thread_pass: 0,
        }
    }
}

/// A stopwatch for [`Counters`]: nothing at all when profiling is off.
struct Lap<'a> {
    counters: Option<&'a Counters>,
    last: Option<Instant>,
}

impl<'a> Lap<'a> {
    #[inline(always)]
    fn start(counters: Option<&'a Counters>) -> Self {
        Lap {
            counters,
            last: counters.map(|_| Instant::now()),
        }
    }

    /// Adds the time since the last lap (or the start) to the counter
    /// `pick` chooses.
    #[inline(always)]
    fn lap(&mut self, pick: impl FnOnce(&'a Counters) -> &'a AtomicU64) {
        if let (Some(c), Some(last)) = (self.counters, self.last.as_mut()) {
            let now = Instant::now();
            pick(c).fetch_add((now - *last).as_nanos() as u64, Ordering::Relaxed);
            *last = now;
        }
    }
}

fn nanos(from: Option<Instant>, to: Option<Instant>) -> u64 {
    match (from, to) {
        (Some(a), Some(b)) => (b - a).as_nanos() as u64,
        _ => 0,
    }
}

/// Checks what the kernels rely on instead of bounds checks: every class'
/// shape matches its areas, row pointers are monotone and end at the link
/// count, and every column is a source node.
fn check_network(net: &Network) -> Result<(), EngineError> {
    for c in &net.classes {
        let bad = |what: String| EngineError::BadState(format!("class {}: {what}", c.name));
        let (Some(to), Some(from)) = (net.areas.get(c.to), net.areas.get(c.from)) else {
            return Err(bad("area index out of range".into()));
        };
        let m = &c.csr;
        if m.rows != to.nodes() || m.cols != from.nodes() || m.row_ptr.len() != m.rows + 1 {
            return Err(bad(format!(
                "{}x{} matrix with {} row pointers between areas of {} and {} nodes",
                m.rows,
                m.cols,
                m.row_ptr.len(),
                to.nodes(),
                from.nodes()
            )));
        }
        if m.weights.len() != m.col_idx.len()
            || m.row_ptr[0] != 0
            || m.row_ptr[m.rows] as usize != m.col_idx.len()
            || m.row_ptr.windows(2).any(|w| w[0] > w[1])
        {
            return Err(bad("inconsistent row pointers".into()));
        }
        if m.col_idx.par_iter().any(|&j| j as usize >= m.cols) {
            return Err(bad("column index out of range".into()));
        }
    }
    Ok(())
}

/// What the engine derives from the network's parameters (which classes
/// learn, the class thresholds): rebuilt by
/// [`Engine::set_parameters`] without touching the state or the links.
struct Tables {
    classes_into: Vec<Vec<usize>>,
    learn_into: Vec<Vec<usize>>,
    pre_keys: Vec<PreKey>,
    pre_t: Vec<Vec<f32>>,
    class_pre: Vec<usize>,
    snapshot: Vec<Vec<f32>>,
    chunks: Vec<Chunk>,
}

impl Tables {
    fn of(net: &Network, opts: &ParallelOptions) -> Tables {
        let n_areas = net.areas.len();
        let n_classes = net.classes.len();
        let mut classes_into = vec![Vec::new(); n_areas];
        let mut learn_into = vec![Vec::new(); n_areas];
        let mut pre_keys: Vec<PreKey> = Vec::new();
        let mut class_pre = Vec::with_capacity(n_classes);
        let mut feeds_learning = vec![false; n_areas];
        for (k, c) in net.classes.iter().enumerate() {
            classes_into[c.to].push(k);
            if c.learn.is_some() {
                learn_into[c.to].push(k);
                // A delayed class learns from its ring, not a snapshot.
                feeds_learning[c.from] |= c.delay == 0;
            }
            let key = PreKey {
                from: c.from,
                threshold_bits: c.threshold.to_bits(),
                delay: c.delay,
            };
            let idx = pre_keys.iter().position(|&p| p == key).unwrap_or_else(|| {
                pre_keys.push(key);
                pre_keys.len() - 1
            });
            class_pre.push(idx);
        }
        let pre_t = pre_keys
            .iter()
            .map(|p| vec![0.0; net.areas[p.from].nodes()])
            .collect();
        let snapshot = net
            .areas
            .iter()
            .zip(&feeds_learning)
            .map(|(a, &f)| {
                if f && a.is_neural() {
                    vec![0.0; a.nodes()]
                } else {
                    Vec::new()
                }
            })
            .collect();

        // Chunks: consecutive rows of one area up to `chunk_links` links or
        // `chunk_rows` rows. Areas nobody updates or learns into get none.
        let mut chunks = Vec::new();
        for (a, area) in net.areas.iter().enumerate() {
            if !area.is_neural() && learn_into[a].is_empty() {
                continue;
            }
            let n = area.nodes();
            let row_links = |i: usize| -> usize {
                classes_into[a]
                    .iter()
                    .map(|&k| net.classes[k].csr.row(i).len())
                    .sum()
            };
            let mut start = 0;
            while start < n {
                let mut end = start;
                let mut links = 0;
                while end < n
                    && (end == start
                        || (links < opts.chunk_links.max(1)
                            && end - start < opts.chunk_rows.max(1)))
                {
                    links += row_links(end);
                    end += 1;
                }
                chunks.push(Chunk {
                    area: a,
                    rows: start..end,
                    links,
                });
                start = end;
            }
        }
        Tables {
            classes_into,
            learn_into,
            pre_keys,
            pre_t,
            class_pre,
            snapshot,
            chunks,
        }
    }
}

/// Each class' learning rule, flattened.
fn learn_params_of(net: &Network) -> Vec<Option<LearnParams>> {
    net.classes
        .iter()
        .map(|c| c.learn.as_ref().map(LearnParams::from))
        .collect()
}

fn all_finite(w: &[f32]) -> bool {
    w.par_chunks(1 << 16)
        .all(|c| c.iter().all(|x| x.is_finite()))
}

impl ParallelEngine {
    /// Builds the engine with the default work split. Panics on a network
    /// whose CSR arrays are inconsistent (growth never makes one); see
    /// [`ParallelEngine::try_new`].
    pub fn new(net: Network) -> Self {
        Self::try_new(net, ParallelOptions::default()).expect("a consistent network")
    }

    /// Builds the engine, checking the network's CSR arrays.
    pub fn try_new(mut net: Network, opts: ParallelOptions) -> Result<Self, EngineError> {
        check_network(&net)?;
        // Growth builds the weights by appending, which can leave half as
        // much again unused; the engine holds them for the whole run. (The
        // shared topology is exact already.)
        for c in &mut net.classes {
            c.csr.weights.shrink_to_fit();
        }
        let kernel = opts.kernel.resolve();
        if !kernel.available() {
            return Err(EngineError::BadState(format!(
                "the {} kernel needs CPU features this machine lacks",
                kernel.name()
            )));
        }
        let gatherable = net
            .classes
            .iter()
            .map(|c| c.csr.nnz() < i32::MAX as usize && c.csr.cols < i32::MAX as usize)
            .collect();
        let transpose = net
            .classes
            .iter()
            .map(|c| c.csr.nnz() >= opts.transpose_min_fan_in.saturating_mul(c.csr.rows))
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
        let finite = net
            .classes
            .iter()
            .map(|c| all_finite(&c.csr.weights))
            .collect();
        let learn_params = learn_params_of(&net);
        Ok(ParallelEngine {
            opts,
            kernel,
            gatherable,
            transpose,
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
            .sum();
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

    /// Where the time of the cycles since profiling was switched on went;
    /// `None` while it is off.
    pub fn profile(&self) -> Option<Profile> {
        let c = self.counters.as_deref()?;
        let s = |n: u64| n as f64 * 1e-9;
        let get = |a: &AtomicU64| s(a.load(Ordering::Relaxed));
        let classes: Vec<ClassProfile> = self
            .net
            .classes
            .iter()
            .enumerate()
            .map(|(k, class)| ClassProfile {
                name: class.name.clone(),
                links: class.csr.nnz(),
                kernel: self.input_kernel(k),
                input_s: get(&c.class_input[k]),
                learn_s: get(&c.class_learn[k]),
            })
            .collect();
        let areas = self
            .net
            .areas
            .iter()
            .enumerate()
            .map(|(a, area)| AreaProfile {
                name: area.name.clone(),
                nodes: area.nodes(),
                input_s: self.classes_into[a]
                    .iter()
                    .fold(0.0, |x, &k| x + classes[k].input_s),
                update_s: get(&c.area_update[a]),
                // (A fold from +0.0: `sum` starts at -0.0.)
                learn_s: self.learn_into[a]
                    .iter()
                    .fold(0.0, |x, &k| x + classes[k].learn_s),
            })
            .collect();
        let busy = c.busy.load(Ordering::Relaxed);
        Some(Profile {
            cycles: c.cycles,
            threads: rayon::current_num_threads(),
            step_s: s(c.step),
            prepare_s: s(c.prepare),
            pass_s: s(c.pass),
            finish_s: s(c.step.saturating_sub(c.prepare + c.pass)),
            sequential_cycles: c.sequential,
            busy_s: s(busy),
            idle_s: s(c.thread_pass.saturating_sub(busy)),
            areas,
            classes,
        })
    }

    /// The name of the input kernel class `k` takes now.
    fn input_kernel(&self, k: usize) -> &'static str {
        if !self.finite[k] {
            return "exact";
        }
        if !self.gatherable[k] {
            return "scalar";
        }
        match self.kernel {
            Kernel::Avx512 | Kernel::Avx2 if self.transpose[k] => "transposed",
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            _ => "scalar",
        }
    }

    /// Decides what cycle `t` runs and prepares the presynaptic buffers.
    fn prepare(&mut self, t: u64) -> usize {
        // The rings take the start-of-phase outputs; sleeping areas'
        // sources are watched (sections 11, 12).
        for (a, st) in self.areas.iter_mut().enumerate() {
            super::extras::rotate(&mut self.rings[a], &st.output);
            if let Some(eps) = self.watch[a] {
                super::extras::watch(eps, &st.output, &mut st.rho, &mut st.moved, t);
                self.last_move[a] = st.moved.iter().copied().max().unwrap_or(0);
            }
        }
        let net = &self.net;
        for (f, a) in self.area_fires.iter_mut().zip(&net.areas) {
            *f = a.updates_at(t);
        }
        for (f, c) in self.learn_fires.iter_mut().zip(&net.classes) {
            *f = c.learns_at(t);
        }
        self.pre_needed.fill(false);
        self.snap_needed.fill(false);
        for (k, c) in net.classes.iter().enumerate() {
            if self.area_fires[c.to] {
                self.pre_needed[self.class_pre[k]] = true;
            }
            // A learning class reads the start-of-phase output of its source;
            // only a source updated this cycle needs a copy of it.
            if self.learn_fires[k] && self.area_fires[c.from] && c.delay == 0 {
                self.snap_needed[c.from] = true;
            }
        }
        let mut work = 0;
        for c in &self.chunks {
            if self.area_fires[c.area] {
                work += c.links + c.rows.len();
            } else if self.learn_into[c.area].iter().any(|&k| self.learn_fires[k]) {
                work += c.links;
            }
        }
        let parallel = work >= self.opts.sequential_below;
        for (p, key) in self.pre_keys.iter().enumerate() {
            if !self.pre_needed[p] {
                continue;
            }
            let theta = f32::from_bits(key.threshold_bits);
            let o = if key.delay == 0 {
                &self.areas[key.from].output
            } else {
                &self.rings[key.from][key.delay as usize]
            };
            let t_buf = &mut self.pre_t[p];
            let f = |(t, &o): (&mut f32, &f32)| {
                *t = if o > theta { o - theta } else { 0.0 };
            };
            if parallel && o.len() >= 1 << 15 {
                t_buf
                    .par_iter_mut()
                    .zip(o.par_iter())
                    .with_min_len(1 << 13)
                    .for_each(f);
            } else {
                t_buf.iter_mut().zip(o.iter()).for_each(f);
            }
        }
        for a in 0..self.areas.len() {
            if self.snap_needed[a] {
                self.snapshot[a].copy_from_slice(&self.areas[a].output);
            }
        }
        for (p, s) in self.area_ptrs.iter_mut().zip(self.areas.iter_mut()) {
            *p = AreaPtrs {
                net_input: s.net_input.as_mut_ptr(),
                inhibition: s.inhibition.as_mut_ptr(),
                activation: s.activation.as_mut_ptr(),
                output: s.output.as_mut_ptr(),
                depression: s.depression.as_mut_ptr(),
                average: s.average.as_mut_ptr(),
                refractory: s.refractory.as_mut_ptr(),
                asleep: if s.asleep.is_empty() {
                    std::ptr::null_mut()
                } else {
                    s.asleep.as_mut_ptr()
                },
            };
        }
        for (a, ptrs) in self.sub_ptrs.iter_mut().enumerate() {
            ptrs.clear();
            for (x, u) in self.sub_x[a]
                .iter_mut()
                .zip(self.areas[a].subnodes.iter_mut())
            {
                ptrs.push((WeightPtr(x.as_mut_ptr()), WeightPtr(u.as_mut_ptr())));
            }
        }
        for (a, w) in self.awake.iter().enumerate() {
            let n = if self.area_fires[a] && self.net.areas[a].stable_difference.is_none() {
                self.net.areas[a].nodes()
            } else {
                0
            };
            w.store(n, Ordering::Relaxed);
        }
        for (p, c) in self.weight_ptrs.iter_mut().zip(self.net.classes.iter_mut()) {
            *p = WeightPtr(c.csr.weights.as_mut_ptr());
        }
        work
    }

    /// One chunk of cycle `t`: input, node update and learning of its rows.
    ///
    /// # Safety
    /// Must run inside [`Engine::step`] after [`ParallelEngine::prepare`]
    /// of this cycle, and no other thread may work on the same rows of the
    /// same area at the same time.
    unsafe fn run_chunk(&self, chunk: &Chunk, t: u64) {
        let a = chunk.area;
        let (r0, r1) = (chunk.rows.start, chunk.rows.end);
        let n = r1 - r0;
        let p = self.area_ptrs[a];
        let counters = self.counters.as_deref();
        let start = counters.map(|_| Instant::now());
        let mut lap = Lap::start(counters);
        let sleeping = self.net.areas[a].stable_difference.is_some();
        if self.area_fires[a] && sleeping {
            let awake = self.sleeping_rows(chunk, t);
            self.awake[a].fetch_add(awake, Ordering::Relaxed);
            lap.lap(|c| &c.area_update[a]);
        } else if self.area_fires[a] {
            // This chunk's rows of A and I: nobody else touches them.
            let exc = std::slice::from_raw_parts_mut(p.net_input.add(r0), n);
            let inh = std::slice::from_raw_parts_mut(p.inhibition.add(r0), n);
            exc.fill(0.0);
            inh.fill(0.0);
            let subs = &self.sub_ptrs[a];
            for (x, _) in subs {
                std::slice::from_raw_parts_mut(x.0.add(r0), n).fill(0.0);
            }
            // 1. Input, class by class in class order, into A_i, I_i or the
            // class' subnode.
            for &k in &self.classes_into[a] {
                let class = &self.net.classes[k];
                let acc = match (class.subnode, class.sign) {
                    (Some(m), _) => std::slice::from_raw_parts_mut(subs[m].0 .0.add(r0), n),
                    (None, Sign::Excitatory) => &mut *exc,
                    (None, Sign::Inhibitory) => &mut *inh,
                };
                let csr = &class.csr;
                // Only this chunk's links are read (and, for a learning
                // class, written below, after this read).
                let w = self.weight_ptrs[k].0 as *const f32;
                let tj = self.pre_t[self.class_pre[k]].as_ptr();
                let scale = class.scale;
                let cols = csr.col_idx.as_ptr();
                let rp = csr.row_ptr.as_ptr();
                // Rows the vector kernel leaves (fewer than a group) go on
                // in the scalar loop.
                let mut done = r0;
                if self.finite[k] && self.gatherable[k] {
                    let accp = acc.as_mut_ptr();
                    done = match self.kernel {
                        #[cfg(target_arch = "x86_64")]
                        Kernel::Avx512 | Kernel::Avx2 if self.transpose[k] => {
                            simd::sums_transposed(rp, cols, w, tj, r0, r1, accp, scale)
                        }
                        #[cfg(target_arch = "x86_64")]
                        Kernel::Avx512 => simd::sums_avx512(rp, cols, w, tj, r0, r1, accp, scale),
                        #[cfg(target_arch = "x86_64")]
                        Kernel::Avx2 => simd::sums_avx2(rp, cols, w, tj, r0, r1, accp, scale),
                        _ => r0,
                    };
                }
                let emit = |i: usize, s: f32| {
                    let x = acc.get_unchecked_mut(i - r0);
                    *x += scale * s;
                };
                if self.finite[k] {
                    row_sums::<false>(&csr.row_ptr, cols, w, tj, done, r1, emit);
                } else {
                    row_sums::<true>(&csr.row_ptr, cols, w, tj, done, r1, emit);
                }
                lap.lap(|c| &c.class_input[k]);
            }
            // Subnodes into the main node (section 10), then 2-6.
            if !subs.is_empty() {
                self.subnodes_into_main(a, &p, r0, r1);
            }
            update_nodes(&self.net, a, &p, r0, r1, t, self.kernel);
            lap.lap(|c| &c.area_update[a]);
        }
        // Learning of this chunk's rows: post = s*_i as it stands now.
        for &k in &self.learn_into[a] {
            if !self.learn_fires[k] {
                continue;
            }
            let Some(l) = self.learn_params[k].as_ref() else {
                continue;
            };
            let class = &self.net.classes[k];
            let pre: *const f32 = if class.delay > 0 {
                // Rows of the ring are not written during the pass.
                self.rings[class.from][class.delay as usize].as_ptr()
            } else if self.area_fires[class.from] {
                self.snapshot[class.from].as_ptr()
            } else {
                // Not updated this cycle: nobody writes these outputs now.
                self.area_ptrs[class.from].output
            };
            let post = std::slice::from_raw_parts(p.average.add(r0) as *const f32, n);
            let csr = &class.csr;
            let w = self.weight_ptrs[k].0;
            let (rp, cols) = (csr.row_ptr.as_ptr(), csr.col_idx.as_ptr());
            let nan = match self.kernel {
                // A sleeping area wakes the nodes whose weights change.
                _ if sleeping => {
                    learn_rows_waking(l, &csr.row_ptr, cols, w, pre, post, r0, p.asleep)
                }
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx512 if self.gatherable[k] => {
                    simd::learn_avx512(l, rp, cols, w, pre, post, r0)
                }
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx2 if self.gatherable[k] => {
                    simd::learn_avx2(l, rp, cols, w, pre, post, r0)
                }
                _ => learn_rows(l, &csr.row_ptr, cols, w, pre, post, r0),
            };
            if nan {
                self.nan_seen[k].store(true, Ordering::Relaxed);
            }
            lap.lap(|c| &c.class_learn[k]);
        }
        if let Some(c) = counters {
            c.busy.fetch_add(nanos(start, lap.last), Ordering::Relaxed);
        }
    }
}

impl ParallelEngine {
    /// Section 10 for rows `r0..r1` of area `a`: `u_m,i = x_m,i + omega_m
    /// u_m,i`, added in subnode order to A_i or I_i, as
    /// [`equations::subnode_inputs`] does.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`], for these rows.
    unsafe fn subnodes_into_main(&self, a: usize, p: &AreaPtrs, r0: usize, r1: usize) {
        for (sub, (x, u)) in self.net.areas[a].subnodes.iter().zip(&self.sub_ptrs[a]) {
            let target = match sub.target {
                crate::model::SubnodeTarget::NetInput => p.net_input,
                crate::model::SubnodeTarget::Inhibition => p.inhibition,
            };
            for i in r0..r1 {
                let um = *x.0.add(i) + sub.decay * *u.0.add(i);
                *u.0.add(i) = um;
                *target.add(i) += sub.gain * um;
            }
        }
    }

    /// The rows of a sleeping area (section 12), one by one in the
    /// reference's order: an asleep row whose inputs have not moved holds;
    /// the others get their input (scalar sums in CSR order), subnodes and
    /// node update, and the rule decides whether they sleep. Returns the
    /// rows computed.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`].
    unsafe fn sleeping_rows(&self, chunk: &Chunk, t: u64) -> usize {
        let a = chunk.area;
        let p = self.area_ptrs[a];
        let area = &self.net.areas[a];
        let eps = area.stable_difference.unwrap_or(0.0);
        let subs = &self.sub_ptrs[a];
        let mut awake = 0;
        for i in chunk.rows.clone() {
            let s = *p.asleep.add(i);
            let wakes = s == 0
                || self.classes_into[a].iter().any(|&k| {
                    let c = &self.net.classes[k];
                    // No source node moved late enough: the same answer
                    // as looking at every link, without looking.
                    if !super::extras::input_moved(self.last_move[c.from], c.delay, s) {
                        return false;
                    }
                    let moved = &self.areas[c.from].moved;
                    c.csr.row(i).any(|l| {
                        super::extras::input_moved(
                            *moved.get_unchecked(*c.csr.col_idx.get_unchecked(l) as usize),
                            c.delay,
                            s,
                        )
                    })
                });
            if !wakes {
                continue;
            }
            awake += 1;
            let before = self.node_stages(a, &p, i);
            let r_before = *p.refractory.add(i);
            *p.net_input.add(i) = 0.0;
            *p.inhibition.add(i) = 0.0;
            for (x, _) in subs {
                *x.0.add(i) = 0.0;
            }
            for &k in &self.classes_into[a] {
                let class = &self.net.classes[k];
                let acc = match (class.subnode, class.sign) {
                    (Some(m), _) => subs[m].0 .0.add(i),
                    (None, Sign::Excitatory) => p.net_input.add(i),
                    (None, Sign::Inhibitory) => p.inhibition.add(i),
                };
                let w = self.weight_ptrs[k].0 as *const f32;
                let tj = self.pre_t[self.class_pre[k]].as_ptr();
                let cols = class.csr.col_idx.as_ptr();
                let scale = class.scale;
                let emit = |_: usize, s: f32| *acc += scale * s;
                if self.finite[k] {
                    row_sums::<false>(&class.csr.row_ptr, cols, w, tj, i, i + 1, emit);
                } else {
                    row_sums::<true>(&class.csr.row_ptr, cols, w, tj, i, i + 1, emit);
                }
            }
            if !subs.is_empty() {
                self.subnodes_into_main(a, &p, i, i + 1);
            }
            update_one_by_one(&self.net, a, &p, i, i + 1, t);
            let stable = area.neuron.noise.sd <= 0.0
                && r_before == *p.refractory.add(i)
                && super::extras::changed_less_than(eps, &before, &self.node_stages(a, &p, i));
            *p.asleep.add(i) = if stable { t + 1 } else { 0 };
        }
        awake
    }

    /// Node i's float stages and subnode states, in
    /// [`super::cpu::node_stages`]' order.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`], for row i.
    unsafe fn node_stages(&self, a: usize, p: &AreaPtrs, i: usize) -> Vec<f32> {
        let mut v = vec![
            *p.net_input.add(i),
            *p.inhibition.add(i),
            *p.activation.add(i),
            *p.output.add(i),
            *p.depression.add(i),
            *p.average.add(i),
        ];
        v.extend(self.sub_ptrs[a].iter().map(|(_, u)| *u.0.add(i)));
        v
    }
}

/// [`learn_rows`] for a sleeping area: the same arithmetic, and a row whose
/// weights change wakes its node (section 12).
///
/// # Safety
/// As for [`learn_rows`]; `asleep` is the area's flags.
#[allow(clippy::too_many_arguments)]
unsafe fn learn_rows_waking(
    l: &LearnParams,
    row_ptr: &[u32],
    cols: *const u32,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
    asleep: *mut u64,
) -> bool {
    let mut nan = false;
    for (i, &post_i) in (r0..).zip(post) {
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        let mut changed = false;
        for idx in a..b {
            let o = *pre.add(*cols.add(idx) as usize);
            let c = *w.add(idx);
            let c2 = equations::learn_weight(l, c, post_i, o);
            nan |= c2.is_nan();
            changed |= c2.to_bits() != c.to_bits();
            *w.add(idx) = c2;
        }
        if changed {
            *asleep.add(i) = 0;
        }
    }
    nan
}

/// Rows interleaved per group in [`row_sums`].
const LANES: usize = 8;

/// One link's term: `c * t` (see the module notes) or, with `EXACT`, the
/// reference's branch, for classes holding non-finite weights.
#[inline(always)]
fn term<const EXACT: bool>(c: f32, t: f32) -> f32 {
    if EXACT {
        // t > 0 exactly when o > theta (t is o - theta then, else 0).
        if t > 0.0 {
            c * t
        } else {
            0.0
        }
    } else {
        c * t
    }
}

/// `S_i = sum over the links of row i, in order, of c_ij t_j` for rows
/// `r0..r1`, calling `emit(i, S_i)` for each. Groups of [`LANES`] rows are
/// summed side by side, each row in its own order; a lane whose row is
/// shorter than the group's longest adds `+0.0` (reading its own last
/// link again), which leaves its sum unchanged, so no lane waits on a
/// branch.
///
/// # Safety
/// `row_ptr`, `cols`, `w` and `t` must be a consistent class (see
/// [`check_network`]) and its presynaptic buffer; the links of these rows
/// must not be written meanwhile.
#[inline(always)]
unsafe fn row_sums<const EXACT: bool>(
    row_ptr: &[u32],
    cols: *const u32,
    w: *const f32,
    t: *const f32,
    r0: usize,
    r1: usize,
    mut emit: impl FnMut(usize, f32),
) {
    let link = |l: usize| -> f32 { term::<EXACT>(*w.add(l), *t.add(*cols.add(l) as usize)) };
    let mut i = r0;
    while i + LANES <= r1 {
        let mut st = [0usize; LANES];
        let mut len = [0usize; LANES];
        for r in 0..LANES {
            st[r] = *row_ptr.get_unchecked(i + r) as usize;
            len[r] = *row_ptr.get_unchecked(i + r + 1) as usize - st[r];
        }
        let mx = len.iter().copied().max().unwrap_or(0);
        let mut s = [0.0f32; LANES];
        if mx > 0 {
            // Some row has links, so index 0 exists: empty rows read it.
            let mut last = [0usize; LANES];
            for r in 0..LANES {
                last[r] = if len[r] > 0 { st[r] + len[r] - 1 } else { 0 };
            }
            for j in 0..mx {
                for r in 0..LANES {
                    let v = link((st[r] + j).min(last[r]));
                    s[r] += if j < len[r] { v } else { 0.0 };
                }
            }
        }
        for (r, &sr) in s.iter().enumerate() {
            emit(i + r, sr);
        }
        i += LANES;
    }
    while i < r1 {
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        let mut s = 0.0f32;
        for l in a..b {
            s += link(l);
        }
        emit(i, s);
        i += 1;
    }
}

/// Steps 2-6 for nodes `r0..r1` of area `a`, reading the inputs just summed:
/// blocks of [`NODE_LANES`] nodes through [`update_block`] (vectorised
/// where the kernel allows), the rest one by one with
/// [`equations::update_node`].
///
/// # Safety
/// `p` must point at area `a`'s stages and the rows must be this thread's.
#[inline]
unsafe fn update_nodes(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
    kernel: Kernel,
) {
    let mut i = r0;
    #[cfg(target_arch = "x86_64")]
    match kernel {
        Kernel::Avx512 => i = update_blocks_avx512(net, a, p, r0, r1, t),
        Kernel::Avx2 => i = update_blocks_avx2(net, a, p, r0, r1, t),
        _ => {}
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernel;
    update_one_by_one(net, a, p, i, r1, t);
}

/// Noise of node `i` at cycle `t` (0 without noise), as the reference.
#[inline(always)]
fn noise_of(net: &Network, a: usize, i: usize, t: u64) -> f32 {
    let np = &net.areas[a].neuron;
    if np.noise.sd > 0.0 {
        np.noise.mean + np.noise.sd * equations::standard_normal(net.seed, t, a as u32, i as u32)
    } else {
        0.0
    }
}

/// The reference's node update, node by node. Never inlined, so it is
/// compiled for the baseline target like the reference, not inside a
/// function with wider vector features (where `f32::max` might lower
/// differently for signed zeros).
///
/// # Safety
/// As for [`update_nodes`].
#[inline(never)]
unsafe fn update_one_by_one(net: &Network, a: usize, p: &AreaPtrs, r0: usize, r1: usize, t: u64) {
    let np = &net.areas[a].neuron;
    for i in r0..r1 {
        let prev = NodePrev {
            activation: *p.activation.add(i),
            depression: *p.depression.add(i),
            average: *p.average.add(i),
            refractory: *p.refractory.add(i),
        };
        let noise = noise_of(net, a, i, t);
        let next =
            equations::update_node(np, prev, *p.net_input.add(i), *p.inhibition.add(i), noise);
        *p.activation.add(i) = next.activation;
        *p.output.add(i) = next.output;
        *p.depression.add(i) = next.depression;
        *p.average.add(i) = next.average;
        *p.refractory.add(i) = next.refractory;
    }
}

/// Nodes per block of [`update_block`].
const NODE_LANES: usize = 16;

/// [`equations::update_node`] for the [`NODE_LANES`] nodes from `i`, lane
/// by lane the same operations in the same order, written as loops over
/// the lanes so that the compiler can vectorise all but the `exp` calls
/// (which stay the platform's `f32::exp`, as in the reference). The one
/// operation whose result the reference leaves to the compiler,
/// `max(x, 0.0)` for `x = -0.0`, is avoided: a block holding such an `x`
/// is redone node by node. Returns nothing; writes the nodes' stages.
///
/// # Safety
/// As for [`update_nodes`], for nodes `i..i + NODE_LANES`.
#[inline(always)]
unsafe fn update_block(net: &Network, a: usize, p: &AreaPtrs, i: usize, t: u64) {
    const L: usize = NODE_LANES;
    let np = &net.areas[a].neuron;
    let ld = |q: *mut f32| -> [f32; L] { std::ptr::read_unaligned(q.add(i) as *const [f32; L]) };
    let (inh, exc) = (ld(p.inhibition), ld(p.net_input));
    let (s_prev, d_prev, avg_prev) = (ld(p.activation), ld(p.depression), ld(p.average));
    let r_prev: [u32; L] = std::ptr::read_unaligned(p.refractory.add(i) as *const [u32; L]);
    let mut noise = [0.0f32; L];
    if np.noise.sd > 0.0 {
        for (k, n) in noise.iter_mut().enumerate() {
            *n = noise_of(net, a, i + k, t);
        }
    }
    // 2. Gate: sigmoid(I; theta_I, eps_I) = 1 / (1 + exp((theta_I - I) / eps_I)).
    let mut e = [0.0f32; L];
    for k in 0..L {
        e[k] = (np.theta_inhibition - inh[k]) / np.eps_inhibition;
    }
    for x in e.iter_mut() {
        *x = x.exp();
    }
    let mut gate = [0.0f32; L];
    for k in 0..L {
        gate[k] = 1.0 / (1.0 + e[k]);
    }
    // 3. Depression and the refractory counter.
    let g_ref = np.refractory_gain();
    let mut d = [0.0f32; L];
    let mut r = [0u32; L];
    let mut phi = [0.0f32; L];
    for k in 0..L {
        let mut dk = np.depression_growth * s_prev[k] + np.depression_decay * d_prev[k];
        let mut rk = r_prev[k];
        if rk == 0 && dk > np.depression_threshold {
            rk = np.refractory_cycles;
        }
        let refr = rk > 0;
        if refr {
            rk -= 1;
        }
        if refr && rk == 0 {
            dk = 0.0;
        }
        phi[k] = if refr { g_ref } else { 1.0 };
        d[k] = dk;
        r[k] = rk;
    }
    // 4. Activation, rectified: for x != -0.0, max(x, 0.0) is x if x > 0
    // and 0.0 otherwise (NaN included).
    let mut x = [0.0f32; L];
    let mut neg_zero = false;
    for k in 0..L {
        x[k] = exc[k] * gate[k] * phi[k] + np.decay * s_prev[k] + noise[k];
        neg_zero |= x[k].to_bits() == 0x8000_0000;
    }
    if neg_zero {
        update_one_by_one(net, a, p, i, i + L, t);
        return;
    }
    let mut s = [0.0f32; L];
    for k in 0..L {
        s[k] = if x[k] > 0.0 { x[k] } else { 0.0 };
    }
    // 5. Output sigmoid. 6. Running average.
    for k in 0..L {
        e[k] = (np.theta_output - s[k]) / np.eps_output;
    }
    for x in e.iter_mut() {
        *x = x.exp();
    }
    let mut o = [0.0f32; L];
    let mut avg = [0.0f32; L];
    let lambda = np.average_damping;
    for k in 0..L {
        o[k] = 1.0 / (1.0 + e[k]);
        avg[k] = lambda * s[k] + (1.0 - lambda) * avg_prev[k];
    }
    let st = |q: *mut f32, v: [f32; L]| std::ptr::write_unaligned(q.add(i) as *mut [f32; L], v);
    st(p.activation, s);
    st(p.output, o);
    st(p.depression, d);
    st(p.average, avg);
    std::ptr::write_unaligned(p.refractory.add(i) as *mut [u32; L], r);
}

/// [`update_block`] over whole blocks of `r0..r1` with AVX-512; returns the
/// first node not done.
///
/// # Safety
/// As for [`update_nodes`]; AVX-512F must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn update_blocks_avx512(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
) -> usize {
    let mut i = r0;
    while i + NODE_LANES <= r1 {
        update_block(net, a, p, i, t);
        i += NODE_LANES;
    }
    i
}

/// [`update_blocks_avx512`] with AVX2.
///
/// # Safety
/// As for [`update_nodes`]; AVX2 must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn update_blocks_avx2(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
) -> usize {
    let mut i = r0;
    while i + NODE_LANES <= r1 {
        update_block(net, a, p, i, t);
        i += NODE_LANES;
    }
    i
}

/// Learning of rows `r0..r0 + post.len()` of one class (`post` holds those
/// rows' s*). The arithmetic is [`equations::learn_weight`]'s, operation for
/// operation, with the per-row parts taken out of the link loop. Returns
/// whether a weight became NaN.
///
/// # Safety
/// `row_ptr`, `cols` and `w` must be a consistent class (see
/// [`check_network`]) and `pre` its source's start-of-phase outputs; no
/// other thread may touch the links of these rows meanwhile.
#[inline]
unsafe fn learn_rows(
    l: &LearnParams,
    row_ptr: &[u32],
    cols: *const u32,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
) -> bool {
    let mut nan = false;
    for (i, &post_i) in (r0..).zip(post) {
        let post_above = post_i > l.theta_post;
        let post_abs = (post_i - l.theta_post).abs();
        let (r_pre_above, r_pre_below) = if post_above {
            (l.rule[0], l.rule[2])
        } else {
            (l.rule[1], l.rule[3])
        };
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        for idx in a..b {
            let o = *pre.add(*cols.add(idx) as usize);
            let c = *w.add(idx);
            let r = if o > l.theta_pre {
                r_pre_above
            } else {
                r_pre_below
            };
            let dc = l.rate * equations::phi2(c) * post_abs * (o - l.theta_pre).abs() * r;
            let c2 = (c + dc).clamp(0.0, 1.0);
            nan |= c2.is_nan();
            *w.add(idx) = c2;
        }
    }
    nan
}

impl Engine for ParallelEngine {
    fn kind(&self) -> &'static str {
        "cpu"
    }

    fn device_name(&self) -> String {
        format!(
            "cpu parallel ({} threads, {} kernel)",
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
        for (k, seen) in self.nan_seen.iter().enumerate() {
            if seen.swap(false, Ordering::Relaxed) {
                self.finite[k] = false;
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
        Ok(())
    }

    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        host_stage(&self.areas, area, stage)
    }

    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        host_weights(&self.net, class)
    }

    fn state(&mut self) -> Result<State, EngineError> {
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
        for (k, (c, w)) in self.net.classes.iter_mut().zip(&state.weights).enumerate() {
            c.csr.weights.copy_from_slice(w);
            self.finite[k] = all_finite(w);
        }
        Ok(())
    }

    fn set_class_links(&mut self, class: usize, csr: &crate::csr::Csr) -> Result<(), EngineError> {
        super::check_class_links(&self.net, class, csr)?;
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
            for stage in Stage::ALL {
                if stage == Stage::Refractory {
                    continue;
                }
                let v = s.float_stage(stage);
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
    let stages = || {
        areas.iter().flat_map(|s| {
            Stage::ALL
                .into_iter()
                .filter(|&st| st != Stage::Refractory)
                .map(move |st| s.float_stage(st))
        })
    };
    let total: usize = stages().map(|v| v.len()).sum();
    if total <= 4 * PIECE {
        return stages().any(has_non_finite);
    }
    let pieces: Vec<&[f32]> = stages().flat_map(|v| v.chunks(PIECE)).collect();
    pieces.par_iter().any(|v| has_non_finite(v))
}

/// The gather kernels. Each does what the scalar loops do, lane for lane:
/// the same products and sums in the same order per row (input), the same
/// expression per link (learning); a lane with nothing to do is masked
/// off, so it reads nothing and adds `+0.0` or stores nothing.
#[cfg(target_arch = "x86_64")]
mod simd {
    use crate::equations::LearnParams;
    use std::arch::x86_64::*;

    /// How far ahead of the group being summed the input kernels prefetch
    /// columns and weights, in links. Measured on this project's 2-core
    /// machine: 256 took 14-15% off edelman and sheet1024 (memory-bound)
    /// and left darwin3 (cache-resident) unchanged.
    const PREFETCH_LINKS: usize = 256;

    /// Prefetches columns and weights from link `*next` up to `to`, one
    /// cache line (16 links) at a time, and moves `*next` on.
    #[inline(always)]
    unsafe fn prefetch(cols: *const u32, w: *const f32, next: &mut usize, to: usize) {
        while *next < to {
            _mm_prefetch::<_MM_HINT_T0>(w.add(*next) as *const i8);
            _mm_prefetch::<_MM_HINT_T0>(cols.add(*next) as *const i8);
            *next += 16;
        }
    }

    /// Input sums of rows `r0..` in groups of 16, `acc[i - r0] += scale *
    /// S_i`; returns the first row not done (fewer than 16 left).
    ///
    /// # Safety
    /// AVX-512F must be present; the class must be consistent and
    /// gatherable (links and columns below 2^31); `acc` must hold
    /// `r1 - r0` floats.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn sums_avx512(
        rp: *const u32,
        cols: *const u32,
        w: *const f32,
        t: *const f32,
        r0: usize,
        r1: usize,
        acc: *mut f32,
        scale: f32,
    ) -> usize {
        let one = _mm512_set1_epi32(1);
        let sc = _mm512_set1_ps(scale);
        let mut i = r0;
        let last = *rp.add(r1) as usize;
        let mut next = *rp.add(r0) as usize;
        while i + 16 <= r1 {
            let base = *rp.add(i) as usize;
            let ahead = (*rp.add(i + 16) as usize + PREFETCH_LINKS).min(last);
            prefetch(cols, w, &mut next, ahead);
            let b = _mm512_set1_epi32(base as i32);
            // Offsets relative to the group's first link: below 2^31.
            let st = _mm512_sub_epi32(_mm512_loadu_si512(rp.add(i) as *const _), b);
            let en = _mm512_sub_epi32(_mm512_loadu_si512(rp.add(i + 1) as *const _), b);
            let len = _mm512_sub_epi32(en, st);
            let longest = _mm512_reduce_max_epi32(len);
            let cp = cols.add(base) as *const i32;
            let wp = w.add(base);
            let mut s = _mm512_setzero_ps();
            let mut j = _mm512_setzero_si512();
            let mut l = st;
            for _ in 0..longest {
                let ok = _mm512_cmpgt_epi32_mask(len, j);
                let c = _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), ok, l, cp);
                let wv = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), ok, l, wp);
                let tv = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), ok, c, t);
                s = _mm512_add_ps(s, _mm512_mul_ps(wv, tv));
                j = _mm512_add_epi32(j, one);
                l = _mm512_add_epi32(l, one);
            }
            let ap = acc.add(i - r0);
            _mm512_storeu_ps(ap, _mm512_add_ps(_mm512_loadu_ps(ap), _mm512_mul_ps(sc, s)));
            i += 16;
        }
        i
    }

    /// An 8x8 transpose: afterwards `r[k]` lane `j` is what was `r[j]` lane
    /// `k`.
    #[inline(always)]
    unsafe fn transpose8(r: &mut [__m256; 8]) {
        let mut t = [_mm256_setzero_ps(); 8];
        for k in 0..4 {
            t[2 * k] = _mm256_unpacklo_ps(r[2 * k], r[2 * k + 1]);
            t[2 * k + 1] = _mm256_unpackhi_ps(r[2 * k], r[2 * k + 1]);
        }
        let mut u = [_mm256_setzero_ps(); 8];
        for g in 0..2 {
            let b = 4 * g;
            u[b] = _mm256_shuffle_ps::<0x44>(t[b], t[b + 2]);
            u[b + 1] = _mm256_shuffle_ps::<0xEE>(t[b], t[b + 2]);
            u[b + 2] = _mm256_shuffle_ps::<0x44>(t[b + 1], t[b + 3]);
            u[b + 3] = _mm256_shuffle_ps::<0xEE>(t[b + 1], t[b + 3]);
        }
        for k in 0..4 {
            r[k] = _mm256_permute2f128_ps::<0x20>(u[k], u[4 + k]);
            r[4 + k] = _mm256_permute2f128_ps::<0x31>(u[k], u[4 + k]);
        }
    }

    /// Input sums of rows `r0..` in groups of 8 (as [`sums_avx512`]), from
    /// blocks of 8 links per row: each row's columns and weights are loaded
    /// contiguously, `t_j` gathered, the products multiplied, and the 8x8
    /// block transposed so that step `k` adds every row's `k`-th product of
    /// the block: each row still adds its products in link order. Lanes
    /// past a row's end load nothing and add `+0.0`.
    ///
    /// # Safety
    /// As for [`sums_avx512`], with AVX2.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn sums_transposed(
        rp: *const u32,
        cols: *const u32,
        w: *const f32,
        t: *const f32,
        r0: usize,
        r1: usize,
        acc: *mut f32,
        scale: f32,
    ) -> usize {
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let sc = _mm256_set1_ps(scale);
        let zero = _mm256_setzero_ps();
        let last = *rp.add(r1) as usize;
        let mut next = *rp.add(r0) as usize;
        let mut i = r0;
        while i + 8 <= r1 {
            let ahead = (*rp.add(i + 8) as usize + PREFETCH_LINKS).min(last);
            prefetch(cols, w, &mut next, ahead);
            let mut st = [0usize; 8];
            let mut len = [0usize; 8];
            let mut longest = 0;
            for r in 0..8 {
                st[r] = *rp.add(i + r) as usize;
                len[r] = *rp.add(i + r + 1) as usize - st[r];
                longest = longest.max(len[r]);
            }
            let mut s = zero;
            let mut j0 = 0;
            while j0 < longest {
                let mut p = [zero; 8];
                for r in 0..8 {
                    let rem = len[r].saturating_sub(j0).min(8) as i32;
                    let m = _mm256_cmpgt_epi32(_mm256_set1_epi32(rem), lane);
                    // A fully masked load touches no memory; the address
                    // may lie past the row, so it is formed without `add`.
                    let at = st[r] + j0;
                    let ci = _mm256_maskload_epi32(cols.wrapping_add(at) as *const i32, m);
                    let wv = _mm256_maskload_ps(w.wrapping_add(at), m);
                    let tv = _mm256_mask_i32gather_ps::<4>(zero, t, ci, _mm256_castsi256_ps(m));
                    p[r] = _mm256_mul_ps(wv, tv);
                }
                transpose8(&mut p);
                for pk in p.iter().take((longest - j0).min(8)) {
                    s = _mm256_add_ps(s, *pk);
                }
                j0 += 8;
            }
            let ap = acc.add(i - r0);
            _mm256_storeu_ps(ap, _mm256_add_ps(_mm256_loadu_ps(ap), _mm256_mul_ps(sc, s)));
            i += 8;
        }
        i
    }

    /// [`sums_avx512`] in groups of 8 with AVX2.
    ///
    /// # Safety
    /// As for [`sums_avx512`], with AVX2.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn sums_avx2(
        rp: *const u32,
        cols: *const u32,
        w: *const f32,
        t: *const f32,
        r0: usize,
        r1: usize,
        acc: *mut f32,
        scale: f32,
    ) -> usize {
        let one = _mm256_set1_epi32(1);
        let sc = _mm256_set1_ps(scale);
        let mut i = r0;
        let last = *rp.add(r1) as usize;
        let mut next = *rp.add(r0) as usize;
        while i + 8 <= r1 {
            let base = *rp.add(i) as usize;
            let ahead = (*rp.add(i + 8) as usize + PREFETCH_LINKS).min(last);
            prefetch(cols, w, &mut next, ahead);
            let b = _mm256_set1_epi32(base as i32);
            let st = _mm256_sub_epi32(_mm256_loadu_si256(rp.add(i) as *const __m256i), b);
            let en = _mm256_sub_epi32(_mm256_loadu_si256(rp.add(i + 1) as *const __m256i), b);
            let len = _mm256_sub_epi32(en, st);
            let mut longest = 0;
            for r in 0..8 {
                longest = longest.max(*rp.add(i + r + 1) - *rp.add(i + r));
            }
            let cp = cols.add(base) as *const i32;
            let wp = w.add(base);
            let mut s = _mm256_setzero_ps();
            let mut j = _mm256_setzero_si256();
            let mut l = st;
            for _ in 0..longest {
                let ok = _mm256_cmpgt_epi32(len, j);
                let okf = _mm256_castsi256_ps(ok);
                let c = _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), cp, l, ok);
                let wv = _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), wp, l, okf);
                let tv = _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), t, c, okf);
                s = _mm256_add_ps(s, _mm256_mul_ps(wv, tv));
                j = _mm256_add_epi32(j, one);
                l = _mm256_add_epi32(l, one);
            }
            let ap = acc.add(i - r0);
            _mm256_storeu_ps(ap, _mm256_add_ps(_mm256_loadu_ps(ap), _mm256_mul_ps(sc, s)));
            i += 8;
        }
        i
    }

    /// The per-row factors of learning: `|post - theta_post|` and the rule
    /// values for a presynaptic value above and below `theta_pre`.
    #[inline(always)]
    fn row_factors(lp: &LearnParams, post: f32) -> (f32, f32, f32) {
        let (ra, rb) = if post > lp.theta_post {
            (lp.rule[0], lp.rule[2])
        } else {
            (lp.rule[1], lp.rule[3])
        };
        ((post - lp.theta_post).abs(), ra, rb)
    }

    /// Learning of rows `r0..r0 + post.len()`, 16 links at a time straight
    /// through the rows' links (a block may span several rows: its lanes
    /// take their row's factors), so stores never hold up the next loads.
    /// Per link, as [`crate::equations::learn_weight`]:
    /// `R = o > theta_pre ? rule(above) : rule(below)`, `x = 2c - 1`,
    /// `phi2 = (1 - x x)^2`, `dc = rate phi2 |post - theta_post|
    /// |o - theta_pre| R` (left to right), `c' = min(1, max(0, c + dc))`
    /// (NaN stays NaN, as with `clamp`). Returns whether a NaN was written.
    ///
    /// # Safety
    /// AVX-512F must be present; the class must be consistent and
    /// gatherable; `pre` must hold the source's nodes; the links of these
    /// rows must be this thread's.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn learn_avx512(
        lp: &LearnParams,
        rp: *const u32,
        cols: *const u32,
        w: *mut f32,
        pre: *const f32,
        post: &[f32],
        r0: usize,
    ) -> bool {
        let r1 = r0 + post.len();
        let (mut l, end) = (*rp.add(r0) as usize, *rp.add(r1) as usize);
        let rate = _mm512_set1_ps(lp.rate);
        let tpre = _mm512_set1_ps(lp.theta_pre);
        let two = _mm512_set1_ps(2.0);
        let one = _mm512_set1_ps(1.0);
        let zero = _mm512_setzero_ps();
        let mut nan: __mmask16 = 0;
        let mut row = r0;
        while l < end {
            let n = (end - l).min(16);
            let m: __mmask16 = if n == 16 { 0xffff } else { (1u16 << n) - 1 };
            // The rows these lanes belong to: from the one holding link l.
            while *rp.add(row + 1) as usize <= l {
                row += 1;
            }
            let (mut pa, mut ra, mut rb) = (zero, zero, zero);
            let mut k = row;
            loop {
                let lo = (*rp.add(k) as usize).max(l) - l;
                let hi = (*rp.add(k + 1) as usize).min(l + n) - l;
                let mk = (((1u32 << hi) - 1) & !((1u32 << lo) - 1)) as __mmask16;
                let (p, a, b) = row_factors(lp, *post.get_unchecked(k - r0));
                pa = _mm512_mask_mov_ps(pa, mk, _mm512_set1_ps(p));
                ra = _mm512_mask_mov_ps(ra, mk, _mm512_set1_ps(a));
                rb = _mm512_mask_mov_ps(rb, mk, _mm512_set1_ps(b));
                if *rp.add(k + 1) as usize >= l + n {
                    break;
                }
                k += 1;
            }
            row = k;
            let ci = _mm512_maskz_loadu_epi32(m, cols.add(l) as *const i32);
            let c = _mm512_maskz_loadu_ps(m, w.add(l));
            let o = _mm512_mask_i32gather_ps::<4>(zero, m, ci, pre);
            let above = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(o, tpre);
            let r = _mm512_mask_blend_ps(above, rb, ra);
            let x = _mm512_sub_ps(_mm512_mul_ps(two, c), one);
            let y = _mm512_sub_ps(one, _mm512_mul_ps(x, x));
            let phi = _mm512_mul_ps(y, y);
            let d = _mm512_abs_ps(_mm512_sub_ps(o, tpre));
            let dc = _mm512_mul_ps(
                _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(rate, phi), pa), d),
                r,
            );
            let c2 = _mm512_min_ps(one, _mm512_max_ps(zero, _mm512_add_ps(c, dc)));
            nan |= _mm512_mask_cmp_ps_mask::<_CMP_UNORD_Q>(m, c2, c2);
            if n == 16 {
                _mm512_storeu_ps(w.add(l), c2);
            } else {
                _mm512_mask_storeu_ps(w.add(l), m, c2);
            }
            l += 16;
        }
        nan != 0
    }

    /// [`learn_avx512`] 8 links at a time with AVX2.
    ///
    /// # Safety
    /// As for [`learn_avx512`], with AVX2.
    #[target_feature(enable = "avx2")]
    pub unsafe fn learn_avx2(
        lp: &LearnParams,
        rp: *const u32,
        cols: *const u32,
        w: *mut f32,
        pre: *const f32,
        post: &[f32],
        r0: usize,
    ) -> bool {
        let r1 = r0 + post.len();
        let (mut l, end) = (*rp.add(r0) as usize, *rp.add(r1) as usize);
        let rate = _mm256_set1_ps(lp.rate);
        let tpre = _mm256_set1_ps(lp.theta_pre);
        let two = _mm256_set1_ps(2.0);
        let one = _mm256_set1_ps(1.0);
        let zero = _mm256_setzero_ps();
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut nan = 0;
        let mut row = r0;
        while l < end {
            let n = (end - l).min(8);
            let m = _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), lane);
            let mf = _mm256_castsi256_ps(m);
            while *rp.add(row + 1) as usize <= l {
                row += 1;
            }
            let (mut pa, mut ra, mut rb) = (zero, zero, zero);
            let mut k = row;
            loop {
                let lo = (*rp.add(k) as usize).max(l) - l;
                let hi = (*rp.add(k + 1) as usize).min(l + n) - l;
                // lanes lo..hi: lane >= lo and lane < hi
                let mk = _mm256_castsi256_ps(_mm256_andnot_si256(
                    _mm256_cmpgt_epi32(_mm256_set1_epi32(lo as i32), lane),
                    _mm256_cmpgt_epi32(_mm256_set1_epi32(hi as i32), lane),
                ));
                let (p, a, b) = row_factors(lp, *post.get_unchecked(k - r0));
                pa = _mm256_blendv_ps(pa, _mm256_set1_ps(p), mk);
                ra = _mm256_blendv_ps(ra, _mm256_set1_ps(a), mk);
                rb = _mm256_blendv_ps(rb, _mm256_set1_ps(b), mk);
                if *rp.add(k + 1) as usize >= l + n {
                    break;
                }
                k += 1;
            }
            row = k;
            let (ci, c) = if n == 8 {
                (
                    _mm256_loadu_si256(cols.add(l) as *const __m256i),
                    _mm256_loadu_ps(w.add(l)),
                )
            } else {
                (
                    _mm256_maskload_epi32(cols.add(l) as *const i32, m),
                    _mm256_maskload_ps(w.add(l), m),
                )
            };
            let o = _mm256_mask_i32gather_ps::<4>(zero, pre, ci, mf);
            let above = _mm256_cmp_ps::<_CMP_GT_OQ>(o, tpre);
            let r = _mm256_blendv_ps(rb, ra, above);
            let x = _mm256_sub_ps(_mm256_mul_ps(two, c), one);
            let y = _mm256_sub_ps(one, _mm256_mul_ps(x, x));
            let phi = _mm256_mul_ps(y, y);
            let d = _mm256_and_ps(_mm256_sub_ps(o, tpre), abs_mask);
            let dc = _mm256_mul_ps(
                _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(rate, phi), pa), d),
                r,
            );
            let c2 = _mm256_min_ps(one, _mm256_max_ps(zero, _mm256_add_ps(c, dc)));
            let bad = _mm256_and_ps(_mm256_cmp_ps::<_CMP_UNORD_Q>(c2, c2), mf);
            nan |= _mm256_movemask_ps(bad);
            if n == 8 {
                _mm256_storeu_ps(w.add(l), c2);
            } else {
                _mm256_maskstore_ps(w.add(l), m, c2);
            }
            l += 8;
        }
        nan != 0
    }
}
