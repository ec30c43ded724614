//! An exposure chosen from the picture itself: the multiplier that puts a percentile of the lit
//! pixels' brightest channel at white. A glossy sample at its mirror geometry is far brighter than
//! at any other, so that a fixed exposure that suits a diffuse view turns it flat white; this one
//! clips only the pixels above the percentile, and never a channel of any other.

/// The percentile of the lit pixels' brightest channel that the automatic exposure puts at white.
pub const AUTO_PERCENTILE: f64 = 99.0;

/// The multiplier that maps the `percentile` (0 to 100, nearest rank) of the brightest channel of
/// the pixels with any light (`linear`: radiance at exposure 1) to 1; 1 where every pixel is black.
pub fn auto_exposure(linear: &[[f32; 3]], percentile: f64) -> f64 {
    let mut lit: Vec<f32> =
        linear.iter().map(|p| p[0].max(p[1]).max(p[2])).filter(|v| v.is_finite() && *v > 0.0).collect();
    if lit.is_empty() {
        return 1.0;
    }
    let rank = ((percentile.clamp(0.0, 100.0) / 100.0 * lit.len() as f64).ceil() as usize).clamp(1, lit.len());
    let (_, at, _) = lit.select_nth_unstable_by(rank - 1, f32::total_cmp);
    1.0 / f64::from(*at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_percentile_of_the_brightest_channel_goes_to_white() {
        // 100 lit pixels, brightest channels 0.01 … 1.00, and black ones that do not count.
        let mut px: Vec<[f32; 3]> = (1..=100).map(|i| [0.0, i as f32 / 100.0, 0.001]).collect();
        px.extend([[0.0; 3]; 50]);
        assert!((auto_exposure(&px, 99.0) - 1.0 / 0.99).abs() < 1e-5);
        assert!((auto_exposure(&px, 50.0) - 1.0 / 0.50).abs() < 1e-5);
        assert!((auto_exposure(&px, 100.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_highlight_clips_only_above_the_percentile() {
        // 0.5 % of the pixels 100 times brighter than the rest (a small highlight): they clip,
        // nothing else does, and the rest keeps its brightest channel just below white.
        let px: Vec<[f32; 3]> = (0..1000).map(|i| if i % 200 == 0 { [30.0; 3] } else { [0.3, 0.2, 0.1] }).collect();
        let e = auto_exposure(&px, AUTO_PERCENTILE);
        let clipped = px.iter().filter(|p| p.iter().any(|&c| f64::from(c) * e > 1.0 + 1e-6)).count();
        assert_eq!(clipped, 5);
        assert!((e - 1.0 / 0.3).abs() < 1e-4, "{e}");
        // A highlight over most of the picture (a glossy sample at its mirror geometry): it is
        // what goes to white, instead of clipping the whole picture.
        let px: Vec<[f32; 3]> = (0..1000).map(|i| [0.3 + 30.0 * (i as f32 / 1000.0); 3]).collect();
        let e = auto_exposure(&px, AUTO_PERCENTILE);
        let clipped = px.iter().filter(|p| f64::from(p[0]) * e > 1.0 + 1e-6).count();
        assert_eq!(clipped, 10);
    }

    #[test]
    fn a_black_picture_keeps_exposure_one() {
        assert_eq!(auto_exposure(&[[0.0; 3]; 4], AUTO_PERCENTILE), 1.0);
        assert_eq!(auto_exposure(&[], AUTO_PERCENTILE), 1.0);
    }
}
