//! Adaptive planning from the command line: `tson plan next` on simulated capture sets (picks
//! that repeat no capture, stay within the rig's reach, and are the same from a fit on disk as
//! from one in memory; bad input refused naming the flag), and `tson acquire --adaptive` on a
//! simulated camera rig (maps within tolerance of the truth, the same sequence after kill -9 and
//! resume as without, no capture twice, the target standard error as a stop, a saturating pick
//! taken at a shorter exposure where the rig sets the camera's).

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const TSON: &str = env!("CARGO_BIN_EXE_tson");

/// A direct-mode camera rig: θi on a GRBL axis (φi fixed at 180°, at most `max_light`), θr and
/// φr on two SMC100 axes, a tethered camera writing into `incoming`.
fn camera_rig(incoming: &Path, max_light: f64) -> String {
    format!(
        r#"
[kinematics]
mode = "direct"
fixed = {{ light_phi = 180.0 }}

[devices.lamp]
kind = "grbl"
port = "unused"
timeout_ms = 300
retries = 8
[devices.stage]
kind = "smc100"
port = "unused"
timeout_ms = 300
retries = 8
[devices.camera]
kind = "folder-camera"
path = "{}"
timeout_ms = 100
measure_timeout_ms = 10000

[axes.light_theta]
device = "lamp"
axis = "X"
min = 0.0
max = {max_light}
[axes.view_theta]
device = "stage"
address = 1
min = 0.0
max = 90.0
[axes.view_phi]
device = "stage"
address = 2

[sample]
sigma = 0.3
k = 0.05
albedo = 0.4
"#,
        incoming.display()
    )
}

struct Sim {
    child: Child,
    rig: PathBuf,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the simulated camera rig; returns once its devices are listed.
fn simulate_rig(dir: &Path, name: &str) -> Sim {
    simulate_rig_of(dir, name, &camera_rig(&dir.join(format!("{name}-incoming")), 90.0))
}

/// Starts the simulated rig of rig.toml `text`; returns once its devices are listed.
fn simulate_rig_of(dir: &Path, name: &str, text: &str) -> Sim {
    let rig = dir.join(format!("{name}.toml"));
    std::fs::write(&rig, text).unwrap();
    let out = dir.join(format!("{name}-sim.toml"));
    let links = dir.join(format!("{name}-links"));
    let mut child = Command::new(TSON)
        .args(["sim-devices", "--rig", rig.to_str().unwrap(), "--dir", links.to_str().unwrap()])
        .args(["--rig-out", out.to_str().unwrap(), "--speed", "100"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    for _ in 0..2 {
        assert!(lines.next().unwrap().unwrap().contains("\"device\""));
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while !out.exists() {
        assert!(Instant::now() < deadline, "no simulated rig file");
        std::thread::sleep(Duration::from_millis(10));
    }
    Sim { child, rig: out }
}

fn tson(args: &[&str]) -> Output {
    Command::new(TSON).args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// Refused as bad input: exit code 2, nothing on standard output; the message.
fn refused(args: &[&str]) -> String {
    let o = tson(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(o.stdout.is_empty(), "{args:?} printed {}", String::from_utf8_lossy(&o.stdout));
    err
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn unit(theta: f64, phi: f64) -> [f64; 3] {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// A capture's invariants under rotation about the normal: cos θi, cos θr, l·v.
fn invariants(light: &Value, view: &Value) -> [f64; 3] {
    let a = |v: &Value| (v["theta"].as_f64().unwrap(), v["phi"].as_f64().unwrap());
    let (l, v) = (unit(a(light).0, a(light).1), unit(a(view).0, a(view).1));
    [l[2], v[2], l[0] * v[0] + l[1] * v[1] + l[2] * v[2]]
}

fn same(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < 1e-4)
}

/// A 16² simulated set of the mixed sample under a 14-capture equal-area plan.
fn small_set(dir: &Path) -> PathBuf {
    let plan = dir.join("seed.json");
    ok(&["plan", "--faces", "12", "--incident", "30,180", "--incident", "60,180", "--out", plan.to_str().unwrap()]);
    let set = dir.join("set");
    ok(&[
        "simulate",
        "--preset",
        "mixed",
        "--size",
        "16",
        "--views",
        plan.to_str().unwrap(),
        "--out",
        set.to_str().unwrap(),
    ]);
    set
}

#[test]
fn plan_next_picks_new_reachable_captures_the_same_from_maps_on_disk() {
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let s = set.to_str().unwrap();
    let out = dir.path().join("next.json");
    let report: Value = serde_json::from_str(&ok(&[
        "plan",
        "next",
        s,
        "--count",
        "4",
        "--backend",
        "cpu",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]))
    .unwrap();
    let picks = report["picks"].as_array().unwrap();
    assert_eq!(picks.len(), 4);
    assert_eq!(report["captures_in_set"], 14);
    assert_eq!(report["candidates"], 3600, "every pair of 60 faces");
    // None repeats a capture of the set, or another pick, up to a rotation about the normal.
    let manifest = json(&set.join("captures.json"));
    let mut seen: Vec<[f64; 3]> =
        manifest["images"].as_array().unwrap().iter().map(|im| invariants(&im["light"], &im["view"])).collect();
    for p in picks {
        let i = invariants(&p["capture"]["light"], &p["capture"]["view"]);
        assert!(!seen.iter().any(|&s| same(s, i)), "{p} repeats a capture");
        seen.push(i);
        assert!(p["gain"].as_f64().unwrap() > 0.0, "{p}");
    }
    // Gains fall pick after pick (each pick updates the information).
    let gains: Vec<f64> = picks.iter().map(|p| p["gain"].as_f64().unwrap()).collect();
    assert!(gains.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-9)), "{gains:?}");
    // The plan file holds the picks, in order.
    let plan = json(&out);
    assert_eq!(plan["captures"].as_array().unwrap().len(), 4);
    assert_eq!(plan["captures"][0], picks[0]["capture"]);
    // The same picks from the set's fit on disk.
    let maps = dir.path().join("maps");
    ok(&["fit", s, "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    let again: Value =
        serde_json::from_str(&ok(&["plan", "next", s, "--count", "4", "--maps", maps.to_str().unwrap(), "--json"]))
            .unwrap();
    assert_eq!(again["picks"], report["picks"]);
    // A rig whose lamp reaches 45° at φ 180° only: every pick within its reach, as the rig can take it.
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, camera_rig(&dir.path().join("incoming"), 45.0)).unwrap();
    let reach: Value = serde_json::from_str(&ok(&[
        "plan",
        "next",
        s,
        "--count",
        "3",
        "--maps",
        maps.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert!(reach["candidates"].as_u64().unwrap() < 3600);
    for p in reach["picks"].as_array().unwrap() {
        let light = &p["capture"]["light"];
        assert!(
            light["theta"].as_f64().unwrap() <= 45.0 && (light["phi"].as_f64().unwrap() - 180.0).abs() < 1e-9,
            "{p}"
        );
    }
    // The table names each pick with its gain.
    let table = ok(&["plan", "next", s, "--count", "2", "--maps", maps.to_str().unwrap()]);
    assert_eq!(table.lines().filter(|l| l.trim_start().starts_with(char::is_numeric)).count(), 2, "{table}");
}

#[test]
fn plan_next_refuses_bad_input_naming_the_flag_or_file() {
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let s = set.to_str().unwrap();
    assert!(refused(&["plan", "next", s, "--count", "0", "--backend", "cpu"]).contains("--count"));
    assert!(refused(&["plan", "next", s, "--faces", "0", "--backend", "cpu"]).contains("--faces"));
    assert!(refused(&["plan", "next", s, "--exposure", "-1", "--backend", "cpu"]).contains("--exposure"));
    // Maps of another set, or of fewer captures than the set has now.
    let other = dir.path().join("other");
    ok(&["simulate", "--preset", "brick", "--size", "8", "--views", "12", "--out", other.to_str().unwrap()]);
    let maps = dir.path().join("other-maps");
    ok(&["fit", other.to_str().unwrap(), "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    assert!(refused(&["plan", "next", s, "--maps", maps.to_str().unwrap()]).contains("was fitted to"));
    // A rig that reaches none of the candidates (its camera stays within half a degree of the normal).
    let rig = dir.path().join("rig.toml");
    std::fs::write(
        &rig,
        camera_rig(&dir.path().join("incoming"), 90.0)
            .replace("mode = \"direct\"", "mode = \"direct\"\n")
            .replace("max = 90.0\n[axes.view_phi]", "max = 0.5\n[axes.view_phi]"),
    )
    .unwrap();
    let e = refused(&["plan", "next", s, "--faces", "4", "--rig", rig.to_str().unwrap(), "--backend", "cpu"]);
    assert!(e.contains("reaches none"), "{e}");
    assert!(refused(&["plan", "next", dir.path().join("none").to_str().unwrap()]).contains("none"));
}

/// The sequence of an adaptive run: (light, view) invariants and gains, from adaptive.json.
fn sequence(out: &Path) -> Vec<Value> {
    json(&out.join("adaptive.json"))["sequence"].as_array().unwrap().clone()
}

fn adaptive_args<'a>(rig: &'a str, out: &'a str, budget: &'a str) -> Vec<&'a str> {
    vec!["acquire", "--adaptive", "--budget", budget, "--faces", "12", "--rig", rig, "--out", out]
}

#[test]
fn an_adaptive_run_fits_the_truth_and_resumes_after_kill_9_with_the_same_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate_rig(dir.path(), "cam");
    let rig = sim.rig.to_str().unwrap().to_string();
    // Uninterrupted.
    let whole = dir.path().join("whole");
    let said = ok(&adaptive_args(&rig, whole.to_str().unwrap(), "12"));
    assert!(said.contains("12 captures (the budget spent)"), "{said}");
    let reference = sequence(&whole);
    assert_eq!(reference.len(), 12);
    assert!(
        reference[..6].iter().all(|s| s["gain"].is_null())
            && reference[6..].iter().all(|s| s["gain"].as_f64().unwrap() > 0.0)
    );
    // No capture twice, up to a rotation about the normal.
    let inv: Vec<[f64; 3]> = reference.iter().map(|s| invariants(&s["light"], &s["view"])).collect();
    for i in 0..inv.len() {
        assert!(!inv[..i].iter().any(|&o| same(o, inv[i])), "capture {i} repeats one: {:?}", reference[i]);
    }
    // The capture set fits back to the simulated sample.
    let maps = dir.path().join("maps");
    ok(&["fit", whole.to_str().unwrap(), "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    let stats = &json(&maps.join("summary.json"))["stats"];
    assert!((stats["median_sigma"].as_f64().unwrap() - 0.3).abs() < 2e-3, "{stats}");
    assert!((stats["median_k"].as_f64().unwrap() - 0.05).abs() < 2e-3, "{stats}");
    // Killed at random points, resumed each time: the same sequence, each capture recorded once.
    let out = dir.path().join("killed");
    let o = out.to_str().unwrap();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut kills = 0;
    loop {
        let mut args = adaptive_args(&rig, o, "12");
        if out.join("journal.jsonl").exists() || out.join("adaptive.json").exists() {
            args.push("--resume");
        }
        let mut child = Command::new(TSON).args(&args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        std::thread::sleep(Duration::from_millis(100 + rng % 600));
        if child.try_wait().unwrap().is_some() || kills >= 8 {
            assert!(child.wait().unwrap().success());
            break;
        }
        child.kill().unwrap();
        child.wait().unwrap();
        kills += 1;
    }
    assert!(kills >= 3, "only {kills} kills before the run finished");
    ok(&[adaptive_args(&rig, o, "12"), vec!["--resume"]].concat());
    assert_eq!(sequence(&out), reference, "the resumed run chose another sequence");
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let mut captures: Vec<u64> = journal
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter_map(|r| r.get("capture").and_then(Value::as_u64))
        .collect();
    captures.sort();
    captures.dedup();
    assert_eq!(captures, (0..12).collect::<Vec<u64>>());
    // Another budget on the same folder is another run: refused, naming what it was started with.
    let e = refused(&[adaptive_args(&rig, o, "14"), vec!["--resume"]].concat());
    assert!(e.contains("started with"), "{e}");
}

#[test]
fn an_adaptive_run_stops_at_the_target_standard_error_and_refuses_what_it_cannot_run() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate_rig(dir.path(), "cam");
    let rig = sim.rig.to_str().unwrap().to_string();
    let out = dir.path().join("run");
    let said = ok(&[adaptive_args(&rig, out.to_str().unwrap(), "30"), vec!["--target-stderr", "0.01"]].concat());
    assert!(said.contains("target standard error reached"), "{said}");
    let run = json(&out.join("adaptive.json"));
    let n = run["sequence"].as_array().unwrap().len();
    assert!(n < 30, "{n} captures");
    let p95 = run["stderr_p95"].as_array().unwrap();
    assert!(p95.iter().all(|v| v.as_f64().unwrap() <= 0.01), "{run}");
    // A budget smaller than the seed, a target that is no standard error, a plan with --adaptive.
    let o = dir.path().join("other");
    assert!(refused(&adaptive_args(&rig, o.to_str().unwrap(), "3")).contains("--budget"));
    let e = refused(&[adaptive_args(&rig, o.to_str().unwrap(), "10"), vec!["--target-stderr", "-1"]].concat());
    assert!(e.contains("--target-stderr"), "{e}");
    let e = tson(&[
        "acquire",
        "--adaptive",
        "--plan",
        "paper",
        "--budget",
        "9",
        "--rig",
        &rig,
        "--out",
        o.to_str().unwrap(),
    ]);
    assert_eq!(e.status.code(), Some(2));
    // A folder holding a run already, without --resume.
    assert!(refused(&adaptive_args(&rig, out.to_str().unwrap(), "30")).contains("--resume"));
}

/// A glossy sample whose specular peaks saturate the camera at the base exposure, on a rig that
/// sets the camera's exposure: the picks that would saturate are taken shorter (down to
/// `min_exposure`), their images hold their peaks unclipped, captures.json records each image's
/// exposure as adaptive.json chose it, and the set fits back to the sample. Without exposure
/// control no exposure is chosen or recorded.
#[test]
fn an_adaptive_run_shortens_the_exposure_of_a_pick_that_would_saturate() {
    let dir = tempfile::tempdir().unwrap();
    let glossy = |name: &str| {
        camera_rig(&dir.path().join(format!("{name}-incoming")), 90.0)
            .replace("sigma = 0.3\nk = 0.05\nalbedo = 0.4", "sigma = 0.15\nk = 0.3\nalbedo = 0.6\ncamera_gain = 1.5")
    };
    let controlled = glossy("exp").replace(
        "measure_timeout_ms = 10000\n",
        "measure_timeout_ms = 10000\nexposure_command = [\"set-exposure\", \"{exposure}\"]\nmin_exposure = 0.05\n",
    );
    let sim = simulate_rig_of(dir.path(), "exp", &controlled);
    let out = dir.path().join("run");
    ok(&adaptive_args(sim.rig.to_str().unwrap(), out.to_str().unwrap(), "14"));
    let steps = sequence(&out);
    let manifest = json(&out.join("captures.json"));
    let images = manifest["images"].as_array().unwrap();
    assert_eq!(images.len(), 14);
    let mut shortened = 0;
    for (i, (step, image)) in steps.iter().zip(images).enumerate() {
        let chosen = step["exposure"].as_f64().unwrap_or(1.0);
        assert_eq!(image["exposure"].as_f64(), Some(chosen), "capture {i}: {step} against {image}");
        if chosen < 1.0 {
            shortened += 1;
            assert!(chosen >= 0.05, "capture {i} below min_exposure: {chosen}");
            let png = image::open(out.join(image["file"].as_str().unwrap())).unwrap().to_rgb16();
            let peak = png.pixels().map(|p| p[0]).max().unwrap();
            assert!(peak < u16::MAX, "capture {i} still saturates at {chosen}");
            assert!(f64::from(peak) / chosen > 0.9 * f64::from(u16::MAX), "capture {i} needed no shortening");
        }
    }
    assert!(shortened >= 1, "no pick was shortened: {steps:?}");
    let maps = dir.path().join("maps");
    ok(&["fit", out.to_str().unwrap(), "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    let stats = &json(&maps.join("summary.json"))["stats"];
    assert!((stats["median_sigma"].as_f64().unwrap() - 0.15).abs() < 2e-3, "{stats}");
    assert!((stats["median_k"].as_f64().unwrap() - 0.3).abs() < 2e-3, "{stats}");
    // The same sample on a rig that cannot set the exposure.
    let sim = simulate_rig_of(dir.path(), "fixed", &glossy("fixed"));
    let fixed = dir.path().join("fixed-run");
    ok(&adaptive_args(sim.rig.to_str().unwrap(), fixed.to_str().unwrap(), "8"));
    assert!(sequence(&fixed).iter().all(|s| s.get("exposure").is_none()));
    assert!(json(&fixed.join("captures.json"))["images"]
        .as_array()
        .unwrap()
        .iter()
        .all(|i| i.get("exposure").is_none()));
}
