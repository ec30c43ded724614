//! No silent failures: `tson fit` refuses a capture set whose design cannot determine the model
//! (exit 2, naming what is missing and what the set can fit instead, before anything is fitted or
//! written), warns where the maps it wrote are doubtful (standard error and summary.json; exit 3
//! with --strict, the maps still written), and records in the maps what they mean and where they
//! came from.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sha2::{Digest, Sha256};
use tson_engine::maps::Maps;
use tson_engine::observations::Pixels;

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) -> Output {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn simulate(dir: &Path, preset: &str, size: &str) -> PathBuf {
    let out = dir.join(format!("{preset}-{size}"));
    ok(&["simulate", "--preset", preset, "--size", size, "--out", s(&out)]);
    out
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A copy of `set` as `dir/name`, its manifest's images edited by `edit` (images may be dropped:
/// their files stay, unnamed).
fn variant(set: &Path, dir: &Path, name: &str, edit: &dyn Fn(&mut Vec<serde_json::Value>, &Path)) -> PathBuf {
    let out = dir.join(name);
    std::fs::create_dir_all(&out).unwrap();
    for entry in std::fs::read_dir(set).unwrap().flatten() {
        std::fs::copy(entry.path(), out.join(entry.file_name())).unwrap();
    }
    let mut m = read_json(&out.join("captures.json"));
    let mut images = m["images"].as_array().unwrap().clone();
    edit(&mut images, &out);
    m["images"] = images.into();
    std::fs::write(out.join("captures.json"), serde_json::to_string_pretty(&m).unwrap()).unwrap();
    out
}

fn direction(a: &serde_json::Value) -> [f64; 3] {
    let (t, p) = (a["theta"].as_f64().unwrap().to_radians(), a["phi"].as_f64().unwrap().to_radians());
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// The angle between the normal and the half vector of an image entry's light and view, degrees.
fn half_angle(im: &serde_json::Value) -> f64 {
    let (l, v) = (direction(&im["light"]), direction(&im["view"]));
    let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
    (h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()).acos().to_degrees()
}

fn refused(args: &[&str], needles: &[&str]) {
    let o = tson(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(o.stdout.is_empty(), "{args:?}: printed {}", String::from_utf8_lossy(&o.stdout));
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
}

#[test]
fn designs_that_cannot_determine_the_model_are_refused_before_fitting() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "brick", "8");
    let keep = |n: usize| move |images: &mut Vec<serde_json::Value>, _: &Path| images.truncate(n);
    let out = dir.path().join("maps");
    let fit = |set: &Path, extra: &[&str], needles: &[&str]| {
        let mut args = vec!["fit", s(set), "--out", s(&out), "--backend", "cpu"];
        args.extend_from_slice(extra);
        refused(&args, needles);
        assert!(!out.exists(), "{args:?} wrote maps");
    };
    // 1, 2 and 3 images: fewer than TSON's three parameters and one more.
    let one = variant(&set, dir.path(), "one", &keep(1));
    fit(&one, &[], &["one/captures.json", "--model tson", "at least 4 captures", "has 1", "no model can be fitted"]);
    let two = variant(&set, dir.path(), "two", &keep(2));
    fit(&two, &[], &["has 2", "this set can be fitted with --model lambert"]);
    fit(&two, &["--model", "auto"], &["--model auto", "needs what on needs", "has 2"]);
    let three = variant(&set, dir.path(), "three", &keep(3));
    fit(&three, &[], &["has 3", "with --model on, --model lambert or --model auto"]);

    // Five captures that differ only by a rotation about the normal: one observation.
    let rotated = variant(&set, dir.path(), "rotated", &|images, _| {
        images.truncate(5);
        for (i, im) in images.iter_mut().enumerate() {
            im["light"] = serde_json::json!({"theta": 30.0, "phi": 72.0 * i as f64});
            im["view"] = serde_json::json!({"theta": 45.0, "phi": (72.0 * i as f64 + 90.0) % 360.0});
        }
    });
    fit(&rotated, &["--model", "lambert"], &["--model lambert", "one geometry", "θi 30°, θr 45°, |φi − φr| 90°"]);
    // No view near the mirror direction of its light: TSON's lobe is not sampled; the other
    // models are determined and fit.
    let no_mirror = variant(&set, dir.path(), "no-mirror", &|images, _| images.retain(|im| half_angle(im) > 15.0));
    fit(&no_mirror, &[], &["specular lobe", "within 15°", "--model on, --model lambert or --model auto"]);
    fit(&no_mirror, &["--rgb"], &["specular lobe"]);
    ok(&["fit", s(&no_mirror), "--out", s(&out), "--backend", "cpu", "--model", "on"]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["stats"]["status"]["converged"], 64, "{summary}");
    assert_eq!(summary["warnings"], serde_json::json!([]));
    std::fs::remove_dir_all(&out).unwrap();
    // Captures without a valid pixel do not count: refused after decoding, before fitting.
    let masked = variant(&set, dir.path(), "masked", &|images, _| {
        for im in images.iter_mut().skip(3) {
            im["black"] = 70000.0.into();
        }
    });
    fit(&masked, &[], &["has 3", "66 of 69 are wholly masked"]);
    refused(&["fit", s(&masked), "--out", s(&out), "--backend", "gpu"], &["has 3", "wholly masked"]);
    assert!(!out.exists());
}

type Rgb16 = image::ImageBuffer<image::Rgb<u16>, Vec<u16>>;

/// A 16-bit RGB image of the set, edited in place.
fn edit_png(path: &Path, edit: &dyn Fn(&mut Rgb16)) {
    let mut img = image::open(path).unwrap().to_rgb16();
    edit(&mut img);
    img.save(path).unwrap();
}

fn warning_kinds(summary: &serde_json::Value) -> Vec<String> {
    summary["warnings"].as_array().unwrap().iter().map(|w| w["kind"].as_str().unwrap().to_string()).collect()
}

#[test]
fn doubtful_fits_warn_and_strict_exits_3_with_the_maps_written() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "brick", "16");
    let fit = |set: &Path, name: &str, strict: bool| -> (Output, PathBuf) {
        let out = dir.path().join(name);
        let mut args = vec!["fit", s(set), "--out", s(&out), "--backend", "cpu"];
        if strict {
            args.push("--strict");
        }
        (tson(&args), out)
    };
    // A sound fit: no warning, and --strict has nothing to refuse.
    let (o, out) = fit(&set, "clean", true);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    assert_eq!(read_json(&out.join("summary.json"))["warnings"], serde_json::json!([]));

    // Exposures five times too short: the median albedo is above 1.
    let bright = variant(&set, dir.path(), "bright", &|images, _| {
        for im in images.iter_mut() {
            im["exposure"] = (im["exposure"].as_f64().unwrap() / 5.0).into();
        }
    });
    let (o, out) = fit(&bright, "bright-maps", false);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("tson: warning: the median albedo is") && stderr(&o).contains("above 1"));
    assert_eq!(warning_kinds(&read_json(&out.join("summary.json"))), ["albedo_above_one"]);
    let (o, out) = fit(&bright, "bright-strict", true);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--strict: the fit gave 1 warning (the maps are written"), "{}", stderr(&o));
    assert!(out.join("maps.exr").is_file(), "--strict keeps the maps");
    assert_eq!(warning_kinds(&read_json(&out.join("summary.json"))), ["albedo_above_one"]);

    // The top quarter of the sample black in all but two captures: those texels have too few
    // valid captures and are not fitted.
    let holes = variant(&set, dir.path(), "holes", &|images, dir| {
        for (j, im) in images.iter_mut().enumerate() {
            im["black"] = 0.0.into();
            if j >= 2 {
                edit_png(&dir.join(im["file"].as_str().unwrap()), &|img| {
                    for y in 0..img.height() / 4 {
                        for x in 0..img.width() {
                            img.put_pixel(x, y, image::Rgb([0, 0, 0]));
                        }
                    }
                });
            }
        }
    });
    let (o, out) = fit(&holes, "holes-maps", true);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(warning_kinds(&summary), ["not_converged"], "{summary}");
    let err = stderr(&o);
    assert!(err.contains("tson: warning: ") && err.contains("did not converge (64 invalid_input"), "{err}");

    // Most captures mostly dark: a black level above most of their pixels.
    let dark = variant(&set, dir.path(), "dark", &|images, dir| {
        for im in images.iter_mut().take(40) {
            let img = image::open(dir.join(im["file"].as_str().unwrap())).unwrap().to_rgb16();
            let mut lowest: Vec<u16> = img.pixels().map(|p| p.0.into_iter().min().unwrap()).collect();
            lowest.sort();
            im["black"] = f64::from(lowest[lowest.len() * 7 / 10]).into();
        }
    });
    let (o, out) = fit(&dark, "dark-maps", false);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary = read_json(&out.join("summary.json"));
    assert!(warning_kinds(&summary).contains(&"saturated_or_dark".to_string()), "{summary}");
    assert!(stderr(&o).contains("40 of 69 captures have more than half their texels saturated or dark"));
}

/// SHA-256 over the `sha256sum` lines of captures.json and the images, in manifest order (a
/// simulated set names no other files).
fn captures_digest(set: &Path) -> String {
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
    let m = read_json(&set.join("captures.json"));
    let mut names = vec!["captures.json".to_string()];
    names.extend(m["images"].as_array().unwrap().iter().map(|im| im["file"].as_str().unwrap().to_string()));
    let lines: String =
        names.iter().map(|n| format!("{}  {n}\n", hex(&Sha256::digest(std::fs::read(set.join(n)).unwrap())))).collect();
    hex(&Sha256::digest(lines.as_bytes()))
}

#[test]
fn the_maps_record_their_units_codes_version_command_line_and_digest() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "brick", "8");
    let out = dir.path().join("maps");
    let args = ["fit", s(&set), "--out", s(&out), "--backend", "cpu"];
    ok(&args);
    let maps = Maps::read_exr(&out.join("maps.exr")).unwrap();
    let attr = |name: &str| maps.attributes.get(name).unwrap_or_else(|| panic!("no {name} in {:?}", maps.attributes));
    let json = |name: &str| serde_json::from_str::<serde_json::Value>(attr(name)).unwrap();
    assert_eq!(attr("tsonFormat"), "tson-maps/1");
    assert_eq!(attr("tsonVersion"), env!("CARGO_PKG_VERSION"));
    assert_eq!(attr("tsonModel"), "tson");
    let command = json("tsonCommandLine");
    assert_eq!(command[0], env!("CARGO_BIN_EXE_tson"));
    assert_eq!(command.as_array().unwrap()[1..], args.map(serde_json::Value::from));
    let digest = captures_digest(&set);
    assert_eq!(attr("tsonCapturesSha256"), &digest);
    let units = json("tsonUnits");
    for (layer, _) in &maps.layers {
        assert!(units[layer].is_string(), "no unit for {layer}: {units}");
    }
    assert_eq!(
        (units["sigma"].as_str(), units["k"].as_str(), units["n_valid"].as_str()),
        (Some("rad"), Some("1"), Some("captures"))
    );
    assert_eq!(
        json("tsonStatusCodes"),
        serde_json::json!({"0": "converged", "1": "iteration_limit", "2": "singular", "3": "invalid_input"})
    );
    assert_eq!(json("tsonModelCodes"), serde_json::json!({"0": "lambert", "1": "on", "2": "tson"}));
    // summary.json says the same.
    let p = &read_json(&out.join("summary.json"))["provenance"];
    assert_eq!(p["captures_sha256"], digest.as_str());
    assert_eq!((&p["units"], &p["command_line"]), (&units, &command));
    assert_eq!(p["tson_version"], env!("CARGO_PKG_VERSION"));
    // One byte of one image changed: another digest.
    let image = set.join("005.png");
    let mut bytes = std::fs::read(&image).unwrap();
    *bytes.last_mut().unwrap() ^= 1; // the IEND chunk's CRC: decoders do not check it
    std::fs::write(&image, bytes).unwrap();
    let again = dir.path().join("maps-again");
    ok(&["fit", s(&set), "--out", s(&again), "--backend", "cpu"]);
    let other = Maps::read_exr(&again.join("maps.exr")).unwrap().attributes["tsonCapturesSha256"].clone();
    assert_ne!(other, digest);
    assert_eq!(other, captures_digest(&set));
}

/// Per texel, the captures whose three channels are all valid.
fn valid_captures(set: &Path) -> Vec<f32> {
    let pixels = Pixels::load(&tson_engine::capture::CaptureSet::open(set).unwrap()).unwrap();
    let (n, m) = (pixels.texels(), pixels.captures);
    (0..n)
        .map(|i| (0..m).filter(|&j| (0..3).all(|c| pixels.values[(c * m + j) * n + i].is_finite())).count() as f32)
        .collect()
}

#[test]
fn colour_fits_define_k_stderr_and_count_n_valid_in_captures() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "smooth-tile", "16");
    let truth = Maps::read_exr(&set.join("truth.exr")).unwrap();
    let expected_valid = valid_captures(&set);
    assert!(expected_valid.iter().any(|&v| v < 69.0), "the set masks some captures");
    let mut k_stderr = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = dir.path().join(format!("rgb-{backend}"));
        ok(&["fit", s(&set), "--out", s(&out), "--rgb", "--backend", backend]);
        let maps = Maps::read_exr(&out.join("maps.exr")).unwrap();
        assert_eq!(maps.get("n_valid").unwrap(), expected_valid.as_slice(), "{backend}: n_valid counts captures");
        let (k, se, status) = (maps.get("k").unwrap(), maps.get("k_stderr").unwrap(), maps.get("status").unwrap());
        let fitted: Vec<usize> = (0..k.len()).filter(|&i| status[i] == 0.0 && k[i] > 1e-3 && k[i] < 0.999).collect();
        assert!(
            fitted.len() > k.len() * 9 / 10,
            "{backend}: {} of {} texels fitted inside (0, 1)",
            fitted.len(),
            k.len()
        );
        assert!(fitted.iter().all(|&i| se[i].is_finite() && se[i] > 0.0), "{backend}: k_stderr undefined");
        // The errors against the truth, in units of the standard error, are of order 1.
        let k_true = truth.get("k").unwrap();
        let z2: f64 = fitted.iter().map(|&i| ((k[i] - k_true[i]) as f64 / se[i] as f64).powi(2)).sum();
        let z_rms = (z2 / fitted.len() as f64).sqrt();
        eprintln!("{backend}: |k − truth| / k_stderr RMS {z_rms:.2}");
        assert!((0.5..=2.0).contains(&z_rms), "{backend}: RMS z of k {z_rms:.2}");
        k_stderr.push(se.to_vec());
    }
    let ratios: Vec<f64> =
        k_stderr[0].iter().zip(&k_stderr[1]).filter(|(c, _)| **c > 0.0).map(|(c, g)| (*g / *c) as f64).collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!((median - 1.0).abs() < 0.05, "GPU/CPU k_stderr median ratio {median}");
}
