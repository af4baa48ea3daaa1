//! Every WGSL kernel parses and validates with naga, and every Rust twin of
//! a WGSL parameter struct has the WGSL struct's size and field offsets.
//! Needs no adapter.

use nsp::engine::gpu::{params, shader_sources};

fn parse(name: &str, src: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(src)))
}

#[test]
fn every_shader_parses_and_validates() {
    let sources = shader_sources();
    let names: Vec<&str> = sources.iter().map(|s| s.0).collect();
    assert_eq!(names, ["area", "area_learning", "learn", "scan", "probe"]);
    for (name, src) in &sources {
        let module = parse(name, src);
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        v.validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(src)));
        let entry: Vec<_> = module
            .entry_points
            .iter()
            .map(|e| (e.name.as_str(), e.stage))
            .collect();
        // Named as its CPU twin (engine::gpu::shaders::KERNELS).
        let twin = nsp::engine::gpu::shaders::kernel(name)
            .expect("listed")
            .entry;
        assert_eq!(entry, vec![(twin, naga::ShaderStage::Compute)], "{name}");
        assert_eq!(
            module.entry_points[0].workgroup_size,
            [nsp::engine::gpu::WORKGROUP, 1, 1],
            "{name}: workgroup size"
        );
    }
}

#[test]
fn param_structs_match_the_wgsl_layout() {
    let sources = shader_sources();
    for rust in params::layouts() {
        let mut seen = 0;
        for (name, src) in &sources {
            let module = parse(name, src);
            let mut layouter = naga::proc::Layouter::default();
            layouter.update(module.to_ctx()).expect("layout");
            let Some((handle, ty)) = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some(rust.name))
            else {
                continue;
            };
            seen += 1;
            let naga::TypeInner::Struct { members, span } = &ty.inner else {
                panic!("{name}: {} is not a struct", rust.name);
            };
            assert_eq!(*span as usize, rust.size, "{name}: size of {}", rust.name);
            assert_eq!(
                layouter[handle].size as usize, rust.size,
                "{name}: layouter size of {}",
                rust.name
            );
            let align = layouter[handle].alignment.round_up(1) as usize;
            assert_eq!(
                rust.size % align,
                0,
                "{name}: {} size vs alignment {align}",
                rust.name
            );
            let wgsl: Vec<(String, usize)> = members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                .collect();
            let rust_fields: Vec<(String, usize)> = rust
                .fields
                .iter()
                .map(|(n, o)| (n.to_string(), *o))
                .collect();
            assert_eq!(wgsl, rust_fields, "{name}: fields of {}", rust.name);
        }
        assert_eq!(
            seen,
            sources.len(),
            "{} is declared in every kernel",
            rust.name
        );
    }
}

#[test]
fn rust_sizes_are_what_the_buffers_assume() {
    assert_eq!(std::mem::size_of::<params::AreaParams>(), 96);
    assert_eq!(std::mem::size_of::<params::LearnRule>(), 32);
    assert_eq!(std::mem::size_of::<params::ClassEntry>(), 48);
    assert_eq!(std::mem::size_of::<params::LearnDispatch>(), 48);
    assert_eq!(std::mem::size_of::<params::CycleParams>(), 16);
    assert_eq!(std::mem::size_of::<params::ScanParams>(), 16);
}
