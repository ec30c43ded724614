//! The paper's analyses as commands: `tson plan`, `tson profile`, `tson texture`, `tson report`
//! (its in-plane data on simulated samples; the page itself is opened in Chromium by
//! tests/browser/report.test.mjs).

use std::path::Path;
use std::process::{Command, Output};

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) -> String {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn input_error(args: &[&str], needles: &[&str]) {
    let o = tson(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
}

#[test]
fn the_paper_plan_is_table_2_and_its_reduction() {
    let plan: serde_json::Value = serde_json::from_str(&ok(&["plan", "--paper", "--json"])).unwrap();
    assert_eq!(plan["hemisphere"].as_array().unwrap().len(), 40);
    assert_eq!(plan["hemisphere"][20], serde_json::json!({"index": 21, "theta": 49.9, "phi": -85.3}));
    assert_eq!(plan["hemisphere"][0], serde_json::json!({"index": 1, "theta": 37.4, "phi": 36.0}));
    assert_eq!(plan["reduced"].as_array().unwrap().len(), 22);
    assert_eq!(plan["incident"].as_array().unwrap().len(), 3);
    let captures = plan["captures"].as_array().unwrap();
    assert_eq!(captures.len(), 69);
    assert!(captures.iter().all(|c| c["light"]["phi"] == 180.0));
    let table = ok(&["plan", "--paper"]);
    assert!(table.contains("22 views per incidence") && table.contains("captures: 69"), "{table}");
    let faces: serde_json::Value = serde_json::from_str(&ok(&["plan", "--faces", "100", "--json"])).unwrap();
    assert_eq!(faces["hemisphere"].as_array().unwrap().len(), 100);
    assert!(ok(&["plan", "--faces", "100"]).contains("every face 2π/100 sr"));
    input_error(&["plan", "--faces", "0"], &["--faces"]);
    input_error(&["plan", "--faces", "10", "--incident", "95,0"], &["--incident", "95,0"]);
    input_error(&["plan"], &["--paper", "--faces"]);
}

#[test]
fn profile_parameters_of_files_and_their_mean() {
    let dir = tempfile::tempdir().unwrap();
    // A triangle wave (slope angle atan(4A/P) everywhere) as CSV, a step as two columns.
    let (a, p) = (30.0f64, 400.0f64);
    let mut csv = String::from("x,z\n");
    for i in 0..=200 {
        let t = (i % 20) as f64 / 20.0;
        csv += &format!("{},{}\n", i as f64 * p / 20.0, a * if t < 0.5 { 4.0 * t - 1.0 } else { 3.0 - 4.0 * t });
    }
    std::fs::write(dir.path().join("triangle.csv"), csv).unwrap();
    let step: String = (0..100).map(|i| format!("{} {}\n", 2 * i, if i >= 70 { 7 } else { 0 })).collect();
    std::fs::write(dir.path().join("step.txt"), format!("# x z (µm)\n{step}")).unwrap();
    let (tri, stp) = (dir.path().join("triangle.csv"), dir.path().join("step.txt"));
    let out: serde_json::Value =
        serde_json::from_str(&ok(&["profile", tri.to_str().unwrap(), stp.to_str().unwrap(), "--json"])).unwrap();
    let lines = out["lines"].as_array().unwrap();
    assert_eq!(lines.len(), 2);
    let sigma_tri = (4.0 * a / p).atan();
    assert!((lines[0]["sigma"].as_f64().unwrap() - sigma_tri).abs() < 1e-9 * sigma_tri);
    assert_eq!(lines[0]["Rt"], 60.0);
    assert_eq!(lines[1]["Rt"], 7.0);
    assert!((lines[1]["Rz"].as_f64().unwrap() - 1.4).abs() < 1e-12);
    assert!(lines[0]["file"].as_str().unwrap().ends_with("triangle.csv"));
    assert!((out["mean"]["Rt"].as_f64().unwrap() - 33.5).abs() < 1e-12);
    assert!(ok(&["profile", tri.to_str().unwrap()]).contains("mean"));
    std::fs::write(dir.path().join("bad.csv"), "x,z\n0,1\n1,oops\n").unwrap();
    let bad = dir.path().join("bad.csv");
    input_error(&["profile", bad.to_str().unwrap()], &["bad.csv:3", "oops"]);
    input_error(&["profile", dir.path().join("none.csv").to_str().unwrap()], &["none.csv"]);
}

/// A plan in the plane of incidence at `theta_i`: views every degree on both sides and the normal.
fn in_plane_plan(dir: &Path, theta_i: f64) -> String {
    let mut captures = Vec::new();
    for t in (-88..=88).filter(|t| *t != 0) {
        let view = serde_json::json!({"theta": f64::from(t).abs(), "phi": if t > 0 { 180.0 } else { 0.0 }});
        captures.push(serde_json::json!({"light": {"theta": theta_i, "phi": 180.0}, "view": view}));
    }
    captures.push(serde_json::json!({"light": {"theta": theta_i, "phi": 180.0}, "view": {"theta": 0.0, "phi": 0.0}}));
    let plan = serde_json::json!({"hemisphere": [], "incident": [{"theta": theta_i, "phi": 180.0}], "reduced": [], "captures": captures});
    let path = dir.join(format!("in-plane-{theta_i}.json"));
    std::fs::write(&path, plan.to_string()).unwrap();
    path.to_str().unwrap().to_string()
}

/// The in-plane curve of a simulated preset in `report.json`: (signed θr, value) pairs.
fn in_plane_curve(dir: &Path, preset: &str, theta_i: f64) -> Vec<(f64, f64)> {
    let set = dir.join(preset);
    let plan = in_plane_plan(dir, theta_i);
    ok(&[
        "simulate",
        "--preset",
        preset,
        "--size",
        "16",
        "--noise",
        "0",
        "--unsaturated",
        "--views",
        &plan,
        "--out",
        set.to_str().unwrap(),
    ]);
    let report = dir.join(format!("report-{preset}"));
    ok(&[
        "report",
        set.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
        "--backend",
        "cpu",
        "--window",
        "16",
        "--subsample",
        "8",
    ]);
    let data: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap()).unwrap();
    let curve = &data["inputs"][0]["in_plane"][0];
    assert_eq!(curve["light"]["theta"], theta_i);
    curve["points"].as_array().unwrap().iter().map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect()
}

#[test]
fn in_plane_data_peaks_at_the_mirror_for_the_tile_and_rises_both_ways_for_the_brick() {
    let dir = tempfile::tempdir().unwrap();
    // At the paper's θi = 17.5° (Torrance–Sparrow's 1/cos θr moves the peak off the mirror by
    // about 4σ² tan θr: 0.8° here, 2° at 37.4°).
    let tile = in_plane_curve(dir.path(), "smooth-tile", 17.5);
    assert_eq!(tile.len(), 177);
    let peak = tile.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert!((peak.0 + 17.5).abs() <= 2.0, "the tile's peak is at θr = {}°", peak.0);
    assert!(peak.1 > 1.4, "a glossy peak: {}", peak.1);

    let brick = in_plane_curve(dir.path(), "brick", 79.2);
    let at = |t: f64| brick.iter().find(|p| p.0 == t).unwrap().1;
    assert!((at(0.0) - 1.0).abs() < 1e-6);
    // Toward the source (back-scattering of the rough diffuse term) and toward the mirror.
    assert!(at(75.0) > at(30.0) && at(75.0) > 1.5, "toward the source: {} at 30°, {} at 75°", at(30.0), at(75.0));
    assert!(
        at(-75.0) > at(-30.0) && at(-75.0) > 1.5,
        "toward the mirror: {} at −30°, {} at −75°",
        at(-30.0),
        at(-75.0)
    );
}

#[test]
fn texture_analysis_of_a_capture_set() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("brick");
    ok(&["simulate", "--preset", "brick", "--size", "64", "--out", set.to_str().unwrap()]);
    let figures = dir.path().join("figures");
    let out: serde_json::Value =
        serde_json::from_str(&ok(&["texture", set.to_str().unwrap(), "--out", figures.to_str().unwrap()])).unwrap();
    assert_eq!((out["window"].as_u64(), out["subsample"].as_u64()), (Some(64), Some(32)));
    let images = out["images"].as_array().unwrap();
    assert_eq!(images.len(), 69);
    for im in images {
        assert_eq!(im["histogram"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).sum::<u64>(), 32 * 32);
    }
    let sets = out["sets"].as_array().unwrap();
    // Type I: 23 views at three lights each; type II: three lights with 23 views each.
    assert_eq!(sets.iter().filter(|s| s["kind"] == "I").count(), 23);
    let type_ii: Vec<_> = sets.iter().filter(|s| s["kind"] == "II").collect();
    assert_eq!(type_ii.len(), 3);
    for s in sets {
        let shares: f64 = s["pca"]["shares"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
        assert!((shares - 1.0).abs() < 1e-9, "{shares}");
    }
    // The brick's courses repeat every quarter of the sample: texture elements of millimetres.
    let size = out["element_size_mm"].as_f64().unwrap();
    assert!(size > 0.1 && size < 25.0, "{size} mm");
    for f in ["histograms.png", "histograms.svg", "pca.png", "pca.svg", "spectrum.png", "texture.json"] {
        assert!(figures.join(f).is_file(), "{f}");
    }
    input_error(&["texture", set.to_str().unwrap(), "--subsample", "100"], &["--subsample"]);
}
