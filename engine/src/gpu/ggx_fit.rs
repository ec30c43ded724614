//! Host side of `shaders/ggx_fit.wgsl`: the roughness search of `tson export`'s fitted conversion,
//! one invocation per texel, from the design's sums that `export::fitted::Tables` tabulates, and
//! the kernel's scan of the roughness nodes, generated with each node's sums as literals.

use std::fmt::Write as _;

use bytemuck::{Pod, Zeroable};

use super::{Binding, GpuContext};
use crate::Result;

/// `GgxParams` in ggx_fit.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GgxParams {
    count: u32,
    row_stride: u32,
    roughness_nodes: u32,
    scan_stride: u32,
    p: f32,
    ln_r_lo: f32,
    ln_r_step: f32,
    golden_steps: u32,
    sigma_runs: u32,
    _pad: [u32; 3],
}

/// The design's sums as the kernel reads them, and how it searches.
pub struct GgxSearch<'a> {
    /// Two per roughness node (b = D·V at α = r²): Σ c a·b, Σ c a·b / p, 1/d, 1/Σ c b² with
    /// d = Σ c b² − (Σ c a·b)²/p (0 where the two columns are too near parallel to solve); and
    /// Σ c b², Σ c b·dc, Σ c b·de, 0.
    pub roughness_sums: &'a [[f32; 4]],
    /// Σ c b·s at σ nodes i, i + 1, i + 2, i + 3, for roughness node k at
    /// [i·(roughness nodes) + k], i < σ nodes − 3.
    pub specular_sums: &'a [[f32; 4]],
    /// The number of σ nodes.
    pub sigma_nodes: usize,
    /// Σ c a².
    pub p: f32,
    /// ln r of the first roughness node and the step between nodes.
    pub ln_r_lo: f32,
    pub ln_r_step: f32,
    pub scan_stride: u32,
    pub golden_steps: u32,
}

/// ln r per texel, `texels` holding two vec4 per texel (ggx_fit.wgsl's `texels`).
pub fn search(ctx: &GpuContext, tables: &GgxSearch<'_>, texels: &[[f32; 4]]) -> Result<Vec<f32>> {
    use wgpu::BufferUsages as U;
    use Binding::*;
    // The scan's literals are the tables': the kernel is cached under their hash.
    let name = format!("ggx-fit-{:016x}", tables_key(tables));
    let kernel = ctx.kernel(
        &name,
        || scan_source(tables) + super::shaders::GGX_FIT_KERNEL,
        "ggx_fit",
        &[Uniform, Read, Read, Read, ReadWrite],
    )?;
    let roughness = ctx.buffer_with("ggx roughness sums", bytemuck::cast_slice(tables.roughness_sums), U::STORAGE);
    let specular = ctx.buffer_with("ggx specular sums", bytemuck::cast_slice(tables.specular_sums), U::STORAGE);
    let params = |count, row_stride| GgxParams {
        count,
        row_stride,
        roughness_nodes: (tables.roughness_sums.len() / 2) as u32,
        scan_stride: tables.scan_stride,
        p: tables.p,
        ln_r_lo: tables.ln_r_lo,
        ln_r_step: tables.ln_r_step,
        golden_steps: tables.golden_steps,
        sigma_runs: (tables.sigma_nodes - 3) as u32,
        _pad: [0; 3],
    };
    let mut fitted = Vec::with_capacity(texels.len() / 2);
    super::per_texel::run(ctx, &kernel, &[&roughness, &specular], params, (texels, 2), 4, |bytes, count| {
        fitted.extend_from_slice(&bytemuck::cast_slice::<u8, f32>(bytes)[..count])
    })?;
    Ok(fitted)
}

/// A key for the kernel cache: the tables' bits.
fn tables_key(tables: &GgxSearch<'_>) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for v in tables.roughness_sums {
        v.map(f32::to_bits).hash(&mut h);
    }
    (tables.scan_stride, tables.p.to_bits()).hash(&mut h);
    h.finish()
}

/// `const WINDOW` (the nodes a window of the golden-section search reaches) and
/// `fn scan_nodes() -> vec2<f32>`: the best of every `scan_stride`th roughness node for the
/// texel and its objective, unrolled, each node's sums written in as literals (the first node
/// of the least objective, as the CPU's scan takes it).
fn scan_source(tables: &GgxSearch<'_>) -> String {
    use super::fit::codegen::lit;
    let stride = tables.scan_stride.max(1) as usize;
    let mut out = format!("const WINDOW: u32 = {}u;\n\n", 2 * stride + 4);
    out.push_str("fn scan_nodes() -> vec2<f32> {\n    var best = 0u;\n    var best_cost = 3.4e38;\n");
    let n = tables.roughness_sums.len() / 2;
    for k in (0..n).step_by(stride) {
        let ([q, q_over_p, inv_d, inv_rr], [_, bc, be, _]) =
            (tables.roughness_sums[2 * k], tables.roughness_sums[2 * k + 1]);
        let [q, q_over_p, inv_d, inv_rr, bc, be] = [q, q_over_p, inv_d, inv_rr, bc, be].map(|x| lit(f64::from(x)));
        let _ = writeln!(
            out,
            "    {{\n        let c = node_cost({k}u, vec4<f32>({q}, {q_over_p}, {inv_d}, {inv_rr}), {bc}, {be});\n        \
             if (c < best_cost) {{\n            best = {k}u;\n            best_cost = c;\n        }}\n    }}"
        );
    }
    out.push_str("    return vec2<f32>(f32(best), best_cost);\n}\n\n");
    out
}
