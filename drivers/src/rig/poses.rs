//! A table of stage poses, for `tson captures init --rig rig.toml --poses POSES.csv`: each
//! photograph's axis readings (degrees, as the controllers report them: offsets included), turned
//! into its light and view directions through the rig's kinematics — `RigConfig::forward`, the map
//! whose inverse `tson acquire` moves the axes by. CSV with a header: `file`, one column per axis
//! of the rig (the names of its `[axes.NAME]`), and optionally `exposure`.

use std::collections::BTreeMap;
use std::path::Path;

use tson_engine::capture::init::CaptureRow;
use tson_engine::table::CsvTable;
use tson_engine::{Error, Result};

use super::config::RigConfig;
use super::geometry::to_angles;

/// The rows of a poses table, with their directions.
pub fn capture_rows(rig: &RigConfig, poses: &Path) -> Result<Vec<CaptureRow>> {
    let axes: Vec<&str> = rig.axes.keys().map(String::as_str).collect();
    let header = format!("file,{}[,exposure]", axes.join(","));
    let table = CsvTable::read(poses, &header)?;
    let file = table.require("file")?;
    let columns: Vec<usize> = axes.iter().map(|a| table.require(a)).collect::<Result<_>>()?;
    let exposure = table.column("exposure");
    table
        .records
        .iter()
        .map(|r| {
            let mut readings = BTreeMap::new();
            for (axis, &c) in axes.iter().zip(&columns) {
                readings.insert(axis.to_string(), table.number(r, c, axis)?);
            }
            let (l, v) = rig.forward(&readings);
            let (light, view) = (to_angles(l), to_angles(v));
            for (what, a) in [("light", light), ("view", view)] {
                if !(a.theta <= 90.0 + 1e-9) {
                    return Err(Error::invalid(
                        table.at(r, "file"),
                        format!("these readings put the {what} at θ = {:.2}°, below the sample's plane", a.theta),
                    ));
                }
            }
            let clamp = |mut a: tson_engine::geometry::Angles| {
                a.theta = a.theta.min(90.0);
                a
            };
            Ok(CaptureRow {
                file: r.get(file).unwrap_or("").to_string(),
                light: clamp(light),
                view: clamp(view),
                exposure: exposure.map(|c| table.number(r, c, "exposure")).transpose()?,
                at: table.at(r, "file"),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tson_engine::geometry::Angles;

    const FOUR_AXIS: &str = r#"
[kinematics]
mode = "four-axis"
[devices.stage]
kind = "smc100"
port = "unused"
[axes.sample_azimuth]
device = "stage"
address = 1
min = -180.0
max = 180.0
[axes.sample_tilt]
device = "stage"
address = 2
min = -90.0
max = 90.0
[axes.light_arm]
device = "stage"
address = 3
min = -170.0
max = 170.0
offset = 2.5
[axes.detector_arm]
device = "stage"
address = 4
min = -170.0
max = 170.0
"#;

    #[test]
    fn the_readings_acquire_moves_to_give_back_its_directions() {
        let dir = tempfile::tempdir().unwrap();
        let rig = RigConfig::parse(FOUR_AXIS, &dir.path().join("rig.toml")).unwrap();
        let pairs = [((17.5, 180.0), (37.4, 36.0)), ((62.8, 180.0), (49.9, -85.3)), ((37.4, 180.0), (0.0, 0.0))];
        let axes: Vec<&String> = rig.axes.keys().collect();
        let mut csv = format!("file,{},exposure\n", axes.iter().map(|a| a.as_str()).collect::<Vec<_>>().join(","));
        for (j, (l, v)) in pairs.iter().enumerate() {
            let dir = |(t, p): (f64, f64)| Angles { theta: t, phi: p }.direction();
            let targets = rig.targets(dir(*l), dir(*v)).unwrap();
            let readings: Vec<String> = axes.iter().map(|a| format!("{}", targets[*a])).collect();
            csv += &format!("{j}.dng,{},0.5\n", readings.join(","));
        }
        let poses = dir.path().join("poses.csv");
        std::fs::write(&poses, csv).unwrap();
        let rows = capture_rows(&rig, &poses).unwrap();
        assert_eq!(rows.len(), 3);
        for (row, (l, v)) in rows.iter().zip(pairs) {
            for (got, want) in [(row.light, l), (row.view, v)] {
                let want = Angles { theta: want.0, phi: want.1 };
                assert!(got.direction().dot(want.direction()) > 1.0 - 1e-12, "{got:?} for {want:?}");
            }
            assert_eq!(row.exposure, Some(0.5));
        }
        // A missing axis column is named.
        std::fs::write(&poses, "file,sample_azimuth\n0.dng,1\n").unwrap();
        let e = capture_rows(&rig, &poses).unwrap_err().to_string();
        assert!(e.contains("poses.csv") && e.contains("missing column `detector_arm`"), "{e}");
    }
}
