//! `tson.fit_points` (one fit, the result as `tson fit-points` prints it) and `tson.fit_texels`
//! (a batch of fits without files: the GPU's batched LM or the CPU's f64 LM on every core).

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use tson_engine::backend::Backend;
use tson_engine::fit::rgb::{fit_rgb, RgbFitResult};
use tson_engine::fit::{
    self, lm, Data, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver, Status,
};
use tson_engine::geometry::direction;
use tson_engine::gpu::fit::colour::{fit_rgb_batch, fit_rgb_batch_masked, RgbBatch};
use tson_engine::gpu::fit::{self as gpu_fit, Batch, Order};

use crate::device;
use crate::errors::{invalid, OrPy};

/// How a fit is configured from Python; the names are the keyword arguments.
pub struct Settings {
    pub form: Form,
    pub config: FitConfig,
    pub backend: Backend<'static>,
}

pub fn settings(
    py: Python<'_>,
    model: &str,
    form: &str,
    brdf: bool,
    solver: Option<&str>,
    starts: Option<Vec<f64>>,
    sigma_min: f64,
    max_iterations: u32,
    interreflection: bool,
    refine: &str,
    backend: &str,
) -> PyResult<Settings> {
    let refine = match refine {
        "all" => Refine::AllStarts,
        "best" => Refine::BestStart,
        other => return Err(invalid("refine", format!("'all' or 'best', got {other:?}"))),
    };
    let model = ModelChoice::from_name(model).ok_or_else(|| {
        let names: Vec<&str> = ModelChoice::ALL.iter().map(|m| m.name()).collect();
        invalid("model", format!("one of {}, got {model:?}", names.join(", ")))
    })?;
    let form = match (form, brdf) {
        ("scaled", false) => Form::Scaled,
        ("scaled", true) => Form::ScaledBrdf,
        ("normalized", false) => Form::Normalized,
        ("normalized", true) => {
            return Err(invalid("brdf", "applies to form='scaled' only (the normalized form is a ratio)"));
        }
        (other, _) => return Err(invalid("form", format!("'scaled' or 'normalized', got {other:?}"))),
    };
    let backend = device::backend(py, backend)?;
    let solver = match solver {
        Some(name) => {
            Solver::from_name(name).ok_or_else(|| invalid("solver", format!("'separable' or 'plain', got {name:?}")))?
        }
        None => backend.default_solver(),
    };
    let config = FitConfig {
        form,
        model,
        solver,
        sigma_starts: starts.unwrap_or_else(|| fit::DEFAULT_SIGMA_STARTS.to_vec()),
        sigma_min,
        max_iterations,
        interreflection,
        refine,
        ..Default::default()
    };
    config.check().or_py()?;
    Ok(Settings { form, config, backend })
}

/// The (light, view) pairs of `directions`, an (m, 4) array of θi, φi, θr, φr in degrees.
pub fn pairs_of(directions: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<(glam::DVec3, glam::DVec3)>> {
    let shape = directions.shape();
    if shape[1] != 4 {
        return Err(invalid("directions", format!("must have shape (n_obs, 4): θi, φi, θr, φr; got {shape:?}")));
    }
    let d = directions.as_array();
    let mut pairs = Vec::with_capacity(shape[0]);
    for j in 0..shape[0] {
        let row = [d[[j, 0]], d[[j, 1]], d[[j, 2]], d[[j, 3]]];
        for (c, name) in ["θi", "φi", "θr", "φr"].iter().enumerate() {
            let ok = if c % 2 == 0 { (0.0..=90.0).contains(&row[c]) } else { row[c].abs() <= 360.0 };
            if !ok {
                let range = if c % 2 == 0 { "[0°, 90°]" } else { "[−360°, 360°]" };
                return Err(invalid(&format!("directions[{j}]"), format!("{name} = {}° is outside {range}", row[c])));
            }
        }
        let [ti, pi, tr, pr] = row.map(f64::to_radians);
        pairs.push((direction(ti, pi), direction(tr, pr)));
    }
    Ok(pairs)
}

/// Refuses a weight that is negative or not finite, naming it by `field(index)`.
fn check_weights<T: Copy + Into<f64>>(weights: Option<&[T]>, field: impl Fn(usize) -> String) -> PyResult<()> {
    let bad =
        weights.and_then(|w| w.iter().map(|&w| w.into()).enumerate().find(|(_, w)| !(*w >= 0.0 && w.is_finite())));
    match bad {
        Some((i, w)) => Err(invalid(&field(i), format!("must be finite and ≥ 0, got {w}"))),
        None => Ok(()),
    }
}

/// One fit; returns the result as JSON (the fields `tson fit-points` prints).
#[pyfunction]
pub fn fit_points_json(
    py: Python<'_>,
    directions: PyReadonlyArray2<'_, f64>,
    values: PyReadonlyArray1<'_, f64>,
    weights: Option<PyReadonlyArray1<'_, f64>>,
    model: &str,
    form: &str,
    brdf: bool,
    solver: Option<&str>,
    starts: Option<Vec<f64>>,
    sigma_min: f64,
    max_iterations: u32,
    interreflection: bool,
    refine: &str,
    backend: &str,
) -> PyResult<String> {
    let s =
        settings(py, model, form, brdf, solver, starts, sigma_min, max_iterations, interreflection, refine, backend)?;
    let pairs = pairs_of(&directions)?;
    let values = values.as_slice()?;
    let weights = weights.as_ref().map(|w| w.as_slice()).transpose()?;
    if values.len() != pairs.len() || weights.is_some_and(|w| w.len() != pairs.len()) {
        return Err(invalid("values", format!("expected {} values (and weights), one per direction", pairs.len())));
    }
    check_weights(weights, |i| format!("weights[{i}]"))?;
    let design = Design::new(&pairs, s.form, s.config.interreflection);
    let data = Data { values, weights };
    let result = py.detach(|| s.backend.fit_one(&design, data, &s.config)).or_py()?;
    if result.status == Status::InvalidInput {
        let n_valid = (0..values.len()).filter(|&j| data.weight(j) > 0.0).count();
        let p = match s.config.model {
            ModelChoice::Fixed(m) => m.n_params(s.form),
            ModelChoice::Auto => 1,
        };
        return Err(invalid(
            "values",
            format!("{n_valid} finite observations with weight > 0; the model has {p} parameters"),
        ));
    }
    let starts: Vec<serde_json::Value> = lm::starts(&design, data, result.model, &s.config)
        .into_iter()
        .map(|[sigma, k, scale]| serde_json::json!({"sigma": sigma, "k": k, "scale": scale}))
        .collect();
    let mut out = serde_json::to_value(&result).expect("a result serializes");
    let extra = serde_json::json!({
        "form": s.form, "solver": s.config.solver, "starts": starts, "backend": s.backend.describe(),
        "n_observations": values.len(),
    });
    if let (Some(o), Some(e)) = (out.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    Ok(out.to_string())
}

fn nan_stderr(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// A layer of results being gathered: one value a fit, pushed in one pass over the results (each
/// result is a few hundred bytes, so a pass per layer would read them all a dozen times).
struct Layer<T>(&'static str, Vec<T>);

impl<T: numpy::Element> Layer<T> {
    fn new(name: &'static str, n: usize) -> Layer<T> {
        Layer(name, Vec::with_capacity(n))
    }
    fn put(self, py: Python<'_>, out: &Bound<'_, PyDict>) -> PyResult<()> {
        out.set_item(self.0, self.1.into_pyarray(py))
    }
    /// As an `n × width` array (the values pushed row by row).
    fn put_rows(self, py: Python<'_>, out: &Bound<'_, PyDict>, width: usize) -> PyResult<()> {
        let n = self.1.len() / width;
        out.set_item(self.0, Array2::from_shape_vec((n, width), self.1).expect("n × width").into_pyarray(py))
    }
}

/// The layers of grey results, as NumPy arrays in a dict.
fn grey_layers<'py>(py: Python<'py>, results: Vec<FitResult>) -> PyResult<Bound<'py, PyDict>> {
    let n = results.len();
    let f = |name| Layer::<f64>::new(name, n);
    let [mut sigma, mut k, mut scale, mut albedo, mut cost, mut rms, mut bic, mut sigma_se, mut k_se, mut scale_se] =
        ["sigma", "k", "scale", "albedo", "cost", "rms", "bic", "sigma_stderr", "k_stderr", "scale_stderr"].map(f);
    let (mut status, mut model) = (Layer::<u8>::new("status", n), Layer::<u8>::new("model", n));
    let (mut iterations, mut n_valid) = (Layer::<u32>::new("iterations", n), Layer::<u32>::new("n_valid", n));
    let mut covariance = Layer::<f64>::new("covariance", 9 * n);
    for r in &results {
        sigma.1.push(r.sigma);
        k.1.push(r.k);
        scale.1.push(r.scale);
        albedo.1.push(r.scale * (1.0 - r.k));
        cost.1.push(r.cost);
        rms.1.push(r.rms);
        bic.1.push(r.bic);
        sigma_se.1.push(nan_stderr(r.stderr.sigma));
        k_se.1.push(nan_stderr(r.stderr.k));
        scale_se.1.push(nan_stderr(r.stderr.scale));
        status.1.push(r.status.code() as u8);
        model.1.push(r.model.code() as u8);
        iterations.1.push(r.iterations);
        n_valid.1.push(r.n_valid as u32);
        covariance.1.extend(r.covariance.unwrap_or([[f64::NAN; 3]; 3]).into_iter().flatten());
    }
    drop(results);
    let out = PyDict::new(py);
    for layer in [sigma, k, scale, albedo, cost, rms, bic, sigma_se, k_se, scale_se] {
        layer.put(py, &out)?;
    }
    status.put(py, &out)?;
    model.put(py, &out)?;
    iterations.put(py, &out)?;
    n_valid.put(py, &out)?;
    let covariance = Array3::from_shape_vec((n, 3, 3), covariance.1).expect("n × 3 × 3");
    out.set_item("covariance", covariance.into_pyarray(py))?;
    Ok(out)
}

/// The layers of colour results, as NumPy arrays in a dict.
fn colour_layers<'py>(py: Python<'py>, results: Vec<RgbFitResult>) -> PyResult<Bound<'py, PyDict>> {
    let n = results.len();
    let f = |name| Layer::<f64>::new(name, n);
    let [mut sigma, mut specular, mut cost, mut rms, mut bic, mut sigma_se, mut specular_se] =
        ["sigma", "specular", "cost", "rms", "bic", "sigma_stderr", "specular_stderr"].map(f);
    let g = |name| Layer::<f64>::new(name, 3 * n);
    let [mut albedo, mut k, mut albedo_se] = ["albedo", "k", "albedo_stderr"].map(g);
    let (mut status, mut model) = (Layer::<u8>::new("status", n), Layer::<u8>::new("model", n));
    let (mut iterations, mut n_valid) = (Layer::<u32>::new("iterations", n), Layer::<u32>::new("n_valid", n));
    for r in &results {
        sigma.1.push(r.sigma);
        specular.1.push(r.specular);
        cost.1.push(r.cost);
        rms.1.push(r.rms);
        bic.1.push(r.bic);
        sigma_se.1.push(nan_stderr(r.stderr.sigma));
        specular_se.1.push(nan_stderr(r.stderr.specular));
        albedo.1.extend(r.albedo);
        k.1.extend(r.k);
        albedo_se.1.extend(r.stderr.albedo.map(nan_stderr));
        status.1.push(r.status.code() as u8);
        model.1.push(r.model.code() as u8);
        iterations.1.push(r.iterations);
        n_valid.1.push(r.n_valid as u32);
    }
    drop(results);
    let out = PyDict::new(py);
    sigma.put(py, &out)?;
    specular.put(py, &out)?;
    albedo.put_rows(py, &out, 3)?;
    k.put_rows(py, &out, 3)?;
    for layer in [cost, rms, bic, sigma_se, specular_se] {
        layer.put(py, &out)?;
    }
    albedo_se.put_rows(py, &out, 3)?;
    status.put(py, &out)?;
    model.put(py, &out)?;
    iterations.put(py, &out)?;
    n_valid.put(py, &out)?;
    Ok(out)
}

/// A batch of fits. `values` is float32, observation-major (`channels` blocks, 1 or 3 for colour, of
/// `n_obs` rows of `n_fits` values: how a Fortran-ordered (n_fits, n_obs[, 3]) array lies, read in
/// place) or, with `fit_major`, as a C-ordered (n_fits, n_obs[, 3]) array lies (read in place too;
/// reordered here on every core where there are weights); `weights` the same layout or None (then
/// a value that is not finite is a masked observation). `directions` (n_obs, 4) in degrees.
#[pyfunction]
pub fn fit_batch<'py>(
    py: Python<'py>,
    values: PyReadonlyArray1<'py, f32>,
    weights: Option<PyReadonlyArray1<'py, f32>>,
    fit_major: bool,
    n_fits: usize,
    channels: usize,
    directions: PyReadonlyArray2<'py, f64>,
    model: &str,
    brdf: bool,
    solver: Option<&str>,
    starts: Option<Vec<f64>>,
    sigma_min: f64,
    max_iterations: u32,
    interreflection: bool,
    refine: &str,
    backend: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let s = settings(
        py,
        model,
        "scaled",
        brdf,
        solver,
        starts,
        sigma_min,
        max_iterations,
        interreflection,
        refine,
        backend,
    )?;
    let pairs = pairs_of(&directions)?;
    let m = pairs.len();
    if channels != 1 && channels != 3 {
        return Err(invalid("values", format!("1 or 3 channels, got {channels}")));
    }
    let (values, weights) = (values.as_slice()?, weights.as_ref().map(|w| w.as_slice()).transpose()?);
    let expected = channels * m * n_fits;
    if m == 0 || values.len() != expected || weights.is_some_and(|w| w.len() != expected) {
        return Err(invalid("values", format!("expected {n_fits} fits × {m} observations × {channels} channels")));
    }
    // Without weights the uploads read a C-ordered array where it lies; the weighted kernels
    // read observation-major arrays only, so values and weights are reordered for them.
    let reorder = fit_major && weights.is_some();
    let reordered = |v: &[f32]| py.detach(|| gpu_fit::observation_major_channels(v, m, channels));
    let (owned_values, owned_weights) =
        if reorder { (Some(reordered(values)), weights.map(reordered)) } else { (None, None) };
    let values = owned_values.as_deref().unwrap_or(values);
    let weights = owned_weights.as_deref().or(weights);
    let order =
        if fit_major && !reorder { Order::FitMajor { rows: channels * m, channels } } else { Order::ObservationMajor };
    check_weights(weights, |i| format!("weights (element {i} of the observation-major batch)"))?;
    let design = Design::new(&pairs, s.form, s.config.interreflection);
    let config = &s.config;
    // The CPU's column of one fit, in f64: weights as given, or 0 where a value is masked.
    let column = |c: usize, i: usize| -> (Vec<f64>, Vec<f64>) {
        (0..m)
            .map(|j| {
                let at = order.at(c * m + j, i, n_fits);
                let v = values[at];
                let w = weights.map_or(if v.is_finite() { 1.0 } else { 0.0 }, |w| w[at] as f64);
                (if w > 0.0 || v.is_finite() { v as f64 } else { 0.0 }, w)
            })
            .unzip()
    };
    if channels == 1 {
        let results: Vec<FitResult> = py
            .detach(|| match s.backend {
                Backend::Gpu(ctx) => match weights {
                    None => gpu_fit::fit_batch_masked(ctx, &design, n_fits, values, order, None, config, &|r| r),
                    Some(_) => gpu_fit::fit_batch(ctx, &design, Batch { n_fits, values, weights }, config),
                },
                Backend::Cpu => Ok((0..n_fits)
                    .into_par_iter()
                    .map(|i| {
                        let (y, w) = column(0, i);
                        fit::fit(&design, Data { values: &y, weights: Some(&w) }, config)
                    })
                    .collect()),
            })
            .or_py()?;
        grey_layers(py, results)
    } else {
        let results: Vec<RgbFitResult> = py
            .detach(|| match s.backend {
                Backend::Gpu(ctx) => match weights {
                    None => fit_rgb_batch_masked(ctx, &design, n_fits, values, order, None, config, &|r| r),
                    Some(_) => fit_rgb_batch(ctx, &design, RgbBatch { n_fits, values, weights }, config),
                },
                Backend::Cpu => Ok((0..n_fits)
                    .into_par_iter()
                    .map(|i| {
                        let [(y0, w0), (y1, w1), (y2, w2)] = [0, 1, 2].map(|c| column(c, i));
                        let (y, w) = ([y0, y1, y2], [w0, w1, w2]);
                        let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: Some(&w[c]) });
                        fit_rgb(&design, &data, config)
                    })
                    .collect()),
            })
            .or_py()?;
        colour_layers(py, results)
    }
}

/// The names of the status and model codes, for the Python side's readers.
#[pyfunction]
pub fn codes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let status = PyDict::new(py);
    for s in Status::ALL {
        status.set_item(s.code(), s.name())?;
    }
    let model = PyDict::new(py);
    for m in [FitModel::Lambert, FitModel::OrenNayar, FitModel::Tson] {
        model.set_item(m.code(), m.name())?;
    }
    out.set_item("status", status)?;
    out.set_item("model", model)?;
    Ok(out)
}
