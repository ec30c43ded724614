//! The backend a call runs on. One GPU device per process, opened at the first GPU call and never
//! dropped: Mesa's software drivers can crash at exit when a wgpu instance is dropped late, and a
//! static is never dropped. A device does not survive `fork`, so a process forked after opening it
//! is told to use the `spawn` or `forkserver` start method.

use std::sync::OnceLock;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use tson_engine::backend::Backend;
use tson_engine::gpu::GpuContext;

/// The device (or why there is none) and the process that opened it.
static GPU: OnceLock<(u32, Result<GpuContext, String>)> = OnceLock::new();

fn gpu() -> PyResult<&'static GpuContext> {
    let (pid, opened) = GPU.get_or_init(|| (std::process::id(), GpuContext::new().map_err(|e| e.to_string())));
    if *pid != std::process::id() {
        return Err(PyRuntimeError::new_err(
            "the GPU device was opened before this process was forked, and a device does not survive fork: \
             start worker processes with multiprocessing's 'spawn' or 'forkserver' method, or use backend='cpu'",
        ));
    }
    opened.as_ref().map_err(|why| PyRuntimeError::new_err(format!("{why} (backend='cpu' works without a GPU)")))
}

/// The backend named `name` ("gpu" or "cpu"), opening the device at its first use.
pub fn backend(py: Python<'_>, name: &str) -> PyResult<Backend<'static>> {
    match name {
        "cpu" => Ok(Backend::Cpu),
        "gpu" => py.detach(gpu).map(Backend::Gpu),
        other => Err(PyValueError::new_err(format!("backend: 'gpu' or 'cpu', got {other:?}"))),
    }
}

/// The GPU device itself, for the calls that only draw on it.
pub fn gpu_device(py: Python<'_>) -> PyResult<&'static GpuContext> {
    py.detach(gpu)
}

/// One line naming the backend, as `tson` commands print it.
#[pyfunction]
pub fn describe_backend(py: Python<'_>, backend: &str) -> PyResult<String> {
    Ok(self::backend(py, backend)?.describe())
}
