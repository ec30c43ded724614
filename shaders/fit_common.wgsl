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
// Observation-major values: neighbouring invocations read neighbouring values (one vector load on a
// SIMD CPU, a coalesced read on a GPU), and an image of a capture set is one observation of every
// texel already. Each kernel states its layout.
@group(0) @binding(1) var<storage, read> values: array<f32>;
// Weights in the same layout (a 1-element buffer, never read, when HAS_WEIGHTS is false).
@group(0) @binding(2) var<storage, read> weights: array<f32>;
// Observation constants for passes generated as loops (bound, but not read, where a pass is unrolled):
// per observation [ts.gain, ts.theta_a2, on.c, on.e] and [on.ir, factor, 0, 0].
@group(0) @binding(3) var<storage, read> observations: array<vec4<f32>>;
// RESULT_STRIDE floats per fit, see each kernel's `write_result`.
@group(0) @binding(4) var<storage, read_write> results: array<f32>;
