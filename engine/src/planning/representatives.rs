//! Representative texels: the fitted texels clustered by their parameters, each cluster standing
//! for its share of the sample's area (docs/planning.md#representative-texels). A capture's
//! value to a million texels is then its value to a few dozen, weighed by area.
//!
//! k-means (Lloyd's iterations from a k-means++ start, MacQueen 1967; Arthur & Vassilvitskii 2007)
//! on (σ, k, ln a), each standardized by its spread over the texels; deterministic (a fixed
//! seed), on a strided subsample of at most `SAMPLE` texels, every texel then assigned to its
//! nearest centre for the areas.

use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;

use super::information::Params;
use crate::fit::Status;
use crate::maps::Maps;
use crate::{Error, Result};

/// Texels the centres are found on (all of them are assigned).
pub const SAMPLE: usize = 65_536;
/// Lloyd iterations at most.
const ITERATIONS: usize = 30;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Representative {
    /// The cluster's mean σ (radians), k and scale a.
    pub sigma: f64,
    pub k: f64,
    pub scale: f64,
    /// The cluster's 95th percentile of a: the brighter texels, for the saturation check.
    pub bright_scale: f64,
    /// The cluster's share of the fitted texels (of the sample's area: texels are equal in area).
    pub share: f64,
    pub texels: usize,
}

impl Representative {
    pub fn params(&self) -> Params {
        Params { sigma: self.sigma, k: self.k, scale: self.scale }
    }
}

/// (σ, k, a) of every fitted texel of `maps` (status converged, iteration limit or singular, with
/// a positive scale): a = albedo/(1 − k) for grey maps, specular + the albedo's luminance for
/// colour ones.
pub fn fitted_params(maps: &Maps, file: &str) -> Result<Vec<Params>> {
    let layer = |name: &str| {
        maps.get(name).ok_or_else(|| Error::invalid(file.to_string(), format!("has no `{name}` layer (not tson maps)")))
    };
    let (sigma, k, status) = (layer("sigma")?, layer("k")?, layer("status")?);
    let scale: Vec<f64> = match maps.get("albedo") {
        Some(albedo) => albedo.iter().zip(k).map(|(&a, &k)| a as f64 / (1.0 - k as f64).max(1e-6)).collect(),
        None => {
            let (r, g, b, s) = (layer("albedo.R")?, layer("albedo.G")?, layer("albedo.B")?, layer("specular")?);
            (0..sigma.len())
                .map(|i| s[i] as f64 + 0.2126 * r[i] as f64 + 0.7152 * g[i] as f64 + 0.0722 * b[i] as f64)
                .collect()
        }
    };
    let fitted =
        |code: f32| Status::from_code(code as u32).is_some_and(|s| s != Status::InvalidInput) && code.fract() == 0.0;
    Ok((0..sigma.len())
        .filter(|&i| fitted(status[i]) && scale[i] > 0.0 && scale[i].is_finite())
        .map(|i| Params { sigma: sigma[i] as f64, k: k[i] as f64, scale: scale[i] })
        .filter(|p| p.sigma > 0.0 && p.sigma.is_finite() && (0.0..=1.0).contains(&p.k))
        .collect())
}

fn features(p: &Params) -> [f64; 3] {
    [p.sigma, p.k, p.scale.ln()]
}

fn distance2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]) * (a[i] - b[i])).sum()
}

fn nearest(centres: &[[f64; 3]], x: &[f64; 3]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (c, centre) in centres.iter().enumerate() {
        let d = distance2(centre, x);
        if d < best.0 {
            best = (d, c);
        }
    }
    best.1
}

/// At most `count` representatives of `texels` (at least one texel), largest share first.
pub fn cluster(texels: &[Params], count: usize) -> Vec<Representative> {
    assert!(!texels.is_empty() && count > 0, "cluster: no texels or no clusters");
    let raw: Vec<[f64; 3]> = texels.par_iter().map(features).collect();
    // Standardized: each coordinate over its spread (a uniform coordinate keeps its units).
    let n = raw.len() as f64;
    let mut mean = [0.0; 3];
    let mut spread = [0.0; 3];
    for x in &raw {
        for i in 0..3 {
            mean[i] += x[i] / n;
        }
    }
    for x in &raw {
        for i in 0..3 {
            spread[i] += (x[i] - mean[i]).powi(2) / n;
        }
    }
    let spread = spread.map(|v| if v.sqrt() > 1e-9 { v.sqrt() } else { 1.0 });
    let points: Vec<[f64; 3]> = raw.par_iter().map(|x| [0, 1, 2].map(|i| (x[i] - mean[i]) / spread[i])).collect();
    let stride = points.len().div_ceil(SAMPLE);
    let sample: Vec<[f64; 3]> = points.iter().step_by(stride).copied().collect();

    // k-means++: each next centre drawn with probability ∝ its squared distance to the nearest.
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x7e50_c1a5);
    let mut centres = vec![sample[rng.random_range(0..sample.len())]];
    let mut d2: Vec<f64> = sample.iter().map(|x| distance2(x, &centres[0])).collect();
    while centres.len() < count.min(sample.len()) {
        let total: f64 = d2.iter().sum();
        if !(total > 0.0) {
            break; // every texel sits on a centre already
        }
        let mut pick = rng.random::<f64>() * total;
        let mut chosen = sample.len() - 1;
        for (i, &d) in d2.iter().enumerate() {
            if pick < d {
                chosen = i;
                break;
            }
            pick -= d;
        }
        let c = sample[chosen];
        centres.push(c);
        for (x, d) in sample.iter().zip(d2.iter_mut()) {
            *d = d.min(distance2(x, &c));
        }
    }
    let mut labels: Vec<usize> = vec![usize::MAX; sample.len()];
    for _ in 0..ITERATIONS {
        let new: Vec<usize> = sample.par_iter().map(|x| nearest(&centres, x)).collect();
        if new == labels {
            break;
        }
        labels = new;
        let mut sums = vec![([0.0; 3], 0usize); centres.len()];
        for (x, &l) in sample.iter().zip(&labels) {
            for i in 0..3 {
                sums[l].0[i] += x[i];
            }
            sums[l].1 += 1;
        }
        for (c, (sum, count)) in centres.iter_mut().zip(sums) {
            if count > 0 {
                *c = sum.map(|s| s / count as f64);
            }
        }
    }
    // Every texel to its nearest centre; each cluster's mean parameters and share.
    let assigned: Vec<usize> = points.par_iter().map(|x| nearest(&centres, x)).collect();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); centres.len()];
    for (i, &c) in assigned.iter().enumerate() {
        members[c].push(i);
    }
    let mut reps: Vec<Representative> = members
        .into_iter()
        .filter(|m| !m.is_empty())
        .map(|m| {
            let count = m.len() as f64;
            let mean_of = |f: &dyn Fn(&Params) -> f64| m.iter().map(|&i| f(&texels[i])).sum::<f64>() / count;
            let mut scales: Vec<f64> = m.iter().map(|&i| texels[i].scale).collect();
            scales.sort_by(f64::total_cmp);
            Representative {
                sigma: mean_of(&|p| p.sigma),
                k: mean_of(&|p| p.k),
                scale: mean_of(&|p| p.scale),
                bright_scale: scales[((scales.len() - 1) as f64 * 0.95).round() as usize],
                share: count / n,
                texels: m.len(),
            }
        })
        .collect();
    reps.sort_by(|a, b| b.texels.cmp(&a.texels).then(a.sigma.total_cmp(&b.sigma)));
    reps
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two materials, one on 3/4 of the area: two representatives at their parameters with their
    /// shares, whatever the grain.
    #[test]
    fn two_materials_give_two_representatives_weighted_by_area() {
        let mut texels = Vec::new();
        for i in 0..4000 {
            let grain = 1.0 + 0.02 * ((i * 7919 % 101) as f64 / 50.0 - 1.0);
            texels.push(if i % 4 == 0 {
                Params { sigma: 0.1 * grain, k: 0.3, scale: 0.9 }
            } else {
                Params { sigma: 0.35 * grain, k: 0.03, scale: 0.4 * grain }
            });
        }
        let reps = cluster(&texels, 2);
        assert_eq!(reps.len(), 2);
        assert_eq!((reps[0].texels, reps[1].texels), (3000, 1000));
        assert!((reps[0].share - 0.75).abs() < 1e-12 && (reps[1].share - 0.25).abs() < 1e-12);
        assert!((reps[0].sigma - 0.35).abs() < 0.01 && (reps[0].k - 0.03).abs() < 1e-9, "{:?}", reps[0]);
        assert!((reps[1].sigma - 0.1).abs() < 0.01 && (reps[1].k - 0.3).abs() < 1e-9, "{:?}", reps[1]);
        // More clusters than materials split them, the shares still summing to one.
        let many = cluster(&texels, 8);
        assert!(many.len() > 2 && (many.iter().map(|r| r.share).sum::<f64>() - 1.0).abs() < 1e-12);
        // One texel, or identical texels: one representative.
        assert_eq!(cluster(&texels[..1], 4).len(), 1);
        assert_eq!(cluster(&vec![texels[0]; 50], 4).len(), 1);
    }
}
