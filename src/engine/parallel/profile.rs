//! Where the engine's time goes (`nsp bench --profile`): counters that
//! cost nothing when off.

use super::*;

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
    /// The input kernel the class takes: `sliced512` or `sliced256` (the
    /// sliced copy; `/16`: 16-bit columns, `/1w`: one weight for all,
    /// `/ld`: `t_j` by scalar loads),
    /// `transposed`, `avx512`, `avx2`, `scalar`, or `exact` (non-finite
    /// weights: the reference's branch).
    pub kernel: String,
    pub input_s: f64,
    pub learn_s: f64,
}

/// The engine's time counters, in nanoseconds.
pub(super) struct Counters {
    pub(super) class_input: Vec<AtomicU64>,
    pub(super) class_learn: Vec<AtomicU64>,
    pub(super) area_update: Vec<AtomicU64>,
    pub(super) busy: AtomicU64,
    pub(super) cycles: u64,
    pub(super) sequential: u64,
    pub(super) step: u64,
    pub(super) prepare: u64,
    pub(super) pass: u64,
    /// Sum over cycles of threads used x pass wall time.
    pub(super) thread_pass: u64,
}

impl Counters {
    pub(super) fn new(classes: usize, areas: usize) -> Counters {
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
pub(super) struct Lap<'a> {
    pub(super) counters: Option<&'a Counters>,
    pub(super) last: Option<Instant>,
}

impl<'a> Lap<'a> {
    #[inline(always)]
    pub(super) fn start(counters: Option<&'a Counters>) -> Self {
        Lap {
            counters,
            last: counters.map(|_| Instant::now()),
        }
    }

    /// Adds the time since the last lap (or the start) to the counter
    /// `pick` chooses.
    #[inline(always)]
    pub(super) fn lap(&mut self, pick: impl FnOnce(&'a Counters) -> &'a AtomicU64) {
        if let (Some(c), Some(last)) = (self.counters, self.last.as_mut()) {
            let now = Instant::now();
            pick(c).fetch_add((now - *last).as_nanos() as u64, Ordering::Relaxed);
            *last = now;
        }
    }
}

pub(super) fn nanos(from: Option<Instant>, to: Option<Instant>) -> u64 {
    match (from, to) {
        (Some(a), Some(b)) => (b - a).as_nanos() as u64,
        _ => 0,
    }
}

impl ParallelEngine {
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

    /// The name of the input kernel class `k` takes now: for a sliced
    /// copy `sliced512` or `sliced256`, then `/16` for 16-bit columns,
    /// `/1w` for one shared weight and `/ld` for `t_j` by scalar loads.
    pub(super) fn input_kernel(&self, k: usize) -> String {
        if !self.finite[k] {
            return "exact".into();
        }
        if !self.gatherable[k] {
            return "scalar".into();
        }
        if let Some(sl) = &self.sliced[k] {
            let width = if self.kernel.isa() == Kernel::Avx512 {
                "512"
            } else {
                "256"
            };
            let narrow = if sl.column_bytes() == 4 { "" } else { "/16" };
            let shared = if sl.uniform.is_some() { "/1w" } else { "" };
            let loads = if self.kernel.loads() { "/ld" } else { "" };
            return format!("sliced{width}{narrow}{shared}{loads}");
        }
        match self.kernel.isa() {
            Kernel::Avx512 | Kernel::Avx2 if self.transpose[k] => "transposed",
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            _ => "scalar",
        }
        .into()
    }
}
