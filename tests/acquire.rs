//! Instrument drivers and acquisition over real pseudo-terminals: `tson sim-devices` simulates a
//! rig (a GRBL lamp arm, an SMC100 chain, a Photo Research spectroradiometer); `tson instrument`
//! and `tson acquire` drive it. Whole runs of the paper's plan, each fault with its recovery or its
//! clear error, `kill -9` at random points then `--resume`, Ctrl-C; numbers that are no values
//! refused, runs resumed only with their own plan, silent devices timed out as stated.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const TSON: &str = env!("CARGO_BIN_EXE_tson");

/// A direct-mode rig: θi on a GRBL axis (φi fixed at 180°), θr and φr on two SMC100 axes.
const RIG: &str = include_str!("data/rig-direct.toml");

struct Sim {
    child: Child,
    rig: PathBuf,
    links: PathBuf,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the simulators with extra flags; returns once every device is listed.
fn simulate(dir: &Path, name: &str, flags: &[&str]) -> Sim {
    simulate_rig(dir, name, RIG, 3, flags)
}

fn simulate_rig(dir: &Path, name: &str, text: &str, devices: usize, flags: &[&str]) -> Sim {
    let rig = dir.join(format!("{name}.toml"));
    std::fs::write(&rig, text).unwrap();
    let links = dir.join(format!("{name}-links"));
    let out = dir.join(format!("{name}-sim.toml"));
    let mut child = Command::new(TSON)
        .args([
            "sim-devices",
            "--rig",
            rig.to_str().unwrap(),
            "--dir",
            links.to_str().unwrap(),
            "--rig-out",
            out.to_str().unwrap(),
            "--speed",
            "100",
        ])
        .args(flags)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    for _ in 0..devices {
        let line = lines.next().unwrap().unwrap();
        assert!(line.contains("\"device\""), "{line}");
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while !out.exists() {
        assert!(Instant::now() < deadline, "no simulated rig file");
        std::thread::sleep(Duration::from_millis(10));
    }
    Sim { child, rig: out, links }
}

fn tson(args: &[&str]) -> Output {
    Command::new(TSON).args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = tson(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The journal's records (not its header); none where there is no journal (a run is written
/// from its first record on).
fn records(out: &Path) -> Vec<serde_json::Value> {
    let Ok(text) = std::fs::read_to_string(out.join("journal.jsonl")) else { return Vec::new() };
    text.lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|r| r.get("plan_sha256").is_none())
        .collect()
}

/// Refused as bad input: exit code 2, nothing on standard output; the message.
fn refused(args: &[&str]) -> String {
    let o = tson(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(o.stdout.is_empty(), "{args:?} printed {}", String::from_utf8_lossy(&o.stdout));
    err
}

/// A plan file of `tson plan` with 12 faces at one incident direction (7 captures).
fn small_plan(dir: &Path, name: &str, incident: &str) -> PathBuf {
    let plan = dir.join(name);
    ok(&["plan", "--faces", "12", "--incident", incident, "--out", plan.to_str().unwrap()]);
    plan
}

/// Every planned capture exactly once, in the journal and in points.csv.
fn assert_complete(out: &Path, n: usize) {
    let mut captures: Vec<u64> = records(out).iter().map(|r| r["capture"].as_u64().unwrap()).collect();
    captures.sort();
    assert_eq!(captures, (0..n as u64).collect::<Vec<_>>(), "journal captures");
    let points = std::fs::read_to_string(out.join("points.csv")).unwrap();
    assert_eq!(points.lines().count(), n + 1);
}

#[test]
fn instruments_answer_over_their_ports() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let port = |d: &str| sim.links.join(d).to_str().unwrap().to_string();
    let id: serde_json::Value =
        serde_json::from_str(&ok(&["instrument", "pr", "--port", &port("spectro"), "identify", "--json"])).unwrap();
    assert_eq!(id, serde_json::json!({"model": "PR-670", "serial": "67081234"}));
    let m: serde_json::Value =
        serde_json::from_str(&ok(&["instrument", "pr", "--port", &port("spectro"), "measure", "--json"])).unwrap();
    assert_eq!(m["wavelength_nm"].as_array().unwrap().len(), 101);
    assert!(m["integrated"].as_f64().unwrap() > 0.0 && m["peak_nm"].as_f64().is_some());
    let stage = port("stage");
    let before: serde_json::Value =
        serde_json::from_str(&ok(&["instrument", "smc100", "--port", &stage, "--address", "1", "position", "--json"]))
            .unwrap();
    assert_eq!(before["state"], "not referenced");
    // A move before homing is refused with the reason.
    let o = tson(&["instrument", "smc100", "--port", &stage, "--address", "1", "move", "10"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not referenced"));
    ok(&["instrument", "smc100", "--port", &stage, "--address", "1", "home"]);
    let moved: serde_json::Value = serde_json::from_str(&ok(&[
        "instrument",
        "smc100",
        "--port",
        &stage,
        "--address",
        "1",
        "move",
        "-12.5",
        "--json",
    ]))
    .unwrap();
    assert_eq!(moved, serde_json::json!({"position": -12.5, "state": "ready"}));
    let lamp = port("lamp");
    let status: serde_json::Value =
        serde_json::from_str(&ok(&["instrument", "grbl", "--port", &lamp, "status", "--json"])).unwrap();
    assert_eq!(status["state"], "Alarm");
    let o = tson(&["instrument", "grbl", "--port", &lamp, "move", "X=10"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("error:9"), "{}", String::from_utf8_lossy(&o.stderr));
    ok(&["instrument", "grbl", "--port", &lamp, "home"]);
    let moved: serde_json::Value =
        serde_json::from_str(&ok(&["instrument", "grbl", "--port", &lamp, "move", "X=30", "--json"])).unwrap();
    assert_eq!(moved["state"], "Idle");
    assert_eq!(moved["position"][0], 30.0);
    let o = tson(&["instrument", "grbl", "--port", &lamp, "move", "Q=1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = tson(&["instrument", "pr", "--port", dir.path().join("nothere").to_str().unwrap(), "identify"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot open"));
}

#[test]
fn a_whole_acquisition_of_the_paper_plan_fits_the_simulated_sample() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let out = dir.path().join("run");
    ok(&["acquire", "--plan", "paper", "--rig", sim.rig.to_str().unwrap(), "--out", out.to_str().unwrap(), "--live"]);
    assert_complete(&out, 69);
    let r = &records(&out)[0];
    for field in ["requested", "targets", "reached", "spectrum", "move_started", "measured"] {
        assert!(!r[field].is_null(), "record field {field}");
    }
    for field in ["raw", "peak_nm", "integrated", "wavelength_nm", "radiance"] {
        assert!(!r["spectrum"][field].is_null(), "record field spectrum.{field}");
    }
    assert!(r["spectrum"]["raw"].as_str().unwrap().starts_with("00000,"));
    let fit: serde_json::Value =
        serde_json::from_str(&ok(&["fit-points", out.join("points.csv").to_str().unwrap()])).unwrap();
    assert!((fit["sigma"].as_f64().unwrap() - 0.3524).abs() < 1e-4, "{fit}");
    assert!((fit["k"].as_f64().unwrap() - 0.0268).abs() < 1e-4, "{fit}");
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert_eq!(live["measurements"], 69);
    // A second run into the same folder must say --resume.
    let o = tson(&["acquire", "--plan", "paper", "--rig", sim.rig.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
}

#[test]
fn faults_are_recovered_or_reported_clearly() {
    let dir = tempfile::tempdir().unwrap();
    // Dropped and garbled replies (timeouts, strict parsing, retries), a device that vanishes and
    // comes back (reconnection), axes that lose their reference (re-homing): the run completes.
    let sim = simulate(
        dir.path(),
        "faulty",
        &["--drop", "0.02", "--garble", "0.02", "--vanish-after", "150", "--unreference-after", "7", "--seed", "3"],
    );
    let out = dir.path().join("faulty-run");
    let plan = dir.path().join("plan.json");
    ok(&["plan", "--faces", "24", "--incident", "37.4,180", "--out", plan.to_str().unwrap()]);
    let n = serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&plan).unwrap()).unwrap()["captures"]
        .as_array()
        .unwrap()
        .len();
    ok(&[
        "acquire",
        "--plan",
        plan.to_str().unwrap(),
        "--rig",
        sim.rig.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_complete(&out, n);
    drop(sim);

    // A device error code: non-zero exit, the code and its meaning.
    let sim = simulate(dir.path(), "weak", &["--device-error", "1", "--error-code", "1"]);
    let o = tson(&["instrument", "pr", "--port", sim.links.join("spectro").to_str().unwrap(), "measure"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("00001") && err.contains("light too weak") && err.contains("M5"), "{err}");
    drop(sim);

    // Every reply garbled: the error names the device, the command and the bytes.
    let sim = simulate(dir.path(), "garbled", &["--garble", "1"]);
    let o = tson(&[
        "instrument",
        "smc100",
        "--port",
        sim.links.join("stage").to_str().unwrap(),
        "--address",
        "1",
        "position",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("SMC100") && err.contains("1TP?") && (err.contains('#') || err.contains("no reply to")),
        "{err}"
    );
    drop(sim);

    // A plan the rig cannot reach is refused before anything moves.
    let sim = simulate(dir.path(), "reach", &[]);
    let high = dir.path().join("high.json");
    std::fs::write(&high, r#"{"hemisphere": [], "incident": [], "reduced": [], "captures": [{"light": {"theta": 30, "phi": 90}, "view": {"theta": 0, "phi": 0}}]}"#).unwrap();
    let o = tson(&[
        "acquire",
        "--plan",
        high.to_str().unwrap(),
        "--rig",
        sim.rig.to_str().unwrap(),
        "--out",
        dir.path().join("never").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("capture 0") && err.contains("light_phi is fixed at 180"), "{err}");
    assert!(!dir.path().join("never").exists());
    // A bad rig file names the field.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, RIG.replace("axis = \"X\"", "axis = \"Q\"")).unwrap();
    let o = tson(&[
        "acquire",
        "--plan",
        "paper",
        "--rig",
        bad.to_str().unwrap(),
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.toml") && err.contains("[axes.light_theta]"), "{err}");
}

#[test]
fn kill_9_at_random_points_then_resume_loses_and_repeats_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let out = dir.path().join("run");
    let rig = sim.rig.to_str().unwrap().to_string();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut kills = 0;
    while kills < 10 {
        let mut args = vec!["acquire", "--plan", "paper", "--rig", &rig, "--out", out.to_str().unwrap()];
        // A run killed before its first record left no journal: it starts again, as it began.
        if out.join("journal.jsonl").exists() {
            args.push("--resume");
        }
        let mut child = Command::new(TSON).args(&args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        std::thread::sleep(Duration::from_millis(50 + rng % 400));
        if child.try_wait().unwrap().is_some() {
            break; // finished before the kill
        }
        // SIGKILL: no chance to clean up.
        child.kill().unwrap();
        child.wait().unwrap();
        kills += 1;
        // Whatever was recorded is complete records, each capture once.
        let mut seen = std::collections::BTreeSet::new();
        for r in records(&out) {
            assert!(seen.insert(r["capture"].as_u64().unwrap()), "capture {} twice", r["capture"]);
        }
    }
    assert!(kills >= 10, "only {kills} kills before the run finished");
    ok(&["acquire", "--plan", "paper", "--rig", &rig, "--out", out.to_str().unwrap(), "--resume"]);
    assert_complete(&out, 69);
}

#[test]
fn ctrl_c_stops_motion_and_leaves_the_journal_consistent() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let out = dir.path().join("run");
    let rig = sim.rig.to_str().unwrap().to_string();
    let child = Command::new(TSON)
        .args(["acquire", "--plan", "paper", "--rig", &rig, "--out", out.to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("motion stopped"));
    let partial = records(&out).len();
    assert!(partial > 0 && partial < 69, "{partial} records");
    ok(&["acquire", "--plan", "paper", "--rig", &rig, "--out", out.to_str().unwrap(), "--resume"]);
    assert_complete(&out, 69);
}

#[test]
fn a_camera_rig_acquires_a_capture_set_that_fits_and_resumes_by_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let incoming = dir.path().join("incoming");
    // The same axes, a tethered camera writing into a folder instead of the radiometer.
    let rig = RIG
        .replace("[devices.spectro]\nkind = \"pr\"\nport = \"unused\"\ntimeout_ms = 300\nmeasure_timeout_ms = 2000\nretries = 8\n",
            &format!("[devices.camera]\nkind = \"folder-camera\"\npath = \"{}\"\ntimeout_ms = 100\nmeasure_timeout_ms = 10000\n", incoming.display()))
        .replace("sigma = 0.3524", "sigma = 0.3")
        .replace("k = 0.0268", "k = 0.05");
    assert!(rig.contains("folder-camera"));
    let sim = simulate_rig(dir.path(), "camera", &rig, 2, &[]);
    let plan = dir.path().join("plan.json");
    ok(&["plan", "--faces", "12", "--incident", "30,180", "--incident", "60,180", "--out", plan.to_str().unwrap()]);
    let n = serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&plan).unwrap()).unwrap()["captures"]
        .as_array()
        .unwrap()
        .len();
    let out = dir.path().join("run");
    let run = |resume: bool| {
        let mut args = vec![
            "acquire",
            "--plan",
            plan.to_str().unwrap(),
            "--rig",
            sim.rig.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            args.extend(["--resume", "--live"]);
        }
        Command::new(TSON).args(args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap()
    };
    // Killed part way, then resumed.
    let mut child = run(false);
    std::thread::sleep(Duration::from_millis(1500));
    child.kill().unwrap();
    child.wait().unwrap();
    let before = records(&out).len();
    assert!(before < n, "{before} of {n} before the kill");
    assert!(run(true).wait().unwrap().success());
    let recs = records(&out);
    let mut captures: Vec<u64> = recs.iter().map(|r| r["capture"].as_u64().unwrap()).collect();
    captures.sort();
    assert_eq!(captures, (0..n as u64).collect::<Vec<_>>());
    for r in &recs {
        let im = &r["image"];
        let bytes = std::fs::read(out.join(im["file"].as_str().unwrap())).unwrap();
        assert_eq!(bytes.len() as u64, im["bytes"].as_u64().unwrap());
        assert_eq!(im["sha256"].as_str().unwrap().len(), 64);
    }
    // --live kept maps of the images so far, in the form `tson view` serves (and refreshes).
    let live = out.join("live-maps");
    assert!(live.join("maps.exr").is_file() && live.join("summary.json").is_file());
    let live_summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(live.join("summary.json")).unwrap()).unwrap();
    assert_eq!(live_summary["n_captures"].as_u64().unwrap() as usize, n);
    // The capture set fits back to the simulated sample.
    let maps = dir.path().join("maps");
    ok(&["fit", out.to_str().unwrap(), "--out", maps.to_str().unwrap(), "--backend", "cpu"]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(maps.join("summary.json")).unwrap()).unwrap();
    assert!((summary["stats"]["median_sigma"].as_f64().unwrap() - 0.3).abs() < 1e-3, "{summary}");
    assert!((summary["stats"]["median_k"].as_f64().unwrap() - 0.05).abs() < 1e-3, "{summary}");
}

/// The simulated tethered camera shoots once after each positioning move, not after homing: a
/// move that homing cuts across owes no picture (else an acquirer resumed after a kill, idle a
/// moment after homing, would take the home pose's picture for its next capture: the likely
/// cause of a camera rig's capture set once fitted with σ 0.017 off).
#[test]
fn the_tethered_camera_shoots_after_positioning_not_after_homing() {
    let dir = tempfile::tempdir().unwrap();
    let incoming = dir.path().join("incoming");
    let rig = RIG.replace(
        "[devices.spectro]\nkind = \"pr\"\nport = \"unused\"\ntimeout_ms = 300\nmeasure_timeout_ms = 2000\nretries = 8\n",
        &format!("[devices.camera]\nkind = \"folder-camera\"\npath = \"{}\"\ntimeout_ms = 100\nmeasure_timeout_ms = 10000\n", incoming.display()),
    );
    let rig_path = dir.path().join("shots.toml");
    std::fs::write(&rig_path, rig).unwrap();
    let links = dir.path().join("links");
    // At speed 1 moves and homing take seconds, so the commands below overlap them for certain.
    let mut child = Command::new(TSON)
        .args(["sim-devices", "--rig", rig_path.to_str().unwrap(), "--dir", links.to_str().unwrap(), "--speed", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    for _ in 0..2 {
        assert!(lines.next().unwrap().unwrap().contains("\"device\""));
    }
    let sim = Sim { child, rig: rig_path, links };
    let (lamp, stage) =
        (sim.links.join("lamp").to_str().unwrap().to_string(), sim.links.join("stage").to_str().unwrap().to_string());
    let pictures = || std::fs::read_dir(&incoming).map(|d| d.count()).unwrap_or(0);
    ok(&["instrument", "grbl", "--port", &lamp, "home"]);
    ok(&["instrument", "smc100", "--port", &stage, "--address", "1", "home"]);
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(pictures(), 0, "homing is no capture");
    ok(&["instrument", "grbl", "--port", &lamp, "move", "X=3"]);
    let deadline = Instant::now() + Duration::from_secs(5);
    while pictures() == 0 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(pictures(), 1, "one picture after a positioning move");
    // A two-second move, homed across a third of the way in (the other stage axis, not yet
    // referenced: a referenced one is not homed again).
    let mut long_move = Command::new(TSON)
        .args(["instrument", "grbl", "--port", &lamp, "move", "X=60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(600));
    ok(&["instrument", "smc100", "--port", &stage, "--address", "2", "home"]);
    assert!(long_move.wait().unwrap().success());
    std::thread::sleep(Duration::from_millis(800));
    assert_eq!(pictures(), 1, "a move homed across owes no picture");
    drop(sim);
}

/// NaN, infinities and values out of range, wherever a number is read — rig.toml, plan files,
/// `sim-devices` and `instrument` flags and targets — are refused with exit code 2 naming the file
/// and field or the flag, before anything moves or anything is written; the simulators are never
/// sent them, and go on answering.
#[test]
fn numbers_that_are_no_values_are_refused_naming_the_field_or_flag() {
    let dir = tempfile::tempdir().unwrap();
    let never = dir.path().join("never");
    let rig = dir.path().join("bad.toml");
    for (from, to, field) in [
        ("light_phi = 180.0", "light_phi = nan", "kinematics.fixed.light_phi"),
        ("light_phi = 180.0", "light_phi = 1e308", "kinematics.fixed.light_phi"),
        ("address = 2\n", "address = 2\nsettle_ms = 9223372036854775807\n", "[axes.view_phi].settle_ms"),
        ("timeout_ms = 300\nretries = 8\n[devices.stage]", "timeout_ms = 1e9\n", "bad.toml"),
    ] {
        assert!(RIG.contains(from), "{from}");
        std::fs::write(&rig, RIG.replacen(from, to, 1)).unwrap();
        let err =
            refused(&["acquire", "--plan", "paper", "--rig", rig.to_str().unwrap(), "--out", never.to_str().unwrap()]);
        assert!(err.contains("bad.toml") && err.contains(field), "{to}: {err}");
        assert_eq!(std::fs::read_to_string(&rig).unwrap(), RIG.replacen(from, to, 1), "the rig file is left as it was");
        assert!(!never.exists());
    }
    let links = dir.path().join("links");
    for (from, to, field) in [
        ("sigma = 0.3524", "sigma = -1.0", "[sample].sigma"),
        ("k = 0.0268", "k = 2.0", "[sample].k"),
        ("albedo = 0.4", "albedo = nan", "[sample].albedo"),
    ] {
        std::fs::write(&rig, RIG.replacen(from, to, 1)).unwrap();
        let err = refused(&["sim-devices", "--rig", rig.to_str().unwrap(), "--dir", links.to_str().unwrap()]);
        assert!(err.contains("bad.toml") && err.contains(field), "{to}: {err}");
    }
    std::fs::write(&rig, RIG).unwrap();
    for (flag, value) in [
        ("--speed", "inf"),
        ("--speed", "nan"),
        ("--drop", "nan"),
        ("--garble", "1.5"),
        ("--error-code", "0"),
        ("--vanish-after", "0"),
    ] {
        let err =
            refused(&["sim-devices", "--rig", rig.to_str().unwrap(), "--dir", links.to_str().unwrap(), flag, value]);
        assert!(err.contains(flag), "{flag} {value}: {err}");
    }
    assert!(!links.exists(), "nothing simulated");
    // A plan whose azimuth is no angle.
    let far = dir.path().join("far.json");
    std::fs::write(&far, r#"{"hemisphere": [], "incident": [], "reduced": [], "captures": [{"light": {"theta": 30, "phi": 1e308}, "view": {"theta": 0, "phi": 0}}]}"#).unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let err = refused(&[
        "acquire",
        "--plan",
        far.to_str().unwrap(),
        "--rig",
        sim.rig.to_str().unwrap(),
        "--out",
        never.to_str().unwrap(),
    ]);
    assert!(err.contains("far.json") && err.contains("captures[0].light") && err.contains("1e308"), "{err}");
    assert!(!never.exists());
    // Targets and flags of `tson instrument`.
    let port = |d: &str| sim.links.join(d).to_str().unwrap().to_string();
    let (stage, lamp, spectro) = (port("stage"), port("lamp"), port("spectro"));
    for target in ["nan", "inf", "1e308", "360.5"] {
        let err = refused(&["instrument", "smc100", "--port", &stage, "--address", "1", "move", target]);
        assert!(err.contains("DEG") && err.contains("360"), "{target}: {err}");
    }
    for target in ["X=nan", "X=inf", "X=1e308", "Y=-400"] {
        let err = refused(&["instrument", "grbl", "--port", &lamp, "move", target]);
        assert!(err.contains(target), "{target}: {err}");
    }
    assert!(refused(&["instrument", "grbl", "--port", &lamp, "move", "X=1", "X=2"]).contains("twice"));
    assert!(refused(&["instrument", "grbl", "--port", &lamp, "--timeout", "inf", "home"]).contains("--timeout"));
    assert!(refused(&["instrument", "smc100", "--port", &stage, "--address", "0", "position"]).contains("--address"));
    let err = refused(&["instrument", "pr", "--port", &spectro, "--measure-timeout", "nan", "measure"]);
    assert!(err.contains("--measure-timeout"), "{err}");
    // Every simulated device still answers.
    assert!(ok(&["instrument", "smc100", "--port", &stage, "--address", "1", "position"]).contains("axis 1"));
    assert!(ok(&["instrument", "grbl", "--port", &lamp, "status"]).contains("Alarm"));
    assert!(ok(&["instrument", "pr", "--port", &spectro, "identify"]).contains("PR-670"));
}

/// `--resume` goes on only with the plan the journal was started with (its header holds the plan's
/// digest); a journal from before the header goes on where its records are the plan's own
/// captures. A refusal leaves the journal as it was.
#[test]
fn a_run_is_resumed_only_with_its_own_plan() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let (a, b) = (small_plan(dir.path(), "a.json", "30,180"), small_plan(dir.path(), "b.json", "60,180"));
    let out = dir.path().join("run");
    let acquire = |plan: &Path, resume: bool| {
        let mut args = vec![
            "acquire".to_string(),
            "--plan".into(),
            plan.display().to_string(),
            "--rig".into(),
            sim.rig.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if resume {
            args.push("--resume".into());
        }
        args
    };
    let run = |args: Vec<String>| ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let refuse = |args: Vec<String>| refused(&args.iter().map(String::as_str).collect::<Vec<_>>());
    run(acquire(&a, false));
    assert_complete(&out, 7);
    let journal = out.join("journal.jsonl");
    let text = std::fs::read_to_string(&journal).unwrap();
    let header: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(header["format"], "tson-acquire-journal");
    assert_eq!(header["plan_sha256"].as_str().unwrap().len(), 64);
    // The other plan has as many captures: only the digest tells them apart.
    let err = refuse(acquire(&b, true));
    assert!(err.contains("another plan") && err.contains("journal.jsonl"), "{err}");
    assert_eq!(std::fs::read_to_string(&journal).unwrap(), text);
    run(acquire(&a, true));
    assert_complete(&out, 7);
    // A journal without a header (an older run's): its records decide.
    let legacy: String = text.lines().skip(1).map(|l| format!("{l}\n")).collect();
    std::fs::write(&journal, &legacy).unwrap();
    let err = refuse(acquire(&b, true));
    assert!(err.contains("no plan digest") && err.contains("capture 0"), "{err}");
    assert_eq!(std::fs::read_to_string(&journal).unwrap(), legacy);
    run(acquire(&a, true));
    assert_complete(&out, 7);
}

/// A device that never answers: the command says what it waits for and how long, and fails at
/// the stated `--timeout` with a message naming the device, the command and that timeout.
#[test]
fn a_silent_device_fails_at_the_stated_timeout_saying_so() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "silent", &["--drop", "1"]);
    let lamp = sim.links.join("lamp").to_str().unwrap().to_string();
    let o = tson(&["instrument", "grbl", "--port", &lamp, "--timeout", "1.5", "home"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("homing ($H): waiting up to 1.5 s (--timeout)"), "{err}");
    assert!(err.contains(&format!("GRBL at {lamp}: no reply to `$H` within 1.5s")), "{err}");
    assert!(o.stdout.is_empty());
}

/// At 5 % garbled replies, 2 % dropped and 5 % momentary radiometer errors (cannot sync), every
/// fault is retried as documented and the whole paper plan is measured, each capture once.
#[test]
fn a_whole_acquisition_through_garbled_replies_measures_every_capture_once() {
    let dir = tempfile::tempdir().unwrap();
    let rig = RIG.replace("retries = 8", "retries = 20");
    let flags = ["--garble", "0.05", "--drop", "0.02", "--device-error", "0.05", "--error-code", "3", "--seed", "11"];
    let sim = simulate_rig(dir.path(), "noisy", &rig, 3, &flags);
    let out = dir.path().join("run");
    ok(&["acquire", "--plan", "paper", "--rig", sim.rig.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_complete(&out, 69);
    assert_eq!(records(&out).len(), 69, "each capture once");
}

/// A start that fails before its first measurement leaves no journal to block the next run (nor
/// does a crash while the first record was written); a capture recorded twice counts once.
#[test]
fn a_failed_start_leaves_no_journal_and_a_capture_recorded_twice_counts_once() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), "rig", &[]);
    let plan = small_plan(dir.path(), "plan.json", "30,180");
    let text = std::fs::read_to_string(&sim.rig).unwrap();
    let lamp = sim.links.join("lamp").display().to_string();
    assert!(text.contains(&lamp));
    let unplugged = dir.path().join("unplugged.toml");
    std::fs::write(&unplugged, text.replace(&lamp, &format!("{lamp}-gone")).replace("retries = 8", "retries = 0"))
        .unwrap();
    let out = dir.path().join("run");
    let acquire = |rig: &Path, resume: bool| {
        let mut args = vec![
            "acquire",
            "--plan",
            plan.to_str().unwrap(),
            "--rig",
            rig.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            args.push("--resume");
        }
        tson(&args)
    };
    let o = acquire(&unplugged, false);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot open"));
    assert!(!out.join("journal.jsonl").exists(), "a failed start leaves no journal");
    // A journal torn in its first record (a crash as it was written) is no run either.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("journal.jsonl"), "{\"format\":\"tson-acquire-journal\",\"version\":1,\"plan_sha256\":\"00\",\"captures\":7}\n{\"capture\":0,\"requ").unwrap();
    let o = acquire(&sim.rig, false);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_complete(&out, 7);
    // A record written twice (a copied line): one row per capture.
    let journal = out.join("journal.jsonl");
    let mut text = std::fs::read_to_string(&journal).unwrap();
    let third = text.lines().nth(3).unwrap().to_string();
    text.push_str(&third);
    text.push('\n');
    std::fs::write(&journal, &text).unwrap();
    let o = acquire(&sim.rig, true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(out.join("points.csv")).unwrap().lines().count(), 7 + 1);
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("7 measurements"), "{}", String::from_utf8_lossy(&o.stdout));
}

/// A rig axis the controller's status report has no position for (GRBL axis B; the simulated
/// controller reports X, Y, Z, A) stops the run with an error naming it, instead of journaling
/// NaN directions.
#[test]
fn an_axis_the_controller_does_not_report_is_an_error_not_nan() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate_rig(dir.path(), "b", &RIG.replace("axis = \"X\"", "axis = \"B\""), 3, &[]);
    let plan = small_plan(dir.path(), "plan.json", "30,180");
    let out = dir.path().join("run");
    let o = tson(&[
        "acquire",
        "--plan",
        plan.to_str().unwrap(),
        "--rig",
        sim.rig.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("lamp: the status report has no position for axis B (it reports 4 axes)"), "{err}");
    assert!(records(&out).is_empty());
}
