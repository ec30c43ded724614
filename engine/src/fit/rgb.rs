//! Colour fits (scaled form): σ and the specular weight shared by the channels, the diffuse albedo
//! per channel,
//!
//!   y_c ≈ a_s·S(σ) + a_c·D(σ),   a_s ≥ 0, a_c ≥ 0,   c ∈ {R, G, B},
//!
//! so that k_c = a_s / (a_s + a_c) and scale_c = a_s + a_c in the terms of the grey fit. Weights are
//! per channel (a pixel saturates channel by channel). As in `separable`: for fixed σ the four
//! linear parameters have an exact non-negative least squares (`nnls_shared`), and σ is refined
//! by the same 1-D Levenberg–Marquardt (`sigma::lm_sigma`) from the σ starts.

use serde::Serialize;

use super::sigma::{lm_sigma, SigmaPoint};
use super::stats::invert_sub;
use super::sums::Sums;
use super::{Data, Design, FitConfig, FitModel, Form, ModelChoice, Status, SIGMA_MAX};

pub const CHANNELS: usize = 3;

/// The exact solution of the linear parameters at one σ: a_s, a_c, and ½‖r‖² − ½Σyy.
#[derive(Clone, Copy, Debug)]
pub struct SharedNnls {
    pub specular: f64,
    pub albedo: [f64; CHANNELS],
    pub objective: f64,
}

/// min over a_s ≥ 0, a_c ≥ 0 of Σ_c ½[a_s a_c]A_c[a_s a_c]ᵀ − b_cᵀ[a_s a_c]. For fixed a_s each a_c
/// is max(0, (Dy_c − a_s·SD_c)/DD_c), so the objective is a convex piecewise quadratic in a_s with
/// a break where a channel's a_c reaches 0; its minimum is the stationary point of one piece or a
/// break, all of which are tried.
pub fn nnls_shared(t: &[Sums; CHANNELS], specular: bool) -> SharedNnls {
    let albedo_at = |a: f64| t.map(|c| if c.dd > 0.0 { ((c.dy - a * c.sd) / c.dd).max(0.0) } else { 0.0 });
    let objective_at = |a: f64| {
        let x = albedo_at(a);
        t.iter()
            .zip(x)
            .map(|(c, x)| 0.5 * (a * a * c.ss + 2.0 * a * x * c.sd + x * x * c.dd) - a * c.sy - x * c.dy)
            .sum::<f64>()
    };
    let mut candidates = vec![0.0];
    if specular {
        let mut breaks: Vec<f64> =
            t.iter().filter(|c| c.sd > 0.0 && c.dy > 0.0 && c.dd > 0.0).map(|c| c.dy / c.sd).collect();
        breaks.sort_by(f64::total_cmp);
        candidates.extend(&breaks);
        // Between breaks the free channels are fixed; each piece's stationary point, clamped to it.
        let mut edges = vec![0.0];
        edges.extend(&breaks);
        edges.push(f64::INFINITY);
        for w in edges.windows(2) {
            let mid = if w[1].is_finite() { 0.5 * (w[0] + w[1]) } else { w[0] + 1.0 };
            let free = albedo_at(mid).map(|x| x > 0.0);
            let (mut q, mut p) = (0.0, 0.0);
            for (c, f) in t.iter().zip(free) {
                if f {
                    q += c.ss - c.sd * c.sd / c.dd;
                    p += c.sy - c.sd * c.dy / c.dd;
                } else {
                    q += c.ss;
                    p += c.sy;
                }
            }
            if q > 0.0 {
                candidates.push((p / q).clamp(w[0], w[1].min(f64::MAX)));
            }
        }
    }
    let best = candidates
        .into_iter()
        .filter(|a| a.is_finite() && *a >= 0.0)
        .map(|a| (a, objective_at(a)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap_or((0.0, 0.0));
    SharedNnls { specular: best.0, albedo: albedo_at(best.0), objective: best.1 }
}

/// The colour fit's projected problem at one σ: the shared NNLS there, with the cost and
/// gradient from the residuals (as `separable::project_exact`).
type RgbPoint = SigmaPoint<SharedNnls>;

fn point(design: &Design, data: &[Data<'_>; CHANNELS], sigma: f64, specular: bool) -> RgbPoint {
    let sums = [0, 1, 2].map(|c| Sums::at(design, data[c], sigma, true));
    let x = nnls_shared(&sums, specular);
    let ir = design.interreflection;
    let (mut cost, mut gradient, mut curvature) = (0.0, 0.0, 0.0);
    for (c, t) in sums.iter().enumerate() {
        let (xs, xd) = (x.specular, x.albedo[c]);
        for (j, g) in design.geometry.iter().enumerate() {
            let w = data[c].weight(j);
            if w <= 0.0 {
                continue;
            }
            let f = design.factor[j];
            let r = f * (xs * g.ts.value(sigma) + xd * g.on.value(sigma, ir)) - data[c].values[j];
            let u = f * (xs * g.ts.dsigma(sigma) + xd * g.on.dsigma(sigma, ir));
            cost += 0.5 * w * r * r;
            gradient += w * u * r;
        }
        // Gauss–Newton curvature, channel by channel (the coupling through a_s is left to the
        // damping): uᵀ(I − P_c)u with P_c the projection on the channel's free columns.
        let uu = xs * xs * t.s1s1 + 2.0 * xs * xd * t.s1d1 + xd * xd * t.d1d1;
        let (cs, cd) = (xs * t.s1s + xd * t.d1s, xs * t.s1d + xd * t.d1d);
        let det = t.ss * t.dd - t.sd * t.sd;
        let proj = match (xs > 0.0, xd > 0.0) {
            (true, true) if det > 0.0 => (t.dd * cs * cs - 2.0 * t.sd * cs * cd + t.ss * cd * cd) / det,
            (true, false) if t.ss > 0.0 => cs * cs / t.ss,
            (false, true) if t.dd > 0.0 => cd * cd / t.dd,
            _ => 0.0,
        };
        curvature += (uu - proj).max(1e-12 * uu);
    }
    SigmaPoint { sigma, x, cost, gradient, curvature }
}

/// Standard errors of the colour fit; None where a parameter is not fitted, on a bound, or
/// undetermined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RgbStdErrors {
    pub sigma: Option<f64>,
    pub specular: Option<f64>,
    pub albedo: [Option<f64>; CHANNELS],
    /// Of the luminance specular fraction a_s / (a_s + Y) (`luminance_k`), propagated from the
    /// covariance; None where k is not fitted, on a bound (0 or 1), or undetermined.
    pub k: Option<f64>,
}

/// The Rec. 709 luminance weights that turn the three albedos into one (Y).
pub const LUMINANCE: [f64; CHANNELS] = [0.2126, 0.7152, 0.0722];

/// The specular fraction of a colour texel in the terms of a grey one: k = a_s / (a_s + Y), Y the
/// luminance of the albedos (0 where both are 0).
pub fn luminance_k(specular: f64, albedo: [f64; CHANNELS]) -> f64 {
    let y: f64 = LUMINANCE.iter().zip(albedo).map(|(w, a)| w * a).sum();
    if specular + y > 0.0 {
        specular / (specular + y)
    } else {
        0.0
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RgbFitResult {
    pub model: FitModel,
    pub sigma: f64,
    /// a_s, shared by the channels.
    pub specular: f64,
    /// a_c, the diffuse albedo of each channel.
    pub albedo: [f64; CHANNELS],
    /// k_c = a_s / (a_s + a_c).
    pub k: [f64; CHANNELS],
    /// ½ Σ_c Σ w r², over all channels.
    pub cost: f64,
    pub rms: f64,
    pub iterations: u32,
    pub status: Status,
    pub stderr: RgbStdErrors,
    pub at_bound: Vec<&'static str>,
    /// Valid (capture, channel) pairs: the observations of the statistics and the BIC.
    pub n_valid: usize,
    /// Captures in which all three channels are valid (the maps' `n_valid`).
    pub n_valid_captures: usize,
    pub bic: f64,
}

/// Parameters of each model in colour: Lambert a_c; Oren–Nayar σ, a_c; TSON σ, a_s, a_c.
pub fn n_params(model: FitModel) -> usize {
    match model {
        FitModel::Lambert => CHANNELS,
        FitModel::OrenNayar => CHANNELS + 1,
        FitModel::Tson => CHANNELS + 2,
    }
}

/// Fits one texel's three channels. Scaled forms only; `config.model` Auto picks by BIC over all
/// channels.
pub fn fit_rgb(design: &Design, data: &[Data<'_>; CHANNELS], config: &FitConfig) -> RgbFitResult {
    match config.model {
        ModelChoice::Fixed(model) => fit_rgb_model(design, data, model, config),
        ModelChoice::Auto => FitModel::ALL
            .into_iter()
            .map(|m| fit_rgb_model(design, data, m, config))
            .min_by(|a, b| a.bic.total_cmp(&b.bic))
            .expect("three models"),
    }
}

/// Captures whose three channels all have positive weight.
pub fn valid_captures(data: &[Data<'_>; CHANNELS]) -> usize {
    let m = data[0].values.len();
    (0..m).filter(|&j| data.iter().all(|d| d.weight(j) > 0.0)).count()
}

/// A colour fit that fitted nothing (`Status::InvalidInput`): every number 0, no standard error.
pub fn invalid(model: FitModel, n_valid: usize, n_valid_captures: usize) -> RgbFitResult {
    RgbFitResult {
        model,
        sigma: 0.0,
        specular: 0.0,
        albedo: [0.0; CHANNELS],
        k: [0.0; CHANNELS],
        cost: 0.0,
        rms: 0.0,
        iterations: 0,
        status: Status::InvalidInput,
        stderr: RgbStdErrors::default(),
        at_bound: Vec::new(),
        n_valid,
        n_valid_captures,
        bic: f64::MAX,
    }
}

pub fn fit_rgb_model(
    design: &Design,
    data: &[Data<'_>; CHANNELS],
    model: FitModel,
    config: &FitConfig,
) -> RgbFitResult {
    assert!(design.form != Form::Normalized, "colour fits are of the scaled form");
    let mut n_valid = 0;
    for d in data {
        match d.n_valid() {
            Some(n) => n_valid += n,
            None => return invalid(model, 0, 0),
        }
    }
    let n_valid_captures = valid_captures(data);
    if n_valid < n_params(model) || data.iter().any(|d| d.n_valid() == Some(0)) {
        return invalid(model, n_valid, n_valid_captures);
    }
    let specular = model == FitModel::Tson;
    let (p, iterations, status) = if model == FitModel::Lambert {
        // No σ: the albedo of each channel is a ratio of sums.
        let albedo = [0, 1, 2].map(|c| {
            let (mut num, mut den) = (0.0, 0.0);
            for (j, g) in design.geometry.iter().enumerate() {
                let w = data[c].weight(j);
                if w > 0.0 {
                    let l = design.factor[j] * g.lambert();
                    num += w * l * data[c].values[j];
                    den += w * l * l;
                }
            }
            if den > 0.0 {
                (num / den).max(0.0)
            } else {
                0.0
            }
        });
        let x = SharedNnls { specular: 0.0, albedo, objective: 0.0 };
        (SigmaPoint { sigma: 0.0, x, cost: 0.0, gradient: 0.0, curvature: 0.0 }, 1, Status::Converged)
    } else {
        let eval = |s: f64| point(design, data, s, specular);
        let starts = config.refine.select(config.sigma_starts.iter().copied(), |&s| {
            let sums = [0, 1, 2].map(|c| Sums::at(design, data[c], s, false));
            0.5 * sums.iter().map(|t| t.yy).sum::<f64>() + nnls_shared(&sums, specular).objective
        });
        starts
            .into_iter()
            .map(|s| lm_sigma(eval, config, s))
            .min_by(|a, b| a.0.cost.total_cmp(&b.0.cost))
            .expect("at least one σ start")
    };

    // Final statistics in f64: cost, and JᵀJ over (σ, a_s, a_R, a_G, a_B).
    let sigma = if model == FitModel::Lambert { 0.0 } else { p.sigma };
    let x = p.x;
    let ir = design.interreflection;
    let mut jtj = [[0.0; 5]; 5];
    let (mut cost, mut weight_sum) = (0.0, 0.0);
    for c in 0..CHANNELS {
        for (j, g) in design.geometry.iter().enumerate() {
            let w = data[c].weight(j);
            if w <= 0.0 {
                continue;
            }
            let f = design.factor[j];
            let (pred, jac) = if model == FitModel::Lambert {
                let l = f * g.lambert();
                let mut jac = [0.0; 5];
                jac[2 + c] = l;
                (x.albedo[c] * l, jac)
            } else {
                let (s, d) = (f * g.ts.value(sigma), f * g.on.value(sigma, ir));
                let (s1, d1) = (f * g.ts.dsigma(sigma), f * g.on.dsigma(sigma, ir));
                let mut jac = [x.specular * s1 + x.albedo[c] * d1, s, 0.0, 0.0, 0.0];
                jac[2 + c] = d;
                (x.specular * s + x.albedo[c] * d, jac)
            };
            let r = pred - data[c].values[j];
            cost += 0.5 * w * r * r;
            weight_sum += w;
            for a in 0..5 {
                for b in 0..5 {
                    jtj[a][b] += w * jac[a] * jac[b];
                }
            }
        }
    }
    finish_rgb(
        RgbFitResult {
            model,
            sigma,
            specular: x.specular,
            albedo: x.albedo,
            k: [0.0; CHANNELS],
            cost,
            rms: 0.0,
            iterations,
            status,
            stderr: RgbStdErrors::default(),
            at_bound: Vec::new(),
            n_valid,
            n_valid_captures,
            bic: 0.0,
        },
        weight_sum,
        &jtj,
        config,
    )
}

/// The standard error of k = a_s / (a_s + Y), Y = Σ w_c a_c, by first-order propagation of the
/// covariance s²·`inv` over the `free` parameters (σ, a_s, a_R, a_G, a_B by index):
///
///   ∂k/∂a_s = Y / (a_s + Y)²,   ∂k/∂a_c = −a_s w_c / (a_s + Y)²,   ∂k/∂σ = 0,
///   Var k = s² gᵀ (JᵀJ)⁻¹ g.
///
/// Parameters on a bound are held fixed, as for the other standard errors.
fn luminance_k_stderr(
    specular: f64,
    albedo: [f64; CHANNELS],
    free: &[usize],
    inv: &[[f64; 5]; 5],
    s2: f64,
) -> Option<f64> {
    let y: f64 = LUMINANCE.iter().zip(albedo).map(|(w, a)| w * a).sum();
    let t2 = (specular + y) * (specular + y);
    let g: Vec<f64> = free
        .iter()
        .map(|&i| match i {
            0 => 0.0,
            1 => y / t2,
            c => -specular * LUMINANCE[c - 2] / t2,
        })
        .collect();
    let mut var = 0.0;
    for (a, ga) in g.iter().enumerate() {
        for (b, gb) in g.iter().enumerate() {
            var += ga * inv[a][b] * gb;
        }
    }
    Some((s2 * var).sqrt()).filter(|v| v.is_finite())
}

/// k, RMS, bounds, standard errors, BIC and the singular status of a colour fit, from its final
/// statistics (computed here or by the GPU kernel): `jtj` over (σ, a_s, a_R, a_G, a_B).
pub fn finish_rgb(mut r: RgbFitResult, weight_sum: f64, jtj: &[[f64; 5]; 5], config: &FitConfig) -> RgbFitResult {
    let (model, sigma, cost, n_valid) = (r.model, r.sigma, r.cost, r.n_valid);
    let x = SharedNnls { specular: r.specular, albedo: r.albedo, objective: 0.0 };
    let names = ["sigma", "specular", "albedo.R", "albedo.G", "albedo.B"];
    let fitted: Vec<usize> = match model {
        FitModel::Lambert => vec![2, 3, 4],
        FitModel::OrenNayar => vec![0, 2, 3, 4],
        FitModel::Tson => vec![0, 1, 2, 3, 4],
    };
    let tol = config.xtol.max(1e-12);
    let value = [sigma, x.specular, x.albedo[0], x.albedo[1], x.albedo[2]];
    let on_bound = |i: usize| match i {
        0 => sigma <= config.sigma_min * (1.0 + tol) || sigma >= SIGMA_MAX * (1.0 - tol),
        _ => value[i] <= 0.0,
    };
    let at_bound: Vec<&'static str> = fitted.iter().filter(|&&i| on_bound(i)).map(|&i| names[i]).collect();
    let free: Vec<usize> = fitted.iter().copied().filter(|&i| !on_bound(i)).collect();
    let dof = n_valid as f64 - fitted.len() as f64;
    let s2 = if dof > 0.0 { 2.0 * cost / dof } else { f64::NAN };
    let mut stderr = RgbStdErrors::default();
    let mut status = r.status;
    let k = luminance_k(x.specular, x.albedo);
    match invert_sub(jtj, &free) {
        Some(inv) => {
            for (a, &i) in free.iter().enumerate() {
                let se = Some((s2 * inv[a][a]).sqrt()).filter(|v| v.is_finite());
                match i {
                    0 => stderr.sigma = se,
                    1 => stderr.specular = se,
                    c => stderr.albedo[c - 2] = se,
                }
            }
            if free.contains(&1) && k > tol && k < 1.0 - tol {
                stderr.k = luminance_k_stderr(x.specular, x.albedo, &free, &inv, s2);
            }
        }
        None if !free.is_empty() => status = Status::Singular,
        None => {}
    }
    let n = n_valid as f64;
    r.k = x.albedo.map(|a| if x.specular + a > 0.0 { x.specular / (x.specular + a) } else { 0.0 });
    r.rms = if weight_sum > 0.0 { (2.0 * cost / weight_sum).sqrt() } else { 0.0 };
    r.status = status;
    r.stderr = stderr;
    r.at_bound = at_bound;
    r.bic = n * (2.0 * cost / n).max(1e-300).ln() + fitted.len() as f64 * n.ln();
    r
}
