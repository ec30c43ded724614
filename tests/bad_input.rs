//! Nothing lost, nothing silent: every command run over a corpus of bad files and flags must exit
//! 2 with a message naming what is wrong, print nothing on standard output, leave its inputs
//! byte-identical and create nothing at all (the folder it runs in is compared file by file before
//! and after). And the outputs never delete what tson did not write: folders tson did not write,
//! the inputs themselves, special files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn tson_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("run tson")
}

/// Every file under `root` with its bytes (links by their target), folders by name.
fn snapshot(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            let rel = path.strip_prefix(root).unwrap().to_path_buf();
            let meta = std::fs::symlink_metadata(&path).unwrap();
            if meta.file_type().is_symlink() {
                out.insert(rel, std::fs::read_link(&path).unwrap().to_string_lossy().as_bytes().to_vec());
            } else if meta.is_dir() {
                out.insert(rel.join(""), Vec::new());
                stack.push(path);
            } else if meta.is_file() {
                out.insert(rel, std::fs::read(&path).unwrap());
            } else {
                out.insert(rel, b"special".to_vec());
            }
        }
    }
    out
}

/// The corpus's shared inputs, made once in `root`.
struct Corpus {
    root: PathBuf,
    set: PathBuf,
    maps: PathBuf,
}

fn run_ok(dir: &Path, args: &[&str]) {
    let o = tson_in(dir, args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn corpus(root: &Path) -> Corpus {
    run_ok(root, &["simulate", "--preset", "brick", "--size", "8", "--out", "set"]);
    run_ok(root, &["fit", "set", "--out", "maps", "--backend", "cpu"]);
    Corpus { root: root.to_path_buf(), set: root.join("set"), maps: root.join("maps") }
}

impl Corpus {
    fn file(&self, name: &str, bytes: impl AsRef<[u8]>) -> String {
        let p = self.root.join(name);
        std::fs::write(&p, bytes).unwrap();
        name.to_string()
    }

    /// A copy of the valid capture set named `name`, its manifest changed by `edit`.
    fn set_variant(&self, name: &str, edit: &dyn Fn(&mut serde_json::Value, &Path)) -> String {
        let dir = self.root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for entry in std::fs::read_dir(&self.set).unwrap().flatten() {
            std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
        }
        let path = dir.join("captures.json");
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        edit(&mut m, &dir);
        std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
        name.to_string()
    }
}

/// A PNG of the given colour type and bit depth, 8 × 8.
fn png(colour: png_kind::Kind) -> Vec<u8> {
    png_kind::encode(colour)
}

mod png_kind {
    /// The PNG forms the capture sets refuse.
    #[derive(Clone, Copy)]
    pub enum Kind {
        Gray1,
        Palette8,
        Rgba8,
    }

    pub fn encode(kind: Kind) -> Vec<u8> {
        // A minimal PNG written by hand: IHDR, one IDAT of stored (uncompressed) deflate, IEND.
        let (depth, colour, bytes_per_row): (u8, u8, usize) = match kind {
            Kind::Gray1 => (1, 0, 1),
            Kind::Palette8 => (8, 3, 8),
            Kind::Rgba8 => (8, 6, 32),
        };
        let mut raw = Vec::new();
        for _ in 0..8 {
            raw.push(0u8); // filter: none
            raw.extend(std::iter::repeat_n(0x55u8, bytes_per_row));
        }
        let mut zlib = vec![0x78, 0x01, 0x01];
        zlib.extend((raw.len() as u16).to_le_bytes());
        zlib.extend((!(raw.len() as u16)).to_le_bytes());
        zlib.extend(&raw);
        let (mut a, mut b) = (1u32, 0u32);
        for &x in &raw {
            a = (a + x as u32) % 65521;
            b = (b + a) % 65521;
        }
        zlib.extend(((b << 16) | a).to_be_bytes());
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = |kind: &[u8], data: &[u8]| {
            out.extend((data.len() as u32).to_be_bytes());
            let mut body = kind.to_vec();
            body.extend(data);
            out.extend(&body);
            out.extend(crc(&body).to_be_bytes());
        };
        let mut ihdr = Vec::new();
        ihdr.extend(8u32.to_be_bytes());
        ihdr.extend(8u32.to_be_bytes());
        ihdr.extend([depth, colour, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        if colour == 3 {
            chunk(b"PLTE", &[0x55; 3 * 256]);
        }
        chunk(b"IDAT", &zlib);
        chunk(b"IEND", &[]);
        out
    }

    fn crc(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
}

/// One bad invocation and what its message must name.
struct Case {
    args: Vec<String>,
    needles: Vec<String>,
}

fn case(args: &[&str], needles: &[&str]) -> Case {
    Case {
        args: args.iter().map(|s| s.to_string()).collect(),
        needles: needles.iter().map(|s| s.to_string()).collect(),
    }
}

#[test]
fn every_command_refuses_bad_input_with_exit_2_and_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let c = corpus(tmp.path());
    let mut cases = Vec::new();

    // --- CSV inputs: eval, fit-points, report (points files).
    let header = "theta_i,phi_i,theta_r,phi_r,value\n";
    let csvs = [
        ("empty.csv", String::new(), "empty"),
        ("header-only.csv", header.to_string(), "no data rows"),
        ("missing-column.csv", "theta_i,phi_i,theta_r\n10,0,20\n".into(), "missing column"),
        ("duplicate-column.csv", "theta_i,phi_i,theta_r,phi_r,value,value\n10,0,20,0,1,2\n".into(), "twice"),
        ("not-a-number.csv", format!("{header}10,0,abc,0,1\n"), "abc"),
        ("nan.csv", format!("{header}10,0,NaN,0,1\n"), "NaN"),
        ("inf.csv", format!("{header}10,0,20,inf,1\n"), "inf"),
        ("theta-95.csv", format!("{header}95,0,20,0,1\n"), "[0°, 90°]"),
        ("phi-1e308.csv", format!("{header}10,1e308,20,0,1\n"), "[−360°, 360°]"),
        ("long-line.csv", format!("{header}{}\n", "1".repeat(2 << 20)), "longer than"),
        ("binary.csv", String::from_utf8_lossy(&[0xff, 0xfe, 0x00, 0x80]).into_owned(), "binary.csv"),
    ];
    for (name, text, needle) in &csvs {
        let file = c.file(name, text);
        cases.push(case(&["eval", "--sigma", "0.3", "--k", "0.1", "--backend", "cpu", &file], &[name, needle]));
        cases.push(case(&["fit-points", &file], &[name, needle]));
    }
    let not_utf8 = c.file("latin1.csv", [b"theta_i,phi_i\n10,\xe9\n".as_slice()].concat());
    cases.push(case(&["eval", "--sigma", "0.3", "--k", "0.1", &not_utf8], &["latin1.csv", "UTF-8"]));
    let weight = c.file("weight.csv", "theta_i,phi_i,theta_r,phi_r,value,weight\n10,0,20,0,1,-1\n");
    cases.push(case(&["fit-points", &weight], &["weight.csv", "weight"]));
    let params = c.file("params.csv", "theta_i,phi_i,theta_r,phi_r,sigma,k\n10,0,20,0,-1,0.1\n10,0,20,0,0.3,2\n");
    cases.push(case(&["eval", "--backend", "cpu", &params], &["params.csv", "sigma"]));
    cases.push(case(&["eval", "--sigma", "0.3", "--k", "0.1", "/dev/zero"], &["/dev/zero", "longer than"]));
    cases.push(case(&["profile", "/dev/zero"], &["/dev/zero", "longer than"]));
    cases.push(case(&["fit-points", "nothere.csv"], &["nothere.csv"]));
    let points = c.file("points.csv", format!("{header}10,0,20,0,1\n10,0,40,0,1\n"));
    cases.push(case(&["report", &points, "--out", "report"], &["points.csv", "theta_r = 0"]));

    // --- Profiles.
    for (name, text, needle) in
        [("profile-empty.txt", "", "profile-empty.txt"), ("profile-nan.txt", "0 1\n1 NaN\n", "NaN")]
    {
        let file = c.file(name, text);
        cases.push(case(&["profile", &file], &[name, needle]));
    }

    // --- Plan files, for simulate --views and kernel --design.
    let plan =
        |captures: &str| format!(r#"{{"hemisphere": [], "incident": [], "reduced": [], "captures": [{captures}]}}"#);
    let a = r#"{"light": {"theta": 30, "phi": 0}, "view": {"theta": 0, "phi": 0}}"#;
    for (name, text, needle) in [
        ("plan-syntax.json", "{".to_string(), "not a plan file"),
        ("plan-empty.json", plan(""), "empty"),
        (
            "plan-theta.json",
            plan(r#"{"light": {"theta": 95, "phi": 0}, "view": {"theta": 0, "phi": 0}}"#),
            "captures[0].light",
        ),
        (
            "plan-phi.json",
            plan(r#"{"light": {"theta": 30, "phi": 1e308}, "view": {"theta": 0, "phi": 0}}"#),
            "captures[0].light",
        ),
        ("plan-duplicate.json", plan(&format!("{a}, {a}")), "captures[1]"),
    ] {
        let file = c.file(name, text);
        cases.push(case(
            &["simulate", "--preset", "brick", "--size", "4", "--views", &file, "--out", "sim"],
            &[name, needle],
        ));
        cases.push(case(&["kernel", "--design", &file], &[name, needle]));
    }

    // --- Capture sets: the manifest's fields, its files, and the images.
    let image = |j: usize| format!("{j:03}.png");
    let variants: Vec<(String, &str)> = vec![
        (c.set_variant("bad-format", &|m, _| m["format"] = "tson-captures/9".into()), "tson-captures/9"),
        (c.set_variant("bad-field", &|m, _| m["sample"]["colour"] = "red".into()), "colour"),
        (c.set_variant("bad-theta", &|m, _| m["images"][3]["view"]["theta"] = 95.0.into()), "images[3]"),
        (c.set_variant("bad-phi", &|m, _| m["images"][2]["light"]["phi"] = 1e308.into()), "images[2]"),
        (c.set_variant("bad-exposure-0", &|m, _| m["images"][1]["exposure"] = 0.0.into()), "exposure"),
        (c.set_variant("bad-exposure-huge", &|m, _| m["images"][1]["exposure"] = 1e308.into()), "exposure"),
        (
            c.set_variant("bad-saturation", &|m, _| {
                m["images"][0]["saturation"] = 100.0.into();
                m["images"][0]["black"] = 200.0.into();
            }),
            "saturation",
        ),
        (c.set_variant("bad-duplicate-file", &|m, _| m["images"][5]["file"] = image(4).into()), "images[5]"),
        (
            c.set_variant("bad-duplicate-direction", &|m, _| {
                m["images"][6]["light"] = m["images"][7]["light"].clone();
                m["images"][6]["view"] = m["images"][7]["view"].clone();
            }),
            "images[7]",
        ),
        (
            c.set_variant("bad-outside", &|m, _| m["images"][0]["file"] = "../set/000.png".into()),
            "inside the capture set",
        ),
        (c.set_variant("bad-missing", &|m, _| m["images"][0]["file"] = "nothere.png".into()), "does not exist"),
        (c.set_variant("bad-empty", &|m, _| m["images"] = serde_json::json!([])), "empty"),
        (c.set_variant("bad-distance", &|m, _| m["sample"]["camera_distance_mm"] = 10.0.into()), "within the sample"),
        (
            c.set_variant("bad-corners", &|m, _| {
                m["images"][0]["corners"] = serde_json::json!([[0, 0], [1, 0], [1, 1], [0, 1]])
            }),
            "corners",
        ),
        (
            c.set_variant("bad-link", &|_, dir| {
                std::fs::remove_file(dir.join("003.png")).unwrap();
                std::os::unix::fs::symlink("/etc/hostname", dir.join("003.png")).unwrap();
            }),
            "outside the capture set",
        ),
        (
            c.set_variant("bad-png-1bit", &|_, dir| {
                std::fs::write(dir.join("002.png"), png(png_kind::Kind::Gray1)).unwrap()
            }),
            "1-bit gray PNG",
        ),
        (
            c.set_variant("bad-png-palette", &|_, dir| {
                std::fs::write(dir.join("002.png"), png(png_kind::Kind::Palette8)).unwrap()
            }),
            "palette",
        ),
        (
            c.set_variant("bad-png-alpha", &|_, dir| {
                std::fs::write(dir.join("002.png"), png(png_kind::Kind::Rgba8)).unwrap()
            }),
            "alpha",
        ),
        (
            c.set_variant("bad-png-corrupt", &|_, dir| {
                std::fs::write(dir.join("002.png"), b"\x89PNG\r\n\x1a\nrubbish").unwrap()
            }),
            "002.png",
        ),
        (c.set_variant("bad-png-empty", &|_, dir| std::fs::write(dir.join("002.png"), b"").unwrap()), "002.png"),
    ];
    for (set, needle) in &variants {
        let set = set.as_str();
        cases.push(case(&["fit", set, "--out", "out-maps", "--backend", "cpu"], &[set, needle]));
        cases.push(case(&["texture", set], &[set, needle]));
        cases.push(case(&["report", set, "--out", "out-report", "--backend", "cpu"], &[set, needle]));
        // (`tson kernel` reads a set's manifest, not its images.)
        if !set.starts_with("bad-png") {
            cases.push(case(&["kernel", "--design", set], &[set, needle]));
        }
    }
    cases.push(case(&["fit", "nothere", "--out", "m"], &["nothere"]));

    // --- Capture sets whose design cannot determine the model: refused before fitting, saying
    // what is missing and what the set can fit instead.
    let half_angle = |im: &serde_json::Value| {
        let d = |a: &serde_json::Value| {
            let (t, p) = (a["theta"].as_f64().unwrap().to_radians(), a["phi"].as_f64().unwrap().to_radians());
            [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
        };
        let (l, v) = (d(&im["light"]), d(&im["view"]));
        let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        (h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()).acos().to_degrees()
    };
    let truncate = |n: usize| {
        move |m: &mut serde_json::Value, _: &Path| {
            m["images"].as_array_mut().unwrap().truncate(n);
        }
    };
    let one = c.set_variant("design-one", &truncate(1));
    let three = c.set_variant("design-three", &truncate(3));
    let rotated = c.set_variant("design-rotated", &|m, _| {
        let images = m["images"].as_array_mut().unwrap();
        images.truncate(5);
        for (i, im) in images.iter_mut().enumerate() {
            im["light"] = serde_json::json!({"theta": 30.0, "phi": 72.0 * i as f64});
            im["view"] = serde_json::json!({"theta": 30.0, "phi": (72.0 * i as f64 + 180.0) % 360.0});
        }
    });
    let no_mirror = c.set_variant("design-no-mirror", &|m, _| {
        m["images"].as_array_mut().unwrap().retain(|im| half_angle(im) > 15.0)
    });
    let masked = c.set_variant("design-masked", &|m, _| {
        for im in m["images"].as_array_mut().unwrap().iter_mut().skip(2) {
            im["black"] = 70000.0.into();
        }
    });
    for (set, model, needles) in [
        (&one, "tson", vec!["at least 4 captures", "has 1", "no model can be fitted"]),
        (&three, "tson", vec!["has 3", "--model on, --model lambert or --model auto"]),
        (&one, "auto", vec!["needs what on needs"]),
        (&rotated, "lambert", vec!["one geometry", "no model can be fitted"]),
        (&no_mirror, "tson", vec!["specular lobe", "--model on, --model lambert or --model auto"]),
        (&masked, "on", vec!["wholly masked", "--model lambert"]),
    ] {
        let mut needles = needles.clone();
        needles.extend([set.as_str(), "captures.json"]);
        for backend in ["cpu", "gpu"] {
            cases.push(case(&["fit", set, "--out", "out-maps", "--backend", backend, "--model", model], &needles));
        }
        cases.push(case(&["fit", set, "--out", "out-maps", "--rgb", "--model", model], &needles));
    }

    // --- Outputs that must not be written over.
    let theirs = c.root.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("notes.txt"), "mine").unwrap();
    std::fs::write(c.root.join("plain-file"), "mine").unwrap();
    for args in [
        vec!["fit", "set", "--out", "theirs", "--backend", "cpu"],
        vec!["simulate", "--preset", "brick", "--size", "4", "--out", "theirs"],
        vec!["report", "maps", "--out", "theirs"],
        vec!["texture", "set", "--out", "theirs"],
    ] {
        cases.push(case(&args, &["theirs", "not written by tson", "--force"]));
    }
    for (args, needle) in [
        (vec!["fit", "set", "--out", "set", "--backend", "cpu"], "is the input"),
        (vec!["fit", "set", "--out", ".", "--backend", "cpu"], "."),
        (vec!["fit", "set", "--out", "set/maps", "--backend", "cpu", "--force"], "lies inside the input"),
        (vec!["report", "maps", "--out", "maps", "--force"], "is the input"),
        (vec!["texture", "set", "--out", "set", "--force"], "is the input"),
        (vec!["fit", "set", "--out", "plain-file", "--backend", "cpu"], "not a folder"),
    ] {
        cases.push(case(&args, &[needle]));
    }
    for out in ["/dev/null", "theirs"] {
        cases.push(case(
            &[
                "grid",
                "--sigma",
                "0.3",
                "--k",
                "0.1",
                "--theta-i",
                "0:80:3",
                "--phi-i",
                "0:0:1",
                "--theta-r",
                "0:80:3",
                "--phi-r",
                "0:90:3",
                "--out",
                out,
            ],
            &[out],
        ));
        cases.push(case(&["plan", "--paper", "--out", out], &[out]));
        cases.push(case(&["render", "maps", "--light", "30,180", "--view", "0,0", "--out", out], &[out]));
        cases.push(case(&["kernel", "--out", out], &[out]));
    }

    // --- Flags out of their domains.
    let grid = |ti: &str, n: &str| {
        vec![
            "grid".to_string(),
            "--sigma".into(),
            "0.3".into(),
            "--k".into(),
            "0.1".into(),
            "--theta-i".into(),
            ti.into(),
            "--phi-i".into(),
            format!("0:360:{n}"),
            "--theta-r".into(),
            format!("0:90:{n}"),
            "--phi-r".into(),
            format!("0:360:{n}"),
            "--out".into(),
            "g.npy".into(),
        ]
    };
    let overflow = grid("0:90:65536", "65536");
    cases.push(Case { args: overflow, needles: vec!["2^64".into()] });
    let huge = grid("0:90:4096", "4096");
    cases.push(Case { args: huge, needles: vec!["2^40".into()] });
    for (args, needle) in [
        (vec!["simulate", "--preset", "brick", "--size", "0", "--out", "s"], "--size"),
        (vec!["simulate", "--preset", "brick", "--size", "65536", "--out", "s"], "--size"),
        (vec!["demo", "--size", "1000000", "--out", "d"], "--size"),
        (vec!["simulate", "--preset", "brick", "--size", "4", "--noise", "1e308", "--out", "s"], "--noise"),
        (vec!["simulate", "--preset", "brick", "--size", "4", "--noise", "-1", "--out", "s"], "--noise"),
        (
            vec!["simulate", "--preset", "brick", "--size", "4", "--camera-distance", "1", "--out", "s"],
            "--camera-distance",
        ),
        (vec!["simulate", "--preset", "brick", "--size", "4", "--views", "nothere", "--out", "s"], "--views"),
        (
            vec!["render", "maps", "--light", "30,180", "--view", "0,0", "--light-distance", "1", "--out", "r.png"],
            "--light-distance",
        ),
        (
            vec!["render", "maps", "--light", "30,180", "--view", "0,0", "--camera-distance", "nan", "--out", "r.png"],
            "--camera-distance",
        ),
        (vec!["render", "maps", "--light", "30,1e308", "--view", "0,0", "--out", "r.png"], "--light"),
        (
            vec!["render", "maps", "--light", "30,180", "--view", "0,0", "--exposure", "-1", "--out", "r.png"],
            "--exposure",
        ),
        (vec!["render", "maps", "--light", "30,180", "--view", "0,0", "--out", "r.jpg"], "r.jpg"),
        (vec!["plan", "--faces", "0"], "faces"),
        (vec!["plan", "--faces", "10", "--incident", "95,0"], "--incident"),
        (vec!["fit-points", "points.csv", "--sigma-min", "-1"], "--sigma-min"),
        (vec!["fit-points", "points.csv", "--starts", "5"], "--starts"),
        (vec!["fit", "set", "--out", "m2", "--band-mib", "0"], "--band-mib"),
        (vec!["eval", "--sigma", "-1", "--k", "0.1", "points.csv"], "--sigma"),
        (vec!["eval", "--sigma", "0.3", "--k", "2", "points.csv"], "--k"),
        (vec!["kernel", "--design", "0"], "--design"),
        (vec!["view", "nothere"], "nothere"),
        (vec!["fit", "set", "--out", "m3", "--rgb", "--model", "nothing"], "nothing"),
    ] {
        cases.push(case(&args, &[needle]));
    }

    // Run every case: exit 2, nothing on standard output, the message naming the place, and the
    // whole folder exactly as it was.
    let before = snapshot(&c.root);
    let mut failures = Vec::new();
    for Case { args, needles } in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = tson_in(&c.root, &a);
        let err = String::from_utf8_lossy(&o.stderr);
        let mut why = Vec::new();
        if o.status.code() != Some(2) {
            why.push(format!("exit {:?}", o.status.code()));
        }
        if !o.stdout.is_empty() {
            why.push(format!("stdout: {}", String::from_utf8_lossy(&o.stdout).chars().take(200).collect::<String>()));
        }
        for n in needles.iter().filter(|n| !err.contains(n.as_str())) {
            why.push(format!("`{n}` not in the message"));
        }
        let after = snapshot(&c.root);
        if after != before {
            let added: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).collect();
            let changed: Vec<_> = before.keys().filter(|k| after.get(*k) != before.get(*k)).collect();
            why.push(format!("the folder changed: added {added:?}, changed or removed {changed:?}"));
        }
        if !why.is_empty() {
            failures.push(format!(
                "tson {}: {} (stderr: {})",
                a.join(" "),
                why.join("; "),
                err.trim().chars().take(300).collect::<String>()
            ));
            // Keep going from a clean folder.
            for k in snapshot(&c.root).keys().filter(|k| !before.contains_key(*k)) {
                let p = c.root.join(k);
                let _ = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
            }
        }
    }
    eprintln!("bad-input corpus: {} cases, {} handled", cases.len(), cases.len() - failures.len());
    assert!(failures.is_empty(), "{} of {} cases:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

#[test]
fn tsons_own_outputs_are_replaced_and_force_replaces_others_but_never_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    let c = corpus(tmp.path());
    // A second fit replaces the first maps, which tson wrote.
    run_ok(&c.root, &["fit", "set", "--out", "maps", "--backend", "cpu"]);
    assert!(c.maps.join("maps.exr").is_file() && c.maps.join(".tson-output").is_file());
    // --force replaces a folder tson did not write.
    let theirs = c.root.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("notes.txt"), "mine").unwrap();
    run_ok(&c.root, &["fit", "set", "--out", "theirs", "--backend", "cpu", "--force"]);
    assert!(theirs.join("maps.exr").is_file() && !theirs.join("notes.txt").exists());
    // The capture set is untouched through all of it, and nothing partial is left anywhere.
    let o = tson_in(&c.root, &["fit", "set", "--out", "set", "--force", "--backend", "cpu"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(c.set.join("captures.json").is_file());
    let partial = snapshot(&c.root).keys().any(|k| k.to_string_lossy().contains(".partial-"));
    assert!(!partial);
}

#[test]
fn an_interrupted_run_leaves_nothing_partial_and_a_rerun_removes_what_a_killed_one_left() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // A grid large enough to be interrupted while it is written.
    let args = [
        "grid",
        "--sigma",
        "0.3",
        "--k",
        "0.1",
        "--theta-i",
        "0:89:90",
        "--phi-i",
        "0:360:181",
        "--theta-r",
        "0:89:90",
        "--phi-r",
        "0:360:361",
        "--backend",
        "cpu",
        "--out",
        "big.npy",
    ];
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tson"))
            .args(args)
            .current_dir(dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the partial file exists, then interrupt.
        let started = std::time::Instant::now();
        while !std::fs::read_dir(dir).unwrap().flatten().any(|e| e.file_name().to_string_lossy().contains(".partial-"))
        {
            assert!(started.elapsed().as_secs() < 60, "no partial file appeared");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        // SAFETY: kill sends a signal to the child we started.
        unsafe { libc::kill(child.id() as i32, signal) };
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(128 + signal), "exit status after signal {signal}");
        let left: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name()).collect();
        assert!(left.is_empty(), "after signal {signal}: {left:?}");
    }
    // A run killed outright leaves its partial file; the next run removes it.
    let stale = dir.join("big.npy.partial-4194304");
    std::fs::write(&stale, "left by a killed run").unwrap();
    let o = tson_in(
        dir,
        &[
            "grid",
            "--sigma",
            "0.3",
            "--k",
            "0.1",
            "--theta-i",
            "0:80:2",
            "--phi-i",
            "0:0:1",
            "--theta-r",
            "0:80:2",
            "--phi-r",
            "0:90:2",
            "--backend",
            "cpu",
            "--out",
            "big.npy",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!stale.exists());
}
