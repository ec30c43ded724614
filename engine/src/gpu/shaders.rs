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

/// Relighting from maps, after the model (for `render.wgsl` and the viewer's page).
pub const RELIGHT: (&str, &str) = ("relight.wgsl", include_str!("../../../shaders/relight.wgsl"));

/// Compute kernels; each is compiled together with the model.
pub const KERNEL_FILES: [(&str, &str); 3] = [
    ("eval.wgsl", include_str!("../../../shaders/eval.wgsl")),
    ("grid.wgsl", include_str!("../../../shaders/grid.wgsl")),
    ("render.wgsl", include_str!("../../../shaders/render.wgsl")),
];

/// Every file of `shaders/` by name, as the viewer serves them under /shaders/NAME.wgsl.
pub fn all_files() -> Vec<(&'static str, &'static str)> {
    let mut files: Vec<(&str, &str)> = MODEL_FILES.to_vec();
    files.push(RELIGHT);
    files.extend_from_slice(&KERNEL_FILES);
    files.push(("fit_common.wgsl", FIT_COMMON));
    files.push(("fit.wgsl", FIT_KERNEL));
    files.push(("fit_rgb.wgsl", FIT_RGB_KERNEL));
    files.push(("ggx_fit.wgsl", GGX_FIT_KERNEL));
    files.push(("eon_fit.wgsl", EON_FIT_KERNEL));
    files
}

/// The fit kernels' shared dispatch parameters and bindings.
pub const FIT_COMMON: &str = include_str!("../../../shaders/fit_common.wgsl");
/// The batched fit kernel's solver; `gpu::fit` generates the passes it calls for each batch.
pub const FIT_KERNEL: &str = include_str!("../../../shaders/fit.wgsl");
/// The batched colour fit kernel's solver (`gpu::fit_rgb` generates its passes).
pub const FIT_RGB_KERNEL: &str = include_str!("../../../shaders/fit_rgb.wgsl");

/// The roughness search of `tson export`'s fitted conversion (`gpu::ggx_fit` generates its scan).
pub const GGX_FIT_KERNEL: &str = include_str!("../../../shaders/ggx_fit.wgsl");

/// The albedo search of `tson export`'s EON diffuse fit (standalone).
pub const EON_FIT_KERNEL: &str = include_str!("../../../shaders/eon_fit.wgsl");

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

/// A kernel file by name, compiled with the model (and, for `render.wgsl`, the relighting).
pub fn kernel(name: &str) -> String {
    let (_, text) = KERNEL_FILES.iter().find(|(n, _)| *n == name).expect("known kernel file");
    if name == "render.wgsl" {
        return with_model(&format!("// ---- {}\n{}{text}", RELIGHT.0, RELIGHT.1));
    }
    with_model(text)
}
