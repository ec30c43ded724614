//! glTF 2.0's BRDF for a dielectric (metallic 0) with `KHR_materials_specular` (specularFactor 1,
//! a grey specular colour), as the glTF 2.0 specification's Appendix B and the extension define it:
//!
//!   f = (1 − F) · ρ/π + F · D(h) · V(l, v)
//!   F = F0 + (1 − F0) (1 − v·h)⁵                                     (Schlick)
//!   D = α² / (π ((n·h)² (α² − 1) + 1)²),   α = roughness²              (Trowbridge–Reitz, "GGX")
//!   V = 1 / ((n·l + √(α² + (1 − α²)(n·l)²)) · (n·v + √(α² + (1 − α²)(n·v)²)))   (separable Smith)
//!
//! F0 = min(0.04 · specularColor, 1): with specularColorFactor 25 the specular colour texture's
//! decoded value is F0 itself. The same D and V with α = roughness² are MaterialX's and OpenPBR's
//! GGX lobe.

use glam::DVec3;

/// The direction-only quantities of one (l, v) pair.
#[derive(Clone, Copy, Debug, Default)]
pub struct GgxTerms {
    pub nl: f64,
    pub nv: f64,
    /// (n·h)².
    pub nh2: f64,
    /// (1 − v·h)⁵, Schlick's factor.
    pub schlick: f64,
}

impl GgxTerms {
    pub fn new(l: DVec3, v: DVec3) -> GgxTerms {
        let sum = l + v;
        let len = sum.length();
        if len <= 0.0 {
            return GgxTerms::default();
        }
        let h = sum / len;
        let vh = 0.5 * len;
        GgxTerms { nl: l.z.max(0.0), nv: v.z.max(0.0), nh2: h.z * h.z, schlick: (1.0 - vh).max(0.0).powi(5) }
    }

    /// D · V for roughness² = α.
    pub fn specular(&self, alpha: f64) -> f64 {
        if self.nl <= 0.0 || self.nv <= 0.0 {
            return 0.0;
        }
        let a2 = alpha * alpha;
        let q = self.nh2 * (a2 - 1.0) + 1.0;
        let d = a2 / (std::f64::consts::PI * q * q);
        let gl = self.nl + (a2 + (1.0 - a2) * self.nl * self.nl).sqrt();
        let gv = self.nv + (a2 + (1.0 - a2) * self.nv * self.nv).sqrt();
        d / (gl * gv)
    }

    /// Schlick's F for F0.
    pub fn fresnel(&self, f0: f64) -> f64 {
        f0 + (1.0 - f0) * self.schlick
    }

    /// f = ρ·A + B: the BRDF's diffuse factor A = (1 − F)/π and specular part B = F·D·V.
    pub fn parts(&self, roughness: f64, f0: f64) -> (f64, f64) {
        let f = self.fresnel(f0);
        ((1.0 - f) / std::f64::consts::PI, f * self.specular(roughness * roughness))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::direction;

    /// D is a distribution of normals: ∫ D(h) (n·h) dω_h = 1 over the hemisphere.
    #[test]
    fn the_normal_distribution_is_normalized() {
        for alpha in [0.05, 0.2, 0.6, 1.0] {
            let a2: f64 = alpha * alpha;
            let n = 400_000;
            let mut total = 0.0;
            for i in 0..n {
                let c = (i as f64 + 0.5) / n as f64;
                let q = c * c * (a2 - 1.0) + 1.0;
                total += a2 / (std::f64::consts::PI * q * q) * c * (2.0 * std::f64::consts::PI / n as f64);
            }
            assert!((total - 1.0).abs() < 2e-3, "α = {alpha}: {total}");
        }
        let t = GgxTerms::new(direction(0.3, 0.0), direction(0.3, std::f64::consts::PI));
        assert!((t.nh2 - 1.0).abs() < 1e-12 && t.schlick < 1e-3);
    }
}
