//! A capture set fitted band by band, each band by its own call (a task of `tson.distributed`,
//! anywhere the set's folder is visible), and the bands assembled into one maps folder
//! (`tson_engine::maps::band`). What crosses the wire is paths and the bands' small JSON.

use std::path::PathBuf;

use pyo3::prelude::*;
use tson_engine::files::OutputFolder;
use tson_engine::maps::band::{assemble, fit_band, BandFit};

use crate::device;
use crate::errors::{invalid, OrPy};
use crate::sets::{folder_fit, model_choice, open_for_fit};

/// Fits the texel rows `first..end` of the set in `dir`, writing their maps to `file`; returns the
/// band's JSON (`BandFit`).
#[pyfunction]
#[pyo3(signature = (dir, first, end, file, rgb, model, backend, band_mib=512))]
pub fn fit_rows(
    py: Python<'_>,
    dir: PathBuf,
    first: usize,
    end: usize,
    file: PathBuf,
    rgb: bool,
    model: &str,
    backend: &str,
    band_mib: usize,
) -> PyResult<String> {
    let model = model_choice(model)?;
    let backend = device::backend(py, backend)?;
    if band_mib == 0 {
        return Err(invalid("band_mib", "must be at least 1"));
    }
    let fit = py
        .detach(|| {
            let set = open_for_fit(&dir, rgb)?;
            let request = folder_fit(model, rgb, backend);
            fit_band(&set, first..end, backend, &request, band_mib.saturating_mul(1 << 20), &file)
        })
        .or_py()?;
    Ok(serde_json::to_string(&fit).expect("a band serializes"))
}

/// Writes the maps folder `out` of the set in `dir` from its bands (a JSON list of `fit_rows`'s
/// results); returns the summary's JSON.
#[pyfunction]
#[pyo3(signature = (dir, bands, out, rgb, model, force=false))]
pub fn assemble_rows(
    py: Python<'_>,
    dir: PathBuf,
    bands: &str,
    out: PathBuf,
    rgb: bool,
    model: &str,
    force: bool,
) -> PyResult<String> {
    let model = model_choice(model)?;
    let fits: Vec<BandFit> =
        serde_json::from_str(bands).map_err(|e| invalid("bands", format!("not a list of band fits: {e}")))?;
    let summary = py
        .detach(|| {
            let set = open_for_fit(&dir, rgb)?;
            let inputs = [dir.as_path()];
            let out = OutputFolder { target: &out, kind: "maps", inputs: &inputs, force };
            assemble(&set, &fits, model, true, out)
        })
        .or_py()?;
    Ok(serde_json::to_string(&summary).expect("a summary serializes"))
}
