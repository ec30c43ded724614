//! `--backend cpu|gpu`, shared by every command that computes.

use clap::ValueEnum;
use tson_engine::gpu::GpuContext;

use crate::error::CliResult;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// f32 on the GPU through wgpu (Vulkan; lavapipe without a GPU).
    Gpu,
    /// f64 on every CPU core.
    Cpu,
}

/// The opened backend: owns the GPU context when there is one.
pub enum Opened {
    Cpu,
    Gpu(GpuContext),
}

impl Opened {
    pub fn open(arg: BackendArg, verbose: bool) -> CliResult<Opened> {
        match arg {
            BackendArg::Cpu => Ok(Opened::Cpu),
            BackendArg::Gpu => {
                let ctx = GpuContext::new()?;
                if verbose {
                    eprintln!("tson: adapter: {}", ctx.describe());
                }
                Ok(Opened::Gpu(ctx))
            }
        }
    }

    pub fn backend(&self) -> tson_engine::eval::Backend<'_> {
        match self {
            Opened::Cpu => tson_engine::eval::Backend::Cpu,
            Opened::Gpu(ctx) => tson_engine::eval::Backend::Gpu(ctx),
        }
    }

    pub fn gpu(&self) -> Option<&GpuContext> {
        match self {
            Opened::Cpu => None,
            Opened::Gpu(ctx) => Some(ctx),
        }
    }

    /// "cpu (f64, N threads)" or "gpu (adapter …)".
    pub fn describe(&self) -> String {
        match self {
            Opened::Cpu => format!("cpu (f64, {} threads)", rayon::current_num_threads()),
            Opened::Gpu(ctx) => format!("gpu (f32, {})", ctx.info.name),
        }
    }
}
