//! `tson.plan.next`: the next captures of a capture set from its fit's own uncertainty, as
//! `tson plan next` chooses them (`tson_engine::planning::next`, docs/planning.md).

use std::path::PathBuf;

use pyo3::prelude::*;
use tson_drivers::reach::reachable_by_rig_file;
use tson_engine::capture::CaptureSet;
use tson_engine::plan::Plan;
use tson_engine::planning::{self, candidates, Criterion, NextOptions};

use crate::device;
use crate::errors::{invalid, OrPy};

/// The next `count` captures of the set in `dir` (its fit read from `maps`, else fitted on
/// `backend`), among every pair of `faces` equal-area faces or the captures of the plan file
/// `candidates`, kept to those the rig of the file `rig` reaches: (the choice as JSON, the picks as
/// a plan file's JSON).
#[pyfunction]
#[pyo3(signature = (dir, maps=None, faces=60, candidates=None, count=1, representatives=16, exposure=None,
                    min_exposure=None, criterion="a", backend="gpu", rig=None))]
pub fn plan_next(
    py: Python<'_>,
    dir: PathBuf,
    maps: Option<PathBuf>,
    faces: usize,
    candidates: Option<PathBuf>,
    count: usize,
    representatives: usize,
    exposure: Option<f64>,
    min_exposure: Option<f64>,
    criterion: &str,
    backend: &str,
    rig: Option<PathBuf>,
) -> PyResult<(String, String)> {
    let criterion = match criterion {
        "a" => Criterion::A,
        "d" => Criterion::D,
        other => return Err(invalid("criterion", format!("'a' or 'd', got {other:?}"))),
    };
    let options = NextOptions { count, representatives, exposure, min_exposure, criterion };
    let backend = if maps.is_none() { Some(device::backend(py, backend)?) } else { None };
    py.detach(|| {
        options.check()?;
        let set = CaptureSet::open(&dir)?;
        let mut pool = match &candidates {
            Some(path) => candidates::of_plan(&Plan::read(path)?),
            None => candidates::face_pairs(faces)?,
        };
        if let Some(rig) = &rig {
            pool = reachable_by_rig_file(rig, &pool, set.near_field().is_far())
                .map_err(|e| tson_engine::Error::invalid("rig", e.to_string()))?;
        }
        let fit = match (&maps, backend) {
            (Some(m), _) => planning::read_fit(&set, m)?,
            (None, Some(b)) => planning::fit_set(&set, b)?,
            (None, None) => unreachable!("a backend where there are no maps"),
        };
        let next = planning::next(&set, &fit, &pool, &options)?;
        Ok((serde_json::to_string(&next).expect("the choice serializes"), next.plan().to_json()))
    })
    .or_py()
}
