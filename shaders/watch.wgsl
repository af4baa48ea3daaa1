//! import common.wgsl area_state.wgsl extras.wgsl
// The watch of a source area read by a sleeping area (equations.md
// section 12, extras::watch), after this cycle's snapshot: a node that
// moved by more than watch_eps from rho_j takes its output as the new
// rho_j and records the cycle (moved = 1 + t). One thread a node of one
// row chunk of the watched area.

@compute @workgroup_size(64)
fn watch(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    ap = area_records[0];
    let i = flat_index(wg, nwg, lid);
    if (i >= ap.rows) {
        return;
    }
    let g = ap.node_offset + i;
    let o = snapshot[g];
    let rho_at = xtable[4] + g;
    if (abs(o - xfloat[rho_at]) > area_x(ap.area_index).watch_eps) {
        xfloat[rho_at] = o;
        xsleep[total_nodes_x() + g] = cyc.cycle_lo + 1u;
    }
}
