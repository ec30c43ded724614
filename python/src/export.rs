//! `tson.export`: a maps folder written for another renderer, as `tson export` writes it.

use std::path::PathBuf;

use pyo3::prelude::*;
use tson_engine::export::{export_fitted, export_mitsuba, ExportView, Fitted};
use tson_engine::files::OutputFolder;
use tson_engine::geometry::Angles;
use tson_engine::maps::{Maps, MAPS_FILE};

use crate::device;
use crate::errors::{invalid, OrPy};

/// Exports `maps` (a maps folder or its maps.exr) to `to` (mitsuba, gltf, materialx, blender)
/// into `out`; `light` and `view` ((θ, φ) in degrees) set the Mitsuba scene. Returns the files
/// written and, for the fitted targets, export.json's text.
#[pyfunction]
#[pyo3(signature = (maps, to, out, light, view, force=false, backend="gpu"))]
pub fn export_maps(
    py: Python<'_>,
    maps: PathBuf,
    to: &str,
    out: PathBuf,
    light: (f64, f64),
    view: (f64, f64),
    force: bool,
    backend: &str,
) -> PyResult<(Vec<String>, Option<String>)> {
    let fitted = match to {
        "mitsuba" => None,
        "gltf" => Some(Fitted::Gltf),
        "materialx" => Some(Fitted::MaterialX),
        "blender" => Some(Fitted::Blender),
        other => return Err(invalid("to", format!("`{other}` is not mitsuba, gltf, materialx or blender"))),
    };
    for (name, (theta, phi)) in [("light", light), ("view", view)] {
        if !(0.0..=90.0).contains(&theta) || !(phi.abs() <= 360.0) {
            return Err(invalid(name, format!("({theta}, {phi}) is not (θ, φ) in degrees with θ in [0, 90]")));
        }
    }
    if view.0 >= 90.0 {
        return Err(invalid("view", format!("θ = {}° sees the sample edge-on; choose θ below 90°", view.0)));
    }
    if !matches!(backend, "gpu" | "cpu") {
        return Err(invalid("backend", format!("'gpu' or 'cpu', got {backend:?}")));
    }
    // Only the fitted targets compute; the Mitsuba export opens no device.
    let backend = match fitted {
        Some(_) => Some(device::backend(py, backend)?),
        None => None,
    };
    py.detach(|| {
        let path = if maps.is_dir() { maps.join(MAPS_FILE) } else { maps.clone() };
        let m = Maps::read_exr(&path)?;
        let inputs = [maps.as_path()];
        let target = OutputFolder { target: &out, kind: "export", inputs: &inputs, force };
        let a = |(theta, phi): (f64, f64)| Angles { theta, phi }.direction();
        match fitted {
            None => {
                let e = export_mitsuba(&path, &m, &ExportView { light: a(light), view: a(view) }, target)?;
                Ok((e.files, None))
            }
            Some(f) => {
                let backend = backend.expect("opened for a fitted target");
                let (e, summary) = export_fitted(f, backend, &path, &m, target)?;
                Ok((e.files, Some(serde_json::to_string(&summary).expect("a summary serializes"))))
            }
        }
    })
    .or_py()
}
