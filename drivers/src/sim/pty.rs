//! The pseudo-terminal plumbing of the serial simulators: each device gets a pseudo-terminal whose
//! slave side is linked at the device's path, and is served there until it "vanishes" (after
//! `faults.vanish_after` replies its terminal closes), then comes back on a new terminal at the same
//! path. Bytes are split into lines at CR or LF; real-time bytes (GRBL's) act at once; every reply
//! goes through the fault model.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::{SerialPort, SerialStream};

use super::{deliver, lock, Protocol, World};
use crate::error::{DriverError, Result};

/// Opens the device's first terminal at `link` (an error there is the simulator's to report) and
/// serves it, and each that follows a vanishing, with a `fresh` protocol each time.
pub(super) fn spawn<P: Protocol + 'static>(
    link: &Path,
    world: Arc<Mutex<World>>,
    fresh: impl Fn() -> P + Send + 'static,
) -> Result<tokio::task::JoinHandle<()>> {
    let first = new_pty(link)?;
    let link: PathBuf = link.to_path_buf();
    Ok(tokio::spawn(async move {
        let mut pty = Some(first);
        let mut replies = 0u64;
        loop {
            let (master, slave) = match pty.take() {
                Some(p) => p,
                None => match new_pty(&link) {
                    Ok(p) => p,
                    Err(_) => return,
                },
            };
            let vanish = lock(&world).config.faults.vanish_after;
            serve(master, &mut fresh(), &world, &mut replies, vanish).await;
            drop(slave);
            // Gone for a moment, then back at the same path.
            tokio::time::sleep(Duration::from_millis(300)).await;
        }
    }))
}

fn new_pty(link: &Path) -> Result<(SerialStream, SerialStream)> {
    let (master, slave) = SerialStream::pair().map_err(|e| DriverError::File {
        path: link.display().to_string(),
        why: format!("cannot open a pseudo-terminal: {e}"),
    })?;
    let name = slave.name().ok_or_else(|| DriverError::File {
        path: link.display().to_string(),
        why: "the pseudo-terminal has no name".into(),
    })?;
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(&name, link)
        .map_err(|e| DriverError::File { path: link.display().to_string(), why: e.to_string() })?;
    Ok((master, slave))
}

/// The longest line a simulated device takes in, as a real one's input buffer: bytes beyond it,
/// up to the line's end, are lost.
const MAX_INPUT: usize = 1024;

/// Serves one device until it "vanishes" (after `vanish` replies in all) or its terminal fails.
async fn serve(
    mut master: SerialStream,
    protocol: &mut impl Protocol,
    world: &Mutex<World>,
    replies: &mut u64,
    vanish: Option<u64>,
) {
    let mut buffer: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 256];
    loop {
        let n = match master.read(&mut chunk).await {
            Ok(0) | Err(_) => {
                // No reader on the other side (EIO): wait for one.
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            }
            Ok(n) => n,
        };
        for &b in &chunk[..n] {
            if protocol.is_realtime(b) {
                let reply = protocol.realtime(b, &mut lock(world));
                if send(&mut master, world, reply).await {
                    *replies += 1;
                }
                continue;
            }
            if b == b'\r' || b == b'\n' {
                let line = String::from_utf8_lossy(&buffer).trim().to_string();
                buffer.clear();
                if line.is_empty() {
                    continue;
                }
                let (delay, reply) = protocol.line(&line, &mut lock(world));
                if !delay.is_zero() {
                    tokio::time::sleep(delay).await;
                }
                if send(&mut master, world, reply).await {
                    let _ = master.flush().await;
                    *replies += 1;
                }
                if vanish.is_some_and(|v| v > 0 && *replies >= v) {
                    *replies = 0;
                    return;
                }
            } else if buffer.len() < MAX_INPUT {
                buffer.push(b);
            }
        }
    }
}

/// Writes `reply` as the fault model lets it out; whether anything went out.
async fn send(master: &mut SerialStream, world: &Mutex<World>, reply: Option<String>) -> bool {
    let Some(out) = reply.and_then(|r| deliver(&mut lock(world), r)) else { return false };
    let _ = master.write_all(out.as_bytes()).await;
    true
}
