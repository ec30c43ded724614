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
use tson_engine::maps::warnings::WarningKind;
use tson_engine::maps::{Maps, MAPS_FILE};
use tson_engine::plan;
use tson_engine::simulate::{simulate_into, Preset, SimulateOptions};

const SIZE: usize = 20;

fn tson_model() -> ModelChoice {
    ModelChoice::Fixed(FitModel::Tson)
}

/// A simulated set of `size`² texels, as 16-bit PNG (`bits` 16) or float OpenEXR (32).
fn simulated_as(dir: &Path, near_field: NearField, size: usize, bits: u8) -> CaptureSet {
    let options = SimulateOptions {
        preset: Preset::Mixed,
        size,
        views: plan::paper69_degrees(),
        noise: 0.01,
        seed: 3,
        bits,
        unrectified: false,
        near_field,
        unsaturated: false,
        camera: Default::default(),
    };
    simulate_into(OutputFolder { target: dir, kind: "captures", inputs: &[], force: false }, &options).unwrap();
    CaptureSet::open(dir).unwrap()
}

fn simulated(dir: &Path, near_field: NearField) -> CaptureSet {
    simulated_as(dir, near_field, SIZE, 16)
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
    check_set(backend, rgb, tolerance, &|dir| simulated(dir, near), &format!("near={near:?}"));
}

/// Bands of the set `make` writes into a folder, fitted alone and assembled, against its fit whole.
fn check_set(backend: Backend<'_>, rgb: bool, tolerance: f32, make: &dyn Fn(&Path) -> CaptureSet, what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let set = make(&dir.path().join("cs"));
    let expected = whole(&set, backend, rgb, &dir.path().join("whole"));
    let rows = [0..3, 3..11, 11..12, 12..SIZE];
    let mut fits = banded(&set, backend, rgb, &rows, dir.path());
    fits.reverse();
    let out = dir.path().join("assembled");
    let inputs = [set.dir.as_path()];
    let summary = assemble(
        &set,
        &fits,
        tson_model(),
        true,
        OutputFolder { target: &out, kind: "maps", inputs: &inputs, force: false },
    )
    .unwrap();
    assert_eq!((summary.width, summary.height, summary.bands), (SIZE, SIZE, rows.len()));
    assert!(summary.timings_s.fit > 0.0 && summary.throughput.texels_per_s > 0.0);
    let assembled = Maps::read_exr(&out.join(MAPS_FILE)).unwrap();
    assert_same(&expected, &assembled, tolerance, &format!("{} rgb={rgb} {what}", backend.describe()));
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
    let exr = |dir: &Path| simulated_as(dir, NearField::default(), SIZE, 32);
    check_set(Backend::Gpu(&ctx), true, 1e-6, &exr, "OpenEXR");
}

#[test]
fn openexr_bands_read_their_rows_and_equal_the_whole_set() {
    let exr = |dir: &Path| simulated_as(dir, NearField::default(), SIZE, 32);
    check_set(Backend::Cpu, false, 0.0, &exr, "OpenEXR");
    check_set(Backend::Cpu, true, 0.0, &exr, "OpenEXR");
    // A quarter of a taller set's rows: only the OpenEXR chunks that hold them are decoded.
    let dir = tempfile::tempdir().unwrap();
    let (size, rows) = (64, 48..64);
    for (bits, most) in [(32, 0.5), (16, 1.0)] {
        let set = simulated_as(&dir.path().join(format!("cs{bits}")), NearField::default(), size, bits);
        let request = request(Backend::Cpu, false);
        let all = load_for_fit(&set, Backend::Cpu, &request, usize::MAX, &|_| {}).unwrap().decoded_bytes;
        let file = dir.path().join(format!("band{bits}.exr"));
        let band = fit_band(&set, rows.clone(), Backend::Cpu, &request, usize::MAX, &file).unwrap();
        let share = band.decoded_bytes as f64 / all as f64;
        assert!(share <= most && share >= 0.25, "{bits}-bit: the band of rows {rows:?} decoded {share} of the set");
    }
}

#[test]
fn the_assembly_judges_the_masks_of_the_whole_set_as_tson_fit_does() {
    // 40 of the 69 captures black throughout: `tson fit` warns; so must the bands assembled, whose
    // tasks each saw a part of every capture.
    let dark = |dir: &Path| {
        let set = simulated(dir, NearField::default());
        let manifest = dir.join("captures.json");
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
        for im in m["images"].as_array_mut().unwrap().iter_mut().take(40) {
            im["black"] = 65534.0.into();
        }
        std::fs::write(&manifest, m.to_string()).unwrap();
        drop(set);
        CaptureSet::open(dir).unwrap()
    };
    let dir = tempfile::tempdir().unwrap();
    let set = dark(&dir.path().join("cs"));
    let expected = whole(&set, Backend::Cpu, false, &dir.path().join("whole"));
    let fits = banded(&set, Backend::Cpu, false, &[0..7, 7..SIZE], dir.path());
    assert!(fits.iter().all(|f| f.masks.len() == 69 && f.masks[0].dark == f.masks[0].texels));
    let out = dir.path().join("assembled");
    let inputs = [set.dir.as_path()];
    let folder = OutputFolder { target: &out, kind: "maps", inputs: &inputs, force: false };
    let summary = assemble(&set, &fits, tson_model(), false, folder).unwrap();
    let whole_summary = tson_engine::maps::summary::Summary::read(&dir.path().join("whole")).unwrap();
    assert!(summary.warnings.iter().any(|w| w.kind == WarningKind::SaturatedOrDark), "{:?}", summary.warnings);
    assert_eq!(summary.warnings, whole_summary.warnings);
    assert_same(&expected, &Maps::read_exr(&out.join(MAPS_FILE)).unwrap(), 0.0, "dark captures");
}

#[test]
fn bands_that_miss_or_repeat_rows_or_hold_other_texels_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let set = simulated(&dir.path().join("cs"), NearField::default());
    let fits = banded(&set, Backend::Cpu, false, &[0..8, 8..SIZE], dir.path());
    let inputs = [set.dir.as_path()];
    let out = dir.path().join("maps");
    let try_assemble = |fits: &[BandFit]| {
        assemble(
            &set,
            fits,
            tson_model(),
            false,
            OutputFolder { target: &out, kind: "maps", inputs: &inputs, force: false },
        )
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

/// A band takes an image's values straight from its raw values (an integer image's through their
/// tables): the numbers of the image's decoded plane, as the luminance or as its channels, its
/// masks counted alike, whether the band stays in memory or goes through the scratch file, for all
/// the set's rows or some, and where a set mixes gray images with colour ones.
#[test]
fn bands_hold_the_numbers_of_each_images_decoded_plane() {
    use tson_engine::capture::masks::CaptureMasks;
    use tson_engine::observations::{luminance, Bands, Channels};
    const SIDE: usize = 12;
    let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    // 8- and 16-bit PNG (raw values through tables), float OpenEXR (through their levels).
    for bits in [8, 16, 32] {
        let dir = tempfile::tempdir().unwrap();
        let set = simulated_as(dir.path(), NearField::default(), SIDE, bits);
        if bits == 16 {
            // Two captures as gray images: a set of gray and colour images keeps three channels.
            for j in [0, 5] {
                let path = set.dir.join(&set.manifest.images[j].file);
                image::open(&path).unwrap().into_luma16().save(&path).unwrap();
            }
        }
        let m = set.manifest.images.len();
        let planes: Vec<_> = (0..m).map(|j| set.capture_plane(j).unwrap()).collect();
        assert_eq!(planes.iter().filter(|p| p.channels == 1).count(), if bits == 16 { 2 } else { 0 });
        // Texel t's value of image j in kept channel c.
        let expected = |j: usize, t: usize, keep: Channels, c: usize| {
            let p = &planes[j];
            let v = &p.values[p.channels * t..p.channels * (t + 1)];
            match (keep, p.channels) {
                (_, 1) => v[0],
                (Channels::Luminance, _) => luminance([v[0], v[1], v[2]]),
                _ => v[c],
            }
        };
        for (keep, channels) in [(Channels::Luminance, 1), (Channels::AsStored, 3)] {
            // All rows in memory or 5 a band through the scratch file; rows 3..9 alone.
            for (rows, band_bytes) in
                [(0..SIDE, usize::MAX), (0..SIDE, 5 * SIDE * channels * m * 4), (3..9, usize::MAX)]
            {
                let what = format!("{bits}-bit {keep:?} rows {rows:?}, bands of {band_bytes} bytes");
                let bands = Bands::load_rows(&set, keep, rows.clone(), band_bytes, &|_| {}).unwrap();
                let masks: Vec<CaptureMasks> = planes
                    .iter()
                    .map(|p| {
                        CaptureMasks::of(
                            &p.values[p.channels * SIDE * rows.start..p.channels * SIDE * rows.end],
                            p.channels,
                        )
                    })
                    .collect();
                assert!(masks.iter().any(|k| k.saturated > 0), "{what}: the mixed set saturates glossy peaks");
                assert_eq!(bands.masks, masks, "{what}");
                for b in 0..bands.count() {
                    let pixels = bands.band(b).unwrap();
                    let count = pixels.texels();
                    let first = (rows.start + bands.first_row(b)) * SIDE;
                    for (c, j, i) in
                        (0..channels).flat_map(|c| (0..m).flat_map(move |j| (0..count).map(move |i| (c, j, i))))
                    {
                        let (got, want) = (pixels.values[(c * m + j) * count + i], expected(j, first + i, keep, c));
                        assert!(same(got, want), "{what}, band {b}, image {j}: {got} against {want}");
                    }
                }
            }
        }
    }
}
