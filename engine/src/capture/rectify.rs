//! Rectifying raw oblique views: the projective map between the sample's rectangle and its
//! quadrilateral in an image (Heckbert, "Fundamentals of Texture Mapping and Image Warping",
//! 1989, §2.2.3: the square-to-quadrilateral map in closed form, which needs no linear solver),
//! the quadrilateral a distant camera sees from a view direction, and bilinear resampling that
//! masks any texel whose footprint touches a masked or outside pixel.
//!
//! Pixel coordinates: (0, 0) is the top-left corner of the top-left pixel, pixel (x, y) covers
//! [x, x+1) × [y, y+1). Corners are listed top-left, top-right, bottom-right, bottom-left of the
//! sample as the rectified image shows it (sample −x/+y, +x/+y, +x/−y, −x/−y).

use glam::{DMat3, DVec2, DVec3};

/// A projective map of the unit square (u right, v down) onto a quadrilateral.
#[derive(Clone, Copy, Debug)]
pub struct Homography {
    m: DMat3,
}

impl Homography {
    /// The map taking (0,0), (1,0), (1,1), (0,1) to `corners` in order; None if the corners are
    /// degenerate (three on a line, or crossed).
    pub fn square_to_quad(corners: [[f64; 2]; 4]) -> Option<Homography> {
        let [[x0, y0], [x1, y1], [x2, y2], [x3, y3]] = corners;
        let (sx, sy) = (x0 - x1 + x2 - x3, y0 - y1 + y2 - y3);
        let (g, h) = if sx == 0.0 && sy == 0.0 {
            (0.0, 0.0)
        } else {
            let (dx1, dx2, dy1, dy2) = (x1 - x2, x3 - x2, y1 - y2, y3 - y2);
            let den = dx1 * dy2 - dx2 * dy1;
            if den == 0.0 {
                return None;
            }
            ((sx * dy2 - dx2 * sy) / den, (dx1 * sy - sx * dy1) / den)
        };
        let m = DMat3::from_cols(
            DVec3::new(x1 - x0 + g * x1, y1 - y0 + g * y1, g),
            DVec3::new(x3 - x0 + h * x3, y3 - y0 + h * y3, h),
            DVec3::new(x0, y0, 1.0),
        );
        let homography = Homography { m };
        // The quadrilateral must be convex and not folded: every corner's w of one sign.
        let w: Vec<f64> =
            [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].iter().map(|&(u, v)| g * u + h * v + 1.0).collect();
        let convex = (0..4).all(|k| {
            let (a, b, c) = (corners[k], corners[(k + 1) % 4], corners[(k + 2) % 4]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            cross > 0.0
        }) || (0..4).all(|k| {
            let (a, b, c) = (corners[k], corners[(k + 1) % 4], corners[(k + 2) % 4]);
            (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) < 0.0
        });
        (convex && w.iter().all(|&w| w > 0.0) && m.determinant().abs() > 0.0).then_some(homography)
    }

    pub fn apply(&self, u: f64, v: f64) -> DVec2 {
        let p = self.m * DVec3::new(u, v, 1.0);
        DVec2::new(p.x / p.z, p.y / p.z)
    }

    pub fn inverse(&self) -> Homography {
        Homography { m: self.m.inverse() }
    }
}

/// The sample's corners as a distant (orthographic) camera in direction `view` sees them, in mm
/// of its image plane (x right, y down), in the corner order above. The camera's up is the
/// sample's +y projected into the image plane (so the normal view is the rectified image itself
/// and oblique views are foreshortened along their azimuth); for views along ±y at grazing
/// incidence, where that projection vanishes, it is −x.
pub fn distant_projection(view: DVec3, width_mm: f64, height_mm: f64) -> [DVec2; 4] {
    let y_axis = DVec3::Y;
    let up_raw = y_axis - y_axis.dot(view) * view;
    let up = if up_raw.length() > 1e-6 {
        up_raw.normalize()
    } else {
        (-DVec3::X - (-DVec3::X).dot(view) * view).normalize()
    };
    let right = up.cross(view);
    let (hw, hh) = (0.5 * width_mm, 0.5 * height_mm);
    let sample =
        [DVec3::new(-hw, hh, 0.0), DVec3::new(hw, hh, 0.0), DVec3::new(hw, -hh, 0.0), DVec3::new(-hw, -hh, 0.0)];
    sample.map(|p| DVec2::new(p.dot(right), -p.dot(up)))
}

/// Width and height of the box around `distant_projection`, mm.
pub fn projected_extent(corners: &[DVec2; 4]) -> DVec2 {
    let (lo, hi) = corners
        .iter()
        .fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    (hi - lo).max(DVec2::splat(1e-12))
}

/// The share of the image the sample fills when a distant camera's corners are derived.
pub const FILL: f64 = 0.96;

/// The sample's corners in the image (pixels) of a distant camera in direction `view`: the
/// `distant_projection`, centred and filling `FILL` of an image of `image` pixels.
pub fn distant_corners(view: DVec3, width_mm: f64, height_mm: f64, image: (usize, usize)) -> [[f64; 2]; 4] {
    let projected = distant_projection(view, width_mm, height_mm);
    let extent = projected_extent(&projected);
    let centre = 0.25 * projected.iter().fold(DVec2::ZERO, |a, p| a + *p);
    let (w, h) = (image.0 as f64, image.1 as f64);
    let scale = FILL * (w / extent.x).min(h / extent.y);
    projected.map(|p| [0.5 * w + scale * (p.x - centre.x), 0.5 * h + scale * (p.y - centre.y)])
}

/// An interleaved image of linear values; a value that is not finite is masked (see
/// `observations::Pixels` for what each kind of non-finite value records).
#[derive(Clone, Debug)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub values: Vec<f32>,
    /// Each value's weight where it has one of its own (a merged exposure bracket, `bracket`),
    /// in the values' layout; None: 1 wherever the value is finite.
    pub weights: Option<Vec<f32>>,
    /// The bytes of raw pixel data the values were decoded from.
    pub raw_bytes: u64,
}

impl Plane {
    /// Its rows `rows` alone (in range: the caller's grid); `raw_bytes` stays what was decoded.
    pub fn rows(self, rows: std::ops::Range<usize>) -> Plane {
        let row = self.width * self.channels;
        let span = rows.start * row..rows.end * row;
        Plane {
            height: rows.len(),
            values: self.values[span.clone()].to_vec(),
            weights: self.weights.map(|w| w[span].to_vec()),
            ..self
        }
    }

    /// Bilinear sample at continuous pixel coordinates (x, y) (pixel centres at +0.5), channel
    /// by channel, of the values and (into `weights`, where the plane has them) their weights:
    /// false where the footprint leaves the image or touches a masked value.
    fn bilinear(&self, x: f64, y: f64, out: &mut [f32], weights: &mut [f32]) -> bool {
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 > (self.width - 1) as f64 || y0 + 1.0 > (self.height - 1) as f64 {
            // At the last row or column the footprint may be a single pixel.
            if !(fx >= 0.0 && fy >= 0.0 && fx <= (self.width - 1) as f64 && fy <= (self.height - 1) as f64) {
                return false;
            }
        }
        let (tx, ty) = (fx - x0, fy - y0);
        let (x0, y0) = (x0 as usize, y0 as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let c = self.channels;
        let mut ok = true;
        for (ch, o) in out.iter_mut().enumerate() {
            let at = |x: usize, y: usize| (y * self.width + x) * c + ch;
            let taps = [
                (at(x0, y0), (1.0 - tx) * (1.0 - ty)),
                (at(x1, y0), tx * (1.0 - ty)),
                (at(x0, y1), (1.0 - tx) * ty),
                (at(x1, y1), tx * ty),
            ];
            let (mut v, mut weight) = (0.0, 0.0);
            for (i, w) in taps {
                if w > 0.0 {
                    ok &= self.values[i].is_finite();
                    v += w * self.values[i] as f64;
                    weight += w * self.weights.as_ref().map_or(1.0, |ws| f64::from(ws[i]));
                }
            }
            *o = v as f32;
            if let Some(slot) = weights.get_mut(ch) {
                *slot = weight as f32;
            }
        }
        ok
    }

    /// The rectified `width` × `height` image of the sample whose corners in this image are
    /// `corners`: texel (x, y) is sampled where its centre's (u, v) maps.
    pub fn rectify(&self, corners: [[f64; 2]; 4], width: usize, height: usize) -> Option<Plane> {
        let map = Homography::square_to_quad(corners)?;
        let c = self.channels;
        let mut out = Plane {
            width,
            height,
            channels: c,
            values: vec![f32::NAN; width * height * c],
            weights: self.weights.as_ref().map(|_| vec![0.0; width * height * c]),
            raw_bytes: self.raw_bytes,
        };
        let mut px = vec![0f32; c];
        let mut pw = vec![0f32; if self.weights.is_some() { c } else { 0 }];
        for y in 0..height {
            for x in 0..width {
                let q = map.apply((x as f64 + 0.5) / width as f64, (y as f64 + 0.5) / height as f64);
                if self.bilinear(q.x, q.y, &mut px, &mut pw) {
                    let at = (y * width + x) * c;
                    out.values[at..at + c].copy_from_slice(&px);
                    if let Some(w) = out.weights.as_mut() {
                        w[at..at + c].copy_from_slice(&pw);
                    }
                }
            }
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_to_quad_hits_the_corners_and_inverts() {
        let quads = [
            [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [0.0, 5.0]],
            [[2.0, 1.0], [30.0, 4.0], [27.0, 19.0], [1.0, 15.0]],
            [[5.0, 5.0], [20.0, 3.0], [25.0, 25.0], [3.0, 18.0]],
        ];
        for q in quads {
            let h = Homography::square_to_quad(q).unwrap();
            for (k, (u, v)) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].into_iter().enumerate() {
                let p = h.apply(u, v);
                assert!((p.x - q[k][0]).abs() < 1e-9 && (p.y - q[k][1]).abs() < 1e-9, "{q:?} corner {k}: {p}");
            }
            let back = h.inverse().apply(h.apply(0.3, 0.7).x, h.apply(0.3, 0.7).y);
            assert!((back.x - 0.3).abs() < 1e-12 && (back.y - 0.7).abs() < 1e-12);
        }
        // Crossed and collinear corners are refused.
        assert!(Homography::square_to_quad([[0.0, 0.0], [10.0, 0.0], [0.0, 5.0], [10.0, 5.0]]).is_none());
        assert!(Homography::square_to_quad([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [0.0, 5.0]]).is_none());
    }

    #[test]
    fn the_normal_view_is_the_rectified_image_and_oblique_views_foreshorten() {
        let c = distant_corners(DVec3::Z, 50.0, 50.0, (100, 100));
        assert_eq!(c, [[2.0, 2.0], [98.0, 2.0], [98.0, 98.0], [2.0, 98.0]]);
        // Seen from θ = 60° along +x: the sample's x extent shrinks by cos 60°.
        let v = crate::geometry::direction(60f64.to_radians(), 0.0);
        let c = distant_corners(v, 50.0, 50.0, (100, 100));
        let (w, h) = (c[1][0] - c[0][0], c[3][1] - c[0][1]);
        assert!((w / h - 0.5).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn rectifying_an_affine_view_of_a_linear_ramp_is_exact() {
        // A ramp v = 2x + 3y is reproduced exactly by bilinear interpolation.
        let (w, h) = (40, 30);
        let corners = [[4.0, 3.0], [36.0, 5.0], [35.0, 27.0], [3.0, 25.0]];
        let map = Homography::square_to_quad(corners).unwrap();
        let values: Vec<f32> = (0..w * h).map(|i| (2 * (i % w) + 3 * (i / w)) as f32).collect();
        let plane = Plane { width: w, height: h, channels: 1, values, weights: None, raw_bytes: 0 };
        let out = plane.rectify(corners, 16, 16).unwrap();
        for y in 0..16 {
            for x in 0..16 {
                let q = map.apply((x as f64 + 0.5) / 16.0, (y as f64 + 0.5) / 16.0);
                let expect = 2.0 * (q.x - 0.5) + 3.0 * (q.y - 0.5);
                assert!(out.values[y * 16 + x].is_finite());
                assert!((out.values[y * 16 + x] as f64 - expect).abs() < 1e-3, "({x}, {y})");
            }
        }
    }
}
