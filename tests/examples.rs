//! The capture sets in examples/ (rectified PNGs, raw oblique DNG views with corners, TIFF
//! exposure brackets with a black level and a flat field), fitted as a user would fit them and
//! compared with the truth each holds.

use std::path::{Path, PathBuf};
use std::process::Command;

use tson_engine::maps::Maps;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

/// Median |map − truth| of `layer`.
fn median_error(maps: &Maps, truth: &Maps, layer: &str) -> f64 {
    let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
    let mut e: Vec<f64> = a.iter().zip(b).map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs()).collect();
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

#[test]
fn every_example_set_fits_to_its_truth() {
    let dir = tempfile::tempdir().unwrap();
    // (set, largest median error of σ and of k)
    for (name, sigma_tol, k_tol) in
        [("rectified-png", 0.015, 0.002), ("oblique-raw", 0.005, 0.01), ("brackets", 0.008, 0.006)]
    {
        let set = example(name);
        let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
        let check = Command::new(env!("CARGO_BIN_EXE_tson")).args(["captures", "check"]).arg(&set).output().unwrap();
        assert!(check.status.success(), "{name}: {}", String::from_utf8_lossy(&check.stderr));
        assert!(String::from_utf8_lossy(&check.stdout).contains("model tson    can be fitted"), "{name}");
        for backend in ["gpu", "cpu"] {
            let out = dir.path().join(format!("{name}-{backend}"));
            let o = Command::new(env!("CARGO_BIN_EXE_tson"))
                .arg("fit")
                .arg(&set)
                .arg("--out")
                .arg(&out)
                .args(["--backend", backend])
                .output()
                .unwrap();
            assert!(o.status.success(), "{name} {backend}: {}", String::from_utf8_lossy(&o.stderr));
            let maps = Maps::read_exr(&out.join("maps.exr")).unwrap();
            let (sigma, k) = (median_error(&maps, &truth, "sigma"), median_error(&maps, &truth, "k"));
            eprintln!("{name} {backend}: median error σ {sigma:.2e}, k {k:.2e}");
            assert!(sigma <= sigma_tol && k <= k_tol, "{name} {backend}: median error σ {sigma:.2e}, k {k:.2e}");
        }
    }
}
