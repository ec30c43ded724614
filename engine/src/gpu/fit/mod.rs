//! Batched fits of the scaled form on the GPU, one invocation per fit (a texel or a sample), all
//! iterations in one dispatch: the single-channel kernel (`grey`, shaders/fit.wgsl) and the colour
//! kernel (`colour`, shaders/fit_rgb.wgsl), the f32 twins of `crate::fit`.
//!
//! - `codegen`: each kernel's observation passes described once, yielding their WGSL (unrolled
//!   with the design's direction-only constants as literals, or loops over a buffer) and their
//!   operation counts;
//! - `layout`: how a batch's values, weights and constants lie on the device;
//! - `batch`: the compiled kernel, tiles under the binding and dispatch limits, readback;
//! - `timing`: the kernel alone, for `tson bench`.
//!
//! The host checks the input (NaN, infinite, negative weights, too few observations) and turns
//! each fit's output into results with standard errors, bounds and BIC in f64. `tson kernel`
//! writes the module a batch runs.

mod batch;
pub mod codegen;
pub mod colour;
pub mod grey;
mod layout;
pub mod timing;

#[cfg(test)]
mod tests;

pub use self::batch::Weighting;
pub use self::codegen::{ObservationCode, Ops, PassOps, UNROLL_MAX};
pub use self::grey::{
    fit_batch, fit_batch_masked, fit_batch_with, kernel_ops, kernel_source, kernel_source_with, prepare, KernelOps,
};
pub use self::layout::{observation_major, observation_major_channels, FitDesigns, Order};
pub use self::timing::{time_kernel, KernelTiming};

use crate::fit::{FitConfig, Solver};

/// The GPU's default solver: in f32 the plain one is both faster and more accurate than the
/// separable one (`tson bench fit` measures both).
pub const DEFAULT_SOLVER: Solver = Solver::Plain;

/// Iteration cap and step tolerance for f32: below a relative step of 1e-6 σ the passes' rounding
/// dominates, and the LM steps converge well within 30 iterations from the best start.
pub const GPU_MAX_ITERATIONS: u32 = 30;
pub const GPU_XTOL: f64 = 1e-6;
pub const GPU_FTOL: f64 = 1e-7;

/// The configuration's GPU form: f32 tolerances and the GPU iteration cap (`GPU_*`).
pub fn gpu_config(config: &FitConfig) -> FitConfig {
    FitConfig {
        max_iterations: config.max_iterations.min(GPU_MAX_ITERATIONS),
        xtol: config.xtol.max(GPU_XTOL),
        ftol: config.ftol.max(GPU_FTOL),
        ..config.clone()
    }
}

/// A batch of fits in observation-major order: value j of fit i at `j * n_fits + i` (an image of
/// a capture set is one observation of every texel), weights in the same layout.
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    pub n_fits: usize,
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
}
