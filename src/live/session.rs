//! The simulation side of a live session: one thread owns the model, the
//! network and the [`Simulation`], runs it with the one run loop
//! ([`Simulation::run_until`]) in short stretches, answers requests from
//! the server between stretches and publishes the latest frame into a
//! one-frame slot (older frames are replaced, never queued).

use super::protocol::{rect_nodes, Control};
use super::ApiError;
use crate::engine::{self, Backend, EngineError};
use crate::growth;
use crate::model::Model;
use crate::network::Network;
use crate::record::checkpoint::{self, Switches};
use crate::schedule::Schedule;
use crate::simulation::{Clamp, Observer, Simulation};
use crate::state::Stage;
use crate::world::World;
use serde_json::{json, Value};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Cycles of history kept per watched node (the thesis' "last few
/// hundred cycles" of a clicked node).
pub const HISTORY: usize = 300;
/// Nodes watched at once; a new watch beyond it drops the oldest.
pub const MAX_WATCHES: usize = 4;
/// The start of the schedule of an area whose cycling is off: never
/// reached (2^52 cycles), and exact as a JSON number in any reader.
pub const NEVER: u64 = 1 << 52;
/// The longest stretch of cycles between two looks at the requests: short
/// enough that a pause or a clamp acts within a frame.
const STRETCH: Duration = Duration::from_millis(25);
/// At most one frame per this interval (the page draws at most this fast).
const FRAME_EVERY: Duration = Duration::from_millis(33);

/// What the session thread is asked; each carries the channel its answer
/// goes back on.
pub enum Request {
    Control(Control, Reply),
    Stage {
        area: String,
        stage: String,
        reply: Reply,
    },
    History {
        area: String,
        x: i64,
        y: i64,
        reply: Reply,
    },
}

pub type Reply = Sender<Result<Value, ApiError>>;

/// One published frame: the stages some client shows, read after `cycle`.
pub struct Frame {
    pub seq: u64,
    pub cycle: u64,
    pub running: bool,
    pub cycles_per_second: f64,
    pub world: Value,
    /// `(area name, [h, w], stage, values)` for each area any client shows.
    pub areas: Vec<(String, [usize; 2], Stage, Vec<f32>)>,
}

/// What the server threads and the session thread share.
pub struct Shared {
    /// The latest frame (the one-frame slot) and its condition variable.
    pub latest: Mutex<Option<Arc<Frame>>>,
    pub fresh: Condvar,
    /// Each connected client's shown areas (area index -> stage).
    pub views: Mutex<BTreeMap<u64, BTreeMap<usize, Stage>>>,
    /// The answer to `GET /api/state`, refreshed after every stretch.
    pub state: Mutex<Value>,
    pub stop: AtomicBool,
    /// Set when a client joins or changes its view: a paused session then
    /// publishes a frame for it too.
    pub views_changed: AtomicBool,
}

impl Shared {
    fn new() -> Self {
        Shared {
            latest: Mutex::new(None),
            fresh: Condvar::new(),
            views: Mutex::new(BTreeMap::new()),
            state: Mutex::new(json!({"cycle": 0, "running": false, "cycles_per_second": 0.0})),
            stop: AtomicBool::new(false),
            views_changed: AtomicBool::new(false),
        }
    }

    /// Every (area, stage) some client shows.
    fn shown(&self) -> Vec<(usize, Stage)> {
        let views = self.views.lock().unwrap();
        let mut all: Vec<(usize, Stage)> = views
            .values()
            .flat_map(|v| v.iter().map(|(&a, &s)| (a, s)))
            .collect();
        all.sort();
        all.dedup();
        all
    }
}

/// A node whose stages are kept for the last [`HISTORY`] cycles.
struct Watch {
    area: usize,
    node: usize,
    /// `(cycle, every stage in Stage::ALL order)`.
    ring: VecDeque<(u64, [f32; 7])>,
}

/// The observer that keeps the watched nodes' history: it fires on every
/// cycle while a node is watched, so those cycles run one at a time.
#[derive(Default)]
struct Watcher {
    watches: Vec<Watch>,
}

impl Observer for Watcher {
    type Error = EngineError;
    fn fires(&self, _t: u64) -> bool {
        !self.watches.is_empty()
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), EngineError> {
        let mut areas: Vec<usize> = self.watches.iter().map(|w| w.area).collect();
        areas.sort_unstable();
        areas.dedup();
        for area in areas {
            let items: Vec<_> = Stage::ALL.iter().map(|&s| (area, s)).collect();
            let stages = sim.engine.read_stages(&items)?;
            for w in self.watches.iter_mut().filter(|w| w.area == area) {
                let mut v = [0f32; 7];
                for (k, s) in stages.iter().enumerate() {
                    v[k] = s.get(w.node).copied().unwrap_or(f32::NAN);
                }
                if w.ring.len() == HISTORY {
                    w.ring.pop_front();
                }
                w.ring.push_back((t, v));
            }
        }
        Ok(())
    }
}

/// How a session starts.
pub struct SessionConfig {
    pub model: Model,
    pub backend: Backend,
    /// Where checkpoints go (created when the first is written).
    pub out: PathBuf,
}

/// The session thread's handle: its request channel and the shared slots.
pub struct SessionHandle {
    pub requests: Sender<Request>,
    pub shared: Arc<Shared>,
    pub thread: Option<std::thread::JoinHandle<()>>,
}

impl SessionHandle {
    /// Asks the session and waits for its answer (a stretch is short, so
    /// a few seconds without one means the simulation thread is gone).
    pub fn ask(&self, make: impl FnOnce(Reply) -> Request) -> Result<Value, ApiError> {
        let (tx, rx) = mpsc::channel();
        self.requests
            .send(make(tx))
            .map_err(|_| ApiError::new(503, "the simulation has stopped"))?;
        rx.recv_timeout(Duration::from_secs(10))
            .map_err(|_| ApiError::new(503, "the simulation did not answer"))?
    }

    /// Stops the session thread and waits for it.
    pub fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Grows the model, builds the engine and starts the session thread,
/// paused at cycle 0 if `paused`, else running.
pub fn spawn(cfg: SessionConfig, paused: bool) -> Result<SessionHandle, ApiError> {
    let session = Session::new(cfg, !paused)?;
    let shared = Arc::new(Shared::new());
    // The state (with the areas' names) is there before the first client.
    *shared.state.lock().unwrap() = session.state_value();
    let (tx, rx) = mpsc::channel();
    let sh = shared.clone();
    let thread = std::thread::Builder::new()
        .name("nsp-live-sim".into())
        .spawn(move || session.run(rx, sh))
        .map_err(|e| ApiError::new(500, format!("cannot start the simulation thread: {e}")))?;
    Ok(SessionHandle {
        requests: tx,
        shared,
        thread: Some(thread),
    })
}

/// The simulation and everything the controls change.
struct Session {
    model: Model,
    net: Network,
    backend: Backend,
    sim: Simulation,
    engine_name: String,
    out: PathBuf,
    running: bool,
    /// Cycles still to run of a `step`.
    steps_left: u64,
    watcher: Watcher,
    /// The last fault of the engine (the run pauses on it).
    error: Option<String>,
    /// Cycles per second, measured over the last half second of running.
    cps: f64,
    cps_mark: (Instant, u64),
    seq: u64,
}

fn bad(message: impl Into<String>) -> ApiError {
    ApiError::new(400, message)
}

fn engine_fault(e: EngineError) -> ApiError {
    ApiError::new(500, e.to_string())
}

/// A network grown from `model`, and an engine of it.
fn build(model: &Model, backend: Backend) -> Result<(Network, Simulation, String), ApiError> {
    crate::resources::check_fits(model, None).map_err(|e| bad(e.to_string()))?;
    let net = growth::grow(model).map_err(|e| bad(e.to_string()))?;
    let (engine, _note) = engine::select(backend, net.clone()).map_err(engine_fault)?;
    let name = format!("{} ({})", engine.kind(), engine.device_name());
    let sim = Simulation::new(model, engine);
    Ok((net, sim, name))
}

/// Whether two networks have the same areas and links (so one's state
/// runs on the other).
fn same_structure(a: &Network, b: &Network) -> bool {
    a.areas.len() == b.areas.len()
        && a.areas.iter().zip(&b.areas).all(|(x, y)| {
            (x.name.as_str(), x.width, x.height) == (y.name.as_str(), y.width, y.height)
        })
        && a.classes.len() == b.classes.len()
        && a.classes.iter().zip(&b.classes).all(|(x, y)| {
            x.name == y.name && x.csr.row_ptr == y.csr.row_ptr && x.csr.col_idx == y.csr.col_idx
        })
}

impl Session {
    fn new(cfg: SessionConfig, running: bool) -> Result<Session, ApiError> {
        let (net, sim, engine_name) = build(&cfg.model, cfg.backend)?;
        Ok(Session {
            model: cfg.model,
            net,
            backend: cfg.backend,
            sim,
            engine_name,
            out: cfg.out,
            running,
            steps_left: 0,
            watcher: Watcher::default(),
            error: None,
            cps: 0.0,
            cps_mark: (Instant::now(), 0),
            seq: 0,
        })
    }

    /// The session thread: requests between stretches, a frame after each.
    fn run(mut self, rx: Receiver<Request>, shared: Arc<Shared>) {
        let mut last_frame = Instant::now() - FRAME_EVERY;
        let mut dirty = true;
        while !shared.stop.load(Ordering::SeqCst) {
            let busy = self.running || self.steps_left > 0;
            // Paused, wait for a request (bounded, to notice a stop).
            let first = if busy {
                rx.try_recv().ok()
            } else {
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(r) => Some(r),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            };
            for req in first.into_iter().chain(rx.try_iter()) {
                self.answer(req, &shared);
                dirty = true;
            }
            if self.running || self.steps_left > 0 {
                self.stretch();
                dirty = true;
            }
            self.measure();
            if shared.views_changed.swap(false, Ordering::SeqCst) {
                dirty = true;
            }
            if dirty && last_frame.elapsed() >= FRAME_EVERY {
                self.publish(&shared);
                last_frame = Instant::now();
                dirty = false;
            } else if dirty && !(self.running || self.steps_left > 0) {
                // Paused: wait out the frame interval so the last state is shown.
                std::thread::sleep(FRAME_EVERY.saturating_sub(last_frame.elapsed()));
            }
        }
    }

    /// Runs cycles for up to [`STRETCH`] (or the rest of a step).
    fn stretch(&mut self) {
        let start = self.sim.cycle;
        let end = if self.steps_left > 0 {
            start + self.steps_left
        } else {
            start.saturating_add(1 << 40)
        };
        let deadline = Instant::now() + STRETCH;
        let r = self
            .sim
            .run_until(end, &mut [&mut self.watcher], |_| Instant::now() < deadline);
        let ran = self.sim.cycle - start;
        if self.steps_left > 0 {
            self.steps_left -= ran.min(self.steps_left);
        }
        if let Err(e) = r {
            self.error = Some(format!("after cycle {}: {e}", self.sim.cycle));
            self.running = false;
            self.steps_left = 0;
        }
    }

    fn measure(&mut self) {
        let (t0, c0) = self.cps_mark;
        let dt = t0.elapsed().as_secs_f64();
        if !(self.running || self.steps_left > 0) {
            self.cps = 0.0;
            self.cps_mark = (Instant::now(), self.sim.cycle);
        } else if dt >= 0.5 {
            self.cps = (self.sim.cycle - c0) as f64 / dt;
            self.cps_mark = (Instant::now(), self.sim.cycle);
        }
    }

    fn state_value(&self) -> Value {
        let switches = self.sim.engine.parameters();
        let clamped = |a: usize| {
            let mut n: Vec<usize> = self
                .sim
                .clamps
                .iter()
                .filter(|c| c.area == a)
                .flat_map(|c| c.nodes.iter().copied())
                .collect();
            n.sort_unstable();
            n.dedup();
            n.len()
        };
        let areas: Vec<Value> = self
            .net
            .areas
            .iter()
            .enumerate()
            .map(|(i, a)| {
                json!({"name": a.name, "shape": [a.height, a.width],
                       "kind": format!("{:?}", a.kind).to_lowercase(), "clamped": clamped(i),
                       "cycling": switches.areas.get(i).is_some_and(|p| p.updating)})
            })
            .collect();
        let classes: Vec<Value> = self
            .net
            .classes
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let on = switches.classes.get(k).is_some_and(|p| p.learning);
                json!({"name": c.name, "learns": c.learn.is_some(),
                       "learning": c.learn.is_some() && on, "synapses": c.csr.nnz()})
            })
            .collect();
        json!({
            "cycle": self.sim.cycle,
            "running": self.running || self.steps_left > 0,
            "cycles_per_second": self.cps,
            "steps_left": self.steps_left,
            "seed": self.model.seed,
            "model": self.model.name,
            "engine": self.engine_name,
            "stages": Stage::names(),
            "areas": areas,
            "classes": classes,
            "error": self.error,
        })
    }

    fn world_value(&self) -> Value {
        let s = self.sim.world.scene();
        let objects: Vec<Value> = s
            .objects
            .iter()
            .map(|o| {
                json!({"shape": format!("{:?}", o.shape).to_lowercase(),
                       "center": o.center, "radius": o.radius, "size": o.size})
            })
            .collect();
        let angles = self.sim.world.arm().map(|a| a.angles().to_vec());
        json!({"bounds": s.bounds, "arm": s.arm_segments, "arm_width": s.arm_width,
               "objects": objects, "view": s.view, "angles": angles})
    }

    fn publish(&mut self, shared: &Shared) {
        *shared.state.lock().unwrap() = self.state_value();
        let shown = shared.shown();
        let values = match self.sim.engine.read_stages(&shown) {
            Ok(v) => v,
            Err(e) => {
                self.error = Some(e.to_string());
                return;
            }
        };
        self.seq += 1;
        let areas = shown
            .iter()
            .zip(values)
            .map(|(&(a, s), v)| {
                let an = &self.net.areas[a];
                (an.name.clone(), [an.height, an.width], s, v)
            })
            .collect();
        let frame = Frame {
            seq: self.seq,
            cycle: self.sim.cycle,
            running: self.running || self.steps_left > 0,
            cycles_per_second: self.cps,
            world: self.world_value(),
            areas,
        };
        *shared.latest.lock().unwrap() = Some(Arc::new(frame));
        shared.fresh.notify_all();
    }

    fn answer(&mut self, req: Request, shared: &Shared) {
        match req {
            Request::Control(c, reply) => {
                let r = self.control(c);
                // A script reading the state after an answer sees its effect.
                *shared.state.lock().unwrap() = self.state_value();
                let _ = reply.send(r);
            }
            Request::Stage { area, stage, reply } => {
                let _ = reply.send(self.stage(&area, &stage));
            }
            Request::History { area, x, y, reply } => {
                let _ = reply.send(self.history(&area, x, y));
            }
        }
    }

    fn area(&self, name: &str) -> Result<usize, ApiError> {
        self.net.area_index(name).ok_or_else(|| {
            let names: Vec<_> = self.net.areas.iter().map(|a| a.name.as_str()).collect();
            bad(format!(
                "no area named \"{name}\" (areas: {})",
                names.join(", ")
            ))
        })
    }

    fn stage(&mut self, area: &str, stage: &str) -> Result<Value, ApiError> {
        let a = self.area(area)?;
        let s: Stage = stage.parse().map_err(bad)?;
        let values = self.sim.engine.read_stage(a, s).map_err(engine_fault)?;
        let an = &self.net.areas[a];
        Ok(
            json!({"area": area, "stage": s.name(), "cycle": self.sim.cycle,
                  "shape": [an.height, an.width], "values": values}),
        )
    }

    /// A node's history; the first ask starts watching it.
    fn history(&mut self, area: &str, x: i64, y: i64) -> Result<Value, ApiError> {
        let a = self.area(area)?;
        let an = &self.net.areas[a];
        if x < 0 || y < 0 || x as usize >= an.width || y as usize >= an.height {
            return Err(bad(format!(
                "node ({x}, {y}) is outside area {area} ({} x {})",
                an.width, an.height
            )));
        }
        let node = y as usize * an.width + x as usize;
        let ws = &mut self.watcher.watches;
        if !ws.iter().any(|w| w.area == a && w.node == node) {
            if ws.len() == MAX_WATCHES {
                ws.remove(0);
            }
            ws.push(Watch {
                area: a,
                node,
                ring: VecDeque::new(),
            });
        }
        let w = ws.iter().find(|w| w.area == a && w.node == node).unwrap();
        let cycles: Vec<u64> = w.ring.iter().map(|(t, _)| *t).collect();
        let mut stages = serde_json::Map::new();
        for (k, s) in Stage::ALL.iter().enumerate() {
            let v: Vec<f32> = w.ring.iter().map(|(_, v)| v[k]).collect();
            stages.insert(s.name().into(), json!(v));
        }
        Ok(json!({"area": area, "x": x, "y": y, "cycles": cycles, "stages": stages}))
    }

    fn control(&mut self, c: Control) -> Result<Value, ApiError> {
        match c {
            Control::Pause => {
                self.running = false;
                self.steps_left = 0;
            }
            Control::Resume => {
                self.running = true;
                self.error = None;
            }
            Control::Step { cycles } => {
                if cycles > 1_000_000_000 {
                    return Err(bad("step: at most 1e9 cycles at a time"));
                }
                self.running = false;
                self.steps_left = cycles;
            }
            Control::Clamp { area, rect, value } => {
                let a = self.area(&area)?;
                let an = &self.net.areas[a];
                let nodes = rect_nodes(rect, an.width, an.height);
                if nodes.is_empty() {
                    return Err(bad(format!("clamp: rect {rect:?} holds no node of {area}")));
                }
                let n = nodes.len();
                let clamp =
                    Clamp::new(&self.net, &area, nodes, value).map_err(|e| bad(e.to_string()))?;
                self.sim.clamps.push(clamp);
                return Ok(json!({"ok": true, "clamped": n}));
            }
            Control::Release { area, rect } => {
                let a = self.area(&area)?;
                match rect {
                    None => self.sim.clamps.retain(|c| c.area != a),
                    Some(r) => {
                        let an = &self.net.areas[a];
                        let free = rect_nodes(r, an.width, an.height);
                        for c in self.sim.clamps.iter_mut().filter(|c| c.area == a) {
                            c.nodes.retain(|n| !free.contains(n));
                        }
                        self.sim.clamps.retain(|c| !c.nodes.is_empty());
                    }
                }
            }
            Control::Learning { class, on } => self.learning(&class, on)?,
            Control::Cycling { area, on } => self.cycling(&area, on)?,
            Control::Set { path, value } => {
                let model = self
                    .model
                    .with_path(&path, value)
                    .map_err(|e| bad(e.to_string()))?;
                self.rebuild(model)?;
                let now = self.model.get_path(&path).map_err(|e| bad(e.to_string()))?;
                return Ok(json!({"ok": true, "path": path, "value": now}));
            }
            Control::Checkpoint => return self.checkpoint(),
            Control::Restart { seed } => {
                let mut model = self.model.clone();
                model.seed = seed.unwrap_or(model.seed.wrapping_add(1));
                let switches = Switches::of(&self.sim.engine.parameters());
                let (net, mut sim, name) = build(&model, self.backend)?;
                apply_switches(&mut sim, &switches).map_err(engine_fault)?;
                self.model = model;
                self.net = net;
                self.sim = sim;
                self.engine_name = name;
                // The model keeps every change made, the switches stay.
                self.watcher.watches.clear();
                self.sim.clamps.clear();
                self.steps_left = 0;
                self.error = None;
            }
            Control::Export => {
                return Ok(json!({"ok": true, "model": self.model_as_running().to_value()}))
            }
        }
        Ok(json!({"ok": true, "cycle": self.sim.cycle}))
    }

    /// Learning of a class off or back on: the run-time switch of
    /// equations.md section 8 (its weights hold while it is off).
    fn learning(&mut self, class: &str, on: bool) -> Result<(), ApiError> {
        let Some(k) = self.net.classes.iter().position(|c| c.name == class) else {
            let names: Vec<_> = self.net.classes.iter().map(|c| c.name.as_str()).collect();
            return Err(bad(format!(
                "no link class named \"{class}\" (classes: {})",
                names.join(", ")
            )));
        };
        if on && self.net.classes[k].learn.is_none() {
            return Err(bad(format!(
                "class {class} has no learning rule to turn on"
            )));
        }
        self.sim.set_learning(k, on).map_err(engine_fault)
    }

    /// Cycling (the sa-cycle's node updates) of an area off or back on:
    /// the `updating` switch; off, its nodes keep their stages and its
    /// output still feeds its links.
    fn cycling(&mut self, area: &str, on: bool) -> Result<(), ApiError> {
        let a = self.area(area)?;
        self.sim.set_updating(a, on).map_err(engine_fault)
    }

    /// The model with the switches written into it (a class that does not
    /// learn has no rule, an area that does not cycle never fires): what
    /// runs now, as a model file.
    fn model_as_running(&self) -> Model {
        let p = self.sim.engine.parameters();
        let mut model = self.model.clone();
        for (c, cp) in self.net.classes.iter().zip(&p.classes) {
            if !cp.learning {
                model.links[c.link].classes[c.class].learn = None;
            }
        }
        for (a, ap) in model.areas.iter_mut().zip(&p.areas) {
            if !ap.updating {
                a.schedule = Schedule::new(NEVER, 1, None);
            }
        }
        model
    }

    /// Carries on with an edited model from the current state: the model
    /// is grown again (same seed, so the same links when only parameters
    /// changed), an engine built of it and given the current state.
    fn rebuild(&mut self, model: Model) -> Result<(), ApiError> {
        crate::resources::check_fits(&model, None).map_err(|e| bad(e.to_string()))?;
        let net = growth::grow(&model).map_err(|e| bad(e.to_string()))?;
        if !same_structure(&net, &self.net) {
            return Err(bad(
                "this change grows other links or areas; use restart to run it from cycle 0",
            ));
        }
        let state = self.sim.engine.state().map_err(engine_fault)?;
        let switches = Switches::of(&self.sim.engine.parameters());
        let (mut engine, _) = engine::select(self.backend, net.clone()).map_err(engine_fault)?;
        engine.set_state(&state).map_err(engine_fault)?;
        let mut world = World::new(&model);
        world.try_set_state(&self.sim.world.state()).map_err(|e| {
            bad(format!(
                "this change does not fit the world's state: {}",
                e.0
            ))
        })?;
        self.engine_name = format!("{} ({})", engine.kind(), engine.device_name());
        self.sim.engine = engine;
        apply_switches(&mut self.sim, &switches).map_err(engine_fault)?;
        self.sim.world = world;
        self.model = model;
        self.net = net;
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<Value, ApiError> {
        let state = self.sim.engine.state().map_err(engine_fault)?;
        let cycle = self.sim.cycle;
        let parent = self.out.join("checkpoints");
        let switches = Switches::of(&self.sim.engine.parameters());
        let dir = checkpoint::write_switched(
            &parent,
            &self.model,
            &self.net,
            (cycle, cycle.max(self.model.cycles)),
            &state,
            &self.sim.world.state(),
            &switches,
        )
        .map_err(|e| ApiError::new(409, e.to_string()))?;
        Ok(json!({"ok": true, "cycle": cycle, "path": dir.display().to_string()}))
    }
}

/// Sets the `updating` and `learning` switches of `sim`'s engine to
/// `switches` (the scales are left as the engine has them), in one
/// parameter change.
fn apply_switches(sim: &mut Simulation, switches: &Switches) -> Result<(), EngineError> {
    let mut p = sim.engine.parameters();
    for (a, &on) in p.areas.iter_mut().zip(&switches.updating) {
        a.updating = on;
    }
    for (c, &on) in p.classes.iter_mut().zip(&switches.learning) {
        c.learning = on;
    }
    sim.engine.set_parameters(&p)
}
