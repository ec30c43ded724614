//! `--backend cpu|gpu`, shared by every command that computes: the flag, and opening it with the
//! adapter reported under `--verbose`.

use clap::ValueEnum;
use tson_engine::backend::{Device, OpenBackend};

use crate::error::CliResult;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// f32 on the GPU through wgpu (Vulkan; lavapipe without a GPU).
    Gpu,
    /// f64 on every CPU core.
    Cpu,
}

impl From<BackendArg> for Device {
    fn from(b: BackendArg) -> Device {
        match b {
            BackendArg::Gpu => Device::Gpu,
            BackendArg::Cpu => Device::Cpu,
        }
    }
}

/// Opens the backend `arg` names.
pub fn open(arg: BackendArg, verbose: bool) -> CliResult<OpenBackend> {
    let opened = OpenBackend::open(arg.into())?;
    report_adapter(&opened, verbose);
    Ok(opened)
}

/// Names the adapter on standard error under `--verbose`.
pub fn report_adapter(opened: &OpenBackend, verbose: bool) {
    if let (true, Some(ctx)) = (verbose, opened.gpu()) {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
}
