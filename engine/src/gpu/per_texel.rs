//! The host side shared by kernels that run one invocation per texel over tables bound once (the
//! export's fits, `ggx_fit` and `eon_fit`): the texels in as many dispatches as the binding limit
//! asks, each dispatch's output handed on as it is read back.

use bytemuck::Pod;

use super::{GpuContext, Kernel};
use crate::Result;

/// Runs `kernel` over `texels` (`inputs_per_texel` vec4s each) with bindings: the params that
/// `params(count, row_stride)` makes for a dispatch, then `tables`, then the dispatch's texels,
/// then its output (`output_bytes` per texel), which `consume` receives with its texel count.
pub fn run<P: Pod>(
    ctx: &GpuContext,
    kernel: &Kernel,
    tables: &[&wgpu::Buffer],
    params: impl Fn(u32, u32) -> P,
    (texels, inputs_per_texel): (&[[f32; 4]], usize),
    output_bytes: usize,
    mut consume: impl FnMut(&[u8], usize),
) -> Result<()> {
    use wgpu::BufferUsages as U;
    let n = texels.len() / inputs_per_texel;
    let per_dispatch = ((ctx.max_binding_bytes() / (16 * inputs_per_texel) as u64) as usize).clamp(1, 1 << 22);
    for first in (0..n).step_by(per_dispatch) {
        let count = per_dispatch.min(n - first);
        let (x, y, row_stride) = ctx.dispatch_2d(count as u32);
        let params_buf =
            ctx.buffer_with("texel params", bytemuck::bytes_of(&params(count as u32, row_stride)), U::UNIFORM);
        let part = &texels[inputs_per_texel * first..inputs_per_texel * (first + count)];
        let texels_buf = ctx.buffer_with("texel inputs", bytemuck::cast_slice(part), U::STORAGE);
        let size = ((count * output_bytes) as u64).max(16);
        let out = ctx.output_buffer("texel outputs", size);
        let mut buffers = vec![&params_buf];
        buffers.extend_from_slice(tables);
        buffers.extend([&texels_buf, &out]);
        let encoder = kernel.dispatch(ctx, &buffers, (x, y, 1));
        ctx.read_output(encoder, &out, size, |bytes| consume(bytes, count))?;
    }
    Ok(())
}
