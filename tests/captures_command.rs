//! `tson captures init` and `tson captures check`: a manifest made for a folder of photographs
//! from a directions table (or a rig's stage readings) and what the files say, and a set checked
//! without fitting.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) -> String {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn input_error(args: &[&str], needles: &[&str]) {
    let o = tson(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A simulated set of a 12-texel brick from 12 equal-area view faces (reduced, at the paper's
/// three incident directions) with `extra` flags.
fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args =
        vec!["simulate", "--preset", "brick", "--size", "12", "--views", "12", "--out", out.to_str().unwrap()];
    args.extend(extra);
    ok(&args);
    out
}

/// The directions table of a manifest's files (every bracket frame a row of its own), with the
/// exposures or without.
fn directions_table(manifest: &serde_json::Value, exposures: bool) -> String {
    let mut csv = String::from(if exposures {
        "file,theta_i,phi_i,theta_r,phi_r,exposure\n"
    } else {
        "file,theta_i,phi_i,theta_r,phi_r\n"
    });
    for im in manifest["images"].as_array().unwrap() {
        let (l, v) = (&im["light"], &im["view"]);
        let mut frames = vec![(im["file"].as_str().unwrap(), im["exposure"].as_f64().unwrap_or(1.0))];
        for b in im["bracket"].as_array().into_iter().flatten() {
            frames.push((b["file"].as_str().unwrap(), b["exposure"].as_f64().unwrap()));
        }
        for (file, e) in frames {
            csv += &format!("{file},{},{},{},{}", l["theta"], l["phi"], v["theta"], v["phi"]);
            csv += &if exposures { format!(",{e}\n") } else { "\n".into() };
        }
    }
    csv
}

#[test]
fn init_reads_levels_and_exposure_times_from_raw_files_and_groups_brackets() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "dng", &["--format", "dng", "--black-level", "512", "--brackets", "1,0.25"]);
    let original = json(&set.join("captures.json"));
    std::fs::remove_file(set.join("captures.json")).unwrap();
    let table = dir.path().join("directions.csv");
    std::fs::write(&table, directions_table(&original, false)).unwrap();
    let (s, t) = (set.to_str().unwrap(), table.to_str().unwrap());
    let out = ok(&["captures", "init", s, "--directions", t, "--width-mm", "50", "--height-mm", "50"]);
    let n = original["images"].as_array().unwrap().len();
    assert!(out.contains(&format!("{n} captures ({n} exposure brackets) of {} files", 2 * n)), "{out}");
    let made = json(&set.join("captures.json"));
    let (a, b) = (original["images"].as_array().unwrap(), made["images"].as_array().unwrap());
    assert_eq!(a.len(), b.len());
    // The simulator records each exposure in ms as the DNG's exposure time: the same ratios.
    let scale = a[0]["exposure"].as_f64().unwrap() / b[0]["exposure"].as_f64().unwrap();
    for (was, is) in a.iter().zip(b) {
        for field in ["file", "light", "view"] {
            assert_eq!(was[field], is[field], "{field}");
        }
        assert_eq!(is["black_level"], 512.0);
        assert_eq!(is["white_level"], 16383.0);
        assert_eq!(is["encoding"], "linear");
        let frames = |im: &serde_json::Value| -> Vec<(String, f64)> {
            let mut f = vec![(im["file"].as_str().unwrap().to_string(), im["exposure"].as_f64().unwrap())];
            for b in im["bracket"].as_array().unwrap() {
                f.push((b["file"].as_str().unwrap().to_string(), b["exposure"].as_f64().unwrap()));
            }
            f
        };
        for ((fa, ea), (fb, eb)) in frames(was).iter().zip(frames(is)) {
            assert_eq!(*fa, fb);
            assert!((ea / eb / scale - 1.0).abs() < 1e-3, "{fa}: exposure {ea} was, {eb} is");
        }
    }
    // The set it made fits.
    let maps = dir.path().join("maps");
    let out = ok(&["fit", s, "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    assert!(out.contains("converged"), "{out}");
    // It does not replace a manifest without --force.
    input_error(&["captures", "init", s, "--directions", t, "--width-mm", "50", "--height-mm", "50"], &["--force"]);
}

#[test]
fn init_from_a_rigs_readings_and_its_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "tiff", &["--format", "tiff"]);
    let original = json(&set.join("captures.json"));
    std::fs::remove_file(set.join("captures.json")).unwrap();
    // A direct-mode rig: the readings are the angles, the light's azimuth fixed at 180°.
    let rig = dir.path().join("rig.toml");
    std::fs::write(
        &rig,
        "[kinematics]\nmode = \"direct\"\nfixed = { light_phi = 180.0 }\n[devices.stage]\nkind = \"smc100\"\n\
         port = \"unused\"\n[axes.light_theta]\ndevice = \"stage\"\naddress = 1\nmin = 0.0\nmax = 90.0\n\
         [axes.view_theta]\ndevice = \"stage\"\naddress = 2\nmin = 0.0\nmax = 90.0\n[axes.view_phi]\n\
         device = \"stage\"\naddress = 3\n",
    )
    .unwrap();
    let mut poses = String::from("file,light_theta,view_theta,view_phi,exposure\n");
    for im in original["images"].as_array().unwrap() {
        let (l, v) = (&im["light"], &im["view"]);
        assert_eq!(l["phi"], 180.0);
        poses += &format!(
            "{},{},{},{},{}\n",
            im["file"].as_str().unwrap(),
            l["theta"],
            v["theta"],
            v["phi"],
            im["exposure"]
        );
    }
    let poses_path = dir.path().join("poses.csv");
    std::fs::write(&poses_path, poses).unwrap();
    let (s, r, p) = (set.to_str().unwrap(), rig.to_str().unwrap(), poses_path.to_str().unwrap());
    ok(&["captures", "init", s, "--rig", r, "--poses", p, "--width-mm", "50", "--height-mm", "50"]);
    let made = json(&set.join("captures.json"));
    for (was, is) in original["images"].as_array().unwrap().iter().zip(made["images"].as_array().unwrap()) {
        assert_eq!(was["file"], is["file"]);
        assert_eq!(was["exposure"], is["exposure"]);
        for field in ["light", "view"] {
            for angle in ["theta", "phi"] {
                let (x, y) = (was[field][angle].as_f64().unwrap(), is[field][angle].as_f64().unwrap());
                let d = if angle == "phi" {
                    ((x - y).rem_euclid(360.0)).min((y - x).rem_euclid(360.0))
                } else {
                    (x - y).abs()
                };
                assert!(d < 1e-6 || (angle == "phi" && was[field]["theta"] == 0.0), "{field}.{angle}: {x} was, {y} is");
            }
        }
        assert_eq!(is["encoding"], "linear");
    }
    // Refusals name the row or the flag, exit 2, and write nothing.
    std::fs::remove_file(set.join("captures.json")).unwrap();
    let table = dir.path().join("bad.csv");
    std::fs::write(&table, "file,theta_i,phi_i,theta_r,phi_r\nmissing.tif,17.5,180,0,0\n").unwrap();
    let t = table.to_str().unwrap();
    input_error(
        &["captures", "init", s, "--directions", t, "--width-mm", "50", "--height-mm", "50"],
        &["missing.tif", "does not exist"],
    );
    std::fs::write(&table, "file,theta_i,phi_i,theta_r,phi_r\n000.tif,97.5,180,0,0\n").unwrap();
    input_error(&["captures", "init", s, "--directions", t, "--width-mm", "50", "--height-mm", "50"], &["bad.csv"]);
    std::fs::write(&table, "file,theta_i,phi_i,theta_r,phi_r\n000.tif,17.5,180,0,0\n001.tif,17.5,180,0,0\n").unwrap();
    input_error(
        &["captures", "init", s, "--directions", t, "--width-mm", "50", "--height-mm", "50"],
        &["bad.csv: line 3", "001.tif", "bracket"],
    );
    std::fs::write(&table, "file,theta_i,phi_i,theta_r,phi_r\n000.tif,17.5,180,0,0\n").unwrap();
    input_error(&["captures", "init", s, "--directions", t, "--width-mm", "-5", "--height-mm", "50"], &["width_mm"]);
    assert!(!set.join("captures.json").exists());
}

#[test]
fn check_reports_saturation_coverage_and_which_models_the_design_determines() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulate(dir.path(), "png", &["--exposure-factor", "2"]);
    let n = json(&set.join("captures.json"))["images"].as_array().unwrap().len();
    let s = set.to_str().unwrap();
    let plot = dir.path().join("coverage.png");
    let out = ok(&["captures", "check", s, "--plot", plot.to_str().unwrap()]);
    assert!(out.contains(&format!("{n} captures from {n} files")), "{out}");
    assert!(out.contains("texel grid 12×12, RGB"), "{out}");
    assert!(out.contains("model tson    can be fitted"), "{out}");
    // The overexposed set has saturated texels, and the table says how many for each capture.
    let saturated: Vec<f64> = out
        .lines()
        .filter(|l| l.contains(".png "))
        .map(|l| l.split_whitespace().rev().nth(1).unwrap().trim_end_matches('%').parse().unwrap())
        .collect();
    assert_eq!(saturated.len(), n, "{out}");
    assert!(saturated.iter().any(|&f| f > 0.0) && saturated.contains(&0.0), "{out}");
    let png = image::open(&plot).unwrap();
    assert!(png.width() >= 300 && png.height() >= 300);
    // Only the captures off the mirror directions: TSON cannot be determined, Oren–Nayar can.
    let mut manifest = json(&set.join("captures.json"));
    let images = manifest["images"].as_array_mut().unwrap();
    images.retain(|im| {
        let (l, v) = (&im["light"], &im["view"]);
        let mirror = (l["theta"].as_f64().unwrap() - v["theta"].as_f64().unwrap()).abs() < 25.0;
        !mirror
    });
    assert!(images.len() >= 3);
    let first = images[0]["file"].as_str().unwrap().to_string();
    std::fs::write(set.join("captures.json"), serde_json::to_string(&manifest).unwrap()).unwrap();
    let out = ok(&["captures", "check", s]);
    assert!(out.contains("model tson    cannot be determined: no valid capture samples the specular lobe"), "{out}");
    assert!(out.contains("model on      can be fitted"), "{out}");
    // A bad set is refused as the fit would refuse it; the plot never goes into the set.
    input_error(&["captures", "check", s, "--plot", set.join("c.png").to_str().unwrap()], &["inside the capture set"]);
    std::fs::remove_file(set.join(&first)).unwrap();
    input_error(&["captures", "check", s], &[first.as_str(), "does not exist"]);
}
