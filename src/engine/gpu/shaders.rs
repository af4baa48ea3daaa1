//! The WGSL kernels and their checked include. Every file in `shaders/`
//! states what it needs in its first lines, `//! import a.wgsl b.wgsl`;
//! one resolver ([`resolve`]) assembles a kernel from its root file in
//! dependency order (each file once, after what it imports) and refuses a
//! missing file, an import cycle, a file imported twice on one line, a name
//! declared in two files and an unbound slot. A slot, `{weights}`, is the
//! one place where two kernels share a file but not its neighbours: the
//! area kernel's `{weights}` is `weights_read.wgsl` (read-only weights, no
//! learning) or `fused.wgsl` (writable weights, learning fused in), and the
//! kernel table below says which.
//!
//! Each kernel's entry point is named as its CPU twin, the host function
//! computing the same thing (`tests/gpu_shaders.rs` validates every
//! assembled kernel with naga and checks the names):
//!
//! | kernel (root file) | entry point | CPU twin |
//! |---|---|---|
//! | `area` (`area.wgsl` + `weights_read.wgsl`) | `update_area` | `CpuEngine::update_area`, `ParallelEngine::run_chunk` |
//! | `area_learning` (`area.wgsl` + `fused.wgsl`) | `update_area` | `CpuEngine::update_area` then `CpuEngine::learn_class` per fused class |
//! | `learn` (`learn.wgsl`) | `learn_class` | `CpuEngine::learn_class` |
//! | `scan` (`scan.wgsl`) | `find_non_finite` | `NonFinite::find` |
//! | `probe` (`probe.wgsl`) | `copy_probe` | `bench::copy_probe` |
//! | `area_extras` (`area_extras.wgsl`) | `update_area` | `CpuEngine::update_area` with `engine::extras` |
//! | `learn_extras` (`learn_extras.wgsl`) | `learn_class` | `CpuEngine::learn_class` (delayed pre) |
//! | `watch` (`watch.wgsl`) | `watch` | `engine::extras::watch` |
//!
//! The functions of `common.wgsl` carry the names and argument order of
//! `src/equations.rs` (`sigmoid`, `thresholded`, `update_node`, `phi2`,
//! `rule_select`, `learn_weight`, `mix32`, `noise_hash`, `hash_uniform`,
//! `standard_normal`); `extras.wgsl`'s `input_moved` is
//! `engine::extras::input_moved`.

use std::collections::HashMap;

/// Every WGSL file of the engine, by name.
pub const FILES: &[(&str, &str)] = &[
    ("common.wgsl", include_str!("../../../shaders/common.wgsl")),
    (
        "snapshot.wgsl",
        include_str!("../../../shaders/snapshot.wgsl"),
    ),
    (
        "area_state.wgsl",
        include_str!("../../../shaders/area_state.wgsl"),
    ),
    ("links.wgsl", include_str!("../../../shaders/links.wgsl")),
    (
        "weights_read.wgsl",
        include_str!("../../../shaders/weights_read.wgsl"),
    ),
    (
        "weights_learn.wgsl",
        include_str!("../../../shaders/weights_learn.wgsl"),
    ),
    ("fused.wgsl", include_str!("../../../shaders/fused.wgsl")),
    ("area.wgsl", include_str!("../../../shaders/area.wgsl")),
    ("learn.wgsl", include_str!("../../../shaders/learn.wgsl")),
    ("scan.wgsl", include_str!("../../../shaders/scan.wgsl")),
    ("probe.wgsl", include_str!("../../../shaders/probe.wgsl")),
    ("extras.wgsl", include_str!("../../../shaders/extras.wgsl")),
    (
        "area_extras.wgsl",
        include_str!("../../../shaders/area_extras.wgsl"),
    ),
    (
        "learn_extras.wgsl",
        include_str!("../../../shaders/learn_extras.wgsl"),
    ),
    ("watch.wgsl", include_str!("../../../shaders/watch.wgsl")),
];

/// One kernel: its root file, what its slots are bound to, its entry
/// point and the CPU function it mirrors.
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    pub name: &'static str,
    pub root: &'static str,
    pub slots: &'static [(&'static str, &'static str)],
    pub entry: &'static str,
    pub twin: &'static str,
    /// Runs only for a network with subnodes, delays or sleeping nodes.
    pub extras: bool,
}

const READ: &[(&str, &str)] = &[("weights", "weights_read.wgsl")];
const LEARN: &[(&str, &str)] = &[("weights", "weights_learn.wgsl")];

/// Every kernel the engine compiles (the module doc's table).
pub const KERNELS: &[Kernel] = &[
    Kernel {
        name: "area",
        root: "area.wgsl",
        slots: READ,
        entry: "update_area",
        twin: "CpuEngine::update_area",
        extras: false,
    },
    Kernel {
        name: "area_learning",
        root: "area.wgsl",
        slots: &[("weights", "fused.wgsl")],
        entry: "update_area",
        twin: "CpuEngine::update_area + CpuEngine::learn_class",
        extras: false,
    },
    Kernel {
        name: "learn",
        root: "learn.wgsl",
        slots: &[],
        entry: "learn_class",
        twin: "CpuEngine::learn_class",
        extras: false,
    },
    Kernel {
        name: "scan",
        root: "scan.wgsl",
        slots: &[],
        entry: "find_non_finite",
        twin: "NonFinite::find",
        extras: false,
    },
    Kernel {
        name: "probe",
        root: "probe.wgsl",
        slots: &[],
        entry: "copy_probe",
        twin: "bench::copy_probe",
        extras: false,
    },
    Kernel {
        name: "area_extras",
        root: "area_extras.wgsl",
        slots: READ,
        entry: "update_area",
        twin: "CpuEngine::update_area",
        extras: true,
    },
    Kernel {
        name: "learn_extras",
        root: "learn_extras.wgsl",
        slots: LEARN,
        entry: "learn_class",
        twin: "CpuEngine::learn_class",
        extras: true,
    },
    Kernel {
        name: "watch",
        root: "watch.wgsl",
        slots: READ,
        entry: "watch",
        twin: "engine::extras::watch",
        extras: true,
    },
];

/// Why a kernel could not be assembled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShaderError {
    #[error("{by} imports {file}, which does not exist")]
    Missing { file: String, by: String },
    #[error("import cycle: {}", .0.join(" -> "))]
    Cycle(Vec<String>),
    #[error("{file} imports {import} twice")]
    DuplicateImport { file: String, import: String },
    #[error("two files named {0}")]
    DuplicateFile(String),
    #[error("{name} is declared in {first} and in {second}")]
    DuplicateName {
        name: String,
        first: String,
        second: String,
    },
    #[error("{file} uses slot {{{slot}}}, which the kernel does not bind")]
    Unbound { slot: String, file: String },
}

/// The kernel named `name`.
pub fn kernel(name: &str) -> Option<&'static Kernel> {
    KERNELS.iter().find(|k| k.name == name)
}

/// The complete source of one kernel of [`KERNELS`].
pub fn kernel_source(k: &Kernel) -> Result<String, ShaderError> {
    resolve(FILES, k.root, k.slots)
}

/// The complete sources of the kernels with (`extras`) or without extras,
/// by name. The files are compiled in, and `tests/gpu_shaders.rs` shows
/// every kernel resolves, so a failure here is a broken build, not input.
pub fn sources(extras: bool) -> Vec<(&'static str, String)> {
    KERNELS
        .iter()
        .filter(|k| k.extras == extras)
        .map(|k| {
            let src = kernel_source(k).unwrap_or_else(|e| panic!("kernel {}: {e}", k.name));
            (k.name, src)
        })
        .collect()
}

/// What a file imports: the words of its `//! import` lines, files
/// (`x.wgsl`) and slots (`{name}`).
pub fn imports(src: &str) -> Vec<&str> {
    src.lines()
        .filter_map(|l| l.strip_prefix("//! import "))
        .flat_map(str::split_whitespace)
        .collect()
}

/// The top-level names a file declares (`fn`, `struct`, `const`, `var`,
/// `alias`, `override` at the start of a line, after any attributes).
fn declared(src: &str) -> Vec<&str> {
    let mut out = Vec::new();
    for line in src.lines() {
        if line.starts_with(char::is_whitespace) || line.starts_with("//") {
            continue;
        }
        let mut words = line.split_whitespace().skip_while(|w| w.starts_with('@'));
        let Some(kw) = words.next() else { continue };
        let is_decl =
            matches!(kw, "fn" | "struct" | "const" | "alias" | "override") || kw.starts_with("var");
        if !is_decl {
            continue;
        }
        // `var<storage, read> x` splits the address space over two words.
        let mut name = words.next();
        if kw.starts_with("var<") && !kw.ends_with('>') {
            name = words.next();
        }
        if let Some(n) = name {
            let end = n
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(n.len());
            if end > 0 {
                out.push(&n[..end]);
            }
        }
    }
    out
}

/// Assembles the kernel rooted at `root` from `files`: every file it
/// imports (transitively, slots bound by `slots`) once, each after its
/// imports, the root last. Refuses what [`ShaderError`] lists.
pub fn resolve(
    files: &[(&str, &str)],
    root: &str,
    slots: &[(&str, &str)],
) -> Result<String, ShaderError> {
    let mut by_name: HashMap<&str, &str> = HashMap::new();
    for &(name, src) in files {
        if by_name.insert(name, src).is_some() {
            return Err(ShaderError::DuplicateFile(name.into()));
        }
    }
    let mut order: Vec<&str> = Vec::new();
    let mut stack: Vec<&str> = Vec::new();
    visit(&by_name, slots, root, "the kernel", &mut stack, &mut order)?;
    let mut owner: HashMap<&str, &str> = HashMap::new();
    let mut out = String::new();
    for file in order {
        let src = by_name[file];
        for name in declared(src) {
            if let Some(first) = owner.insert(name, file) {
                return Err(ShaderError::DuplicateName {
                    name: name.into(),
                    first: first.into(),
                    second: file.into(),
                });
            }
        }
        out.push_str(&format!("// ---- {file}\n"));
        out.push_str(src);
        if !src.ends_with('\n') {
            out.push('\n');
        }
    }
    Ok(out)
}

/// Depth first: `file`'s imports, then `file` (once; `stack` is the path
/// being visited, for cycles).
fn visit<'a>(
    files: &HashMap<&'a str, &'a str>,
    slots: &[(&'a str, &'a str)],
    file: &'a str,
    by: &str,
    stack: &mut Vec<&'a str>,
    order: &mut Vec<&'a str>,
) -> Result<(), ShaderError> {
    if order.contains(&file) {
        return Ok(());
    }
    if let Some(at) = stack.iter().position(|&f| f == file) {
        let mut cycle: Vec<String> = stack[at..].iter().map(|s| s.to_string()).collect();
        cycle.push(file.into());
        return Err(ShaderError::Cycle(cycle));
    }
    let Some(src) = files.get(file) else {
        return Err(ShaderError::Missing {
            file: file.into(),
            by: by.into(),
        });
    };
    let words = imports(src);
    for (i, w) in words.iter().enumerate() {
        if words[..i].contains(w) {
            return Err(ShaderError::DuplicateImport {
                file: file.into(),
                import: w.to_string(),
            });
        }
    }
    stack.push(file);
    for w in words {
        let target = match w.strip_prefix('{').and_then(|s| s.strip_suffix('}')) {
            Some(slot) => match slots.iter().find(|s| s.0 == slot) {
                Some(&(_, bound)) => bound,
                None => {
                    return Err(ShaderError::Unbound {
                        slot: slot.into(),
                        file: file.into(),
                    })
                }
            },
            None => w,
        };
        visit(files, slots, target, file, stack, order)?;
    }
    stack.pop();
    order.push(file);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kernel_includes_the_common_code_once() {
        for k in KERNELS {
            let src = kernel_source(k).unwrap();
            assert_eq!(src.matches("fn mix32").count(), 1, "{}", k.name);
            assert!(src.contains(&format!("fn {}(", k.entry)), "{}", k.name);
        }
    }

    #[test]
    fn declarations_are_found_after_attributes() {
        let src = "@group(0) @binding(1) var<storage, read> xs: array<f32>;\n\
                   var<private> ap: AreaParams;\nfn f(x: u32) -> u32 {\n    let y = 1u;\n}\n\
                   struct S {\n    a: u32,\n}\nconst WG: u32 = 64u;\n// fn not_me()\n";
        assert_eq!(declared(src), ["xs", "ap", "f", "S", "WG"]);
    }
}
