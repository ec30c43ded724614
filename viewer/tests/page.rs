//! The page's render pass compiles with the model it is served (naga, as Chromium's Tint would),
//! and the page loads every model file the server has.

use tson_engine::gpu::shaders;
use tson_viewer::PAGE;

#[test]
fn the_page_shader_validates_with_the_model() {
    let mut source = String::new();
    for (_, text) in shaders::MODEL_FILES {
        source.push_str(text);
    }
    source.push_str(shaders::RELIGHT.1);
    source.push_str(include_str!("../web/viewer.wgsl"));
    let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{e:?}"));
}

/// The page's ES modules, as the server has them.
fn page_modules() -> impl Iterator<Item = (&'static str, &'static str)> {
    PAGE.iter().filter(|(name, _, _)| name.ends_with(".js")).map(|(name, _, text)| (*name, *text))
}

#[test]
fn the_page_fetches_every_model_file_the_server_has() {
    let js: String = page_modules().map(|(_, text)| text).collect();
    for (name, _) in shaders::MODEL_FILES.iter().chain(std::iter::once(&shaders::RELIGHT)) {
        let stem = name.trim_end_matches(".wgsl");
        assert!(js.contains(&format!("'{stem}'")), "the page's modules do not load {name}");
    }
}
