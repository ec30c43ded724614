//! Which Vulkan adapter the device opens: the first one wgpu prefers (a discrete GPU before an
//! integrated or software one), or the one `TSON_ADAPTER` names — by its index among the Vulkan
//! adapters (`0`, `1`, …, in the order `tson --verbose` lists them) or by a part of its name
//! (case-insensitive, e.g. `H100`, `llvmpipe`) — so that a node with several GPUs runs one process
//! (one Dask worker) per GPU, each told its own.

use crate::{Error, Result};

/// The environment variable that chooses the adapter.
pub const ADAPTER_ENV: &str = "TSON_ADAPTER";

/// The index in `names` that `wanted` (an index or a part of a name) chooses.
pub fn choose(names: &[String], wanted: &str) -> Result<usize> {
    let wanted = wanted.trim();
    let listed = || names.iter().enumerate().map(|(i, n)| format!("{i}: {n}")).collect::<Vec<_>>().join("; ");
    let refuse = |why: String| Error::invalid(ADAPTER_ENV, format!("{why}; the Vulkan adapters are: {}", listed()));
    if wanted.is_empty() {
        return Err(refuse("is set but empty".into()));
    }
    if let Ok(i) = wanted.parse::<usize>() {
        return if i < names.len() {
            Ok(i)
        } else {
            Err(refuse(format!("asks for adapter {i}, but there are {}", names.len())))
        };
    }
    let lower = wanted.to_lowercase();
    let matching: Vec<usize> = (0..names.len()).filter(|&i| names[i].to_lowercase().contains(&lower)).collect();
    match matching[..] {
        [i] => Ok(i),
        [] => Err(refuse(format!("{wanted:?} names no adapter"))),
        _ => Err(refuse(format!("{wanted:?} names {} adapters: give the index", matching.len()))),
    }
}

/// The adapter to open: `TSON_ADAPTER`'s choice where it is set, else wgpu's preference.
pub async fn open(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    match std::env::var(ADAPTER_ENV) {
        Ok(wanted) => {
            let mut adapters = instance.enumerate_adapters(wgpu::Backends::VULKAN).await;
            if adapters.is_empty() {
                return Err(Error::NoAdapter(super::NO_ADAPTER_HELP.to_string()));
            }
            let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
            let i = choose(&names, &wanted)?;
            Ok(adapters.swap_remove(i))
        }
        Err(_) => instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            })
            .await
            .map_err(|e| Error::NoAdapter(format!("{} ({e})", super::NO_ADAPTER_HELP))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_adapter_is_chosen_by_index_or_by_a_unique_part_of_its_name() {
        let names: Vec<String> = ["NVIDIA H100 PCIe", "NVIDIA H100 PCIe", "llvmpipe (LLVM 19.1.7, 256 bits)"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(choose(&names, "1").unwrap(), 1);
        assert_eq!(choose(&names, " LLVMpipe ").unwrap(), 2);
        let e = choose(&names, "h100").unwrap_err().to_string();
        assert!(e.contains("TSON_ADAPTER") && e.contains("names 2 adapters") && e.contains("0: NVIDIA"), "{e}");
        let e = choose(&names, "3").unwrap_err().to_string();
        assert!(e.contains("there are 3") && e.contains("2: llvmpipe"), "{e}");
        assert!(choose(&names, "radeon").unwrap_err().to_string().contains("names no adapter"));
        assert!(choose(&names, "").unwrap_err().to_string().contains("empty"));
    }
}
