//! import common.wgsl
// The non-finite guard: the lowest index of a NaN or infinity in one
// region (`n` values from `start`: a float stage or a weight chunk), by atomicMin into its
// slot (0xffffffff: none). The test is on the bits (exponent all ones), so
// no float comparison that a compiler may assume finite is involved.

@group(0) @binding(0) var<storage, read> data: array<u32>;
@group(0) @binding(1) var<storage, read_write> found: array<atomic<u32>>;
@group(1) @binding(0) var<storage, read> sp: ScanParams;

@compute @workgroup_size(64)
fn find_non_finite(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = flat_index(wg, nwg, lid);
    if (i >= sp.n) {
        return;
    }
    if ((data[sp.start + i] & 0x7f800000u) == 0x7f800000u) {
        atomicMin(&found[sp.slot], i);
    }
}
