//! What both fit kernels share on the host once their WGSL is generated: the compiled kernel with
//! the buffers every tile binds (`CompiledFit`), tiles sized under the binding and dispatch
//! limits, and one dispatch per tile whose results are read back in place.

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

use super::layout::{observation_buffer, unit_weights, Source};
use crate::fit::{Design, FitConfig};
use crate::gpu::{Binding, GpuContext, Kernel};
use crate::{Error, Result};

/// `FitParams` in shaders/fit_common.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FitParams {
    n_fits: u32,
    row_stride: u32,
    _pad: [u32; 2],
}

/// A fit kernel compiled for a batch, with the buffers its tiles share.
pub(crate) struct CompiledFit {
    kernel: Arc<Kernel>,
    /// The design's observation constants, for the passes generated as loops.
    observations: wgpu::Buffer,
    /// Bound as the weights of a batch without any.
    unit_weights: wgpu::Buffer,
    /// Floats per fit in the kernel's output.
    pub result_stride: usize,
}

/// Which kernel, and what its WGSL is generated from.
pub(crate) struct KernelOf<'a> {
    /// `fit`, `fit-masked`, `fit-rgb` or `fit-rgb-masked`: with the key below, the name the
    /// context caches the kernel under.
    pub name: &'static str,
    pub entry_point: &'static str,
    pub result_stride: usize,
    pub design: &'a Design,
    pub config: &'a FitConfig,
    pub has_weights: bool,
    pub per_fit: bool,
}

impl CompiledFit {
    /// The kernel of `of`, compiled once per context (`source` is called only then).
    pub fn new(ctx: &GpuContext, of: &KernelOf<'_>, source: impl FnOnce() -> String) -> Result<CompiledFit> {
        let key = format!("{}-{:016x}", of.name, cache_key(of.design, of.config, of.has_weights, of.per_fit));
        use Binding::*;
        let kernel = ctx.kernel(&key, source, of.entry_point, &[Uniform, Read, Read, Read, ReadWrite])?;
        let observations = ctx.buffer_with(
            "fit observations",
            bytemuck::cast_slice(&observation_buffer(of.design)),
            wgpu::BufferUsages::STORAGE,
        );
        Ok(CompiledFit { kernel, observations, unit_weights: unit_weights(ctx), result_stride: of.result_stride })
    }

    /// The buffers of a tile bound and its dispatch recorded; `own` are per-fit observation
    /// constants (near field), else the design's are bound; `results` receives
    /// `result_stride` floats per fit.
    pub fn dispatch(
        &self,
        ctx: &GpuContext,
        values: &wgpu::Buffer,
        weights: Option<&wgpu::Buffer>,
        own: Option<&wgpu::Buffer>,
        results: &wgpu::Buffer,
        count: usize,
    ) -> wgpu::CommandEncoder {
        let (x, y, row_stride) = ctx.dispatch_2d(count as u32);
        let params = FitParams { n_fits: count as u32, row_stride, _pad: [0; 2] };
        let params_buf = ctx.buffer_with("fit params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        self.kernel.dispatch(
            ctx,
            &[&params_buf, values, weights.unwrap_or(&self.unit_weights), own.unwrap_or(&self.observations), results],
            (x, y, 1),
        )
    }

    /// Runs the kernel once, on one fit of zeros with unit weights (`quads` quads of each), unless
    /// it has run so already: a driver may compile a kernel's machine code only at its first
    /// dispatch (lavapipe does, unless its disk cache holds it), and a caller that prepares
    /// kernels beside other work has that done there too. `n_valid_at` is where the kernel's
    /// result holds its count of valid observations: a kernel that stopped at its bounds checks
    /// leaves it 0, which is an error.
    pub fn warm_up(&self, ctx: &GpuContext, quads: usize, n_valid_at: usize, name: &str) -> Result<()> {
        if self.kernel.warmed_up.swap(true, std::sync::atomic::Ordering::Relaxed) {
            return Ok(());
        }
        let zeros = vec![0f32; 4 * quads.max(1)];
        let ones = vec![1f32; zeros.len()];
        let values = ctx.buffer_with("fit warm-up values", bytemuck::cast_slice(&zeros), wgpu::BufferUsages::STORAGE);
        let weights = ctx.buffer_with("fit warm-up weights", bytemuck::cast_slice(&ones), wgpu::BufferUsages::STORAGE);
        let ran = self.run_tile(ctx, &values, Some(&weights), None, 1, |r| r[n_valid_at] > 0.0)?;
        if !ran {
            return Err(Error::Gpu(format!("the {name} kernel did not run its warm-up fit")));
        }
        Ok(())
    }

    /// The output buffer of a tile of `count` fits.
    pub fn results_buffer(&self, ctx: &GpuContext, count: usize) -> (wgpu::Buffer, u64) {
        let size = (count * self.result_stride * 4) as u64;
        (ctx.output_buffer("fit results", size), size)
    }

    /// Runs one tile and hands its results (`result_stride` floats per fit) to `consume`,
    /// straight from the mapped readback.
    pub fn run_tile<R>(
        &self,
        ctx: &GpuContext,
        values: &wgpu::Buffer,
        weights: Option<&wgpu::Buffer>,
        own: Option<&wgpu::Buffer>,
        count: usize,
        consume: impl FnOnce(&[f32]) -> R,
    ) -> Result<R> {
        let (results, size) = self.results_buffer(ctx, count);
        let encoder = self.dispatch(ctx, values, weights, own, &results, count);
        ctx.read_output(encoder, &results, size, |bytes| consume(bytemuck::cast_slice(bytes)))
    }
}

/// How a batch's kernel gets its weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Weighting {
    /// None: every observation counts alike (the literal sums of the design).
    Unweighted,
    /// From the weights' buffer.
    Given,
    /// 0/1, from the values: a masked value is uploaded as `codegen::MASKED` (a capture set's
    /// saturated, black or missing pixel), with no weights' buffer. The same arithmetic as
    /// `Given` with those weights.
    Masked,
}

impl Weighting {
    /// The kernels a capture set's fit runs: with weights (brackets), the one that reads them;
    /// otherwise the unweighted one and the one that reads the masks from the values.
    pub(crate) fn of_capture_set(has_weights: bool) -> &'static [Weighting] {
        if has_weights {
            &[Weighting::Given]
        } else {
            &[Weighting::Unweighted, Weighting::Masked]
        }
    }

    /// A source's: masks carried by the values where it masks non-finite values (the upload
    /// falls back to the weights' buffer for a tile whose values cannot carry them), else its
    /// weights, or none.
    pub(crate) fn of_source(source: &Source<'_>) -> Weighting {
        match (source.weights, source.masked_nonfinite) {
            (None, false) => Weighting::Unweighted,
            (None, true) => Weighting::Masked,
            (Some(_), _) => Weighting::Given,
        }
    }

    /// Given weights, or none.
    pub(crate) fn of(has_weights: bool) -> Weighting {
        if has_weights {
            Weighting::Given
        } else {
            Weighting::Unweighted
        }
    }
}

/// The kernels a source's tiles run: its weighting's, and for a masked source whose tile's masks
/// went in the weights' buffer (values the mask could be mistaken for), the kernel that reads
/// it, compiled on the first such tile.
pub(crate) struct TileKernels<C> {
    weighting: Weighting,
    compile: C,
    kernel: CompiledFit,
    given: Option<CompiledFit>,
}

impl<C: Fn(Weighting) -> Result<CompiledFit>> TileKernels<C> {
    pub fn new(weighting: Weighting, compile: C) -> Result<TileKernels<C>> {
        let kernel = crate::stages::time("fit: compile kernel", || compile(weighting))?;
        Ok(TileKernels { weighting, compile, kernel, given: None })
    }

    /// The kernel for a tile uploaded with a weights' buffer or without one.
    pub fn for_tile(&mut self, with_weights: bool) -> Result<&CompiledFit> {
        if !(with_weights && self.weighting == Weighting::Masked) {
            return Ok(&self.kernel);
        }
        if self.given.is_none() {
            let given = crate::stages::time("fit: compile kernel", || (self.compile)(Weighting::Given))?;
            self.given = Some(given);
        }
        Ok(self.given.as_ref().expect("compiled above"))
    }
}

/// Fits per tile: a tile's data, `bytes_per_fit` per fit, within `tile_bytes` (one binding on a
/// GPU), and at most 4 M fits.
pub(crate) fn fits_per_tile(ctx: &GpuContext, bytes_per_fit: usize) -> usize {
    ((ctx.tile_bytes() / bytes_per_fit.max(1) as u64) as usize).clamp(1, 1 << 22)
}

/// A key for the kernel cache: everything a kernel's source depends on.
fn cache_key(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for (g, f) in design.geometry.iter().zip(&design.factor) {
        for x in [g.ts.gain, g.ts.theta_a2, g.on.c, g.on.e, g.on.ir, *f] {
            (x as f32).to_bits().hash(&mut h);
        }
    }
    design.interreflection.hash(&mut h);
    format!("{:?}", config).hash(&mut h);
    has_weights.hash(&mut h);
    per_fit.hash(&mut h);
    h.finish()
}
