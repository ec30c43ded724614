//! A capture set fitted band by band (`maps::band`, what a distributed fit's tasks run) gives the
//! maps of a fit of the whole set, on either backend, for far- and near-field sets; bands that do
//! not cover the set exactly are refused by name.

use std::path::Path;

use tson_engine::backend::Backend;
use tson_engine::capture::near_field::NearField;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, FitModel, ModelChoice, Refine};
use tson_engine::gpu::GpuContext;
use tson_engine::maps::band::{assemble, fit_band, BandFit};
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, FolderFit};
use tson_engine::maps::{Maps, MAPS_FILE};
use tson_engine::plan;
use tson_engine::simulate::{simulate_into, Preset, SimulateOptions};

const SIZE: usize = 20;

fn simulated(dir: &Path, near_field: NearField) -> CaptureSet {
    let options = SimulateOptions {
        preset: Preset::Mixed,
        size: SIZE,
        views: plan::paper69_degrees(),
        noise: 0.01,
        seed: 3,
        bits: 16,
        unrectified: false,
        near_field,
        unsaturated: false,
        camera: Default::default(),
    };
    simulate_into(OutputFolder { target: dir, kind: "captures", inputs: &[], force: false }, &options).unwrap();
    CaptureSet::open(dir).unwrap()
}

fn request(backend: Backend<'_>, rgb: bool) -> FolderFit {
    let config = FitConfig {
        model: ModelChoice::Fixed(FitModel::Tson),
        solver: backend.default_solver(),
        refine: Refine::BestStart,
        ..Default::default()
    };
    FolderFit { config, rgb, model: "tson".into(), previews: false, command_line: vec!["bands-test".into()] }
}

fn whole(set: &CaptureSet, backend: Backend<'_>, rgb: bool, out: &Path) -> Maps {
    let request = request(backend, rgb);
    let bands = load_for_fit(set, backend, &request, usize::MAX, &|_| {}).unwrap();
    let inputs = [set.dir.as_path()];
    let folder = OutputFolder { target: out, kind: "maps", inputs: &inputs, force: false };
    fit_to_folder(set, &bands, backend, &request, folder, 0.0, &|_| {}).unwrap();
    Maps::read_exr(&out.join(MAPS_FILE)).unwrap()
}

fn banded(
    set: &CaptureSet,
    backend: Backend<'_>,
    rgb: bool,
    rows: &[std::ops::Range<usize>],
    dir: &Path,
) -> Vec<BandFit> {
    let request = request(backend, rgb);
    // Bands of a few rows each inside every band task too, so that both levels of banding meet.
    rows.iter()
        .map(|r| {
            let file = dir.join(format!("band-{}.exr", r.start));
            fit_band(set, r.clone(), backend, &request, 6 * SIZE * 69 * 4, &file).unwrap()
        })
        .collect()
}

fn assert_same(a: &Maps, b: &Maps, tolerance: f32, what: &str) {
    assert_eq!((a.width, a.height), (b.width, b.height), "{what}");
    let names = |m: &Maps| m.layers.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(a), names(b), "{what}");
    for (name, values) in &a.layers {
        let other = b.get(name).unwrap();
        for (i, (x, y)) in values.iter().zip(other).enumerate() {
            let same = x.to_bits() == y.to_bits() || (x - y).abs() <= tolerance;
            assert!(same, "{what}: layer {name}, texel {i}: {x} whole, {y} in bands");
        }
    }
}

fn check(backend: Backend<'_>, rgb: bool, near: NearField, tolerance: f32) {
    let dir = tempfile::tempdir().unwrap();
    let set = simulated(&dir.path().join("cs"), near);
    let expected = whole(&set, backend, rgb, &dir.path().join("whole"));
    let rows = [0..3, 3..11, 11..12, 12..SIZE];
    let mut fits = banded(&set, backend, rgb, &rows, dir.path());
    fits.reverse();
    let out = dir.path().join("assembled");
    let inputs = [set.dir.as_path()];
    let summary =
        assemble(&set, &fits, "tson", true, OutputFolder { target: &out, kind: "maps", inputs: &inputs, force: false })
            .unwrap();
    assert_eq!((summary.width, summary.height, summary.bands), (SIZE, SIZE, rows.len()));
    assert!(summary.timings_s.fit > 0.0 && summary.throughput.texels_per_s > 0.0);
    let assembled = Maps::read_exr(&out.join(MAPS_FILE)).unwrap();
    assert_same(&expected, &assembled, tolerance, &format!("{} rgb={rgb} near={near:?}", backend.describe()));
    let whole_summary = tson_engine::maps::summary::Summary::read(&dir.path().join("whole")).unwrap();
    assert_eq!(summary.stats, whole_summary.stats, "the statistics of the same maps");
    assert_eq!(summary.warnings, whole_summary.warnings);
    let (p, q) = (&summary.provenance, &whole_summary.provenance);
    assert_eq!((&p.captures_sha256, &p.units), (&q.captures_sha256, &q.units), "the same set and layers");
    assert_eq!(p.captures_sha256.len(), 64);
    assert_eq!(assembled.attributes.get("tsonCapturesSha256"), Some(&p.captures_sha256));
    assert!(out.join("preview_sigma.png").is_file());
}

#[test]
fn bands_fitted_alone_assemble_into_the_whole_sets_maps_on_the_cpu() {
    check(Backend::Cpu, false, NearField::default(), 0.0);
    check(Backend::Cpu, true, NearField::default(), 0.0);
    check(Backend::Cpu, false, NearField { camera_mm: Some(300.0), light_mm: Some(500.0) }, 0.0);
}

#[test]
fn bands_fitted_alone_assemble_into_the_whole_sets_maps_on_the_gpu() {
    let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    check(Backend::Gpu(&ctx), false, NearField::default(), 1e-6);
    check(Backend::Gpu(&ctx), true, NearField::default(), 1e-6);
    check(Backend::Gpu(&ctx), false, NearField { camera_mm: Some(300.0), light_mm: None }, 1e-6);
}

#[test]
fn bands_that_miss_or_repeat_rows_or_hold_other_texels_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulated(&dir.path().join("cs"), NearField::default());
    let fits = banded(&set, Backend::Cpu, false, &[0..8, 8..SIZE], dir.path());
    let inputs = [set.dir.as_path()];
    let out = dir.path().join("maps");
    let try_assemble = |fits: &[BandFit]| {
        assemble(&set, fits, "tson", false, OutputFolder { target: &out, kind: "maps", inputs: &inputs, force: false })
            .unwrap_err()
            .to_string()
    };
    let e = try_assemble(&fits[1..]);
    assert!(e.contains("band-8.exr") && e.contains("gap") && e.contains("row 0"), "{e}");
    let e = try_assemble(&[fits[0].clone(), fits[0].clone(), fits[1].clone()]);
    assert!(e.contains("overlap"), "{e}");
    let e = try_assemble(&fits[..1]);
    assert!(e.contains(&format!("0..8 of the set's {SIZE}")), "{e}");
    let mut lying = fits.clone();
    lying[1].rows = 8..SIZE - 1;
    lying.push(BandFit { rows: SIZE - 1..SIZE, ..fits[1].clone() });
    let e = try_assemble(&lying);
    assert!(e.contains("band-8.exr") && e.contains("holds"), "{e}");
    let mut other_backend = fits.clone();
    other_backend[1].backend = "gpu (f32, elsewhere)".into();
    assert!(try_assemble(&other_backend).contains("must fit alike"));
    assert!(!out.exists(), "nothing is written when the bands are refused");
    let e =
        fit_band(&set, 5..SIZE + 1, Backend::Cpu, &request(Backend::Cpu, false), 1 << 20, &dir.path().join("x.exr"))
            .unwrap_err()
            .to_string();
    assert!(e.contains("rows") && e.contains(&format!("{SIZE} texel rows")), "{e}");
    // A design that cannot determine TSON (3 captures) is refused before the band is fitted.
    let few = dir.path().join("few");
    std::fs::create_dir(&few).unwrap();
    for entry in std::fs::read_dir(&set.dir).unwrap().flatten() {
        std::fs::copy(entry.path(), few.join(entry.file_name())).unwrap();
    }
    let manifest = few.join("captures.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m["images"].as_array_mut().unwrap().truncate(3);
    std::fs::write(&manifest, m.to_string()).unwrap();
    let file = dir.path().join("few.exr");
    let few = CaptureSet::open(&few).unwrap();
    let e =
        fit_band(&few, 0..SIZE, Backend::Cpu, &request(Backend::Cpu, false), 1 << 20, &file).unwrap_err().to_string();
    assert!(e.contains("at least 4 captures") && e.contains("--model on"), "{e}");
    assert!(!file.exists());
}
