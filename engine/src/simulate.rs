//! Simulated capture sets with known truth: procedural samples whose σ, k and albedo vary per
//! texel around the paper's Fig. 3 values (docs/reference-values.md#fig-3-reference-values), rendered with the TSON model at each
//! capture's directions (each texel's own for a near-field set), exposed so that the specular
//! peak saturates, with photon and read noise; optionally as raw oblique views of a distant camera
//! (`"rectified": false` with the sample's corners), which `tson fit` rectifies; through a camera
//! (`camera`) that may write TIFF or DNG, exposure brackets, a black level and vignetting with its
//! flat field.

use std::path::Path;

use rand::{Rng, SeedableRng};

use crate::capture::near_field::NearField;
use crate::capture::rectify::{distant_corners, distant_projection, projected_extent, Homography, FILL};
use crate::capture::{Angles, BracketFrame, Camera, ChannelLevels, Encoding, ImageEntry, Manifest, Sample};
use crate::files::{OutputFolder, StagedDir};
use crate::maps::Maps;
use crate::model::ObservationGeometry;
use crate::{Error, Result};

pub mod camera;

pub use self::camera::{CameraModel, FileFormat};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    Brick,
    PaintedBrick,
    SmoothTile,
    RoughTile,
    /// Brick on the left, smooth tile on the right.
    Mixed,
}

impl Preset {
    pub const ALL: [Preset; 5] =
        [Preset::Brick, Preset::PaintedBrick, Preset::SmoothTile, Preset::RoughTile, Preset::Mixed];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Brick => "brick",
            Preset::PaintedBrick => "painted-brick",
            Preset::SmoothTile => "smooth-tile",
            Preset::RoughTile => "rough-tile",
            Preset::Mixed => "mixed",
        }
    }
}

/// One texel's truth: σ, the grey k, the diffuse albedo per channel.
#[derive(Clone, Copy, Debug)]
pub struct Texel {
    pub sigma: f64,
    pub k: f64,
    pub albedo: [f64; 3],
}

impl Texel {
    /// Rec. 709 luminance of the albedo: the grey fit's diffuse albedo.
    pub fn grey_albedo(&self) -> f64 {
        0.2126 * self.albedo[0] + 0.7152 * self.albedo[1] + 0.0722 * self.albedo[2]
    }

    /// The specular weight a_s shared by the channels: k = a_s / (a_s + grey albedo).
    pub fn specular(&self) -> f64 {
        self.k / (1.0 - self.k) * self.grey_albedo()
    }
}

/// Fig. 3's fitted values: (σ, k) and a plausible albedo.
fn base(preset: Preset) -> Texel {
    match preset {
        Preset::Brick | Preset::Mixed => Texel { sigma: 0.3524, k: 0.0268, albedo: [0.42, 0.21, 0.14] },
        Preset::PaintedBrick => Texel { sigma: 0.3574, k: 0.005, albedo: [0.80, 0.78, 0.74] },
        Preset::SmoothTile => Texel { sigma: 0.1064, k: 0.314, albedo: [0.62, 0.66, 0.72] },
        Preset::RoughTile => Texel { sigma: 0.3819, k: 0.0808, albedo: [0.55, 0.42, 0.33] },
    }
}

/// The truth of every texel: brick with staggered mortar joints, tile with grout lines, a grain
/// of ±10 % in σ and albedo and ±20 % in k.
pub fn truth(preset: Preset, size: usize, seed: u64) -> Vec<Texel> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(size * size);
    for y in 0..size {
        for x in 0..size {
            let (u, v) = (x as f64 / size as f64, y as f64 / size as f64);
            let p = if preset == Preset::Mixed {
                if u < 0.5 {
                    Preset::Brick
                } else {
                    Preset::SmoothTile
                }
            } else {
                preset
            };
            let mut t = base(p);
            let joint = match p {
                Preset::Brick | Preset::PaintedBrick | Preset::RoughTile => {
                    // Courses of 1/4 of the height, bricks 1/2 wide, staggered; joints 4 % wide.
                    let course = (v * 4.0).floor();
                    let along = (u * 2.0 + 0.5 * (course % 2.0)).fract();
                    (v * 4.0).fract() < 0.08 || along < 0.04
                }
                _ => (u * 3.0).fract() < 0.05 || (v * 3.0).fract() < 0.05,
            };
            if joint {
                t = Texel { sigma: 0.42, k: 0.01, albedo: [0.52, 0.50, 0.47] };
            }
            let mut grain = |spread: f64| 1.0 + spread * (rng.random::<f64>() * 2.0 - 1.0);
            t.sigma *= grain(0.1);
            t.k = (t.k * grain(0.2)).min(0.95);
            let g = grain(0.1);
            t.albedo = t.albedo.map(|a| a * g);
            out.push(t);
        }
    }
    out
}

pub struct SimulateOptions {
    pub preset: Preset,
    pub size: usize,
    /// (light, view) in degrees.
    pub views: Vec<crate::plan::CaptureDegrees>,
    /// Noise scale: photon noise of standard deviation noise·√v and read noise noise/10, v the
    /// pixel value in full-scale units.
    pub noise: f64,
    pub seed: u64,
    /// 8 (sRGB PNG), 16 (linear PNG) or 32 (linear float OpenEXR).
    pub bits: u8,
    /// Write every oblique view (θ > 0) as a distant camera sees it, the sample's corners in
    /// captures.json and the background black (masked with `"black": 0`).
    pub unrectified: bool,
    /// Near-field geometry: the camera's and the lamp's distances from the sample's centre, mm.
    pub near_field: NearField,
    /// Expose so that nothing saturates.
    pub unsaturated: bool,
    /// The files' format, exposure brackets, vignetting and black level.
    pub camera: CameraModel,
}

/// The simulated sample's size, mm.
pub const SAMPLE_MM: f64 = 50.0;

/// Camera pixels per texel along the sample's most foreshortened direction in an oblique view:
/// a camera at θ sees the sample shrunk by cos θ, and a real rig frames grazing views with more
/// pixels (or a longer lens) for that reason; 2 keeps the two resamplings (the view, then its
/// rectification) from blurring more than a texel.
const OBLIQUE_OVERSAMPLING: f64 = 2.0;

/// `rectified` (size × size texels, interleaved RGB) as a distant camera in direction `view`
/// sees it: each pixel centre mapped back onto the sample and shown the radiance of the texel
/// there, black outside the sample. Returns the image, its size, and the sample's corners in it.
#[allow(clippy::type_complexity)]
fn oblique_view(
    rectified: &[[f64; 3]],
    size: usize,
    view: glam::DVec3,
) -> (Vec<Option<[f64; 3]>>, (usize, usize), [[f64; 2]; 4]) {
    let extent = projected_extent(&distant_projection(view, SAMPLE_MM, SAMPLE_MM));
    let px_per_mm = OBLIQUE_OVERSAMPLING * size as f64 / SAMPLE_MM / view.z.max(0.05);
    let dims = ((extent.x * px_per_mm / FILL).ceil() as usize, (extent.y * px_per_mm / FILL).ceil() as usize);
    let corners = distant_corners(view, SAMPLE_MM, SAMPLE_MM, dims);
    let to_sample = Homography::square_to_quad(corners).expect("a distant view is convex").inverse();
    let at = |x: isize, y: isize| {
        rectified[(y.clamp(0, size as isize - 1) as usize) * size + x.clamp(0, size as isize - 1) as usize]
    };
    let image = (0..dims.0 * dims.1)
        .map(|p| {
            let uv = to_sample.apply((p % dims.0) as f64 + 0.5, (p / dims.0) as f64 + 0.5);
            if !(0.0..=1.0).contains(&uv.x) || !(0.0..=1.0).contains(&uv.y) {
                return None;
            }
            // The sample is texels of constant reflectance: the pixel shows the one its centre sees.
            let v = at((uv.x * size as f64).floor() as isize, (uv.y * size as f64).floor() as isize);
            Some(v)
        })
        .collect();
    (image, dims, corners)
}

/// Writes a capture set (images, captures.json) and its truth.exr as the folder `out.target`,
/// whole or not at all (`files::StagedDir`).
pub fn simulate_into(out: OutputFolder<'_>, o: &SimulateOptions) -> Result<()> {
    o.check()?;
    let staged = StagedDir::new(OutputFolder { kind: "captures", ..out })?;
    write_capture_set(staged.path(), o)?;
    staged.commit()
}

impl SimulateOptions {
    /// Every option in its domain; errors name the flag.
    pub fn check(&self) -> Result<()> {
        if self.size == 0 {
            return Err(Error::invalid("--size", "must be at least 1"));
        }
        if ![8, 16, 32].contains(&self.bits) {
            return Err(Error::invalid("--bits", format!("8, 16 or 32, got {}", self.bits)));
        }
        if !(0.0..=1.0).contains(&self.noise) {
            return Err(Error::invalid(
                "--noise",
                format!(
                    "must lie in [0, 1] (a relative scale: 0.01 is 1 % photon noise at full scale), got {}",
                    self.noise
                ),
            ));
        }
        if self.unrectified && !self.near_field.is_far() {
            return Err(Error::invalid(
                "--unrectified",
                "oblique views are simulated for a distant camera and lamp (no --camera-distance, --light-distance)",
            ));
        }
        if self.views.is_empty() {
            return Err(Error::invalid("--views", "no captures"));
        }
        self.camera.check(self.bits, self.unrectified)?;
        // Every capture's radiance is held at once (three f64 a texel), beside the truth and an
        // image being encoded.
        let texels = (self.size as u64).checked_mul(self.size as u64);
        let bytes = texels.and_then(|t| t.checked_mul(24 * self.views.len() as u64 + 128));
        crate::host::check_memory(
            bytes,
            &format!("a {0}×{0} sample under {1} captures", self.size, self.views.len()),
            "--size",
        )?;
        let half_diagonal = 0.5 * SAMPLE_MM * std::f64::consts::SQRT_2;
        for (flag, v) in
            [("--camera-distance", self.near_field.camera_mm), ("--light-distance", self.near_field.light_mm)]
        {
            if let Some(d) = v.filter(|d| !(d.is_finite() && *d > half_diagonal)) {
                return Err(Error::invalid(
                    flag,
                    format!("{d} mm is within the {SAMPLE_MM} mm sample (must exceed its half diagonal, {half_diagonal:.1} mm)"),
                ));
            }
        }
        Ok(())
    }
}

/// Writes a capture set (images, captures.json) and its truth.exr into `dir`, which must exist.
pub fn write_capture_set(dir: &Path, o: &SimulateOptions) -> Result<()> {
    o.check()?;
    let texels = truth(o.preset, o.size, o.seed);

    let grid = (o.size, o.size);
    // Radiance per capture and channel, each texel at its own directions.
    let radiance: Vec<Vec<[f64; 3]>> = o
        .views
        .iter()
        .map(|&((ti, pi), (tr, pr))| {
            let l = crate::geometry::direction(ti.to_radians(), pi.to_radians());
            let v = crate::geometry::direction(tr.to_radians(), pr.to_radians());
            let shared = ObservationGeometry::new(l, v);
            use rayon::prelude::*;
            texels
                .par_iter()
                .enumerate()
                .map(|(i, t)| {
                    let g = if o.near_field.is_far() {
                        shared
                    } else {
                        let p = NearField::texel_position(i % o.size, i / o.size, grid, (SAMPLE_MM, SAMPLE_MM));
                        let (l, v) = o.near_field.texel_pairs(&[(l, v)], p)[0];
                        ObservationGeometry::new(l, v)
                    };
                    let (s, d) = (g.ts.value(t.sigma), g.on.value(t.sigma, false));
                    t.albedo.map(|a| t.specular() * s + a * d)
                })
                .collect()
        })
        .collect();
    // One exposure for the set: the 90th percentile of the radiance at 45 % of full scale, so
    // that diffuse captures are well exposed and the specular peaks of glossy texels saturate;
    // or, unsaturated, the brightest channel at 90 % (as an exposure series merged to HDR gives).
    let exposure = if o.unsaturated {
        0.9 / radiance.iter().flatten().flat_map(|p| *p).fold(0.0, f64::max).max(1e-12)
    } else {
        let mut green: Vec<f64> = radiance.iter().flatten().map(|p| p[1]).collect();
        green.sort_by(f64::total_cmp);
        0.45 / green[(green.len() * 9) / 10].max(1e-12)
    } * o.camera.exposure_factor;
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed ^ 0x5eed);
    let mut normal = move || {
        let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    let camera = &o.camera;
    let ext = camera.extension(o.bits);
    let factors = camera.factors();
    let mut images = Vec::new();
    for (j, ((light, view), rad)) in o.views.iter().zip(&radiance).enumerate() {
        let oblique = o.unrectified && view.0 > 0.0;
        let (image, dims, corners): (Vec<Option<[f64; 3]>>, _, _) = if oblique {
            let (image, dims, corners) =
                oblique_view(rad, o.size, crate::geometry::direction(view.0.to_radians(), view.1.to_radians()));
            (image, dims, Some(corners))
        } else {
            (rad.iter().map(|&p| Some(p)).collect(), (o.size, o.size), None)
        };
        let mut frames = Vec::new();
        for (k, &f) in factors.iter().enumerate() {
            let file = if factors.len() == 1 { format!("{j:03}.{ext}") } else { format!("{j:03}-{k}.{ext}") };
            // Exposure times in seconds for the files that record one: the relative exposure in ms.
            camera.write_frame(
                &dir.join(&file),
                o.bits,
                dims,
                &image,
                exposure * f,
                o.noise,
                &mut normal,
                exposure * f / 1000.0,
            )?;
            frames.push(BracketFrame { file, exposure: exposure * f });
        }
        let angles = |(theta, phi): (f64, f64)| Angles { theta, phi };
        let first = frames.remove(0);
        let mut entry = ImageEntry {
            exposure: Some(first.exposure),
            encoding: Some(if o.bits == 8 { Encoding::Srgb } else { Encoding::Linear }),
            // A float image has no maximum of its own: full scale is 1, as the PNGs' is.
            saturation: (o.bits == 32).then_some(1.0),
            bracket: frames,
            ..ImageEntry::new(first.file, angles(*light), angles(*view))
        };
        if let Some(corners) = corners {
            entry.rectified = Some(false);
            entry.corners = Some(corners);
            entry.black = Some(f64::from(camera.black_level));
        }
        images.push(entry);
    }
    let sample = Sample {
        name: o.preset.name().to_string(),
        width_mm: SAMPLE_MM,
        height_mm: SAMPLE_MM,
        camera_distance_mm: o.near_field.camera_mm,
        light_distance_mm: o.near_field.light_mm,
    };
    let mut manifest = Manifest::new(sample, images);
    let flat_field = camera.write_flat_field(dir, o.bits, (o.size, o.size), o.noise, &mut normal)?;
    // A RAW file records its own black level; other formats' is the camera's in the manifest.
    let black_level = (camera.black_level > 0 && camera.format != FileFormat::Dng)
        .then(|| ChannelLevels::All(camera.black_level.into()));
    if flat_field.is_some() || black_level.is_some() {
        manifest.cameras.insert("camera".into(), Camera { black_level, flat_field, ..Camera::default() });
    }
    manifest.write(dir)?;

    let mut maps = Maps::new(o.size, o.size);
    maps.push("sigma", texels.iter().map(|t| t.sigma as f32).collect());
    maps.push("k", texels.iter().map(|t| t.k as f32).collect());
    maps.push("albedo", texels.iter().map(|t| t.grey_albedo() as f32).collect());
    for (c, name) in ["albedo.R", "albedo.G", "albedo.B"].iter().enumerate() {
        maps.push(name, texels.iter().map(|t| t.albedo[c] as f32).collect());
    }
    maps.write_exr(&dir.join("truth.exr"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn srgb_round_trips() {
        for i in 0..=100 {
            let v = i as f64 / 100.0;
            assert!((crate::capture::srgb_to_linear(crate::capture::decode::linear_to_srgb(v)) - v).abs() < 1e-12);
        }
    }
}
