//! A maps folder as a Mitsuba 3 scene for the TSON BSDF (`tson.mitsuba3`, plugin `tson`):
//! `sigma.exr`, `specular.exr`, `albedo.exr` and `scene.xml` (docs/export.md#mitsuba-3).
//!
//! The scene: the sample as a `rectangle` of its size in mm at z = 0 (normal +z, image right +x,
//! image up +y, as docs/capture-format.md), a `directional` emitter of unit irradiance toward
//! −light, and an `orthographic` sensor looking along −view whose camera-to-world map is sheared so
//! that pixel (x, y) sees texel (x, y): the film is the maps' grid, and each pixel's radiance is the
//! texel's L for unit head-on irradiance, as `tson render` writes it. The integrator is `direct`
//! with one emitter sample and no BSDF sample: the directional light is sampled deterministically.

use std::fmt::Write as _;
use std::path::Path;

use super::textures::{write_exr, MaterialWeights};
use super::ExportView;
use crate::maps::Maps;
use crate::relight;
use crate::Result;

pub const SCENE_FILE: &str = "scene.xml";
pub const SIGMA_FILE: &str = "sigma.exr";
pub const SPECULAR_FILE: &str = "specular.exr";
pub const ALBEDO_FILE: &str = "albedo.exr";

/// The scene's geometry: the sample's size and grid, and the light and view.
#[derive(Clone, Copy, Debug)]
pub struct MitsubaScene {
    pub size_mm: (f64, f64),
    pub grid: (usize, usize),
    pub view: ExportView,
}

impl MitsubaScene {
    /// The sensor's camera-to-world matrix, row-major. Mitsuba's orthographic camera puts film
    /// position (s, t) ∈ [0, 1]² at camera (1 − 2s, (1 − 2t)/aspect, near) and shoots along camera
    /// +z; columns 0 and 1 map those onto the sample's plane at texel_position's (x, y) (relight.wgsl),
    /// column 2 is −view, and the origin lies `distance` mm back along view.
    pub fn camera_to_world(&self) -> [[f64; 4]; 4] {
        let (w, h) = self.size_mm;
        let aspect = self.grid.0 as f64 / self.grid.1 as f64;
        let v = self.view.view;
        let distance = 2.0 * w.hypot(h);
        [
            [-0.5 * w, 0.0, -v.x, distance * v.x],
            [0.0, 0.5 * aspect * h, -v.y, distance * v.y],
            [0.0, 0.0, -v.z, distance * v.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    pub fn to_xml(&self) -> String {
        let m = self.camera_to_world();
        let matrix = m.iter().flatten().map(|x| format!("{x}")).collect::<Vec<_>>().join(" ");
        let l = self.view.light;
        let (w, h) = self.size_mm;
        let texture = |name: &str, file: &str| {
            // The rectangle's v runs up the sample and a bitmap's rows down it: to_uv flips v.
            format!(
                "            <texture type=\"bitmap\" name=\"{name}\">\n                <string name=\"filename\" value=\"{file}\"/>\n                <boolean name=\"raw\" value=\"true\"/>\n                <string name=\"filter_type\" value=\"nearest\"/>\n                <transform name=\"to_uv\">\n                    <scale x=\"1\" y=\"-1\"/>\n                    <translate x=\"0\" y=\"1\"/>\n                </transform>\n            </texture>\n"
            )
        };
        let mut s = String::new();
        let _ = write!(
            s,
            "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n\
             <!-- Written by tson export: the TSON BSDF (plugin `tson`, registered by the Python package's\n     \
             tson.mitsuba3.register()) on the sample's plane, lit by a distant light, seen one texel per pixel. -->\n\
             <scene version=\"3.0.0\">\n\
             \x20   <integrator type=\"direct\">\n\
             \x20       <integer name=\"emitter_samples\" value=\"1\"/>\n\
             \x20       <integer name=\"bsdf_samples\" value=\"0\"/>\n\
             \x20   </integrator>\n\
             \x20   <sensor type=\"orthographic\">\n\
             \x20       <transform name=\"to_world\">\n\
             \x20           <matrix value=\"{matrix}\"/>\n\
             \x20       </transform>\n\
             \x20       <sampler type=\"independent\">\n\
             \x20           <integer name=\"sample_count\" value=\"1\"/>\n\
             \x20       </sampler>\n\
             \x20       <film type=\"hdrfilm\">\n\
             \x20           <integer name=\"width\" value=\"{gw}\"/>\n\
             \x20           <integer name=\"height\" value=\"{gh}\"/>\n\
             \x20           <string name=\"pixel_format\" value=\"rgb\"/>\n\
             \x20           <rfilter type=\"box\"/>\n\
             \x20       </film>\n\
             \x20   </sensor>\n\
             \x20   <emitter type=\"directional\">\n\
             \x20       <vector name=\"direction\" value=\"{lx}, {ly}, {lz}\"/>\n\
             \x20       <rgb name=\"irradiance\" value=\"1, 1, 1\"/>\n\
             \x20   </emitter>\n\
             \x20   <shape type=\"rectangle\">\n\
             \x20       <transform name=\"to_world\">\n\
             \x20           <scale x=\"{hw}\" y=\"{hh}\" z=\"1\"/>\n\
             \x20       </transform>\n\
             \x20       <bsdf type=\"tson\">\n",
            gw = self.grid.0,
            gh = self.grid.1,
            lx = -l.x,
            ly = -l.y,
            lz = -l.z,
            hw = 0.5 * w,
            hh = 0.5 * h,
        );
        s += &texture("sigma", SIGMA_FILE);
        s += &texture("specular", SPECULAR_FILE);
        s += &texture("albedo", ALBEDO_FILE);
        s += "        </bsdf>\n    </shape>\n</scene>\n";
        s
    }
}

/// Writes the textures and the scene into `dir`; returns the files written and, where the sample's
/// size could not be read from its capture set, a warning saying why.
pub fn write(
    dir: &Path,
    maps_dir: &Path,
    maps: &Maps,
    weights: &MaterialWeights,
    view: &ExportView,
) -> Result<(Vec<String>, Option<String>)> {
    let (w, h) = (weights.width, weights.height);
    write_exr(&dir.join(SIGMA_FILE), w, h, vec![("Y", weights.sigma.clone())])?;
    write_exr(&dir.join(SPECULAR_FILE), w, h, vec![("Y", weights.specular.clone())])?;
    let channel = |c: usize| weights.albedo.iter().map(|a| a[c]).collect::<Vec<f32>>();
    write_exr(&dir.join(ALBEDO_FILE), w, h, vec![("R", channel(0)), ("G", channel(1)), ("B", channel(2))])?;
    let (size_mm, warning) = relight::sample_size_mm(maps_dir, maps);
    let scene = MitsubaScene { size_mm, grid: (w, h), view: *view };
    crate::files::write_atomic(&dir.join(SCENE_FILE), scene.to_xml())?;
    Ok(([SCENE_FILE, SIGMA_FILE, SPECULAR_FILE, ALBEDO_FILE].map(String::from).to_vec(), warning))
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::geometry::direction;

    /// Mitsuba's orthographic camera shoots from camera (1 − 2s, (1 − 2t)/aspect, near) along
    /// camera +z for film position (s, t): through the scene's matrix, pixel (x, y)'s centre must
    /// land on texel (x, y)'s centre as relight.wgsl's texel_position places it, for any view.
    #[test]
    fn each_pixel_sees_its_texel() {
        let (w, h, grid) = (50.0, 30.0, (10usize, 6usize));
        for (t, p) in [(0.0, 0.0), (49.9, -85.3), (80.9, 144.0), (17.5, 180.0)] {
            let view = direction(f64::to_radians(t), f64::to_radians(p));
            let scene = MitsubaScene { size_mm: (w, h), grid, view: ExportView { light: DVec3::Z, view } };
            let m = scene.camera_to_world();
            let apply = |c: [f64; 4]| DVec3::from_array(std::array::from_fn(|r| (0..4).map(|k| m[r][k] * c[k]).sum()));
            let aspect = grid.0 as f64 / grid.1 as f64;
            let direction_world = apply([0.0, 0.0, 1.0, 0.0]).normalize();
            assert!((direction_world + view).length() < 1e-12, "the camera looks along −view");
            for y in 0..grid.1 {
                for x in 0..grid.0 {
                    let (s, tt) = ((x as f64 + 0.5) / grid.0 as f64, (y as f64 + 0.5) / grid.1 as f64);
                    let origin = apply([1.0 - 2.0 * s, (1.0 - 2.0 * tt) / aspect, 0.01, 1.0]);
                    let hit = origin + direction_world * (-origin.z / direction_world.z);
                    let texel = DVec3::new((s - 0.5) * w, (0.5 - tt) * h, 0.0);
                    assert!((hit - texel).length() < 1e-9, "view ({t}, {p}), pixel ({x}, {y}): {hit} vs {texel}");
                    assert!(origin.z > 0.0, "the camera is above the sample");
                }
            }
        }
    }
}
