//! A camera's dark frame, end to end: a capture set whose images all carry a dark signal (an
//! offset and a hot pixel) fits, with the dark frame that recorded it, to the maps of the same set
//! without it, bit for bit; without the dark frame it does not.

use std::path::Path;

use tson_engine::backend::Backend;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, FitModel, ModelChoice, Refine};
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, FolderFit};
use tson_engine::maps::{Maps, MAPS_FILE};

fn fit(dir: &Path, out: &Path) -> Maps {
    let set = CaptureSet::open(dir).unwrap();
    let config = FitConfig {
        model: ModelChoice::Fixed(FitModel::Tson),
        solver: Backend::Cpu.default_solver(),
        refine: Refine::BestStart,
        ..Default::default()
    };
    let request = FolderFit { config, rgb: true, model: "tson".into(), previews: false, command_line: vec![] };
    let bands = load_for_fit(&set, Backend::Cpu, &request, usize::MAX, &|_| {}).unwrap();
    let inputs = [dir];
    let folder = OutputFolder { target: out, kind: "maps", inputs: &inputs, force: false };
    fit_to_folder(&set, &bands, Backend::Cpu, &request, folder, 0.0, &|_| {}).unwrap();
    Maps::read_exr(&out.join(MAPS_FILE)).unwrap()
}

#[test]
fn a_dark_frame_removes_the_dark_signal_it_recorded() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/rectified-png");
    let dir = tempfile::tempdir().unwrap();
    let dark = dir.path().join("dark");
    std::fs::create_dir(&dark).unwrap();
    let offset = |x: u32, y: u32| if (x, y) == (5, 2) { 900u16 } else { 40 + ((x + 3 * y) % 7) as u16 };
    for entry in std::fs::read_dir(&example).unwrap().flatten() {
        let path = entry.path();
        let target = dark.join(entry.file_name());
        if path.extension().is_some_and(|e| e == "png") {
            let mut img = image::open(&path).unwrap().to_rgb16();
            for (x, y, p) in img.enumerate_pixels_mut() {
                assert!(p.0.iter().all(|&v| v < 65535 - 900), "headroom for the dark signal");
                p.0 = p.0.map(|v| v + offset(x, y));
            }
            img.save(&target).unwrap();
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
    let (w, h) = image::open(example.join("000.png")).unwrap().to_rgb16().dimensions();
    let frame = image::ImageBuffer::from_fn(w, h, |x, y| image::Luma([offset(x, y)]));
    frame.save(dark.join("dark.png")).unwrap();
    let original = fit(&example, &dir.path().join("original"));
    let without_frame = fit(&dark, &dir.path().join("without"));
    let manifest = dark.join("captures.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m["cameras"] = serde_json::json!({"lab": {"dark_frame": "dark.png"}});
    std::fs::write(&manifest, m.to_string()).unwrap();
    let with_frame = fit(&dark, &dir.path().join("with"));
    for (name, values) in &original.layers {
        let same = |maps: &Maps| values.iter().zip(maps.get(name).unwrap()).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same(&with_frame), "layer {name}: the dark frame's fit differs from the set without dark signal");
        if name == "sigma" {
            assert!(!same(&without_frame), "layer {name}: the dark signal changed nothing");
        }
    }
}
