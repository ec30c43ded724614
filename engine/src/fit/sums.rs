//! Weighted sums over a fit's valid observations at one σ: what the separable solver, the linear
//! starts, the colour fit and the auto model's lobe probe are computed from (one pass over the
//! observations each; the GPU kernels accumulate the same sums).

use super::{Data, Design};

/// Weighted sums over the valid observations at one σ (S and D include the BRDF factor).
#[derive(Clone, Copy, Debug, Default)]
pub struct Sums {
    pub ss: f64,
    pub sd: f64,
    pub dd: f64,
    pub sy: f64,
    pub dy: f64,
    pub yy: f64,
    // With derivatives (′ = ∂/∂σ):
    pub s1s: f64,
    pub s1d: f64,
    pub d1s: f64,
    pub d1d: f64,
    pub s1s1: f64,
    pub s1d1: f64,
    pub d1d1: f64,
    pub s1y: f64,
    pub d1y: f64,
}

impl Sums {
    pub fn at(design: &Design, data: Data<'_>, sigma: f64, derivatives: bool) -> Sums {
        Sums::at_pair(design, data, sigma, sigma, derivatives)
    }

    /// With S at `sigma_s` and D at `sigma_d` (the auto model's lobe probe holds D's σ fixed).
    pub fn at_pair(design: &Design, data: Data<'_>, sigma_s: f64, sigma_d: f64, derivatives: bool) -> Sums {
        let sigma = sigma_s;
        let ir = design.interreflection;
        let mut t = Sums::default();
        for (j, g) in design.geometry.iter().enumerate() {
            let w = data.weight(j);
            if w <= 0.0 {
                continue;
            }
            let f = design.factor[j];
            let y = data.values[j];
            let (s, d) = (f * g.ts.value(sigma), f * g.on.value(sigma_d, ir));
            t.ss += w * s * s;
            t.sd += w * s * d;
            t.dd += w * d * d;
            t.sy += w * s * y;
            t.dy += w * d * y;
            t.yy += w * y * y;
            if derivatives {
                let (s1, d1) = (f * g.ts.dsigma(sigma), f * g.on.dsigma(sigma_d, ir));
                t.s1s += w * s1 * s;
                t.s1d += w * s1 * d;
                t.d1s += w * d1 * s;
                t.d1d += w * d1 * d;
                t.s1s1 += w * s1 * s1;
                t.s1d1 += w * s1 * d1;
                t.d1d1 += w * d1 * d1;
                t.s1y += w * s1 * y;
                t.d1y += w * d1 * y;
            }
        }
        t
    }
}
