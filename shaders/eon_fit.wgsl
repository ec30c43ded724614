// `tson export`'s EON diffuse fit (docs/export.md#the-eon-diffuse), the albedo search of each
// texel at its roughness node: min over ρ ∈ [0, max] of the misfit
//   Σ c (ρ·f_ss + ρ_ms(ρ, r)·f_ms − a·d)² = ρ² Σ f_ss² + 2ρ ρ_ms Σ f_ss f_ms + ρ_ms² Σ f_ms²
//                                           − 2a (ρ Σ f_ss d + ρ_ms Σ f_ms d) + a² Σ d²
// by golden-section search, for the grey texel (to tell whether the bound holds it) and for each
// channel. The f32 twin of `best_albedo` in engine/src/export/eon_fit.rs, which finishes each
// texel in f64 at the albedo found here. Host side: engine/src/gpu/eon_fit.rs.

struct EonParams {
    count: u32,
    row_stride: u32,
    golden_steps: u32,
    nodes: u32,
}

@group(0) @binding(0) var<uniform> params: EonParams;
// Two per roughness node: (Σ c f_ss², Σ c f_ss f_ms, Σ c f_ms², Σ c f_ss dc) and
// (Σ c f_ss de, Σ c f_ms dc, Σ c f_ms de, Ē_F(r)).
@group(0) @binding(1) var<storage, read> node_sums: array<vec4<f32>>;
// Two per texel: (C1(σ), g(σ), the albedo's bound, 0) and (a per channel, its roughness node).
@group(0) @binding(2) var<storage, read> texels: array<vec4<f32>>;
// ρ per channel, and 1 where the bound holds the grey texel's ρ or nearly does (the host then
// fits the texel in f64, searching the roughness again under the bound where it holds).
@group(0) @binding(3) var<storage, read_write> fitted: array<vec4<f32>>;

var<private> SUMS: array<vec4<f32>, 2>;
// Σ c f_ss d and Σ c f_ms d for the texel's σ.
var<private> SD: f32;
var<private> MD: f32;

// ρ_ms = ρ² Ē_F / (1 − ρ (1 − Ē_F)).
fn multiple_albedo(rho: f32) -> f32 {
    let e = SUMS[1].w;
    return rho * rho * e / (1.0 - rho * (1.0 - e));
}

// The misfit less a² Σ c d², which no ρ changes (so that f32 rounds what varies at its own scale).
fn misfit(a: f32, rho: f32) -> f32 {
    let ms = multiple_albedo(rho);
    let s = SUMS[0];
    return rho * rho * s.x + 2.0 * rho * ms * s.y + ms * ms * s.z - 2.0 * a * (rho * SD + ms * MD);
}

// The best ρ ∈ [0, max] (fit/golden.rs) and its misfit, the ends considered where a bound holds ρ.
fn best_albedo(a: f32, max_albedo: f32) -> vec2<f32> {
    let golden = 0.5 * (sqrt(5.0) - 1.0);
    var lo = 0.0;
    var hi = max_albedo;
    var x = hi - golden * (hi - lo);
    var y = lo + golden * (hi - lo);
    var fx = misfit(a, x);
    var fy = misfit(a, y);
    for (var s = 0u; s < params.golden_steps; s++) {
        if (fx <= fy) {
            hi = y;
            y = x;
            fy = fx;
            x = hi - golden * (hi - lo);
            fx = misfit(a, x);
        } else {
            lo = x;
            x = y;
            fx = fy;
            y = lo + golden * (hi - lo);
            fy = misfit(a, y);
        }
    }
    var best = vec2<f32>(0.0, misfit(a, 0.0));
    let top = misfit(a, max_albedo);
    if (top < best.y) {
        best = vec2<f32>(max_albedo, top);
    }
    let mid = 0.5 * (lo + hi);
    let m = misfit(a, mid);
    if (m < best.y) {
        best = vec2<f32>(mid, m);
    }
    return best;
}

@compute @workgroup_size(64)
fn eon_fit(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    if (i >= params.count || i >= arrayLength(&fitted) || 2u * i + 1u >= arrayLength(&texels)) {
        return;
    }
    // (C1(σ), g(σ), the bound), and (a per channel, the roughness node).
    let factors = texels[2u * i];
    let channels = texels[2u * i + 1u];
    let albedo = channels.xyz;
    let node = min(u32(channels.w), params.nodes - 1u);
    SUMS[0] = node_sums[2u * node];
    SUMS[1] = node_sums[2u * node + 1u];
    SD = factors.x * SUMS[0].w + factors.y * SUMS[1].x;
    MD = factors.x * SUMS[1].y + factors.y * SUMS[1].z;
    let max_albedo = factors.z;
    let grey = (albedo.x + albedo.y + albedo.z) / 3.0;
    // Flagged from within 10⁻³ of the bound, so that the host decides in f64 where f32 could not.
    if (best_albedo(grey, 1.0).x > max_albedo - 1e-3) {
        fitted[i] = vec4<f32>(0.0, 0.0, 0.0, 1.0);
        return;
    }
    fitted[i] = vec4<f32>(
        best_albedo(albedo.x, max_albedo).x,
        best_albedo(albedo.y, max_albedo).x,
        best_albedo(albedo.z, max_albedo).x,
        0.0,
    );
}
