//! Which vector kernel [`Kernel::Auto`] runs: measured on the network
//! when the first engine for it is built, instead of read off the
//! feature flags.
//!
//! Why: a wider instruction set is not always faster (gathers, 512-bit
//! units and their clocks differ from core to core: on Zen 4 the gather
//! instruction is slower than 16 scalar loads), and every kernel
//! computes the same bits, so the engine may take whichever is fastest
//! here. The vector kernels ([`Kernel::VECTOR`]: AVX-512 and AVX2, each
//! with the gather instruction or scalar loads) read the same link
//! layouts, so the choice is made on a scratch engine built once with the
//! network: a few cycles with each kernel, alternating, the fastest block
//! of each counting (the whole cycle, input, node update and learning, in
//! this network's mix).
//! A micro-benchmark of the input kernel alone was tried first and found
//! the two tied on a Zen 4 core where whole darwin3 cycles are 30 %
//! faster with AVX-512. The result is kept per network shape and options
//! for the process, so a sweep's instances measure once. Networks above
//! [`MAX_LINKS`] links are not measured (memory).

use super::{Engine, EngineError, Kernel, ParallelEngine, ParallelOptions};
use crate::network::Network;
use std::sync::Mutex;
use std::time::Instant;

/// Blocks each kernel is timed.
const REPEATS: usize = 3;
/// Cycles in a block.
const BLOCK: u64 = 2;
/// Networks with more links than this take the widest kernel unmeasured:
/// the scratch engine would hold a second copy of every weight while the
/// real engine is built (on sheet1024, 45 million links, some 700 MB more
/// at the peak than `nsp inspect` estimates).
const MAX_LINKS: usize = 1 << 24;
/// How much faster than the widest kernel another must be to be taken:
/// below this the measurement cannot tell them apart.
const MARGIN: f64 = 0.05;

/// What the measurement found.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The kernel [`Kernel::Auto`] resolves to for this network.
    pub chosen: Kernel,
    /// Per kernel timed (widest first) its fastest block in seconds a
    /// cycle; empty where there was nothing to choose between or the
    /// network was too large to measure on a scratch copy.
    pub s_per_cycle: Vec<(Kernel, f64)>,
}

/// Networks measured in this process: (areas, classes, nodes, links) and
/// the engine's options (the layout changes what is timed).
type Shape = (usize, usize, usize, usize, ParallelOptions);
static MEASURED: Mutex<Vec<(Shape, Calibration)>> = Mutex::new(Vec::new());

/// The kernel to take given each candidate's time (widest first, as
/// [`Kernel::VECTOR`]): the first, unless another is faster by more than
/// 5 % (`MARGIN`); then the fastest.
pub fn choose(times: &[(Kernel, f64)]) -> Kernel {
    let Some(&(widest, t0)) = times.first() else {
        return Kernel::Scalar;
    };
    let (fastest, t) = times
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((widest, t0));
    if t < t0 * (1.0 - MARGIN) {
        fastest
    } else {
        widest
    }
}

/// The kernel an engine with `opts.kernel == Auto` runs `net` with.
pub(super) fn calibrate(net: &Network, opts: &ParallelOptions) -> Result<Calibration, EngineError> {
    let widest = Kernel::Auto.resolve();
    let kernels: Vec<Kernel> = Kernel::VECTOR
        .into_iter()
        .filter(|k| k.available())
        .collect();
    if kernels.len() < 2 || net.synapses() > MAX_LINKS {
        return Ok(Calibration {
            chosen: widest,
            s_per_cycle: Vec::new(),
        });
    }
    let shape = (
        net.areas.len(),
        net.classes.len(),
        net.nodes(),
        net.synapses(),
        *opts,
    );
    let known =
        |m: &Vec<(Shape, Calibration)>| m.iter().find(|(s, _)| *s == shape).map(|(_, c)| c.clone());
    if let Some(c) = MEASURED.lock().ok().and_then(|m| known(&m)) {
        return Ok(c);
    }
    let mut scratch = ParallelEngine::build(net.clone(), *opts, widest)?;
    // Untimed: the first cycles fault the state's pages in.
    scratch.run(0, BLOCK)?;
    let mut best = vec![f64::INFINITY; kernels.len()];
    let mut t = BLOCK;
    for _ in 0..REPEATS {
        for (b, &k) in best.iter_mut().zip(&kernels) {
            scratch.kernel = k;
            let start = Instant::now();
            scratch.run(t, t + BLOCK)?;
            *b = b.min(start.elapsed().as_secs_f64() / BLOCK as f64);
            t += BLOCK;
        }
    }
    let s_per_cycle: Vec<(Kernel, f64)> = kernels.into_iter().zip(best).collect();
    let c = Calibration {
        chosen: choose(&s_per_cycle),
        s_per_cycle,
    };
    if let Ok(mut m) = MEASURED.lock() {
        m.push((shape, c.clone()));
    }
    Ok(c)
}
