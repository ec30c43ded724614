// Batched fits of the scaled form, one invocation per fit (a texel or a sample), all iterations in
// one dispatch. Host side: engine/src/gpu/fit.rs, the f64 twins: engine/src/fit/.
//
// The host generates, ahead of this file, the constants of the batch (N_OBS, FIT_MODEL, STARTS, …),
// `solve` (fit_auto or fit_fixed), `solver` (plain or separable), `load_fit`, `start_sigma`, and
// the observation passes: `start_sums` and `probe_sums` (the start scan's value sums), `sums`,
// `sums_full_tson`, `sums_full_on`, `normal_tson`, `normal_on` and `normal_lambert`. Each pass runs
// over the N_OBS observations shared by every fit of the batch, with each observation's
// direction-only constants (TsTerms, OnTerms, BRDF factor, computed in f64 on the host) folded into
// the code as literals and the loop unrolled: per observation and pass that leaves one exp and a
// few multiply-adds, and the values read from this fit's row. The start scan needs no exp at all:
// at the fixed σ starts S and D of every observation are constants too, folded in as literals (and
// without weights, so are their sums ΣS², ΣSD, ΣD²), which leaves a multiply-add per observation
// and start for Σw·S·y, and one per observation and Oren–Nayar term for every start's Σw·D·y (D is
// linear in its terms).
//
// Separable solver (`Solver::Separable`), as engine/src/fit/separable.rs: the linear parameters
// a·k and a·(1−k) come from a 2×2 non-negative least squares on weighted sums at each σ, and σ is
// refined by Levenberg–Marquardt with Kaufman's Jacobian, one pass per trial σ. The cost and the
// gradient come from residual sums (see Sums), which keeps them accurate in f32 down to the fit's
// own residual; the loop ends when σ moves by less than XTOL relative.
//
// Plain solver (`Solver::Plain`, the default), as engine/src/fit/lm.rs: LM over (σ, k, a) with
// Marquardt damping, a step projected onto the box and parameters held on a bound by an outward
// gradient.

// FitParams and the bindings: fit_common.wgsl. Value j of fit i in row j of the fit's quads.

const RESULT_STRIDE: u32 = 16u;

// This invocation's values and weights, copied once from the storage buffers: every pass reads
// them again, and a private array is read with one plain load per observation where a storage
// buffer costs a gather on lavapipe. With weights, WS holds each root weight √w and YS each √w·y
// (the generated `load_fit`), so that the passes scale S and D once per observation and sum
// plain products.
var<private> YS: array<f32, N_OBS>;
var<private> WS: array<f32, N_OBS>;

fn weight(j: u32) -> f32 {
    if (HAS_WEIGHTS) {
        return WS[j];
    }
    return 1.0;
}

// The value sums of the start scan at one start: Σw·S², Σw·S·D, Σw·D², Σw·S·y, Σw·D·y, Σw·y².
struct ValueSums {
    ss: f32, sd: f32, dd: f32, sy: f32, dy: f32, yy: f32,
}

// Weighted sums of one pass (S, D with the BRDF factor; ′ = ∂/∂σ).
// The full passes also take linear parameters x̂ (the last accepted ones) and sum the residuals
// r̂ = x̂s·S + x̂d·D − y directly: cost and gradient at the new optimum x* then follow as r̂'s sums
// plus corrections in Δx = x* − x̂, without the cancellation of Σwy² − 2bᵀx + xᵀAx.
struct Sums {
    ss: f32, sd: f32, dd: f32, sy: f32, dy: f32, yy: f32,
    s1s: f32, s1d: f32, d1s: f32, d1d: f32, s1s1: f32, s1d1: f32, d1d1: f32,
    rr: f32, sr: f32, dr: f32, s1r: f32, d1r: f32,
}

// Cost ½Σw·r², Σw, the number of valid observations, and the normal equations JᵀJ, Jᵀr over
// (σ, k, a) (the k column is S − D scaled, also for models without k; the host picks the
// parameters each model fits).
struct Normal {
    cost: f32, wsum: f32, n: f32,
    j00: f32, j01: f32, j02: f32, j11: f32, j12: f32, j22: f32,
    g0: f32, g1: f32, g2: f32,
}

struct Projected {
    sigma: f32,
    xs: f32,
    xd: f32,
    cost: f32,
    gradient: f32,
    curvature: f32,
}

struct Solution {
    model: u32,
    sigma: f32,
    k: f32,
    scale: f32,
    iterations: u32,
    status: u32,
}

// min ½xᵀAx − bᵀx over x ≥ 0, two columns: (x0, x1, objective). As engine/src/fit/nnls.rs.
fn nnls2(a00: f32, a01: f32, a11: f32, b0: f32, b1: f32) -> vec3<f32> {
    var best = vec3<f32>(0.0, 0.0, 0.0);
    let det = a00 * a11 - a01 * a01;
    if (det > 1e-6 * a00 * a11 && det > 0.0) {
        let x0 = (a11 * b0 - a01 * b1) / det;
        let x1 = (a00 * b1 - a01 * b0) / det;
        if (x0 > 0.0 && x1 > 0.0) {
            let o = 0.5 * (a00 * x0 * x0 + 2.0 * a01 * x0 * x1 + a11 * x1 * x1) - b0 * x0 - b1 * x1;
            if (o < best.z) {
                best = vec3<f32>(x0, x1, o);
            }
        }
    }
    if (a00 > 0.0 && b0 > 0.0) {
        let x0 = b0 / a00;
        let o = -0.5 * b0 * x0;
        if (o < best.z) {
            best = vec3<f32>(x0, 0.0, o);
        }
    }
    if (a11 > 0.0 && b1 > 0.0) {
        let x1 = b1 / a11;
        let o = -0.5 * b1 * x1;
        if (o < best.z) {
            best = vec3<f32>(0.0, x1, o);
        }
    }
    return best;
}

// The projected problem at σ; `tson` uses both columns, otherwise D alone. `xhat` are the linear
// parameters the residual sums of `t` were taken at (see Sums).
fn project(t: Sums, sigma: f32, tson: bool, xhat: vec2<f32>) -> Projected {
    var xs = 0.0;
    var xd = 0.0;
    var free_s = false;
    var free_d = false;
    if (tson) {
        let x = nnls2(t.ss, t.sd, t.dd, t.sy, t.dy);
        xs = x.x;
        xd = x.y;
        free_s = xs > 0.0;
        free_d = xd > 0.0;
    } else if (t.dd > 0.0) {
        xd = max(t.dy / t.dd, 0.0);
        free_d = xd > 0.0;
    }
    let ds = xs - xhat.x;
    let dd = xd - xhat.y;
    let cost = max(0.5 * t.rr + ds * t.sr + dd * t.dr + 0.5 * (ds * ds * t.ss + 2.0 * ds * dd * t.sd + dd * dd * t.dd), 0.0);
    let gradient = xs * (t.s1r + ds * t.s1s + dd * t.s1d) + xd * (t.d1r + ds * t.d1s + dd * t.d1d);
    let uu = xs * xs * t.s1s1 + 2.0 * xs * xd * t.s1d1 + xd * xd * t.d1d1;
    let cs = xs * t.s1s + xd * t.d1s;
    let cd = xs * t.s1d + xd * t.d1d;
    var proj = 0.0;
    if (free_s && free_d) {
        let det = t.ss * t.dd - t.sd * t.sd;
        if (det > 0.0) {
            proj = (t.dd * cs * cs - 2.0 * t.sd * cs * cd + t.ss * cd * cd) / det;
        }
    } else if (free_s && t.ss > 0.0) {
        proj = cs * cs / t.ss;
    } else if (free_d && t.dd > 0.0) {
        proj = cd * cd / t.dd;
    }
    // Kaufman's curvature, kept positive against f32 cancellation.
    let curvature = max(uu - proj, 1e-4 * uu);
    return Projected(sigma, xs, xd, cost, gradient, curvature);
}

// ---- Drivers. A driver compiles every call of a function into its own copy (NIR inlines them
// all), and a pass unrolled over N_OBS observations is large: so each driver below calls each
// pass from one place only, and the host's generated `solve` and `final_normal` call one driver.

fn projected_at(base: u32, sigma: f32, tson: bool, xhat: vec2<f32>) -> Projected {
    if (tson) {
        return project(sums_full_tson(base, sigma, xhat), sigma, true, xhat);
    }
    return project(sums_full_on(base, sigma, xhat), sigma, false, xhat);
}

struct Scan {
    index: u32,
    x: vec2<f32>,
    cost: f32,
}

// The start of lowest projected cost among the value sums at the starts (all of them, or only
// `only` when it is < N_STARTS), with its linear parameters.
fn scan(all: array<ValueSums, N_STARTS>, tson: bool, only: u32) -> Scan {
    var best = Scan(0u, vec2<f32>(0.0, 0.0), 3.4e38);
    for (var i = 0u; i < N_STARTS; i++) {
        if (only < N_STARTS && i != only) {
            continue;
        }
        let t = all[i];
        var x = vec2<f32>(0.0, 0.0);
        var objective = 0.0;
        if (tson) {
            let n = nnls2(t.ss, t.sd, t.dd, t.sy, t.dy);
            x = n.xy;
            objective = n.z;
        } else if (t.dd > 0.0 && t.dy > 0.0) {
            x = vec2<f32>(0.0, t.dy / t.dd);
            objective = -0.5 * t.dy * x.y;
        }
        let cost = max(0.5 * t.yy + objective, 0.0);
        if (cost < best.cost) {
            best = Scan(i, x, cost);
        }
    }
    return best;
}

// The separable solver: per run (every start, or the best one), 1-D Levenberg–Marquardt over σ,
// one full pass per trial σ.
fn separable(base: u32, tson: bool, refine_all: bool, only_start: u32) -> Chosen {
    var best = Projected(0.0, 0.0, 0.0, 3.4e38, 0.0, 0.0);
    var best_iterations = 0u;
    var best_status = FIT_STATUS_CONVERGED;
    var runs = 1u;
    if (refine_all) {
        runs = N_STARTS;
    }
    let at_starts = start_sums(base, tson);
    for (var run = 0u; run < runs; run++) {
        var only = only_start;
        if (refine_all) {
            only = run;
        }
        let start = scan(at_starts, tson, only);
        var trial = start_sigma(start.index);
        var xhat = start.x;
        var cur = Projected(0.0, 0.0, 0.0, 3.4e38, 0.0, 0.0);
        var damping = lm_damping();
        var status = FIT_STATUS_ITERATION_LIMIT;
        for (var evaluation = 0u; evaluation < MAX_ITERATIONS * 4u; evaluation++) {
            let q = projected_at(base, trial, tson, xhat);
            let moved = abs(trial - cur.sigma) <= XTOL * (abs(cur.sigma) + XTOL);
            let verdict = lm_judge(&damping, cur.cost, q.cost, moved);
            if (verdict == LM_ACCEPT || verdict == LM_ACCEPT_CONVERGED) {
                cur = q;
            }
            if (verdict == LM_ACCEPT_CONVERGED || verdict == LM_CONVERGED) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            let held = (cur.sigma <= SIGMA_MIN && cur.gradient > 0.0) || (cur.sigma >= SIGMA_MAX && cur.gradient < 0.0);
            if (cur.cost <= 0.0 || held || cur.curvature <= 0.0) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            if (damping.iterations >= MAX_ITERATIONS) {
                break;
            }
            trial = clamp(cur.sigma - cur.gradient / (cur.curvature * (1.0 + damping.lambda)), SIGMA_MIN, SIGMA_MAX);
            xhat = vec2<f32>(cur.xs, cur.xd);
        }
        if (cur.cost < best.cost) {
            best = cur;
            best_iterations = damping.iterations;
            best_status = status;
        }
    }
    let a = best.xs + best.xd;
    var k = 0.0;
    var model = FIT_MODEL_OREN_NAYAR;
    if (tson) {
        model = FIT_MODEL_TSON;
        if (a > 0.0) {
            k = best.xs / a;
        }
    }
    let s = Solution(model, best.sigma, k, a, best_iterations, best_status);
    // The final pass: cost and JᵀJ with the residuals computed directly.
    return Chosen(s, normal_of(base, model, vec3<f32>(s.sigma, s.k, s.scale)));
}

// The normal-equation passes this invocation has run (LM trial points, accepted or not, and
// final passes): result slot 15, by which `tson bench` counts the kernel's operations.
var<private> NORMAL_PASSES: u32;

fn normal_of(base: u32, model: u32, x: vec3<f32>) -> Normal {
    NORMAL_PASSES += 1u;
    if (model == FIT_MODEL_TSON) {
        return normal_tson(base, x.x, x.y, x.z);
    }
    if (model == FIT_MODEL_OREN_NAYAR) {
        return normal_on(base, x.x, x.z);
    }
    return normal_lambert(base, x.z);
}

fn upper_bound(i: u32) -> f32 {
    if (i == 0u) {
        return SIGMA_MAX;
    }
    if (i == 1u) {
        return 1.0;
    }
    return 3.4e38;
}

fn lower_bound(i: u32) -> f32 {
    if (i == 0u) {
        return SIGMA_MIN;
    }
    return 0.0;
}

// The plain solver: per run, Levenberg–Marquardt over the parameters of `model` (σ, k, a; Oren–
// Nayar holds k at 0) from the linear start, one normal-equations pass per trial point.
fn plain(base: u32, model: u32, refine_all: bool, only_start: u32) -> Chosen {
    let tson = model == FIT_MODEL_TSON;
    var fitted = vec3<bool>(true, true, true);
    if (!tson) {
        fitted = vec3<bool>(true, false, true);
    }
    let lo = vec3<f32>(SIGMA_MIN, 0.0, 0.0);
    let hi = vec3<f32>(SIGMA_MAX, 1.0, 3.4e38);
    var best = Chosen(Solution(model, 0.0, 0.0, 0.0, 0u, FIT_STATUS_CONVERGED),
        Normal(3.4e38, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    var runs = 1u;
    if (refine_all) {
        runs = N_STARTS;
    }
    let at_starts = start_sums(base, tson);
    for (var run = 0u; run < runs; run++) {
        var only = only_start;
        if (refine_all) {
            only = run;
        }
        let start = scan(at_starts, tson, only);
        let a0 = start.x.x + start.x.y;
        var k0 = 0.5;
        if (tson && a0 > 0.0) {
            k0 = start.x.x / a0;
        }
        if (!tson) {
            k0 = 0.0;
        }
        var trial = clamp(vec3<f32>(start_sigma(start.index), k0, a0), lo, hi);
        var x = trial;
        var cur = Normal(3.4e38, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        var damping = lm_damping();
        var status = FIT_STATUS_ITERATION_LIMIT;
        for (var evaluation = 0u; evaluation < MAX_ITERATIONS * 4u; evaluation++) {
            let q = normal_of(base, model, trial);
            let moved = all(abs(trial - x) <= XTOL * (abs(x) + vec3<f32>(XTOL)));
            let verdict = lm_judge(&damping, cur.cost, q.cost, moved);
            if (verdict == LM_ACCEPT || verdict == LM_ACCEPT_CONVERGED) {
                x = trial;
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
            let g = vec3<f32>(cur.g0, cur.g1, cur.g2);
            // Free: fitted, and not held on a bound by an outward gradient. (Component-wise, with
            // no dynamic indexing, which would put these vectors in scratch memory.)
            let free = fitted & !((x <= lo & g > vec3<f32>(0.0)) | (x >= hi & g < vec3<f32>(0.0)));
            if (!any(free)) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            let on = select(vec3<f32>(0.0), vec3<f32>(1.0), free);
            // Rows and columns of held parameters are replaced by the identity, so their step is 0.
            let damped = vec3<f32>(cur.j00, cur.j11, cur.j22) * (1.0 + damping.lambda) + 1e-30;
            let m = mat3x3<f32>(
                vec3<f32>(select(1.0, damped.x, free.x), cur.j01 * on.x * on.y, cur.j02 * on.x * on.z),
                vec3<f32>(cur.j01 * on.x * on.y, select(1.0, damped.y, free.y), cur.j12 * on.y * on.z),
                vec3<f32>(cur.j02 * on.x * on.z, cur.j12 * on.y * on.z, select(1.0, damped.z, free.z)));
            let rhs = -g * on;
            let det = determinant(m);
            if (det == 0.0) {
                status = FIT_STATUS_CONVERGED;
                break;
            }
            // Cramer's rule on the damped 3×3 system.
            let d = vec3<f32>(
                determinant(mat3x3<f32>(rhs, m[1], m[2])),
                determinant(mat3x3<f32>(m[0], rhs, m[2])),
                determinant(mat3x3<f32>(m[0], m[1], rhs))) / det;
            trial = clamp(x + d, lo, hi);
        }
        // The last accepted pass is the final one: its cost and JᵀJ are at x.
        if (cur.cost < best.n.cost) {
            best = Chosen(Solution(model, x.x, x.y, x.z, damping.iterations, status), cur);
        }
    }
    return best;
}

// Lambert: a = Σw·f·L·y / Σw·(f·L)², from the normal equations at a = 0.
fn lambert_scale(n: Normal) -> f32 {
    if (n.j22 > 0.0) {
        return max(-n.g2 / n.j22, 0.0);
    }
    return 0.0;
}

// One model's fit and its final pass. `only_start` < N_STARTS restricts the best-start
// refinement to that start.
fn fit_model(base: u32, model: u32, only_start: u32) -> Chosen {
    if (model == FIT_MODEL_LAMBERT) {
        let a = lambert_scale(normal_lambert(base, 0.0));
        return Chosen(Solution(FIT_MODEL_LAMBERT, 0.0, 0.0, a, 1u, FIT_STATUS_CONVERGED), normal_lambert(base, a));
    }
    return solver(base, model, only_start);
}

fn bic(cost: f32, n: f32, model: u32) -> f32 {
    // Parameters: Lambert 1, Oren–Nayar 2, TSON 3.
    return n * log(max(2.0 * cost / n, 1e-37)) + (f32(model) + 1.0) * log(n);
}

struct Chosen {
    s: Solution,
    n: Normal,
}

// As engine/src/fit/select.rs: Lambert and Oren–Nayar, then TSON only where the lobe probe says a
// specular term may pay for its parameter, refined from the probe's best start; the lowest BIC
// wins. Returns the final pass too.
fn fit_auto(base: u32) -> Chosen {
    var best = fit_model(base, FIT_MODEL_LAMBERT, N_STARTS);
    var best_bic = bic(best.n.cost, best.n.n, FIT_MODEL_LAMBERT);
    let on = fit_model(base, FIT_MODEL_OREN_NAYAR, N_STARTS);
    let on_bic = bic(on.n.cost, on.n.n, FIT_MODEL_OREN_NAYAR);
    if (on_bic < best_bic) {
        best = on;
        best_bic = on_bic;
    }
    // The probe has two parameters more than Oren–Nayar: BIC's break-even for two.
    let n = max(on.n.n, 1.0);
    let break_even = on.n.cost * pow(n, -2.0 / n);
    var probe = Scan(N_STARTS, vec2<f32>(0.0, 0.0), 0.0);
    if (LOBE_PROBE) {
        probe = scan(probe_sums(base, max(on.s.sigma, SIGMA_MIN)), true, N_STARTS);
    }
    if (probe.cost < break_even) {
        // The probe's best lobe width is TSON's start (point fits still run every start).
        var only = N_STARTS;
        if (LOBE_PROBE) {
            only = probe.index;
        }
        let tson = fit_model(base, FIT_MODEL_TSON, only);
        if (bic(tson.n.cost, tson.n.n, FIT_MODEL_TSON) < best_bic) {
            best = tson;
        }
    }
    return best;
}

fn fit_fixed(base: u32) -> Chosen {
    return fit_model(base, FIT_MODEL, N_STARTS);
}

// Per fit: σ, k, a, cost, Σw, n_valid, iterations, status, model, then JᵀJ (6 entries) at the
// solution, from a final pass with the residuals computed directly (accurate in f32), and the
// number of normal-equation passes run.
fn write_result(i: u32, c: Chosen) {
    let o = i * RESULT_STRIDE / 4u;
    let s = c.s;
    let n = c.n;
    results[o] = vec4<f32>(s.sigma, s.k, s.scale, n.cost);
    results[o + 1u] = vec4<f32>(n.wsum, n.n, f32(s.iterations), f32(s.status));
    results[o + 2u] = vec4<f32>(f32(s.model), n.j00, n.j01, n.j02);
    results[o + 3u] = vec4<f32>(n.j11, n.j12, n.j22, f32(NORMAL_PASSES));
}

// 64 invocations: a multiple of every subgroup width we run on (8 on lavapipe, 32/64 on GPUs).
@compute @workgroup_size(64)
fn fit_batch(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    // The last workgroup runs past the last fit; those invocations must not write.
    if (i >= params.n_fits || (i + 1u) * RESULT_STRIDE > 4u * arrayLength(&results)
        || N_QUADS * params.n_fits > arrayLength(&values)
        || (WEIGHTS_BOUND && N_QUADS * params.n_fits > arrayLength(&weights))) {
        return;
    }
    FIT_INDEX = i;
    load_fit(i);
    write_result(i, solve(i));
}
