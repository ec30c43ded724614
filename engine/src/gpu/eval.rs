//! Host side of `shaders/eval.wgsl`: a model at arbitrary (light, view) pairs, one invocation per
//! row, tiled under the binding and dispatch limits.

use bytemuck::{Pod, Zeroable};

use super::{Binding, GpuContext, Kernel, WORKGROUP_SIZE};
use crate::eval::EvalRow;
use crate::geometry::direction;
use crate::{EvalOptions, Model, Result};

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct EvalParams {
    model: u32,
    flags: u32,
    count: u32,
    row_stride: u32,
}

pub struct EvalKernel {
    kernel: std::sync::Arc<Kernel>,
}

impl EvalKernel {
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        use Binding::*;
        let kernel =
            ctx.kernel("eval", || super::shaders::kernel("eval.wgsl"), "eval_rows", &[Uniform, Read, ReadWrite])?;
        Ok(EvalKernel { kernel })
    }

    /// The value of `model` at every row, in f32 (returned widened to f64).
    pub fn evaluate(&self, ctx: &GpuContext, model: Model, opts: EvalOptions, rows: &[EvalRow]) -> Result<Vec<f64>> {
        // Directions in f64, rounded once to f32.
        let packed: Vec<[[f32; 4]; 2]> = rows
            .iter()
            .map(|r| {
                let (l, v) = (direction(r.theta_i, r.phi_i), direction(r.theta_r, r.phi_r));
                [[l.x, l.y, l.z, r.sigma].map(|x| x as f32), [v.x, v.y, v.z, r.k].map(|x| x as f32)]
            })
            .collect();
        Ok(self.run(ctx, model, opts, &packed)?.into_iter().map(f64::from).collect())
    }

    /// Values at `rows`: per row [l.x, l.y, l.z, σ] and [v.x, v.y, v.z, k].
    fn run(&self, ctx: &GpuContext, model: Model, opts: EvalOptions, rows: &[[[f32; 4]; 2]]) -> Result<Vec<f32>> {
        // The row array (32 bytes a row) is the largest binding.
        let rows_per_tile = (ctx.max_binding_bytes() / 32).min(1 << 22) as usize;
        let mut out = Vec::with_capacity(rows.len());
        for tile in rows.chunks(rows_per_tile) {
            out.extend(self.run_tile(ctx, model, opts, tile)?);
        }
        Ok(out)
    }

    fn run_tile(&self, ctx: &GpuContext, model: Model, opts: EvalOptions, rows: &[[[f32; 4]; 2]]) -> Result<Vec<f32>> {
        let n = rows.len() as u32;
        let (x, y, row_stride) = ctx.dispatch_2d(n);
        let params = EvalParams { model: model.shader_id(), flags: opts.shader_flags(), count: n, row_stride };
        let params_buf = ctx.buffer_with("eval params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let rows_buf = ctx.buffer_with("eval rows", bytemuck::cast_slice(rows), wgpu::BufferUsages::STORAGE);
        let size = (n as u64 * 4).max(4);
        let values_buf = ctx.output_buffer("eval values", size);
        let encoder = self.kernel.dispatch(ctx, &[&params_buf, &rows_buf, &values_buf], (x, y, 1));
        debug_assert!(x as u64 * y as u64 * WORKGROUP_SIZE as u64 >= n as u64);
        let bytes = ctx.read_buffer(encoder, &values_buf, size)?;
        Ok(bytemuck::cast_slice::<u8, f32>(&bytes)[..n as usize].to_vec())
    }
}
