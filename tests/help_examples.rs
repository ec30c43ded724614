//! Every example that ends a subcommand's long help runs, as a user would paste it: read off
//! `tson COMMAND --help`, run by the shell in one folder, in the order in which they build on each
//! other, after writing the three inputs they name (dirs.csv, line.csv, rig.toml). The servers
//! (`view`, `sim-devices`) run until they are ready and are stopped at the end. The examples of
//! `tson bench` itself are the benchmark (minutes on a laptop) and are only parsed
//! (src/main.rs's tests); `bench grid`, `bench fit` and `bench job` run.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const TSON: &str = env!("CARGO_BIN_EXE_tson");

/// The subcommands in the order their examples build on each other.
const ORDER: &[&str] = &[
    "simulate",
    "plan",
    "eval",
    "grid",
    "fit-points",
    "fit",
    "captures",
    "captures init",
    "captures check",
    "captures convert",
    "plan next",
    "export",
    "profile",
    "texture",
    "report",
    "render",
    "view",
    "demo",
    "kernel",
    "sim-devices",
    "instrument",
    "instrument pr",
    "instrument pr identify",
    "instrument pr measure",
    "instrument smc100",
    "instrument smc100 home",
    "instrument smc100 move",
    "instrument smc100 position",
    "instrument grbl",
    "instrument grbl status",
    "instrument grbl home",
    "instrument grbl move",
    "acquire",
    "bench grid",
    "bench fit",
    "bench job",
];

/// Only parsed, not run: the benchmarks that take minutes (the whole one, and the planning one that
/// engine/src/bench/plan.rs tests small), and `fit-many`, which runs the Python package
/// (installed after these tests; python/tests/test_distributed.py runs the command).
const NOT_RUN: &[&str] = &["bench", "bench plan", "fit-many"];

/// The tests' direct-mode rig: θi on a GRBL axis, θr and φr on two SMC100 axes, and a Photo
/// Research spectroradiometer.
const RIG: &str = include_str!("data/rig-direct.toml");

/// Lines of `tson PATH --help` after "Examples:", without their `$ `.
fn examples(path: &str) -> Vec<String> {
    let mut args: Vec<&str> = path.split(' ').collect();
    args.push("--help");
    let o = Command::new(TSON).args(&args).output().unwrap();
    assert!(o.status.success(), "tson {path} --help");
    let help = String::from_utf8(o.stdout).unwrap();
    let (_, after) = help.split_once("\nExamples:\n").unwrap_or_else(|| panic!("`tson {path} --help` has no examples"));
    after.lines().filter_map(|l| l.trim().strip_prefix("$ ")).map(str::to_string).collect()
}

/// Every subcommand path `tson --help` lists, recursively (not `help`).
fn all_paths(path: &str) -> Vec<String> {
    let mut args: Vec<&str> = if path.is_empty() { Vec::new() } else { path.split(' ').collect() };
    args.push("--help");
    let help = String::from_utf8(Command::new(TSON).args(&args).output().unwrap().stdout).unwrap();
    let Some((_, commands)) = help.split_once("\nCommands:\n") else { return Vec::new() };
    let mut out = Vec::new();
    for line in commands.lines().take_while(|l| l.starts_with("  ")) {
        let name = line.split_whitespace().next().unwrap();
        if name == "help" {
            continue;
        }
        let here = if path.is_empty() { name.to_string() } else { format!("{path} {name}") };
        out.push(here.clone());
        out.extend(all_paths(&here));
    }
    out
}

fn shell(dir: &Path, line: &str) -> Command {
    let bin = Path::new(TSON).parent().unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let mut c = Command::new("sh");
    c.arg("-c").arg(line).current_dir(dir).env("PATH", path);
    c
}

/// Runs `line` to its end, within `limit`.
fn run(dir: &Path, line: &str, limit: Duration) {
    let mut child = shell(dir, line).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            assert!(status.success(), "`{line}` failed ({status}):\n{err}");
            return;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("`{line}` ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts a server and returns once it is ready: `view` once it prints its URL, `sim-devices` once
/// its rig file is written.
fn start(dir: &Path, line: &str) -> Child {
    // `exec`, so that the child is the server itself and killing it stops the server.
    let mut child = shell(dir, &format!("exec {line}")).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    if line.contains(" view ") {
        let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
        let first = lines.next().unwrap().unwrap();
        assert!(first.starts_with("tson viewer at http://"), "`{line}`: {first}");
    } else {
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || std::io::BufReader::new(stdout).lines().for_each(drop));
        let rig_out = line.split_whitespace().skip_while(|w| *w != "--rig-out").nth(1).unwrap();
        while !dir.join(rig_out).exists() {
            assert!(Instant::now() < deadline, "`{line}` wrote no {rig_out}");
            assert!(child.try_wait().unwrap().is_none(), "`{line}` exited");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    child
}

fn inputs(dir: &Path) {
    // The paper's three incident directions, each with its normal view (θr = 0, which a points
    // report normalizes by) and views in and across the plane of incidence.
    let mut dirs = String::from("theta_i,phi_i,theta_r,phi_r\n");
    for ti in [17.5, 37.4, 79.2] {
        for (tr, pr) in [(0, 0), (20, 0), (40, 0), (60, 0), (20, 180), (40, 180), (60, 180), (30, 90), (50, 45)] {
            dirs += &format!("{ti},180,{tr},{pr}\n");
        }
    }
    std::fs::write(dir.join("dirs.csv"), dirs).unwrap();
    let line: String = (0..400).map(|i| format!("{},{}\n", i as f64 * 0.5, (i as f64 * 0.3).sin() * 2.0)).collect();
    std::fs::write(dir.join("line.csv"), format!("x,z\n{line}")).unwrap();
    std::fs::write(dir.join("rig.toml"), RIG).unwrap();
    // Photographs without a manifest, and the table of their directions (from an example set).
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/rectified-png");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(example.join("captures.json")).unwrap()).unwrap();
    std::fs::create_dir(dir.join("photos")).unwrap();
    let mut table = String::from("file,theta_i,phi_i,theta_r,phi_r\n");
    for im in manifest["images"].as_array().unwrap() {
        let file = im["file"].as_str().unwrap();
        std::fs::copy(example.join(file), dir.join("photos").join(file)).unwrap();
        let (l, v) = (&im["light"], &im["view"]);
        table += &format!("{file},{},{},{},{}\n", l["theta"], l["phi"], v["theta"], v["phi"]);
    }
    std::fs::write(dir.join("photos.csv"), table).unwrap();
}

struct Servers(Vec<Child>);

impl Drop for Servers {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn every_example_in_the_help_runs() {
    let mut listed = all_paths("");
    listed.retain(|p| !NOT_RUN.contains(&p.as_str()));
    let mut ordered: Vec<String> = ORDER.iter().map(|s| s.to_string()).collect();
    listed.sort();
    ordered.sort();
    assert_eq!(listed, ordered, "every subcommand's examples run here, in ORDER");

    let dir = tempfile::tempdir().unwrap();
    let d: PathBuf = dir.path().to_path_buf();
    inputs(&d);
    let mut servers = Servers(Vec::new());
    for path in ORDER {
        for line in examples(path) {
            if path == &"view" || path == &"sim-devices" {
                servers.0.push(start(&d, &line));
            } else {
                run(&d, &line, Duration::from_secs(300));
            }
        }
    }
    // What the examples say they write is there.
    for made in [
        "brick/captures.json",
        "brick-maps/maps.exr",
        "brick-report/index.html",
        "relit.png",
        "mirror.png",
        "run/points.csv",
        "grid.npy",
        "paper69.wgsl",
    ] {
        assert!(d.join(made).is_file(), "{made}");
    }
    assert_eq!(image::open(d.join("mirror.png")).unwrap().width(), 256);
}
