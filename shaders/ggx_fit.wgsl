// `tson export`'s fitted conversion (docs/export.md#the-fitted-targets), the roughness search of
// each texel: glTF's GGX dielectric f = ρ_e/π + w·D·V against the texel's TSON BRDF over the
// design, ρ_e ≥ 0 and w ≥ 0 solved exactly at each roughness r (non-negative least squares in two
// columns, from the design's sums), r searched in ln r: the objective at every SCAN_STRIDE-th
// roughness node, then a golden-section search between the best node's scanned neighbours with
// the sums interpolated by cubics in ln r (of their logarithms where positive). The f32 twin of
// `search` in engine/src/export/fitted.rs, which finishes the fit in f64 at the r found here.
// Host side: engine/src/gpu/ggx_fit.rs, which generates `scan_nodes`: the scan unrolled with each
// scanned node's sums as literals, since on a device without fast gathers the loads of a loop
// over `roughness_sums` would cost the scan most of its time.

struct GgxParams {
    count: u32,
    row_stride: u32,
    roughness_nodes: u32,
    scan_stride: u32,
    // Σ c a² of the diffuse column a = 1/π.
    p: f32,
    ln_r_lo: f32,
    ln_r_step: f32,
    golden_steps: u32,
    sigma_runs: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: GgxParams;
// Two per roughness node, b = D·V at α = r²: (Σ c a·b, Σ c a·b / p, 1/d, 1/Σ c b²) with
// d = Σ c b² − (Σ c a·b)²/p (0 where the columns are too near parallel to solve), and
// (Σ c b², Σ c b·dc, Σ c b·de, 0).
@group(0) @binding(1) var<storage, read> roughness_sums: array<vec4<f32>>;
// Σ c b·s at four consecutive σ nodes from node i on, for roughness node k at [i·roughness_nodes
// + k] (i < σ nodes − 3): one load per node for a texel's cubic in ln σ, its scan walking a row.
@group(0) @binding(2) var<storage, read> specular_sums: array<vec4<f32>>;
// Two per texel: (Σ c a·y, a_s, ρ·C1(σ), ρ·g(σ)) of the grey target y = a_s·s + ρ·d, and its σ's
// position u among the σ nodes (continuous, clamped to the table).
@group(0) @binding(3) var<storage, read> texels: array<vec4<f32>>;
// ln r per texel.
@group(0) @binding(4) var<storage, read_write> fitted: array<f32>;

// WINDOW, the nodes a window of the golden-section search reaches (2·scan_stride + 4 at most), is
// generated with `scan_nodes`.

// The texel, as the passes read it.
var<private> TARGET: vec4<f32>;
var<private> SIGMA_NODE: u32;
var<private> SIGMA_WEIGHTS: vec4<f32>;

// The window's sums: (Σ c a·b, Σ c b², Σ c b·dc, Σ c b·s) and Σ c b·de per node, from FROM on, and
// which of the first four are interpolated as logarithms.
var<private> WINDOW_SUMS: array<vec4<f32>, WINDOW>;
var<private> WINDOW_BE: array<f32, WINDOW>;
var<private> FROM: u32;
var<private> LOGGED: vec4<bool>;
// The window's bracket, nodes `lo` and `hi` of `fill_window`, as positions among the nodes.
var<private> BRACKET: vec2<f32>;

// The first of the four nodes around u and their 4-point Lagrange weights (fitted.rs `locate`).
fn locate(u_in: f32, n: u32) -> vec4<f32> {
    let u = clamp(u_in, 0.0, f32(n - 1u));
    let i = clamp(u32(floor(u)), 1u, n - 3u);
    let t = u - f32(i);
    return vec4<f32>(
        -t * (t - 1.0) * (t - 2.0) / 6.0,
        (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
        -(t + 1.0) * t * (t - 2.0) / 2.0,
        (t + 1.0) * t * (t - 1.0) / 6.0,
    );
}

fn first_node(u_in: f32, n: u32) -> u32 {
    let u = clamp(u_in, 0.0, f32(n - 1u));
    return clamp(u32(floor(u)), 1u, n - 3u) - 1u;
}

// The texel's objective at roughness node k, and the node's sums (Σ c a·b, Σ c b², Σ c b·dc,
// Σ c b·s), Σ c b·de for the window.
fn node_sums(k: u32) -> array<vec4<f32>, 2> {
    let solve = roughness_sums[2u * k];
    let sums = roughness_sums[2u * k + 1u];
    let bs = dot(SIGMA_WEIGHTS, specular_sums[SIGMA_NODE * params.roughness_nodes + k]);
    return array<vec4<f32>, 2>(vec4<f32>(solve.x, sums.x, sums.y, bs), vec4<f32>(sums.z, 0.0, 0.0, 0.0));
}

// The texel's objective at roughness node k, whose sums are given: `solve` as `objective` takes
// them, Σ c b·dc and Σ c b·de.
fn node_cost(k: u32, solve: vec4<f32>, bc: f32, be: f32) -> f32 {
    let bs = dot(SIGMA_WEIGHTS, specular_sums[SIGMA_NODE * params.roughness_nodes + k]);
    return objective(solve, specular_dot_target(bs, bc, be));
}

// Σ c b·y = a_s Σ c b·s + ρ (C1 Σ c b·dc + g Σ c b·de).
fn specular_dot_target(bs: f32, bc: f32, be: f32) -> f32 {
    return TARGET.y * bs + TARGET.z * bc + TARGET.w * be;
}

// The least of ½ xᵀA x − bᵀx over x ≥ 0, A = [[p, q], [q, rr]], b = (ay, by) (fit/nnls.rs), less
// that of the diffuse column alone (−½ ay²/p, the same at every r): in f32 the part that varies
// with r is then taken at its own scale, not at that of Σ c y², whose rounding would hide it
// where the specular weight is small. Both columns free: −½ e²/d with e = by − q·ay/p and
// d = rr − q²/p (the specular column's part orthogonal to the diffuse one); the specular column
// alone: ½ ay²/p − ½ by²/rr. `solve` is (q, q/p, 1/d, 1/rr) as `roughness_sums` holds them.
fn objective(solve: vec4<f32>, by: f32) -> f32 {
    let ay = max(TARGET.x, 0.0);
    var best = 0.0;
    let e = by - solve.y * ay;
    if (solve.z > 0.0 && e > 0.0 && ay - solve.x * e * solve.z > 0.0) {
        best = min(best, -0.5 * e * e * solve.z);
    }
    if (solve.w > 0.0 && by > 0.0) {
        best = min(best, 0.5 * ay * ay / params.p - 0.5 * by * by * solve.w);
    }
    return best;
}

// `objective`'s (q, q/p, 1/d, 1/rr) from interpolated sums.
fn solve_of(q: f32, rr: f32) -> vec4<f32> {
    let d = rr - q * q / params.p;
    return vec4<f32>(q, q / params.p, select(0.0, 1.0 / d, d > 1e-6 * rr), select(0.0, 1.0 / rr, rr > 0.0));
}

// The window of nodes a cubic between nodes `lo` and `hi` reaches, as fitted.rs `between` takes it.
fn fill_window(lo: u32, hi: u32) {
    let n = params.roughness_nodes;
    FROM = min(max(lo, 1u) - 1u, n - 4u);
    BRACKET = vec2<f32>(f32(lo), f32(hi));
    let to = min(hi + 3u, n);
    LOGGED = vec4<bool>(true);
    for (var k = FROM; k < to; k++) {
        let at = node_sums(k);
        WINDOW_SUMS[k - FROM] = at[0];
        WINDOW_BE[k - FROM] = at[1].x;
        LOGGED = LOGGED & (at[0] > vec4<f32>(0.0));
    }
    for (var k = FROM; k < to; k++) {
        WINDOW_SUMS[k - FROM] = select(WINDOW_SUMS[k - FROM], log(WINDOW_SUMS[k - FROM]), LOGGED);
    }
}

// The objective at ln r, from the window's cubics.
fn cost_between(ln_r: f32) -> f32 {
    // Held to the bracket, which f32's rounding of ln r could leave by a hair at its ends.
    let u = clamp((ln_r - params.ln_r_lo) / params.ln_r_step, BRACKET.x, BRACKET.y);
    let w = locate(u, params.roughness_nodes);
    let first = first_node(u, params.roughness_nodes) - FROM;
    var v = vec4<f32>(0.0);
    var be = 0.0;
    for (var m = 0u; m < 4u; m++) {
        v += w[m] * WINDOW_SUMS[first + m];
        be += w[m] * WINDOW_BE[first + m];
    }
    let sums = select(v, exp(v), LOGGED);
    return objective(solve_of(sums.x, sums.y), specular_dot_target(sums.w, sums.z, be));
}

@compute @workgroup_size(64)
fn ggx_fit(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    if (i >= params.count || i >= arrayLength(&fitted) || 2u * i + 1u >= arrayLength(&texels)) {
        return;
    }
    TARGET = texels[2u * i];
    let u_sigma = texels[2u * i + 1u].x;
    let n_sigma = params.sigma_runs + 3u;
    SIGMA_NODE = first_node(u_sigma, n_sigma);
    SIGMA_WEIGHTS = locate(u_sigma, n_sigma);

    let n = params.roughness_nodes;
    let stride = params.scan_stride;
    let best_node = scan_nodes();
    let best = u32(best_node.x);
    let best_cost = best_node.y;
    let first = max(best, stride) - stride;
    let last = min(best + stride, n - 1u);
    fill_window(first, last);

    // Golden-section search (fit/golden.rs) in ln r over [first, last].
    let golden = 0.5 * (sqrt(5.0) - 1.0);
    var lo = params.ln_r_lo + params.ln_r_step * f32(first);
    var hi = params.ln_r_lo + params.ln_r_step * f32(last);
    var a = hi - golden * (hi - lo);
    var b = lo + golden * (hi - lo);
    var fa = cost_between(a);
    var fb = cost_between(b);
    for (var s = 0u; s < params.golden_steps; s++) {
        if (fa <= fb) {
            hi = b;
            b = a;
            fb = fa;
            a = hi - golden * (hi - lo);
            fa = cost_between(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + golden * (hi - lo);
            fb = cost_between(b);
        }
    }
    let mid = 0.5 * (lo + hi);
    fitted[i] = select(mid, params.ln_r_lo + params.ln_r_step * f32(best), best_cost < cost_between(mid));
}
