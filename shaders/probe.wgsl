//! import common.wgsl
// The device's copy bandwidth (nsp bench's roofline on a hardware GPU):
// one 16-byte word a thread from `src` to `dst`, as a memory-bound kernel
// at its best reads and writes.

@group(0) @binding(0) var<storage, read> src: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read_write> dst: array<vec4<u32>>;

@compute @workgroup_size(64)
fn copy_probe(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = flat_index(wg, nwg, lid);
    if (i < arrayLength(&dst)) {
        dst[i] = src[i];
    }
}
