//! Capture sets end to end: `tson simulate` → `tson fit` → maps against the truth; every bad
//! input named with its file and field (exit code 2, inputs untouched); an interrupted fit leaves
//! no maps.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tson_engine::capture::CaptureSet;
use tson_engine::maps::Maps;
use tson_engine::observations::Pixels;

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn simulate(dir: &Path, preset: &str, size: &str, noise: &str) -> PathBuf {
    let out = dir.join(format!("{preset}-{size}-{noise}"));
    ok(&["simulate", "--preset", preset, "--size", size, "--noise", noise, "--out", out.to_str().unwrap()]);
    out
}

fn quantiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() * 95) / 100])
}

/// (median, 95th percentile) of |map − truth| for `layer`.
fn errors(maps: &Maps, truth: &Maps, layer: &str) -> (f64, f64) {
    let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
    quantiles(a.iter().zip(b).map(|(x, y)| (*x as f64 - *y as f64).abs()).collect())
}

#[test]
fn noise_free_sets_recover_the_truth_on_both_backends() {
    let dir = tempfile::tempdir().unwrap();
    for preset in ["smooth-tile", "brick"] {
        let set = simulate(dir.path(), preset, "32", "0");
        let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
        let mut per_backend = Vec::new();
        for backend in ["gpu", "cpu"] {
            let out = dir.path().join(format!("maps-{preset}-{backend}"));
            ok(&["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", backend]);
            let maps = Maps::read_exr(&out.join("maps.exr")).unwrap();
            for layer in ["sigma", "k", "albedo", "rms", "status", "model", "sigma_stderr", "k_stderr", "n_valid"] {
                assert!(maps.get(layer).is_some(), "{preset}: no `{layer}` layer");
            }
            for layer in ["sigma", "k"] {
                let (median, p95) = errors(&maps, &truth, layer);
                assert!(
                    median <= 0.005 && p95 <= 0.03,
                    "{preset} {backend} {layer}: median {median:.2e}, p95 {p95:.2e}"
                );
            }
            let summary: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
            assert_eq!(summary["stats"]["texels"], 1024);
            // A preview per layer, with its scale; it shows the map and a colour bar below.
            let previews = summary["previews"].as_array().unwrap();
            assert_eq!(previews.len(), maps.layers.len());
            for p in previews {
                let img = image::open(out.join(p["file"].as_str().unwrap())).unwrap();
                assert_eq!(img.width(), 32);
                assert!(img.height() > 32);
                assert!(p["min"].as_f64().unwrap() <= p["max"].as_f64().unwrap());
            }
            per_backend.push(maps);
        }
        // GPU and CPU maps agree.
        let (g, c) = (per_backend[0].get("sigma").unwrap(), per_backend[1].get("sigma").unwrap());
        let worst = g.iter().zip(c).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 2e-3, "{preset}: GPU and CPU σ maps differ by {worst}");
    }
}

#[test]
fn colour_and_default_noise() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "mixed", "32", "0.01");
    let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
    let out = dir.path().join("maps-rgb");
    ok(&["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap(), "--rgb"]);
    let maps = Maps::read_exr(&out.join("maps.exr")).unwrap();
    for layer in ["albedo.R", "albedo.G", "albedo.B", "specular"] {
        assert!(maps.get(layer).is_some(), "no `{layer}` layer");
    }
    // Documented bounds (docs/fitting.md#how-the-fits-are-checked) with the default noise (1 %), 16-bit, colour fit of the mixed
    // sample: σ median ≤ 0.005, p95 ≤ 0.03; k median ≤ 0.003, p95 ≤ 0.02 (seen: 1.4e-3 / 1.2e-2
    // and 6.6e-4 / 5.7e-3); albedo per channel median ≤ 2 % of the truth.
    for (layer, median_max, p95_max) in [("sigma", 0.005, 0.03), ("k", 0.003, 0.02)] {
        let (median, p95) = errors(&maps, &truth, layer);
        eprintln!("default noise, {layer}: median {median:.2e}, p95 {p95:.2e}");
        assert!(median <= median_max && p95 <= p95_max, "{layer}: median {median:.2e}, p95 {p95:.2e}");
    }
    for layer in ["albedo.R", "albedo.G", "albedo.B"] {
        let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
        let (median, _) = quantiles(a.iter().zip(b).map(|(x, y)| ((x - y) / y).abs() as f64).collect());
        assert!(median <= 0.02, "{layer}: median relative error {median:.2e}");
    }
}

fn expect_input_error(args: &[&str], needles: &[&str]) {
    let o = tson(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
}

fn digest(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| (p.file_name().unwrap().to_string_lossy().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    files.sort();
    files
}

#[test]
fn bad_capture_sets_are_named_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let good = simulate(dir.path(), "rough-tile", "8", "0");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(good.join("captures.json")).unwrap()).unwrap();
    let variant = |name: &str, edit: &dyn Fn(&mut serde_json::Value)| -> PathBuf {
        let d = dir.path().join(name);
        std::fs::create_dir_all(&d).unwrap();
        for e in std::fs::read_dir(&good).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, d.join(p.file_name().unwrap())).unwrap();
        }
        let mut m = manifest.clone();
        edit(&mut m);
        std::fs::write(d.join("captures.json"), serde_json::to_string_pretty(&m).unwrap()).unwrap();
        d
    };
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (
            variant("unknown", &|m| m["images"][2]["expsoure"] = 1.0.into()),
            vec!["captures.json", "unknown field `expsoure`"],
        ),
        (
            variant("missing", &|m| {
                m["images"][1].as_object_mut().unwrap().remove("view");
            }),
            vec!["captures.json", "missing field `view`"],
        ),
        (
            variant("theta", &|m| m["images"][4]["light"]["theta"] = 95.0.into()),
            vec!["images[4]", "004.png", "light.theta"],
        ),
        (variant("format", &|m| m["format"] = "tson-captures/9".into()), vec!["captures.json", "format"]),
        (variant("nofile", &|m| m["images"][3]["file"] = "nothere.png".into()), vec!["nothere.png", "images[3]"]),
        (variant("exposure", &|m| m["images"][0]["exposure"] = (-1.0).into()), vec!["images[0]", "exposure"]),
        (
            variant("outside", &|m| m["images"][0]["file"] = "../x.png".into()),
            vec!["images[0]", "inside the capture set"],
        ),
        (
            variant("corners", &|m| {
                m["images"][5]["rectified"] = false.into();
                m["images"][5]["corners"] = serde_json::json!([[0, 0], [8, 0], [0, 8], [8, 8]]);
            }),
            vec!["images[5]", "corners", "convex"],
        ),
        (
            variant("cornersonly", &|m| {
                m["images"][5]["corners"] = serde_json::json!([[0, 0], [8, 0], [8, 8], [0, 8]])
            }),
            vec!["images[5]", "rectified"],
        ),
        (
            variant("near", &|m| m["sample"]["camera_distance_mm"] = 10.0.into()),
            vec!["captures.json", "camera_distance_mm", "within the sample"],
        ),
        (
            variant("nearneg", &|m| m["sample"]["light_distance_mm"] = (-5.0).into()),
            vec!["captures.json", "light_distance_mm", "positive"],
        ),
    ];
    // An unreadable image and one of another size.
    let garbage = variant("garbage", &|_| {});
    std::fs::write(garbage.join("005.png"), b"not a png").unwrap();
    let small = variant("small", &|_| {});
    image::RgbImage::new(4, 4).save(small.join("006.png")).unwrap();
    let mut all = cases;
    all.push((garbage, vec!["005.png", "decode"]));
    all.push((small, vec!["006.png", "4×4", "8×8"]));
    for (d, needles) in &all {
        let before = digest(d);
        let out = dir.path().join("maps-bad");
        expect_input_error(&["fit", d.to_str().unwrap(), "--out", out.to_str().unwrap()], needles);
        assert_eq!(digest(d), before, "{} was modified", d.display());
        assert!(!out.exists());
    }
}

#[test]
fn an_interrupted_fit_leaves_no_maps() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "brick", "96", "0.01");
    let out = dir.path().join("maps");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tson"))
        .args(["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", "cpu"])
        .spawn()
        .unwrap();
    // Kill it once its partial output exists, mid-fit.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let partial = std::fs::read_dir(dir.path())
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().starts_with("maps.partial"));
        if partial || std::time::Instant::now() > deadline {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.exists(), "an interrupted run left {}", out.display());
}

#[test]
fn eight_bit_srgb_and_exr_images() {
    let dir = tempfile::tempdir().unwrap();
    // 8-bit sRGB: quantization costs accuracy, within loose bounds.
    let set = dir.path().join("srgb");
    ok(&[
        "simulate",
        "--preset",
        "rough-tile",
        "--size",
        "16",
        "--noise",
        "0",
        "--bits",
        "8",
        "--out",
        set.to_str().unwrap(),
    ]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(set.join("captures.json")).unwrap()).unwrap();
    assert_eq!(m["images"][0]["encoding"], "srgb");
    let out = dir.path().join("maps-srgb");
    ok(&["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (maps, truth) =
        (Maps::read_exr(&out.join("maps.exr")).unwrap(), Maps::read_exr(&set.join("truth.exr")).unwrap());
    let (median, _) = errors(&maps, &truth, "sigma");
    assert!(median <= 0.02, "8-bit σ median error {median}");

    // The same capture set as OpenEXR images (linear floats): the pixels read back as the PNGs'.
    let png_set = simulate(dir.path(), "smooth-tile", "16", "0");
    let exr_set = dir.path().join("exr");
    std::fs::create_dir_all(&exr_set).unwrap();
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(png_set.join("captures.json")).unwrap()).unwrap();
    for im in manifest["images"].as_array_mut().unwrap() {
        let png = png_set.join(im["file"].as_str().unwrap());
        let img = image::open(&png).unwrap().to_rgb16();
        let file = im["file"].as_str().unwrap().replace(".png", ".exr");
        exr::prelude::write_rgb_file(exr_set.join(&file), img.width() as usize, img.height() as usize, |x, y| {
            let p = img.get_pixel(x as u32, y as u32);
            (p[0] as f32 / 65535.0, p[1] as f32 / 65535.0, p[2] as f32 / 65535.0)
        })
        .unwrap();
        im["file"] = file.into();
        im.as_object_mut().unwrap().remove("encoding");
    }
    std::fs::write(exr_set.join("captures.json"), manifest.to_string()).unwrap();
    let a = Pixels::load(&CaptureSet::open(&png_set).unwrap()).unwrap();
    let b = Pixels::load(&CaptureSet::open(&exr_set).unwrap()).unwrap();
    assert_eq!((a.width, a.height, a.channels, a.captures), (b.width, b.height, b.channels, b.captures));
    // The PNGs' saturated pixels (65535) are masked; in the EXR (no format maximum) they are data.
    let mut saturated = 0;
    for (x, y) in a.values.iter().zip(&b.values) {
        if x.is_finite() {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1e-3), "{x} vs {y}");
        } else {
            // Masked as saturated: +∞ records it.
            assert_eq!(*x, f32::INFINITY);
            assert!(y.is_finite());
            saturated += 1;
        }
    }
    assert!(saturated > 0, "the set has saturated pixels");
}

fn fit_maps(set: &Path, out: &Path, extra: &[&str]) -> Maps {
    let mut args = vec!["fit", set.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    ok(&args);
    Maps::read_exr(&out.join("maps.exr")).unwrap()
}

fn edit_manifest(set: &Path, edit: &dyn Fn(&mut serde_json::Value)) {
    let path = set.join("captures.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut m);
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

#[test]
fn raw_oblique_views_are_rectified_with_or_without_corners() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("oblique");
    ok(&[
        "simulate",
        "--preset",
        "smooth-tile",
        "--size",
        "48",
        "--noise",
        "0",
        "--unrectified",
        "--out",
        set.to_str().unwrap(),
    ]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(set.join("captures.json")).unwrap()).unwrap();
    let oblique = m["images"].as_array().unwrap().iter().filter(|im| im["rectified"] == false).count();
    assert_eq!(oblique, 66, "every view but the three normal ones is raw");
    let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
    for backend in ["gpu", "cpu"] {
        let maps = fit_maps(&set, &dir.path().join(format!("maps-{backend}")), &["--backend", backend]);
        // Resampling twice (the camera's view, then its rectification) mixes neighbouring texels:
        // harmless within the glaze, not where it meets a grout line (σ 0.11 against 0.42) or at
        // the sample's edge, whose texels lose some oblique views. Rectified sets' bounds hold for
        // the median over all texels, and for the 95th percentile away from those boundaries.
        let t = truth.get("sigma").unwrap();
        let away = |i: usize| {
            let (x, y) = ((i % 48) as isize, (i / 48) as isize);
            (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    (0..48).contains(&u) && (0..48).contains(&v) && (t[(v * 48 + u) as usize] - t[i]).abs() < 0.05
                })
            })
        };
        for layer in ["sigma", "k"] {
            let (a, b) = (maps.get(layer).unwrap(), truth.get(layer).unwrap());
            let all: Vec<f64> = a.iter().zip(b).map(|(x, y)| (*x as f64 - *y as f64).abs()).collect();
            let inner: Vec<f64> = all.iter().enumerate().filter(|(i, _)| away(*i)).map(|(_, e)| *e).collect();
            assert!(inner.len() > all.len() / 2, "{} texels away from boundaries", inner.len());
            let (median, _) = quantiles(all);
            let (_, p95) = quantiles(inner);
            assert!(
                median <= 0.005 && p95 <= 0.03,
                "{backend} {layer}: median {median:.2e}, p95 away from boundaries {p95:.2e}"
            );
        }
    }
    // Without corners the engine projects the sample from the view direction, as the simulator did.
    let with = Maps::read_exr(&dir.path().join("maps-gpu/maps.exr")).unwrap();
    edit_manifest(&set, &|m| {
        for im in m["images"].as_array_mut().unwrap() {
            im.as_object_mut().unwrap().remove("corners");
        }
    });
    let without = fit_maps(&set, &dir.path().join("maps-nocorners"), &[]);
    let (a, b) = (with.get("sigma").unwrap(), without.get("sigma").unwrap());
    let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    assert!(worst < 1e-3, "corners given vs derived: |Δσ| up to {worst}");
}

#[test]
fn near_field_sets_fit_each_texel_with_its_own_directions() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("near");
    ok(&[
        "simulate",
        "--preset",
        "smooth-tile",
        "--size",
        "32",
        "--noise",
        "0",
        "--camera-distance",
        "150",
        "--light-distance",
        "200",
        "--out",
        set.to_str().unwrap(),
    ]);
    let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
    let mut per_backend = Vec::new();
    for backend in ["gpu", "cpu"] {
        let maps = fit_maps(&set, &dir.path().join(format!("maps-{backend}")), &["--backend", backend]);
        for layer in ["sigma", "k"] {
            let (median, p95) = errors(&maps, &truth, layer);
            assert!(median <= 0.005 && p95 <= 0.03, "{backend} {layer}: median {median:.2e}, p95 {p95:.2e}");
        }
        per_backend.push(maps);
    }
    let (g, c) = (per_backend[0].get("sigma").unwrap(), per_backend[1].get("sigma").unwrap());
    let (median, _) = quantiles(g.iter().zip(c).map(|(x, y)| (*x as f64 - *y as f64).abs()).collect());
    assert!(median < 1e-3, "GPU vs CPU near-field σ: median |Δ| {median}");
    // The same images read as far-field (distances removed) fit worse: the geometry is used.
    edit_manifest(&set, &|m| {
        let s = m["sample"].as_object_mut().unwrap();
        s.remove("camera_distance_mm");
        s.remove("light_distance_mm");
    });
    let far = fit_maps(&set, &dir.path().join("maps-far"), &["--backend", "cpu"]);
    let (near_rms, _) = quantiles(per_backend[1].get("rms").unwrap().iter().map(|&v| v as f64).collect());
    let (far_rms, _) = quantiles(far.get("rms").unwrap().iter().map(|&v| v as f64).collect());
    assert!(far_rms > 20.0 * near_rms, "far-field reading rms {far_rms:.2e} vs near-field {near_rms:.2e}");
}

#[test]
fn sets_larger_than_a_band_fit_band_by_band_to_the_same_maps() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "mixed", "40", "0.01");
    for backend in ["gpu", "cpu"] {
        let whole = dir.path().join(format!("whole-{backend}"));
        let banded = dir.path().join(format!("banded-{backend}"));
        fit_maps(&set, &whole, &["--backend", backend, "--rgb"]);
        // 40 × 3 × 69 × 4 bytes a row: 1 MiB holds 31 rows, two bands.
        fit_maps(&set, &banded, &["--backend", backend, "--rgb", "--band-mib", "1"]);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(banded.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["bands"], 2);
        // The same values bit for bit; the headers differ only in the command line recorded.
        let (a, b) =
            (Maps::read_exr(&whole.join("maps.exr")).unwrap(), Maps::read_exr(&banded.join("maps.exr")).unwrap());
        let bits = |m: &Maps| -> Vec<(String, Vec<u32>)> {
            m.layers.iter().map(|(n, v)| (n.clone(), v.iter().map(|x| x.to_bits()).collect())).collect()
        };
        assert!(bits(&a) == bits(&b), "{backend}: the banded maps differ");
        let mut headers = [a.attributes, b.attributes];
        for h in &mut headers {
            assert!(h.remove("tsonCommandLine").is_some());
        }
        assert_eq!(headers[0], headers[1], "{backend}");
    }
}

#[test]
fn simulated_views_from_a_plan_file_or_a_face_count() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    ok(&["plan", "--faces", "30", "--incident", "30,180", "--out", plan.to_str().unwrap()]);
    let p: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let n = p["captures"].as_array().unwrap().len();
    for views in [plan.to_str().unwrap(), "30"] {
        let set = dir.path().join(format!("set-{}", views.len()));
        ok(&["simulate", "--preset", "rough-tile", "--size", "8", "--views", views, "--out", set.to_str().unwrap()]);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(set.join("captures.json")).unwrap()).unwrap();
        let count = m["images"].as_array().unwrap().len();
        // One incident direction from the file, the paper's three from a face count.
        assert_eq!(count, if views == "30" { 3 * n } else { n });
        fit_maps(&set, &dir.path().join(format!("maps-{}", views.len())), &[]);
    }
    let out = dir.path().join("x");
    expect_input_error(
        &["simulate", "--preset", "brick", "--views", "nonsense", "--out", out.to_str().unwrap()],
        &["--views", "nonsense"],
    );
    expect_input_error(
        &["simulate", "--preset", "brick", "--camera-distance", "20", "--out", out.to_str().unwrap()],
        &["--camera-distance", "20"],
    );
}
