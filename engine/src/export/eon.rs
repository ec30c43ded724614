//! OpenPBR's diffuse lobe, the energy-preserving Oren–Nayar model (EON: Portsmouth, Kutz and
//! Hill, "EON: A practical energy-preserving rough diffuse BRDF", JCGT 2025; the OpenPBR
//! specification's base substrate; Blender's Principled BSDF from 4.3), with albedo ρ and
//! roughness r ∈ [0, 1], from Fujii's improved Oren–Nayar (FON) single scattering and an
//! analytic multiple-scattering lobe:
//!
//!   f = ρ·f_ss + ρ_ms·f_ms
//!   f_ss = A_F (1 + r·s/t) / π,    A_F = 1 / (1 + c1·r),    c1 = 1/2 − 2/(3π)
//!   s = l·v − μi μo,    t = max(μi, μo) where s > 0, else 1
//!   f_ms = (1 − E_F(μi)) (1 − E_F(μo)) / (π (1 − Ē_F))
//!   ρ_ms = ρ² Ē_F / (1 − ρ (1 − Ē_F)),    Ē_F = A_F (1 + c2·r),    c2 = 2/3 − 28/(15π)
//!   E_F(μ) = A_F + (r A_F / π) · G(μ),
//!   G(μ) = sinθ (θ − sinθ cosθ) + (2/3) ((sinθ/cosθ)(1 − sin³θ) − sinθ)
//!
//! E_F is FON's directional albedo at ρ = 1 and Ē_F its cosine-weighted mean, so a white
//! surface (ρ = 1) reflects all the light at every angle; at r = 0 the lobe is Lambert's, ρ/π.

use std::f64::consts::PI;

use glam::DVec3;

const C1: f64 = 0.5 - 2.0 / (3.0 * PI);
const C2: f64 = 2.0 / 3.0 - 28.0 / (15.0 * PI);
/// The guard of the multiple-scattering lobe's factors (the reference code's), where they vanish
/// at r = 0.
const EPS: f64 = 1e-7;

/// The direction-only quantities of one (l, v) pair.
#[derive(Clone, Copy, Debug, Default)]
pub struct EonTerms {
    pub mu_i: f64,
    pub mu_o: f64,
    /// s/t.
    pub s_over_t: f64,
}

impl EonTerms {
    pub fn new(l: DVec3, v: DVec3) -> EonTerms {
        let (mu_i, mu_o) = (l.z, v.z);
        let s = l.dot(v) - mu_i * mu_o;
        EonTerms { mu_i, mu_o, s_over_t: if s > 0.0 { s / mu_i.max(mu_o) } else { s } }
    }

    /// f_ss: the single-scattering lobe per unit albedo.
    pub fn single(&self, r: f64) -> f64 {
        (1.0 + r * self.s_over_t) / ((1.0 + C1 * r) * PI)
    }

    /// f_ms: the multiple-scattering lobe per unit ρ_ms.
    pub fn multiple(&self, r: f64) -> f64 {
        let out = |mu: f64| (1.0 - directional_albedo(mu, r)).max(EPS);
        out(self.mu_i) * out(self.mu_o) / (PI * (1.0 - average_albedo(r)).max(EPS))
    }

    /// f for albedo ρ.
    pub fn value(&self, rho: f64, r: f64) -> f64 {
        rho * self.single(r) + multiple_albedo(rho, r) * self.multiple(r)
    }
}

/// E_F(μ): FON's directional albedo at ρ = 1.
pub fn directional_albedo(mu: f64, r: f64) -> f64 {
    let a = 1.0 / (1.0 + C1 * r);
    let mu = mu.clamp(1e-12, 1.0);
    let sin = (1.0 - mu * mu).max(0.0).sqrt();
    let g = sin * (mu.acos() - sin * mu) + (2.0 / 3.0) * ((sin / mu) * (1.0 - sin * sin * sin) - sin);
    a + (r * a / PI) * g
}

/// Ē_F: E_F's cosine-weighted mean over the hemisphere.
pub fn average_albedo(r: f64) -> f64 {
    (1.0 + C2 * r) / (1.0 + C1 * r)
}

/// ρ_ms for albedo ρ.
pub fn multiple_albedo(rho: f64, r: f64) -> f64 {
    let e = average_albedo(r);
    rho * rho * e / (1.0 - rho * (1.0 - e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::direction;

    /// ∫ f cos θo dω_o at one incidence, by the midpoint rule in (cos θo, φo).
    fn reflected(theta_i: f64, f: impl Fn(&EonTerms) -> f64) -> f64 {
        let l = direction(theta_i, 0.0);
        let (n_mu, n_phi) = (400, 400);
        let mut total = 0.0;
        for a in 0..n_mu {
            let mu = (a as f64 + 0.5) / n_mu as f64;
            for b in 0..n_phi {
                let phi = 2.0 * PI * (b as f64 + 0.5) / n_phi as f64;
                total += f(&EonTerms::new(l, direction(mu.acos(), phi))) * mu;
            }
        }
        total * 2.0 * PI / (n_mu * n_phi) as f64
    }

    /// The white furnace: at ρ = 1 every incidence reflects all the light, at any roughness, and
    /// E_F is the single-scattering lobe's own albedo.
    #[test]
    fn a_white_surface_reflects_all_the_light() {
        for r in [0.0, 0.3, 1.0] {
            for theta in [0.0, 0.7, 1.3] {
                let all = reflected(theta, |t| t.value(1.0, r));
                assert!((all - 1.0).abs() < 2e-3, "r {r}, θi {theta}: {all}");
                let (single, want) = (reflected(theta, |t| t.single(r)), directional_albedo(theta.cos(), r));
                assert!((single - want).abs() < 2e-3, "r {r}, θi {theta}: {single} against E_F {want}");
            }
        }
    }

    /// At r = 0 the lobe is Lambert's (to the guard's 10⁻⁷ of the multiple-scattering lobe).
    #[test]
    fn at_zero_roughness_it_is_lambert() {
        let t = EonTerms::new(direction(0.4, 0.0), direction(1.1, 2.0));
        assert!((t.value(0.6, 0.0) - 0.6 / PI).abs() < 1e-7);
    }
}
