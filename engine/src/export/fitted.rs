//! The fitted conversion (docs/export.md#the-fitted-targets): for each texel, glTF's dielectric
//! BRDF (`ggx`) with F0 = 1, f = ρ_e/π + w·D·V (no Fresnel variation, as TSON has none: F = 1 in
//! the paper), fitted to the texel's TSON BRDF over the hemisphere, and the conversion error.
//!
//! The design is a dense set of (l, v) pairs: l on `RINGS` rings of equal solid angle at φ = 0
//! (the surfaces are isotropic), and for each l the half vectors h on `HALF_RINGS` rings with
//! θh = 90°·u² (dense near the normal, where a sharp lobe lives) at `AZIMUTHS` azimuths in
//! [0°, 180°] (the mirror half is the same by symmetry), v = 2(l·h)h − l where it is above the
//! horizon. Every pair weighs cos θi · cos θr · dω_v with dω_v = 4 (v·h) dω_h (projected solid
//! angle for the light and the view). The fit minimises
//!
//!   Σ_j c_j (f_glTF(l_j, v_j) − f_TSON(l_j, v_j))²,   f_TSON = (a_s S + a_c D) / cos θi
//!
//! over roughness r ∈ [0.02, 1] (a grid, then a golden-section search), with ρ_e ≥ 0 and w ≥ 0
//! solved exactly at each r (they enter linearly: non-negative least squares in two columns); ρ_e
//! per channel is then solved at the grey fit's (r, w). The conversion error is the relative RMS over the design,
//! √(Σ_c Σ_j w_j (f_glTF − f_TSON)² / Σ_c Σ_j w_j f_TSON²). CPU, f64, one texel per task.

use rayon::prelude::*;

use super::ggx::GgxTerms;
use super::textures::MaterialWeights;
use crate::fit::nnls::nnls2;
use crate::geometry::direction;
use crate::model::oren_nayar::OnTerms;
use crate::model::torrance_sparrow::TsTerms;

pub const RINGS: usize = 9;
pub const HALF_RINGS: usize = 32;
pub const AZIMUTHS: usize = 13;
/// The roughness range of the fit: below 0.02 (α = 4·10⁻⁴) GGX is a mirror to every renderer.
pub const ROUGHNESS_MIN: f64 = 0.02;
const ROUGHNESS_STEPS: usize = 50;
const GOLDEN_STEPS: usize = 16;

/// One pair of the design.
#[derive(Clone, Copy, Debug)]
struct Pair {
    weight: f64,
    cos_i: f64,
    ts: TsTerms,
    on: OnTerms,
    ggx: GgxTerms,
}

/// The design's pairs, shared by every texel.
pub struct Design {
    pairs: Vec<Pair>,
}

impl Default for Design {
    fn default() -> Self {
        Self::new()
    }
}

impl Design {
    pub fn new() -> Design {
        use std::f64::consts::{FRAC_PI_2, PI};
        let mut pairs = Vec::new();
        for i in 0..RINGS {
            let l = direction(((i as f64 + 0.5) / RINGS as f64).acos(), 0.0);
            for k in 0..HALF_RINGS {
                // θh = 90° · u², dense near the normal where a sharp lobe lives.
                let u = (k as f64 + 0.5) / HALF_RINGS as f64;
                let (theta_h, d_theta_h) = (FRAC_PI_2 * u * u, PI * u / HALF_RINGS as f64);
                for a in 0..AZIMUTHS {
                    let phi_h = PI * a as f64 / (AZIMUTHS - 1) as f64;
                    // The two ends of [0°, 180°] stand for half an azimuth step each.
                    let d_phi_h = PI / (AZIMUTHS - 1) as f64 * if a == 0 || a == AZIMUTHS - 1 { 0.5 } else { 1.0 };
                    let h = direction(theta_h, phi_h);
                    let v = 2.0 * l.dot(h) * h - l;
                    if v.z <= 1e-6 {
                        continue;
                    }
                    // dω_v = 4 (v·h) dω_h, dω_h = sin θh dθh dφh.
                    let d_omega_v = 4.0 * v.dot(h) * theta_h.sin() * d_theta_h * d_phi_h;
                    pairs.push(Pair {
                        weight: l.z * v.z * d_omega_v,
                        cos_i: l.z,
                        ts: TsTerms::new(l, v),
                        on: OnTerms::new(l, v),
                        ggx: GgxTerms::new(l, v),
                    });
                }
            }
        }
        Design { pairs }
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

/// One texel's fitted glTF parameters and its conversion error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GgxFit {
    pub roughness: f64,
    /// The specular weight w (glTF's specularFactor, with F0 = 1).
    pub specular: f64,
    /// The diffuse part ρ_e = (1 − w)·baseColor per channel.
    pub albedo: [f64; 3],
    /// Relative RMS of f_glTF − f_TSON over the design.
    pub error: f64,
}

/// The TSON BRDF's two parts per pair, S/cos θi and D/cos θi, at σ.
fn tson_parts(design: &Design, sigma: f64) -> Vec<(f64, f64)> {
    design.pairs.iter().map(|p| (p.ts.value(sigma) / p.cos_i, p.on.value(sigma, false) / p.cos_i)).collect()
}

/// At roughness r, the best non-negative diffuse ρ_e and specular weight w for targets y, and the
/// weighted misfit's objective (½ xᵀAx − bᵀx of the normal equations; lower is better).
fn solve_at(design: &Design, y: &[f64], roughness: f64) -> (f64, f64, f64) {
    let alpha = roughness * roughness;
    let a = 1.0 / std::f64::consts::PI;
    let (mut aa, mut ab, mut bb, mut ay, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (p, &yj) in design.pairs.iter().zip(y) {
        let b = p.ggx.specular(alpha);
        aa += p.weight * a * a;
        ab += p.weight * a * b;
        bb += p.weight * b * b;
        ay += p.weight * a * yj;
        by += p.weight * b * yj;
    }
    let n = nnls2([aa, ab, bb], [ay, by]);
    (n.x[0], n.x[1], n.objective)
}

/// Fits one texel of weights (σ, a_s, a_c per channel): r on a grid of `ROUGHNESS_STEPS`, then a
/// golden-section search between the best point's neighbours; ρ_e per channel at the grey fit's
/// (r, w); then the bounds of glTF's parameters (w ≤ 1, ρ_e ≤ 1 − w).
pub fn fit_texel(design: &Design, sigma: f64, specular: f64, albedo: [f64; 3]) -> GgxFit {
    let parts = tson_parts(design, sigma);
    let grey = (albedo[0] + albedo[1] + albedo[2]) / 3.0;
    let target = |a: f64| parts.iter().map(|&(s, d)| specular * s + a * d).collect::<Vec<f64>>();
    let y = target(grey);
    let r_at = |i: usize| ROUGHNESS_MIN + (1.0 - ROUGHNESS_MIN) * i as f64 / (ROUGHNESS_STEPS - 1) as f64;
    let costs: Vec<f64> = (0..ROUGHNESS_STEPS).map(|i| solve_at(design, &y, r_at(i)).2).collect();
    let best = (0..ROUGHNESS_STEPS).min_by(|&a, &b| costs[a].total_cmp(&costs[b])).unwrap_or(0);
    let (mut lo, mut hi) = (r_at(best.saturating_sub(1)), r_at((best + 1).min(ROUGHNESS_STEPS - 1)));
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..GOLDEN_STEPS {
        let (a, b) = (hi - golden * (hi - lo), lo + golden * (hi - lo));
        if solve_at(design, &y, a).2 <= solve_at(design, &y, b).2 {
            hi = b;
        } else {
            lo = a;
        }
    }
    let mut roughness = 0.5 * (lo + hi);
    if costs[best] < solve_at(design, &y, roughness).2 {
        roughness = r_at(best);
    }
    let alpha = roughness * roughness;
    let weight = solve_at(design, &y, roughness).1.min(1.0);
    let inv_pi = 1.0 / std::f64::consts::PI;
    let (mut num, mut den) = (0.0, 0.0);
    let mut rho = [0.0; 3];
    for c in 0..3 {
        let yc = target(albedo[c]);
        let (mut saa, mut sab) = (0.0, 0.0);
        for (p, &yj) in design.pairs.iter().zip(&yc) {
            saa += p.weight * inv_pi * inv_pi;
            sab += p.weight * inv_pi * (yj - weight * p.ggx.specular(alpha));
        }
        rho[c] = (sab / saa).clamp(0.0, 1.0 - weight);
        for (p, &yj) in design.pairs.iter().zip(&yc) {
            let f = rho[c] * inv_pi + weight * p.ggx.specular(alpha);
            num += p.weight * (f - yj).powi(2);
            den += p.weight * yj * yj;
        }
    }
    let error = if den > 0.0 { (num / den).sqrt() } else { 0.0 };
    GgxFit { roughness, specular: weight, albedo: rho, error }
}

/// Fits every texel (in parallel); a black texel (a failed fit) gets ρ = 0, F0 = 0, r = 1, error 0.
pub fn fit_all(design: &Design, weights: &MaterialWeights) -> Vec<GgxFit> {
    (0..weights.sigma.len())
        .into_par_iter()
        .map(|i| {
            let a = weights.albedo[i].map(f64::from);
            let s = f64::from(weights.specular[i]);
            if s == 0.0 && a == [0.0; 3] {
                return GgxFit { roughness: 1.0, ..GgxFit::default() };
            }
            fit_texel(design, f64::from(weights.sigma[i]), s, a)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Lambertian texel (σ → 0: Oren–Nayar is Lambert's law, a_s = 0) is glTF's diffuse lobe
    /// alone: the fit finds no specular, the albedo per channel, and an error of the size of
    /// C1's 1 − 0.5 σ²/(σ² + 0.33) departure from 1.
    #[test]
    fn a_lambertian_texel_fits_with_no_specular() {
        let design = Design::new();
        let fit = fit_texel(&design, 1e-3, 0.0, [0.2, 0.5, 0.8]);
        assert!(fit.specular < 1e-4, "{fit:?}");
        for (c, want) in [0.2, 0.5, 0.8].into_iter().enumerate() {
            assert!((fit.albedo[c] - want).abs() < 1e-5 * want, "{fit:?}");
        }
        assert!(fit.error < 1e-5, "{fit:?}");
    }

    /// The check: a glossy TSON texel with σ = 0.1 (the smooth tile's lobe) is fitted by
    /// GGX with α = r² between 0.7 and 1.1 times the small-angle match √2·σ and a conversion
    /// error below 10 % (docs/export.md's bound).
    #[test]
    fn a_sharp_tson_lobe_fits_ggx_within_the_stated_bound() {
        let design = Design::new();
        let fit = fit_texel(&design, 0.1, 0.05, [0.5; 3]);
        let alpha = fit.roughness * fit.roughness;
        let small_angle = 2f64.sqrt() * 0.1;
        assert!((0.7 * small_angle..1.1 * small_angle).contains(&alpha), "{fit:?}: α = {alpha}");
        assert!(fit.specular > 0.0 && fit.albedo[0] > 0.3, "{fit:?}");
        assert!(fit.error < 0.1, "{fit:?}");
    }

    /// The paper's four samples (docs/reference-values.md's fits: brick, painted brick, smooth
    /// tile, rough tile) at albedo 0.5: the conversion errors docs/export.md quotes, each within
    /// 0.005 of the figure there.
    #[test]
    fn the_papers_four_samples_convert_with_the_documented_errors() {
        let design = Design::new();
        let mut bad = Vec::new();
        for (name, sigma, k, documented) in [
            ("brick", 0.3524, 0.0268, 0.1317),
            ("painted brick", 0.3574, 0.005, 0.1527),
            ("smooth tile", 0.1064, 0.3140, 0.2190),
            ("rough tile", 0.3819, 0.0808, 0.2083),
        ] {
            let fit = fit_texel(&design, sigma, 0.5 * k, [0.5 * (1.0 - k); 3]);
            eprintln!("{name}: σ {sigma}, k {k}: {fit:?}");
            bad.extend(((fit.error - documented).abs() >= 0.005).then(|| format!("{name}: {fit:?}")));
        }
        assert!(bad.is_empty(), "{bad:?}");
    }
}
