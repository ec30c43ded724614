//! SciPy's least_squares per texel (tests/peer/bench_scipy.py, 6 starts, the NumPy model of
//! tests/peer/tson_numpy.py) on the same texels the GPU fits, run in a Python with NumPy and SciPy
//! (the test command's virtual environment by default).

use std::path::{Path, PathBuf};

use crate::{fit, plan};

/// The repository's root, where the peer's script is.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Python the peer runs in: `python`, else the test command's `.venv`.
pub fn python(python: Option<&Path>) -> PathBuf {
    python.map(Path::to_path_buf).unwrap_or_else(|| root().join(".venv/bin/python"))
}

/// SciPy's fits of the first `n` texels of fit-major `values` at the paper's 69 captures:
/// (fits/s, (σ, k) per texel), or why it was not run.
pub fn fits(python: &Path, values: &[f32], m: usize, n: usize) -> Result<(f64, Vec<(f64, f64)>), String> {
    if !python.exists() {
        return Err(format!("{} not found; `bash scripts/test.sh` sets it up", python.display()));
    }
    let pairs = plan::paper69_degrees();
    let column = |f: &dyn Fn(&plan::CaptureDegrees) -> f64| pairs.iter().map(|p| f(p).to_radians()).collect::<Vec<_>>();
    let spec = serde_json::json!({
        "theta_i": column(&|p| p.0 .0), "phi_i": column(&|p| p.0 .1),
        "theta_r": column(&|p| p.1 .0), "phi_r": column(&|p| p.1 .1),
        "values": (0..n).map(|i| values[i * m..(i + 1) * m].to_vec()).collect::<Vec<_>>(),
        "starts": fit::DEFAULT_SIGMA_STARTS,
    });
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let input = dir.path().join("texels.json");
    std::fs::write(&input, spec.to_string()).map_err(|e| e.to_string())?;
    let peer = root().join("tests/peer");
    let out = std::process::Command::new(python)
        .arg(peer.join("bench_scipy.py"))
        .arg(&input)
        .current_dir(&peer)
        .output()
        .map_err(|e| format!("{}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("failed").to_string());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())?;
    let column = |k: &str| {
        v[k].as_array()
            .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect::<Vec<_>>())
            .unwrap_or_default()
    };
    let (sigma, k) = (column("sigma"), column("k"));
    Ok((v["fits_per_s"].as_f64().unwrap_or(f64::NAN), sigma.into_iter().zip(k).collect()))
}
