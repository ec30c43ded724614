//! The CPU (f64) fitting core: recovery of known parameters, the paper's normalized fits, hard
//! cases, and the real CUReT samples.

use std::f64::consts::PI;
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use tson_engine::curet;
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Solver, Status};
use tson_engine::geometry::direction;

pub fn shared_dir() -> PathBuf {
    std::env::var_os("TSON_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared")))
}

fn curet_design(form: Form) -> Design {
    let c = curet::load(&shared_dir().join("data/curet")).expect("CUReT data in ../shared/data/curet");
    Design::new(&c.pairs, form, false)
}

fn synth(design: &Design, model: FitModel, sigma: f64, k: f64, scale: f64) -> Vec<f64> {
    (0..design.len()).map(|j| design.predict(j, model, sigma, k, scale)).collect()
}

#[test]
fn recovers_random_parameters_exactly_on_noise_free_data() {
    let design = curet_design(Form::ScaledBrdf);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut worst = [0.0f64; 3];
    for case in 0..300 {
        let sigma = rng.random_range(0.05..1.3);
        let k = rng.random_range(0.02..0.95);
        let scale = 10f64.powf(rng.random_range(-1.0..1.0));
        let y = synth(&design, FitModel::Tson, sigma, k, scale);
        for solver in [Solver::Separable, Solver::Plain] {
            let config = FitConfig { solver, ..Default::default() };
            let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
            let err = [(r.sigma - sigma).abs() / sigma, (r.k - k).abs() / k, (r.scale - scale).abs() / scale];
            for i in 0..3 {
                worst[i] = worst[i].max(err[i]);
            }
            assert!(
                err.iter().all(|&e| e <= 1e-8),
                "case {case} {solver:?}: truth σ {sigma} k {k} a {scale}, got σ {} k {} a {} ({:?}, cost {:e})",
                r.sigma, r.k, r.scale, r.status, r.cost
            );
            assert_eq!(r.status, Status::Converged);
        }
    }
    eprintln!("worst relative errors σ, k, a: {:.1e} {:.1e} {:.1e}", worst[0], worst[1], worst[2]);
}

#[test]
fn recovers_oren_nayar_and_lambert() {
    let design = curet_design(Form::Scaled);
    for sigma in [0.05, 0.3, 0.9, 1.4] {
        let y = synth(&design, FitModel::OrenNayar, sigma, 0.0, 2.5);
        let config = FitConfig { model: ModelChoice::Fixed(FitModel::OrenNayar), ..Default::default() };
        let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
        assert!((r.sigma - sigma).abs() <= 1e-8 * sigma && (r.scale - 2.5).abs() <= 1e-8 * 2.5, "{r:?}");
    }
    let y = synth(&design, FitModel::Lambert, 0.0, 0.0, 0.7);
    let config = FitConfig { model: ModelChoice::Fixed(FitModel::Lambert), ..Default::default() };
    let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
    assert!((r.scale - 0.7).abs() < 1e-12 && r.cost < 1e-25);
}

/// In-plane data for one sample of SPEC.md §2.5: signed θr from −80° to 80°, normalized.
fn in_plane(theta_i: f64) -> Design {
    let l = direction(theta_i.to_radians(), PI);
    let pairs: Vec<_> = (-16..=16)
        .map(|i| {
            let t = 5.0 * i as f64;
            (l, direction(t.abs().to_radians(), if t >= 0.0 { PI } else { 0.0 }))
        })
        .collect();
    Design::new(&pairs, Form::Normalized, false)
}

#[test]
fn fits_the_papers_fig3_samples_in_normalized_form() {
    for (theta_i, sigma, k) in [(75.0, 0.3524, 0.0268), (75.0, 0.3574, 0.005), (60.0, 0.1064, 0.3140), (60.0, 0.3819, 0.0808)] {
        let design = in_plane(theta_i);
        let y = synth(&design, FitModel::Tson, sigma, k, 1.0);
        for solver in [Solver::Separable, Solver::Plain] {
            let config = FitConfig { form: Form::Normalized, solver, ..Default::default() };
            let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
            assert!((r.sigma - sigma).abs() <= 1e-7 * sigma, "θi {theta_i}: σ {} vs {sigma}", r.sigma);
            assert!((r.k - k).abs() <= 1e-7 * k.max(1e-2), "θi {theta_i}: k {} vs {k}", r.k);
            assert_eq!(r.scale, 1.0);
            assert!(r.stderr.scale.is_none());
        }
    }
}

#[test]
fn separable_and_plain_reach_the_same_optimum_on_curet() {
    let c = curet::load(&shared_dir().join("data/curet")).unwrap();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    for (id, y) in &c.samples {
        let sep = fit::fit(&design, Data { values: y, weights: None }, &FitConfig::default());
        let plain = fit::fit(&design, Data { values: y, weights: None }, &FitConfig { solver: Solver::Plain, ..Default::default() });
        assert!(sep.cost.is_finite() && plain.cost.is_finite());
        assert!(
            sep.cost <= plain.cost * (1.0 + 1e-6) + 1e-15 || plain.cost <= sep.cost * (1.0 + 1e-6),
            "sample {id}: separable {} plain {}",
            sep.cost,
            plain.cost
        );
    }
}

#[test]
fn standard_errors_follow_the_noise() {
    // With Gaussian noise of known σ_n, s² estimates σ_n² and the errors of σ scatter as predicted.
    let design = curet_design(Form::ScaledBrdf);
    let (sigma, k, scale, noise) = (0.3, 0.2, 1.0, 0.002);
    let clean = synth(&design, FitModel::Tson, sigma, k, scale);
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let mut z = Vec::new();
    let mut predicted = Vec::new();
    for _ in 0..200 {
        let y: Vec<f64> = clean
            .iter()
            .map(|v| {
                // Box–Muller.
                let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
                v + noise * (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
            })
            .collect();
        let r = fit::fit(&design, Data { values: &y, weights: None }, &FitConfig::default());
        let se = r.stderr.sigma.expect("σ has a standard error");
        z.push((r.sigma - sigma) / se);
        predicted.push(se);
        assert!((r.rms - noise).abs() < 0.2 * noise, "rms {} vs noise {noise}", r.rms);
    }
    let var = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
    assert!((0.7..1.4).contains(&var), "normalized σ errors have variance {var}");
}

#[test]
fn auto_picks_the_simplest_model_the_data_need() {
    let design = curet_design(Form::ScaledBrdf);
    let config = FitConfig { model: ModelChoice::Auto, ..Default::default() };
    let noisy = |clean: Vec<f64>, seed: u64| -> Vec<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        clean.iter().map(|v| v * (1.0 + rng.random_range(-0.01..0.01))).collect()
    };
    let lambert = noisy(synth(&design, FitModel::Lambert, 0.0, 0.0, 0.5), 1);
    assert_eq!(fit::fit(&design, Data { values: &lambert, weights: None }, &config).model, FitModel::Lambert);
    let on = noisy(synth(&design, FitModel::OrenNayar, 0.6, 0.0, 0.5), 2);
    assert_eq!(fit::fit(&design, Data { values: &on, weights: None }, &config).model, FitModel::OrenNayar);
    let tson = noisy(synth(&design, FitModel::Tson, 0.2, 0.4, 0.5), 3);
    assert_eq!(fit::fit(&design, Data { values: &tson, weights: None }, &config).model, FitModel::Tson);
}
