//! `nsp run --weights-every N`: the weights of the classes that learn,
//! saved on a schedule so that `nsp render weights --animate` can show
//! learning over time (thesis 3.2: "animation of these maps ... can
//! demonstrate the evolution of learning over time").
//!
//! After every N-th cycle (when `N` divides the cycles run since cycle 0,
//! as for checkpoints) the saver writes `DIR/links/cycle_C/LINK.CLASS.npz`,
//! `C` being the cycle the state is before, one SciPy CSR file per class
//! that learns (a class that does not learn keeps its `links/initial`
//! weights). Compact: only those classes, deflated. Whole: the folder is
//! written as `links/.cycle_C.tmp/` and renamed into place, and the
//! manifest lists only the cycles whose folder is complete.

use super::RunError;
use crate::network::{ClassNet, Network};
use crate::simulation::{Observer, Simulation};
use std::cell::RefCell;
use std::path::PathBuf;

/// The classes that learn, in the network's order.
pub fn learning_classes(net: &Network) -> impl Iterator<Item = &ClassNet> {
    net.classes.iter().filter(|c| c.learn.is_some())
}

/// The observer that saves them.
pub struct Saver<'a> {
    /// `DIR/links`.
    pub links: PathBuf,
    pub net: &'a Network,
    pub every: u64,
    /// One past the run's last cycle (the width of the names).
    pub end: u64,
    /// The cycles saved so far, for the manifest.
    pub saved: &'a RefCell<Vec<u64>>,
}

impl Saver<'_> {
    fn write(&self, sim: &mut Simulation) -> Result<(), RunError> {
        let cycle = sim.cycle;
        let name = crate::record::manifest::WeightsOverTime::dir_name(cycle, self.end);
        let tmp = self.links.join(format!(".{name}.tmp"));
        let dir = self.links.join(&name);
        let io = |path: &std::path::Path| {
            let path = path.to_path_buf();
            move |e: std::io::Error| RunError::Output(format!("{}: {e}", path.display()))
        };
        if tmp.exists() {
            // Only this run writes here (it holds the lock): a leftover of
            // its own failed attempt.
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
        // Rewired classes (plasticity) are written with their links now.
        let now = sim.network_now(self.net).into_owned();
        for (k, class) in now.classes.iter().enumerate() {
            if class.learn.is_none() {
                continue;
            }
            let w = sim.engine.read_weights(k)?;
            crate::record::npz::write_csr_npz(
                &tmp.join(format!("{}.npz", class.name)),
                class.csr.rows,
                class.csr.cols,
                &class.csr.row_ptr,
                &class.csr.col_idx,
                &w,
            )
            .map_err(|e| RunError::Output(e.to_string()))?;
        }
        std::fs::rename(&tmp, &dir).map_err(io(&dir))?;
        self.saved.borrow_mut().push(cycle);
        Ok(())
    }
}

impl Observer for Saver<'_> {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        (t + 1).is_multiple_of(self.every)
    }
    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        self.write(sim)
    }
}
