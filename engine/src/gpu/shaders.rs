//! The WGSL sources, embedded at build time from `shaders/`: the single source of the model for
//! the engine's kernels and for the browser viewer, which is served the same files.
//!
//! WGSL has no includes, so a kernel's module is the model files followed by the kernel file
//! (module-scope declarations may come in any order).

/// The model, in dependency order (one file per term, same names as `engine/src/model/`).
pub const MODEL_FILES: [(&str, &str); 6] = [
    ("constants.wgsl", include_str!("../../../shaders/constants.wgsl")),
    ("geometry.wgsl", include_str!("../../../shaders/geometry.wgsl")),
    ("torrance_sparrow.wgsl", include_str!("../../../shaders/torrance_sparrow.wgsl")),
    ("oren_nayar.wgsl", include_str!("../../../shaders/oren_nayar.wgsl")),
    ("lambert.wgsl", include_str!("../../../shaders/lambert.wgsl")),
    ("tson.wgsl", include_str!("../../../shaders/tson.wgsl")),
];

/// Compute kernels; each is compiled together with the model.
pub const KERNEL_FILES: [(&str, &str); 2] = [
    ("eval.wgsl", include_str!("../../../shaders/eval.wgsl")),
    ("grid.wgsl", include_str!("../../../shaders/grid.wgsl")),
];

/// The fit kernels' shared dispatch parameters and bindings.
pub const FIT_COMMON: &str = include_str!("../../../shaders/fit_common.wgsl");
/// The batched fit kernel's solver; `gpu::fit` generates the passes it calls for each batch.
pub const FIT_KERNEL: &str = include_str!("../../../shaders/fit.wgsl");
/// The batched colour fit kernel's solver (`gpu::fit_rgb` generates its passes).
pub const FIT_RGB_KERNEL: &str = include_str!("../../../shaders/fit_rgb.wgsl");

/// The model files followed by `kernel`.
pub fn with_model(kernel: &str) -> String {
    let mut source = String::new();
    for (name, text) in MODEL_FILES {
        source.push_str(&format!("// ---- {name}\n"));
        source.push_str(text);
    }
    source.push_str("// ---- kernel\n");
    source.push_str(kernel);
    source
}

/// A kernel file by name, compiled with the model.
pub fn kernel(name: &str) -> String {
    let (_, text) = KERNEL_FILES.iter().find(|(n, _)| *n == name).expect("known kernel file");
    with_model(text)
}
