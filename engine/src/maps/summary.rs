//! A maps folder's `summary.json` (format `tson-maps/1`): what was fitted, how, and what came out
//! — the capture set (a path relative to the maps folder, so that the two can move together), the
//! texel grid, the backend and solver, the layers and their previews, timings, and the counts and
//! medians of the fit. One type with one writer (`MapsFolder::commit`) and one reader
//! (`Summary::read`); `tson fit` and `tson acquire --live` write it, the viewer, `tson render` and
//! `tson report` read it. Its fields are described in docs/capture-format.md.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Maps;
use crate::capture::CaptureSet;
use crate::fit::{FitModel, Solver, Status};
use crate::{Error, Result};

pub const FORMAT: &str = "tson-maps/1";
pub const SUMMARY: &str = "summary.json";

/// A layer's preview image and the scale of its colours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preview {
    pub layer: String,
    /// The PNG, relative to the maps folder.
    pub file: String,
    pub min: f32,
    pub max: f32,
    pub colormap: String,
}

/// Seconds per stage of the fit, and within them (`stages::take`: the fit's upload, kernel,
/// statistics, …).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub load: f64,
    pub fit: f64,
    pub write: f64,
    #[serde(default)]
    pub stages: BTreeMap<String, f64>,
}

/// How fast the fit went, from its timings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Throughput {
    /// Texels fitted per second of the fit stage.
    pub texels_per_s: f64,
    /// Megabytes of raw pixel data decoded per second of the load stage.
    pub decoded_mb_per_s: f64,
    /// Of the whole run (load, fit and write).
    pub texels_per_s_end_to_end: f64,
}

impl Summary {
    /// The timings per stage and the throughput as a table for a person (`tson fit --verbose`).
    pub fn timings_table(&self) -> String {
        let t = &self.timings_s;
        let mut out = format!("{:<44} {:>8}\n", "stage", "seconds");
        for (name, s) in [("load (open, decode, compile)", t.load), ("fit", t.fit), ("write", t.write)] {
            out += &format!("{name:<44} {s:>8.3}\n");
            let prefix = name.split(' ').next().unwrap_or(name);
            for (stage, s) in t.stages.iter().filter(|(k, _)| k.split(':').next() == Some(prefix)) {
                out += &format!("  {:<42} {s:>8.3}\n", stage.split_once(": ").map_or(stage.as_str(), |(_, v)| v));
            }
        }
        let p = &self.throughput;
        out += &format!(
            "{:.0} texels/s fitted, {:.0} texels/s end to end, {:.0} MB/s of raw pixels decoded; peak memory {:.2} GB\n",
            p.texels_per_s,
            p.texels_per_s_end_to_end,
            p.decoded_mb_per_s,
            self.peak_memory_bytes as f64 / 1e9
        );
        out
    }
}

/// Counts and medians of a fit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapStats {
    pub texels: usize,
    /// Texels per status name (`fit::Status::name`).
    pub status: BTreeMap<String, usize>,
    /// Texels per model name (`fit::FitModel::name`).
    pub model: BTreeMap<String, usize>,
    pub median_sigma: f64,
    pub median_k: f64,
    pub median_albedo: f64,
    pub median_rms: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    pub format: String,
    /// The capture set the maps were fitted to, relative to the maps folder (absolute where no
    /// relative path leads there).
    pub captures: PathBuf,
    /// The sample's name, from the capture set.
    pub sample: String,
    pub width: usize,
    pub height: usize,
    /// 1 (luminance) or 3 (`--rgb`).
    pub channels: usize,
    pub n_captures: usize,
    /// Bands of texel rows the set was fitted in.
    pub bands: usize,
    pub near_field: bool,
    pub unrectified_images: usize,
    /// The backend, as `OpenBackend::describe` names it.
    pub backend: String,
    /// The model asked for (`tson`, `on`, `lambert` or `auto`).
    pub model: String,
    pub solver: Solver,
    pub layers: Vec<String>,
    pub timings_s: Timings,
    #[serde(default)]
    pub throughput: Throughput,
    /// The fitting process's peak resident memory, bytes (0: not recorded).
    #[serde(default)]
    pub peak_memory_bytes: u64,
    pub previews: Vec<Preview>,
    pub stats: MapStats,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return 0.0;
    }
    let middle = v.len() / 2;
    *v.select_nth_unstable_by(middle, f64::total_cmp).1
}

impl MapStats {
    /// Counts per status and model, and the medians, read off finished maps.
    pub fn of(maps: &Maps) -> MapStats {
        let layer = |name: &str| maps.get(name).unwrap_or(&[]);
        let mut stats = MapStats { texels: maps.width * maps.height, ..Default::default() };
        // Counted by code, named once per code.
        let counts = |name: &str| {
            let mut by_code = std::collections::BTreeMap::<u32, usize>::new();
            for &code in layer(name) {
                *by_code.entry(code as u32).or_default() += 1;
            }
            by_code
        };
        for (code, count) in counts("status") {
            let name = Status::from_code(code).map_or("unknown", Status::name);
            *stats.status.entry(name.to_string()).or_default() += count;
        }
        for (code, count) in counts("model") {
            *stats.model.entry(FitModel::from_code(code).name().to_string()).or_default() += count;
        }
        let values = |name: &str| layer(name).iter().map(|&v| v as f64).collect::<Vec<_>>();
        stats.median_sigma = median(values("sigma"));
        stats.median_k = median(values("k"));
        stats.median_albedo = if maps.get("albedo").is_some() {
            median(values("albedo"))
        } else {
            let (r, g, b) = (layer("albedo.R"), layer("albedo.G"), layer("albedo.B"));
            median((0..r.len()).map(|i| 0.2126 * r[i] as f64 + 0.7152 * g[i] as f64 + 0.0722 * b[i] as f64).collect())
        };
        stats.median_rms = median(values("rms"));
        stats
    }
}

/// What a missing capture set means to the one who reads the summary.
#[derive(Debug)]
pub enum CapturesFound {
    Found(Box<CaptureSet>),
    /// The folder the summary names is not a capture set (moved, or deleted): the message says
    /// where it was looked for.
    Missing(String),
}

impl Summary {
    /// The summary of `maps` fitted to `set` (loaded in `bands` bands of texel rows), the capture
    /// set named by its absolute path until the summary is written (`MapsFolder::commit` makes it
    /// relative), with `timings_s` and `previews` left for the caller to fill.
    pub fn for_fit(
        set: &CaptureSet,
        bands: usize,
        maps: &Maps,
        backend: String,
        model: &str,
        solver: Solver,
    ) -> Result<Summary> {
        Ok(Summary {
            format: FORMAT.to_string(),
            captures: std::fs::canonicalize(&set.dir).map_err(|e| Error::io(&set.dir, e))?,
            sample: set.manifest.sample.name.clone(),
            width: maps.width,
            height: maps.height,
            channels: if maps.get("albedo.R").is_some() { 3 } else { 1 },
            n_captures: set.manifest.images.len(),
            bands,
            near_field: !set.near_field().is_far(),
            unrectified_images: set.manifest.images.iter().filter(|im| im.rectified == Some(false)).count(),
            backend,
            model: model.to_string(),
            solver,
            layers: maps.layers.iter().map(|(n, _)| n.clone()).collect(),
            timings_s: Timings::default(),
            throughput: Throughput::default(),
            peak_memory_bytes: 0,
            previews: Vec::new(),
            stats: MapStats::of(maps),
        })
    }

    /// Reads and checks `MAPS/summary.json`.
    pub fn read(maps_dir: &Path) -> Result<Summary> {
        let path = maps_dir.join(SUMMARY);
        let at = |what: String| Error::invalid(path.display().to_string(), what);
        let text = std::fs::read_to_string(&path).map_err(|e| at(format!("cannot read it: {e}")))?;
        let summary: Summary = serde_json::from_str(&text).map_err(|e| at(format!("not a maps summary: {e}")))?;
        if summary.format != FORMAT {
            return Err(at(format!("field `format` is `{}`; expected `{FORMAT}`", summary.format)));
        }
        Ok(summary)
    }

    /// The capture set's folder, as seen from the current directory.
    pub fn captures_dir(&self, maps_dir: &Path) -> PathBuf {
        maps_dir.join(&self.captures)
    }

    /// The capture set the maps were fitted to, opened, or why it cannot be.
    pub fn open_captures(&self, maps_dir: &Path) -> Result<CapturesFound> {
        let dir = self.captures_dir(maps_dir);
        if !dir.join(crate::capture::MANIFEST).is_file() {
            return Ok(CapturesFound::Missing(format!(
                "the capture set {} names ({}) is not there (moved or deleted?)",
                maps_dir.join(SUMMARY).display(),
                dir.display()
            )));
        }
        Ok(CapturesFound::Found(Box::new(CaptureSet::open(&dir)?)))
    }
}

/// `target` as a path relative to the folder `from` (which need not exist yet; its parent must),
/// or `target` made absolute where they share no root.
pub fn relative_path(from: &Path, target: &Path) -> Result<PathBuf> {
    let canonical = |p: &Path| std::fs::canonicalize(p).map_err(|e| Error::io(p, e));
    let target = canonical(target)?;
    let from = match (from.parent().filter(|p| !p.as_os_str().is_empty()), from.file_name()) {
        (Some(parent), Some(name)) => canonical(parent)?.join(name),
        (None, Some(name)) => canonical(Path::new("."))?.join(name),
        _ => canonical(from)?,
    };
    let (a, b): (Vec<Component>, Vec<Component>) = (from.components().collect(), target.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return Ok(target);
    }
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c.as_os_str());
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_relative_to_the_maps_folder() {
        let root = tempfile::tempdir().unwrap();
        let captures = root.path().join("lab/brick");
        std::fs::create_dir_all(&captures).unwrap();
        std::fs::create_dir_all(root.path().join("out")).unwrap();
        assert_eq!(relative_path(&root.path().join("out/maps"), &captures).unwrap(), Path::new("../../lab/brick"));
        assert_eq!(relative_path(&captures.join("live-maps"), &captures).unwrap(), Path::new(".."));
        assert_eq!(relative_path(&root.path().join("lab/maps"), &captures).unwrap(), Path::new("../brick"));
    }

    #[test]
    fn a_summary_round_trips_and_finds_its_captures_after_a_move() {
        let root = tempfile::tempdir().unwrap();
        let maps_dir = root.path().join("a/maps");
        std::fs::create_dir_all(&maps_dir).unwrap();
        let mut stats = MapStats { texels: 4, median_sigma: 0.3, ..Default::default() };
        stats.status.insert("converged".into(), 4);
        let summary = Summary {
            format: FORMAT.into(),
            captures: PathBuf::from("../set"),
            sample: "brick".into(),
            width: 2,
            height: 2,
            channels: 3,
            n_captures: 69,
            bands: 1,
            near_field: false,
            unrectified_images: 0,
            backend: "cpu (f64, 2 threads)".into(),
            model: "tson".into(),
            solver: Solver::Plain,
            layers: vec!["sigma".into()],
            timings_s: Timings {
                load: 1.0,
                fit: 2.0,
                write: 0.5,
                stages: BTreeMap::from([("fit: kernel".into(), 1.5)]),
            },
            throughput: Throughput { texels_per_s: 2.0, decoded_mb_per_s: 400.0, texels_per_s_end_to_end: 1.0 },
            peak_memory_bytes: 1 << 30,
            previews: vec![Preview {
                layer: "sigma".into(),
                file: "preview_sigma.png".into(),
                min: 0.1,
                max: 0.5,
                colormap: "viridis".into(),
            }],
            stats,
        };
        std::fs::write(maps_dir.join(SUMMARY), serde_json::to_string(&summary).unwrap()).unwrap();
        let read = Summary::read(&maps_dir).unwrap();
        assert_eq!(read, summary);
        // No capture set there: said, not silently dropped.
        match read.open_captures(&maps_dir).unwrap() {
            CapturesFound::Missing(why) => assert!(why.contains("set") && why.contains("not there"), "{why}"),
            CapturesFound::Found(_) => panic!("found a capture set that does not exist"),
        }
        // The wrong format is refused by name.
        std::fs::write(
            maps_dir.join(SUMMARY),
            serde_json::to_string(&Summary { format: "tson-maps/9".into(), ..summary }).unwrap(),
        )
        .unwrap();
        assert!(Summary::read(&maps_dir).unwrap_err().to_string().contains("tson-maps/9"));
    }
}
