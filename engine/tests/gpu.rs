//! The WGSL model through wgpu: every shader validates, the GPU reproduces the reference
//! values and agrees with the f64 CPU model over dense grids. These run on a real adapter (lavapipe
//! here); a machine without one fails them, it does not skip them.

use std::f64::consts::{FRAC_PI_2, PI};

use tson_engine::backend::Backend;
use tson_engine::eval::EvalRow;
use tson_engine::gpu::{shaders, GpuContext};
use tson_engine::grid::{Axis, GridSpec};
use tson_engine::{EvalOptions, Model};

fn gpu() -> GpuContext {
    GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

/// Uniform numbers in [0, 1) from `seed` (a 64-bit LCG), for texels drawn across the range.
fn uniform_from(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn validate_wgsl(name: &str, source: &str) {
    let module =
        naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn every_wgsl_file_validates_with_naga() {
    // The model on its own (as the browser viewer loads it) and each kernel with the model.
    validate_wgsl("model", &shaders::with_model(""));
    for (name, _) in shaders::KERNEL_FILES {
        validate_wgsl(name, &shaders::kernel(name));
    }
    validate_wgsl("peak.wgsl", &shaders::with_model(include_str!("../../shaders/peak.wgsl")));
    // Standalone; ggx_fit.wgsl is validated with its generated scan where it is compiled.
    validate_wgsl("eon_fit.wgsl", shaders::EON_FIT_KERNEL);
    // And no WGSL file in shaders/ is left out of the engine's lists.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shaders");
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".wgsl") {
            let known = shaders::all_files().iter().any(|(n, _)| *n == name) || name == "peak.wgsl";
            assert!(known, "shaders/{name} is not in engine/src/gpu/shaders.rs");
        }
    }
}

#[test]
fn gpu_reproduces_the_reference_table() {
    let ctx = gpu();
    let table = [
        (75.0, 0.3524, 0.0268, [1.319, 0.997, 1.000, 1.126, 1.442]),
        (75.0, 0.3574, 0.005, [0.771, 0.866, 1.000, 1.163, 1.501]),
        (60.0, 0.1064, 0.3140, [6.798, 1.145, 1.000, 1.026, 1.077]),
        (60.0, 0.3819, 0.0808, [1.530, 1.127, 1.000, 0.972, 1.177]),
    ];
    let mut rows = Vec::new();
    let mut want = Vec::new();
    for (theta_i, sigma, k, values) in table {
        for (theta_r, v) in [-60.0f64, -30.0, 0.0, 30.0, 60.0].into_iter().zip(values) {
            let phi_r = if theta_r >= 0.0 { PI } else { 0.0 };
            rows.push(EvalRow {
                theta_i: f64::to_radians(theta_i),
                phi_i: PI,
                theta_r: theta_r.abs().to_radians(),
                phi_r,
                sigma,
                k,
            });
            want.push(v);
        }
    }
    let opts = EvalOptions { normalized: true, ..Default::default() };
    let got = Backend::Gpu(&ctx).evaluate(Model::Tson, opts, &rows).unwrap();
    for ((g, w), r) in got.iter().zip(&want).zip(&rows) {
        assert!((g - w).abs() <= 6e-4 * w, "{r:?}: {g} vs {w}");
    }
}

fn grid(model: Model, options: EvalOptions, sigma: f64, k: f64, theta_max: f64, n: u32) -> GridSpec {
    let theta = Axis { start: 0.0, stop: theta_max, count: n };
    GridSpec {
        model,
        options,
        sigma,
        k,
        axes: [theta, Axis { start: PI, stop: PI, count: 1 }, theta, Axis { start: -PI, stop: PI, count: 2 * n }],
    }
}

fn collect(spec: &GridSpec, backend: Backend<'_>, tile: Option<u64>) -> Vec<f32> {
    let mut out = Vec::new();
    backend
        .grid_tiles(spec, tile, |t| {
            out.extend_from_slice(t);
            Ok(())
        })
        .unwrap();
    out
}

#[test]
fn gpu_matches_cpu_over_grids() {
    let ctx = gpu();
    let mut worst = 0.0f64;
    for model in Model::ALL {
        // σ from 0.1 rad (the paper's smoothest sample, 0.1064): S's sensitivity to a direction is
        // θa/σ², so below that the f32 rounding of the input angles alone (~1e-7 rad) moves the far
        // tails of a pure specular lobe by more than 1e-4 relative.
        for (sigma, k) in [(0.1, 0.5), (0.1064, 0.314), (0.35, 0.03), (0.8, 0.9), (1.5, 0.2)] {
            for interreflection in [false, true] {
                let options = EvalOptions { interreflection, ..Default::default() };
                let spec = grid(model, options, sigma, k, 85f64.to_radians(), 35);
                let gpu_values = collect(&spec, Backend::Gpu(&ctx), None);
                let per_theta_i = spec.len() / spec.axes[0].count as u64;
                for (flat, g) in gpu_values.iter().enumerate() {
                    let c = spec.value_at(flat as u64);
                    // Relative to the value; where eq. 3 cancels toward 0 (forward grazing, see
                    // tests/model.rs) relative to 1 % of the Lambertian radiance there instead; below
                    // f32's normal range the GPU flushes to 0.
                    let cos_i = spec.axes[0].value((flat as u64 / per_theta_i) as u32).cos();
                    let scale = c.abs().max(if model == Model::OrenNayar || model == Model::Tson {
                        1e-2 * cos_i / PI
                    } else {
                        0.0
                    });
                    if scale > 1e-30 {
                        let err = (*g as f64 - c).abs() / scale;
                        worst = worst.max(err);
                        assert!(err <= 1e-4, "{model} σ {sigma} k {k} ir {interreflection} at {flat}: {g} vs {c}");
                    } else {
                        assert!(g.abs() <= 1e-30);
                    }
                }
            }
        }
    }
    eprintln!("largest GPU/CPU relative difference over θ ≤ 85°: {worst:.2e}");
}

#[test]
fn gpu_is_finite_up_to_grazing() {
    let ctx = gpu();
    for model in Model::ALL {
        for sigma in [1e-3, 0.3, 1.5] {
            for normalized in [false, true] {
                let options = EvalOptions { normalized, interreflection: true, ..Default::default() };
                let mut spec = grid(model, options, sigma, 0.5, FRAC_PI_2, 31);
                if normalized {
                    // No irradiance at θi = 90°: the normalized form is 0/0 there (and refused).
                    spec.axes[0].stop = 89f64.to_radians();
                }
                for v in collect(&spec, Backend::Gpu(&ctx), None) {
                    // Normalizing a pure specular lobe divides by an underflowed 0 at tiny σ.
                    if !(normalized && model == Model::TorranceSparrow) {
                        assert!(v.is_finite(), "{model} σ {sigma} normalized {normalized}: {v}");
                    }
                }
            }
        }
    }
}

#[test]
fn tiles_and_2d_dispatch_give_the_same_values() {
    let ctx = gpu();
    // 5.4 M values: more than 65535 workgroups of 64, so the dispatch is 2-D.
    let theta = Axis { start: 0.0, stop: 80f64.to_radians(), count: 45 };
    let spec = GridSpec {
        model: Model::Tson,
        options: EvalOptions::default(),
        sigma: 0.3,
        k: 0.2,
        axes: [theta, Axis { start: -PI, stop: PI, count: 20 }, theta, Axis { start: -PI, stop: PI, count: 133 }],
    };
    let whole = collect(&spec, Backend::Gpu(&ctx), None);
    assert_eq!(whole.len() as u64, spec.len());
    let tiled = collect(&spec, Backend::Gpu(&ctx), Some(1_000_003));
    assert_eq!(whole, tiled);
    for flat in (0..spec.len()).step_by(997) {
        let c = spec.value_at(flat);
        assert!((whole[flat as usize] as f64 - c).abs() <= 1e-4 * c.abs(), "at {flat}");
    }
    let cpu_tiled = collect(&spec, Backend::Cpu, Some(777_777));
    for flat in (0..spec.len()).step_by(1009) {
        assert_eq!(cpu_tiled[flat as usize], spec.value_at(flat) as f32);
    }
}

#[test]
fn eval_rows_agree_and_respect_options() {
    let ctx = gpu();
    let mut rows = Vec::new();
    for i in 0..2000 {
        let t = i as f64;
        rows.push(EvalRow {
            theta_i: (t * 0.37) % 1.48,
            phi_i: (t * 1.3) % 6.0 - 3.0,
            theta_r: (t * 0.53) % 1.48,
            phi_r: (t * 0.7) % 6.0 - 3.0,
            sigma: 0.1 + (t * 0.11) % 1.4,
            k: (t * 0.017) % 1.0,
        });
    }
    for model in Model::ALL {
        for brdf in [false, true] {
            let opts = EvalOptions { brdf, ..Default::default() };
            let g = Backend::Gpu(&ctx).evaluate(model, opts, &rows).unwrap();
            let c = Backend::Cpu.evaluate(model, opts, &rows).unwrap();
            for (i, (g, c)) in g.iter().zip(&c).enumerate() {
                if c.abs() > 1e-30 {
                    assert!((g - c).abs() <= 1e-4 * c.abs(), "{model} brdf {brdf} row {i}: {g} vs {c}");
                }
            }
        }
    }
}

/// The WGSL derivatives (∂L/∂σ, ∂L/∂k, and each term's ∂/∂σ) against the f64 ones, through a
/// small test kernel over the model files.
#[test]
fn gpu_derivatives_match_cpu() {
    use tson_engine::geometry::direction;
    use tson_engine::gpu::Binding;
    use tson_engine::ObservationGeometry;
    let ctx = gpu();
    let kernel_src = r#"
@group(0) @binding(0) var<storage, read> rows: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> out: array<vec4<f32>>;
@compute @workgroup_size(64)
fn derivatives(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (2u * i + 1u >= arrayLength(&rows) || i >= arrayLength(&out)) { return; }
    let a = rows[2u * i];
    let b = rows[2u * i + 1u];
    let g = observation_geometry(a.xyz, b.xyz);
    out[i] = vec4<f32>(tson_dsigma(g, a.w, b.w, true), tson_dk(g, a.w, true),
        torrance_sparrow_dsigma(g.ts, a.w), oren_nayar_dsigma(g.on, a.w, true));
}
"#;
    let kernel = ctx
        .compute_pipeline(
            "derivatives",
            &shaders::with_model(kernel_src),
            "derivatives",
            &[Binding::Read, Binding::ReadWrite],
        )
        .unwrap();
    let mut rows = Vec::new();
    let mut cpu = Vec::new();
    for i in 0..1024 {
        let t = i as f64;
        let (ti, tr) = ((t * 0.37) % 1.45, (t * 0.53) % 1.45);
        let (pi, pr) = ((t * 1.3) % 6.2 - 3.1, (t * 0.7) % 6.2 - 3.1);
        let (sigma, k) = (0.1 + (t * 0.11) % 1.3, (t * 0.017) % 1.0);
        let (l, v) = (direction(ti, pi), direction(tr, pr));
        rows.push([l.x as f32, l.y as f32, l.z as f32, sigma as f32]);
        rows.push([v.x as f32, v.y as f32, v.z as f32, k as f32]);
        let g = ObservationGeometry::new(l, v);
        cpu.push([
            g.tson_dsigma(sigma, k, true),
            g.tson_dk(sigma, true),
            g.ts.dsigma(sigma),
            g.on.dsigma(sigma, true),
            g.tson(sigma, k, true),
        ]);
    }
    let rows_buf = ctx.buffer_with("rows", bytemuck::cast_slice(&rows), wgpu::BufferUsages::STORAGE);
    let size = (cpu.len() * 16) as u64;
    let out = ctx.storage_buffer("out", size);
    let encoder = kernel.dispatch(&ctx, &[&rows_buf, &out], ((cpu.len() as u32).div_ceil(64), 1, 1));
    let bytes = ctx.read_buffer(encoder, &out, size).unwrap();
    let gpu: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        // Relative to the derivative's own size or, where it crosses 0, to L/σ.
        let scale = c[4].abs() / 0.1;
        for q in 0..4 {
            let err = (g[q] as f64 - c[q]).abs();
            assert!(
                err <= 1e-4 * c[q].abs().max(1e-2 * scale) + 1e-30,
                "row {i} quantity {q}: GPU {} CPU {}",
                g[q],
                c[q]
            );
        }
    }
}

#[test]
fn render_relights_every_texel_as_the_f64_model_does() {
    use tson_engine::capture::near_field::NearField;
    use tson_engine::geometry::direction;
    use tson_engine::gpu::render::{render, Output, Scene};
    use tson_engine::maps::Maps;
    use tson_engine::model::ObservationGeometry;
    let ctx = gpu();
    // Grey maps with σ, k and albedo varying over 16 × 12 texels.
    let (w, h) = (16, 12);
    let n = w * h;
    let mut maps = Maps::new(w, h);
    maps.push("sigma", (0..n).map(|i| 0.05 + 0.6 * (i % w) as f32 / w as f32).collect());
    maps.push("k", (0..n).map(|i| 0.4 * (i / w) as f32 / h as f32).collect());
    maps.push("albedo", (0..n).map(|i| 0.1 + 0.5 * ((i * 7) % n) as f32 / n as f32).collect());
    maps.push("status", vec![0.0; n]);
    let texels = tson_engine::relight::texels(&maps).unwrap();
    let (l, v) = (direction(40f64.to_radians(), PI), direction(35f64.to_radians(), 0.2));
    for (light_mm, camera_mm) in [(None, None), (Some(120.0), Some(300.0))] {
        let scene = Scene {
            light: l,
            view: v,
            light_distance_mm: light_mm,
            camera_distance_mm: camera_mm,
            size_mm: (50.0, 37.5),
            grid: (w, h),
        };
        let got = render(&ctx, &texels, &scene, 1.0, Output::Linear).unwrap();
        let near = NearField { camera_mm, light_mm };
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let p = NearField::texel_position(i % w, i / w, (w, h), (50.0, 37.5));
            let (li, vi) = near.texel_pairs(&[(l, v)], p)[0];
            let g = ObservationGeometry::new(li, vi);
            let (sigma, k, albedo) = (
                maps.get("sigma").unwrap()[i] as f64,
                maps.get("k").unwrap()[i] as f64,
                maps.get("albedo").unwrap()[i] as f64,
            );
            // a·(k S + (1 − k) D) with a = albedo / (1 − k).
            let want = albedo / (1.0 - k) * (k * g.ts.value(sigma) + (1.0 - k) * g.on.value(sigma, false));
            for c in got[i] {
                worst = worst.max((c as f64 - want).abs() / want.abs().max(1e-3));
            }
        }
        assert!(worst < 1e-4, "near field {light_mm:?}/{camera_mm:?}: relative error {worst}");
    }
    // Display output: sRGB-encoded and clipped.
    let scene = Scene {
        light: l,
        view: v,
        light_distance_mm: None,
        camera_distance_mm: None,
        size_mm: (50.0, 37.5),
        grid: (w, h),
    };
    let linear = render(&ctx, &texels, &scene, 3.0, Output::Linear).unwrap();
    let shown = render(&ctx, &texels, &scene, 3.0, Output::Display).unwrap();
    for (a, b) in linear.iter().zip(&shown) {
        let want = tson_engine::capture::decode::linear_to_srgb((a[0] as f64).clamp(0.0, 1.0));
        assert!((b[0] as f64 - want).abs() < 1e-4, "{} vs {want}", b[0]);
    }
}

#[test]
fn the_peak_kernels_run_and_report_rates() {
    let ctx = gpu();
    let peak = tson_engine::gpu::peak::measure(&ctx, 1).unwrap();
    // Rates, not targets: any adapter does well over 10⁸ of each per second.
    assert!(peak.flops_per_s.is_finite() && peak.flops_per_s > 1e8, "{} flops/s", peak.flops_per_s);
    assert!(peak.exps_per_s.is_finite() && peak.exps_per_s > 1e8, "{} exps/s", peak.exps_per_s);
}

/// `tson export`'s fitted conversion, searched on the GPU in f32 and finished in f64, agrees with
/// the all-f64 CPU fit over texels across the range (σ log-uniform in [10⁻³, 1.5] rad, any
/// specular fraction and albedo, and the paper's four samples): the roughness to 10⁻³ of itself
/// where the specular weight is large enough to set it (w ≥ 10⁻³; below, the lobe hardly
/// changes the BRDF and any r fits alike), the weights to 10⁻³ (a quarter of the 8-bit
/// textures' step) and the conversion error to 10⁻⁴.
#[test]
fn the_fitted_conversion_on_the_gpu_matches_the_cpu() {
    use tson_engine::export::fitted::{fit_all, Design, Tables};
    use tson_engine::export::textures::MaterialWeights;
    let ctx = gpu();
    let mut uniform = uniform_from(5);
    let mut texels: Vec<(f64, f64, [f64; 3])> = (0..2000)
        .map(|_| {
            let sigma = (1e-3f64.ln() + uniform() * (1.5f64 / 1e-3).ln()).exp();
            let k = uniform() * uniform();
            (sigma, k, [uniform(), uniform(), uniform()].map(|a| (1.0 - k) * a))
        })
        .collect();
    for (sigma, k) in [(0.3524, 0.0268), (0.3574, 0.005), (0.1064, 0.3140), (0.3819, 0.0808)] {
        texels.push((sigma, 0.5 * k, [0.5 * (1.0 - k); 3]));
    }
    // A black texel (a failed fit) stays black.
    texels.push((0.2, 0.0, [0.0; 3]));
    let weights = MaterialWeights {
        width: texels.len(),
        height: 1,
        sigma: texels.iter().map(|t| t.0 as f32).collect(),
        specular: texels.iter().map(|t| t.1 as f32).collect(),
        albedo: texels.iter().map(|t| t.2.map(|a| a as f32)).collect(),
    };
    let tables = Tables::new(&Design::new());
    let cpu = fit_all(Backend::Cpu, &tables, &weights).unwrap();
    let gpu = fit_all(Backend::Gpu(&ctx), &tables, &weights).unwrap();
    let mut bad = Vec::new();
    let mut worst = [0.0f64; 3];
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        let r = if c.specular >= 1e-3 { (g.roughness - c.roughness).abs() / c.roughness } else { 0.0 };
        let w = (0..3).map(|ch| (g.albedo[ch] - c.albedo[ch]).abs()).fold((g.specular - c.specular).abs(), f64::max);
        let e = (g.error - c.error).abs();
        for (worst, x) in worst.iter_mut().zip([r, w, e]) {
            *worst = worst.max(x);
        }
        if r > 1e-3 || w > 1e-3 || e > 1e-4 {
            bad.push(format!(
                "texel {i} (σ {:.4}, a_s {:.4}), GPU/CPU: r {:.4}/{:.4} w {:.2e}/{:.2e} e {:.3e}/{:.3e}",
                texels[i].0, texels[i].1, g.roughness, c.roughness, g.specular, c.specular, g.error, c.error
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "{} of {} texels differ (worst r, weights, error: {worst:?}): {bad:#?}",
        bad.len(),
        gpu.len()
    );
    assert_eq!(gpu.last(), cpu.last());
    assert_eq!(gpu.last().unwrap().roughness, 1.0);
    eprintln!("worst relative r, weights, error: {worst:?}");
}

/// The EON diffuse fit of `tson export --to materialx|blender`, its albedo searched on the GPU in
/// f32 and each texel finished in f64, agrees with the all-f64 CPU fit: the same roughness node,
/// ρ to 10⁻³ and the diffuse conversion error to 10⁻⁴, over texels across the range, under
/// bounds that hold some of them (those are searched again on the CPU) and with a black texel.
#[test]
fn the_eon_fit_on_the_gpu_matches_the_cpu() {
    use tson_engine::export::eon_fit::{fit_all, EonTables};
    use tson_engine::export::fitted::Design;
    use tson_engine::export::textures::MaterialWeights;
    let ctx = gpu();
    let mut uniform = uniform_from(9);
    let mut texels: Vec<(f64, [f64; 3], f64)> = (0..2000)
        .map(|_| {
            let sigma = (1e-3f64.ln() + uniform() * (1.5f64 / 1e-3).ln()).exp();
            let albedo = [uniform(), uniform(), uniform()];
            let bound = if uniform() < 0.1 { 0.5 } else { 1.0 };
            (sigma, albedo, bound)
        })
        .collect();
    texels.push((0.2, [0.0; 3], 1.0));
    let weights = MaterialWeights {
        width: texels.len(),
        height: 1,
        sigma: texels.iter().map(|t| t.0 as f32).collect(),
        specular: vec![0.0; texels.len()],
        albedo: texels.iter().map(|t| t.1.map(|a| a as f32)).collect(),
    };
    let bounds: Vec<f64> = texels.iter().map(|t| t.2).collect();
    let tables = EonTables::new(&Design::new());
    let cpu = fit_all(Backend::Cpu, &tables, &weights, &bounds).unwrap();
    let gpu = fit_all(Backend::Gpu(&ctx), &tables, &weights, &bounds).unwrap();
    let mut bad = Vec::new();
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        let rho = (0..3).map(|ch| (g.albedo[ch] - c.albedo[ch]).abs()).fold(0.0, f64::max);
        if g.roughness != c.roughness || rho > 1e-3 || (g.error - c.error).abs() > 1e-4 {
            bad.push(format!("texel {i} {:?}: GPU {g:?}, CPU {c:?}", texels[i]));
        }
    }
    assert!(bad.is_empty(), "{} of {} texels differ: {bad:#?}", bad.len(), gpu.len());
    assert!(bounds.iter().zip(&cpu).any(|(&b, f)| b < 1.0 && f.albedo.contains(&b)), "no texel held by a bound");
    assert_eq!(gpu.last(), cpu.last());
}

/// Inside a recycling scope a buffer handed back is filled again by the next request under its
/// label that it holds (on a software adapter, where buffers are mapped in place), and reads back
/// the new contents, not the old; a request under another label, or outside any scope, gets a
/// buffer of its own size.
#[test]
fn a_buffer_handed_back_is_filled_again_with_the_new_contents() {
    let ctx = gpu();
    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
    let read = |buffer: &wgpu::Buffer, size: u64| {
        let encoder = ctx.device.create_command_encoder(&Default::default());
        ctx.read_buffer(encoder, buffer, size).unwrap()
    };
    {
        let _recycling = ctx.recycling();
        let first = ctx.buffer_filled("values", 4096, usage, |view| view.copy_from_slice(&[1u8; 4096]));
        assert_eq!(read(&first, 4096), vec![1u8; 4096]);
        drop(first);
        let other = ctx.buffer_filled("weights", 1024, usage, |view| view.copy_from_slice(&[9u8; 1024]));
        assert_eq!((other.size(), read(&other, 1024)), (1024, vec![9u8; 1024]));
        let second = ctx.buffer_filled("values", 1024, usage, |view| view.copy_from_slice(&[2u8; 1024]));
        // The first buffer, refilled: its 4096 bytes, the first 1024 of them new.
        assert_eq!(second.size(), if ctx.host_memory() { 4096 } else { 1024 });
        assert_eq!(read(&second, 1024), vec![2u8; 1024]);
        drop(second);
        // One larger than any handed back is new.
        let third = ctx.buffer_filled("values", 8192, usage, |view| view.copy_from_slice(&[3u8; 8192]));
        assert_eq!((third.size(), read(&third, 8192)), (8192, vec![3u8; 8192]));
    }
    let first = ctx.buffer_filled("values", 4096, usage, |view| view.copy_from_slice(&[4u8; 4096]));
    drop(first);
    let second = ctx.buffer_filled("values", 1024, usage, |view| view.copy_from_slice(&[5u8; 1024]));
    assert_eq!((second.size(), read(&second, 1024)), (1024, vec![5u8; 1024]));
}
