//! import common.wgsl snapshot.wgsl
// The area kernels' bindings (area.wgsl, the extras kernels): the state of
// every node (group 0, the snapshot besides), the chunk's record array
// (one per instance) and the cycle record (group 2), and `ap`, the running
// instance's record.

@group(0) @binding(1) var<storage, read> class_table: array<ClassEntry>;
@group(0) @binding(2) var<storage, read_write> sums: array<f32>;
@group(0) @binding(3) var<storage, read_write> activation: array<f32>;
@group(0) @binding(4) var<storage, read_write> output: array<f32>;
@group(0) @binding(5) var<storage, read_write> depression: array<f32>;
@group(0) @binding(6) var<storage, read_write> average: array<f32>;
@group(0) @binding(7) var<storage, read_write> refractory: array<u32>;
@group(2) @binding(0) var<storage, read> area_records: array<AreaParams>;
@group(2) @binding(1) var<storage, read> cyc: CycleParams;
// The running instance's record (batches: one per instance).
var<private> ap: AreaParams;
