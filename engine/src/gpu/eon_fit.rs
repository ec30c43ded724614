//! Host side of `shaders/eon_fit.wgsl`: the albedo search of `tson export`'s EON diffuse fit, one
//! invocation per texel at the roughness node `export::eon_fit` takes from its table.

use bytemuck::{Pod, Zeroable};

use super::{Binding, GpuContext};
use crate::Result;

/// `EonParams` in eon_fit.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct EonParams {
    count: u32,
    row_stride: u32,
    golden_steps: u32,
    nodes: u32,
}

/// ρ per channel and whether the bound holds the grey texel's ρ or nearly does (the texel is then
/// to be fitted in f64), per texel; `node_sums` and `texels` as eon_fit.wgsl reads them.
pub fn search(
    ctx: &GpuContext,
    node_sums: &[[f32; 4]],
    golden_steps: u32,
    texels: &[[f32; 4]],
) -> Result<Vec<([f32; 3], bool)>> {
    use wgpu::BufferUsages as U;
    use Binding::*;
    let kernel = ctx.kernel(
        "eon-fit",
        || super::shaders::EON_FIT_KERNEL.to_string(),
        "eon_fit",
        &[Uniform, Read, Read, ReadWrite],
    )?;
    let sums = ctx.buffer_with("eon node sums", bytemuck::cast_slice(node_sums), U::STORAGE);
    let nodes = (node_sums.len() / 2) as u32;
    let params = |count, row_stride| EonParams { count, row_stride, golden_steps, nodes };
    let mut fitted = Vec::with_capacity(texels.len() / 2);
    super::per_texel::run(ctx, &kernel, &[&sums], params, (texels, 2), 16, |bytes, count| {
        let values: &[[f32; 4]] = bytemuck::cast_slice(bytes);
        fitted.extend(values[..count].iter().map(|v| ([v[0], v[1], v[2]], v[3] > 0.0)));
    })?;
    Ok(fitted)
}
