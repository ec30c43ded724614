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

/// ρ per channel and whether the bound holds the grey texel's ρ (the roughness is then to be
/// searched again under it), per texel; `node_sums` and `texels` as eon_fit.wgsl reads them.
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
    let n = texels.len() / 2;
    let per_dispatch = ((ctx.max_binding_bytes() / 32) as usize).clamp(1, 1 << 22);
    let mut fitted = Vec::with_capacity(n);
    for first in (0..n).step_by(per_dispatch) {
        let count = per_dispatch.min(n - first);
        let (x, y, row_stride) = ctx.dispatch_2d(count as u32);
        let params = EonParams { count: count as u32, row_stride, golden_steps, nodes: (node_sums.len() / 2) as u32 };
        let params_buf = ctx.buffer_with("eon params", bytemuck::bytes_of(&params), U::UNIFORM);
        let part = &texels[2 * first..2 * (first + count)];
        let texels_buf = ctx.buffer_with("eon texels", bytemuck::cast_slice(part), U::STORAGE);
        let size = (count as u64 * 16).max(16);
        let out = ctx.output_buffer("eon fitted", size);
        let encoder = kernel.dispatch(ctx, &[&params_buf, &sums, &texels_buf, &out], (x, y, 1));
        ctx.read_output(encoder, &out, size, |bytes| {
            let values: &[[f32; 4]] = bytemuck::cast_slice(bytes);
            fitted.extend(values[..count].iter().map(|v| ([v[0], v[1], v[2]], v[3] > 0.0)));
        })?;
    }
    Ok(fitted)
}
