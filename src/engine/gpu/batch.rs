//! Batched instances on the GPU: B runs of one topology in one engine,
//! each cycle one dispatch per area chunk (and learning chunk) for all of
//! them (`nsp sweep --backend gpu`, `nsp bench --batch B --backend gpu`).
//!
//! The instances share areas, classes, schedules, run-time switches and
//! the links' structure (row pointers and columns, uploaded once); each
//! has its own neuron parameters, class thresholds, scales and learning
//! rules, seed (noise), inputs and state. Weights are one copy where no
//! class into the sink area has a learning rule, one copy per instance
//! where one does ([`per_instance_weights`]). On the device:
//!
//! - every state buffer holds B x N nodes, instance `b`'s from `b N`
//!   (`sums`: A of all instances, then I of all instances);
//! - each chunk's [`AreaParams`](super::params::AreaParams) and each
//!   class' [`LearnDispatch`](super::params::LearnDispatch) are B consecutive
//!   records, the class table B consecutive tables; each record already
//!   carries its instance's node, class-table and weight offsets
//!   (`InstanceAt` in the engine), so the kernels index one instance as the
//!   single engine does, after picking their record by workgroup z
//!   (`instance_of` in common.wgsl);
//! - a batch of one is the single engine: z = 1, offsets 0, the same
//!   records and buffers.
//!
//! [`GpuBatch`] hands out one [`GpuInstance`] per instance, each an
//! [`Engine`], so that each instance runs on the house's one run loop
//! (`Simulation::run_until`, its world and observers on its own thread).
//! Their [`Engine::run`] calls meet in lockstep: the shared engine runs
//! cycles only when every live instance is waiting in `run`, up to the
//! nearest cycle one of them asked for (a world input, an arm move or an
//! observed cycle of any instance ends the stretch for all), so every
//! instance sees exactly its own calls' effects at its own cycles. An
//! instance's reads and writes happen while it is not waiting, so no
//! dispatch can run under them. A dropped handle leaves the lockstep.

use super::{GpuEngine, GpuOptions};
use crate::engine::{Engine, EngineError, NonFinite};
use crate::network::{Network, Parameters};
use crate::state::{Stage, State};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Whether a batch of `batch` instances keeps one copy of the weights into
/// area `area` per instance: some class into it has a learning rule (so
/// the instances' weights drift apart). A single engine's one copy is its
/// own either way.
pub fn per_instance_weights(net: &Network, area: usize, batch: usize) -> bool {
    batch > 1
        && net
            .classes
            .iter()
            .any(|c| c.to == area && c.learn.is_some())
}

/// What decides a cycle's dispatches: per area its size, kind, schedule
/// and updating switch, per class its ends, sign, learning switch and rule
/// schedule (or none). Networks of one topology with equal keys run in one
/// batch.
pub fn dispatch_key(net: &Network) -> String {
    let areas: Vec<String> = net
        .areas
        .iter()
        .map(|a| {
            format!(
                "{}:{}x{}:{:?}:{:?}:{}",
                a.name, a.width, a.height, a.kind, a.schedule, a.updating
            )
        })
        .collect();
    let classes: Vec<String> = net
        .classes
        .iter()
        .map(|c| {
            format!(
                "{}:{}>{}:{:?}:{}:{:?}",
                c.name,
                c.from,
                c.to,
                c.sign,
                c.learning,
                c.learn.as_ref().map(|l| l.schedule)
            )
        })
        .collect();
    format!("{}|{}", areas.join(","), classes.join(","))
}

fn same_slice(a: &Arc<[u32]>, b: &Arc<[u32]>) -> bool {
    Arc::ptr_eq(a, b) || a[..] == b[..]
}

/// Checks that `nets` can run as one batch: at least one, equal
/// [`dispatch_key`]s, equal links (row pointers and columns), and equal
/// weights where the instances share them.
pub fn check(nets: &[Network]) -> Result<(), EngineError> {
    let Some(first) = nets.first() else {
        return Err(EngineError::BadState("a batch needs an instance".into()));
    };
    let key = dispatch_key(first);
    for (b, net) in nets.iter().enumerate().skip(1) {
        let bad = |what: String| {
            EngineError::BadState(format!(
                "instance {b} cannot join instance 0's batch: {what}"
            ))
        };
        if dispatch_key(net) != key {
            return Err(bad(
                "its areas, classes, schedules or switches differ".into()
            ));
        }
        for (k, (c, d)) in first.classes.iter().zip(&net.classes).enumerate() {
            if !same_slice(&c.csr.row_ptr, &d.csr.row_ptr)
                || !same_slice(&c.csr.col_idx, &d.csr.col_idx)
            {
                return Err(bad(format!("class {}'s links differ", c.name)));
            }
            let shared = !per_instance_weights(first, c.to, nets.len());
            let same = c.csr.weights.len() == d.csr.weights.len()
                && c.csr
                    .weights
                    .iter()
                    .zip(&d.csr.weights)
                    .all(|(x, y)| x.to_bits() == y.to_bits());
            if shared && !same {
                return Err(bad(format!(
                    "class {} ({k}) learns nowhere in its area, so the batch shares its weights, but they differ",
                    c.name
                )));
            }
        }
    }
    Ok(())
}

/// Refuses parameters that would change what the batch dispatches
/// (schedules, switches, which classes have a rule) for one instance.
pub fn check_dispatch_unchanged(net: &Network, p: &Parameters) -> Result<(), EngineError> {
    let mut after = net.clone();
    after.set_parameters(p)?;
    if dispatch_key(&after) != dispatch_key(net) {
        return Err(EngineError::BadState(
            "an instance of a GPU batch cannot change its schedules, switches or which classes learn alone"
                .into(),
        ));
    }
    Ok(())
}

/// Device bytes of a batch: what every instance adds and what its
/// instances share, as [`GpuEngine`] allocates them with one row chunk
/// per area and 256-byte record alignment (the usual adapter's; for areas
/// whose links are split into several chunks the engine adds their
/// pointer words and records).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BatchMemory {
    pub per_instance: usize,
    pub shared: usize,
}

impl BatchMemory {
    /// Bytes of `batch` instances in one engine (for the `batch` the
    /// figure was made for: the records' padding depends on it).
    pub fn total(&self, batch: usize) -> usize {
        self.shared + self.per_instance * batch
    }
}

/// [`BatchMemory`] of instances of `net` in a batch of `batch`.
pub fn memory(net: &Network, batch: usize) -> BatchMemory {
    let batch = batch.max(1);
    let padded = |bytes: usize| bytes.div_ceil(256) * 256;
    let area_size = std::mem::size_of::<super::params::AreaParams>();
    let learn_size = std::mem::size_of::<super::params::LearnDispatch>();
    let entry_size = std::mem::size_of::<super::params::ClassEntry>();
    // Node stages: snapshot, two sums, five stages, 4 bytes a node each;
    // the class table.
    let mut per = 32 * net.nodes() + entry_size * net.classes.len();
    let mut shared = 0;
    // Each chunk's B area records and each class' B learning records are
    // padded as a whole: shared holds what the padding adds.
    let mut records = 0;
    for (a, area) in net.areas.iter().enumerate() {
        let into: Vec<_> = net.classes.iter().filter(|c| c.to == a).collect();
        let links: usize = into.iter().map(|c| c.csr.nnz()).sum();
        let words = into.len() * super::sliced::pointer_words(area.nodes());
        // Row pointers (device and host) and columns, once.
        shared += 4 * words.max(1) + 4 * links.max(1);
        shared += into.iter().map(|c| 4 * (c.csr.rows + 1)).sum::<usize>();
        if per_instance_weights(net, a, batch) {
            per += 4 * links;
        } else {
            shared += 4 * links.max(1);
        }
        records += padded(batch * area_size) + into.len() * padded(batch * learn_size);
    }
    per += records / batch;
    shared += records % batch;
    // The cycle records (64 slots of 256 bytes); a single engine's
    // non-finite scan (every float stage and every class with links: a
    // record and a slot each; a batch reads its instances back instead).
    shared += 256 * 64;
    let regions = 6 + net.classes.iter().filter(|c| c.csr.nnz() > 0).count();
    shared += if batch == 1 { 260 * regions } else { 4 };
    BatchMemory {
        per_instance: per,
        shared,
    }
}

struct Lockstep {
    engine: GpuEngine,
    /// The cycle every instance is at when none is running.
    cycle: u64,
    /// Per instance: the cycle it waits in `run` to reach.
    want: Vec<Option<u64>>,
    /// Per instance: whether its handle is alive.
    live: Vec<bool>,
    /// A device fault of a shared run: every instance's error from then on.
    fault: Option<String>,
}

struct Shared {
    state: Mutex<Lockstep>,
    turn: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Lockstep> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A batched GPU engine and its instances' handles.
pub struct GpuBatch {
    shared: Arc<Shared>,
    device: String,
}

impl GpuBatch {
    /// The batch of `nets` on the adapter [`super::request_adapter`] picks.
    pub fn new(nets: Vec<Network>, opts: GpuOptions) -> Result<GpuBatch, EngineError> {
        Ok(GpuBatch::of(GpuEngine::new_batch(nets, opts)?))
    }

    /// Wraps a batched engine.
    pub fn of(engine: GpuEngine) -> GpuBatch {
        let n = engine.batch_size();
        let device = engine.device_name();
        GpuBatch {
            shared: Arc::new(Shared {
                state: Mutex::new(Lockstep {
                    engine,
                    cycle: 0,
                    want: vec![None; n],
                    live: vec![true; n],
                    fault: None,
                }),
                turn: Condvar::new(),
            }),
            device,
        }
    }

    /// The adapter's name.
    pub fn device_name(&self) -> &str {
        &self.device
    }

    /// Device bytes of the whole batch.
    pub fn allocated_bytes(&self) -> usize {
        self.shared.lock().engine.allocated_bytes()
    }

    /// One handle per instance, in order. Each must run (its cycles in
    /// the same order as the others) or be dropped: the others wait for it.
    pub fn instances(self) -> Vec<GpuInstance> {
        let n = self.shared.lock().want.len();
        (0..n)
            .map(|b| GpuInstance {
                shared: self.shared.clone(),
                b,
                device: self.device.clone(),
            })
            .collect()
    }
}

/// One instance of a [`GpuBatch`], an [`Engine`] of its own.
pub struct GpuInstance {
    shared: Arc<Shared>,
    b: usize,
    device: String,
}

impl GpuInstance {
    /// The instance's index in its batch.
    pub fn index(&self) -> usize {
        self.b
    }

    fn with<T>(
        &self,
        f: impl FnOnce(&mut GpuEngine, usize) -> Result<T, EngineError>,
    ) -> Result<T, EngineError> {
        let mut g = self.shared.lock();
        if let Some(m) = &g.fault {
            return Err(EngineError::Device(m.clone()));
        }
        f(&mut g.engine, self.b)
    }
}

impl Drop for GpuInstance {
    fn drop(&mut self) {
        let mut g = self.shared.lock();
        g.live[self.b] = false;
        g.want[self.b] = None;
        drop(g);
        self.shared.turn.notify_all();
    }
}

impl Engine for GpuInstance {
    fn kind(&self) -> &'static str {
        "gpu"
    }

    fn device_name(&self) -> String {
        self.device.clone()
    }

    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError> {
        self.with(|e, b| e.set_output_of(b, area, values))
    }

    fn step(&mut self, t: u64) -> Result<(), EngineError> {
        self.run(t, t + 1)
    }

    /// Waits until every live instance waits, then runs the batch to the
    /// nearest cycle asked for (repeatedly, until this one's `to`).
    fn run(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        let mut g = self.shared.lock();
        if from != g.cycle {
            return Err(EngineError::BadState(format!(
                "instance {} asks to run from cycle {from}, its batch is at cycle {}: a batch's instances run in lockstep",
                self.b, g.cycle
            )));
        }
        if to <= from {
            return Ok(());
        }
        g.want[self.b] = Some(to);
        loop {
            if let Some(m) = g.fault.clone() {
                g.want[self.b] = None;
                return Err(EngineError::Device(m));
            }
            if g.cycle >= to {
                g.want[self.b] = None;
                return Ok(());
            }
            let now = g.cycle;
            let all = (0..g.live.len()).all(|i| !g.live[i] || g.want[i].is_some_and(|w| w > now));
            if all {
                let target = (0..g.live.len())
                    .filter(|&i| g.live[i])
                    .filter_map(|i| g.want[i])
                    .min()
                    .unwrap_or(to);
                match g.engine.run(now, target) {
                    Ok(()) => g.cycle = target,
                    Err(e) => g.fault = Some(e.to_string()),
                }
                self.shared.turn.notify_all();
                continue;
            }
            g = self.shared.turn.wait(g).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        Ok(self.read_stages(&[(area, stage)])?.remove(0))
    }

    fn read_stages(&mut self, items: &[(usize, Stage)]) -> Result<Vec<Vec<f32>>, EngineError> {
        self.with(|e, b| e.read_stages_of(b, items))
    }

    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        self.with(|e, b| e.read_weights_of(b, class))
    }

    fn state(&mut self) -> Result<State, EngineError> {
        self.with(|e, b| e.state_of(b))
    }

    fn set_state(&mut self, state: &State) -> Result<(), EngineError> {
        self.with(|e, b| e.set_state_of(b, state))
    }

    fn parameters(&self) -> Parameters {
        self.shared.lock().engine.nets[self.b].parameters()
    }

    fn set_parameters(&mut self, p: &Parameters) -> Result<(), EngineError> {
        self.with(|e, b| e.set_parameters_of(b, p))
    }

    fn find_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        self.with(|e, b| e.find_non_finite_of(b))
    }
}
