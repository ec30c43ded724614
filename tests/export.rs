//! `tson export`: the folder it writes for Mitsuba 3 (the textures hold relighting's weights, the
//! scene names them), and its refusals (exit code 2, nothing written). The renders themselves are
//! compared with `tson render` in python/tests/test_mitsuba.py, where Mitsuba runs.

use std::path::Path;
use std::process::{Command, Output};

use tson_engine::maps::Maps;

fn tson(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).args(args).output().expect("run tson")
}

fn ok(args: &[&str]) {
    let o = tson(args);
    assert!(o.status.success(), "tson {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn exr_channels(path: &Path) -> Vec<(String, Vec<f32>)> {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).unwrap();
    let layer = &image.layer_data[0];
    layer
        .channel_data
        .list
        .iter()
        .map(|c| {
            (
                c.name.to_string(),
                (0..c.sample_data.len()).map(|i| c.sample_data.value_by_flat_index(i).to_f32()).collect(),
            )
        })
        .collect()
}

#[test]
fn mitsuba_export_writes_the_relighting_weights_and_a_scene_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    ok(&["simulate", "--preset", "mixed", "--size", "8", "--out", &d("set")]);
    ok(&["fit", &d("set"), "--backend", "cpu", "--out", &d("maps")]);
    ok(&["export", &d("maps"), "--to", "mitsuba", "--light", "37.4,180", "--view", "49.9,-85.3", "--out", &d("out")]);
    let maps = Maps::read_exr(&dir.path().join("maps/maps.exr")).unwrap();
    let texels = tson_engine::relight::texels(&maps).unwrap();
    let out = dir.path().join("out");
    let sigma = exr_channels(&out.join("sigma.exr"));
    let specular = exr_channels(&out.join("specular.exr"));
    let albedo = exr_channels(&out.join("albedo.exr"));
    assert_eq!(sigma[0].0, "Y");
    assert_eq!(albedo.iter().map(|c| c.0.as_str()).collect::<Vec<_>>(), ["B", "G", "R"]);
    for i in 0..64 {
        let ([r, _, b, s], [sig, valid, _, _]) = (texels[2 * i], texels[2 * i + 1]);
        assert_eq!(valid, 1.0);
        assert_eq!((sigma[0].1[i], specular[0].1[i]), (sig, s));
        assert_eq!((albedo[2].1[i], albedo[0].1[i]), (r, b));
    }
    let scene = std::fs::read_to_string(out.join("scene.xml")).unwrap();
    for needle in
        ["<bsdf type=\"tson\">", "value=\"sigma.exr\"", "<integer name=\"width\" value=\"8\"/>", "directional"]
    {
        assert!(scene.contains(needle), "scene.xml lacks {needle}");
    }
    // Exported again over its own output: replaced.
    ok(&["export", &d("maps"), "--to", "mitsuba", "--out", &d("out")]);
}

#[test]
fn export_refuses_bad_input_with_exit_code_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let mut no_sigma = Maps::new(2, 2);
    no_sigma.push("k", vec![0.1; 4]);
    std::fs::create_dir(dir.path().join("bare")).unwrap();
    no_sigma.write_exr(&dir.path().join("bare/maps.exr")).unwrap();
    std::fs::create_dir(dir.path().join("theirs")).unwrap();
    std::fs::write(dir.path().join("theirs/notes.txt"), "mine").unwrap();
    for (args, names) in [
        (vec!["export", &d("bare"), "--to", "mitsuba", "--out", &d("o1")], vec!["maps.exr", "sigma"]),
        (vec!["export", &d("none"), "--to", "mitsuba", "--out", &d("o2")], vec!["none"]),
        (vec!["export", &d("bare"), "--to", "mitsuba", "--light", "95,0", "--out", &d("o3")], vec!["--light"]),
        (vec!["export", &d("bare"), "--to", "mitsuba", "--view", "90,0", "--out", &d("o4")], vec!["--view"]),
        (vec!["export", &d("bare"), "--to", "mitsuba", "--out", &d("bare")], vec!["input"]),
    ] {
        let o = tson(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in names {
            assert!(err.contains(n), "{args:?}: `{err}` does not name {n}");
        }
        assert!(o.stdout.is_empty());
    }
    for o in ["o1", "o2", "o3", "o4"] {
        assert!(!dir.path().join(o).exists(), "{o} was written");
    }
    assert!(dir.path().join("bare/maps.exr").exists());
    let o = tson(&["export", &d("bare"), "--to", "mitsuba", "--out", &d("theirs")]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(dir.path().join("theirs/notes.txt")).unwrap(), "mine");
}

#[test]
fn gltf_export_writes_fitted_textures_the_error_map_and_its_summary() {
    use tson_engine::export::summary::ExportSummary;
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    ok(&["simulate", "--preset", "smooth-tile", "--size", "6", "--out", &d("set")]);
    ok(&["fit", &d("set"), "--backend", "cpu", "--out", &d("maps")]);
    ok(&["export", &d("maps"), "--to", "gltf", "--out", &d("out")]);
    let out = dir.path().join("out");
    let summary = ExportSummary::read(&out).unwrap();
    assert_eq!((summary.width, summary.height, summary.target.as_str()), (6, 6, "gltf"));
    let errors = &exr_channels(&out.join(&summary.error_map))[0].1;
    assert_eq!(errors.len(), 36);
    let max = errors.iter().copied().fold(0.0f32, f32::max);
    assert!((f64::from(max) - summary.conversion_error.max).abs() < 1e-6 * summary.conversion_error.max);
    let e = summary.conversion_error;
    assert!(e.texels == 36 && e.median > 0.0 && e.median <= e.p95 && e.p95 <= e.max && e.max < 1.0, "{e:?}");
    let roughness = image::open(out.join("metallic_roughness.png")).unwrap().to_rgb8();
    assert_eq!(roughness.dimensions(), (6, 6));
    for mr in roughness.pixels() {
        assert!(mr[1] >= 5 && mr[2] == 0, "roughness at least 0.02, metallic 0: {mr:?}");
    }
    let gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sample.gltf")).unwrap()).unwrap();
    assert_eq!(gltf["materials"][0]["pbrMetallicRoughness"]["metallicFactor"], 0.0);

    // The roughness searched on the CPU (f64 throughout) gives the same material: every 8-bit
    // texture within one step, the conversion errors within 10⁻⁴.
    ok(&["export", &d("maps"), "--to", "gltf", "--backend", "cpu", "--out", &d("cpu")]);
    let cpu = dir.path().join("cpu");
    assert!(
        summary.backend.starts_with("gpu (f32") && ExportSummary::read(&cpu).unwrap().backend.starts_with("cpu (f64")
    );
    let cpu_errors = &exr_channels(&cpu.join(&summary.error_map))[0].1;
    for (g, c) in errors.iter().zip(cpu_errors) {
        assert!((g - c).abs() < 1e-4, "conversion error {g} on the GPU, {c} on the CPU");
    }
    for texture in ["base_color.png", "metallic_roughness.png", "specular.png"] {
        let (g, c) =
            (image::open(out.join(texture)).unwrap().to_rgba8(), image::open(cpu.join(texture)).unwrap().to_rgba8());
        for (g, c) in g.pixels().zip(c.pixels()) {
            assert!((0..4).all(|i| g[i].abs_diff(c[i]) <= 1), "{texture}: {g:?} on the GPU, {c:?} on the CPU");
        }
    }
}

/// OpenPBR's and Blender's diffuse roughness is the EON fit to each texel's diffuse part, not σ:
/// at the mixed sample's texels the fitted roughness follows σ (a rank correlation), differs
/// from it, and the diffuse error map and its summary are written; standard_surface keeps σ.
#[test]
fn materialx_and_blender_exports_fit_the_eon_diffuse() {
    use tson_engine::export::summary::ExportSummary;
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    ok(&["simulate", "--preset", "mixed", "--size", "8", "--out", &d("set")]);
    ok(&["fit", &d("set"), "--backend", "cpu", "--out", &d("maps")]);
    ok(&["export", &d("maps"), "--to", "materialx", "--out", &d("mtlx")]);
    ok(&["export", &d("maps"), "--to", "blender", "--out", &d("blender")]);
    let mtlx = dir.path().join("mtlx");
    let sigma = &exr_channels(&mtlx.join("diffuse_roughness.exr"))[0].1;
    let eon = &exr_channels(&mtlx.join("open_pbr_diffuse_roughness.exr"))[0].1;
    assert!(sigma.iter().zip(eon).any(|(s, e)| (s - e).abs() > 0.01), "EON's roughness is fitted, not σ");
    let (mut agree, mut pairs) = (0, 0);
    for i in 0..64 {
        for j in 0..64 {
            if (sigma[i] - sigma[j]).abs() > 0.05 {
                pairs += 1;
                agree += usize::from((sigma[i] > sigma[j]) == (eon[i] > eon[j]));
            }
        }
    }
    assert!(pairs > 0 && agree as f64 >= 0.95 * pairs as f64, "{agree} of {pairs} pairs in σ's order");
    let open_pbr = std::fs::read_to_string(mtlx.join("open_pbr_surface.mtlx")).unwrap();
    let standard = std::fs::read_to_string(mtlx.join("standard_surface.mtlx")).unwrap();
    assert!(
        open_pbr.contains("\"open_pbr_diffuse_roughness.exr\"") && open_pbr.contains("\"open_pbr_base_color.exr\"")
    );
    assert!(standard.contains("\"diffuse_roughness.exr\"") && standard.contains("\"base_color.exr\""));
    for out in [&mtlx, &dir.path().join("blender")] {
        let summary = ExportSummary::read(out).unwrap();
        let e = summary.diffuse_conversion_error.expect("the EON fit's statistics");
        assert!(e.texels == 64 && e.median > 0.0 && e.max < 0.1, "{e:?}");
        let map = &exr_channels(&out.join(summary.diffuse_error_map.unwrap()))[0].1;
        assert!((f64::from(map.iter().copied().fold(0.0f32, f32::max)) - e.max).abs() < 1e-6 * e.max);
    }
    let blender = image::open(dir.path().join("blender/diffuse_roughness.png")).unwrap().to_luma8();
    for (i, p) in blender.pixels().enumerate() {
        assert!((f32::from(p[0]) / 255.0 - eon[i]).abs() <= 0.5 / 255.0 + 1e-6, "texel {i}");
    }
}
