//! `tson.eval` and `tson.grid`: the model at given directions, and over a dense grid. The Python
//! side broadcasts the arguments; here they arrive as flat float64 arrays, in degrees.

use numpy::{IntoPyArray, PyArray1, PyArray4, PyReadonlyArray1};
use pyo3::prelude::*;
use tson_engine::eval::EvalRow;
use tson_engine::grid::{check_parameters, Axis, GridSpec, BRDF_AT_GRAZING, NORMALIZED_AT_GRAZING};
use tson_engine::model::{EvalOptions, Model};

use crate::device;
use crate::errors::{invalid, OrPy};

pub fn model_named(name: &str) -> PyResult<Model> {
    Model::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Model::ALL.iter().map(|m| m.name()).collect();
        invalid("model", format!("one of {}, got {name:?}", names.join(", ")))
    })
}

/// Element `i` of an argument, for messages (`theta_i[3]`, or `theta_i` for a single value).
fn at(name: &str, i: usize, n: usize) -> String {
    if n == 1 {
        name.to_string()
    } else {
        format!("{name}[{i}]")
    }
}

/// The model at every (θi, φi, θr, φr) in degrees, with σ (radians) and k per evaluation.
#[pyfunction]
pub fn eval_rows<'py>(
    py: Python<'py>,
    theta_i: PyReadonlyArray1<'py, f64>,
    phi_i: PyReadonlyArray1<'py, f64>,
    theta_r: PyReadonlyArray1<'py, f64>,
    phi_r: PyReadonlyArray1<'py, f64>,
    sigma: PyReadonlyArray1<'py, f64>,
    k: PyReadonlyArray1<'py, f64>,
    model: &str,
    brdf: bool,
    normalized: bool,
    interreflection: bool,
    backend: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let model = model_named(model)?;
    let options = EvalOptions { interreflection, brdf, normalized };
    let columns = [theta_i.as_slice()?, phi_i.as_slice()?, theta_r.as_slice()?, phi_r.as_slice()?];
    let (sigma, k) = (sigma.as_slice()?, k.as_slice()?);
    let n = columns[0].len();
    if columns.iter().any(|c| c.len() != n) || sigma.len() != n || k.len() != n {
        return Err(invalid("eval", "the arguments must have one length after broadcasting"));
    }
    let names = ["theta_i", "phi_i", "theta_r", "phi_r"];
    let mut rows = Vec::with_capacity(n);
    for i in 0..n {
        let deg = columns.map(|c| c[i]);
        for (j, &v) in deg.iter().enumerate() {
            let ok = if j % 2 == 0 { (0.0..=90.0).contains(&v) } else { v.abs() <= 360.0 };
            if !ok {
                let range = if j % 2 == 0 { "θ must lie in [0°, 90°]" } else { "φ must lie in [−360°, 360°]" };
                return Err(invalid(&at(names[j], i, n), format!("{v}° ({range})")));
            }
        }
        if deg[0] >= 90.0 && (brdf || normalized) {
            let why = if normalized { NORMALIZED_AT_GRAZING } else { BRDF_AT_GRAZING };
            return Err(invalid(&at("theta_i", i, n), why));
        }
        check_parameters(model, sigma[i], k[i]).map_err(|e| match e {
            tson_engine::Error::Invalid { what, message } => invalid(&at(&what, i, n), message),
            other => crate::errors::to_py(other),
        })?;
        let [theta_i, phi_i, theta_r, phi_r] = deg.map(f64::to_radians);
        rows.push(EvalRow { theta_i, phi_i, theta_r, phi_r, sigma: sigma[i], k: k[i] });
    }
    let backend = device::backend(py, backend)?;
    let values = py.detach(|| backend.evaluate(model, options, &rows)).or_py()?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(
            &format!("evaluation {i}"),
            "the normalizing value L(θr = 0) is 0 (a specular lobe too narrow to reach the normal view), so \
             normalized=True is undefined there",
        ));
    }
    Ok(values.into_pyarray(py))
}

/// The model over the grid θi × φi × θr × φr, each axis (start, stop, count) in degrees, as a
/// float32 array of that shape (C order, φr fastest).
#[pyfunction]
pub fn grid_values<'py>(
    py: Python<'py>,
    axes: [(f64, f64, u32); 4],
    sigma: f64,
    k: f64,
    model: &str,
    brdf: bool,
    normalized: bool,
    interreflection: bool,
    backend: &str,
) -> PyResult<Bound<'py, PyArray4<f32>>> {
    let model = model_named(model)?;
    let spec = GridSpec {
        model,
        options: EvalOptions { interreflection, brdf, normalized },
        sigma: if model.uses_sigma() { sigma } else { 0.0 },
        k: if model.uses_k() { k } else { 0.0 },
        axes: axes.map(|(start, stop, count)| Axis { start: start.to_radians(), stop: stop.to_radians(), count }),
    };
    spec.validate().or_py()?;
    let bytes = spec.checked_len().and_then(|n| n.checked_mul(4));
    tson_engine::host::check_memory(bytes, "the grid", "grid").or_py()?;
    let backend = device::backend(py, backend)?;
    let values = py
        .detach(|| {
            let mut values = Vec::with_capacity(spec.len() as usize);
            backend.grid_tiles(&spec, None, |tile| {
                values.extend_from_slice(tile);
                Ok(())
            })?;
            Ok(values)
        })
        .or_py()?;
    let shape = spec.shape().map(|n| n as usize);
    let array = numpy::ndarray::Array4::from_shape_vec(shape, values).expect("the grid's shape");
    Ok(array.into_pyarray(py))
}
