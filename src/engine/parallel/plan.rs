//! The work plan of a cycle: the chunks of rows, the presynaptic buffers
//! and which of them a cycle needs, and the raw views handed to the threads.

use super::*;

/// Rows `rows` of area `area`: the unit of parallel work.
#[derive(Clone, Debug)]
pub(super) struct Chunk {
    pub(super) area: usize,
    pub(super) rows: std::ops::Range<usize>,
    /// Links of these rows over all classes into the area.
    pub(super) links: usize,
}

/// Raw views of one area's stages, handed to the threads. Chunks of the
/// same area own disjoint row ranges, so no element is written by two
/// threads or written by one while another reads it.
#[derive(Clone, Copy)]
pub(super) struct AreaPtrs {
    pub(super) net_input: *mut f32,
    pub(super) inhibition: *mut f32,
    pub(super) activation: *mut f32,
    pub(super) output: *mut f32,
    pub(super) depression: *mut f32,
    pub(super) average: *mut f32,
    pub(super) refractory: *mut u32,
    /// The asleep flags (section 12); null for an area without them.
    pub(super) asleep: *mut u64,
}

impl AreaPtrs {
    pub(super) const NULL: AreaPtrs = AreaPtrs {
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
pub(super) struct WeightPtr(pub(super) *mut f32);

// SAFETY: as for `AreaPtrs`.
unsafe impl Send for WeightPtr {}
unsafe impl Sync for WeightPtr {}

/// Which buffer a class reads its presynaptic values from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct PreKey {
    pub(super) from: usize,
    pub(super) threshold_bits: u32,
    /// The class' delay: row `delay` of the source's ring (section 11).
    pub(super) delay: u32,
}

/// Checks what the kernels rely on instead of bounds checks: every class'
/// shape matches its areas, row pointers are monotone and end at the link
/// count, and every column is a source node.
pub(super) fn check_network(net: &Network) -> Result<(), EngineError> {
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
pub(super) struct Tables {
    pub(super) classes_into: Vec<Vec<usize>>,
    pub(super) learn_into: Vec<Vec<usize>>,
    pub(super) pre_keys: Vec<PreKey>,
    pub(super) pre_t: Vec<Vec<f32>>,
    pub(super) class_pre: Vec<usize>,
    pub(super) snapshot: Vec<Vec<f32>>,
    pub(super) chunks: Vec<Chunk>,
}

impl Tables {
    pub(super) fn of(net: &Network, opts: &ParallelOptions) -> Tables {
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
            // Where `chunk_rows` is a whole number of slices (the default),
            // chunks end on the sliced copies' window boundaries, so the
            // sliced kernels take all their rows but the area's last few;
            // other splits (tests) cut slices, whose rows go to the scalar
            // loop.
            let align = if opts.chunk_rows.is_multiple_of(super::SLICE) {
                super::sliced::window(opts.chunk_rows)
            } else {
                1
            };
            let mut start = 0;
            while start < n {
                let mut end = start;
                let mut links = 0;
                while end < n
                    && (end == start
                        || end % align != 0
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
pub(super) fn learn_params_of(net: &Network) -> Vec<Option<LearnParams>> {
    net.classes
        .iter()
        .map(|c| c.learn.as_ref().map(LearnParams::from))
        .collect()
}

pub(super) fn all_finite(w: &[f32]) -> bool {
    w.par_chunks(1 << 16)
        .all(|c| c.iter().all(|x| x.is_finite()))
}

impl ParallelEngine {
    /// Decides what cycle `t` runs and prepares the presynaptic buffers.
    pub(super) fn prepare(&mut self, t: u64) -> usize {
        // The rings take the start-of-phase outputs; sleeping areas'
        // sources are watched (sections 11, 12).
        for (a, st) in self.areas.iter_mut().enumerate() {
            crate::engine::extras::rotate(&mut self.rings[a], &st.output);
            if let Some(eps) = self.watch[a] {
                crate::engine::extras::watch(eps, &st.output, &mut st.rho, &mut st.moved, t);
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
        for (p, sl) in self.sliced_w.iter_mut().zip(self.sliced.iter_mut()) {
            *p = WeightPtr(
                sl.as_mut()
                    .map_or(std::ptr::null_mut(), |s| s.weights_ptr()),
            );
        }
        self.keep_t_for_learning();
        work
    }

    /// Which learning classes read back the `t_j` their input kernel
    /// gathered this cycle instead of gathering their presynaptic outputs
    /// again ([`super::sliced::Sliced::kept`]): those that learn in their
    /// sliced copy this cycle, whose input pass runs this cycle, and whose
    /// `t_j` equal the outputs learning reads: threshold 0 and no output
    /// below 0 (then `t = o - 0 = o` above 0, and a `+0` for a `-0` gives
    /// the same update; a NaN output fails the test). Both are the
    /// start-of-phase outputs (or the same ring row).
    fn keep_t_for_learning(&mut self) {
        let mut nonnegative: Vec<Option<bool>> = vec![None; self.pre_keys.len()];
        for (k, c) in self.net.classes.iter().enumerate() {
            let p = self.class_pre[k];
            let key = self.pre_keys[p];
            let sl = self.sliced[k].as_mut().filter(|s| !s.kept.is_empty());
            let mut keep = self.learn_fires[k]
                && self.area_fires[c.to]
                && f32::from_bits(key.threshold_bits) == 0.0
                && sl.is_some();
            if keep {
                let o = if key.delay == 0 {
                    &self.areas[key.from].output
                } else {
                    &self.rings[key.from][key.delay as usize]
                };
                keep = *nonnegative[p].get_or_insert_with(|| all_nonnegative(o));
            }
            self.sliced_kept[k] = WeightPtr(match sl {
                Some(s) if keep => s.kept.as_mut_ptr(),
                _ => std::ptr::null_mut(),
            });
        }
    }
}

/// Whether no value of `v` is below 0 or NaN, without a branch per value
/// (so that it vectorises).
fn all_nonnegative(v: &[f32]) -> bool {
    v.chunks(1024)
        .all(|c| c.iter().fold(true, |ok, &x| ok & (x >= 0.0)))
}
