//! Growth (equations.md section 7): connectivity functions -> one CSR matrix
//! per link class, borders, initial weights, fan-in calibration.
//!
//! Random numbers: every sink row of gross-link `l` draws from its own
//! ChaCha8 stream (key = SplitMix64 of the model seed and `l`, stream = the
//! row index), so a link depends on the seed, its gross-link and its row
//! only: not on other gross-links and not on the thread count. Rows grow in
//! parallel. Within a row the candidates are visited in an order fixed by
//! the model, with non-decreasing source columns; a candidate draws one `u32` only when `0 < |p| < 1` (it grows
//! iff `u < |p| 2^32`), then one `u32` for a `uniform` initial weight
//! (`lo + (hi - lo) * (u >> 8) / 2^24`). p(d) is evaluated with
//! [`connectivity::exp_det`], not the platform's libm, so the network is
//! bit-identical on every machine.

pub mod border;
pub mod calibration;
pub mod connectivity;
pub mod estimate;
pub mod parameters;
pub mod plasticity;

pub use parameters::parameters_for;

use crate::csr::Csr;
use crate::model::{Area, Connectivity, GrossLink, GrowthMode, Model, Sign, WeightInit};
use crate::network::{ClassNet, Network};
use connectivity::{
    AxisTable, DiffOfGauss, Full, Gauss, OneToOne, Pattern, Rings, Segmented, Spatial, Stripes,
};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum GrowthError {
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// Most candidates one gross-link may examine (about an hour of growth).
pub const MAX_CANDIDATES: f64 = (1u64 << 40) as f64;
/// Most axis-table entries of one distance-based gross-link.
const MAX_AXIS_ENTRIES: f64 = (1u64 << 26) as f64;
/// Candidates per unit of parallel work, and units per wave (after each
/// wave the link counts are checked against the u32 limit).
const CHUNK_CANDIDATES: f64 = 32768.0;
const WAVE_CHUNKS: usize = 128;

/// Grows the network of a validated model from its seed.
pub fn grow(model: &Model) -> Result<Network, GrowthError> {
    let mut classes = Vec::new();
    for (li, link) in model.links.iter().enumerate() {
        let from = area_index(model, li, &link.from, "from")?;
        let to = area_index(model, li, &link.to, "to")?;
        let grown = grow_link(
            model,
            li,
            link,
            &model.areas[from],
            &model.areas[to],
            from == to,
        )?;
        for (ci, (class, csr)) in link.classes.iter().zip(grown).enumerate() {
            classes.push(ClassNet {
                name: format!("{}.{}", link.name, class.name),
                link: li,
                class: ci,
                from,
                to,
                sign: class.sign,
                threshold: class.threshold,
                priority: class.priority,
                scale: 0.0,
                learn: class.learn.clone(),
                learning: true,
                delay: class.delay,
                subnode: Network::subnode_of(model, li, ci),
                csr,
            });
        }
    }
    calibration::calibrate(model, &mut classes);
    Ok(Network {
        seed: model.seed,
        areas: Network::areas_of(model),
        classes,
    })
}

fn area_index(model: &Model, li: usize, name: &str, field: &str) -> Result<usize, GrowthError> {
    model.area_index(name).ok_or_else(|| GrowthError::Invalid {
        path: format!("links[{li}].{field}"),
        message: format!("no area named \"{name}\""),
    })
}

/// Where a candidate's link goes.
#[derive(Clone, Copy)]
enum Route {
    /// Sign-neutral functions: every link to class 0.
    Neutral,
    /// By the sign of p: the excitatory and inhibitory class, if any.
    Signed {
        exc: Option<usize>,
        inh: Option<usize>,
    },
}

/// What growth needs of a gross-link besides its pattern.
pub(crate) struct Plan {
    key: [u8; 32],
    mode: GrowthMode,
    route: Route,
    init: Vec<WeightInit>,
    /// A self gross-link without self links: skip column == row.
    no_self: bool,
}

/// The ChaCha8 key of a gross-link: SplitMix64 of the seed and link index.
fn link_key(seed: u64, link: usize) -> [u8; 32] {
    let mut s = splitmix(seed ^ 0x6e73_705f_6772_6f77) ^ (link as u64);
    let mut key = [0u8; 32];
    for part in key.chunks_mut(8) {
        s = splitmix(s);
        part.copy_from_slice(&s.to_le_bytes());
    }
    key
}

/// The ChaCha8 key of plasticity event `event` (the cycle it follows) of
/// gross-link `link`: its own stream family, distinct from the growth key
/// and from every other event's.
pub(crate) fn event_key(seed: u64, link: usize, event: u64) -> [u8; 32] {
    link_key(
        splitmix(seed ^ 0x706c_6173_7469_6363) ^ splitmix(event),
        link,
    )
}

/// Gross-link `li`'s pattern and plan under key `key`, handed to `user`.
pub(crate) fn with_link_pattern<U: PatternUse>(
    model: &Model,
    li: usize,
    key: [u8; 32],
    user: U,
) -> Result<U::Out, GrowthError> {
    let link = &model.links[li];
    let from = area_index(model, li, &link.from, "from")?;
    let to = area_index(model, li, &link.to, "to")?;
    let ends = (&model.areas[from], &model.areas[to], from == to);
    with_pattern(model, li, ends, key, user)
}

/// Grows gross-link `li` of a validated model alone, as [`grow`] does:
/// one CSR per class (the topology a plastic class starts from).
pub fn grow_gross_link(model: &Model, li: usize) -> Result<Vec<Csr>, GrowthError> {
    let key = link_key(model.seed, li);
    let link = &model.links[li];
    with_link_pattern(model, li, key, GrowAll { li, link })
}

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn invalid(li: usize, field: &str, message: String) -> GrowthError {
    GrowthError::Invalid {
        path: format!("links[{li}].{field}"),
        message,
    }
}

/// Something done with a gross-link's candidate pattern: growing all its
/// rows ([`GrowAll`]) or regrowing some rows at a plasticity event
/// ([`plasticity`]). One place builds the pattern, so both grow by the same
/// connectivity function.
pub(crate) trait PatternUse {
    type Out;
    fn using<P: Pattern>(self, plan: &Plan, pat: &P) -> Result<Self::Out, GrowthError>;
}

/// Initial growth: every row, one CSR per class.
struct GrowAll<'a> {
    li: usize,
    link: &'a GrossLink,
}

impl PatternUse for GrowAll<'_> {
    type Out = Vec<Csr>;
    fn using<P: Pattern>(self, plan: &Plan, pat: &P) -> Result<Vec<Csr>, GrowthError> {
        run(self.li, self.link, plan, pat)
    }
}

/// Grows one gross-link: one CSR per class, in class order.
fn grow_link(
    model: &Model,
    li: usize,
    link: &GrossLink,
    from: &Area,
    to: &Area,
    same: bool,
) -> Result<Vec<Csr>, GrowthError> {
    let key = link_key(model.seed, li);
    with_pattern(model, li, (from, to, same), key, GrowAll { li, link })
}

/// Builds gross-link `li`'s pattern and plan (random stream key `key`) and
/// hands them to `user`.
pub(crate) fn with_pattern<U: PatternUse>(
    model: &Model,
    li: usize,
    (from, to, same): (&Area, &Area, bool),
    key: [u8; 32],
    user: U,
) -> Result<U::Out, GrowthError> {
    let link = &model.links[li];
    let class_of = |s: Sign| link.classes.iter().position(|c| c.sign == s);
    let signed = Route::Signed {
        exc: class_of(Sign::Excitatory),
        inh: class_of(Sign::Inhibitory),
    };
    let plan = Plan {
        key,
        mode: link.growth,
        route: match link.connectivity {
            Connectivity::OneToOne { .. }
            | Connectivity::Full { .. }
            | Connectivity::Segmented { .. } => Route::Neutral,
            _ => signed,
        },
        init: link.classes.iter().map(|c| c.weight).collect(),
        no_self: same && !link.self_links,
    };
    let spatial = |sigmas: [Option<f64>; 2]| -> Result<(AxisTable, AxisTable, f64), GrowthError> {
        let range = connectivity::spatial_range(&link.connectivity).unwrap_or(0.0);
        let bx = AxisTable::size_bound(to.width(), range);
        let by = AxisTable::size_bound(to.height(), range);
        if bx + by > MAX_AXIS_ENTRIES || bx * by > MAX_CANDIDATES {
            return Err(invalid(
                li,
                "connectivity.range",
                format!(
                    "range {range} is too large for a {}x{} sink area: growth would examine about {:.3e} candidates (at most {MAX_CANDIDATES:.3e})",
                    to.width(),
                    to.height(),
                    bx * by
                ),
            ));
        }
        let x = AxisTable::new(to.width(), from.width(), range, link.border, sigmas);
        let y = AxisTable::new(to.height(), from.height(), range, link.border, sigmas);
        Ok((x, y, range))
    };
    let f = |v: f32| v as f64;
    match &link.connectivity {
        Connectivity::Gaussian { sigma, peak, .. }
        | Connectivity::InhibitoryGaussian { sigma, peak, .. } => {
            let (x, y, range) = spatial([Some(f(*sigma)), None])?;
            let amp = match link.connectivity {
                Connectivity::Gaussian { .. } => f(*peak),
                _ => -f(*peak),
            };
            user.using(&plan, &Spatial::new(Gauss { amp }, x, y, to, from, range))
        }
        Connectivity::LateralInhibition {
            sigma_e,
            sigma_i,
            peak,
            ..
        } => {
            let (x, y, range) = spatial([Some(f(*sigma_e)), Some(f(*sigma_i))])?;
            let q = (f(*sigma_e) / f(*sigma_i)).powi(2);
            let k = DiffOfGauss { peak: f(*peak), q };
            user.using(&plan, &Spatial::new(k, x, y, to, from, range))
        }
        Connectivity::LateralInhibitionRings {
            radii,
            probabilities,
            ..
        } => {
            let (x, y, range) = spatial([None, None])?;
            let k = Rings {
                outer2: radii.iter().map(|&r| (f(r) * range).powi(2)).collect(),
                probabilities: probabilities.iter().map(|&p| f(p)).collect(),
            };
            user.using(&plan, &Spatial::new(k, x, y, to, from, range))
        }
        Connectivity::OneToOne { probability } => {
            let p = OneToOne {
                rows: to.nodes(),
                cols: from.nodes(),
                p: f(*probability),
            };
            user.using(&plan, &p)
        }
        Connectivity::Full { probability } => {
            let p = Full {
                rows: to.nodes(),
                cols: from.nodes(),
                p: f(*probability),
            };
            user.using(&plan, &p)
        }
        Connectivity::Segmented { axis, probability } => {
            let p = f(*probability);
            if from.nodes() >= to.nodes() {
                let stripes = Stripes {
                    big_w: from.width(),
                    big_h: from.height(),
                    axis: *axis,
                    n: to.nodes(),
                };
                user.using(&plan, &Segmented::ToSmall { stripes, p })
            } else {
                let stripes = Stripes {
                    big_w: to.width(),
                    big_h: to.height(),
                    axis: *axis,
                    n: from.nodes(),
                };
                user.using(&plan, &Segmented::ToBig { stripes, p })
            }
        }
    }
}

/// Per-class output of a run of rows.
#[derive(Default)]
struct ClassBuf {
    cols: Vec<u32>,
    weights: Vec<f32>,
    /// End of each row in `cols`, relative to the buffer.
    ends: Vec<usize>,
}

/// Grows a pattern into one CSR per class of `link`.
fn run<P: Pattern>(
    li: usize,
    link: &GrossLink,
    plan: &Plan,
    pat: &P,
) -> Result<Vec<Csr>, GrowthError> {
    let rows = pat.rows();
    let total = pat.candidates();
    if total > MAX_CANDIDATES {
        return Err(invalid(
            li,
            "connectivity",
            format!(
                "growth would examine about {total:.3e} candidates (at most {MAX_CANDIDATES:.3e})"
            ),
        ));
    }
    let per_row = (total / rows.max(1) as f64).max(1.0);
    let chunk_rows = ((CHUNK_CANDIDATES / per_row) as usize).clamp(1, rows.max(1));
    let chunks = rows.div_ceil(chunk_rows);
    let n = link.classes.len();
    let mut out: Vec<ClassBuf> = (0..n).map(|_| ClassBuf::default()).collect();
    let mut row_ptr: Vec<Vec<u32>> = (0..n)
        .map(|_| {
            let mut v = Vec::with_capacity(rows + 1);
            v.push(0);
            v
        })
        .collect();
    let mut wave = 0;
    while wave < chunks {
        let end = (wave + WAVE_CHUNKS).min(chunks);
        let parts: Vec<Vec<ClassBuf>> = (wave..end)
            .into_par_iter()
            .map(|c| {
                grow_rows(
                    plan,
                    pat,
                    n,
                    c * chunk_rows..((c + 1) * chunk_rows).min(rows),
                )
            })
            .collect();
        for part in parts {
            for (k, buf) in part.into_iter().enumerate() {
                let base = out[k].cols.len();
                if base + buf.cols.len() > u32::MAX as usize {
                    return Err(invalid(
                        li,
                        &format!("classes[{k}]"),
                        format!(
                            "class \"{}\" would grow more than {} links, the most a class can index",
                            link.classes[k].name,
                            u32::MAX
                        ),
                    ));
                }
                row_ptr[k].extend(buf.ends.iter().map(|&e| (base + e) as u32));
                out[k].cols.extend_from_slice(&buf.cols);
                out[k].weights.extend_from_slice(&buf.weights);
            }
        }
        wave = end;
    }
    let cols = pat.cols();
    Ok(out
        .into_iter()
        .zip(row_ptr)
        .map(|(b, row_ptr)| Csr {
            rows,
            cols,
            row_ptr: row_ptr.into(),
            col_idx: b.cols.into(),
            weights: b.weights,
        })
        .collect())
}

/// Grows rows `rows` of a pattern, each from its own random stream.
fn grow_rows<P: Pattern>(
    plan: &Plan,
    pat: &P,
    n: usize,
    rows: std::ops::Range<usize>,
) -> Vec<ClassBuf> {
    let mut out: Vec<ClassBuf> = (0..n)
        .map(|_| ClassBuf {
            ends: Vec::with_capacity(rows.len()),
            ..ClassBuf::default()
        })
        .collect();
    for row in rows {
        let mut rng = row_rng(plan.key, row);
        row_candidates(plan, pat, row, &mut rng, |k, col, w| {
            let b = &mut out[k];
            b.cols.push(col);
            b.weights.push(w);
        });
        for b in out.iter_mut() {
            b.ends.push(b.cols.len());
        }
    }
    out
}

/// The random stream of sink row `row` under key `key`.
pub(crate) fn row_rng(key: [u8; 32], row: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(row as u64);
    rng
}

/// The links row `row` grows, drawn from `rng`: `emit(class, column,
/// weight)` for each candidate that grows, in the pattern's order. Every
/// candidate draws as growth does, whichever class it routes to.
pub(crate) fn row_candidates<P: Pattern>(
    plan: &Plan,
    pat: &P,
    row: usize,
    rng: &mut ChaCha8Rng,
    mut emit: impl FnMut(usize, u32, f32),
) {
    let skip = if plan.no_self { row as u32 } else { u32::MAX };
    pat.for_each(row, |col, p| {
        if col == skip {
            return;
        }
        let (k, a) = match plan.route {
            Route::Neutral if p > 0.0 => (0, p),
            Route::Signed { exc: Some(k), .. } if p > 0.0 => (k, p),
            Route::Signed { inh: Some(k), .. } if p < 0.0 => (k, -p),
            _ => return,
        };
        if plan.mode == GrowthMode::Probabilistic
            && a < 1.0
            && rng.next_u32() as f64 >= a * 4_294_967_296.0
        {
            return;
        }
        let w = match plan.init[k] {
            WeightInit::Constant(w) => w,
            WeightInit::Uniform([lo, hi]) => {
                let u = (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0);
                (lo + (hi - lo) * u).min(hi)
            }
        };
        let w = match plan.mode {
            GrowthMode::Probabilistic => w,
            GrowthMode::Weighted => (w as f64 * a) as f32,
        };
        emit(k, col, w);
    });
}
