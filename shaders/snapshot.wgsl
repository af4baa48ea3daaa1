// The start-of-phase snapshot of every output (group 0, binding 0 of the
// area and learning kernels): what the net input and learning read as o_j.

@group(0) @binding(0) var<storage, read> snapshot: array<f32>;
