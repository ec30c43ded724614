//! A capture set converted to OpenEXR (`capture::convert`) fits to the same maps, bit for bit, as
//! the original — for PNG (16-bit linear, 8-bit sRGB, grey), TIFF brackets with a black level and
//! a flat field, camera RAW (DNG) oblique views, and a dark frame — its files are all OpenEXR,
//! its bands read only their rows, and the original is left as it was.

use std::path::{Path, PathBuf};

use tson_engine::backend::Backend;
use tson_engine::capture::convert::convert_to_openexr;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, FitModel, ModelChoice, Refine};
use tson_engine::maps::band::fit_band;
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, FolderFit};
use tson_engine::maps::provenance::captures_sha256;
use tson_engine::maps::{Maps, MAPS_FILE};
use tson_engine::plan;
use tson_engine::simulate::{simulate_into, Preset, SimulateOptions};

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples").join(name)
}

fn request(model: FitModel) -> FolderFit {
    let config = FitConfig {
        model: ModelChoice::Fixed(model),
        solver: Backend::Cpu.default_solver(),
        refine: Refine::BestStart,
        ..Default::default()
    };
    FolderFit {
        config,
        rgb: true,
        model: model.name().into(),
        previews: false,
        command_line: vec!["convert-test".into()],
    }
}

fn fit(set: &CaptureSet, model: FitModel, out: &Path) -> Maps {
    let request = request(model);
    let bands = load_for_fit(set, Backend::Cpu, &request, usize::MAX, &|_| {}).unwrap();
    let inputs = [set.dir.as_path()];
    let folder = OutputFolder { target: out, kind: "maps", inputs: &inputs, force: false };
    fit_to_folder(set, &bands, Backend::Cpu, &request, folder, 0.0, &|_| {}).unwrap();
    Maps::read_exr(&out.join(MAPS_FILE)).unwrap()
}

fn simulated(dir: &Path, bits: u8) -> PathBuf {
    let options = SimulateOptions {
        preset: Preset::Mixed,
        size: 16,
        views: plan::paper69_degrees(),
        noise: 0.01,
        seed: 9,
        bits,
        unrectified: false,
        near_field: Default::default(),
        unsaturated: false,
        camera: Default::default(),
    };
    simulate_into(OutputFolder { target: dir, kind: "captures", inputs: &[], force: false }, &options).unwrap();
    dir.to_path_buf()
}

fn copy_set(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap().flatten() {
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
}

fn edit_manifest(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("captures.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut m);
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// The original and the converted set fit alike, bit for bit, and the conversion wrote OpenEXR.
fn converts_exactly(original: &Path, model: FitModel, what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let set = CaptureSet::open(original).unwrap();
    let digest = captures_sha256(&set).unwrap();
    let out = dir.path().join("exr");
    let inputs = [original];
    let done = convert_to_openexr(&set, OutputFolder { target: &out, kind: "captures", inputs: &inputs, force: false })
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!(captures_sha256(&set).unwrap(), digest, "{what}: the original is unchanged");
    let converted = CaptureSet::open(&out).unwrap();
    let names = converted.manifest.files();
    assert_eq!(done.files, names.len(), "{what}");
    assert!(names.iter().all(|(_, f)| f.ends_with(".exr")), "{what}: {names:?}");
    let a = fit(&set, model, &dir.path().join("a"));
    let b = fit(&converted, model, &dir.path().join("b"));
    assert_eq!(a.layers.len(), b.layers.len(), "{what}");
    for (name, values) in &a.layers {
        let other = b.get(name).unwrap();
        let differ = values.iter().zip(other).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
        assert_eq!(differ, 0, "{what}: layer {name} differs at {differ} texels");
    }
}

#[test]
fn converted_sets_fit_to_the_same_maps_bit_for_bit() {
    converts_exactly(&example("rectified-png"), FitModel::Tson, "16-bit PNG");
    converts_exactly(&example("brackets"), FitModel::Tson, "TIFF brackets, black level, flat field");
    converts_exactly(&example("oblique-raw"), FitModel::Tson, "oblique DNG views");
    let dir = tempfile::tempdir().unwrap();
    converts_exactly(&simulated(&dir.path().join("srgb"), 8), FitModel::Tson, "8-bit sRGB PNG");
    // Grey: the simulated 16-bit set's red channel as 16-bit grey PNGs.
    let grey = simulated(&dir.path().join("grey"), 16);
    for entry in std::fs::read_dir(&grey).unwrap().flatten() {
        let path = entry.path();
        if path.extension().is_some_and(|e| e == "png") {
            let rgb = image::open(&path).unwrap().to_rgb16();
            let luma =
                image::ImageBuffer::from_fn(rgb.width(), rgb.height(), |x, y| image::Luma([rgb.get_pixel(x, y)[0]]));
            luma.save(&path).unwrap();
        }
    }
    converts_exactly(&grey, FitModel::Tson, "16-bit grey PNG");
    // A dark frame in place of the black level: a constant offset with one hot pixel.
    let dark = dir.path().join("dark");
    copy_set(&example("rectified-png"), &dark);
    let size = image::open(dark.join("000.png")).unwrap().width();
    let frame = image::ImageBuffer::from_fn(size, size, |x, y| {
        image::Rgb(if (x, y) == (3, 4) { [900u16; 3] } else { [40; 3] })
    });
    frame.save(dark.join("dark.png")).unwrap();
    edit_manifest(&dark, |m| m["cameras"] = serde_json::json!({"lab": {"dark_frame": "dark.png"}}));
    converts_exactly(&dark, FitModel::Tson, "dark frame");
}

#[test]
fn a_converted_sets_band_reads_only_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let options = SimulateOptions {
        preset: Preset::Brick,
        size: 64,
        views: plan::paper69_degrees(),
        noise: 0.01,
        seed: 2,
        bits: 16,
        unrectified: false,
        near_field: Default::default(),
        unsaturated: false,
        camera: Default::default(),
    };
    let png = dir.path().join("png");
    simulate_into(OutputFolder { target: &png, kind: "captures", inputs: &[], force: false }, &options).unwrap();
    let png = CaptureSet::open(&png).unwrap();
    let exr = dir.path().join("exr");
    let inputs = [png.dir.as_path()];
    convert_to_openexr(&png, OutputFolder { target: &exr, kind: "captures", inputs: &inputs, force: false }).unwrap();
    let exr = CaptureSet::open(&exr).unwrap();
    let request = request(FitModel::Tson);
    let band = |set: &CaptureSet, name: &str| {
        fit_band(set, 16..32, Backend::Cpu, &request, usize::MAX, &dir.path().join(name)).unwrap()
    };
    let (from_png, from_exr) = (band(&png, "png.exr"), band(&exr, "exr.exr"));
    // Sixteen rows of 64, one chunk a row: a quarter of each image's samples.
    let all = |set: &CaptureSet| load_for_fit(set, Backend::Cpu, &request, usize::MAX, &|_| {}).unwrap().decoded_bytes;
    assert_eq!(from_exr.decoded_bytes * 4, all(&exr), "the band's blocks alone");
    assert_eq!(from_png.decoded_bytes, all(&png), "a PNG is decoded whole");
    let (a, b) = (Maps::read_exr(&from_png.file).unwrap(), Maps::read_exr(&from_exr.file).unwrap());
    for (name, values) in &a.layers {
        assert!(values.iter().zip(b.get(name).unwrap()).all(|(x, y)| x.to_bits() == y.to_bits()), "{name}");
    }
}

#[test]
fn a_bracket_whose_files_are_read_with_other_levels_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    copy_set(&example("brackets"), &set);
    // The first capture's second file converted to 8 bits: another format maximum (white level).
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(set.join("captures.json")).unwrap()).unwrap();
    let frame = m["images"][0]["bracket"][0]["file"].as_str().unwrap().to_string();
    let img = image::open(set.join(&frame)).unwrap().to_rgb8();
    let renamed = frame.replace(".tif", "-8bit.tif");
    img.save(set.join(&renamed)).unwrap();
    edit_manifest(&set, |m| m["images"][0]["bracket"][0]["file"] = renamed.clone().into());
    let set = CaptureSet::open(&set).unwrap();
    let out = dir.path().join("exr");
    let inputs = [set.dir.as_path()];
    let e = convert_to_openexr(&set, OutputFolder { target: &out, kind: "captures", inputs: &inputs, force: false })
        .unwrap_err()
        .to_string();
    assert!(e.contains(&renamed) && e.contains("images[0].bracket[0]") && e.contains("other levels"), "{e}");
    assert!(!out.exists(), "nothing is left under the output's name");
}

#[test]
fn a_band_of_a_converted_set_with_calibration_frames_is_the_rows_of_the_whole_fit() {
    // Rows 4..9 of the bracket example (a flat field) and of a set with a grey dark frame: the
    // band's reads start inside the frames, which are whole images.
    let dir = tempfile::tempdir().unwrap();
    let dark = dir.path().join("dark");
    copy_set(&example("rectified-png"), &dark);
    let size = image::open(dark.join("000.png")).unwrap().width();
    let frame =
        image::ImageBuffer::from_fn(size, size, |x, y| image::Luma([if (x, y) == (3, 6) { 900u16 } else { 40 }]));
    frame.save(dark.join("dark.png")).unwrap();
    edit_manifest(&dark, |m| m["cameras"] = serde_json::json!({"lab": {"dark_frame": "dark.png"}}));
    for (name, original) in [("brackets", example("brackets")), ("dark", dark)] {
        let set = CaptureSet::open(&original).unwrap();
        let out = dir.path().join(format!("{name}-exr"));
        let inputs = [original.as_path()];
        convert_to_openexr(&set, OutputFolder { target: &out, kind: "captures", inputs: &inputs, force: false })
            .unwrap();
        let converted = CaptureSet::open(&out).unwrap();
        let whole = fit(&converted, FitModel::Tson, &dir.path().join(format!("{name}-whole")));
        let file = dir.path().join(format!("{name}-band.exr"));
        let band = fit_band(&converted, 4..9, Backend::Cpu, &request(FitModel::Tson), usize::MAX, &file).unwrap();
        let rows = Maps::read_exr(&band.file).unwrap();
        for (layer, values) in &rows.layers {
            let expected = &whole.get(layer).unwrap()[4 * whole.width..9 * whole.width];
            let same = values.iter().zip(expected).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{name}: layer {layer} of rows 4..9 differs from the whole fit's");
        }
    }
}
