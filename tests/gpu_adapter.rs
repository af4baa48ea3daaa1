//! Adapter choice honours `WGPU_ADAPTER_NAME` (one test in its own binary:
//! it sets process environment variables).

use nsp::engine::gpu::request_adapter;
use nsp::engine::EngineError;

#[test]
fn adapter_name_selects_or_fails_with_a_remedy() {
    std::env::remove_var("WGPU_ADAPTER_NAME");
    let default = request_adapter();

    // A name nothing matches: NoAdapter, naming the remedy.
    std::env::set_var("WGPU_ADAPTER_NAME", "no such adapter 7f3a");
    match request_adapter() {
        Err(EngineError::NoAdapter(m)) => {
            assert!(m.contains("no such adapter 7f3a"), "{m}");
            assert!(m.contains("apt-get install mesa-vulkan-drivers"), "{m}");
            assert!(m.contains("--backend cpu"), "{m}");
        }
        other => panic!("expected NoAdapter, got {:?}", other.map(|a| a.1)),
    }

    match default {
        Ok((_, name)) => {
            // A part of the default adapter's name, in another case, picks it.
            let part: String = name.chars().take(4).collect::<String>().to_uppercase();
            std::env::set_var("WGPU_ADAPTER_NAME", &part);
            let (_, again) = request_adapter().expect("adapter by name");
            assert!(again.to_uppercase().contains(&part), "{again} for {part}");
        }
        Err(EngineError::NoAdapter(m))
            if std::env::var("NSP_REQUIRE_GPU").as_deref() != Ok("1") =>
        {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "SKIPPED GPU test (no GPU adapter): {m}");
        }
        Err(e) => panic!("{e}"),
    }
    std::env::remove_var("WGPU_ADAPTER_NAME");
}
