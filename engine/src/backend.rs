//! Where to compute: the CPU (f64 on every core, the reference) or the GPU (f32 through wgpu:
//! Vulkan, lavapipe without a GPU). Every front end — the command line, the viewer, a script —
//! opens a backend here and hands its borrowed form to the stages, which use it through the
//! methods below (evaluation, grids) or match on it (fits).

use crate::eval::EvalRow;
use crate::fit::{Data, Design, FitConfig, FitResult, Form, Solver};
use crate::gpu::eval::EvalKernel;
use crate::gpu::grid::GridKernel;
use crate::gpu::GpuContext;
use crate::grid::GridSpec;
use crate::model::{EvalOptions, Model};
use crate::Result;

/// What a person chooses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Device {
    Gpu,
    Cpu,
}

/// An opened backend: it owns the GPU context where there is one (one per process, so its size
/// beside `Cpu` costs nothing).
#[allow(clippy::large_enum_variant)]
pub enum OpenBackend {
    Cpu,
    Gpu(GpuContext),
}

/// A backend to compute on, borrowed from an `OpenBackend` (or built from a context the caller
/// keeps).
#[derive(Clone, Copy)]
pub enum Backend<'a> {
    /// f64 on every core.
    Cpu,
    /// f32 through wgpu.
    Gpu(&'a GpuContext),
}

impl OpenBackend {
    /// Opens `device`: the GPU's first Vulkan adapter (an error saying how to get one where there
    /// is none), or the CPU.
    pub fn open(device: Device) -> Result<OpenBackend> {
        Ok(match device {
            Device::Cpu => OpenBackend::Cpu,
            Device::Gpu => OpenBackend::Gpu(GpuContext::new()?),
        })
    }

    pub fn backend(&self) -> Backend<'_> {
        match self {
            OpenBackend::Cpu => Backend::Cpu,
            OpenBackend::Gpu(ctx) => Backend::Gpu(ctx),
        }
    }

    pub fn gpu(&self) -> Option<&GpuContext> {
        match self {
            OpenBackend::Cpu => None,
            OpenBackend::Gpu(ctx) => Some(ctx),
        }
    }

    /// "cpu (f64, N threads)" or "gpu (f32, ADAPTER)".
    pub fn describe(&self) -> String {
        self.backend().describe()
    }
}

impl Backend<'_> {
    /// "cpu (f64, N threads)" or "gpu (f32, ADAPTER)".
    pub fn describe(self) -> String {
        match self {
            Backend::Cpu => format!("cpu (f64, {} threads)", rayon::current_num_threads()),
            Backend::Gpu(ctx) => format!("gpu (f32, {})", ctx.info.name),
        }
    }

    /// The solver that is faster and more accurate on this backend (`fit::DEFAULT_SOLVER` in f64,
    /// `gpu::fit::DEFAULT_SOLVER` in f32).
    pub fn default_solver(self) -> Solver {
        match self {
            Backend::Cpu => crate::fit::DEFAULT_SOLVER,
            Backend::Gpu(_) => crate::gpu::fit::DEFAULT_SOLVER,
        }
    }

    /// One fit of `data` at `design`: in f64 on the CPU, or as a batch of one in the GPU's f32
    /// kernel (scaled forms only).
    pub fn fit_one(self, design: &Design, data: Data<'_>, config: &FitConfig) -> Result<FitResult> {
        match self {
            Backend::Cpu => Ok(crate::fit::fit(design, data, config)),
            Backend::Gpu(_) if design.form == Form::Normalized => {
                Err(crate::Error::invalid("--backend gpu", "the normalized form is fitted on the CPU (--backend cpu)"))
            }
            Backend::Gpu(ctx) => {
                let values: Vec<f32> = data.values.iter().map(|&v| v as f32).collect();
                let weights: Option<Vec<f32>> = data.weights.map(|w| w.iter().map(|&w| w as f32).collect());
                let batch = crate::gpu::fit::Batch { n_fits: 1, values: &values, weights: weights.as_deref() };
                Ok(crate::gpu::fit::fit_batch(ctx, design, batch, config)?.remove(0))
            }
        }
    }

    /// The value of `model` at every row.
    pub fn evaluate(self, model: Model, opts: EvalOptions, rows: &[EvalRow]) -> Result<Vec<f64>> {
        match self {
            Backend::Cpu => Ok(crate::eval::evaluate_cpu(model, opts, rows)),
            Backend::Gpu(ctx) => EvalKernel::new(ctx)?.evaluate(ctx, model, opts, rows),
        }
    }

    /// Evaluates the grid tile by tile in flat order, handing each tile to `sink`, with at most
    /// `tile_len` values per tile (the backend's own size if None).
    pub fn grid_tiles(
        self,
        spec: &GridSpec,
        tile_len: Option<u64>,
        sink: impl FnMut(&[f32]) -> Result<()>,
    ) -> Result<()> {
        spec.validate()?;
        match self {
            Backend::Cpu => spec.cpu_tiles(tile_len, sink),
            Backend::Gpu(ctx) => GridKernel::new(ctx, spec)?.tiles(ctx, spec, tile_len, sink),
        }
    }
}
