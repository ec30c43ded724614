//! Simulated tethered-capture software, for the `camera` driver's folder watcher: one new picture
//! file in the watched folder per capture, written in two pieces as a real transfer is, so that
//! only a watcher that waits for the whole file can decode it.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::time::Instant;

use super::{lock, World};

/// Side of the simulated camera's images, pixels.
pub const CAMERA_SIZE: u32 = 24;

/// Tethered-capture software with a camera over the sample: once the axes have been still, and the
/// positioners unaddressed, for 150 ms after a positioning move (not after homing), it shoots and
/// writes `IMG_NNNN.png` into `folder` (16-bit linear RGB, the sample's radiance × the sample's
/// `camera_gain` × the exposure, with a ±10 % albedo grain, clipped at full scale), in two pieces
/// as a real transfer does. The exposure is 1, or the number in `exposure` where that file is.
pub(super) async fn tethered_camera(world: Arc<Mutex<World>>, folder: PathBuf, exposure: Option<PathBuf>) {
    let mut shot = 0u64;
    let mut count = 0u32;
    loop {
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (moves, homed_at, still_since) = {
            let w = lock(&world);
            let now = Instant::now();
            let last_end = w
                .axes
                .values()
                .map(|a| a.end.max(a.homing_until.unwrap_or(a.end)))
                .max()
                .unwrap_or(now)
                .max(w.last_command);
            (
                w.moves,
                w.homed_at,
                if w.axes.values().any(|a| a.moving(now) || a.homing_until.is_some_and(|u| now < u)) {
                    None
                } else {
                    Some(last_end)
                },
            )
        };
        if homed_at == moves {
            shot = moves;
        }
        let Some(still) = still_since else { continue };
        if moves == shot || Instant::now() < still + Duration::from_millis(150) {
            continue;
        }
        shot = moves;
        let (radiance, albedo, gain) = {
            let w = lock(&world);
            let s = &w.config.sample;
            (w.radiance() / s.albedo.max(1e-12), s.albedo, s.camera_gain)
        };
        let exposure: f64 = exposure
            .as_ref()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .and_then(|t| t.trim().parse().ok())
            .unwrap_or(1.0);
        let n = CAMERA_SIZE;
        let pixels: Vec<u16> = (0..n * n)
            .flat_map(|p| {
                let grain = 1.0 + 0.1 * (((p * 2_654_435_761) % 1000) as f64 / 500.0 - 1.0);
                let v = (radiance * albedo * grain * gain * exposure).clamp(1.0 / 65535.0, 1.0);
                let q = (v * 65535.0).round() as u16;
                [q, q, q]
            })
            .collect();
        let mut png = Vec::new();
        let image = image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(n, n, pixels).expect("size");
        if image::DynamicImage::ImageRgb16(image)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .is_err()
        {
            continue;
        }
        count += 1;
        let path = folder.join(format!("IMG_{count:04}.png"));
        let half = png.len() / 2;
        let _ = std::fs::write(&path, &png[..half]);
        tokio::time::sleep(Duration::from_millis(60)).await;
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new().append(true).open(&path) {
            let _ = f.write_all(&png[half..]);
        }
    }
}
