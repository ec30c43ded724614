//! The Fisher information a capture gives about one texel's parameters, and what a new capture
//! adds to it (docs/planning.md#the-criterion).
//!
//! A texel's measurement under (l, v) is y = a·L(σ, k) with L = k·S + (1 − k)·D (eq. 4). Its
//! Jacobian row over θ = (σ, k, ln a) is
//!
//!   j = a · (k ∂S/∂σ + (1 − k) ∂D/∂σ,  S − D,  L)
//!
//! (ln a rather than a, so that the three columns share one scale and the information of a dark
//! texel is that of a bright one times a²). With independent noise of variance 1/w per
//! measurement the information is M = Σ w·j·jᵀ = JᵀWJ, and the covariance of the least-squares
//! estimate is M⁻¹ (Cramér–Rao). A D-optimal design maximizes log det M: the volume of the
//! confidence ellipsoid shrinks by det(M)^(−1/2). Adding one capture (j, w) changes it by the
//! matrix determinant lemma
//!
//!   log det(M + w·j·jᵀ) − log det M = ln(1 + w·jᵀ M⁻¹ j),
//!
//! one quadratic form per candidate instead of a determinant.
//!
//! The covariance itself takes the capture in by Sherman–Morrison: with u = M⁻¹ j,
//!
//!   (M + w·j·jᵀ)⁻¹ = M⁻¹ − w·u·uᵀ / (1 + w·jᵀu),
//!
//! so the variance of σ falls by w·u_σ²/(1 + w·jᵀu), that of k by w·u_k²/(1 + w·jᵀu): what the
//! A-criterion of `greedy` adds up.

use nalgebra::{Matrix3, Vector3};

use crate::model::ObservationGeometry;

/// One texel's parameters as the planner linearizes around them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Radians.
    pub sigma: f64,
    pub k: f64,
    /// The scale a of y = a·L (the diffuse albedo is a·(1 − k)).
    pub scale: f64,
}

/// The prediction y = a·L(σ, k) and its Jacobian row over (σ, k, ln a) at one observation.
pub fn jacobian(g: &ObservationGeometry, p: &Params) -> (f64, Vector3<f64>) {
    let (s, d) = (g.ts.value(p.sigma), g.on.value(p.sigma, false));
    let (ds, dd) = (g.ts.dsigma(p.sigma), g.on.dsigma(p.sigma, false));
    let l = p.k * s + (1.0 - p.k) * d;
    let a = p.scale;
    (a * l, Vector3::new(a * (p.k * ds + (1.0 - p.k) * dd), a * (s - d), a * l))
}

/// The information matrix M = Σ w·j·jᵀ over (σ, k, ln a).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Information(pub Matrix3<f64>);

impl Information {
    pub fn zero() -> Information {
        Information(Matrix3::zeros())
    }

    /// c·I: a prior of the same information about every parameter.
    pub fn isotropic(c: f64) -> Information {
        Information(Matrix3::identity() * c)
    }

    /// Adds one measurement of Jacobian row `j` and weight `w` (1/variance).
    pub fn add(&mut self, j: &Vector3<f64>, w: f64) {
        self.0 += j * j.transpose() * w;
    }

    /// log det M by Cholesky; −∞ where M is not positive definite.
    pub fn log_det(&self) -> f64 {
        match self.0.cholesky() {
            Some(c) => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
            None => f64::NEG_INFINITY,
        }
    }

    /// M⁻¹, where M is positive definite.
    pub fn inverse(&self) -> Option<Matrix3<f64>> {
        self.0.cholesky().map(|c| c.inverse())
    }
}

/// The increase of log det M from one measurement (j, w), given M⁻¹: ln(1 + w·jᵀ M⁻¹ j) (the
/// matrix determinant lemma).
pub fn gain(inverse: &Matrix3<f64>, j: &Vector3<f64>, w: f64) -> f64 {
    (w * j.dot(&(inverse * j))).max(0.0).ln_1p()
}

/// How much one measurement (j, w) lowers the variances of σ and of k, given M⁻¹ (Sherman–Morrison).
pub fn variance_reduction(inverse: &Matrix3<f64>, j: &Vector3<f64>, w: f64) -> (f64, f64) {
    let u = inverse * j;
    let d = 1.0 + w * j.dot(&u);
    (w * u[0] * u[0] / d, w * u[1] * u[1] / d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::direction;

    fn geometry(ti: f64, tr: f64, dphi: f64) -> ObservationGeometry {
        ObservationGeometry::new(
            direction(ti.to_radians(), std::f64::consts::PI),
            direction(tr.to_radians(), (180.0 + dphi).to_radians()),
        )
    }

    /// The lemma against the determinants themselves and Sherman–Morrison against the inverses, on
    /// small designs of random captures, and the Jacobian against central differences of the model.
    #[test]
    fn the_gains_are_what_determinants_and_inverses_computed_by_brute_force_give() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for case in 0..50 {
            let p = Params {
                sigma: rng.random_range(0.05..0.8),
                k: rng.random_range(0.0..0.9),
                scale: rng.random_range(0.1..3.0),
            };
            let mut m = Information::zero();
            for _ in 0..(3 + case % 5) {
                let g =
                    geometry(rng.random_range(0.0..85.0), rng.random_range(0.0..85.0), rng.random_range(0.0..360.0));
                m.add(&jacobian(&g, &p).1, rng.random_range(0.2..5.0));
            }
            let inverse = m.inverse().expect("three or more generic captures determine the parameters");
            let g = geometry(rng.random_range(0.0..85.0), rng.random_range(0.0..85.0), rng.random_range(0.0..360.0));
            let (j, w) = (jacobian(&g, &p).1, rng.random_range(0.2..5.0));
            let mut after = m;
            after.add(&j, w);
            let brute = after.log_det() - m.log_det();
            let lemma = gain(&inverse, &j, w);
            assert!((brute - lemma).abs() <= 1e-9 * (1.0 + brute.abs()), "case {case}: {brute} vs {lemma}");
            assert!(lemma >= 0.0);
            let after_inverse = after.inverse().unwrap();
            let (ds, dk) = variance_reduction(&inverse, &j, w);
            let (bs, bk) = (inverse[(0, 0)] - after_inverse[(0, 0)], inverse[(1, 1)] - after_inverse[(1, 1)]);
            assert!(
                (ds - bs).abs() <= 1e-7 * inverse[(0, 0)] && (dk - bk).abs() <= 1e-7 * inverse[(1, 1)],
                "case {case}"
            );
        }
        let g = geometry(30.0, 40.0, 10.0);
        let p = Params { sigma: 0.3, k: 0.2, scale: 1.7 };
        let (y, j) = jacobian(&g, &p);
        let h = 1e-6;
        let y_at = |q: Params| jacobian(&g, &q).0;
        let numeric = [
            (y_at(Params { sigma: p.sigma + h, ..p }) - y_at(Params { sigma: p.sigma - h, ..p })) / (2.0 * h),
            (y_at(Params { k: p.k + h, ..p }) - y_at(Params { k: p.k - h, ..p })) / (2.0 * h),
            // ∂y/∂ln a = a ∂y/∂a = y.
            y,
        ];
        for (a, (n, c)) in numeric.iter().zip(j.iter()).enumerate() {
            assert!((n - c).abs() <= 1e-6 * (1.0 + c.abs()), "column {a}: {n} vs {c}");
        }
    }

    #[test]
    fn a_singular_information_has_no_log_det() {
        let mut m = Information::zero();
        let g = geometry(30.0, 0.0, 0.0);
        m.add(&jacobian(&g, &Params { sigma: 0.3, k: 0.1, scale: 1.0 }).1, 1.0);
        assert_eq!(m.log_det(), f64::NEG_INFINITY);
        assert!(m.inverse().is_none());
        assert!(Information::isotropic(2.0).log_det() - 3.0 * 2f64.ln() < 1e-12);
    }
}
