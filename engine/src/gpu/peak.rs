//! Host side of `shaders/peak.wgsl`: the adapter's measured multiply-add and exp throughput.

use std::time::Instant;

use bytemuck::{Pod, Zeroable};

use super::{Binding, GpuContext};
use crate::Result;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PeakParams {
    iterations: u32,
    count: u32,
    _pad: [u32; 2],
}

/// Measured throughput: flops/s (an fma counts 2; on lavapipe it is a multiply and an add) and
/// exps/s, best of `repeats` runs.
#[derive(Clone, Copy, Debug)]
pub struct Peak {
    pub flops_per_s: f64,
    pub exps_per_s: f64,
}

pub fn measure(ctx: &GpuContext, repeats: usize) -> Result<Peak> {
    use Binding::*;
    let source = || super::shaders::with_model(include_str!("../../../shaders/peak.wgsl"));
    let rate = |entry: &str, per_iteration: f64, iterations: u32| -> Result<f64> {
        let kernel = ctx.kernel(&format!("peak-{entry}"), source, entry, &[Uniform, ReadWrite])?;
        let count = 1u32 << 16;
        let params = PeakParams { iterations, count, _pad: [0; 2] };
        let params_buf = ctx.buffer_with("peak params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let out = ctx.output_buffer("peak out", u64::from(count) * 4);
        let mut best = f64::INFINITY;
        for r in 0..=repeats {
            let t = Instant::now();
            let encoder = kernel.dispatch(ctx, &[&params_buf, &out], (count / 64, 1, 1));
            ctx.read_buffer(encoder, &out, 16)?;
            if r > 0 {
                best = best.min(t.elapsed().as_secs_f64());
            }
        }
        Ok(f64::from(count) * f64::from(iterations) * per_iteration / best)
    };
    // Per invocation and round (shaders/peak.wgsl): 3 chains × 32 vec4 fma × 4 lanes × 2 flops;
    // 3 chains × 8 vec4 exps × 4 lanes.
    Ok(Peak { flops_per_s: rate("peak_fma", 768.0, 256)?, exps_per_s: rate("peak_exp", 96.0, 512)? })
}
