//! The f64 model against the reference values of docs/reference-values.md, a textbook transcription of the formulas,
//! and central differences; stability at the degenerate and grazing directions.

use std::f64::consts::{FRAC_PI_2, PI};

use rand::{Rng, SeedableRng};
use tson_engine::geometry::{direction, NORMAL};
use tson_engine::model::{self, EvalOptions, Model, ObservationGeometry};

/// docs/reference-values.md#fig-3-reference-values: (θi, σ, k, values at signed θr = −60, −30, 0, 30, 60).
pub const REFERENCE: [(f64, f64, f64, [f64; 5]); 4] = [
    (75.0, 0.3524, 0.0268, [1.319, 0.997, 1.000, 1.126, 1.442]),
    (75.0, 0.3574, 0.005, [0.771, 0.866, 1.000, 1.163, 1.501]),
    (60.0, 0.1064, 0.3140, [6.798, 1.145, 1.000, 1.026, 1.077]),
    (60.0, 0.3819, 0.0808, [1.530, 1.127, 1.000, 0.972, 1.177]),
];

/// Signed θr (docs/model.md#geometry-and-conventions): positive toward the source at φ = 180°, negative toward the mirror.
fn signed_view(theta_r_deg: f64) -> (f64, f64) {
    if theta_r_deg >= 0.0 {
        (theta_r_deg.to_radians(), PI)
    } else {
        ((-theta_r_deg).to_radians(), 0.0)
    }
}

#[test]
fn reproduces_the_reference_table() {
    let opts = EvalOptions { normalized: true, ..Default::default() };
    for (theta_i, sigma, k, expected) in REFERENCE {
        let l = direction(theta_i.to_radians(), PI);
        for (theta_r, want) in [-60.0, -30.0, 0.0, 30.0, 60.0].into_iter().zip(expected) {
            let (t, p) = signed_view(theta_r);
            let got = model::value(Model::Tson, opts, l, direction(t, p), sigma, k);
            // The table is printed to 4 significant digits.
            assert!((got - want).abs() <= 6e-4 * want, "θi {theta_i} σ {sigma} θr {theta_r}: {got} vs {want}");
        }
    }
}

/// The formulas of docs/model.md#torrance-sparrow and #oren-nayar transcribed literally, with angles: valid away from the
/// degenerate directions, where the engine's reduced forms must agree with it.
fn textbook(theta_i: f64, phi_i: f64, theta_r: f64, phi_r: f64, sigma: f64, k: f64) -> f64 {
    let l = direction(theta_i, phi_i);
    let v = direction(theta_r, phi_r);
    let h = (l + v).normalize();
    let theta_a = h.z.acos();
    let g = (2.0 * h.z * l.z / l.dot(h)).min(2.0 * h.z * v.z / v.dot(h)).min(1.0).clamp(0.0, 1.0);
    let s_term = g * (-theta_a * theta_a / (2.0 * sigma * sigma)).exp() / (theta_r.cos() * theta_a.cos());
    let (alpha, beta) = (theta_r.max(theta_i), theta_r.min(theta_i));
    let c_phi = (phi_r - phi_i).cos();
    let s2 = sigma * sigma;
    let c1 = 1.0 - 0.5 * s2 / (s2 + 0.33);
    let c2 = if c_phi >= 0.0 {
        0.45 * s2 / (s2 + 0.09) * alpha.sin()
    } else {
        0.45 * s2 / (s2 + 0.09) * (alpha.sin() - (2.0 * beta / PI).powi(3))
    };
    let c3 = 0.125 * s2 / (s2 + 0.09) * (4.0 * alpha * beta / (PI * PI)).powi(2);
    let d_term =
        theta_i.cos() / PI * (c1 + c_phi * c2 * beta.tan() + (1.0 - c_phi.abs()) * c3 * ((alpha + beta) / 2.0).tan());
    k * s_term + (1.0 - k) * d_term
}

#[test]
fn matches_the_textbook_formulas() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for _ in 0..5000 {
        let (ti, tr) = (rng.random_range(0.01..1.5), rng.random_range(0.01..1.5));
        let (pi, pr) = (rng.random_range(-PI..PI), rng.random_range(-PI..PI));
        let (sigma, k) = (rng.random_range(0.05..1.5), rng.random_range(0.0..1.0));
        let want = textbook(ti, pi, tr, pr, sigma, k);
        let got = model::value(Model::Tson, EvalOptions::default(), direction(ti, pi), direction(tr, pr), sigma, k);
        assert!(
            (got - want).abs() <= 1e-10 * want.abs().max(1e-12),
            "{ti} {pi} {tr} {pr} {sigma} {k}: {got} vs {want}"
        );
    }
}

/// Directions biased toward the hard places: θ near 0 and 90°, θi = θr, the plane of incidence.
fn hard_direction_pair(rng: &mut impl Rng) -> (f64, f64, f64, f64) {
    let theta = |rng: &mut dyn rand::RngCore| match rng.random_range(0..4) {
        0 => FRAC_PI_2 - 10f64.powf(rng.random_range(-8.0..-1.0)),
        1 => 10f64.powf(rng.random_range(-8.0..-1.0)),
        _ => rng.random_range(0.0..FRAC_PI_2),
    };
    let ti = theta(rng);
    let tr = if rng.random_bool(0.1) { ti } else { theta(rng) };
    let pi = rng.random_range(-PI..PI);
    let pr = if rng.random_bool(0.2) { pi + PI } else { rng.random_range(-PI..PI) };
    (ti, pi, tr, pr)
}

#[test]
fn analytic_derivatives_match_central_differences() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut checked = 0;
    while checked < 2000 {
        let (ti, pi, tr, pr) = hard_direction_pair(&mut rng);
        let g = ObservationGeometry::new(direction(ti, pi), direction(tr, pr));
        let sigma = rng.random_range(0.02..1.5);
        let k = rng.random_range(0.0..1.0);
        let interreflection = rng.random_bool(0.5);
        let h = 1e-6 * sigma;
        let f = |s: f64| g.tson(s, k, interreflection);
        let numeric = (f(sigma + h) - f(sigma - h)) / (2.0 * h);
        let analytic = g.tson_dsigma(sigma, k, interreflection);
        let scale = f(sigma).abs() / sigma + analytic.abs();
        assert!(
            (numeric - analytic).abs() <= 1e-6 * scale + 1e-300,
            "dσ at θi {ti} φi {pi} θr {tr} φr {pr} σ {sigma}: {analytic} vs {numeric}"
        );
        // Each term separately, too.
        for (analytic, fd) in [
            (g.ts.dsigma(sigma), (g.ts.value(sigma + h) - g.ts.value(sigma - h)) / (2.0 * h)),
            (
                g.on.dsigma(sigma, interreflection),
                (g.on.value(sigma + h, interreflection) - g.on.value(sigma - h, interreflection)) / (2.0 * h),
            ),
        ] {
            assert!((fd - analytic).abs() <= 1e-6 * (analytic.abs() + f(sigma).abs() / sigma) + 1e-300);
        }
        // L is linear in k, so the difference quotient is exact up to rounding.
        let dk = g.tson_dk(sigma, interreflection);
        let fdk = (g.tson(sigma, k + 1e-3, interreflection) - g.tson(sigma, k - 1e-3, interreflection)) / 2e-3;
        assert!((fdk - dk).abs() <= 1e-9 * (dk.abs() + f(sigma).abs()) + 1e-300);
        checked += 1;
    }
}

#[test]
fn finite_everywhere_on_the_hemisphere() {
    let thetas = [0.0, 1e-9, 0.3, 1.0, FRAC_PI_2 - 1e-9, FRAC_PI_2];
    let phis = [0.0, 1.0, PI / 2.0, PI, -PI + 1e-12];
    for &ti in &thetas {
        for &tr in &thetas {
            for &pi in &phis {
                for &pr in &phis {
                    for sigma in [1e-3, 0.1, 0.5, 1.5] {
                        let g = ObservationGeometry::new(direction(ti, pi), direction(tr, pr));
                        for interreflection in [false, true] {
                            for v in [
                                g.ts.value(sigma),
                                g.ts.dsigma(sigma),
                                g.on.value(sigma, interreflection),
                                g.on.dsigma(sigma, interreflection),
                                g.tson(sigma, 0.5, interreflection),
                                g.tson_dsigma(sigma, 0.5, interreflection),
                            ] {
                                assert!(v.is_finite(), "{ti} {pi} {tr} {pr} {sigma}: {v}");
                            }
                        }
                        assert!(g.ts.value(sigma) >= 0.0);
                        // Eq. 3 itself dips below 0 toward forward grazing (cos(φr−φi) < 0, θi and
                        // θr near 90°, large σ: C2 tan β tends to 0.86 s/(s+0.09) > C1); elsewhere
                        // it is non-negative.
                        if (pr - pi).cos() >= 0.0 {
                            assert!(g.on.value(sigma, false) >= 0.0, "D < 0 at {ti} {pi} {tr} {pr}");
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn azimuth_does_not_matter_at_the_normal() {
    // θr = 0: every φr is the same direction, and θi = 0 likewise.
    let l = direction(0.7, 2.0);
    let base = model::value(Model::Tson, EvalOptions::default(), l, direction(0.0, 0.0), 0.3, 0.2);
    for phi in [-3.0, -1.0, 0.5, 3.1] {
        let v = model::value(Model::Tson, EvalOptions::default(), l, direction(0.0, phi), 0.3, 0.2);
        assert_eq!(v, base);
        let w = model::value(Model::Tson, EvalOptions::default(), direction(0.0, phi), l, 0.3, 0.2);
        assert!(w.is_finite());
    }
    assert_eq!(direction(0.0, 1.0), NORMAL);
}

#[test]
fn grazing_limit_is_continuous() {
    // S stays finite and continuous as θr → 90° (docs/model.md#torrance-sparrow: G/cos θr = 2(n·h)/(v·h)).
    let l = direction(1.0, PI);
    let at = |tr: f64| model::value(Model::TorranceSparrow, EvalOptions::default(), l, direction(tr, 0.0), 0.5, 1.0);
    let (a, b) = (at(FRAC_PI_2), at(FRAC_PI_2 - 1e-7));
    assert!(a.is_finite() && (a - b).abs() <= 1e-5 * a, "{a} {b}");
}

#[test]
fn lambert_and_k_extremes() {
    let (l, v) = (direction(0.4, 0.0), direction(0.9, 2.0));
    let g = ObservationGeometry::new(l, v);
    assert_eq!(Model::Lambert.radiance(&g, 0.3, 0.5, false), 0.4f64.cos() / PI);
    assert_eq!(Model::Tson.radiance(&g, 0.3, 0.0, false), g.on.value(0.3, false));
    assert_eq!(Model::Tson.radiance(&g, 0.3, 1.0, false), g.ts.value(0.3));
    // D → Lambert as σ → 0.
    assert!((g.on.value(1e-8, false) - g.lambert()).abs() < 1e-14);
}
