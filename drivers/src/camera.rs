//! Cameras: a folder watcher for tethered-capture software (which writes each picture into a
//! folder: a file is taken only once it is complete — its size unchanged over a settle time and
//! decodable), and gphoto2 driven as a subprocess; and either's exposure control, a command the
//! rig runs before each capture.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::error::{DriverError, Result};

pub struct FolderCamera {
    pub device: String,
    pub folder: PathBuf,
    /// A file's size must hold this long before it counts as written.
    pub settle: Duration,
    pub timeout: Duration,
}

fn listing(folder: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(folder).into_iter().flatten().flatten().map(|e| e.path()).filter(|p| p.is_file()).collect();
    v.sort();
    v
}

impl FolderCamera {
    /// The files there now (a capture waits for one that is not among them).
    pub fn snapshot(&self) -> Vec<PathBuf> {
        listing(&self.folder)
    }

    /// Waits for a new, complete image file (not in `before`) and moves it to `target`.
    pub async fn take(&self, before: &[PathBuf], target: &Path) -> Result<()> {
        let deadline = tokio::time::Instant::now() + self.timeout;
        loop {
            if let Some(new) = listing(&self.folder).into_iter().find(|p| !before.contains(p)) {
                // Complete: the size holds for the settle time and the image decodes.
                let size = std::fs::metadata(&new).map(|m| m.len()).unwrap_or(0);
                tokio::time::sleep(self.settle).await;
                let again = std::fs::metadata(&new).map(|m| m.len()).unwrap_or(0);
                if size > 0 && size == again && image_is_complete(&new) {
                    // Across file systems, a copy under a temporary name renamed: the target is
                    // whole or absent.
                    let partial = target.with_extension("png.partial");
                    std::fs::rename(&new, target)
                        .or_else(|_| {
                            std::fs::copy(&new, &partial)?;
                            std::fs::rename(&partial, target)?;
                            std::fs::remove_file(&new)
                        })
                        .map_err(|e| DriverError::File { path: target.display().to_string(), why: e.to_string() })?;
                    return Ok(());
                }
            }
            if tokio::time::Instant::now() > deadline {
                return Err(DriverError::Timeout {
                    device: self.device.clone(),
                    command: format!("a new image in {}", self.folder.display()),
                    timeout: self.timeout,
                    received: crate::error::quote(b""),
                });
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// A camera's exposure control (rig.toml's `exposure_command`, `min_exposure`): the command that
/// sets the next capture's exposure, relative to the rig's base exposure 1.
#[derive(Clone, Debug)]
pub struct ExposureControl {
    pub device: String,
    /// Program and arguments, `{exposure}` in them replaced by the relative exposure.
    pub command: Vec<String>,
    /// The shortest relative exposure the planner may ask for.
    pub min_exposure: f64,
    pub timeout: Duration,
}

impl ExposureControl {
    /// Runs the command for relative exposure `exposure`; a failure names the device and the
    /// command's own message.
    pub async fn set(&self, exposure: f64) -> Result<()> {
        let value = format!("{exposure}");
        let args: Vec<String> = self.command.iter().map(|a| a.replace("{exposure}", &value)).collect();
        let Some(program) = args.first() else {
            return Err(DriverError::Config(format!("{}: the exposure command is empty", self.device)));
        };
        let mut cmd = tokio::process::Command::new(program);
        cmd.args(&args[1..]).kill_on_drop(true);
        let out = match tokio::time::timeout(self.timeout, cmd.output()).await {
            Err(_) => {
                return Err(DriverError::Timeout {
                    device: self.device.clone(),
                    command: args.join(" "),
                    timeout: self.timeout,
                    received: crate::error::quote(b""),
                })
            }
            Ok(Err(e)) => {
                return Err(DriverError::State {
                    device: self.device.clone(),
                    message: format!("cannot run the exposure command {program:?}: {e}"),
                })
            }
            Ok(Ok(out)) => out,
        };
        if !out.status.success() {
            return Err(DriverError::State {
                device: self.device.clone(),
                message: format!(
                    "the exposure command `{}` failed ({}): {}",
                    args.join(" "),
                    out.status,
                    String::from_utf8_lossy(&out.stderr).trim()
                ),
            });
        }
        Ok(())
    }
}

fn image_is_complete(path: &Path) -> bool {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("png") | Some("jpg") | Some("jpeg") | Some("tif") | Some("tiff") => image::ImageReader::open(path)
            .ok()
            .and_then(|r| r.with_guessed_format().ok())
            .is_some_and(|r| r.decode().is_ok()),
        // Raw formats the engine does not decode: the settled size is all we can check.
        _ => true,
    }
}

pub struct Gphoto2Camera {
    pub device: String,
    pub timeout: Duration,
}

impl Gphoto2Camera {
    /// `gphoto2 --capture-image-and-download --filename TARGET`.
    pub async fn take(&self, target: &Path) -> Result<()> {
        let mut cmd = tokio::process::Command::new("gphoto2");
        cmd.arg("--capture-image-and-download")
            .arg("--force-overwrite")
            .arg("--filename")
            .arg(target)
            .kill_on_drop(true);
        let child = cmd.output();
        let out = match tokio::time::timeout(self.timeout, child).await {
            Err(_) => {
                return Err(DriverError::Timeout {
                    device: self.device.clone(),
                    command: "gphoto2 --capture-image-and-download".into(),
                    timeout: self.timeout,
                    received: crate::error::quote(b""),
                })
            }
            Ok(Err(e)) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(DriverError::Config(format!(
                    "{}: gphoto2 is not installed (apt-get install gphoto2), or use a folder camera",
                    self.device
                )))
            }
            Ok(Err(e)) => {
                return Err(DriverError::State {
                    device: self.device.clone(),
                    message: format!("cannot run gphoto2: {e}"),
                })
            }
            Ok(Ok(out)) => out,
        };
        if !out.status.success() || !target.is_file() {
            return Err(DriverError::State {
                device: self.device.clone(),
                message: format!("gphoto2 failed: {}", String::from_utf8_lossy(&out.stderr).trim()),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_file_is_taken_only_once_it_is_complete() {
        let dir = tempfile::tempdir().unwrap();
        let folder = dir.path().join("incoming");
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(folder.join("old.png"), b"an earlier picture").unwrap();
        let camera = FolderCamera {
            device: "camera".into(),
            folder: folder.clone(),
            settle: Duration::from_millis(100),
            timeout: Duration::from_secs(10),
        };
        let before = camera.snapshot();
        // The tethering software writes a PNG in three pieces, 150 ms apart.
        let mut png = Vec::new();
        image::RgbImage::from_pixel(64, 64, image::Rgb([10, 200, 30]))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let path = folder.join("IMG_0001.png");
        let writer = tokio::spawn(async move {
            let third = png.len() / 3;
            for piece in [&png[..third], &png[third..2 * third], &png[2 * third..]] {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&path).unwrap();
                f.write_all(piece).unwrap();
                tokio::time::sleep(Duration::from_millis(150)).await;
            }
        });
        let target = dir.path().join("000.png");
        camera.take(&before, &target).await.unwrap();
        writer.await.unwrap();
        assert!(image::open(&target).is_ok(), "the image taken is the complete one");
        assert!(folder.join("old.png").exists() && !folder.join("IMG_0001.png").exists());
        // Nothing new: a timeout naming the folder.
        let quick = FolderCamera { timeout: Duration::from_millis(200), ..camera };
        let e = quick.take(&quick.snapshot(), &dir.path().join("001.png")).await.unwrap_err().to_string();
        assert!(e.contains("incoming") && e.contains("no reply"), "{e}");
    }

    /// The command runs with the exposure in place of `{exposure}`; a failing one is an error
    /// naming the device and carrying the command's message.
    #[tokio::test]
    async fn the_exposure_command_sets_the_exposure_or_says_why_not() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("exposure");
        let control = ExposureControl {
            device: "camera".into(),
            command: vec!["sh".into(), "-c".into(), format!("printf %s {{exposure}} > '{}'", file.display())],
            min_exposure: 0.1,
            timeout: Duration::from_secs(10),
        };
        control.set(0.25).await.unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "0.25");
        let failing = ExposureControl {
            command: vec!["sh".into(), "-c".into(), "echo no such shutter {exposure} >&2; exit 3".into()],
            ..control
        };
        let e = failing.set(0.5).await.unwrap_err().to_string();
        assert!(e.contains("camera") && e.contains("no such shutter 0.5"), "{e}");
    }

    #[tokio::test]
    async fn gphoto2_missing_is_said_plainly() {
        let camera = Gphoto2Camera { device: "camera".into(), timeout: Duration::from_secs(5) };
        let dir = tempfile::tempdir().unwrap();
        let e = camera.take(&dir.path().join("x.jpg")).await.unwrap_err().to_string();
        let installed = std::process::Command::new("gphoto2").arg("--version").output().is_ok();
        if installed {
            // Installed but no camera attached: gphoto2's own message.
            assert!(e.contains("gphoto2 failed"), "{e}");
        } else {
            assert!(e.contains("gphoto2 is not installed"), "{e}");
        }
    }
}
