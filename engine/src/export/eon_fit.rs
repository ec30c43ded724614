//! The diffuse roughness of OpenPBR and of Blender's Principled BSDF (docs/export.md#the-eon-diffuse):
//! for each texel, the EON lobe (`eon`) with albedo ρ and roughness r fitted to the texel's TSON
//! diffuse part a_c·D/cos θi over `fitted`'s design, with its conversion error:
//!
//!   min over r ∈ [0, 1], ρ ∈ [0, 1] of  Σ_j c_j (ρ·f_ss,j(r) + ρ_ms(ρ, r)·f_ms,j(r) − a_c·d_j(σ))²
//!
//! with d = C1(σ)·dc + g(σ)·de (`OnTerms`). Everything but ρ_ms enters through sums over the pairs
//! that depend on r alone (Σ c f_ss², Σ c f_ss f_ms, Σ c f_ms², and each lobe against dc and de),
//! tabulated once at `NODES` roughness nodes. The roughness is fitted to the grey texel (the mean
//! of the channels): a table over (ln σ, a) holds the best node for every pair of its nodes (a
//! scan of every 8th node, then of the nodes around the best, with ρ found by a golden-section
//! search at each), a texel takes it bilinearly, rounded to the nearest node, and ρ per channel is
//! then found at that r. The conversion error is the relative RMS against the diffuse part,
//! √(Σ_c Σ_j c_j (f_EON − a_c d)² / Σ_c Σ_j c_j (a_c d)²).

use rayon::prelude::*;

use super::eon::multiple_albedo;
use super::fitted::{oren_nayar_factors, Design};
use super::textures::MaterialWeights;
use crate::backend::Backend;
use crate::fit::golden::{golden_section, parabolic_step};
use crate::Result;

/// Roughness nodes r = k / (NODES − 1).
const NODES: usize = 1025;
const SCAN_STRIDE: usize = 8;
/// The (ln σ, grey albedo) table of the best roughness.
const SIGMA_LO: f64 = 1e-3;
const SIGMA_HI: f64 = 2.0;
const SIGMA_NODES: usize = 65;
const ALBEDO_NODES: usize = 21;
const GOLDEN_STEPS: usize = 32;

/// One texel's EON parameters and the conversion error of its diffuse part.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EonFit {
    pub roughness: f64,
    /// ρ per channel.
    pub albedo: [f64; 3],
    pub error: f64,
}

/// The sums at one roughness node: Σ c f_ss², Σ c f_ss f_ms, Σ c f_ms², Σ c f_ss dc, Σ c f_ss de,
/// Σ c f_ms dc, Σ c f_ms de.
#[derive(Clone, Copy, Debug, Default)]
struct AtNode {
    ss: f64,
    sm: f64,
    mm: f64,
    sc: f64,
    se: f64,
    mc: f64,
    me: f64,
}

/// σ's part of the target: C1(σ), g(σ) and Σ c d².
#[derive(Clone, Copy, Debug)]
struct Diffuse {
    c1: f64,
    g: f64,
    dd: f64,
}

impl AtNode {
    /// Σ c (ρ f_ss + ρ_ms f_ms − a d)² at roughness r.
    fn misfit(&self, d: &Diffuse, a: f64, rho: f64, r: f64) -> f64 {
        let ms = multiple_albedo(rho, r);
        let (sd, md) = (d.c1 * self.sc + d.g * self.se, d.c1 * self.mc + d.g * self.me);
        rho * rho * self.ss + 2.0 * rho * ms * self.sm + ms * ms * self.mm - 2.0 * a * (rho * sd + ms * md)
            + a * a * d.dd
    }

    /// The best ρ ∈ [0, max] (golden-section search; the misfit is smooth in ρ) and its misfit.
    fn best_albedo(&self, d: &Diffuse, a: f64, r: f64, max: f64) -> (f64, f64) {
        let f = |rho: f64| self.misfit(d, a, rho, r);
        let (lo, hi) = golden_section(0.0, max, GOLDEN_STEPS, f);
        // The ends, where a bound holds ρ.
        [(0.0, f(0.0)), (max, f(max)), (0.5 * (lo + hi), f(0.5 * (lo + hi)))]
            .into_iter()
            .min_by(|p, q| p.1.total_cmp(&q.1))
            .expect("three")
    }
}

impl AtNode {
    /// ρ near `rho` (an f32 search's, good to about 10⁻³·a) made the f64 minimum of the misfit
    /// on [0, max]: one parabolic step from the misfit 10⁻³ either side, the better point kept.
    fn polish_albedo(&self, d: &Diffuse, a: f64, r: f64, max: f64, rho: f64) -> f64 {
        parabolic_step(rho, 1e-3, (0.0, max), |x| self.misfit(d, a, x, r)).0
    }
}

/// The table's step in ln σ.
fn sigma_step() -> f64 {
    (SIGMA_HI / SIGMA_LO).ln() / (SIGMA_NODES - 1) as f64
}

fn roughness_at(node: usize) -> f64 {
    node as f64 / (NODES - 1) as f64
}

/// The design's sums per roughness node, and the table of the best node over (ln σ, a).
pub struct EonTables {
    at: Vec<AtNode>,
    /// Σ c dc², Σ c dc·de, Σ c de².
    dd: [f64; 3],
    /// The best node, [i·ALBEDO_NODES + j] for σ node i and albedo node j.
    best: Vec<f64>,
}

impl EonTables {
    pub fn new(design: &Design) -> EonTables {
        let pairs = &design.pairs;
        let (dc, de) = design.oren_nayar_parts();
        let weighted = |x: &[f64], y: &[f64]| design.weighted(x, y);
        let at: Vec<AtNode> = (0..NODES)
            .into_par_iter()
            .map(|k| {
                let r = roughness_at(k);
                let ss: Vec<f64> = pairs.iter().map(|p| p.eon.single(r)).collect();
                let ms: Vec<f64> = pairs.iter().map(|p| p.eon.multiple(r)).collect();
                AtNode {
                    ss: weighted(&ss, &ss),
                    sm: weighted(&ss, &ms),
                    mm: weighted(&ms, &ms),
                    sc: weighted(&ss, &dc),
                    se: weighted(&ss, &de),
                    mc: weighted(&ms, &dc),
                    me: weighted(&ms, &de),
                }
            })
            .collect();
        let dd = [weighted(&dc, &dc), weighted(&dc, &de), weighted(&de, &de)];
        let mut tables = EonTables { at, dd, best: Vec::new() };
        tables.best = (0..SIGMA_NODES * ALBEDO_NODES)
            .into_par_iter()
            .map(|n| {
                let sigma = (SIGMA_LO.ln() + sigma_step() * (n / ALBEDO_NODES) as f64).exp();
                let a = (n % ALBEDO_NODES) as f64 / (ALBEDO_NODES - 1) as f64;
                tables.best_node(&tables.diffuse(sigma), a, 1.0) as f64
            })
            .collect();
        tables
    }

    fn diffuse(&self, sigma: f64) -> Diffuse {
        let (c1, g) = oren_nayar_factors(sigma);
        let dd = c1 * c1 * self.dd[0] + 2.0 * c1 * g * self.dd[1] + g * g * self.dd[2];
        Diffuse { c1, g, dd }
    }

    fn misfit_at(&self, d: &Diffuse, a: f64, max_albedo: f64, node: usize) -> f64 {
        self.at[node].best_albedo(d, a, roughness_at(node), max_albedo).1
    }

    /// The node of the least misfit: every `SCAN_STRIDE`th, then those around the best.
    fn best_node(&self, d: &Diffuse, a: f64, max_albedo: f64) -> usize {
        let least = |nodes: &mut dyn Iterator<Item = usize>| {
            let misfit = |k| self.misfit_at(d, a, max_albedo, k);
            nodes.map(|k| (k, misfit(k))).min_by(|p, q| p.1.total_cmp(&q.1)).expect("a node").0
        };
        let coarse = least(&mut (0..NODES).step_by(SCAN_STRIDE));
        least(&mut (coarse.saturating_sub(SCAN_STRIDE)..=(coarse + SCAN_STRIDE).min(NODES - 1)))
    }

    /// The table's best node at (σ, a), bilinearly in (ln σ, a), rounded.
    fn tabulated_node(&self, sigma: f64, a: f64) -> usize {
        let u = ((sigma.ln() - SIGMA_LO.ln()) / sigma_step()).clamp(0.0, (SIGMA_NODES - 1) as f64);
        let v = (a * (ALBEDO_NODES - 1) as f64).clamp(0.0, (ALBEDO_NODES - 1) as f64);
        let (i, j) = ((u as usize).min(SIGMA_NODES - 2), (v as usize).min(ALBEDO_NODES - 2));
        let (s, t) = (u - i as f64, v - j as f64);
        let at = |i: usize, j: usize| self.best[i * ALBEDO_NODES + j];
        let node = (1.0 - s) * ((1.0 - t) * at(i, j) + t * at(i, j + 1))
            + s * ((1.0 - t) * at(i + 1, j) + t * at(i + 1, j + 1));
        (node.round() as usize).min(NODES - 1)
    }

    /// ρ ∈ [0, max_albedo] per channel and the error at roughness node `node`.
    fn at_node(&self, d: &Diffuse, albedo: [f64; 3], max_albedo: f64, node: usize) -> EonFit {
        let r = roughness_at(node);
        let rho = albedo.map(|a| self.at[node].best_albedo(d, a, r, max_albedo).0);
        self.finish(d, albedo, node, rho)
    }

    /// The fit at roughness node `node` with ρ per channel, and its error.
    fn finish(&self, d: &Diffuse, albedo: [f64; 3], node: usize, rho: [f64; 3]) -> EonFit {
        let r = roughness_at(node);
        let (mut num, mut den) = (0.0, 0.0);
        for c in 0..3 {
            num += self.at[node].misfit(d, albedo[c], rho[c], r).max(0.0);
            den += albedo[c] * albedo[c] * d.dd;
        }
        EonFit { roughness: r, albedo: rho, error: if den > 0.0 { (num / den).sqrt() } else { 0.0 } }
    }

    /// The sums per node as shaders/eon_fit.wgsl reads them, with Ē_F(r).
    fn gpu_node_sums(&self) -> Vec<[f32; 4]> {
        self.at
            .iter()
            .enumerate()
            .flat_map(|(k, a)| {
                let e = super::eon::average_albedo(roughness_at(k));
                [[a.ss, a.sm, a.mm, a.sc], [a.se, a.mc, a.me, e]].map(|v| v.map(|x| x as f32))
            })
            .collect()
    }
}

/// Fits one texel of TSON diffuse albedo a_c per channel at σ, with ρ at most `max_albedo` (the
/// exported material's bound: 1 − w under a specular weight w). The table's roughness is the
/// best for ρ free; where the bound holds the grey texel's ρ there, the roughness is searched
/// again under the bound (rare: a bright diffuse part under a strong specular weight).
pub fn fit_texel(tables: &EonTables, sigma: f64, albedo: [f64; 3], max_albedo: f64) -> EonFit {
    let d = tables.diffuse(sigma.clamp(SIGMA_LO, SIGMA_HI));
    let grey = (albedo[0] + albedo[1] + albedo[2]) / 3.0;
    let max_albedo = max_albedo.clamp(0.0, 1.0);
    let mut node = tables.tabulated_node(sigma, grey);
    let free = tables.at[node].best_albedo(&d, grey, roughness_at(node), 1.0).0;
    if free > max_albedo {
        node = tables.best_node(&d, grey, max_albedo);
    }
    tables.at_node(&d, albedo, max_albedo, node)
}

/// Fits every texel on `backend`, texel i's ρ at most `max_albedo[i]`; a black texel (a failed
/// fit) gets r = 0, ρ = 0, error 0. On the CPU each texel in f64, a texel per task; on the GPU
/// the albedo search at the table's roughness node runs in f32 (shaders/eon_fit.wgsl), each
/// texel's albedo is then polished and its error taken in f64, and the texels whose grey ρ the bound
/// holds or nearly holds (whose roughness may be searched again under it) are fitted on the CPU.
pub fn fit_all(
    backend: Backend<'_>,
    tables: &EonTables,
    weights: &MaterialWeights,
    max_albedo: &[f64],
) -> Result<Vec<EonFit>> {
    let n = weights.sigma.len();
    let texel = |i: usize| (f64::from(weights.sigma[i]), weights.albedo[i].map(f64::from));
    let cpu = |i: usize| match texel(i) {
        (_, [0.0, 0.0, 0.0]) => EonFit::default(),
        (sigma, a) => fit_texel(tables, sigma, a, max_albedo[i]),
    };
    let Backend::Gpu(ctx) = backend else {
        return Ok((0..n).into_par_iter().map(cpu).collect());
    };
    // Each texel's σ factors and the table's roughness node for it.
    let at: Vec<(Diffuse, usize)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (sigma, a) = texel(i);
            (tables.diffuse(sigma.clamp(SIGMA_LO, SIGMA_HI)), tables.tabulated_node(sigma, (a[0] + a[1] + a[2]) / 3.0))
        })
        .collect();
    let inputs: Vec<[f32; 4]> = at
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, (d, node))| {
            let a = texel(i).1;
            let bound = max_albedo[i].clamp(0.0, 1.0);
            [[d.c1, d.g, bound, 0.0], [a[0], a[1], a[2], *node as f64]].map(|v| v.map(|x| x as f32))
        })
        .collect();
    let searched = crate::gpu::eon_fit::search(ctx, &tables.gpu_node_sums(), GOLDEN_STEPS as u32, &inputs)?;
    Ok(searched
        .par_iter()
        .zip(&at)
        .enumerate()
        .map(|(i, (&(rho, near_bound), (d, node)))| match texel(i) {
            (_, [0.0, 0.0, 0.0]) => EonFit::default(),
            _ if near_bound || rho.iter().any(|x| !x.is_finite()) => cpu(i),
            (_, a) => {
                let (r, max) = (roughness_at(*node), max_albedo[i].clamp(0.0, 1.0));
                let rho = std::array::from_fn(|c| tables.at[*node].polish_albedo(d, a[c], r, max, f64::from(rho[c])));
                tables.finish(d, a, *node, rho)
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The misfit from the tabulated sums is the one summed over the pairs.
    #[test]
    fn the_sums_give_the_designs_misfit() {
        let design = Design::new();
        let tables = EonTables::new(&design);
        for (sigma, a, rho, node) in [(0.05, 0.4, 0.45, 100), (0.4, 0.8, 0.7, 700), (1.2, 0.2, 0.3, 1024)] {
            let r = roughness_at(node);
            let (c1, g) = oren_nayar_factors(sigma);
            let direct: f64 = design
                .pairs
                .iter()
                .map(|p| {
                    let d = c1 * p.on.c / p.cos_i + g * p.on.e / p.cos_i;
                    p.weight * (p.eon.value(rho, r) - a * d).powi(2)
                })
                .sum();
            let got = tables.at[node].misfit(&tables.diffuse(sigma), a, rho, r);
            assert!((got - direct).abs() < 1e-9 * direct.max(1e-6), "σ {sigma}: {got} against {direct}");
        }
    }

    /// A Lambertian texel (σ → 0) is EON at r = 0 with its own albedo; rougher texels take a
    /// rougher EON, and a texel fitted from the table is within 10⁻³ of the error of the best
    /// node found by scanning them all.
    #[test]
    fn texels_fit_eon_near_the_best_node() {
        let design = Design::new();
        let tables = EonTables::new(&design);
        let fit = fit_texel(&tables, 1e-3, [0.2, 0.5, 0.8], 1.0);
        assert!(fit.roughness < 2e-3 && fit.error < 1e-4, "{fit:?}");
        for (c, want) in [0.2, 0.5, 0.8].into_iter().enumerate() {
            assert!((fit.albedo[c] - want).abs() < 1e-3, "{fit:?}");
        }
        let rough: Vec<f64> = [0.1, 0.3, 0.6].iter().map(|&s| fit_texel(&tables, s, [0.5; 3], 1.0).roughness).collect();
        assert!(rough[0] < rough[1] && rough[1] < rough[2], "{rough:?}");
        let mut seed = 5;
        let mut bad = Vec::new();
        for _ in 0..20 {
            let sigma = (SIGMA_LO.ln() + uniform(&mut seed) * (1.5f64 / SIGMA_LO).ln()).exp();
            let albedo = [uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)];
            let d = tables.diffuse(sigma);
            let fit = fit_texel(&tables, sigma, albedo, 1.0);
            let best =
                (0..NODES).map(|k| tables.at_node(&d, albedo, 1.0, k)).min_by(|p, q| p.error.total_cmp(&q.error));
            let best = best.expect("nodes");
            bad.extend((fit.error > best.error + 1e-3).then(|| format!("σ {sigma}: {fit:?} against {best:?}")));
        }
        assert!(bad.is_empty(), "{bad:#?}");
        // Held under a bound, ρ takes it, the error is the bounded material's, and the roughness
        // is the best under the bound.
        let (free, held) = (fit_texel(&tables, 0.3, [0.8; 3], 1.0), fit_texel(&tables, 0.3, [0.8; 3], 0.5));
        assert!(held.albedo == [0.5; 3] && free.albedo[0] > 0.6 && held.error > free.error + 0.1, "{free:?} {held:?}");
        let d = tables.diffuse(0.3);
        let best = (0..NODES).map(|k| tables.at_node(&d, [0.8; 3], 0.5, k)).min_by(|p, q| p.error.total_cmp(&q.error));
        let best = best.expect("nodes");
        assert!(held.error <= best.error + 1e-4, "{held:?} against {best:?}");
    }

    /// The paper's four samples (as `fitted`'s test of the same name, albedo 0.5): the EON
    /// roughness, albedo and diffuse conversion error docs/export.md quotes, within 0.005, 0.002
    /// and 0.002.
    #[test]
    fn the_papers_four_samples_convert_with_the_documented_errors() {
        let tables = EonTables::new(&Design::new());
        let mut bad = Vec::new();
        for (name, sigma, k, roughness, rho, error) in [
            ("brick", 0.3524, 0.0268, 0.339, 0.445, 0.0252),
            ("painted brick", 0.3574, 0.005, 0.345, 0.453, 0.0256),
            ("smooth tile", 0.1064, 0.3140, 0.056, 0.341, 0.0042),
            ("rough tile", 0.3819, 0.0808, 0.369, 0.415, 0.0268),
        ] {
            let fit = fit_texel(&tables, sigma, [0.5 * (1.0 - k); 3], 1.0);
            eprintln!("{name}: σ {sigma}, k {k}: {fit:?}");
            let off = (fit.roughness - roughness).abs() >= 0.005
                || (fit.albedo[0] - rho).abs() >= 0.002
                || (fit.error - error).abs() >= 0.002;
            bad.extend(off.then(|| format!("{name}: {fit:?}")));
        }
        assert!(bad.is_empty(), "{bad:?}");
    }
}
