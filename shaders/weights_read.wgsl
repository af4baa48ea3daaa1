// The area kernel for areas without fused learning: weights read-only
// (which lets a GPU use its read-only data path), nothing learned.

@group(1) @binding(2) var<storage, read> weights: array<f32>;

fn fused_learning(i: u32, post: f32) {}
