//! The relighting texels ([`super::texels`]) resampled to another grid before they are relit, so
//! that a picture larger or smaller than the maps is relit at every pixel of its own (a highlight
//! under a near lamp keeps its shape) rather than scaled after it is drawn. Pixel centres align:
//! pixel X of W samples the maps at u = (X + ½)·w/W − ½ texels.
//!
//! - nearest: the texel under the pixel's centre;
//! - bilinear: the 2 × 2 texels around it, weights (1 − t, t) along each axis;
//! - bicubic: the 4 × 4 texels around it, Keys' cubic convolution with a = −½ (Catmull–Rom;
//!   R. Keys, "Cubic convolution interpolation for digital image processing", IEEE Trans. ASSP
//!   29(6), 1981): W(t) = (a + 2)|t|³ − (a + 3)|t|² + 1 for |t| ≤ 1,
//!   a|t|³ − 5a|t|² + 8a|t| − 4a for 1 < |t| < 2, 0 beyond.
//!
//! The border texels repeat past the edges. Invalid texels (failed fits) take no part: a pixel is
//! invalid where its nearest texel is, and elsewhere the valid texels' weights are renormalized;
//! bicubic falls back to bilinear where any of its 16 texels is invalid, for its negative weights
//! could otherwise be renormalized into any value. Bicubic's overshoot is clipped at the floors:
//! weights at 0, σ at 10⁻³ (as [`super::texels`] floors it).

use rayon::prelude::*;

/// How texels are interpolated to pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resample {
    Nearest,
    Bilinear,
    Bicubic,
}

impl Resample {
    pub fn name(self) -> &'static str {
        match self {
            Resample::Nearest => "nearest",
            Resample::Bilinear => "bilinear",
            Resample::Bicubic => "bicubic",
        }
    }
}

/// Keys' cubic convolution kernel at a = −½.
fn keys(t: f64) -> f64 {
    const A: f64 = -0.5;
    let t = t.abs();
    if t <= 1.0 {
        (A + 2.0) * t.powi(3) - (A + 3.0) * t * t + 1.0
    } else if t < 2.0 {
        A * t.powi(3) - 5.0 * A * t * t + 8.0 * A * t - 4.0 * A
    } else {
        0.0
    }
}

/// Where pixel `x` of `out` samples a row of `n` texels.
fn source(x: usize, out: usize, n: usize) -> f64 {
    (x as f64 + 0.5) * n as f64 / out as f64 - 0.5
}

/// The taps (texel index, weight) along one axis at source coordinate `u` over `n` texels.
fn taps(u: f64, n: usize, filter: Resample) -> Vec<(usize, f64)> {
    let clamp = |i: i64| i.clamp(0, n as i64 - 1) as usize;
    let base = u.floor();
    let t = u - base;
    let base = base as i64;
    match filter {
        Resample::Nearest => vec![(clamp((u + 0.5).floor() as i64), 1.0)],
        Resample::Bilinear => vec![(clamp(base), 1.0 - t), (clamp(base + 1), t)],
        Resample::Bicubic => (-1..=2).map(|d| (clamp(base + d), keys(t - d as f64))).collect(),
    }
}

/// `texels` of a `from` = (w, h) grid resampled to `to` = (W, H) with `filter`.
pub fn resample(texels: &[[f32; 4]], from: (usize, usize), to: (usize, usize), filter: Resample) -> Vec<[f32; 4]> {
    let (w, h) = from;
    assert_eq!(texels.len(), 2 * w * h, "two vectors per texel");
    if from == to {
        return texels.to_vec();
    }
    let valid = |i: usize| texels[2 * i + 1][1] != 0.0;
    let pixel = |x: usize, y: usize| -> [[f32; 4]; 2] {
        let (u, v) = (source(x, to.0, w), source(y, to.1, h));
        let nearest = |u: f64, n: usize| taps(u, n, Resample::Nearest)[0].0;
        let at = nearest(v, h) * w + nearest(u, w);
        if !valid(at) {
            return [[0.0; 4], [texels[2 * at + 1][0], 0.0, 0.0, 0.0]];
        }
        let blend = |filter: Resample| -> Option<[f64; 5]> {
            let (tu, tv) = (taps(u, w, filter), taps(v, h, filter));
            let (mut sum, mut weight) = ([0.0f64; 5], 0.0);
            for &(j, wy) in &tv {
                for &(i, wx) in &tu {
                    let t = j * w + i;
                    if !valid(t) {
                        if filter == Resample::Bicubic {
                            return None;
                        }
                        continue;
                    }
                    let k = wx * wy;
                    let [a, s] = [texels[2 * t], texels[2 * t + 1]];
                    for (c, value) in [a[0], a[1], a[2], a[3], s[0]].into_iter().enumerate() {
                        sum[c] += k * f64::from(value);
                    }
                    weight += k;
                }
            }
            (weight > 1e-9).then(|| sum.map(|s| s / weight))
        };
        let values = blend(filter).or_else(|| blend(Resample::Bilinear)).or_else(|| blend(Resample::Nearest));
        let [r, g, b, specular, sigma] = values.expect("the nearest texel is valid");
        let weight = |v: f64| v.max(0.0) as f32;
        [[weight(r), weight(g), weight(b), weight(specular)], [sigma.max(1e-3) as f32, 1.0, 0.0, 0.0]]
    };
    (0..to.1).into_par_iter().flat_map_iter(|y| (0..to.0).flat_map(move |x| pixel(x, y))).collect::<Vec<[f32; 4]>>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid whose texel (x, y) has albedo f(x, y) in every channel, σ 0.3, valid.
    fn grid(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Vec<[f32; 4]> {
        (0..w * h).flat_map(|i| [[f(i % w, i / w); 4], [0.3, 1.0, 0.0, 0.0]]).collect()
    }

    #[test]
    fn the_same_size_is_the_texels_themselves() {
        let t = grid(5, 3, |x, y| (x * 10 + y) as f32);
        assert_eq!(resample(&t, (5, 3), (5, 3), Resample::Bicubic), t);
    }

    #[test]
    fn nearest_at_twice_the_size_repeats_each_texel_over_two_by_two_pixels() {
        let t = grid(3, 2, |x, y| (x * 10 + y) as f32);
        let out = resample(&t, (3, 2), (6, 4), Resample::Nearest);
        for y in 0..4 {
            for x in 0..6 {
                assert_eq!(out[2 * (y * 6 + x)][0], (x / 2 * 10 + y / 2) as f32, "({x}, {y})");
            }
        }
    }

    #[test]
    fn bilinear_and_bicubic_reproduce_a_ramp_between_the_edges() {
        // Both filters reproduce linear functions exactly; the edges repeat the border texel.
        let t = grid(8, 8, |x, y| 1.0 + x as f32 + 0.5 * y as f32);
        for filter in [Resample::Bilinear, Resample::Bicubic] {
            let out = resample(&t, (8, 8), (32, 32), filter);
            for y in 8..24 {
                for x in 8..24 {
                    let (u, v) = (source(x, 32, 8), source(y, 32, 8));
                    let got = out[2 * (y * 32 + x)][0] as f64;
                    assert!((got - (1.0 + u + 0.5 * v)).abs() < 1e-4, "{filter:?} ({x}, {y}): {got}");
                }
            }
        }
    }

    #[test]
    fn bicubic_is_sharper_than_bilinear_and_clipped_at_zero() {
        // A step from 0 to 1: bicubic overshoots (clipped to 0 on the dark side, above 1 on the
        // bright side), bilinear does not.
        let t = grid(8, 1, |x, _| if x < 4 { 0.0 } else { 1.0 });
        let cubic = resample(&t, (8, 1), (64, 1), Resample::Bicubic);
        let linear = resample(&t, (8, 1), (64, 1), Resample::Bilinear);
        let values = |v: &[[f32; 4]]| (0..64).map(|x| v[2 * x][0]).collect::<Vec<_>>();
        let (cubic, linear) = (values(&cubic), values(&linear));
        assert!(cubic.iter().all(|&v| v >= 0.0) && cubic.iter().any(|&v| v > 1.0), "{cubic:?}");
        assert!(linear.iter().all(|&v| (0.0..=1.0).contains(&v)), "{linear:?}");
        // Steeper at the step: the pixels either side of it are further apart.
        assert!(cubic[32] - cubic[31] > linear[32] - linear[31], "{cubic:?} {linear:?}");
    }

    #[test]
    fn invalid_texels_stay_invalid_and_take_no_part() {
        // Texel (2, 2) failed; every other texel has albedo 0.5.
        let mut t = grid(5, 5, |_, _| 0.5);
        t[2 * 12] = [99.0; 4];
        t[2 * 12 + 1] = [0.3, 0.0, 0.0, 0.0];
        for filter in [Resample::Nearest, Resample::Bilinear, Resample::Bicubic] {
            let out = resample(&t, (5, 5), (20, 20), filter);
            for y in 0..20 {
                for x in 0..20 {
                    let [a, s] = [out[2 * (y * 20 + x)], out[2 * (y * 20 + x) + 1]];
                    let under_the_failed_texel = x / 4 == 2 && y / 4 == 2;
                    assert_eq!(s[1] == 0.0, under_the_failed_texel, "{filter:?} ({x}, {y})");
                    if !under_the_failed_texel {
                        assert!((a[0] - 0.5).abs() < 1e-6, "{filter:?} ({x}, {y}): {}", a[0]);
                    }
                }
            }
        }
    }
}
