//! The viewer's server: an HTTP server (axum on tokio) for the WebGPU page of `web/` that relights
//! a fitted sample in the browser with the engine's own WGSL. It serves the page, the maps (raw
//! little-endian float32), the captures, and every file of `shaders/` under /shaders/NAME.wgsl byte
//! for byte. Only what it names is served: there is no path to the file system, so `..`, absolute
//! and encoded paths find nothing (404). Who may ask is checked first ([`access`]): on loopback, a
//! request whose one Host header is a loopback name or address (which defeats DNS rebinding);
//! elsewhere, one whose path begins with the server's random token. No connection is held open for
//! nothing ([`conn`]). The maps are re-read when maps.exr changes (a live acquisition refits them),
//! and the page polls `/api/info` for the version.

pub mod access;
pub mod conn;

pub use access::{is_loopback_host, Access};

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use serde_json::json;
use tson_engine::capture::CaptureSet;
use tson_engine::gpu::shaders;
use tson_engine::maps::layers::{self, LayerCode};
use tson_engine::maps::summary::Summary;
use tson_engine::maps::Maps;
use tson_engine::observations::Pixels;
use tson_engine::relight;

/// The page's own files, compiled in, as (name, content type, text): viewer.js is the entry module
/// and imports the others by name.
pub const PAGE: [(&str, &str, &str); 14] = [
    ("index.html", "text/html; charset=utf-8", include_str!("../web/index.html")),
    ("viewer.js", "text/javascript; charset=utf-8", include_str!("../web/viewer.js")),
    ("state.js", "text/javascript; charset=utf-8", include_str!("../web/state.js")),
    ("gpu.js", "text/javascript; charset=utf-8", include_str!("../web/gpu.js")),
    ("disks.js", "text/javascript; charset=utf-8", include_str!("../web/disks.js")),
    ("plots.js", "text/javascript; charset=utf-8", include_str!("../web/plots.js")),
    ("legend.js", "text/javascript; charset=utf-8", include_str!("../web/legend.js")),
    ("hemisphere.js", "text/javascript; charset=utf-8", include_str!("../web/hemisphere.js")),
    ("api.js", "text/javascript; charset=utf-8", include_str!("../web/api.js")),
    ("dom.js", "text/javascript; charset=utf-8", include_str!("../web/dom.js")),
    ("axes.js", "text/javascript; charset=utf-8", include_str!("../web/axes.js")),
    ("save.js", "text/javascript; charset=utf-8", include_str!("../web/save.js")),
    ("viewer.wgsl", "text/wgsl; charset=utf-8", include_str!("../web/viewer.wgsl")),
    ("style.css", "text/css; charset=utf-8", include_str!("../web/style.css")),
];

/// How long a connection may go without completing a request head, from its start or from its
/// last response, and how long a response may wait for the client to read it ([`conn`]).
pub const TIMEOUT: Duration = Duration::from_secs(10);

pub struct Config {
    pub maps: PathBuf,
    pub captures: Option<PathBuf>,
    pub bind: IpAddr,
    pub port: u16,
    /// [`TIMEOUT`] but in tests.
    pub timeout: Duration,
}

/// Where the server listens and how it is reached.
#[derive(Clone, Debug)]
pub struct Serving {
    pub addr: SocketAddr,
    pub access: Access,
}

impl Serving {
    /// The page's URL at `host` (an address of this machine), with the token where there is one.
    pub fn url(&self, host: IpAddr) -> String {
        let at = SocketAddr::new(host, self.addr.port());
        match self.access.token() {
            None => format!("http://{at}/"),
            Some(token) => format!("http://{at}/{token}/"),
        }
    }
}

struct Loaded {
    version: u128,
    maps: Maps,
    texels: Vec<[f32; 4]>,
    size_mm: (f64, f64),
    /// The sample's name from the maps' summary.json (empty without one).
    sample: String,
}

struct AppState {
    maps_dir: PathBuf,
    loaded: RwLock<Loaded>,
    captures: Option<(CaptureSet, Pixels)>,
}

fn maps_version(dir: &std::path::Path) -> u128 {
    std::fs::metadata(dir.join("maps.exr"))
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos())
}

fn load(dir: &std::path::Path) -> Result<Loaded, String> {
    let version = maps_version(dir);
    let maps = Maps::read_exr(&dir.join("maps.exr")).map_err(|e| e.to_string())?;
    let texels = relight::texels(&maps).map_err(|e| format!("{}: {e}", dir.join("maps.exr").display()))?;
    // A missing capture set is reported by `tson view` when it starts.
    let (size_mm, _) = relight::sample_size_mm(dir, &maps);
    let sample = Summary::read(dir).map(|s| s.sample).unwrap_or_default();
    Ok(Loaded { version, maps, texels, size_mm, sample })
}

impl AppState {
    /// The maps, re-read first if maps.exr changed since.
    fn current(&self) -> std::sync::RwLockReadGuard<'_, Loaded> {
        let on_disk = maps_version(&self.maps_dir);
        if on_disk != self.loaded.read().expect("maps").version {
            if let Ok(fresh) = load(&self.maps_dir) {
                *self.loaded.write().expect("maps") = fresh;
            }
        }
        self.loaded.read().expect("maps")
    }
}

fn bytes(content_type: &'static str, body: Vec<u8>) -> Response {
    ([(header::CONTENT_TYPE, content_type), (header::CACHE_CONTROL, "no-store")], body).into_response()
}

fn not_found() -> Response {
    (StatusCode::NOT_FOUND, "not found\n").into_response()
}

async fn page_file(Path(name): Path<String>) -> Response {
    PAGE.iter().find(|(n, _, _)| *n == name).map_or_else(not_found, |(_, t, body)| bytes(t, body.as_bytes().to_vec()))
}

async fn index() -> Response {
    page_file(Path("index.html".to_string())).await
}

async fn shader(Path(name): Path<String>) -> Response {
    shaders::all_files()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map_or_else(not_found, |(_, text)| bytes("text/wgsl; charset=utf-8", text.as_bytes().to_vec()))
}

/// Viridis at 256 steps (the previews' colour map), for the page's layers and legends.
fn colormap() -> Vec<[f32; 3]> {
    (0..256)
        .map(|i| {
            let c = colorous::VIRIDIS.eval_rational(i, 256);
            [c.r as f32 / 255.0, c.g as f32 / 255.0, c.b as f32 / 255.0]
        })
        .collect()
}

/// A layer as the page's legends describe it (`maps::layers`): its meaning, unit and kind, the
/// range of its defined values (`min`, `max`: null where none is defined) and how many texels are
/// undefined; for a coded layer its codes with their names and colours and how many texels have
/// each.
fn layer_json(name: &str, values: &[f32]) -> serde_json::Value {
    let info = layers::describe(name);
    let range = info.range(values);
    let codes: Vec<serde_json::Value> = info
        .codes()
        .unwrap_or_default()
        .iter()
        .map(|&LayerCode { code, name }| {
            let texels = range.counts.iter().find(|(c, _)| *c == code).map_or(0, |(_, n)| *n);
            json!({"code": code, "name": name, "colour": layers::code_colour(code), "texels": texels})
        })
        .collect();
    let mut out = json!({
        "name": name, "title": info.title(), "unit": info.unit, "min": range.min, "max": range.max,
        "undefined": range.undefined, "texels": values.len(),
    });
    let extra = serde_json::to_value(&info.values).expect("layer values serialize");
    if let (Some(o), serde_json::Value::Object(e)) = (out.as_object_mut(), extra) {
        o.extend(e);
        if info.codes().is_some() {
            o.insert("codes".into(), json!(codes));
        }
    }
    out
}

async fn info(State(app): State<Arc<AppState>>) -> Response {
    let l = app.current();
    let layers: Vec<serde_json::Value> = l.maps.layers.iter().map(|(name, v)| layer_json(name, v)).collect();
    let captures: Vec<serde_json::Value> = app
        .captures
        .as_ref()
        .map(|(set, _)| {
            set.manifest
                .images
                .iter()
                .enumerate()
                .map(|(i, im)| json!({"index": i, "file": im.file, "light": im.light, "view": im.view}))
                .collect()
        })
        .unwrap_or_default();
    let sample = app.captures.as_ref().map(|(set, _)| &set.manifest.sample);
    let body = json!({
        "sample": l.sample, "width": l.maps.width, "height": l.maps.height, "version": l.version.to_string(),
        "size_mm": [l.size_mm.0, l.size_mm.1], "layers": layers, "captures": captures, "colormap": colormap(),
        "light_distance_mm": sample.and_then(|s| s.light_distance_mm), "camera_distance_mm": sample.and_then(|s| s.camera_distance_mm),
    });
    ([(header::CACHE_CONTROL, "no-store")], axum::Json(body)).into_response()
}

async fn texels(State(app): State<Arc<AppState>>) -> Response {
    bytes("application/octet-stream", bytemuck::cast_slice(&app.current().texels).to_vec())
}

async fn layer(State(app): State<Arc<AppState>>, Path(name): Path<String>) -> Response {
    let l = app.current();
    l.maps.get(&name).map_or_else(not_found, |v| bytes("application/octet-stream", bytemuck::cast_slice(v).to_vec()))
}

/// Capture j as [R, G, B, valid] per texel, linear radiance (exposure divided out).
async fn capture(State(app): State<Arc<AppState>>, Path(index): Path<usize>) -> Response {
    let Some((_, px)) = &app.captures else { return not_found() };
    if index >= px.captures {
        return not_found();
    }
    let (n, m) = (px.texels(), px.captures);
    let mut out = Vec::with_capacity(4 * n);
    for i in 0..n {
        let at = |c: usize| (c.min(px.channels - 1) * m + index) * n + i;
        let valid = (0..px.channels).all(|c| px.values[at(c)].is_finite());
        let value = |c: usize| if valid { px.values[at(c)] } else { 0.0 };
        out.extend_from_slice(&[value(0), value(1), value(2), if valid { 1.0 } else { 0.0 }]);
    }
    bytes("application/octet-stream", bytemuck::cast_slice(&out).to_vec())
}

/// One texel: its fitted values and every capture's luminance there.
async fn texel(State(app): State<Arc<AppState>>, Path((x, y)): Path<(usize, usize)>) -> Response {
    let l = app.current();
    if x >= l.maps.width || y >= l.maps.height {
        return not_found();
    }
    let i = y * l.maps.width + x;
    let fitted: serde_json::Map<String, serde_json::Value> =
        l.maps.layers.iter().map(|(n, v)| (n.clone(), json!(v[i]))).collect();
    let samples: Vec<serde_json::Value> = match &app.captures {
        Some((set, px)) if px.texels() == l.maps.width * l.maps.height => {
            let lum = px.luminance();
            let n = px.texels();
            set.manifest.images.iter().enumerate().map(|(j, im)| {
                let v = lum[j * n + i];
                json!({"light": im.light, "view": im.view, "value": if v.is_finite() { v } else { 0.0 }, "valid": v.is_finite()})
            }).collect()
        }
        _ => Vec::new(),
    };
    axum::Json(json!({"x": x, "y": y, "fitted": fitted, "captures": samples})).into_response()
}

/// The router, admitting requests as `access` says (also for tests, which drive it without a
/// socket).
pub fn router(config: &Config, access: &Access) -> Result<Router, String> {
    let loaded = load(&config.maps)?;
    let captures = match &config.captures {
        Some(dir) => {
            let set = CaptureSet::open(dir).map_err(|e| e.to_string())?;
            let px = Pixels::load(&set).map_err(|e| e.to_string())?;
            if (px.width, px.height) != (loaded.maps.width, loaded.maps.height) {
                return Err(format!(
                    "{}: {}×{} texels; the maps are {}×{}",
                    dir.display(),
                    px.width,
                    px.height,
                    loaded.maps.width,
                    loaded.maps.height
                ));
            }
            Some((set, px))
        }
        None => None,
    };
    let state = Arc::new(AppState { maps_dir: config.maps.clone(), loaded: RwLock::new(loaded), captures });
    let routes = Router::new()
        .route("/", get(index))
        .route("/{name}", get(page_file))
        .route("/shaders/{name}", get(shader))
        .route("/api/info", get(info))
        .route("/api/texels", get(texels))
        .route("/api/layer/{name}", get(layer))
        .route("/api/capture/{index}", get(capture))
        .route("/api/texel/{x}/{y}", get(texel))
        .fallback(|| async { not_found() })
        .with_state(state);
    // The checks wrap the routes as a fallback, so that they run before routing (the token is
    // stripped from the path first); then the connection's request tracking around everything.
    Ok(Router::new()
        .fallback_service(routes)
        .layer(middleware::from_fn_with_state(Arc::new(access.clone()), access::check))
        .layer(middleware::from_fn(conn::track)))
}

/// Serves until `shutdown` resolves; `ready` learns the bound address and the access first: on a
/// loopback address, by Host; on any other, by a fresh token.
pub async fn serve(
    config: Config,
    ready: impl FnOnce(&Serving),
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<(), String> {
    let access = Access::for_bind(config.bind)?;
    let app = router(&config, &access)?;
    let listener = tokio::net::TcpListener::bind((config.bind, config.port))
        .await
        .map_err(|e| format!("cannot listen on {}: {e}", SocketAddr::new(config.bind, config.port)))?;
    ready(&Serving { addr: listener.local_addr().map_err(|e| e.to_string())?, access });
    let listener = conn::TimedListener { listener, timeout: config.timeout };
    axum::serve(listener, app.into_make_service_with_connect_info::<conn::Connection>())
        .with_graceful_shutdown(shutdown)
        .await
        .map_err(|e| e.to_string())
}
