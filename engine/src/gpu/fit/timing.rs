//! The fit kernel alone, timed on one tile of a batch with its data already on the device and
//! nothing read back between runs: what the kernel-level figures of `tson bench` are measured on.

use super::batch::Weighting;
use super::grey::{compile, RESULT_STRIDE};
use super::layout::{upload_tile, upload_weights, Source};
use super::{gpu_config, Batch};
use crate::fit::{Design, FitConfig};
use crate::gpu::fit::batch::fits_per_tile;
use crate::gpu::fit::codegen::quads;
use crate::gpu::GpuContext;
use crate::{Error, Result};

/// The fit kernel alone on one tile of a batch.
pub struct KernelTiming {
    /// Best of the repeats.
    pub seconds: f64,
    /// Per fit of the tile, in order: the normal-equation passes the kernel ran for it (LM trial
    /// points, accepted or not, and final passes), as it counts them (result slot 15).
    pub normal_passes: Vec<u32>,
}

/// Times the single-channel fit kernel on the first tile of `batch`, `repeats` times after one
/// untimed run.
pub fn time_kernel(
    ctx: &GpuContext,
    design: &Design,
    batch: Batch<'_>,
    config: &FitConfig,
    repeats: usize,
) -> Result<KernelTiming> {
    let m = design.len();
    let config = gpu_config(config);
    let kernel = compile(ctx, design, &config, Weighting::of(batch.weights.is_some()), false)?;
    let count = fits_per_tile(ctx, 16 * quads(m)).min(batch.n_fits);
    let checks = vec![Some(m); count];
    let source = Source::of(&batch);
    let values = upload_tile(ctx, "fit values", &source, m, 0, &checks, None);
    let weights = batch.weights.map(|_| upload_weights(ctx, &source, m, 0, &checks));
    let (results, size) = kernel.results_buffer(ctx, count);
    let mut best = f64::INFINITY;
    for r in 0..=repeats {
        let started = std::time::Instant::now();
        let encoder = kernel.dispatch(ctx, &values, weights.as_deref(), None, &results, count);
        ctx.queue.submit([encoder.finish()]);
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        if r > 0 {
            best = best.min(started.elapsed().as_secs_f64());
        }
    }
    let encoder = kernel.dispatch(ctx, &values, weights.as_deref(), None, &results, count);
    let normal_passes = ctx.read_output(encoder, &results, size, |bytes| {
        bytemuck::cast_slice::<u8, f32>(bytes).chunks(RESULT_STRIDE).map(|r| r[15] as u32).collect()
    })?;
    Ok(KernelTiming { seconds: best, normal_passes })
}
