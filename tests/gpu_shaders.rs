//! The WGSL kernels as the resolver assembles them (`engine::gpu::shaders`)
//! and the GPU parameter record against the neuron parameter list. Needs
//! no adapter: naga parses and validates the sources.
//!
//! - every kernel resolves from its `//! import` lines, validates with
//!   naga and has one compute entry point named as its CPU twin;
//! - the resolver refuses a missing import, a cycle, a duplicate import,
//!   a name declared twice and an unbound slot (synthetic files);
//! - `AreaParams` in `shaders/common.wgsl` has the Rust record's members
//!   in order with matching types, and every neuron parameter of
//!   `neuron_parameters!` (through `NeuronParams`' serde names) is in both.

use nsp::engine::gpu::params::{self, StructLayout};
use nsp::engine::gpu::shaders::{self, resolve, ShaderError, FILES, KERNELS};
use nsp::model::NeuronParams;

fn module(name: &str, src: &str) -> Result<naga::Module, String> {
    let m = naga::front::wgsl::parse_str(src)
        .map_err(|e| format!("{name}: {}", e.emit_to_string(src)))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&m)
    .map_err(|e| format!("{name}: {}", e.emit_to_string(src)))?;
    Ok(m)
}

#[test]
fn every_kernel_resolves_validates_and_names_its_twin() {
    assert_eq!(KERNELS.len(), 8);
    for k in KERNELS {
        let src = shaders::kernel_source(k).unwrap_or_else(|e| panic!("{}: {e}", k.name));
        let m = module(k.name, &src).unwrap_or_else(|e| panic!("{e}"));
        let entries: Vec<_> = m
            .entry_points
            .iter()
            .map(|e| (e.name.as_str(), e.stage))
            .collect();
        assert_eq!(
            entries,
            [(k.entry, naga::ShaderStage::Compute)],
            "{}",
            k.name
        );
        assert_eq!(
            m.entry_points[0].workgroup_size,
            [nsp::engine::gpu::WORKGROUP, 1, 1],
            "{}",
            k.name
        );
        // Each file once: its marker appears once.
        for (file, _) in FILES {
            let marker = format!("// ---- {file}\n");
            assert!(
                src.matches(&marker).count() <= 1,
                "{}: {file} twice",
                k.name
            );
        }
    }
    // The two engines' lists come from the one table.
    let main: Vec<&str> = nsp::engine::gpu::shader_sources()
        .iter()
        .map(|s| s.0)
        .collect();
    let extras: Vec<&str> = nsp::engine::gpu::extras::shader_sources()
        .iter()
        .map(|s| s.0)
        .collect();
    assert_eq!(main, ["area", "area_learning", "learn", "scan", "probe"]);
    assert_eq!(extras, ["area_extras", "learn_extras", "watch"]);
}

#[test]
fn every_file_is_used_and_lists_only_what_it_declares_once() {
    let mut used: Vec<&str> = Vec::new();
    for k in KERNELS {
        let src = shaders::kernel_source(k).unwrap();
        for (file, _) in FILES {
            if src.contains(&format!("// ---- {file}\n")) && !used.contains(file) {
                used.push(file);
            }
        }
    }
    let mut all: Vec<&str> = FILES.iter().map(|f| f.0).collect();
    all.sort_unstable();
    used.sort_unstable();
    assert_eq!(used, all, "a file no kernel uses");
}

#[test]
fn the_imports_are_what_makes_a_kernel_valid() {
    // Without links.wgsl (which area.wgsl imports) the area kernel does not
    // resolve, and glued together without it naga refuses it: the import
    // carries a real need.
    let without: Vec<(&str, &str)> = FILES
        .iter()
        .copied()
        .filter(|f| f.0 != "links.wgsl")
        .collect();
    let k = shaders::kernel("area").unwrap();
    assert_eq!(
        resolve(&without, k.root, k.slots),
        Err(ShaderError::Missing {
            file: "links.wgsl".into(),
            by: "area.wgsl".into()
        })
    );
    let full = shaders::kernel_source(k).unwrap();
    let links = FILES.iter().find(|f| f.0 == "links.wgsl").unwrap().1;
    let glued = full.replace(links, "");
    assert!(module("area without links", &glued).is_err());
    // The slot decides the weights: unbound, the kernel is refused.
    assert!(matches!(
        resolve(FILES, k.root, &[]),
        Err(ShaderError::Unbound { slot, .. }) if slot == "weights"
    ));
}

const A: &str = "//! import b.wgsl\nfn a() {}\n";
const B: &str = "//! import c.wgsl\nfn b() {}\n";
const C: &str = "fn c() {}\n";

#[test]
fn the_resolver_orders_dependencies_first() {
    let src = resolve(
        &[("a.wgsl", A), ("b.wgsl", B), ("c.wgsl", C)],
        "a.wgsl",
        &[],
    )
    .unwrap();
    let at = |s: &str| src.find(s).unwrap();
    assert!(
        at("fn c()") < at("fn b()") && at("fn b()") < at("fn a()"),
        "{src}"
    );
}

#[test]
fn the_resolver_refuses_a_missing_import() {
    let r = resolve(&[("a.wgsl", A), ("b.wgsl", B)], "a.wgsl", &[]);
    assert_eq!(
        r,
        Err(ShaderError::Missing {
            file: "c.wgsl".into(),
            by: "b.wgsl".into()
        })
    );
}

#[test]
fn the_resolver_refuses_a_cycle() {
    let c = "//! import a.wgsl\nfn c() {}\n";
    let r = resolve(
        &[("a.wgsl", A), ("b.wgsl", B), ("c.wgsl", c)],
        "a.wgsl",
        &[],
    );
    assert_eq!(
        r,
        Err(ShaderError::Cycle(vec![
            "a.wgsl".into(),
            "b.wgsl".into(),
            "c.wgsl".into(),
            "a.wgsl".into()
        ]))
    );
    let own = "//! import a.wgsl\nfn a() {}\n";
    assert!(matches!(
        resolve(&[("a.wgsl", own)], "a.wgsl", &[]),
        Err(ShaderError::Cycle(_))
    ));
}

#[test]
fn the_resolver_refuses_duplicates() {
    let twice = "//! import c.wgsl c.wgsl\nfn a() {}\n";
    assert_eq!(
        resolve(&[("a.wgsl", twice), ("c.wgsl", C)], "a.wgsl", &[]),
        Err(ShaderError::DuplicateImport {
            file: "a.wgsl".into(),
            import: "c.wgsl".into()
        })
    );
    let b_declares_c = "//! import c.wgsl\nfn c() {}\n";
    assert_eq!(
        resolve(
            &[("a.wgsl", A), ("b.wgsl", b_declares_c), ("c.wgsl", C)],
            "a.wgsl",
            &[]
        ),
        Err(ShaderError::DuplicateName {
            name: "c".into(),
            first: "c.wgsl".into(),
            second: "b.wgsl".into()
        })
    );
    assert_eq!(
        resolve(&[("a.wgsl", A), ("a.wgsl", C)], "a.wgsl", &[]),
        Err(ShaderError::DuplicateFile("a.wgsl".into()))
    );
    // A diamond is no duplicate: c once.
    let d = "//! import b.wgsl c.wgsl\nfn d() {}\n";
    let src = resolve(
        &[("d.wgsl", d), ("b.wgsl", B), ("c.wgsl", C)],
        "d.wgsl",
        &[],
    )
    .unwrap();
    assert_eq!(src.matches("fn c()").count(), 1);
}

#[test]
fn the_resolver_binds_slots() {
    let a = "//! import {w}\nfn a() {}\n";
    let files = [("a.wgsl", a), ("c.wgsl", C), ("b.wgsl", B)];
    assert!(resolve(&files, "a.wgsl", &[("w", "c.wgsl")])
        .unwrap()
        .contains("fn c()"));
    assert!(resolve(&files, "a.wgsl", &[("w", "b.wgsl")])
        .unwrap()
        .contains("fn b()"));
    assert_eq!(
        resolve(&files, "a.wgsl", &[("v", "c.wgsl")]),
        Err(ShaderError::Unbound {
            slot: "w".into(),
            file: "a.wgsl".into()
        })
    );
}

/// One struct member as naga reads it: name, byte offset and type (`u32`,
/// `f32`, `vec4<f32>` or a struct's name).
type Member = (String, usize, String);

/// The members of WGSL struct `name` in `src`.
fn wgsl_members(src: &str, name: &str) -> Vec<Member> {
    let m = naga::front::wgsl::parse_str(src).expect("parses");
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    members
        .iter()
        .map(|mb| {
            let t = &m.types[mb.ty];
            let spelled = match &t.inner {
                naga::TypeInner::Scalar(s) => scalar(s),
                naga::TypeInner::Vector { size, scalar: s } => {
                    format!("vec{}<{}>", *size as u8, scalar(s))
                }
                _ => t.name.clone().unwrap_or_default(),
            };
            (
                mb.name.clone().unwrap_or_default(),
                mb.offset as usize,
                spelled,
            )
        })
        .collect()
}

fn scalar(s: &naga::Scalar) -> String {
    match (s.kind, s.width) {
        (naga::ScalarKind::Uint, 4) => "u32".into(),
        (naga::ScalarKind::Sint, 4) => "i32".into(),
        (naga::ScalarKind::Float, 4) => "f32".into(),
        other => format!("{other:?}"),
    }
}

/// A Rust field type in WGSL's spelling: `[f32; 4]` is `vec4<f32>`, a
/// struct is its last path segment.
fn wgsl_spelling(rust: &str) -> String {
    match rust {
        "[f32; 4]" => "vec4<f32>".into(),
        "[u32; 4]" => "vec4<u32>".into(),
        t => t.rsplit("::").next().unwrap_or(t).to_string(),
    }
}

/// Whether the WGSL members equal the Rust record: same names in the same
/// order, same offsets, same types.
fn same_record(wgsl: &[Member], rust: &StructLayout) -> Result<(), String> {
    let rust: Vec<Member> = rust
        .fields
        .iter()
        .zip(&rust.types)
        .map(|(&(n, o), t)| (n.to_string(), o, wgsl_spelling(t)))
        .collect();
    if wgsl.len() != rust.len() {
        return Err(format!(
            "{} WGSL members, {} Rust fields",
            wgsl.len(),
            rust.len()
        ));
    }
    for (w, r) in wgsl.iter().zip(&rust) {
        if w != r {
            return Err(format!("WGSL {w:?} vs Rust {r:?}"));
        }
    }
    Ok(())
}

/// Every neuron parameter with its WGSL type, from `NeuronParams`' serde
/// form (so from `neuron_parameters!`): a nested record (noise) becomes
/// `noise_mean`, `noise_sd`; an integer is u32, a number or an optional
/// number (g_ref) f32.
fn neuron_parameters() -> Vec<(String, &'static str)> {
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, &'static str)>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}_{k}")
                    };
                    walk(&name, x, out);
                }
            }
            serde_json::Value::Number(n) if n.is_u64() => out.push((prefix.into(), "u32")),
            _ => out.push((prefix.into(), "f32")),
        }
    }
    let mut out = Vec::new();
    walk(
        "",
        &serde_json::to_value(NeuronParams::default()).unwrap(),
        &mut out,
    );
    out
}

/// Whether every neuron parameter is a member of both records, typed as
/// the parameter is.
fn covers(params: &[(String, &str)], wgsl: &[Member], rust: &StructLayout) -> Result<(), String> {
    for (p, ty) in params {
        let w = wgsl.iter().find(|m| &m.0 == p);
        if w.map(|m| m.2.as_str()) != Some(*ty) {
            return Err(format!(
                "neuron parameter {p} ({ty}) is not in the WGSL AreaParams: {w:?}"
            ));
        }
        let r = rust.fields.iter().position(|f| f.0 == p);
        if r.map(|i| wgsl_spelling(rust.types[i])).as_deref() != Some(*ty) {
            return Err(format!(
                "neuron parameter {p} ({ty}) is not in the Rust AreaParams"
            ));
        }
    }
    Ok(())
}

fn area_params() -> (Vec<Member>, StructLayout) {
    let common = FILES.iter().find(|f| f.0 == "common.wgsl").unwrap().1;
    let rust = params::layouts()
        .into_iter()
        .find(|l| l.name == "AreaParams")
        .unwrap();
    (wgsl_members(common, "AreaParams"), rust)
}

#[test]
fn area_params_in_wgsl_is_the_rust_record() {
    let (wgsl, rust) = area_params();
    same_record(&wgsl, &rust).unwrap();
    // Every Rust parameter record the kernels read, the same way.
    let common = FILES.iter().find(|f| f.0 == "common.wgsl").unwrap().1;
    for l in params::layouts() {
        same_record(&wgsl_members(common, l.name), &l)
            .unwrap_or_else(|e| panic!("{}: {e}", l.name));
    }
}

#[test]
fn the_record_comparison_catches_a_wrong_member_list() {
    let (wgsl, rust) = area_params();
    let mut swapped = wgsl.clone();
    swapped.swap(9, 10);
    assert!(same_record(&swapped, &rust).is_err());
    let mut retyped = wgsl.clone();
    let at = retyped
        .iter()
        .position(|m| m.0 == "refractory_cycles")
        .unwrap();
    retyped[at].2 = "f32".into();
    assert!(same_record(&retyped, &rust).is_err());
    let mut short = wgsl.clone();
    short.pop();
    assert!(same_record(&short, &rust).is_err());
}

#[test]
fn every_neuron_parameter_is_in_both_area_params() {
    let params = neuron_parameters();
    // The list is the macro's: its first and last, g_ref and the noise.
    let names: Vec<&str> = params.iter().map(|p| p.0.as_str()).collect();
    for n in [
        "theta_inhibition",
        "average_damping",
        "refractory_gain",
        "noise_mean",
        "noise_sd",
    ] {
        assert!(names.contains(&n), "{n} in {names:?}");
    }
    assert!(params.contains(&("refractory_cycles".into(), "u32")));
    let (wgsl, rust) = area_params();
    covers(&params, &wgsl, &rust).unwrap();
}

#[test]
fn the_coverage_check_catches_a_forgotten_parameter() {
    let (wgsl, rust) = area_params();
    let mut params = neuron_parameters();
    params.push(("adaptation_rate".into(), "f32"));
    assert!(covers(&params, &wgsl, &rust).is_err());
    // A parameter the GPU record holds with the wrong type.
    let mut params = neuron_parameters();
    let at = params
        .iter()
        .position(|p| p.0 == "refractory_cycles")
        .unwrap();
    params[at].1 = "f32";
    assert!(covers(&params, &wgsl, &rust).is_err());
    // Dropped from the WGSL struct only.
    let params = neuron_parameters();
    let fewer: Vec<Member> = wgsl.iter().filter(|m| m.0 != "decay").cloned().collect();
    assert!(covers(&params, &fewer, &rust).is_err());
}
