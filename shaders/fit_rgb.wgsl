// Batched colour fits of the scaled form, one invocation per texel: σ and the specular weight a_s
// shared by the channels, the diffuse albedo a_c per channel (y_c ≈ a_s·S(σ) + a_c·D(σ)). Host side:
// engine/src/gpu/fit/colour.rs; the f64 twin: engine/src/fit/rgb.rs.
//
// As fit.wgsl, the host generates the constants (N_OBS, HAS_WEIGHTS, WEIGHTS_BOUND,
// INTERREFLECTION, SIGMA_MIN, SIGMA_MAX, N_STARTS, STARTS, REFINE_ALL, MAX_ITERATIONS, XTOL, FTOL,
// FIT_MODEL, N_QUADS), `solve`, `load_texel` (which takes the weights from their buffer, or, for a
// capture set's masks, from the values: HAS_WEIGHTS without WEIGHTS_BOUND), and the unrolled
// passes `rgb_sums` (value sums at σ per channel), `rgb_normal` (cost and normal equations at
// (σ, a_s, a)) and `rgb_lambert_normal`. The solver is Levenberg–Marquardt over
// (σ, a_s, a_R, a_G, a_B): the albedos are coupled to each other only through σ and a_s, so the
// damped 5×5 system is solved by the Schur complement of its diagonal albedo block, a 2×2 solve.

// FitParams and the bindings: fit_common.wgsl. Value of channel c, observation j, texel i in row
// c·N_OBS + j of the texel's quads.

const RESULT_STRIDE: u32 = 32u;

// This texel's values and weights per channel, copied once (see fit.wgsl's YS).
var<private> YS: array<vec3<f32>, N_OBS>;
var<private> WS: array<vec3<f32>, N_OBS>;

fn weight(j: u32) -> vec3<f32> {
    if (HAS_WEIGHTS) {
        return WS[j];
    }
    return vec3<f32>(1.0);
}


// Per-channel value sums at one σ.
struct RgbSums {
    ss: vec3<f32>, sd: vec3<f32>, dd: vec3<f32>, sy: vec3<f32>, dy: vec3<f32>, yy: vec3<f32>,
}

// Cost ½Σ_c Σ w r², Σw and the number of valid (observation, channel) pairs, and the normal
// equations over p = (σ, a_s) and the albedos a = (a_R, a_G, a_B): the 2×2 block A (pp), the
// 2×3 block B (pa) and the diagonal of the albedo block (aa), and the gradient.
struct RgbNormal {
    cost: f32, wsum: f32, n: f32,
    pp00: f32, pp01: f32, pp11: f32,
    pa0: vec3<f32>, pa1: vec3<f32>, aa: vec3<f32>,
    gp0: f32, gp1: f32, ga: vec3<f32>,
}

struct RgbSolution {
    model: u32,
    sigma: f32,
    specular: f32,
    albedo: vec3<f32>,
    iterations: u32,
    status: u32,
}

struct RgbChosen {
    s: RgbSolution,
    n: RgbNormal,
}

// The start from the value sums at σ: each channel's 2×2 NNLS, a_s their mean (LM then shares it
// properly), as (a_s, a_R, a_G, a_B); `start_cost` gives its cost from the same sums.
fn start_from(t: RgbSums, specular: bool) -> vec4<f32> {
    var a_s = 0.0;
    var a = vec3<f32>(0.0);
    for (var c = 0u; c < 3u; c++) {
        var xs = 0.0;
        var xd = 0.0;
        let det = t.ss[c] * t.dd[c] - t.sd[c] * t.sd[c];
        if (specular && det > 1e-6 * t.ss[c] * t.dd[c] && det > 0.0) {
            xs = (t.dd[c] * t.sy[c] - t.sd[c] * t.dy[c]) / det;
            xd = (t.ss[c] * t.dy[c] - t.sd[c] * t.sy[c]) / det;
        }
        if (!(xs > 0.0 && xd > 0.0)) {
            xs = 0.0;
            xd = 0.0;
            if (t.dd[c] > 0.0) {
                xd = max(t.dy[c] / t.dd[c], 0.0);
            }
        }
        a_s += xs / 3.0;
        a[c] = xd;
    }
    return vec4<f32>(a_s, a);
}

fn start_cost(t: RgbSums, x: vec4<f32>) -> f32 {
    let a = x.yzw;
    let q = t.yy - 2.0 * (x.x * t.sy + a * t.dy) + x.x * x.x * t.ss + 2.0 * x.x * a * t.sd + a * a * t.dd;
    return 0.5 * (q.x + q.y + q.z);
}

// Each σ start's linear start from its value sums, and the start of lowest cost. The runs take
// their starts from here, so that the unrolled value sums are inlined once.
struct StartScan {
    best: u32,
    lin: array<vec4<f32>, N_STARTS>,
}

fn start_scan(specular: bool) -> StartScan {
    var scan: StartScan;
    var best_cost = 3.4e38;
    for (var i = 0u; i < N_STARTS; i++) {
        let t = rgb_sums(STARTS[i], specular);
        let lin = start_from(t, specular);
        scan.lin[i] = lin;
        let c = start_cost(t, lin);
        if (c < best_cost) {
            best_cost = c;
            scan.best = i;
        }
    }
    return scan;
}

// LM over (σ, a_s, a) for TSON, or (σ, a) for Oren–Nayar (a_s held at 0).
fn rgb_plain(model: u32) -> RgbChosen {
    let specular = model == FIT_MODEL_TSON;
    let scan = start_scan(specular);
    let runs = select(1u, N_STARTS, REFINE_ALL);
    var best = RgbChosen(RgbSolution(model, 0.0, 0.0, vec3<f32>(0.0), 0u, FIT_STATUS_CONVERGED),
        RgbNormal(3.4e38, 0.0, 0.0, 0.0, 0.0, 0.0, vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0.0, vec3<f32>(0.0)));
    for (var run = 0u; run < runs; run++) {
        var index = scan.best;
        if (REFINE_ALL) {
            index = run;
        }
        let s0 = STARTS[index];
        let lin = scan.lin[index];
        var x = vec2<f32>(s0, lin.x);
        var a = lin.yzw;
        var t_x = x;
        var t_a = a;
        var cur = RgbNormal(3.4e38, 0.0, 0.0, 0.0, 0.0, 0.0, vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0.0, vec3<f32>(0.0));
        var damping = lm_damping();
        var status = FIT_STATUS_ITERATION_LIMIT;
        for (var evaluation = 0u; evaluation < MAX_ITERATIONS * 4u; evaluation++) {
            let q = rgb_normal(t_x.x, vec4<f32>(t_x.y, t_a));
            let moved = all(abs(t_x - x) <= XTOL * (abs(x) + vec2<f32>(XTOL))) && all(abs(t_a - a) <= XTOL * (abs(a) + vec3<f32>(XTOL)));
            let verdict = lm_judge(&damping, cur.cost, q.cost, moved);
            if (verdict == LM_ACCEPT || verdict == LM_ACCEPT_CONVERGED) {
                x = t_x;
                a = t_a;
                cur = q;
            }
            if (verdict == LM_ACCEPT_CONVERGED || verdict == LM_CONVERGED) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            if (cur.cost <= 0.0 || damping.iterations >= MAX_ITERATIONS) {
                if (cur.cost <= 0.0) {
                    status = FIT_STATUS_CONVERGED;
                }
                break;
            }
            // Free parameters: not held on a bound by an outward gradient (a_s is held for ON).
            let free_p = vec2<bool>(
                !((x.x <= SIGMA_MIN && cur.gp0 > 0.0) || (x.x >= SIGMA_MAX && cur.gp0 < 0.0)),
                specular && !(x.y <= 0.0 && cur.gp1 > 0.0));
            let free_a = !(a <= vec3<f32>(0.0) & cur.ga > vec3<f32>(0.0));
            if (!any(free_p) && !any(free_a)) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            let on_p = select(vec2<f32>(0.0), vec2<f32>(1.0), free_p);
            let on_a = select(vec3<f32>(0.0), vec3<f32>(1.0), free_a);
            // Damped blocks with held rows and columns replaced by the identity.
            let d_aa = select(vec3<f32>(1.0), cur.aa * (1.0 + damping.lambda) + 1e-30, free_a);
            let a00 = select(1.0, cur.pp00 * (1.0 + damping.lambda) + 1e-30, free_p.x);
            let a11 = select(1.0, cur.pp11 * (1.0 + damping.lambda) + 1e-30, free_p.y);
            let a01 = cur.pp01 * on_p.x * on_p.y;
            let b0 = cur.pa0 * on_p.x * on_a;
            let b1 = cur.pa1 * on_p.y * on_a;
            let gp = -vec2<f32>(cur.gp0, cur.gp1) * on_p;
            let ga = -cur.ga * on_a;
            // Schur complement of the diagonal albedo block: (A − B D⁻¹ Bᵀ) δp = gp − B D⁻¹ ga.
            let s00 = a00 - dot(b0, b0 / d_aa);
            let s01 = a01 - dot(b0, b1 / d_aa);
            let s11 = a11 - dot(b1, b1 / d_aa);
            let r0 = gp.x - dot(b0, ga / d_aa);
            let r1 = gp.y - dot(b1, ga / d_aa);
            let det = s00 * s11 - s01 * s01;
            if (!(abs(det) > 0.0)) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            let dp = vec2<f32>(s11 * r0 - s01 * r1, s00 * r1 - s01 * r0) / det;
            let da = (ga - b0 * dp.x - b1 * dp.y) / d_aa;
            t_x = clamp(x + dp, vec2<f32>(SIGMA_MIN, 0.0), vec2<f32>(SIGMA_MAX, 3.4e38));
            t_a = max(a + da, vec3<f32>(0.0));
        }
        if (cur.cost < best.n.cost) {
            best = RgbChosen(RgbSolution(model, x.x, x.y, a, damping.iterations, status), cur);
        }
    }
    return best;
}

// Lambert: each channel's albedo a ratio of sums, from the pass at a = 0 (f·L is D's weight c).
fn rgb_lambert() -> RgbChosen {
    let zero = rgb_lambert_normal(vec3<f32>(0.0));
    let a = select(vec3<f32>(0.0), max(-zero.ga / zero.aa, vec3<f32>(0.0)), zero.aa > vec3<f32>(0.0));
    return RgbChosen(RgbSolution(FIT_MODEL_LAMBERT, 0.0, 0.0, a, 1u, FIT_STATUS_CONVERGED), rgb_lambert_normal(a));
}

fn rgb_fit_model(model: u32) -> RgbChosen {
    if (model == FIT_MODEL_LAMBERT) {
        return rgb_lambert();
    }
    return rgb_plain(model);
}

fn rgb_bic(n: RgbNormal, model: u32) -> f32 {
    // Parameters: Lambert 3, Oren–Nayar 4, TSON 5.
    return n.n * log(max(2.0 * n.cost / n.n, 1e-37)) + (f32(model) + 3.0) * log(n.n);
}

// As engine/src/fit/rgb.rs: the lowest BIC of the three models.
fn rgb_fit_auto() -> RgbChosen {
    var best = rgb_fit_model(FIT_MODEL_LAMBERT);
    for (var model = FIT_MODEL_OREN_NAYAR; model <= FIT_MODEL_TSON; model++) {
        let c = rgb_plain(model);
        if (rgb_bic(c.n, model) < rgb_bic(best.n, best.s.model)) {
            best = c;
        }
    }
    return best;
}

// Per texel: σ, a_s, a_R, a_G, a_B, cost, Σw, n, iterations, status, model, then the normal
// equations: pp00, pp01, pp11, pa0 (3), pa1 (3), aa (3).
fn write_result(i: u32, c: RgbChosen) {
    let o = i * RESULT_STRIDE / 4u;
    let s = c.s;
    let n = c.n;
    results[o] = vec4<f32>(s.sigma, s.specular, s.albedo.x, s.albedo.y);
    results[o + 1u] = vec4<f32>(s.albedo.z, n.cost, n.wsum, n.n);
    results[o + 2u] = vec4<f32>(f32(s.iterations), f32(s.status), f32(s.model), n.pp00);
    results[o + 3u] = vec4<f32>(n.pp01, n.pp11, n.pa0.x, n.pa0.y);
    results[o + 4u] = vec4<f32>(n.pa0.z, n.pa1.x, n.pa1.y, n.pa1.z);
    results[o + 5u] = vec4<f32>(n.aa.x, n.aa.y, n.aa.z, 0.0);
}

// 64 invocations: a multiple of every subgroup width we run on (8 on lavapipe, 32/64 on GPUs).
@compute @workgroup_size(64)
fn fit_rgb_batch(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    // The last workgroup runs past the last texel; those invocations must not write.
    if (i >= params.n_fits || (i + 1u) * RESULT_STRIDE > 4u * arrayLength(&results)
        || N_QUADS * params.n_fits > arrayLength(&values)
        || (WEIGHTS_BOUND && N_QUADS * params.n_fits > arrayLength(&weights))) {
        return;
    }
    FIT_INDEX = i;
    load_texel(i);
    write_result(i, solve());
}
