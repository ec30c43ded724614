//! The batched GPU fits against the f64 CPU fits: generated kernels validate, noise-free data are
//! recovered, the real CUReT samples reach the CPU's cost, and the hard cases keep their status.

use rand::{Rng, SeedableRng};
use tson_engine::curet;
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Refine, Solver, Status};
use tson_engine::gpu::fit::{observation_major, Batch, Order};
use tson_engine::gpu::{fit as gpu_fit, GpuContext};

fn gpu() -> GpuContext {
    GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

fn curet_data() -> curet::Curet {
    curet::bundled()
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

#[test]
fn generated_kernels_for_the_curet_design_validate() {
    let c = curet_data();
    let small = Design::new(&c.pairs[..40], Form::ScaledBrdf, false);
    let large = Design::new(&[c.pairs.clone(), c.pairs.clone()].concat(), Form::Scaled, true);
    for design in [&small, &large] {
        for model in [
            ModelChoice::Auto,
            ModelChoice::Fixed(FitModel::Tson),
            ModelChoice::Fixed(FitModel::OrenNayar),
            ModelChoice::Fixed(FitModel::Lambert),
        ] {
            for solver in [Solver::Separable, Solver::Plain] {
                for refine in [Refine::AllStarts, Refine::BestStart] {
                    for (weights, per_fit) in [(false, false), (true, false), (true, true)] {
                        let config = FitConfig { model, solver, refine, ..Default::default() };
                        let source = gpu_fit::kernel_source(design, &gpu_fit::gpu_config(&config), weights, per_fit);
                        let module = naga::front::wgsl::parse_str(&source)
                            .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
                        naga::valid::Validator::new(
                            naga::valid::ValidationFlags::all(),
                            naga::valid::Capabilities::empty(),
                        )
                        .validate(&module)
                        .unwrap_or_else(|e| panic!("{model:?} {solver:?}: {e:?}"));
                    }
                }
            }
        }
    }
}

#[test]
fn recovers_noise_free_parameters_at_the_curet_geometries() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let mut truth = Vec::new();
    let mut values = Vec::new();
    for _ in 0..400 {
        let (sigma, k, scale) =
            (rng.random_range(0.05..1.3), rng.random_range(0.02..0.95), 10f64.powf(rng.random_range(-1.0..1.0)));
        truth.push((sigma, k, scale));
        values.extend((0..design.len()).map(|j| design.predict(j, FitModel::Tson, sigma, k, scale) as f32));
    }
    let by_observation = observation_major(&values, design.len());
    for solver in [Solver::Separable, Solver::Plain] {
        for refine in [Refine::BestStart, Refine::AllStarts] {
            let config = FitConfig { solver, refine, ..Default::default() };
            let batch = Batch { n_fits: truth.len(), values: &by_observation, weights: None };
            let results = gpu_fit::fit_batch(&ctx, &design, batch, &config).unwrap();
            let mut worst = [0f64; 3];
            for (r, &(sigma, k, scale)) in results.iter().zip(&truth) {
                let err = [(r.sigma - sigma).abs() / sigma, (r.k - k).abs() / k, (r.scale - scale).abs() / scale];
                for i in 0..3 {
                    worst[i] = worst[i].max(err[i]);
                }
                assert!(err.iter().all(|&e| e <= 1e-4), "{solver:?} {refine:?}: truth {sigma} {k} {scale}, got {r:?}");
            }
            eprintln!(
                "GPU {solver:?} {refine:?}: worst relative errors σ {:.1e} k {:.1e} a {:.1e}",
                worst[0], worst[1], worst[2]
            );
        }
    }
}

/// The shared design's kernel folds the σ starts' S and D into literals (a start scan without
/// exp); per-fit designs run the loop passes at run time. Given the same directions both scans
/// choose the same start (refining the best start only, one LM step from it lands on the same
/// point; a scan with S at the wrong σ, or D without its interreflection term, fails here), and the
/// fits agree, with and without weights, for fixed and auto models.
#[test]
fn the_literal_start_scan_makes_the_loop_passes_choices_on_curet() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs[..80], Form::ScaledBrdf, false);
    let m = design.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut values = Vec::new();
    let mut weights = Vec::new();
    for _ in 0..64 {
        let (sigma, k, scale) = (rng.random_range(0.05..1.0), rng.random_range(0.0..0.9), rng.random_range(0.3..3.0));
        values.extend((0..m).map(|j| {
            (design.predict(j, FitModel::Tson, sigma, k, scale) * (1.0 + 0.02 * rng.random_range(-1.0..1.0))) as f32
        }));
        weights.extend((0..m).map(|j| if j % 7 == 3 { 0.0 } else { rng.random_range(0.5f32..2.0) }));
    }
    let values = observation_major(&values, m);
    let weights = observation_major(&weights, m);
    // The same directions with Oren–Nayar's interreflection term, a third term of D.
    let with_ir = Design::new(&c.pairs[..80], Form::ScaledBrdf, true);
    // Within `within` standard errors: f32 sums against f64 literals give the LM start linear
    // parameters a rounding apart, which an ill-conditioned 2×2 solve (k near 1) amplifies for the
    // first step; converged fits differ only where f32 stops each LM run along a flat valley
    // (seen: 0.15 standard errors, costs 3e-4 apart, the literal scan's the lower).
    let close = |x: f64, y: f64, se: Option<f64>, within: f64| {
        (x - y).abs() <= (within * se.unwrap_or(0.0)).max(1e-5 * y.abs().max(1e-3))
    };
    let same_point = |a: &fit::FitResult, b: &fit::FitResult, within: f64| {
        a.model == b.model
            && close(a.sigma, b.sigma, b.stderr.sigma, within)
            && close(a.k, b.k, b.stderr.k, within)
            && close(a.scale, b.scale, b.stderr.scale, within)
    };
    let both = |design: &Design, config: &FitConfig, w: Option<&[f32]>| {
        let batch = Batch { n_fits: 64, values: &values, weights: w };
        let literal = gpu_fit::fit_batch(&ctx, design, batch, config).unwrap();
        let same = |_: usize| design.clone();
        let looped = gpu_fit::fit_batch_with(&ctx, design, batch, Some(&same), config).unwrap();
        literal.into_iter().zip(looped).enumerate()
    };
    // (Oren–Nayar's scan is the auto model's first.)
    let tson = ModelChoice::Fixed(FitModel::Tson);
    let w = Some(weights.as_slice());
    for (d, model, w) in [
        (&design, tson, None),
        (&design, tson, w),
        (&design, ModelChoice::Auto, w),
        (&with_ir, tson, None),
        (&with_ir, tson, w),
    ] {
        let config = FitConfig { model, max_iterations: 1, refine: Refine::BestStart, ..Default::default() };
        for (i, (a, b)) in both(d, &config, w) {
            assert!(
                same_point(&a, &b, 1.0),
                "{model:?} weights {} interreflection {}: one step from the start of fit {i}: {a:?} vs {b:?}",
                w.is_some(),
                d.interreflection
            );
        }
    }
    for (i, (a, b)) in both(&design, &FitConfig::default(), w) {
        assert!(
            a.status == b.status && same_point(&a, &b, 0.25) && (a.cost - b.cost).abs() <= 1e-3 * b.cost + 1e-9,
            "fit {i}: {a:?} vs {b:?}"
        );
    }
}

#[test]
fn reaches_the_cpu_cost_on_every_curet_sample() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    let values: Vec<f32> = c.samples.iter().flat_map(|(_, y)| f32s(y)).collect();
    for solver in [Solver::Separable, Solver::Plain] {
        let config = FitConfig { solver, ..Default::default() };
        let by_observation = observation_major(&values, design.len());
        let batch = Batch { n_fits: c.samples.len(), values: &by_observation, weights: None };
        let gpu_results = gpu_fit::fit_batch(&ctx, &design, batch, &config).unwrap();
        for ((id, y), g) in c.samples.iter().zip(&gpu_results) {
            let cpu = fit::fit(&design, Data { values: y, weights: None }, &config);
            // The GPU's parameters, costed in f64 on the data it was given.
            let y32: Vec<f64> = f32s(y).iter().map(|&v| v as f64).collect();
            let gpu_cost = fit::stats::jacobian_stats(
                &design,
                Data { values: &y32, weights: None },
                g.model,
                g.sigma,
                g.k,
                g.scale,
            )
            .cost;
            assert!(
                gpu_cost <= cpu.cost * (1.0 + 1e-3) + 1e-9,
                "{solver:?} sample {id}: GPU {gpu_cost} ({g:?}) vs CPU {} ({cpu:?})",
                cpu.cost
            );
            assert!((g.cost - gpu_cost).abs() <= 1e-3 * gpu_cost + 1e-9, "reported cost {} vs {gpu_cost}", g.cost);
        }
    }
}

fn pairs_deg(list: &[(f64, f64, f64, f64)]) -> Vec<(glam::DVec3, glam::DVec3)> {
    use tson_engine::geometry::direction;
    list.iter()
        .map(|&(ti, pi, tr, pr)| {
            (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians()))
        })
        .collect()
}

fn assert_finite(r: &fit::FitResult) {
    for v in [r.sigma, r.k, r.scale, r.cost, r.rms, r.bic] {
        assert!(v.is_finite(), "non-finite output in {r:?}");
    }
    for v in [r.stderr.sigma, r.stderr.k, r.stderr.scale].into_iter().flatten() {
        assert!(v.is_finite(), "non-finite standard error in {r:?}");
    }
}

/// Fits fit-major rows on the GPU and the CPU; both must be finite and share their status.
fn both(
    ctx: &GpuContext,
    design: &Design,
    rows: &[Vec<f64>],
    weights: Option<&[Vec<f64>]>,
    config: &FitConfig,
) -> Vec<(fit::FitResult, fit::FitResult)> {
    let m = design.len();
    let values: Vec<f32> = rows.iter().flat_map(|r| f32s(r)).collect();
    let w: Option<Vec<f32>> = weights.map(|w| w.iter().flat_map(|r| f32s(r)).collect());
    let by_obs = observation_major(&values, m);
    let w_obs = w.as_ref().map(|w| observation_major(w, m));
    let batch = Batch { n_fits: rows.len(), values: &by_obs, weights: w_obs.as_deref() };
    let gpu = gpu_fit::fit_batch(ctx, design, batch, config).unwrap();
    rows.iter()
        .enumerate()
        .zip(gpu)
        .map(|((i, y), g)| {
            let cpu = fit::fit(design, Data { values: y, weights: weights.map(|w| w[i].as_slice()) }, config);
            assert_finite(&g);
            assert_finite(&cpu);
            assert_eq!(g.status, cpu.status, "row {i}: GPU {g:?} vs CPU {cpu:?}");
            (g, cpu)
        })
        .collect()
}

#[test]
fn hard_cases_at_the_curet_geometries_on_the_gpu_match_the_cpu() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    let m = design.len();
    let synth =
        |s: f64, k: f64, a: f64| -> Vec<f64> { (0..m).map(|j| design.predict(j, FitModel::Tson, s, k, a)).collect() };
    let config = FitConfig::default();
    let truth = synth(0.3, 0.2, 1.0);
    let mut rows = vec![synth(0.4, 0.0, 1.0), synth(0.4, 1.0, 1.0), vec![0.0; m], truth.clone()];
    let mut weights = vec![vec![1.0; m]; 4];
    for bad in [f64::NAN, f64::INFINITY] {
        let mut y = truth.clone();
        y[7] = bad;
        rows.push(y);
        weights.push(vec![1.0; m]);
    }
    let mut w = vec![1.0; m];
    w[3] = -1.0;
    rows.push(truth.clone());
    weights.push(w);
    // Masked garbage (weight 0) does not bend the fit.
    let mut y = truth.clone();
    let mut w = vec![1.0; m];
    for j in (0..m).step_by(5) {
        y[j] = if j % 2 == 0 { f64::NAN } else { 1e30 };
        w[j] = 0.0;
    }
    rows.push(y);
    weights.push(w);
    rows.push(truth.clone());
    weights.push(vec![0.0; m]);
    let results = both(&ctx, &design, &rows, Some(&weights), &config);
    let expect = [
        Status::Converged,
        Status::Converged,
        Status::Singular,
        Status::Converged,
        Status::InvalidInput,
        Status::InvalidInput,
        Status::InvalidInput,
        Status::Converged,
        Status::InvalidInput,
    ];
    for (i, ((g, _), want)) in results.iter().zip(expect).enumerate() {
        assert_eq!(g.status, want, "case {i}: {g:?}");
    }
    assert!(results[0].0.at_bound.contains(&"k") && results[0].0.k < 1e-6, "{:?}", results[0].0);
    assert!(results[1].0.at_bound.contains(&"k") && results[1].0.k > 1.0 - 1e-6, "{:?}", results[1].0);
    assert!(results[2].0.at_bound.contains(&"scale"));
    assert!((results[7].0.sigma - 0.3).abs() < 1e-4 && (results[7].0.k - 0.2).abs() < 1e-4, "{:?}", results[7].0);

    // One observation; duplicated directions; grazing only; a mirror-sharp lobe.
    let one = Design::new(&pairs_deg(&[(30.0, 0.0, 30.0, 180.0)]), Form::Scaled, false);
    assert_eq!(both(&ctx, &one, &[vec![0.2]], None, &config)[0].0.status, Status::InvalidInput);
    let dup = Design::new(&pairs_deg(&[(40.0, 180.0, 40.0, 0.0); 20]), Form::Scaled, false);
    assert_eq!(both(&ctx, &dup, &[vec![0.5; 20]], None, &config)[0].0.status, Status::Singular);
    let grazing: Vec<_> =
        (0..40).map(|i| (85.0 + 0.12 * i as f64, 180.0, 89.9 - 0.1 * i as f64, (i * 37 % 360) as f64)).collect();
    let gd = Design::new(&pairs_deg(&grazing), Form::Scaled, false);
    let y: Vec<f64> = (0..gd.len()).map(|j| gd.predict(j, FitModel::Tson, 0.3, 0.2, 1.0)).collect();
    both(&ctx, &gd, &[y], None, &config);
    let sharp: Vec<_> = (0..30)
        .map(|i| (30.0, 180.0, 29.0 + 0.07 * i as f64, 0.0))
        .chain((0..20).map(|i| (30.0, 180.0, 4.0 * i as f64, 90.0)))
        .collect();
    let sd = Design::new(&pairs_deg(&sharp), Form::Scaled, false);
    let y: Vec<f64> = (0..sd.len()).map(|j| sd.predict(j, FitModel::Tson, 0.005, 0.5, 1.0)).collect();
    let sharp_config = FitConfig { sigma_starts: vec![0.002, 0.01, 0.05, 0.2], ..Default::default() };
    let (g, _) = both(&ctx, &sd, &[y], None, &sharp_config).remove(0);
    assert!((g.sigma - 0.005).abs() < 1e-6, "{g:?}");
}

#[test]
fn auto_on_the_gpu_makes_the_cpus_choices_on_curet() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    let config = FitConfig { model: ModelChoice::Auto, ..Default::default() };
    let mut rows: Vec<Vec<f64>> = c.samples.iter().map(|(_, y)| y.clone()).collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    for model in [FitModel::Lambert, FitModel::OrenNayar, FitModel::Tson] {
        for _ in 0..5 {
            let y: Vec<f64> = (0..design.len())
                .map(|j| design.predict(j, model, 0.25, 0.4, 0.5) * (1.0 + rng.random_range(-0.01..0.01)))
                .collect();
            rows.push(y);
        }
    }
    let results = both(&ctx, &design, &rows, None, &config);
    let mut agree = 0;
    for (g, cpu) in &results {
        // Where BIC nearly ties the two backends may differ; require agreement on the clear cases.
        if g.model == cpu.model {
            agree += 1;
        } else {
            assert!((g.bic - cpu.bic).abs() <= 1e-3 * cpu.bic.abs().max(1.0) + 2.0, "GPU {g:?} vs CPU {cpu:?}");
        }
    }
    assert!(agree >= results.len() - 3, "only {agree} of {} choices agree", results.len());
    let n = rows.len();
    assert_eq!(results[n - 15].0.model, FitModel::Lambert);
    assert_eq!(results[n - 10].0.model, FitModel::OrenNayar);
    assert_eq!(results[n - 5].0.model, FitModel::Tson);
}

#[test]
fn colour_fits_on_the_gpu_match_the_cpu() {
    use tson_engine::fit::rgb::fit_rgb;
    use tson_engine::gpu::fit::colour::{self as fit_rgb, fit_rgb_batch, RgbBatch};
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    for model in [ModelChoice::Auto, ModelChoice::Fixed(FitModel::Tson), ModelChoice::Fixed(FitModel::Lambert)] {
        for (weights, per_fit) in [(false, false), (true, false), (true, true)] {
            let config = FitConfig { model, ..Default::default() };
            let source = fit_rgb::kernel_source(&design, &gpu_fit::gpu_config(&config), weights, per_fit);
            let module =
                naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
                .validate(&module)
                .unwrap_or_else(|e| panic!("{model:?}: {e:?}"));
        }
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(13);
    let n = 300;
    let mut truth = Vec::new();
    // Channel-major blocks, each observation-major: (c·m + j)·n + i.
    let mut values = vec![0f32; 3 * m * n];
    let mut weights = vec![1f32; 3 * m * n];
    for i in 0..n {
        let (sigma, specular) = (rng.random_range(0.08..1.0), rng.random_range(0.02..0.4));
        let albedo = [rng.random_range(0.1..1.0), rng.random_range(0.1..1.0), rng.random_range(0.1..1.0)];
        for (c, &a) in albedo.iter().enumerate() {
            for j in 0..m {
                let v = design.predict(j, FitModel::Tson, sigma, specular / (specular + a), specular + a);
                values[(c * m + j) * n + i] = v as f32;
            }
        }
        // Every third texel has red masked at every fifth capture, with garbage under the mask.
        if i % 3 == 0 {
            for j in (0..m).step_by(5) {
                weights[j * n + i] = 0.0;
                values[j * n + i] = f32::NAN;
            }
        }
        truth.push((sigma, specular, albedo));
    }
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let batch = RgbBatch { n_fits: n, values: &values, weights: Some(&weights) };
    let gpu_results = fit_rgb_batch(&ctx, &design, batch, &config).unwrap();
    for (i, (g, &(sigma, specular, albedo))) in gpu_results.iter().zip(&truth).enumerate() {
        assert_eq!(g.status, Status::Converged, "texel {i}: {g:?}");
        assert!((g.sigma - sigma).abs() <= 1e-4 * sigma, "texel {i}: σ {} vs {sigma} ({g:?})", g.sigma);
        assert!((g.specular - specular).abs() <= 1e-4 * specular.max(0.05), "texel {i}: {g:?}");
        for c in 0..3 {
            assert!((g.albedo[c] - albedo[c]).abs() <= 1e-4 * albedo[c], "texel {i} channel {c}: {g:?}");
        }
        // The CPU on the same texel.
        let channel = |c: usize| -> (Vec<f64>, Vec<f64>) {
            (
                (0..m).map(|j| values[(c * m + j) * n + i] as f64).collect(),
                (0..m).map(|j| weights[(c * m + j) * n + i] as f64).collect(),
            )
        };
        let (y, w): (Vec<_>, Vec<_>) = (0..3).map(channel).unzip();
        let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: Some(&w[c]) });
        let cpu = fit_rgb(&design, &data, &config);
        assert_eq!((cpu.n_valid, cpu.n_valid_captures), (g.n_valid, g.n_valid_captures));
        assert!((cpu.sigma - g.sigma).abs() <= 1e-4 * cpu.sigma, "texel {i}: CPU {cpu:?} GPU {g:?}");
    }
}

#[test]
fn extended_hard_cases_give_no_non_finite_output_on_either_backend() {
    use tson_engine::fit::hard_cases::{all_finite, hard_cases};
    let ctx = gpu();
    let config = FitConfig::default();
    for case in hard_cases() {
        let cpu = tson_engine::fit::fit(
            &case.design,
            Data { values: &case.values, weights: case.weights.as_deref() },
            &config,
        );
        let values32: Vec<f32> = case.values.iter().map(|&v| v as f32).collect();
        let weights32: Option<Vec<f32>> = case.weights.as_ref().map(|w| w.iter().map(|&v| v as f32).collect());
        let gpu = gpu_fit::fit_batch(
            &ctx,
            &case.design,
            Batch { n_fits: 1, values: &values32, weights: weights32.as_deref() },
            &config,
        )
        .unwrap()
        .remove(0);
        eprintln!(
            "{:<32} cpu {:?} σ {:.3e} k {:.3} a {:.3e} | gpu {:?} σ {:.3e} k {:.3} a {:.3e}",
            case.name, cpu.status, cpu.sigma, cpu.k, cpu.scale, gpu.status, gpu.sigma, gpu.k, gpu.scale
        );
        assert!(all_finite(&cpu), "{}: cpu {cpu:?}", case.name);
        assert!(all_finite(&gpu), "{}: gpu {gpu:?}", case.name);
        assert_eq!(cpu.status, gpu.status, "{}", case.name);
        if case.name.starts_with("values of")
            || case.name.starts_with("NaN and Inf")
            || case.name.starts_with("directions at")
        {
            // Recovered whatever the magnitude, as for unit data.
            for r in [&cpu, &gpu] {
                assert!((r.sigma - 0.3).abs() < 2e-3 && (r.k - 0.2).abs() < 2e-3, "{}: {r:?}", case.name);
            }
        }
    }
}

/// Designs longer than `UNROLL_MAX` run their passes, and the copy of each fit's values from its
/// quads, as loops: single-channel and colour fits still recover their truth, with weights and
/// garbage under a zero weight.
#[test]
fn long_curet_designs_run_as_loops_on_the_gpu() {
    use tson_engine::gpu::fit::colour::{fit_rgb_batch, RgbBatch};
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&[c.pairs.clone(), c.pairs.clone()].concat(), Form::Scaled, false);
    let m = design.len();
    assert!(m > gpu_fit::UNROLL_MAX);
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let n = 24;
    let truth: Vec<(f64, f64, f64)> = (0..n)
        .map(|_| (rng.random_range(0.08..1.0), rng.random_range(0.05..0.9), rng.random_range(0.3..3.0)))
        .collect();
    // Observation-major, every fifth observation of every other fit masked over garbage.
    let mut values = vec![0f32; m * n];
    let mut weights = vec![1f32; m * n];
    for (i, &(sigma, k, a)) in truth.iter().enumerate() {
        for j in 0..m {
            values[j * n + i] = design.predict(j, FitModel::Tson, sigma, k, a) as f32;
            if i % 2 == 1 && j % 5 == 2 {
                (values[j * n + i], weights[j * n + i]) = (f32::NAN, 0.0);
            }
        }
    }
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let fits =
        gpu_fit::fit_batch(&ctx, &design, Batch { n_fits: n, values: &values, weights: Some(&weights) }, &config)
            .unwrap();
    for (i, (r, &(sigma, k, a))) in fits.iter().zip(&truth).enumerate() {
        assert_eq!(r.status, Status::Converged, "fit {i}: {r:?}");
        assert!(
            (r.sigma - sigma).abs() <= 1e-4 * sigma && (r.k - k).abs() <= 1e-4 && (r.scale - a).abs() <= 1e-4 * a,
            "fit {i}: truth {sigma} {k} {a}, {r:?}"
        );
    }
    // Colour: channel c of observation j at row c·m + j, each channel its own albedo.
    let mut rgb = vec![0f32; 3 * m * n];
    let albedo = |i: usize, c: usize| 0.2 + 0.25 * ((i + c) % 3) as f64;
    for (i, &(sigma, _, _)) in truth.iter().enumerate() {
        for c in 0..3 {
            for j in 0..m {
                rgb[(c * m + j) * n + i] =
                    design.predict(j, FitModel::Tson, sigma, 0.1 / (0.1 + albedo(i, c)), 0.1 + albedo(i, c)) as f32;
            }
        }
    }
    let colour = fit_rgb_batch(&ctx, &design, RgbBatch { n_fits: n, values: &rgb, weights: None }, &config).unwrap();
    for (i, (g, &(sigma, _, _))) in colour.iter().zip(&truth).enumerate() {
        assert_eq!(g.status, Status::Converged, "texel {i}: {g:?}");
        assert!((g.sigma - sigma).abs() <= 1e-4 * sigma, "texel {i}: σ {} vs {sigma} ({g:?})", g.sigma);
        for c in 0..3 {
            assert!((g.albedo[c] - albedo(i, c)).abs() <= 1e-4 * albedo(i, c), "texel {i} channel {c}: {g:?}");
        }
    }
}

/// Values with +∞, −∞ and NaN at masked observations fitted by the masked entry points give what
/// the weighted ones give for the same data with those observations' weights 0: the texels
/// without a masked value run in the kernel without weights, the others in the one with.
#[test]
fn masked_values_fit_as_zero_weights_do() {
    use tson_engine::gpu::fit::colour::{fit_rgb_batch, fit_rgb_batch_masked, RgbBatch};
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let n = 2000;
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    for channels in [1usize, 3] {
        let mut values = vec![0f32; channels * m * n];
        for i in 0..n {
            // σ and the specular weight shared by the channels, the albedo each channel's own.
            let (sigma, specular) = (rng.random_range(0.1..0.9), rng.random_range(0.02..0.4));
            for c in 0..channels {
                let albedo = rng.random_range(0.2..1.0);
                let (k, scale) = (specular / (specular + albedo), specular + albedo);
                for j in 0..m {
                    let noise = 1.0 + 0.01 * rng.random_range(-1.0..1.0);
                    values[(c * m + j) * n + i] = (design.predict(j, FitModel::Tson, sigma, k, scale) * noise) as f32;
                }
            }
            // Two texels in five have one to three captures masked, as saturation, black or a
            // missing pixel would.
            if i % 5 < 2 {
                for (t, mask) in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN].iter().enumerate().take(1 + i % 3) {
                    let j = (i * 7 + t * 23) % m;
                    values[((i % channels) * m + j) * n + i] = *mask;
                }
            }
        }
        let weights: Vec<f32> = values.iter().map(|v| if v.is_finite() { 1.0 } else { 0.0 }).collect();
        let zeroed: Vec<f32> = values.iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect();
        // Texels without a masked value run in another kernel (literal sums, no weights), those
        // with one in the kernel that reads the masks from the values: the same fit in f32
        // arithmetic as with 0/1 weights given, which the shader compiler may order otherwise,
        // stopped by the same tolerances (`gpu_config`), so σ and k along a flat valley of the
        // cost may stop a few 1e-5 away.
        let mut over = 0;
        let mut compare = |i: usize, masked: (f64, f64, usize), weighted: (f64, f64, usize)| {
            assert_eq!(masked.2, weighted.2, "{channels} channels, texel {i}: n_valid");
            let (d_sigma, d_k) = ((masked.0 - weighted.0).abs(), (masked.1 - weighted.1).abs());
            assert!(d_sigma <= 1e-4 && d_k <= 1e-4, "{channels} channels, texel {i}: {masked:?} {weighted:?}");
            over += usize::from(d_sigma.max(d_k) > 1e-5);
        };
        // The same batch fit-major (as a C-ordered NumPy array lies), read where it lies.
        let rows = channels * m;
        let mut fit_major = vec![0f32; values.len()];
        for i in 0..n {
            for c in 0..channels {
                for j in 0..m {
                    fit_major[i * rows + j * channels + c] = values[(c * m + j) * n + i];
                }
            }
        }
        let in_place = Order::FitMajor { rows, channels };
        if channels == 1 {
            let masked =
                gpu_fit::fit_batch_masked(&ctx, &design, n, &values, Order::ObservationMajor, None, &config, &|r| r)
                    .unwrap();
            let read_in_place =
                gpu_fit::fit_batch_masked(&ctx, &design, n, &fit_major, in_place, None, &config, &|r| r).unwrap();
            assert_eq!(read_in_place, masked, "fit-major, read in place");
            let batch = Batch { n_fits: n, values: &zeroed, weights: Some(&weights) };
            let weighted = gpu_fit::fit_batch(&ctx, &design, batch, &config).unwrap();
            for (i, (a, b)) in masked.iter().zip(&weighted).enumerate() {
                assert_eq!(a.status, Status::Converged, "texel {i}: {a:?}");
                compare(i, (a.sigma, a.k, a.n_valid), (b.sigma, b.k, b.n_valid));
            }
            assert_eq!(masked.iter().filter(|r| r.n_valid < m).count(), 2 * n / 5);
        } else {
            let masked =
                fit_rgb_batch_masked(&ctx, &design, n, &values, Order::ObservationMajor, None, &config, &|r| r)
                    .unwrap();
            let read_in_place =
                fit_rgb_batch_masked(&ctx, &design, n, &fit_major, in_place, None, &config, &|r| r).unwrap();
            assert_eq!(read_in_place, masked, "fit-major, read in place");
            let batch = RgbBatch { n_fits: n, values: &zeroed, weights: Some(&weights) };
            let weighted = fit_rgb_batch(&ctx, &design, batch, &config).unwrap();
            for (i, (a, b)) in masked.iter().zip(&weighted).enumerate() {
                assert_eq!(a.status, Status::Converged, "texel {i}: {a:?}");
                compare(i, (a.sigma, a.specular, a.n_valid), (b.sigma, b.specular, b.n_valid));
                assert_eq!(a.n_valid_captures, b.n_valid_captures, "texel {i}: captures with every channel");
            }
            assert_eq!(masked.iter().filter(|r| r.n_valid_captures < m).count(), 2 * n / 5);
        }
        assert!(over <= n / 100, "{channels} channels: {over} of {n} texels with |Δσ| or |Δk| > 1e-5");
    }
}

#[test]
fn the_colour_k_stderr_on_the_gpu_matches_the_cpu() {
    use tson_engine::fit::rgb::fit_rgb;
    use tson_engine::gpu::fit::colour::{fit_rgb_batch, RgbBatch};
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(81);
    let n = 200;
    let mut values = vec![0f32; 3 * m * n];
    for i in 0..n {
        let (sigma, specular) = (rng.random_range(0.1..0.6), rng.random_range(0.03..0.3));
        for c in 0..3 {
            let a: f64 = rng.random_range(0.1..0.8);
            for j in 0..m {
                let v = design.predict(j, FitModel::Tson, sigma, specular / (specular + a), specular + a);
                values[(c * m + j) * n + i] = (v * (1.0 + 0.01 * rng.random_range(-1.0..1.0))) as f32;
            }
        }
    }
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let batch = RgbBatch { n_fits: n, values: &values, weights: None };
    let gpu_results = fit_rgb_batch(&ctx, &design, batch, &config).unwrap();
    let mut ratios = Vec::new();
    for (i, g) in gpu_results.iter().enumerate() {
        let y: Vec<Vec<f64>> = (0..3).map(|c| (0..m).map(|j| values[(c * m + j) * n + i] as f64).collect()).collect();
        let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: None });
        let cpu = fit_rgb(&design, &data, &config);
        let (Some(a), Some(b)) = (cpu.stderr.k, g.stderr.k) else {
            panic!("texel {i}: k_stderr undefined: CPU {cpu:?} GPU {g:?}");
        };
        ratios.push(b / a);
    }
    ratios.sort_by(f64::total_cmp);
    let (median, worst) = (ratios[n / 2], ratios.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max));
    eprintln!("GPU/CPU k_stderr: median ratio {median:.4}, worst deviation {worst:.3}");
    assert!((median - 1.0).abs() < 0.01 && worst < 0.02, "median {median}, worst {worst}");
}

#[test]
fn fit_major_values_without_masks_fit_as_observation_major_ones() {
    // A C-ordered (n, m) array is copied to the device a quad of each fit's row at a time; more
    // fits than one upload piece, 69 observations (the last quad partly padding), and one batch
    // with a fit far from unit magnitude (checked and scaled on the general path).
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let n = 2500;
    let fit_major = noisy_texels(&design, n, 23);
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let in_place = Order::FitMajor { rows: m, channels: 1 };
    for far in [false, true] {
        let mut values = fit_major.clone();
        if far {
            values[1234 * m..1235 * m].iter_mut().for_each(|v| *v *= 1e7);
        }
        let by_observation = observation_major(&values, m);
        let expected = gpu_fit::fit_batch_masked(
            &ctx,
            &design,
            n,
            &by_observation,
            Order::ObservationMajor,
            None,
            &config,
            &|r| r,
        )
        .unwrap();
        let read_in_place =
            gpu_fit::fit_batch_masked(&ctx, &design, n, &values, in_place, None, &config, &|r| r).unwrap();
        assert_eq!(read_in_place, expected, "far from unit magnitude: {far}");
        assert!(expected.iter().all(|r| r.status == Status::Converged && r.n_valid == m));
    }
}

#[test]
fn masked_values_far_from_unit_magnitude_fall_back_to_weights() {
    // Masks ride in the values only where the upload leaves them unscaled; a tile with a fit far
    // from unit magnitude is uploaded with its 0/1 weights instead, and fits as they do.
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let n = 300;
    let mut fit_major = noisy_texels(&design, n, 29);
    fit_major[7 * m..8 * m].iter_mut().for_each(|v| *v *= 1e7);
    let mut values = observation_major(&fit_major, m);
    for i in 0..n {
        values[((i * 11) % m) * n + i] = f32::INFINITY;
    }
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let masked =
        gpu_fit::fit_batch_masked(&ctx, &design, n, &values, Order::ObservationMajor, None, &config, &|r| r).unwrap();
    let weights: Vec<f32> = values.iter().map(|v| f32::from(u8::from(v.is_finite()))).collect();
    let zeroed: Vec<f32> = values.iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect();
    let weighted =
        gpu_fit::fit_batch(&ctx, &design, Batch { n_fits: n, values: &zeroed, weights: Some(&weights) }, &config)
            .unwrap();
    assert_eq!(masked, weighted, "the same kernel and upload");
    assert!(masked.iter().all(|r| r.status == Status::Converged && r.n_valid == m - 1));
    assert!(masked[7].scale > 1e6, "{:?}", masked[7]);
    // The colour kernel, which fits values as they are (unscaled), falls back likewise: three
    // channels of the same values, each observation-major block.
    use tson_engine::gpu::fit::colour::{fit_rgb_batch, fit_rgb_batch_masked, RgbBatch};
    let (values, weights, zeroed) = (values.repeat(3), weights.repeat(3), zeroed.repeat(3));
    let masked =
        fit_rgb_batch_masked(&ctx, &design, n, &values, Order::ObservationMajor, None, &config, &|r| r).unwrap();
    let weighted =
        fit_rgb_batch(&ctx, &design, RgbBatch { n_fits: n, values: &zeroed, weights: Some(&weights) }, &config)
            .unwrap();
    assert_eq!(masked, weighted, "colour: the same kernel and upload");
    assert!(masked.iter().all(|r| r.n_valid == 3 * (m - 1) && r.n_valid_captures == m - 1));
}

/// `n` texels of TSON with random parameters and 1 % noise at `design`'s observations, fit-major.
fn noisy_texels(design: &Design, n: usize, seed: u64) -> Vec<f32> {
    let m = design.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut values = vec![0f32; n * m];
    for i in 0..n {
        let (sigma, k, scale) = (rng.random_range(0.1..0.9), rng.random_range(0.02..0.4), rng.random_range(0.2..1.0));
        for j in 0..m {
            let noise = 1.0 + 0.01 * rng.random_range(-1.0..1.0);
            values[i * m + j] = (design.predict(j, FitModel::Tson, sigma, k, scale) * noise) as f32;
        }
    }
    values
}

/// `prepare` compiles a capture set's kernels and runs each once on one fit (a driver may compile
/// the machine code only at the first dispatch), an error where a kernel stops short of fitting
/// it: it succeeds for every kind of set, grey and colour, shared or per-fit geometry, with masks
/// or with weights, and the fits after it are those of a context that prepared nothing.
#[test]
fn kernels_prepared_for_a_capture_set_run_and_fit_as_unprepared_ones() {
    use tson_engine::gpu::fit::colour::{fit_rgb_batch_masked, prepare_rgb};
    // A short design: twelve kernels compile here.
    let design = Design::new(&tson_engine::plan::paper69()[..16], Form::Scaled, false);
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    let prepared = gpu();
    for per_fit in [false, true] {
        for has_weights in [false, true] {
            gpu_fit::prepare(&prepared, &design, &config, per_fit, has_weights).unwrap();
            prepare_rgb(&prepared, &design, &config, per_fit, has_weights).unwrap();
        }
    }
    let (n, m) = (300, design.len());
    let mut values = observation_major(&noisy_texels(&design, n, 41), m);
    for i in (0..n).step_by(3) {
        values[(i % m) * n + i] = f32::INFINITY;
    }
    // Three channels, each the grey values (observation-major, channel by channel).
    let rgb: Vec<f32> = values.iter().chain(&values).chain(&values).copied().collect();
    let fresh = gpu();
    let grey = |ctx: &GpuContext| {
        gpu_fit::fit_batch_masked(ctx, &design, n, &values, Order::ObservationMajor, None, &config, &|r| r).unwrap()
    };
    let colour = |ctx: &GpuContext| {
        fit_rgb_batch_masked(ctx, &design, n, &rgb, Order::ObservationMajor, None, &config, &|r| r).unwrap()
    };
    let (after, without) = (grey(&prepared), grey(&fresh));
    assert_eq!(after.iter().filter(|r| r.n_valid < m).count(), n.div_ceil(3));
    assert_eq!(after, without);
    assert_eq!(colour(&prepared), colour(&fresh));
}

#[test]
fn the_kernel_timing_runs_batches_with_weights() {
    // Each fit reports the normal-equation passes it ran: with its weights bound, every one of a
    // weighted batch runs (an unbound weights' buffer would make every invocation stop early).
    let ctx = gpu();
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let n = 200;
    let values = observation_major(&noisy_texels(&design, n, 31), design.len());
    let weights = vec![1f32; values.len()];
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    for weights in [None, Some(weights.as_slice())] {
        let batch = Batch { n_fits: n, values: &values, weights };
        let timing = gpu_fit::time_kernel(&ctx, &design, batch, &config, 1).unwrap();
        assert_eq!(timing.normal_passes.len(), n);
        assert!(timing.normal_passes.iter().all(|&p| p > 0), "weights: {}", weights.is_some());
        assert!(timing.seconds > 0.0);
    }
}

/// A batch of more fits than one tile holds on a software adapter, where each tile after the
/// first fills the upload buffer the one before handed back: every fit comes out as it does in
/// batches of half a tile, whose unmasked fits each run in a fresh buffer, masked fits and
/// unmasked ones alike. (On a GPU, whose tiles are larger, the batch is one tile.)
#[test]
fn fits_beyond_one_tile_match_the_same_fits_in_batches_of_their_own() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs[..69], Form::ScaledBrdf, false);
    let m = design.len();
    // A tile holds `tile_bytes` of quads of four observations per fit.
    let per_tile = (ctx.tile_bytes() as usize / (16 * m.div_ceil(4))).min(1 << 19);
    let n = per_tile + per_tile / 8;
    let mut rng = rand::rngs::StdRng::seed_from_u64(23);
    // 256 surfaces, each texel one of them with 1 % noise of its own.
    let surfaces: Vec<Vec<f64>> = (0..256)
        .map(|_| {
            let (sigma, k, scale) =
                (rng.random_range(0.1..1.0), rng.random_range(0.0..0.8), rng.random_range(0.5..2.0));
            (0..m).map(|j| design.predict(j, FitModel::Tson, sigma, k, scale)).collect()
        })
        .collect();
    let mut values = Vec::with_capacity(n * m);
    for i in 0..n {
        let surface = &surfaces[i % surfaces.len()];
        values.extend((0..m).map(|j| {
            let v = (surface[j] * (1.0 + 0.01 * rng.random_range(-1.0..1.0))) as f32;
            // One fit in 64 has a saturated capture: the unmasked piece spans two tiles.
            if i % 64 == 0 && j == (i * 5) % m {
                f32::INFINITY
            } else {
                v
            }
        }));
    }
    let config = FitConfig::default();
    let kept = |r: fit::FitResult| (r.sigma, r.k, r.scale, r.n_valid, r.status);
    let fit = |first: usize, count: usize| {
        let values = observation_major(&values[first * m..(first + count) * m], m);
        gpu_fit::fit_batch_masked(&ctx, &design, count, &values, Order::ObservationMajor, None, &config, &kept).unwrap()
    };
    let whole = fit(0, n);
    let mut apart = Vec::with_capacity(n);
    for first in (0..n).step_by(per_tile / 2 + 1) {
        apart.extend(fit(first, (per_tile / 2 + 1).min(n - first)));
    }
    assert_eq!((whole.len(), apart.len()), (n, n));
    for (i, (a, b)) in whole.iter().zip(&apart).enumerate() {
        assert_eq!(a, b, "fit {i} of {n} ({per_tile} a tile)");
    }
    assert_eq!(whole.iter().filter(|r| r.3 == m - 1).count(), n.div_ceil(64));
}
