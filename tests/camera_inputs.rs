//! What a camera gives, end to end through `tson simulate` → `tson fit`: exposure brackets that
//! recover the glossy peak a single exposure saturates, a black level and a flat field that undo
//! the camera's offset and vignetting, camera RAW (DNG) and TIFF sets.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tson_engine::maps::Maps;

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) -> String {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A simulated set of `preset` at 24 texels a side with `extra` flags.
fn simulate(dir: &Path, name: &str, preset: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["simulate", "--preset", preset, "--size", "24", "--out", out.to_str().unwrap()];
    args.extend(extra);
    ok(&args);
    out
}

fn fit(set: &Path, backend: &str) -> Maps {
    let out = set.with_extension(format!("maps-{backend}"));
    ok(&["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", backend, "--force"]);
    Maps::read_exr(&out.join("maps.exr")).unwrap()
}

/// Root-mean-square error of `layer` against the truth.
fn rms_error(maps: &Maps, truth: &Maps, layer: &str) -> f64 {
    let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
    let sum: f64 = a.iter().zip(b).map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2)).sum();
    (sum / a.len() as f64).sqrt()
}

fn edit_manifest(set: &Path, edit: &dyn Fn(&mut serde_json::Value)) {
    let path = set.join("captures.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn brackets_recover_the_glossy_peak_that_masking_loses() {
    let dir = tempfile::tempdir().unwrap();
    // So long an exposure that every view near a mirror direction saturates: masking alone loses
    // the specular lobe, and the fit refuses to guess it; the bracketed set measures it.
    let longest = ["--exposure-factor", "16"];
    let lost = simulate(dir.path(), "lost", "smooth-tile", &longest);
    let o = tson(&["fit", lost.to_str().unwrap(), "--out", dir.path().join("lost.maps").to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && e.contains("specular lobe") && e.contains("--model on"), "{e}");
    let found =
        simulate(dir.path(), "found", "smooth-tile", &[&longest[..], &["--brackets", "1,0.125,0.015625"]].concat());
    let truth = Maps::read_exr(&lost.join("truth.exr")).unwrap();
    let recovered = fit(&found, "cpu");
    let (sigma, k) = (rms_error(&recovered, &truth, "sigma"), rms_error(&recovered, &truth, "k"));
    assert!(sigma <= 5e-3 && k <= 1e-2, "16× bracketed: rms error σ {sigma:.2e}, k {k:.2e}");
    // One exposure set for the diffuse reflection, which saturates most of the smooth tile's
    // specular lobes, and the same captures bracketed with two shorter exposures: same seed, same
    // noise.
    let long = ["--exposure-factor", "8"];
    let single = simulate(dir.path(), "single", "smooth-tile", &long);
    let bracketed =
        simulate(dir.path(), "bracketed", "smooth-tile", &[&long[..], &["--brackets", "1,0.125,0.015625"]].concat());
    for backend in ["gpu", "cpu"] {
        let (masked, merged) = (fit(&single, backend), fit(&bracketed, backend));
        for layer in ["sigma", "k"] {
            let (e_masked, e_merged) = (rms_error(&masked, &truth, layer), rms_error(&merged, &truth, layer));
            eprintln!("{backend} {layer}: rms error {e_masked:.3e} masked, {e_merged:.3e} bracketed");
            assert!(
                e_merged <= e_masked,
                "{backend} {layer}: rms error {e_merged:.3e} with brackets, {e_masked:.3e} with masking alone"
            );
        }
    }
}

/// RMS of |map − truth| / truth for `layer`.
fn relative_rms_error(maps: &Maps, truth: &Maps, layer: &str) -> f64 {
    let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
    let sum: f64 = a.iter().zip(b).map(|(x, y)| ((f64::from(*x) - f64::from(*y)) / f64::from(*y)).powi(2)).sum();
    (sum / a.len() as f64).sqrt()
}

#[test]
fn black_level_and_flat_field_recover_the_truth_of_a_vignetted_set() {
    let dir = tempfile::tempdir().unwrap();
    // A camera whose lens darkens the corners to 60 % and whose sensor reads an offset of no light:
    // in the file for DNG (a 14-bit RGGB mosaic), in the manifest's camera for 16-bit TIFF.
    let vignetted = ["--vignetting", "0.4", "--noise", "0.002"];
    for (format, black) in [("dng", "512"), ("tiff", "3000")] {
        let flags = [&vignetted[..], &["--format", format, "--black-level", black]].concat();
        let set = simulate(dir.path(), format, "brick", &flags);
        let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
        let manifest = std::fs::read_to_string(set.join("captures.json")).unwrap();
        assert!(manifest.contains(&format!("\"flat_field\": \"flat.{}\"", if format == "dng" { "dng" } else { "tif" })));
        for backend in ["gpu", "cpu"] {
            let maps = fit(&set, backend);
            let (albedo, sigma, k) = (
                relative_rms_error(&maps, &truth, "albedo"),
                rms_error(&maps, &truth, "sigma"),
                rms_error(&maps, &truth, "k"),
            );
            assert!(
                albedo <= 0.01 && sigma <= 0.005 && k <= 0.002,
                "{format} {backend}: rms error albedo {albedo:.2e} (relative), σ {sigma:.2e}, k {k:.2e}"
            );
        }
        // Without the flat field the corners' albedo is the vignetted one.
        edit_manifest(&set, &|v| {
            v["cameras"]["camera"].as_object_mut().unwrap().remove("flat_field");
        });
        let albedo = relative_rms_error(&fit(&set, "cpu"), &truth, "albedo");
        assert!(albedo >= 0.05, "{format}: without the flat field, relative rms albedo error {albedo:.2e}");
        if format == "tiff" {
            // Without the black level the offset reads as light that every direction sees alike.
            edit_manifest(&set, &|v| {
                v.as_object_mut().unwrap().remove("cameras");
            });
            let sigma = rms_error(&fit(&set, "cpu"), &truth, "sigma");
            assert!(sigma >= 0.05, "without the black level, rms σ error {sigma:.2e}");
        }
    }
}
