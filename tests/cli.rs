//! The `tson` command line, run as a user runs it: values, output formats, and every bad input
//! (a clear message naming the file, line, column or flag; exit code 2; nothing on standard output).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// docs/reference-values.md#fig-3-reference-values as eval input: signed θr becomes (|θr|, φr = 0 or 180).
fn reference_csv() -> (String, Vec<f64>) {
    let table = [
        (75.0, 0.3524, 0.0268, [1.319, 0.997, 1.000, 1.126, 1.442]),
        (75.0, 0.3574, 0.005, [0.771, 0.866, 1.000, 1.163, 1.501]),
        (60.0, 0.1064, 0.3140, [6.798, 1.145, 1.000, 1.026, 1.077]),
        (60.0, 0.3819, 0.0808, [1.530, 1.127, 1.000, 0.972, 1.177]),
    ];
    let mut csv = String::from("theta_i,phi_i,theta_r,phi_r,sigma,k\n");
    let mut want = Vec::new();
    for (ti, s, k, values) in table {
        for (tr, v) in [-60.0f64, -30.0, 0.0, 30.0, 60.0].into_iter().zip(values) {
            let pr = if tr >= 0.0 { 180.0 } else { 0.0 };
            csv.push_str(&format!("{ti},180,{},{pr},{s},{k}\n", tr.abs()));
            want.push(v);
        }
    }
    (csv, want)
}

fn values(out: &str) -> Vec<f64> {
    let mut lines = out.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "value").unwrap();
    lines.map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect()
}

#[test]
fn eval_reproduces_the_reference_table_on_both_backends() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, want) = reference_csv();
    let input = write(dir.path(), "fig3.csv", &csv);
    for backend in ["cpu", "gpu"] {
        let o = tson(&["eval", "--normalized", "--backend", backend, input.to_str().unwrap()]);
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        let got = values(&stdout(&o));
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 6e-4 * w, "{backend}: {g} vs {w}");
        }
        // The input rows come back unchanged, with the value appended.
        let first = stdout(&o).lines().nth(1).unwrap().to_string();
        assert!(first.starts_with("75,180,60,0,0.3524,0.0268,"), "{first}");
    }
}

#[test]
fn eval_flags_columns_and_quantities() {
    let dir = tempfile::tempdir().unwrap();
    let plain = write(dir.path(), "plain.csv", "theta_i,phi_i,theta_r,phi_r\n30,0,45,180\n60,0,10,90\n");
    let with_sigma =
        write(dir.path(), "sigma.csv", "theta_i,phi_i,theta_r,phi_r,sigma\n30,0,45,180,0.2\n60,0,10,90,0.2\n");
    let run = |args: &[&str], input: &Path| {
        let mut a = args.to_vec();
        a.push(input.to_str().unwrap());
        let o = tson(&a);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        values(&stdout(&o))
    };
    // A sigma column overrides --sigma.
    let by_flag = run(&["eval", "--backend", "cpu", "--sigma", "0.2", "--k", "0.3"], &plain);
    let by_column = run(&["eval", "--backend", "cpu", "--sigma", "0.9", "--k", "0.3"], &with_sigma);
    assert_eq!(by_flag, by_column);
    // --brdf divides by cos θi.
    let brdf = run(&["eval", "--backend", "cpu", "--sigma", "0.2", "--k", "0.3", "--brdf"], &plain);
    for ((b, r), ti) in brdf.iter().zip(&by_flag).zip([30f64, 60.0]) {
        assert!((b - r / ti.to_radians().cos()).abs() <= 1e-12 * b);
    }
    // lambert is cos θi / π and needs no parameters.
    let lambert = run(&["eval", "--backend", "cpu", "--model", "lambert"], &plain);
    assert!((lambert[0] - 30f64.to_radians().cos() / std::f64::consts::PI).abs() < 1e-15);
    // k = 1 with ts equals tson; on is D alone; the interreflection term adds to D.
    let ts = run(&["eval", "--backend", "cpu", "--model", "ts", "--sigma", "0.2"], &plain);
    let tson_k1 = run(&["eval", "--backend", "cpu", "--sigma", "0.2", "--k", "1"], &plain);
    assert_eq!(ts, tson_k1);
    let on = run(&["eval", "--backend", "cpu", "--model", "on", "--sigma", "0.2"], &plain);
    let on_ir = run(&["eval", "--backend", "cpu", "--model", "on", "--sigma", "0.2", "--interreflection"], &plain);
    assert!(on_ir[0] > on[0]);
    // GPU and CPU agree.
    let gpu = run(&["eval", "--backend", "gpu", "--sigma", "0.2", "--k", "0.3"], &plain);
    for (g, c) in gpu.iter().zip(&by_flag) {
        assert!((g - c).abs() <= 1e-5 * c);
    }
}

fn assert_input_error(args: &[&str], needles: &[&str]) {
    let o = tson(args);
    assert_eq!(o.status.code(), Some(2), "{args:?} should exit 2; stderr: {}", stderr(&o));
    assert!(o.stdout.is_empty(), "{args:?} wrote to stdout: {}", stdout(&o));
    let err = stderr(&o);
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
}

#[test]
fn eval_bad_input_names_the_place() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f = |name: &str, text: &str| write(d, name, text).to_str().unwrap().to_string();
    let missing = f("missing.csv", "theta_i,phi_i,theta_r\n10,0,20\n");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &missing], &["missing.csv", "missing column `phi_r`"]);
    let nan = f("nan.csv", "theta_i,phi_i,theta_r,phi_r\n10,0,20,0\n10,abc,20,0\n");
    assert_input_error(
        &["eval", "--sigma", "0.2", "--k", "0.1", &nan],
        &["nan.csv", "line 3", "column `phi_i`", "abc"],
    );
    let theta = f("theta.csv", "theta_i,phi_i,theta_r,phi_r\n10,0,95,0\n");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &theta], &["line 2", "column `theta_r`", "[0°, 90°]"]);
    let neg_theta = f("neg.csv", "theta_i,phi_i,theta_r,phi_r\n-1,0,5,0\n");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &neg_theta], &["column `theta_i`"]);
    let sigma_col = f("sigma.csv", "theta_i,phi_i,theta_r,phi_r,sigma\n10,0,20,0,0.3\n10,0,20,0,0\n");
    assert_input_error(&["eval", "--k", "0.1", &sigma_col], &["line 3", "column `sigma`", "> 0"]);
    let k_col = f("k.csv", "theta_i,phi_i,theta_r,phi_r,k\n10,0,20,0,1.5\n");
    assert_input_error(&["eval", "--sigma", "0.2", &k_col], &["line 2", "column `k`", "[0, 1]"]);
    let empty = f("empty.csv", "");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &empty], &["empty.csv", "empty"]);
    let header_only = f("header.csv", "theta_i,phi_i,theta_r,phi_r\n");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &header_only], &["header.csv", "no data rows"]);
    let ragged = f("ragged.csv", "theta_i,phi_i,theta_r,phi_r\n10,0,20,0\n10,0\n");
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", &ragged], &["ragged.csv", "line: 3"]);
    let good = f("good.csv", "theta_i,phi_i,theta_r,phi_r\n10,0,20,0\n90,0,20,0\n");
    assert_input_error(&["eval", "--sigma", "0", "--k", "0.1", &good], &["--sigma", "> 0"]);
    assert_input_error(&["eval", "--sigma", "-0.5", "--k", "0.1", &good], &["--sigma"]);
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "2", &good], &["--k", "[0, 1]"]);
    assert_input_error(&["eval", "--k", "0.2", &good], &["--sigma is required"]);
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", "--brdf", &good], &["line 3", "theta_i", "BRDF"]);
    assert_input_error(&["eval", "--sigma", "0.2", "--k", "0.1", "--normalized", &good], &["line 3", "normalized"]);
    assert_input_error(
        &["eval", "--sigma", "0.2", "--k", "0.1", &d.join("absent.csv").to_string_lossy()],
        &["absent.csv"],
    );
    assert_input_error(&["eval", "--model", "phong", &good], &["phong"]);
    // θ = 90° is fine for the radiance itself.
    let o = tson(&["eval", "--backend", "cpu", "--sigma", "0.2", "--k", "0.1", &good]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn eval_stdin_and_verbose_adapter() {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_tson"))
        .args(["--verbose", "eval", "--sigma", "0.3", "--k", "0.1", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"theta_i,phi_i,theta_r,phi_r\n20,180,20,0\n").unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("adapter: "), "{}", stderr(&o));
    assert_eq!(values(&stdout(&o)).len(), 1);
}

fn read_npy(path: &Path) -> (Vec<u64>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().to_vec();
    (shape, npy.into_vec::<f32>().unwrap())
}

#[test]
fn grid_writes_npy_and_sidecar_matching_eval() {
    let dir = tempfile::tempdir().unwrap();
    for backend in ["gpu", "cpu"] {
        let out = dir.path().join(format!("g-{backend}.npy"));
        let o = tson(&[
            "grid",
            "--sigma",
            "0.3",
            "--k",
            "0.2",
            "--theta-i",
            "0:80:5",
            "--phi-i",
            "180:180:1",
            "--theta-r",
            "0:90:7",
            "--phi-r",
            "-180:180:9",
            "--backend",
            backend,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("evaluations/s"), "{}", stdout(&o));
        let (shape, data) = read_npy(&out);
        assert_eq!(shape, vec![5, 1, 7, 9]);
        let sidecar: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.with_extension("json")).unwrap()).unwrap();
        assert_eq!(sidecar["shape"], serde_json::json!([5, 1, 7, 9]));
        assert_eq!(sidecar["axes"][2]["name"], "theta_r");
        assert_eq!(sidecar["axes"][2]["stop"], 90.0);
        assert_eq!(sidecar["model"], "tson");
        // One grid point against eval: θi = 40 (index 2), θr = 30 (index 2), φr = −90 (index 2).
        let csv = write(dir.path(), "p.csv", "theta_i,phi_i,theta_r,phi_r\n40,180,30,-90\n");
        let e = tson(&["eval", "--backend", "cpu", "--sigma", "0.3", "--k", "0.2", csv.to_str().unwrap()]);
        let v = values(&stdout(&e))[0];
        let g = data[(2 * 7 + 2) * 9 + 2] as f64;
        assert!((g - v).abs() <= 1e-5 * v, "{backend}: {g} vs {v}");
        // No temporary file is left behind.
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".partial"))
            .collect();
        assert!(leftovers.is_empty());
    }
}

#[test]
fn grid_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.npy");
    let o = out.to_str().unwrap();
    let base = |ti: &str, pr: &str| -> Vec<String> {
        [
            "grid",
            "--sigma",
            "0.3",
            "--k",
            "0.2",
            "--theta-i",
            ti,
            "--phi-i",
            "0:0:1",
            "--theta-r",
            "0:90:3",
            "--phi-r",
            pr,
            "--out",
            o,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let check = |args: Vec<String>, needles: &[&str]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_input_error(&a, needles);
        assert!(!out.exists());
    };
    check(base("0:80", "0:0:1"), &["--theta-i", "START:STOP:COUNT"]);
    check(base("0:95:3", "0:0:1"), &["--theta-i", "[0°, 90°]"]);
    check(base("0:80:0", "0:0:1"), &["--theta-i", "COUNT"]);
    check(base("a:80:3", "0:0:1"), &["--theta-i", "numbers"]);
    check(base("0:80:3", "0:10:1"), &["--phi-r", "START = STOP"]);
    let mut neg_sigma = base("0:80:3", "0:0:1");
    neg_sigma[2] = "-1".into();
    check(neg_sigma, &["--sigma"]);
    // A grid that cannot fit on the disk is refused before anything is written.
    check(
        [
            "grid",
            "--sigma",
            "0.3",
            "--k",
            "0.2",
            "--theta-i",
            "0:90:1000",
            "--phi-i",
            "0:360:1000",
            "--theta-r",
            "0:90:1000",
            "--phi-r",
            "0:360:500",
            "--out",
            o,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        &["GiB", "free"],
    );
}

/// Peak resident memory of finished child processes, in bytes.
fn children_peak_rss() -> u64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) };
    usage.ru_maxrss as u64 * 1024
}

#[test]
fn half_degree_resolution_grid_streams_in_bounded_memory() {
    // 90 × 180 × 90 × 180 ≈ 262 M values, 1 GiB of output: written tile by tile.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dense.npy");
    let o = tson(&[
        "grid",
        "--sigma",
        "0.35",
        "--k",
        "0.03",
        "--theta-i",
        "0:89:90",
        "--phi-i",
        "-180:178:180",
        "--theta-r",
        "0:89:90",
        "--phi-r",
        "-180:178:180",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let values = 90u64 * 180 * 90 * 180;
    let len = std::fs::metadata(&out).unwrap().len();
    assert!(len >= values * 4 && len < values * 4 + 4096);
    let peak = children_peak_rss();
    assert!(peak < 1 << 30, "peak memory {} MiB for a 1 GiB grid", peak >> 20);
    eprintln!("262 M-value grid: peak memory {} MiB; {}", peak >> 20, stdout(&o).trim());
}

fn curet_sample_csv(dir: &Path, sample: usize) -> PathBuf {
    let curet = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/curet");
    let table = std::fs::read_to_string(curet.join("table.txt")).unwrap();
    let data = std::fs::read_to_string(curet.join("abrdf.dat")).unwrap();
    let values: Vec<&str> = data.lines().nth(sample).unwrap().split_whitespace().skip(1).collect();
    let mut csv = String::from("theta_i,phi_i,theta_r,phi_r,value\n");
    for (row, v) in table.lines().zip(values) {
        let f: Vec<f64> = row.split_whitespace().map(|x| x.parse().unwrap()).collect();
        csv.push_str(&format!(
            "{},{},{},{},{v}\n",
            f[3].to_degrees(),
            f[4].to_degrees(),
            f[1].to_degrees(),
            f[2].to_degrees()
        ));
    }
    write(dir, "curet.csv", &csv)
}

#[test]
fn fit_points_prints_one_json_object_for_a_curet_sample() {
    let dir = tempfile::tempdir().unwrap();
    let input = curet_sample_csv(dir.path(), 0);
    let o = tson(&["fit-points", "--brdf", input.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    for key in ["model", "sigma", "k", "scale", "cost", "rms", "iterations", "status", "stderr", "at_bound"] {
        assert!(v.get(key).is_some(), "missing `{key}` in {v}");
    }
    assert_eq!(v["model"], "tson");
    assert_eq!(v["status"], "converged");
    assert!(v["stderr"]["sigma"].as_f64().unwrap() > 0.0);
    assert_eq!(v["starts"].as_array().unwrap().len(), 6);
    // auto records its choice; the plain solver agrees with the separable one.
    let auto = tson(&["fit-points", "--brdf", "--model", "auto", input.to_str().unwrap()]);
    let a: serde_json::Value = serde_json::from_str(&stdout(&auto)).unwrap();
    assert!(["lambert", "on", "tson"].contains(&a["model"].as_str().unwrap()));
    let plain = tson(&["fit-points", "--brdf", "--solver", "plain", input.to_str().unwrap()]);
    let p: serde_json::Value = serde_json::from_str(&stdout(&plain)).unwrap();
    let (cs, cp) = (v["cost"].as_f64().unwrap(), p["cost"].as_f64().unwrap());
    assert!((cs - cp).abs() <= 1e-6 * cs, "{cs} vs {cp}");
}

#[test]
fn fit_points_normalized_form_recovers_fig3() {
    // The smooth tile of Fig. 3 (θi = 60°), in-plane, values from `tson eval --normalized`.
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("theta_i,phi_i,theta_r,phi_r\n");
    for i in -16..=16 {
        let t = 5.0 * i as f64;
        csv.push_str(&format!("60,180,{},{}\n", t.abs(), if t >= 0.0 { 180 } else { 0 }));
    }
    let dirs = write(dir.path(), "dirs.csv", &csv);
    let e = tson(&[
        "eval",
        "--backend",
        "cpu",
        "--normalized",
        "--sigma",
        "0.1064",
        "--k",
        "0.314",
        dirs.to_str().unwrap(),
    ]);
    assert!(e.status.success(), "{}", stderr(&e));
    let points = write(dir.path(), "points.csv", &stdout(&e));
    let o = tson(&["fit-points", "--form", "normalized", points.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["sigma"].as_f64().unwrap() - 0.1064).abs() < 1e-6, "{v}");
    assert!((v["k"].as_f64().unwrap() - 0.314).abs() < 1e-5, "{v}");
}

#[test]
fn fit_points_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let f = |name: &str, text: &str| write(dir.path(), name, text).to_str().unwrap().to_string();
    let no_value = f("nv.csv", "theta_i,phi_i,theta_r,phi_r\n10,0,20,0\n");
    assert_input_error(&["fit-points", &no_value], &["nv.csv", "missing column `value`"]);
    let nan = f("nan.csv", "theta_i,phi_i,theta_r,phi_r,value\n10,0,20,0,0.1\n10,0,30,0,nan\n");
    assert_input_error(&["fit-points", &nan], &["nan.csv", "line 3", "column `value`"]);
    let neg_w = f("w.csv", "theta_i,phi_i,theta_r,phi_r,value,weight\n10,0,20,0,0.1,1\n10,0,30,0,0.1,-1\n");
    assert_input_error(&["fit-points", &neg_w], &["w.csv", "line 3", "column `weight`", "≥ 0"]);
    let few = f("few.csv", "theta_i,phi_i,theta_r,phi_r,value\n10,0,20,0,0.1\n");
    assert_input_error(&["fit-points", &few], &["few.csv", "1 observations", "3 parameters"]);
    let grazing = f("g.csv", "theta_i,phi_i,theta_r,phi_r,value\n90,0,20,0,0.1\n");
    assert_input_error(&["fit-points", "--brdf", &grazing], &["g.csv", "line 2", "theta_i"]);
    let ok =
        f("ok.csv", "theta_i,phi_i,theta_r,phi_r,value\n10,0,20,0,0.1\n20,0,20,0,0.1\n30,0,50,90,0.1\n40,0,20,0,0.1\n");
    assert_input_error(&["fit-points", "--starts", "0.1,2", &ok], &["--starts", "2"]);
    assert_input_error(&["fit-points", "--sigma-min", "0", &ok], &["--sigma-min"]);
    assert_input_error(&["fit-points", "--form", "normalized", "--brdf", &ok], &["--brdf"]);
    assert_input_error(&["fit-points", "--model", "phong", &ok], &["phong"]);
    let empty = f("e.csv", "");
    assert_input_error(&["fit-points", &empty], &["e.csv", "empty"]);
}

#[test]
fn no_vulkan_driver_names_the_fix() {
    // With the Vulkan loader pointed at no driver there is no adapter: the GPU path says how to get
    // one, and the CPU path still works.
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "p.csv", "theta_i,phi_i,theta_r,phi_r\n20,180,20,0\n");
    let run = |backend: &str| {
        Command::new(env!("CARGO_BIN_EXE_tson"))
            .args(["eval", "--sigma", "0.3", "--k", "0.1", "--backend", backend, input.to_str().unwrap()])
            .env("VK_ICD_FILENAMES", dir.path().join("none.json"))
            .env("VK_DRIVER_FILES", dir.path().join("none.json"))
            .output()
            .unwrap()
    };
    let o = run("gpu");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("apt-get install mesa-vulkan-drivers"), "{}", stderr(&o));
    assert!(stderr(&o).contains("--backend cpu"));
    assert!(o.stdout.is_empty());
    assert!(run("cpu").status.success());
}

#[test]
fn the_bench_report_has_every_section_and_no_non_finite_hard_case() {
    // Structure only: speed figures belong to benchmarks, not to tests.
    let dir = tempfile::tempdir().unwrap();
    let (md, json, plot) =
        (dir.path().join("B.md"), dir.path().join("b.json"), dir.path().join("plots/speed-error.png"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tson"))
        .args([
            "bench",
            "--quick",
            "--markdown",
            md.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&md).unwrap();
    for section in [
        "## The same fits on every path",
        "## Scaling",
        "## Speed against error",
        "## Share of the adapter's peak",
        "## Grid evaluation",
        "## Hard cases",
        "## Memory",
    ] {
        assert!(text.contains(section), "no `{section}`");
    }
    assert!(plot.is_file() && plot.with_extension("svg").is_file());
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["hard_cases"].as_array().unwrap().len(), 14);
    assert!(j["hard_cases"].as_array().unwrap().iter().all(|c| c["non_finite"] == false));
    assert!(j["speed_vs_error"].as_array().unwrap().iter().any(|p| p["pareto"] == true));
    assert!(j["peak"]["flops_per_s"].as_f64().unwrap() > 0.0 && j["peak"]["share"].as_f64().unwrap() > 0.0);
    assert!(j["peak"]["added_work_share"].as_f64().is_some_and(f64::is_finite), "{}", j["peak"]);
    assert!(j["paths"].as_array().unwrap().len() >= 4);
}

#[test]
fn the_demo_simulates_fits_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = tson(&["demo", "--out", out.to_str().unwrap(), "--size", "32"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("tson view") && stdout.contains("index.html"), "{stdout}");
    for f in [
        "captures/captures.json",
        "captures/truth.exr",
        "maps/maps.exr",
        "maps/summary.json",
        "report/index.html",
        "report/report.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("maps/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stats"]["texels"], 1024);
}
