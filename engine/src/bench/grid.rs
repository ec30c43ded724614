//! Dense grid evaluation: the GPU end to end (dispatch and readback to host memory) against the
//! CPU in f64 on one thread and on all cores, and the GPU's f32 values against the f64 ones.

use std::f64::consts::PI;

use serde::Serialize;

use super::{time_runs, Ratio, Spread};
use crate::backend::Backend;
use crate::gpu::GpuContext;
use crate::grid::{Axis, GridSpec};
use crate::{Error, EvalOptions, Model, Result};

/// The benchmark's grid of about `values` values: TSON at the brick's σ and k, θi × φi × θr fixed
/// at 16 × 8 × 90, φr taking up the rest.
pub fn spec(values: u64) -> GridSpec {
    let n_phi_r = (values / (16 * 8 * 90)).max(1) as u32;
    GridSpec {
        model: Model::Tson,
        options: EvalOptions::default(),
        sigma: 0.3524,
        k: 0.0268,
        axes: [
            Axis { start: 0.0, stop: 85f64.to_radians(), count: 16 },
            Axis { start: 0.0, stop: PI, count: 8 },
            Axis { start: 0.0, stop: 89f64.to_radians(), count: 90 },
            Axis { start: -PI, stop: PI, count: n_phi_r },
        ],
    }
}

/// Evaluates the whole grid and consumes every value (so that nothing is optimized away).
fn evaluate_all(spec: &GridSpec, backend: Backend<'_>) -> Result<()> {
    let mut sum = 0f64;
    backend.grid_tiles(spec, None, |t| {
        sum += t.iter().map(|&v| v as f64).sum::<f64>();
        Ok(())
    })?;
    std::hint::black_box(sum);
    Ok(())
}

/// What `tson bench grid` measures.
#[derive(Clone, Debug, Serialize)]
pub struct GridBench {
    pub values: u64,
    pub repeats: usize,
    pub adapter: String,
    pub threads: usize,
    pub gpu: Spread,
    pub cpu_all_cores: Spread,
    pub cpu_one_thread: Spread,
    pub gpu_over_cpu_all_cores: Ratio,
    pub gpu_over_cpu_one_thread: Ratio,
    pub cpu_all_cores_over_one_thread: Ratio,
    /// The GPU's largest relative difference from the f64 model, over every seventh value.
    pub max_relative_difference: f64,
}

/// Times the grid of about `values` values `repeats` times on each path.
pub fn run(ctx: &GpuContext, values: u64, repeats: usize) -> Result<GridBench> {
    let spec = spec(values);
    let gpu = time_runs(repeats, || evaluate_all(&spec, Backend::Gpu(ctx)))?;
    let cpu_all_cores = time_runs(repeats, || evaluate_all(&spec, Backend::Cpu))?;
    let one_thread =
        rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| Error::Gpu(format!("thread pool: {e}")))?;
    let cpu_one_thread = one_thread.install(|| time_runs(repeats, || evaluate_all(&spec, Backend::Cpu)))?;
    let mut gpu_values = Vec::with_capacity(spec.len() as usize);
    Backend::Gpu(ctx).grid_tiles(&spec, None, |t| {
        gpu_values.extend_from_slice(t);
        Ok(())
    })?;
    let mut max_rel = 0f64;
    for (flat, g) in gpu_values.iter().enumerate().step_by(7) {
        let c = spec.value_at(flat as u64);
        max_rel = max_rel.max((*g as f64 - c).abs() / c.abs().max(1e-30));
    }
    Ok(GridBench {
        values: spec.len(),
        repeats,
        adapter: ctx.describe(),
        threads: rayon::current_num_threads(),
        gpu_over_cpu_all_cores: gpu.ratio_of(&cpu_all_cores),
        gpu_over_cpu_one_thread: gpu.ratio_of(&cpu_one_thread),
        cpu_all_cores_over_one_thread: cpu_all_cores.ratio_of(&cpu_one_thread),
        gpu,
        cpu_all_cores,
        cpu_one_thread,
        max_relative_difference: max_rel,
    })
}

/// The GPU against the CPU on all cores for the grid of about `values` values.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct GridRatio {
    pub values: u64,
    pub gpu_over_cpu: Ratio,
}

pub fn ratio(ctx: &GpuContext, values: u64, repeats: usize) -> Result<GridRatio> {
    let spec = spec(values);
    let gpu = time_runs(repeats, || evaluate_all(&spec, Backend::Gpu(ctx)))?;
    let cpu = time_runs(repeats, || evaluate_all(&spec, Backend::Cpu))?;
    Ok(GridRatio { values: spec.len(), gpu_over_cpu: gpu.ratio_of(&cpu) })
}
