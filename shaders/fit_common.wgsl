// What the fit kernels (fit.wgsl, fit_rgb.wgsl) share: the dispatch parameters and the bindings.
// Host side: engine/src/gpu/fit.rs.

struct FitParams {
    // Fits in this dispatch, also the stride between neighbouring fits' values of one observation.
    n_fits: u32,
    // Invocations per row of the 2-D dispatch.
    row_stride: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: FitParams;
// Each fit's rows (observations, or channels × observations) in quads of four rows, observation-
// major: quad q of fit i at q·n_fits + i, so that neighbouring invocations read neighbouring
// vectors (a coalesced read on a GPU) and each reads four of its values at a time (lavapipe reads
// a storage buffer lane by lane: a read of four costs little more than one). Written by
// engine/src/gpu/fit.rs `upload_tile`, read by the generated `load_fit` / `load_texel`.
@group(0) @binding(1) var<storage, read> values: array<vec4<f32>>;
// Weights in the same layout (one quad, never read, where a batch has none or its values carry
// its masks).
@group(0) @binding(2) var<storage, read> weights: array<vec4<f32>>;
// Observation constants for passes generated as loops (bound, but not read, where a pass is unrolled):
// per observation [f·ts.gain, ts.theta_a2, f·on.c, f·on.e] and [f·on.ir, 0, 0, 0], the design's
// factor f (1/cos θi for BRDF data) folded into the terms, S and D being linear in them.
@group(0) @binding(3) var<storage, read> observations: array<vec4<f32>>;
// RESULT_STRIDE floats per fit, see each kernel's `write_result`, written four at a time (lavapipe
// writes a storage buffer lane by lane, a branch per lane and store: one store of four costs
// about what one of one does).
@group(0) @binding(4) var<storage, read_write> results: array<vec4<f32>>;

// The fit this invocation works on, set by the entry point.
var<private> FIT_INDEX: u32;

// Observation j's constants (half 0: [f·gain, θa², f·c, f·e], half 1: [f·ir, 0, 0, 0]) for the loop
// passes: shared by the batch, or with GEOMETRY_PER_FIT (near-field capture sets) each fit's own,
// observation-major like the values.
fn observation(j: u32, half: u32) -> vec4<f32> {
    if (GEOMETRY_PER_FIT) {
        return observations[2u * (j * params.n_fits + FIT_INDEX) + half];
    }
    return observations[2u * j + half];
}

// Marquardt's damping and the accept/reject rule of a Levenberg–Marquardt step, shared by every
// solver of both fit kernels; the f64 twin is engine/src/fit/damping.rs (here in f32, λ has a
// floor of 1e-7 and a run of 12 rejections ends the fit). A trial point against the current one:
// not lower, but the step moved every parameter by less than XTOL: converged (more damping only
// shortens the step, and in f32 the cost's rounding decides it); lower: taken (converged if it
// lowered the cost by less than FTOL relative or moved less than XTOL); else rejected, λ × 10.
// The first evaluation (cost 3.4e38) is the start: taken, and no step.
struct Damping {
    lambda: f32,
    rejected: u32,
    iterations: u32,
}

const LM_ACCEPT: u32 = 0u;
const LM_ACCEPT_CONVERGED: u32 = 1u;
const LM_REJECT: u32 = 2u;
const LM_CONVERGED: u32 = 3u;

fn lm_damping() -> Damping {
    return Damping(1e-3, 0u, 0u);
}

fn lm_judge(d: ptr<function, Damping>, cost: f32, trial: f32, moved: bool) -> u32 {
    if (trial >= cost && moved) {
        return LM_CONVERGED;
    }
    if (trial < cost) {
        if (cost >= 3.4e38) {
            return LM_ACCEPT;
        }
        let rel = (cost - trial) / cost;
        (*d).iterations += 1u;
        (*d).lambda = max((*d).lambda * 0.1, 1e-7);
        (*d).rejected = 0u;
        if (rel < FTOL || moved) {
            return LM_ACCEPT_CONVERGED;
        }
        return LM_ACCEPT;
    }
    (*d).lambda = (*d).lambda * 10.0;
    (*d).rejected += 1u;
    if ((*d).rejected >= 12u) {
        return LM_CONVERGED;
    }
    return LM_REJECT;
}
