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
//! over roughness r ∈ [0.02, 1] (the nodes of a grid in ln r, then a golden-section search), with
//! ρ_e ≥ 0 and w ≥ 0 solved exactly at each r (they enter linearly: non-negative least squares in
//! two columns); ρ_e per channel is then solved at the grey fit's (r, w). The conversion error is
//! the relative RMS over the design, √(Σ_c Σ_j c_j (f_glTF − f_TSON)² / Σ_c Σ_j c_j f_TSON²).
//!
//! Every quantity of that fit is a sum over the design's pairs of products of columns that
//! depend on σ alone (S, and D through two direction-only parts) or on r alone (GGX): `Tables`
//! holds them on grids in ln σ and ln r, so that a texel costs a scan of the roughness nodes, not
//! passes over the pairs. On the CPU, f64, one texel per task; on the GPU, the roughness search
//! in f32, one texel per invocation (shaders/ggx_fit.wgsl), each texel finished in f64.

use rayon::prelude::*;

use super::eon::EonTerms;
use super::ggx::GgxTerms;
use super::textures::MaterialWeights;
use crate::backend::Backend;
use crate::fit::golden::{golden_section, parabolic_step};
use crate::fit::nnls::{nnls2, Nnls2};
use crate::geometry::direction;
use crate::gpu::ggx_fit::GgxSearch;
use crate::model::oren_nayar::OnTerms;
use crate::model::torrance_sparrow::TsTerms;
use crate::Result;

pub const RINGS: usize = 9;
pub const HALF_RINGS: usize = 32;
pub const AZIMUTHS: usize = 13;
/// The roughness range of the fit: below 0.02 (α = 4·10⁻⁴) GGX is a mirror to every renderer.
pub const ROUGHNESS_MIN: f64 = 0.02;
/// Roughness nodes of the tables, uniform in ln r over [ROUGHNESS_MIN, 1]; the search scans
/// every `SCAN_STRIDE`th, then refines between the best one's scanned neighbours on all of them.
const ROUGHNESS_NODES: usize = 4 * 127 + 1;
const SCAN_STRIDE: usize = 4;
const GOLDEN_STEPS: usize = 24;
/// The σ range of the tables, uniform in ln σ (relighting takes σ ≥ 10⁻³; the fit's bound is
/// 1.5 rad): a σ outside it is taken at its end.
const SIGMA_LO: f64 = 1e-3;
const SIGMA_HI: f64 = 2.0;
const SIGMA_NODES: usize = 512;

/// One pair of the design.
#[derive(Clone, Copy, Debug)]
pub(super) struct Pair {
    pub(super) weight: f64,
    pub(super) cos_i: f64,
    ts: TsTerms,
    pub(super) on: OnTerms,
    ggx: GgxTerms,
    pub(super) eon: EonTerms,
}

/// The design's pairs, shared by every texel.
pub struct Design {
    pub(super) pairs: Vec<Pair>,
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
                        eon: EonTerms::new(l, v),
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

    /// Σ c·x·y over the pairs, c their weights.
    pub(super) fn weighted(&self, x: &[f64], y: &[f64]) -> f64 {
        self.pairs.iter().zip(x).zip(y).map(|((p, x), y)| p.weight * x * y).sum()
    }

    /// The Oren–Nayar part's two direction-only columns per pair: D/cos θi = C1(σ)·dc + g(σ)·de.
    pub(super) fn oren_nayar_parts(&self) -> (Vec<f64>, Vec<f64>) {
        self.pairs.iter().map(|p| (p.on.c / p.cos_i, p.on.e / p.cos_i)).unzip()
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

/// The sums no texel parameter enters, with a = 1/π the diffuse column and the Oren–Nayar part
/// per pair D/cos θi = C1(σ)·dc + g(σ)·de (`OnTerms`: both factors direction-only).
#[derive(Clone, Copy, Debug, Default)]
struct Constant {
    /// Σ c a².
    p: f64,
    /// Σ c a·dc, Σ c a·de.
    mc: f64,
    me: f64,
    /// Σ c dc², Σ c dc·de, Σ c de².
    scc: f64,
    sce: f64,
    see: f64,
}

/// The sums at one σ, with s = S/cos θi the specular part per pair, and σ's Oren–Nayar factors.
#[derive(Clone, Copy, Debug, Default)]
struct AtSigma {
    c1: f64,
    g: f64,
    /// Σ c a·s, Σ c s², Σ c s·dc, Σ c s·de.
    ms: f64,
    sss: f64,
    ssc: f64,
    sse: f64,
}

/// The sums at one roughness r, with b = D·V at α = r² per pair, for one texel's σ.
#[derive(Clone, Copy, Debug, Default)]
struct AtRoughness {
    /// Σ c a·b, Σ c b².
    q: f64,
    rr: f64,
    /// Σ c b·dc, Σ c b·de.
    bc: f64,
    be: f64,
    /// Σ c b·s.
    bs: f64,
}

/// C1(σ) and g(σ), the σ-only factors of D (`OnTerms::value` with unit angular parts).
pub(super) fn oren_nayar_factors(sigma: f64) -> (f64, f64) {
    let unit = |c: f64, e: f64| OnTerms { c, e, ir: 0.0 }.value(sigma, false);
    (unit(1.0, 0.0), unit(0.0, 1.0))
}

/// A texel's target y = a_s·s + ρ·d against the design's columns a and b: its sums Σ c a·y,
/// Σ c b·y and Σ c y², from the sums above.
#[derive(Clone, Copy, Debug)]
struct Target {
    specular: f64,
    albedo: f64,
}

impl Target {
    fn ay(&self, k: &Constant, s: &AtSigma) -> f64 {
        self.specular * s.ms + self.albedo * (s.c1 * k.mc + s.g * k.me)
    }
    fn by(&self, s: &AtSigma, r: &AtRoughness) -> f64 {
        self.specular * r.bs + self.albedo * (s.c1 * r.bc + s.g * r.be)
    }
    fn yy(&self, k: &Constant, s: &AtSigma) -> f64 {
        let (a_s, rho) = (self.specular, self.albedo);
        let dd = s.c1 * s.c1 * k.scc + 2.0 * s.c1 * s.g * k.sce + s.g * s.g * k.see;
        a_s * a_s * s.sss + 2.0 * a_s * rho * (s.c1 * s.ssc + s.g * s.sse) + rho * rho * dd
    }
    /// The best non-negative (ρ_e, w) at roughness r and the misfit's objective (½ xᵀAx − bᵀx of
    /// the normal equations; lower is better).
    fn solve(&self, k: &Constant, s: &AtSigma, r: &AtRoughness) -> Nnls2 {
        nnls2([k.p, r.q, r.rr], [self.ay(k, s), self.by(s, r)])
    }
}

/// Where the fit takes its sums: at the roughness nodes and between them, for a texel's σ.
trait Sums {
    /// What a texel's σ makes of the sums.
    type Texel;
    fn constant(&self) -> &Constant;
    fn texel(&self, sigma: f64) -> (Self::Texel, AtSigma);
    fn at_node(&self, texel: &Self::Texel, node: usize) -> AtRoughness;
    /// The sums as a function of ln r from node `lo` to node `hi`.
    fn between(&self, texel: &Self::Texel, lo: usize, hi: usize) -> impl Fn(f64) -> AtRoughness;
}

/// Nodes uniform in ln x over [lo, hi], and 4-point Lagrange (cubic) interpolation between them.
#[derive(Clone, Copy, Debug)]
struct Nodes {
    ln_lo: f64,
    step: f64,
    n: usize,
}

impl Nodes {
    fn new(lo: f64, hi: f64, n: usize) -> Nodes {
        Nodes { ln_lo: lo.ln(), step: (hi / lo).ln() / (n - 1) as f64, n }
    }
    fn ln_at(&self, i: usize) -> f64 {
        self.ln_lo + self.step * i as f64
    }
    /// The first of the four nodes around ln x and their weights (x outside the range is
    /// clamped to it).
    /// ln x's position among the nodes (node i at i), clamped to the range.
    fn position(&self, ln_x: f64) -> f64 {
        ((ln_x - self.ln_lo) / self.step).clamp(0.0, (self.n - 1) as f64)
    }
    fn locate(&self, ln_x: f64) -> (usize, [f64; 4]) {
        let u = self.position(ln_x);
        let i = (u.floor() as usize).clamp(1, self.n - 3);
        let t = u - i as f64;
        let w = [
            -t * (t - 1.0) * (t - 2.0) / 6.0,
            (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
            -(t + 1.0) * t * (t - 2.0) / 2.0,
            (t + 1.0) * t * (t - 1.0) / 6.0,
        ];
        (i - 1, w)
    }
}

/// The roughness nodes every texel's search starts from.
fn roughness_nodes() -> Nodes {
    Nodes::new(ROUGHNESS_MIN, 1.0, ROUGHNESS_NODES)
}

/// The design's sums tabulated over σ (uniform in ln σ) and r (uniform in ln r): a texel's fit
/// then costs a pass over the roughness nodes, not over the design's pairs. Only the specular
/// part's sums depend on σ other than through C1(σ) and g(σ), so only they are interpolated in σ.
pub struct Tables {
    constant: Constant,
    sigma: Nodes,
    /// Per σ node: Σ c a·s, Σ c s², Σ c s·dc, Σ c s·de.
    at_sigma: Vec<[f64; 4]>,
    /// Per roughness node: its sums, with `bs` unset.
    at_roughness: Vec<AtRoughness>,
    /// Σ c b·s, σ node-major: [i·ROUGHNESS_NODES + k].
    bs: Vec<f64>,
}

impl Tables {
    pub fn new(design: &Design) -> Tables {
        let inv_pi = 1.0 / std::f64::consts::PI;
        let weighted = |x: &[f64], y: &[f64]| design.weighted(x, y);
        let a = vec![inv_pi; design.len()];
        let (dc, de) = design.oren_nayar_parts();
        let constant = Constant {
            p: weighted(&a, &a),
            mc: weighted(&a, &dc),
            me: weighted(&a, &de),
            scc: weighted(&dc, &dc),
            sce: weighted(&dc, &de),
            see: weighted(&de, &de),
        };
        let roughness = roughness_nodes();
        let b: Vec<Vec<f64>> = (0..ROUGHNESS_NODES)
            .map(|k| {
                let alpha = roughness.ln_at(k).exp().powi(2);
                design.pairs.iter().map(|p| p.ggx.specular(alpha)).collect()
            })
            .collect();
        let at_roughness = b
            .iter()
            .map(|b| AtRoughness {
                q: weighted(&a, b),
                rr: weighted(b, b),
                bc: weighted(b, &dc),
                be: weighted(b, &de),
                bs: 0.0,
            })
            .collect();
        let sigma = Nodes::new(SIGMA_LO, SIGMA_HI, SIGMA_NODES);
        let rows: Vec<([f64; 4], Vec<f64>)> = (0..SIGMA_NODES)
            .into_par_iter()
            .map(|i| {
                let at = sigma.ln_at(i).exp();
                let s: Vec<f64> = design.pairs.iter().map(|p| p.ts.value(at) / p.cos_i).collect();
                let sums = [weighted(&a, &s), weighted(&s, &s), weighted(&s, &dc), weighted(&s, &de)];
                (sums, b.iter().map(|b| weighted(b, &s)).collect())
            })
            .collect();
        let (at_sigma, bs): (Vec<[f64; 4]>, Vec<Vec<f64>>) = rows.into_iter().unzip();
        Tables { constant, sigma, at_sigma, at_roughness, bs: bs.concat() }
    }
}

impl Sums for Tables {
    type Texel = (usize, [f64; 4]);

    fn constant(&self) -> &Constant {
        &self.constant
    }

    fn texel(&self, sigma: f64) -> (Self::Texel, AtSigma) {
        let (i, w) = self.sigma.locate(sigma.ln());
        let mut v = [0.0; 4];
        for m in 0..4 {
            for (x, y) in v.iter_mut().zip(self.at_sigma[i + m]) {
                *x += w[m] * y;
            }
        }
        let (c1, g) = oren_nayar_factors(sigma.clamp(SIGMA_LO, SIGMA_HI));
        ((i, w), AtSigma { c1, g, ms: v[0], sss: v[1], ssc: v[2], sse: v[3] })
    }

    fn at_node(&self, &(i, w): &Self::Texel, node: usize) -> AtRoughness {
        let bs = (0..4).map(|m| w[m] * self.bs[(i + m) * ROUGHNESS_NODES + node]).sum();
        AtRoughness { bs, ..self.at_roughness[node] }
    }

    /// Interpolated in ln r from the nodes around, each sum's logarithm where it is positive at
    /// every node of the window (over the range the sums of b follow powers of r, which a cubic
    /// in ln r of their logarithms follows closely), the sum itself where it is not (Σc b·de, of
    /// either sign; Σc b·s where the texel's σ interpolation leaves it near 0).
    fn between(&self, texel: &Self::Texel, lo: usize, hi: usize) -> impl Fn(f64) -> AtRoughness {
        // Every node a cubic between lo and hi reaches.
        let from = lo.saturating_sub(1).min(ROUGHNESS_NODES - 4);
        let nodes: Vec<[f64; 5]> = (from..(hi + 3).min(ROUGHNESS_NODES))
            .map(|node| {
                let at = self.at_node(texel, node);
                [at.q, at.rr, at.bc, at.bs, at.be]
            })
            .collect();
        let logged: [bool; 5] = std::array::from_fn(|q| q < 4 && nodes.iter().all(|v| v[q] > 0.0));
        let values: Vec<[f64; 5]> =
            nodes.iter().map(|v| std::array::from_fn(|q| if logged[q] { v[q].ln() } else { v[q] })).collect();
        let roughness = roughness_nodes();
        move |ln_r| {
            let (k, w) = roughness.locate(ln_r);
            let mut v = [0.0; 5];
            for (n, w) in w.iter().enumerate() {
                for (x, y) in v.iter_mut().zip(values[k + n - from]) {
                    *x += w * y;
                }
            }
            let [q, rr, bc, bs, be] = std::array::from_fn(|q| if logged[q] { v[q].exp() } else { v[q] });
            AtRoughness { q, rr, bc, bs, be }
        }
    }
}

/// Fits one texel of weights (σ, a_s, a_c per channel) from `sums`: the grey texel's objective
/// at every `SCAN_STRIDE`th roughness node, then a golden-section search in ln r between the best
/// one's scanned neighbours (`search`); then the weights at that roughness (`finish`).
fn fit_with<S: Sums>(sums: &S, sigma: f64, specular: f64, albedo: [f64; 3]) -> GgxFit {
    let (texel, s) = sums.texel(sigma);
    let (ln_r, at) = search(sums, &texel, &s, &grey_target(specular, albedo));
    finish(sums.constant(), &s, &at, ln_r, specular, albedo)
}

/// The grey texel the roughness is fitted to: the mean of the channels' albedo.
fn grey_target(specular: f64, albedo: [f64; 3]) -> Target {
    Target { specular, albedo: (albedo[0] + albedo[1] + albedo[2]) / 3.0 }
}

/// The grey texel's best ln r and the sums there: its objective at every `SCAN_STRIDE`th
/// roughness node, then a golden-section search in ln r between the best one's scanned
/// neighbours, the best node kept where the search ends no lower.
fn search<S: Sums>(sums: &S, texel: &S::Texel, s: &AtSigma, grey: &Target) -> (f64, AtRoughness) {
    let k = sums.constant();
    let cost_at = |r: &AtRoughness| grey.solve(k, s, r).objective;
    let nodes = roughness_nodes();
    let best = (0..ROUGHNESS_NODES)
        .step_by(SCAN_STRIDE)
        .map(|n| (n, cost_at(&sums.at_node(texel, n))))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    let (first, last) = (best.0.saturating_sub(SCAN_STRIDE), (best.0 + SCAN_STRIDE).min(ROUGHNESS_NODES - 1));
    let between = sums.between(texel, first, last);
    let cost_between = |ln_r: f64| cost_at(&between(ln_r));
    let (lo, hi) = golden_section(nodes.ln_at(first), nodes.ln_at(last), GOLDEN_STEPS, cost_between);
    let at = between(0.5 * (lo + hi));
    if best.1 < cost_at(&at) {
        return (nodes.ln_at(best.0), sums.at_node(texel, best.0));
    }
    (0.5 * (lo + hi), at)
}

/// The fit at roughness ln r, `at` the sums there: the grey texel's specular weight w, ρ_e per
/// channel at (r, w), then the bounds of glTF's parameters (w ≤ 1, ρ_e ≤ 1 − w), and the
/// conversion error.
fn finish(k: &Constant, s: &AtSigma, at: &AtRoughness, ln_r: f64, specular: f64, albedo: [f64; 3]) -> GgxFit {
    let weight = grey_target(specular, albedo).solve(k, s, at).x[1].min(1.0);
    let (mut num, mut den) = (0.0, 0.0);
    let mut rho = [0.0; 3];
    for c in 0..3 {
        let y = Target { specular, albedo: albedo[c] };
        let (ay, by, yy) = (y.ay(k, s), y.by(s, at), y.yy(k, s));
        rho[c] = ((ay - weight * at.q) / k.p).clamp(0.0, 1.0 - weight);
        // Σ c (ρ a + w b − y)², expanded in the sums.
        num += rho[c] * rho[c] * k.p + weight * weight * at.rr + yy + 2.0 * rho[c] * weight * at.q
            - 2.0 * rho[c] * ay
            - 2.0 * weight * by;
        den += yy;
    }
    let error = if den > 0.0 { (num.max(0.0) / den).sqrt() } else { 0.0 };
    GgxFit { roughness: ln_r.exp(), specular: weight, albedo: rho, error }
}

/// Fits one texel of weights (σ, a_s, a_c per channel) from the design's tables.
pub fn fit_texel(tables: &Tables, sigma: f64, specular: f64, albedo: [f64; 3]) -> GgxFit {
    fit_with(tables, sigma, specular, albedo)
}

/// Fits every texel on `backend`; a black texel (a failed fit) gets ρ = 0, F0 = 0, r = 1, error 0.
/// On the CPU each texel's search and finish run in f64, a texel per task; on the GPU the
/// roughness search runs in f32 (shaders/ggx_fit.wgsl, the twin of `search`), and each texel is
/// finished in f64 at the roughness found, so that its weights and error are taken from the f64
/// sums (the error is stationary at the optimum, so an r found in f32 costs it nothing that
/// counts; the sums' cancellation in f32 would).
pub fn fit_all(backend: Backend<'_>, tables: &Tables, weights: &MaterialWeights) -> Result<Vec<GgxFit>> {
    // Texel i's (σ, a_s, a_c), or None for a black texel.
    let texel = |i: usize| {
        let (s, a) = (f64::from(weights.specular[i]), weights.albedo[i].map(f64::from));
        (s != 0.0 || a != [0.0; 3]).then_some((f64::from(weights.sigma[i]), s, a))
    };
    let black = GgxFit { roughness: 1.0, ..GgxFit::default() };
    let n = weights.sigma.len();
    let Backend::Gpu(ctx) = backend else {
        let fit = |i| texel(i).map_or(black, |(sigma, s, a)| fit_texel(tables, sigma, s, a));
        return Ok((0..n).into_par_iter().map(fit).collect());
    };
    // In order of σ, so that neighbouring invocations read the same rows of the tables.
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.par_sort_unstable_by(|&a, &b| weights.sigma[a as usize].total_cmp(&weights.sigma[b as usize]));
    let inputs: Vec<[f32; 4]> = order
        .par_iter()
        .flat_map_iter(|&i| {
            let (sigma, s, a) = texel(i as usize).unwrap_or((f64::from(weights.sigma[i as usize]), 0.0, [0.0; 3]));
            tables.gpu_texel(sigma, s, a)
        })
        .collect();
    let gpu_tables = tables.gpu_tables();
    let sorted = crate::gpu::ggx_fit::search(ctx, &gpu_tables.as_search(), &inputs)?;
    let mut ln_r = vec![0.0; n];
    for (&i, r) in order.iter().zip(sorted) {
        ln_r[i as usize] = r;
    }
    let finish = |(i, &ln_r): (usize, &f32)| {
        texel(i).map_or(black, |(sigma, s, a)| tables.finish_at(sigma, s, a, f64::from(ln_r)))
    };
    Ok(ln_r.par_iter().enumerate().map(finish).collect())
}

/// The tables in f32, as shaders/ggx_fit.wgsl reads them (`GgxSearch`).
struct GpuTables {
    roughness_sums: Vec<[f32; 4]>,
    specular_sums: Vec<[f32; 4]>,
    p: f32,
}

impl GpuTables {
    fn as_search(&self) -> GgxSearch<'_> {
        let nodes = roughness_nodes();
        GgxSearch {
            roughness_sums: &self.roughness_sums,
            specular_sums: &self.specular_sums,
            sigma_nodes: SIGMA_NODES,
            p: self.p,
            ln_r_lo: nodes.ln_lo as f32,
            ln_r_step: nodes.step as f32,
            scan_stride: SCAN_STRIDE as u32,
            golden_steps: GOLDEN_STEPS as u32,
        }
    }
}

impl Tables {
    /// The parts of the nodes' 2 × 2 solves that depend on r alone are taken here in f64.
    fn gpu_tables(&self) -> GpuTables {
        let p = self.constant.p;
        let roughness_sums = self
            .at_roughness
            .iter()
            .flat_map(|r| {
                let d = r.rr - r.q * r.q / p;
                let inv_d = if d > 1e-12 * r.rr && d > 0.0 { 1.0 / d } else { 0.0 };
                let inv_rr = if r.rr > 0.0 { 1.0 / r.rr } else { 0.0 };
                [[r.q, r.q / p, inv_d, inv_rr], [r.rr, r.bc, r.be, 0.0]].map(|v| v.map(|x| x as f32))
            })
            .collect();
        let runs = SIGMA_NODES - 3;
        let specular_sums = (0..runs * ROUGHNESS_NODES)
            .map(|n| {
                let (i, k) = (n / ROUGHNESS_NODES, n % ROUGHNESS_NODES);
                std::array::from_fn(|m| self.bs[(i + m) * ROUGHNESS_NODES + k] as f32)
            })
            .collect();
        GpuTables { roughness_sums, specular_sums, p: p as f32 }
    }

    /// A texel as shaders/ggx_fit.wgsl reads it: Σ c a·y of its grey target, a_s, ρ·C1(σ),
    /// ρ·g(σ); and σ's position among the σ nodes.
    fn gpu_texel(&self, sigma: f64, specular: f64, albedo: [f64; 3]) -> [[f32; 4]; 2] {
        let (_, s) = self.texel(sigma);
        let grey = grey_target(specular, albedo);
        let u = self.sigma.position(sigma.ln());
        let target = [grey.ay(&self.constant, &s), specular, grey.albedo * s.c1, grey.albedo * s.g];
        [target.map(|x| x as f32), [u as f32, 0.0, 0.0, 0.0]]
    }

    /// The fit finished from roughness ln r (found by the GPU's search): one parabolic step in
    /// f64 from the objective a quarter of a node's step either side (an f32 objective places its
    /// minimum only to about 10⁻³ of r, since its sums carry f32's rounding), then the weights and
    /// the error at the better point, its sums taken from the tables in f64.
    fn finish_at(&self, sigma: f64, specular: f64, albedo: [f64; 3], ln_r: f64) -> GgxFit {
        if !ln_r.is_finite() {
            // Nothing the f32 search could be given yields this; searched in f64 all the same
            // rather than exported as a NaN material.
            return fit_texel(self, sigma, specular, albedo);
        }
        let (texel, s) = self.texel(sigma);
        let nodes = roughness_nodes();
        let (lowest, highest) = (nodes.ln_at(0), nodes.ln_at(ROUGHNESS_NODES - 1));
        let ln_r = ln_r.clamp(lowest, highest);
        let k = (((ln_r - nodes.ln_lo) / nodes.step).floor() as usize).min(ROUGHNESS_NODES - 2);
        // Every point the step reaches (within a node of ln r) has its cubic's nodes in the window.
        let between = self.between(&texel, k.saturating_sub(1), (k + 2).min(ROUGHNESS_NODES - 1));
        let grey = grey_target(specular, albedo);
        let cost = |x: f64| grey.solve(&self.constant, &s, &between(x)).objective;
        let (ln_r, _) = parabolic_step(ln_r, 0.25 * nodes.step, (lowest, highest), cost);
        finish(&self.constant, &s, &between(ln_r), ln_r, specular, albedo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sums straight from the design's pairs, with nothing tabulated: the reference the
    /// tables are checked against.
    struct Direct<'a> {
        design: &'a Design,
        constant: Constant,
    }

    impl Direct<'_> {
        fn new(design: &Design) -> Direct<'_> {
            let inv_pi = 1.0 / std::f64::consts::PI;
            let mut k = Constant::default();
            for p in &design.pairs {
                let (dc, de) = (p.on.c / p.cos_i, p.on.e / p.cos_i);
                k.p += p.weight * inv_pi * inv_pi;
                k.mc += p.weight * inv_pi * dc;
                k.me += p.weight * inv_pi * de;
                k.scc += p.weight * dc * dc;
                k.sce += p.weight * dc * de;
                k.see += p.weight * de * de;
            }
            Direct { design, constant: k }
        }
    }

    impl Sums for Direct<'_> {
        type Texel = f64;

        fn constant(&self) -> &Constant {
            &self.constant
        }

        fn texel(&self, sigma: f64) -> (f64, AtSigma) {
            let (c1, g) = oren_nayar_factors(sigma);
            let mut at = AtSigma { c1, g, ..AtSigma::default() };
            for p in &self.design.pairs {
                let s = p.ts.value(sigma) / p.cos_i;
                at.ms += p.weight * s / std::f64::consts::PI;
                at.sss += p.weight * s * s;
                at.ssc += p.weight * s * p.on.c / p.cos_i;
                at.sse += p.weight * s * p.on.e / p.cos_i;
            }
            (sigma, at)
        }

        fn at_node(&self, sigma: &f64, node: usize) -> AtRoughness {
            self.at(*sigma, roughness_nodes().ln_at(node))
        }

        fn between(&self, sigma: &f64, _lo: usize, _hi: usize) -> impl Fn(f64) -> AtRoughness {
            move |ln_r| self.at(*sigma, ln_r)
        }
    }

    impl Direct<'_> {
        fn at(&self, sigma: f64, ln_roughness: f64) -> AtRoughness {
            let alpha = ln_roughness.exp().powi(2);
            let mut at = AtRoughness::default();
            for p in &self.design.pairs {
                let (b, s) = (p.ggx.specular(alpha), p.ts.value(sigma) / p.cos_i);
                at.q += p.weight * b / std::f64::consts::PI;
                at.rr += p.weight * b * b;
                at.bc += p.weight * b * p.on.c / p.cos_i;
                at.be += p.weight * b * p.on.e / p.cos_i;
                at.bs += p.weight * b * s;
            }
            at
        }
    }

    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Between the nodes, in σ and in r, the tabulated sums are the design's own to 10⁻⁶ of their
    /// scale (each sum against √(Σc x²·Σc y²) of its two columns).
    #[test]
    fn the_tables_interpolate_the_designs_sums() {
        let design = Design::new();
        let (tables, direct) = (Tables::new(&design), Direct::new(&design));
        let mut seed = 7;
        let mut worst = (0.0f64, String::new());
        for _ in 0..60 {
            let sigma = (SIGMA_LO.ln() + uniform(&mut seed) * (1.5f64 / SIGMA_LO).ln()).exp();
            let ln_r = ROUGHNESS_MIN.ln() + uniform(&mut seed) * (1.0 / ROUGHNESS_MIN).ln();
            let ((t, s), (d, sd)) = (tables.texel(sigma), direct.texel(sigma));
            let lo = (((ln_r - ROUGHNESS_MIN.ln()) / roughness_nodes().step).floor() as usize).min(ROUGHNESS_NODES - 2);
            let (r, rd) = (tables.between(&t, lo, lo + 1)(ln_r), direct.at(d, ln_r));
            let k = &direct.constant;
            for (name, got, want, scale) in [
                ("Σc a·s", s.ms, sd.ms, (k.p * sd.sss).sqrt()),
                ("Σc s²", s.sss, sd.sss, sd.sss),
                ("Σc s·dc", s.ssc, sd.ssc, (k.scc * sd.sss).sqrt()),
                ("Σc s·de", s.sse, sd.sse, (k.see * sd.sss).sqrt()),
                ("Σc a·b", r.q, rd.q, (k.p * rd.rr).sqrt()),
                ("Σc b²", r.rr, rd.rr, rd.rr),
                ("Σc b·dc", r.bc, rd.bc, (k.scc * rd.rr).sqrt()),
                ("Σc b·de", r.be, rd.be, (k.see * rd.rr).sqrt()),
                ("Σc b·s", r.bs, rd.bs, (sd.sss * rd.rr).sqrt()),
            ] {
                let e = (got - want).abs() / scale;
                if e > worst.0 {
                    worst = (e, format!("{name} at σ {sigma}, r {}: {got} against {want}", ln_r.exp()));
                }
            }
        }
        assert!(worst.0 < 1e-6, "{worst:?}");
    }

    /// Texels across the range fit from the tables as from the design's own sums: the roughness to
    /// 2·10⁻⁵ of itself, the weights and the conversion error to 5·10⁻⁵.
    #[test]
    fn texels_fit_from_the_tables_as_from_the_design() {
        let design = Design::new();
        let (tables, direct) = (Tables::new(&design), Direct::new(&design));
        let mut seed = 11;
        let mut bad = Vec::new();
        for _ in 0..40 {
            let sigma = (SIGMA_LO.ln() + uniform(&mut seed) * (1.5f64 / SIGMA_LO).ln()).exp();
            let k = uniform(&mut seed);
            let albedo = [uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)].map(|a| (1.0 - k) * a);
            let (got, want) = (fit_with(&tables, sigma, k, albedo), fit_with(&direct, sigma, k, albedo));
            let close = |a: f64, b: f64| (a - b).abs() <= 5e-5;
            let same = (got.roughness - want.roughness).abs() <= 2e-5 * want.roughness
                && close(got.specular, want.specular)
                && (0..3).all(|c| close(got.albedo[c], want.albedo[c]))
                && close(got.error, want.error);
            bad.extend((!same).then(|| format!("σ {sigma}, k {k}: {got:?} against {want:?}")));
        }
        assert!(bad.is_empty(), "{bad:#?}");
    }

    /// A Lambertian texel (σ → 0: Oren–Nayar is Lambert's law, a_s = 0) is glTF's diffuse lobe
    /// alone: the fit finds no specular, the albedo per channel, and an error of the size of
    /// C1's 1 − 0.5 σ²/(σ² + 0.33) departure from 1.
    #[test]
    fn a_lambertian_texel_fits_with_no_specular() {
        let tables = Tables::new(&Design::new());
        let fit = fit_texel(&tables, 1e-3, 0.0, [0.2, 0.5, 0.8]);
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
        let tables = Tables::new(&Design::new());
        let fit = fit_texel(&tables, 0.1, 0.05, [0.5; 3]);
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
        let tables = Tables::new(&Design::new());
        let mut bad = Vec::new();
        for (name, sigma, k, documented) in [
            ("brick", 0.3524, 0.0268, 0.1317),
            ("painted brick", 0.3574, 0.005, 0.1527),
            ("smooth tile", 0.1064, 0.3140, 0.2190),
            ("rough tile", 0.3819, 0.0808, 0.2083),
        ] {
            let fit = fit_texel(&tables, sigma, 0.5 * k, [0.5 * (1.0 - k); 3]);
            eprintln!("{name}: σ {sigma}, k {k}: {fit:?}");
            bad.extend(((fit.error - documented).abs() >= 0.005).then(|| format!("{name}: {fit:?}")));
        }
        assert!(bad.is_empty(), "{bad:?}");
    }
}
