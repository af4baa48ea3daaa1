//! Adapter choice: which wgpu adapter the engine runs on. Hardware before
//! software, `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` as overrides, and the
//! quieting of Mesa's display probe on a headless machine.

use super::{EngineError, STORAGE_BUFFERS_NEEDED, WORKGROUP};

const NO_ADAPTER_HINT: &str = "for the software adapter install lavapipe \
     (`apt-get install mesa-vulkan-drivers`), or run with `--backend cpu`";

fn type_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    }
}

/// Whether an adapter can run the kernels at all.
fn usable(adapter: &wgpu::Adapter) -> bool {
    let down = adapter.get_downlevel_capabilities();
    let limits = adapter.limits();
    down.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
        && limits.max_storage_buffers_per_shader_stage >= STORAGE_BUFFERS_NEEDED
        && limits.max_dynamic_storage_buffers_per_pipeline_layout >= 2
        && limits.max_compute_workgroup_size_x >= WORKGROUP
        && limits.max_compute_invocations_per_workgroup >= WORKGROUP
}

/// Mesa's Vulkan drivers probe for a Wayland display when an instance is
/// created and print "error: XDG_RUNTIME_DIR is invalid or not set" on a
/// headless machine, though compute needs no display. Pointing the variable
/// at the temporary directory (only when it is unset and there is no
/// Wayland display) keeps stderr for nsp's own messages. It runs before any
/// thread of ours reads the environment.
fn quiet_headless_wsi() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_none()
            && std::env::var_os("WAYLAND_DISPLAY").is_none()
        {
            std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
        }
    });
}

/// Chooses an adapter: `WGPU_BACKEND` restricts the backends (default:
/// Vulkan, Metal, DX12), `WGPU_ADAPTER_NAME` picks the first adapter whose
/// name contains it (case-insensitive); otherwise a hardware adapter is
/// preferred (discrete, integrated, virtual, other) and a software one
/// (lavapipe) is the fallback. Returns the adapter and its name.
pub fn request_adapter() -> Result<(wgpu::Adapter, String), EngineError> {
    quiet_headless_wsi();
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    desc.backends = backends;
    let instance = wgpu::Instance::new(desc);
    let adapters = pollster::block_on(instance.enumerate_adapters(backends));
    let infos: Vec<String> = adapters
        .iter()
        .map(|a| {
            let i = a.get_info();
            format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
        })
        .collect();
    let mut usable: Vec<wgpu::Adapter> = adapters.into_iter().filter(usable).collect();
    let chosen = match std::env::var("WGPU_ADAPTER_NAME") {
        Ok(want) if !want.is_empty() => {
            let want = want.to_lowercase();
            let pos = usable
                .iter()
                .position(|a| a.get_info().name.to_lowercase().contains(&want));
            match pos {
                Some(p) => usable.swap_remove(p),
                None => {
                    return Err(EngineError::NoAdapter(format!(
                        "WGPU_ADAPTER_NAME={want:?} matches no usable adapter (found: {}); {NO_ADAPTER_HINT}",
                        if infos.is_empty() { "none".to_string() } else { infos.join(", ") }
                    )))
                }
            }
        }
        _ => {
            usable.sort_by_key(|a| {
                let i = a.get_info();
                (type_rank(i.device_type), backend_rank(i.backend))
            });
            if usable.is_empty() {
                return Err(EngineError::NoAdapter(format!(
                    "no usable adapter for backends {backends:?} (found: {}); {NO_ADAPTER_HINT}",
                    if infos.is_empty() {
                        "none".to_string()
                    } else {
                        infos.join(", ")
                    }
                )));
            }
            usable.remove(0)
        }
    };
    let name = chosen.get_info().name;
    Ok((chosen, name))
}
