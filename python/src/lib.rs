//! `tson._tson`: the engine's calls for the `tson` Python package (python/tson), which shapes
//! the arguments (broadcasting, dtypes, layouts) and the results (objects, arrays) for NumPy.
//! Every call releases the GIL while it computes.

// A Python function's keyword arguments are its parameters: as many as the call has options.
#![allow(clippy::too_many_arguments)]

mod bands;
mod device;
mod errors;
mod eval;
mod export;
mod fit;
mod planning;
mod sets;

use pyo3::prelude::*;

#[pymodule]
fn _tson(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DIGEST_RULE", tson_engine::maps::provenance::DIGEST_RULE)?;
    m.add_function(wrap_pyfunction!(device::describe_backend, m)?)?;
    m.add_function(wrap_pyfunction!(eval::eval_rows, m)?)?;
    m.add_function(wrap_pyfunction!(eval::grid_values, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_points_json, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_batch, m)?)?;
    m.add_function(wrap_pyfunction!(fit::codes, m)?)?;
    m.add_function(wrap_pyfunction!(sets::capture_set_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(sets::capture_set_digest, m)?)?;
    m.add_function(wrap_pyfunction!(sets::capture_set_convert, m)?)?;
    m.add_function(wrap_pyfunction!(sets::capture_set_grid, m)?)?;
    m.add_function(wrap_pyfunction!(sets::capture_set_observations, m)?)?;
    m.add_function(wrap_pyfunction!(sets::fit_capture_set, m)?)?;
    m.add_function(wrap_pyfunction!(sets::maps_open, m)?)?;
    m.add_function(wrap_pyfunction!(sets::maps_save, m)?)?;
    m.add_function(wrap_pyfunction!(sets::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sets::render_maps, m)?)?;
    m.add_function(wrap_pyfunction!(sets::plan_json, m)?)?;
    m.add_function(wrap_pyfunction!(sets::plan_read, m)?)?;
    m.add_function(wrap_pyfunction!(planning::plan_next, m)?)?;
    m.add_function(wrap_pyfunction!(export::export_maps, m)?)?;
    m.add_function(wrap_pyfunction!(bands::fit_rows, m)?)?;
    m.add_function(wrap_pyfunction!(bands::assemble_rows, m)?)?;
    Ok(())
}
