//! Capture sets, maps and what is made of them: `tson.CaptureSet`, `tson.fit`, `tson.Maps`,
//! `tson.simulate`, `tson.render`, `tson.plan`. Files go through the engine's own readers and
//! writers (the same as the command line's); what crosses into Python is JSON for the small
//! typed files and NumPy arrays for pixels and layers.

use std::path::PathBuf;

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyList;
use tson_engine::backend::Backend;
use tson_engine::capture::convert::convert_to_openexr;
use tson_engine::capture::{CaptureSet, Manifest};
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, ModelChoice, Refine};
use tson_engine::geometry::Angles;
use tson_engine::gpu::render::{render, Output, Scene};
use tson_engine::maps::fit::{fit_in_memory, load_for_fit, FittedSet, FolderFit};
use tson_engine::maps::summary::Summary;
use tson_engine::maps::{provenance, Maps, MAPS_FILE};
use tson_engine::observations::{Bands, Channels};
use tson_engine::plan::Plan;
use tson_engine::simulate::{simulate_into, Preset, SimulateOptions};

use crate::device;
use crate::errors::{invalid, OrPy};

/// The manifest of the capture set in `dir` as JSON, after the engine's checks.
#[pyfunction]
pub fn capture_set_manifest(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    let set = py.detach(|| CaptureSet::open(&dir)).or_py()?;
    Ok(serde_json::to_string(&set.manifest).expect("a manifest serializes"))
}

/// The digest of the capture set in `dir` (`DIGEST_RULE`), from its manifest and the files it
/// names, without opening the images.
#[pyfunction]
pub fn capture_set_digest(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    py.detach(|| provenance::manifest_sha256(&dir, &Manifest::read(&dir)?)).or_py()
}

/// The set in `dir` written as OpenEXR into `out` (`capture::convert`); returns the files written.
#[pyfunction]
pub fn capture_set_convert(py: Python<'_>, dir: PathBuf, out: PathBuf, force: bool) -> PyResult<usize> {
    py.detach(|| {
        let set = CaptureSet::open(&dir)?;
        let inputs = [dir.as_path()];
        convert_to_openexr(&set, OutputFolder { target: &out, kind: "captures", inputs: &inputs, force })
    })
    .map(|done| done.files)
    .or_py()
}

/// (width, height, channels) of the set's images, each image's header read and checked.
#[pyfunction]
pub fn capture_set_grid(py: Python<'_>, dir: PathBuf) -> PyResult<(usize, usize, usize)> {
    py.detach(|| CaptureSet::open(&dir)?.grid()).or_py()
}

/// Every image decoded: (values, width, height, channels, captures). `values` observation-major
/// float32 (channel blocks of rows of texels), masked samples +inf (saturated), −inf (black), NaN
/// (missing); luminance only unless `rgb`.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn capture_set_observations(
    py: Python<'_>,
    dir: PathBuf,
    rgb: bool,
) -> PyResult<(Bound<'_, PyArray1<f32>>, usize, usize, usize, usize)> {
    let pixels = py
        .detach(|| {
            let set = CaptureSet::open(&dir)?;
            let keep = if rgb { Channels::AsStored } else { Channels::Luminance };
            Bands::load_channels(&set, keep, usize::MAX, &|_| {})?.band(0)
        })
        .or_py()?;
    let (w, h, c, m) = (pixels.width, pixels.height, pixels.channels, pixels.captures);
    Ok((pixels.values.into_pyarray(py), w, h, c, m))
}

/// How `tson fit` fits a set into a maps folder (the backend's default solver, previews on).
pub(crate) fn folder_fit(model: ModelChoice, rgb: bool, backend: Backend<'_>) -> FolderFit {
    let config = FitConfig { model, solver: backend.default_solver(), refine: Refine::BestStart, ..Default::default() };
    // The Python process's own command line: the script that asked for the fit.
    let command_line = std::env::args().collect();
    FolderFit { config, rgb, model: model.name().into(), previews: true, command_line }
}

/// A capture set opened for a fit, refused where `rgb` asks for colour the images lack.
pub(crate) fn open_for_fit(dir: &std::path::Path, rgb: bool) -> tson_engine::Result<CaptureSet> {
    let set = CaptureSet::open(dir)?;
    if rgb && set.grid()?.2 != 3 {
        return Err(tson_engine::Error::invalid("rgb", format!("the images of {} are gray", dir.display())));
    }
    Ok(set)
}

pub(crate) fn model_choice(model: &str) -> PyResult<ModelChoice> {
    ModelChoice::from_name(model).ok_or_else(|| {
        let names: Vec<&str> = ModelChoice::ALL.iter().map(|m| m.name()).collect();
        invalid("model", format!("one of {}, got {model:?}", names.join(", ")))
    })
}

/// Layers as (name, width × height float32 array) pairs.
fn layers_to_py<'py>(py: Python<'py>, maps: Maps) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for (name, values) in maps.layers {
        list.append((name, values.into_pyarray(py)))?;
    }
    Ok(list)
}

/// Fits the capture set in `dir`; with `out`, writes the maps folder there (as `tson fit`).
/// Returns (width, height, layers, summary JSON).
#[pyfunction]
#[pyo3(signature = (dir, rgb, model, backend, out=None, force=false, band_mib=512))]
#[allow(clippy::type_complexity)]
pub fn fit_capture_set<'py>(
    py: Python<'py>,
    dir: PathBuf,
    rgb: bool,
    model: &str,
    backend: &str,
    out: Option<PathBuf>,
    force: bool,
    band_mib: usize,
) -> PyResult<(usize, usize, Bound<'py, PyList>, String)> {
    let model = model_choice(model)?;
    let backend = device::backend(py, backend)?;
    if band_mib == 0 {
        return Err(invalid("band_mib", "must be at least 1"));
    }
    let started = std::time::Instant::now();
    let fitted: FittedSet = py
        .detach(|| {
            let set = open_for_fit(&dir, rgb)?;
            let inputs = [dir.as_path()];
            let folder = out.as_deref().map(|target| OutputFolder { target, kind: "maps", inputs: &inputs, force });
            if let Some(folder) = folder {
                folder.check()?;
            }
            let request = folder_fit(model, rgb, backend);
            let bands = load_for_fit(&set, backend, &request, band_mib.saturating_mul(1 << 20), &|_| {})?;
            let fitted = fit_in_memory(&set, &bands, backend, &request, started.elapsed().as_secs_f64(), &|_| {})?;
            match folder {
                Some(folder) => {
                    let maps = fitted.maps.clone();
                    let summary = fitted.write(folder, request.previews)?;
                    Ok(FittedSet { maps, summary })
                }
                None => Ok(fitted),
            }
        })
        .or_py()?;
    let summary = serde_json::to_string(&fitted.summary).expect("a summary serializes");
    let (w, h) = (fitted.maps.width, fitted.maps.height);
    Ok((w, h, layers_to_py(py, fitted.maps)?, summary))
}

/// The maps folder `dir` (or a maps.exr): (width, height, layers, summary JSON or None).
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn maps_open(py: Python<'_>, dir: PathBuf) -> PyResult<(usize, usize, Bound<'_, PyList>, Option<String>)> {
    let (maps, summary) = py
        .detach(|| {
            let (exr, folder) =
                if dir.is_dir() { (dir.join(MAPS_FILE), Some(dir.clone())) } else { (dir.clone(), None) };
            let maps = Maps::read_exr(&exr)?;
            let summary = match folder {
                Some(folder) if folder.join(tson_engine::maps::summary::SUMMARY).exists() => {
                    let mut s = Summary::read(&folder)?;
                    // Absolute, so that the summary still finds its capture set wherever it is saved.
                    if let Ok(abs) = std::fs::canonicalize(folder.join(&s.captures)) {
                        s.captures = abs;
                    }
                    Some(s)
                }
                _ => None,
            };
            Ok::<_, tson_engine::Error>((maps, summary))
        })
        .or_py()?;
    let summary = summary.map(|s| serde_json::to_string(&s).expect("a summary serializes"));
    let (w, h) = (maps.width, maps.height);
    Ok((w, h, layers_to_py(py, maps)?, summary))
}

/// Writes a maps folder `dir`: maps.exr from the layers, the previews, and summary.json.
#[pyfunction]
#[pyo3(signature = (dir, width, height, layers, summary, previews=true, force=false))]
pub fn maps_save(
    py: Python<'_>,
    dir: PathBuf,
    width: usize,
    height: usize,
    layers: Vec<(String, PyReadonlyArray1<'_, f32>)>,
    summary: &str,
    previews: bool,
    force: bool,
) -> PyResult<()> {
    let summary: Summary = serde_json::from_str(summary).map_err(|e| invalid("summary", e))?;
    let mut maps = Maps::new(width, height);
    for (name, values) in &layers {
        let values = values.as_slice()?;
        if values.len() != width * height {
            return Err(invalid(&format!("layer {name:?}"), format!("{} values for {width} × {height}", values.len())));
        }
        maps.push(name, values.to_vec());
    }
    let captures = summary.captures.clone();
    py.detach(|| {
        let inputs = [captures.as_path()];
        let out = OutputFolder { target: &dir, kind: "maps", inputs: &inputs, force };
        FittedSet { maps, summary }.write(out, previews).map(drop)
    })
    .or_py()
}

/// A simulated capture set written to `out`.
#[pyfunction]
#[pyo3(signature = (out, preset, size, noise, seed, bits, views=None, unsaturated=false, force=false))]
pub fn simulate(
    py: Python<'_>,
    out: PathBuf,
    preset: &str,
    size: usize,
    noise: f64,
    seed: u64,
    bits: u8,
    views: Option<Vec<tson_engine::plan::CaptureDegrees>>,
    unsaturated: bool,
    force: bool,
) -> PyResult<()> {
    let preset = Preset::ALL.into_iter().find(|p| p.name() == preset).ok_or_else(|| {
        let names: Vec<&str> = Preset::ALL.iter().map(|p| p.name()).collect();
        invalid("preset", format!("one of {}, got {preset:?}", names.join(", ")))
    })?;
    let options = SimulateOptions {
        preset,
        size,
        views: views.unwrap_or_else(tson_engine::plan::paper69_degrees),
        noise,
        seed,
        bits,
        unrectified: false,
        near_field: Default::default(),
        unsaturated,
        camera: Default::default(),
    };
    py.detach(|| simulate_into(OutputFolder { target: &out, kind: "captures", inputs: &[], force }, &options)).or_py()
}

/// The maps relit: (height, width, 3) float32, sRGB display values in [0, 1] or, with `linear`,
/// linear radiance × exposure. Directions (θ, φ) in degrees; distances and size in mm.
#[pyfunction]
#[pyo3(signature = (width, height, layers, light, view, exposure, size_mm, light_distance=None, camera_distance=None, linear=false))]
pub fn render_maps<'py>(
    py: Python<'py>,
    width: usize,
    height: usize,
    layers: Vec<(String, PyReadonlyArray1<'py, f32>)>,
    light: (f64, f64),
    view: (f64, f64),
    exposure: f64,
    size_mm: (f64, f64),
    light_distance: Option<f64>,
    camera_distance: Option<f64>,
    linear: bool,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    for (name, (theta, phi)) in [("light", light), ("view", view)] {
        if !(0.0..=90.0).contains(&theta) || !(phi.abs() <= 360.0) {
            return Err(invalid(name, format!("({theta}°, {phi}°): θ must lie in [0°, 90°], φ in [−360°, 360°]")));
        }
    }
    if !(exposure.is_finite() && exposure > 0.0) {
        return Err(invalid("exposure", format!("must be positive, got {exposure}")));
    }
    let half_diagonal = 0.5 * size_mm.0.hypot(size_mm.1);
    for (name, d) in [("light_distance", light_distance), ("camera_distance", camera_distance)] {
        if d.is_some_and(|d| !(d.is_finite() && d > half_diagonal)) {
            return Err(invalid(
                name,
                format!(
                    "{} mm is within the sample (must exceed its half diagonal, {half_diagonal:.1} mm)",
                    d.unwrap_or(0.0)
                ),
            ));
        }
    }
    let mut maps = Maps::new(width, height);
    for (name, values) in &layers {
        maps.push(name, values.as_slice()?.to_vec());
    }
    let texels = tson_engine::relight::texels(&maps).or_py()?;
    let ctx = device::gpu_device(py)?;
    let a = |(theta, phi): (f64, f64)| Angles { theta, phi }.direction();
    let scene = Scene {
        light: a(light),
        view: a(view),
        light_distance_mm: light_distance,
        camera_distance_mm: camera_distance,
        size_mm,
        grid: (width, height),
    };
    let output = if linear { Output::Linear } else { Output::Display };
    let pixels = py.detach(|| render(ctx, &texels, &scene, exposure, output)).or_py()?;
    let flat: Vec<f32> = pixels.into_iter().flatten().collect();
    Ok(Array3::from_shape_vec((height, width, 3), flat).expect("height × width × 3").into_pyarray(py))
}

/// A plan as JSON: the paper's (`faces` None) or an equal-area one of `faces` at `incident`.
#[pyfunction]
#[pyo3(signature = (faces=None, incident=None))]
pub fn plan_json(faces: Option<usize>, incident: Option<Vec<(f64, f64)>>) -> PyResult<String> {
    let plan = match faces {
        None => Plan::paper(),
        Some(n) => {
            let incident =
                incident.unwrap_or_else(|| Plan::paper().incident.iter().map(|a| (a.theta, a.phi)).collect());
            Plan::equal_area(n, &incident).or_py()?
        }
    };
    Ok(plan.to_json())
}

/// The plan file at `path` as JSON, after the engine's checks.
#[pyfunction]
pub fn plan_read(path: PathBuf) -> PyResult<String> {
    Ok(Plan::read(&path).or_py()?.to_json())
}
