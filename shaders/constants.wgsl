// Constants shared by the WGSL model and the engine's f64 model.
//
// This file is the single source of these numbers: the engine's build script reads every
// `const NAME: TYPE = VALUE;` line below and emits the same constants for the CPU (f64) side,
// so the two paths cannot drift apart. Keep one constant per line in that form.

const PI: f32 = 3.14159265358979323846;

// Oren–Nayar (1994) coefficients, paper eq. 3 (docs/model.md#oren-nayar). The paper's OCR prints 0.009 in the
// second C2 branch; Oren & Nayar, Mitsuba 0.6 and the Disney BRDF Explorer use 0.09, as we do.
const ON_C1_GAIN: f32 = 0.5;
const ON_C1_SIGMA2: f32 = 0.33;
const ON_C2_GAIN: f32 = 0.45;
const ON_C23_SIGMA2: f32 = 0.09;
const ON_C3_GAIN: f32 = 0.125;
// The interreflection term L2 of Oren & Nayar, omitted by the paper, offered as an option.
const ON_L2_GAIN: f32 = 0.17;
const ON_L2_SIGMA2: f32 = 0.13;

// Model identifiers, as passed to the kernels.
const MODEL_TSON: u32 = 0u;
const MODEL_TORRANCE_SPARROW: u32 = 1u;
const MODEL_OREN_NAYAR: u32 = 2u;
const MODEL_LAMBERT: u32 = 3u;

// Bit flags of a kernel's `flags` uniform.
const FLAG_INTERREFLECTION: u32 = 1u;
const FLAG_BRDF: u32 = 2u;
const FLAG_NORMALIZED: u32 = 4u;

// Fit statuses and models, as the fit kernels report them (engine: fit::Status, fit::FitModel).
const FIT_STATUS_CONVERGED: u32 = 0u;
const FIT_STATUS_ITERATION_LIMIT: u32 = 1u;
const FIT_STATUS_SINGULAR: u32 = 2u;
const FIT_STATUS_INVALID_INPUT: u32 = 3u;
const FIT_MODEL_LAMBERT: u32 = 0u;
const FIT_MODEL_OREN_NAYAR: u32 = 1u;
const FIT_MODEL_TSON: u32 = 2u;
// `auto`: the lowest BIC of the three.
const FIT_MODEL_AUTO: u32 = 3u;
