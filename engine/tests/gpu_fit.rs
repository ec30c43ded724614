//! The batched GPU fits against the f64 CPU fits: generated kernels validate, noise-free data are
//! recovered, the real CUReT samples reach the CPU's cost, and the hard cases keep their status.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use tson_engine::curet;
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Refine, Solver, Status};
use tson_engine::gpu::fit::{observation_major, Batch};
use tson_engine::gpu::{fit as gpu_fit, GpuContext};

fn gpu() -> GpuContext {
    GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

fn shared_dir() -> PathBuf {
    std::env::var_os("TSON_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared")))
}

fn curet_data() -> curet::Curet {
    curet::load(&shared_dir().join("data/curet")).expect("CUReT data in ../shared/data/curet")
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

#[test]
fn generated_kernels_validate() {
    let c = curet_data();
    let small = Design::new(&c.pairs[..40], Form::ScaledBrdf, false);
    let large = Design::new(&[c.pairs.clone(), c.pairs.clone()].concat(), Form::Scaled, true);
    for design in [&small, &large] {
        for model in [ModelChoice::Auto, ModelChoice::Fixed(FitModel::Tson), ModelChoice::Fixed(FitModel::OrenNayar), ModelChoice::Fixed(FitModel::Lambert)] {
            for solver in [Solver::Separable, Solver::Plain] {
                for refine in [Refine::AllStarts, Refine::BestStart] {
                    for weights in [false, true] {
                        let config = FitConfig { model, solver, refine, ..Default::default() };
                        let source = gpu_fit::kernel_source(design, &gpu_fit::gpu_config(&config), weights);
                        let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
                        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
                            .validate(&module)
                            .unwrap_or_else(|e| panic!("{model:?} {solver:?}: {e:?}"));
                    }
                }
            }
        }
    }
}

#[test]
fn recovers_noise_free_parameters() {
    let ctx = gpu();
    let c = curet_data();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let mut truth = Vec::new();
    let mut values = Vec::new();
    for _ in 0..400 {
        let (sigma, k, scale) = (rng.random_range(0.05..1.3), rng.random_range(0.02..0.95), 10f64.powf(rng.random_range(-1.0..1.0)));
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
            eprintln!("GPU {solver:?} {refine:?}: worst relative errors σ {:.1e} k {:.1e} a {:.1e}", worst[0], worst[1], worst[2]);
        }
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
            let gpu_cost = fit::lm::jacobian_stats(&design, Data { values: &y32, weights: None }, g.model, g.sigma, g.k, g.scale).cost;
            assert!(gpu_cost <= cpu.cost * (1.0 + 1e-3) + 1e-9, "{solver:?} sample {id}: GPU {gpu_cost} ({g:?}) vs CPU {} ({cpu:?})", cpu.cost);
            assert!((g.cost - gpu_cost).abs() <= 1e-3 * gpu_cost + 1e-9, "reported cost {} vs {gpu_cost}", g.cost);
        }
    }
}
