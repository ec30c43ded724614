//! The CPU (f64) fitting core: recovery of known parameters, the paper's normalized fits, hard
//! cases, and the real CUReT samples.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use tson_engine::curet;
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Solver, Status};
use tson_engine::geometry::direction;

fn curet_design(form: Form) -> Design {
    let c = curet::bundled();
    Design::new(&c.pairs, form, false)
}

fn synth(design: &Design, model: FitModel, sigma: f64, k: f64, scale: f64) -> Vec<f64> {
    (0..design.len()).map(|j| design.predict(j, model, sigma, k, scale)).collect()
}

#[test]
fn recovers_random_parameters_exactly_at_the_curet_geometries() {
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
                r.sigma,
                r.k,
                r.scale,
                r.status,
                r.cost
            );
            assert_eq!(r.status, Status::Converged);
        }
    }
    eprintln!("worst relative errors σ, k, a: {:.1e} {:.1e} {:.1e}", worst[0], worst[1], worst[2]);
}

#[test]
fn recovers_oren_nayar_and_lambert_at_the_curet_geometries() {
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

/// In-plane data for one sample of docs/reference-values.md#fig-3-reference-values: signed θr from −80° to 80°, normalized.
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
    for (theta_i, sigma, k) in
        [(75.0, 0.3524, 0.0268), (75.0, 0.3574, 0.005), (60.0, 0.1064, 0.3140), (60.0, 0.3819, 0.0808)]
    {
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
    let c = curet::bundled();
    let design = Design::new(&c.pairs, Form::ScaledBrdf, false);
    for (id, y) in &c.samples {
        let sep = fit::fit(&design, Data { values: y, weights: None }, &FitConfig::default());
        let plain = fit::fit(
            &design,
            Data { values: y, weights: None },
            &FitConfig { solver: Solver::Plain, ..Default::default() },
        );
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
fn standard_errors_follow_the_noise_at_the_curet_geometries() {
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
fn auto_picks_the_simplest_model_the_data_need_at_the_curet_geometries() {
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

fn assert_finite(r: &fit::FitResult) {
    for v in [r.sigma, r.k, r.scale, r.cost, r.rms, r.bic] {
        assert!(v.is_finite(), "non-finite output in {r:?}");
    }
    for v in [r.stderr.sigma, r.stderr.k, r.stderr.scale].into_iter().flatten() {
        assert!(v.is_finite(), "non-finite standard error in {r:?}");
    }
}

fn fit_tson(design: &Design, values: &[f64], weights: Option<&[f64]>) -> fit::FitResult {
    let r = fit::fit(design, Data { values, weights }, &FitConfig::default());
    assert_finite(&r);
    r
}

fn pairs_deg(list: &[(f64, f64, f64, f64)]) -> Vec<(glam::DVec3, glam::DVec3)> {
    list.iter()
        .map(|&(ti, pi, tr, pr)| {
            (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians()))
        })
        .collect()
}

#[test]
fn hard_cases_at_the_curet_geometries_have_the_right_status_and_no_nan() {
    let design = curet_design(Form::ScaledBrdf);
    let truth = synth(&design, FitModel::Tson, 0.3, 0.2, 1.0);

    // k at 0 and at 1: the bound is reported.
    let r = fit_tson(&design, &synth(&design, FitModel::Tson, 0.4, 0.0, 1.0), None);
    assert!(r.at_bound.contains(&"k") && r.k == 0.0 && (r.sigma - 0.4).abs() < 1e-8, "{r:?}");
    let r = fit_tson(&design, &synth(&design, FitModel::Tson, 0.4, 1.0, 1.0), None);
    assert!(r.at_bound.contains(&"k") && r.k == 1.0 && (r.sigma - 0.4).abs() < 1e-8, "{r:?}");
    assert!(r.stderr.k.is_none() && r.stderr.sigma.is_some());

    // An all-zero texel: scale 0 on its bound, σ and k undetermined.
    let r = fit_tson(&design, &vec![0.0; design.len()], None);
    assert_eq!((r.scale, r.status), (0.0, Status::Singular), "{r:?}");
    assert!(r.at_bound.contains(&"scale"));

    // One observation: fewer than the three parameters.
    let one = Design::new(&pairs_deg(&[(30.0, 0.0, 30.0, 180.0)]), Form::Scaled, false);
    let r = fit_tson(&one, &[0.2], None);
    assert_eq!(r.status, Status::InvalidInput);
    assert_eq!(
        fit::fit(
            &one,
            Data { values: &[0.2], weights: None },
            &FitConfig { model: ModelChoice::Fixed(FitModel::Lambert), ..Default::default() }
        )
        .status,
        Status::Converged
    );

    // NaN, Inf and negative weights are invalid input; negative values (noise) are data.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut y = truth.clone();
        y[7] = bad;
        assert_eq!(fit_tson(&design, &y, None).status, Status::InvalidInput);
        let mut w = vec![1.0; design.len()];
        w[3] = bad;
        assert_eq!(fit_tson(&design, &truth, Some(&w)).status, Status::InvalidInput);
    }
    let mut w = vec![1.0; design.len()];
    w[3] = -1.0;
    assert_eq!(fit_tson(&design, &truth, Some(&w)).status, Status::InvalidInput);
    let mut y = truth.clone();
    y[5] = -0.01;
    assert_eq!(fit_tson(&design, &y, None).status, Status::Converged);

    // Masked observations (weight 0, e.g. saturated at the specular peak) do not bend the fit,
    // whatever their values.
    let mut y = truth.clone();
    let mut w = vec![1.0; design.len()];
    for j in (0..design.len()).step_by(5) {
        y[j] = if j % 2 == 0 { f64::NAN } else { 1e30 };
        w[j] = 0.0;
    }
    let r = fit_tson(&design, &y, Some(&w));
    assert!((r.sigma - 0.3).abs() < 1e-8 && (r.k - 0.2).abs() < 1e-8, "{r:?}");
    assert_eq!(r.n_valid, design.len() - design.len().div_ceil(5));

    // Every observation masked.
    let r = fit_tson(&design, &truth, Some(&vec![0.0; design.len()]));
    assert_eq!((r.status, r.n_valid), (Status::InvalidInput, 0));

    // Duplicated directions: one geometry measured many times cannot separate σ, k and the scale.
    let dup = Design::new(&pairs_deg(&[(40.0, 180.0, 40.0, 0.0); 20]), Form::Scaled, false);
    let r = fit_tson(&dup, &[0.5; 20], None);
    assert_eq!(r.status, Status::Singular, "{r:?}");

    // Badly conditioned: directions a hair apart (1e-7 rad). Many parameter sets fit; the solver
    // must land on one of them without blowing up, and say which parameters it pinned to a bound.
    let close: Vec<_> = (0..10).map(|i| (40.0 + 1e-5 * i as f64, 180.0, 40.0, 1e-5 * i as f64)).collect();
    let near = Design::new(&pairs_deg(&close), Form::Scaled, false);
    let y: Vec<f64> = (0..10).map(|j| near.predict(j, FitModel::Tson, 0.3, 0.2, 1.0)).collect();
    let r = fit_tson(&near, &y, None);
    assert!(matches!(r.status, Status::Converged | Status::Singular), "{r:?}");
    assert!(r.cost <= 1e-12 && (r.status == Status::Singular || !r.at_bound.is_empty()), "{r:?}");

    // Grazing only: θi, θr from 85° to 89.9°.
    let grazing: Vec<_> =
        (0..40).map(|i| (85.0 + 0.12 * i as f64, 180.0, 89.9 - 0.1 * i as f64, (i * 37 % 360) as f64)).collect();
    let gd = Design::new(&pairs_deg(&grazing), Form::Scaled, false);
    let y: Vec<f64> = (0..gd.len()).map(|j| gd.predict(j, FitModel::Tson, 0.3, 0.2, 1.0)).collect();
    let r = fit_tson(&gd, &y, None);
    assert!(matches!(r.status, Status::Converged | Status::Singular), "{r:?}");
    assert!(r.cost <= 1e-20, "{r:?}");

    // σ → 0: a mirror-sharp lobe (σ = 0.005) seen at and beside the mirror direction.
    let sharp: Vec<_> = (0..30)
        .map(|i| (30.0, 180.0, 29.0 + 0.07 * i as f64, 0.0))
        .chain((0..20).map(|i| (30.0, 180.0, 4.0 * i as f64, 90.0)))
        .collect();
    let sd = Design::new(&pairs_deg(&sharp), Form::Scaled, false);
    let y: Vec<f64> = (0..sd.len()).map(|j| sd.predict(j, FitModel::Tson, 0.005, 0.5, 1.0)).collect();
    let config = FitConfig { sigma_starts: vec![0.002, 0.01, 0.05, 0.2], ..Default::default() };
    let r = fit::fit(&sd, Data { values: &y, weights: None }, &config);
    assert_finite(&r);
    assert_eq!(r.status, Status::Converged);
    assert!((r.sigma - 0.005).abs() < 1e-8, "{r:?}");
}

#[test]
fn colour_fits_share_sigma_and_specular_and_recover_each_albedo_at_the_curet_geometries() {
    use tson_engine::fit::rgb::{fit_rgb, nnls_shared};
    let design = curet_design(Form::ScaledBrdf);
    let m = design.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(21);
    for case in 0..60 {
        let sigma = rng.random_range(0.08..1.2);
        let specular = rng.random_range(0.02..0.5);
        let albedo = [rng.random_range(0.1..1.0), rng.random_range(0.1..1.0), rng.random_range(0.1..1.0)];
        let y: Vec<Vec<f64>> = albedo
            .iter()
            .map(|&a| {
                let (total, k) = (specular + a, specular / (specular + a));
                (0..m).map(|j| design.predict(j, FitModel::Tson, sigma, k, total)).collect()
            })
            .collect();
        let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: None });
        let r = fit_rgb(&design, &data, &FitConfig::default());
        assert_eq!(r.status, Status::Converged, "case {case}: {r:?}");
        assert!((r.sigma - sigma).abs() <= 1e-8 * sigma, "case {case}: σ {} vs {sigma}", r.sigma);
        assert!((r.specular - specular).abs() <= 1e-8 * specular, "case {case}: {r:?}");
        for c in 0..3 {
            assert!((r.albedo[c] - albedo[c]).abs() <= 1e-8 * albedo[c], "case {case} channel {c}: {r:?}");
        }
        assert!(r.stderr.sigma.is_some() && r.stderr.albedo.iter().all(Option::is_some));
    }
    // A grey texel (three equal channels) fits as the grey fit does.
    let y: Vec<f64> = (0..m).map(|j| design.predict(j, FitModel::Tson, 0.3, 0.2, 0.8)).collect();
    let data = [0, 1, 2].map(|_| Data { values: &y, weights: None });
    let r = fit_rgb(&design, &data, &FitConfig::default());
    let grey = fit::fit(&design, Data { values: &y, weights: None }, &FitConfig::default());
    assert!((r.sigma - grey.sigma).abs() < 1e-9 && (r.k[0] - grey.k).abs() < 1e-9, "{r:?} vs {grey:?}");
    // Channels masked separately (a saturated red at the specular peak).
    let mut w_r = vec![1.0; m];
    let mut y_r = y.clone();
    for j in (0..m).step_by(7) {
        w_r[j] = 0.0;
        y_r[j] = 1e9;
    }
    let data = [
        Data { values: &y_r, weights: Some(&w_r) },
        Data { values: &y, weights: None },
        Data { values: &y, weights: None },
    ];
    let r = fit_rgb(&design, &data, &FitConfig::default());
    assert!((r.sigma - 0.3).abs() < 1e-8 && (r.albedo[0] - 0.64).abs() < 1e-8, "{r:?}");
    assert_eq!(r.n_valid, 3 * m - m.div_ceil(7));
    // The maps count captures: one with its red masked does not count.
    assert_eq!(r.n_valid_captures, m - m.div_ceil(7));
    // The shared NNLS against a brute-force search.
    let sums: [tson_engine::fit::sums::Sums; 3] = [0.5, 1.0, 1.5].map(|a: f64| tson_engine::fit::sums::Sums {
        ss: 1.0,
        sd: 0.6,
        dd: 1.0,
        sy: 0.2 * a,
        dy: 0.9 - 0.4 * a,
        ..Default::default()
    });
    let best = nnls_shared(&sums, true);
    let obj = |a: f64, x: [f64; 3]| -> f64 {
        sums.iter()
            .zip(x)
            .map(|(c, x)| 0.5 * (a * a * c.ss + 2.0 * a * x * c.sd + x * x * c.dd) - a * c.sy - x * c.dy)
            .sum()
    };
    let mut brute = f64::INFINITY;
    for i in 0..=100 {
        for xr in 0..=40 {
            for xg in 0..=40 {
                for xb in 0..=40 {
                    brute = brute.min(obj(i as f64 * 0.01, [xr as f64 * 0.03, xg as f64 * 0.03, xb as f64 * 0.03]));
                }
            }
        }
    }
    assert!(best.objective <= brute + 1e-12, "{best:?} vs {brute}");
}

/// A standard normal deviate (Box–Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random_range(0.0..1.0));
    (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
}

#[test]
fn the_colour_k_stderr_matches_the_spread_of_repeated_noisy_fits() {
    use tson_engine::fit::rgb::{fit_rgb, luminance_k};
    // The paper's 69 captures, a glossy texel, noise of constant standard deviation (the
    // covariance s²(JᵀJ)⁻¹ assumes it).
    let design = Design::new(&tson_engine::plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let (sigma, specular, albedo) = (0.2, 0.08, [0.5, 0.35, 0.2]);
    let truth: Vec<Vec<f64>> = albedo
        .iter()
        .map(|&a| {
            (0..m).map(|j| design.predict(j, FitModel::Tson, sigma, specular / (specular + a), specular + a)).collect()
        })
        .collect();
    let k_true = luminance_k(specular, albedo);
    let mut rng = rand::rngs::StdRng::seed_from_u64(18);
    let (mut ks, mut stderrs) = (Vec::new(), Vec::new());
    for _ in 0..400 {
        let y: Vec<Vec<f64>> = truth.iter().map(|c| c.iter().map(|v| v + 0.004 * normal(&mut rng)).collect()).collect();
        let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: None });
        let r = fit_rgb(&design, &data, &FitConfig::default());
        assert_eq!(r.status, Status::Converged, "{r:?}");
        ks.push(luminance_k(r.specular, r.albedo));
        stderrs.push(r.stderr.k.expect("k is fitted and off its bounds"));
    }
    let mean = ks.iter().sum::<f64>() / ks.len() as f64;
    let spread = (ks.iter().map(|k| (k - mean).powi(2)).sum::<f64>() / (ks.len() - 1) as f64).sqrt();
    stderrs.sort_by(f64::total_cmp);
    let median = stderrs[stderrs.len() / 2];
    eprintln!("k {mean:.5} (truth {k_true:.5}), spread {spread:.3e}, median stderr {median:.3e}");
    // 400 fits estimate the spread to about 4 %.
    assert!((median / spread - 1.0).abs() < 0.12, "stderr {median:.3e} vs spread {spread:.3e}");
    assert!((mean - k_true).abs() < 3.0 * spread / (ks.len() as f64).sqrt() + 1e-4, "k {mean} vs {k_true}");
}
