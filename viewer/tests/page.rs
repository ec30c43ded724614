//! The page's render pass compiles with the model it is served (naga, as Chromium's Tint would),
//! the page loads every model file the server has, and names only files the server serves.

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

/// The server serves only what PAGE names, so a module missing there breaks the page in the
/// browser alone: every file that index.html or a module names is in PAGE.
#[test]
fn every_file_the_page_names_is_served() {
    let served = |name: &str| PAGE.iter().any(|(n, _, _)| *n == name);
    let quoted_after = |text: &'static str, prefix: &'static str, quote: char| {
        text.match_indices(prefix).map(move |(at, _)| {
            let rest = &text[at + prefix.len()..];
            &rest[..rest.find(quote).expect("a closing quote")]
        })
    };
    let index = PAGE.iter().find(|(n, _, _)| *n == "index.html").expect("index.html").2;
    let mut named: Vec<(&str, &str)> = quoted_after(index, "src=\"", '"')
        .chain(quoted_after(index, "href=\"", '"'))
        .filter(|name| !name.starts_with("data:"))
        .map(|name| ("index.html", name))
        .collect();
    for (module, text) in page_modules() {
        named.extend(quoted_after(text, "from './", '\'').map(|name| (module, name)));
    }
    assert!(named.iter().any(|&(_, name)| name == "viewer.js"), "index.html does not load viewer.js");
    for (from, name) in named {
        assert!(served(name), "{from} names {name}, which the server does not serve");
    }
}
