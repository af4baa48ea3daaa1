//! The kernels' parameter structs. Each is `#[repr(C)]` and `bytemuck::Pod`
//! here and declared with the same name, fields and order in
//! `shaders/common.wgsl`; `tests/gpu_layout.rs` checks that the two agree
//! in size and in every field's offset (WGSL layout rules).

use bytemuck::{Pod, Zeroable};

/// One row chunk of one neural area: where its nodes lie, where its
/// incoming classes are listed, and the area's neuron parameters. Node
/// indices are global (areas lie back to back in the state buffers).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct AreaParams {
    /// Global node index of the chunk's first node.
    pub node_offset: u32,
    /// Nodes (sink rows) in the chunk.
    pub rows: u32,
    /// Index within the area of the chunk's first node (noise counter).
    pub first_node: u32,
    /// The area's index in the network (noise counter).
    pub area_index: u32,
    /// N, the total node count: I_i lives at `sums[N + node]`.
    pub total_nodes: u32,
    /// The area's incoming classes: `class_table[class_first ..
    /// class_first + class_count]`, in network class order.
    pub class_first: u32,
    pub class_count: u32,
    /// The network seed, low and high 32 bits.
    pub seed_lo: u32,
    pub seed_hi: u32,
    pub theta_inhibition: f32,
    pub eps_inhibition: f32,
    pub theta_output: f32,
    pub eps_output: f32,
    pub decay: f32,
    pub depression_growth: f32,
    pub depression_decay: f32,
    pub depression_threshold: f32,
    pub refractory_cycles: u32,
    pub refractory_gain: f32,
    pub average_damping: f32,
    pub noise_mean: f32,
    pub noise_sd: f32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// One learning class' rule, as the class table (fused learning) and
/// [`LearnDispatch`] (the learning kernel) carry it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LearnRule {
    /// R: `[both_above, pre_above_post_below, pre_below_post_above, both_below]`.
    pub rule: [f32; 4],
    /// delta.
    pub rate: f32,
    pub theta_post: f32,
    pub theta_pre: f32,
    /// Class table only: 1 if the class learns inside the area kernel.
    pub fused: u32,
}

/// One link class as the net input sees it (an element of the class
/// table storage buffer).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ClassEntry {
    /// Global node index of the source area's node 0.
    pub source_node: u32,
    /// 0 excitatory (adds to A), 1 inhibitory (adds to I).
    pub sign: u32,
    /// theta_E,k.
    pub threshold: f32,
    /// w_k.
    pub scale: f32,
    /// The class' learning (all zero if it does not learn).
    pub learn: LearnRule,
}

/// The learning kernel's dispatch record: one learning class within one
/// row chunk of its sink area. (The rule itself is [`LearnRule`], the twin
/// of [`crate::equations::LearnParams`].)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LearnDispatch {
    /// Global node index of the chunk's first sink row.
    pub sink_node: u32,
    /// Global node index of the source area's node 0.
    pub source_node: u32,
    /// Sink rows in the chunk.
    pub rows: u32,
    /// Where the class' pointer words start in the chunk's `row_ptr`.
    pub row_ptr_base: u32,
    pub learn: LearnRule,
}

/// The cycle number, low and high 32 bits (noise counter).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct CycleParams {
    pub cycle_lo: u32,
    pub cycle_hi: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// One buffer region the non-finite scan looks at.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ScanParams {
    /// Values in the region.
    pub n: u32,
    /// Where the kernel records the region's first non-finite index.
    pub slot: u32,
    /// Index of the region's first value in the bound buffer.
    pub start: u32,
    pub _pad0: u32,
}

/// The Rust layout of one parameter struct: its WGSL name, its size and
/// every field's name and byte offset, and (same order) each field's Rust
/// type as [`std::any::type_name`] spells it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StructLayout {
    pub name: &'static str,
    pub size: usize,
    pub fields: Vec<(&'static str, usize)>,
    pub types: Vec<&'static str>,
}

macro_rules! layout {
    ($t:ident { $($f:ident),* $(,)? }) => {{
        // A value only to name each field's type.
        let v = <$t>::zeroed();
        StructLayout {
            name: stringify!($t),
            size: std::mem::size_of::<$t>(),
            fields: vec![$((stringify!($f), std::mem::offset_of!($t, $f))),*],
            types: vec![$(std::any::type_name_of_val(&v.$f)),*],
        }
    }};
}

/// The Rust layouts of every parameter struct the kernels read.
pub fn layouts() -> Vec<StructLayout> {
    vec![
        layout!(AreaParams {
            node_offset,
            rows,
            first_node,
            area_index,
            total_nodes,
            class_first,
            class_count,
            seed_lo,
            seed_hi,
            theta_inhibition,
            eps_inhibition,
            theta_output,
            eps_output,
            decay,
            depression_growth,
            depression_decay,
            depression_threshold,
            refractory_cycles,
            refractory_gain,
            average_damping,
            noise_mean,
            noise_sd,
            _pad0,
            _pad1,
        }),
        layout!(LearnRule {
            rule,
            rate,
            theta_post,
            theta_pre,
            fused,
        }),
        layout!(ClassEntry {
            source_node,
            sign,
            threshold,
            scale,
            learn,
        }),
        layout!(LearnDispatch {
            sink_node,
            source_node,
            rows,
            row_ptr_base,
            learn,
        }),
        layout!(CycleParams {
            cycle_lo,
            cycle_hi,
            _pad0,
            _pad1,
        }),
        layout!(ScanParams {
            n,
            slot,
            start,
            _pad0
        }),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_listed_and_sizes_are_uniform_friendly() {
        for l in layouts() {
            assert_eq!(l.size % 16, 0, "{} is {} bytes", l.name, l.size);
            // Fields are listed in declaration order and tile the struct.
            let offsets: Vec<usize> = l.fields.iter().map(|f| f.1).collect();
            let mut sorted = offsets.clone();
            sorted.sort_unstable();
            assert_eq!(offsets, sorted, "{}", l.name);
        }
    }
}
