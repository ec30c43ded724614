//! `tson instrument`: one device at a time over its serial port — a Photo Research
//! spectroradiometer, an SMC100 axis, a GRBL controller — for setting up a rig and checking it.

use std::time::Duration;

use clap::{Args, Subcommand};
use serde_json::json;
use tson_drivers::grbl::Grbl;
use tson_drivers::limits;
use tson_drivers::port::{LinePort, PortSettings};
use tson_drivers::pr::PhotoResearch;
use tson_drivers::smc100::{state_name, Smc100Chain};

use crate::error::{CliError, CliResult};

/// Talk to one instrument over its serial port: identify and measure with a spectroradiometer, home
/// and move an axis (for setting up and checking a rig).
#[derive(Args, Debug)]
pub struct InstrumentArgs {
    #[command(subcommand)]
    pub device: Device,
}

#[derive(Subcommand, Debug)]
pub enum Device {
    /// Photo Research PR-655/670/7xx in remote mode.
    Pr {
        /// The serial port (a device path such as /dev/ttyUSB0, or a link `tson sim-devices` made).
        #[arg(long)]
        port: String,
        /// The port's speed, baud (the PR-655/670's remote mode runs at 9600).
        #[arg(long, default_value_t = 9600)]
        baud: u32,
        /// Seconds a measurement may take.
        #[arg(long, default_value_t = 60.0)]
        measure_timeout: f64,
        /// Print JSON (the flag may follow the action).
        #[arg(long, global = true)]
        json: bool,
        #[command(subcommand)]
        action: PrAction,
    },
    /// A Newport SMC100 axis on its daisy chain.
    Smc100 {
        /// The serial port of the chain (a device path, or a link `tson sim-devices` made).
        #[arg(long)]
        port: String,
        /// The port's speed, baud (the SMC100's is 57600).
        #[arg(long, default_value_t = 57600)]
        baud: u32,
        /// The controller's address on the chain (1 to 31).
        #[arg(long)]
        address: u8,
        /// Seconds homing or a move may take.
        #[arg(long, default_value_t = 120.0)]
        timeout: f64,
        /// Print JSON (the flag may follow the action).
        #[arg(long, global = true)]
        json: bool,
        #[command(subcommand)]
        action: Smc100Action,
    },
    /// A GRBL controller.
    Grbl {
        /// The serial port (a device path, or a link `tson sim-devices` made).
        #[arg(long)]
        port: String,
        /// The port's speed, baud (GRBL 1.1's is 115200).
        #[arg(long, default_value_t = 115_200)]
        baud: u32,
        /// Seconds homing or a move may take.
        #[arg(long, default_value_t = 120.0)]
        timeout: f64,
        /// Print JSON (the flag may follow the action).
        #[arg(long, global = true)]
        json: bool,
        #[command(subcommand)]
        action: GrblAction,
    },
}

#[derive(Subcommand, Debug)]
pub enum PrAction {
    /// Model and serial number (D111, D110).
    Identify,
    /// An M5 spectrum.
    Measure,
}

#[derive(Subcommand, Debug)]
pub enum Smc100Action {
    /// Home the axis (search for its reference) and wait until it is ready.
    Home,
    /// Move to DEG (absolute, within ±360) and wait for the move to end.
    Move {
        /// The target position, degrees.
        #[arg(allow_negative_numbers = true)]
        degrees: f64,
    },
    /// Print the axis' position, degrees, and its controller state.
    Position,
}

#[derive(Subcommand, Debug)]
pub enum GrblAction {
    /// Print the controller's state and its axes' positions.
    Status,
    /// Run the homing cycle and wait until Idle.
    Home,
    /// Move to AXIS=VALUE... (absolute, rapid, each value within ±360) and wait until Idle.
    Move {
        /// AXIS=VALUE pairs, e.g. X=45 Y=-10 (the unit is the controller's, degrees on a rig).
        targets: Vec<String>,
    },
}

fn port(device: &str, path: &str, baud: u32, xon_xoff: bool) -> CliResult<LinePort> {
    limits::BAUD.check(u64::from(baud)).map_err(|why| CliError::input(format!("--baud: {why}")))?;
    Ok(LinePort::new(PortSettings {
        device: format!("{device} at {path}"),
        path: path.to_string(),
        baud,
        xon_xoff,
        timeout: Duration::from_secs(2),
    }))
}

/// `flag`'s seconds as a duration, within `limit` (milliseconds).
fn seconds(flag: &str, value: f64, limit: limits::Count) -> CliResult<Duration> {
    let (min, max) = (limit.min as f64 / 1000.0, limit.max as f64 / 1000.0);
    if !(value >= min && value <= max) {
        return Err(CliError::input(format!("{flag}: {value:?} is not a number of seconds in [{min}, {max}]")));
    }
    Ok(Duration::from_secs_f64(value))
}

/// Waits for `work` (homing, a move) and says so: a line on standard error with the limit, and on a
/// terminal a spinner with the time so far.
async fn waiting<T>(what: String, limit: Duration, work: impl std::future::Future<Output = T>) -> T {
    eprintln!("{what}: waiting up to {} s (--timeout)", limit.as_secs_f64());
    let spinner = indicatif::ProgressBar::new_spinner()
        .with_style(indicatif::ProgressStyle::with_template("{spinner} {msg}: {elapsed}").expect("template"))
        .with_message(what);
    spinner.enable_steady_tick(Duration::from_millis(200));
    let out = work.await;
    spinner.finish_and_clear();
    out
}

pub fn run(args: InstrumentArgs, _verbose: bool) -> CliResult {
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    runtime.block_on(async move {
        match args.device {
            Device::Pr { port: path, baud, measure_timeout, json, action } => {
                let measure_timeout = seconds("--measure-timeout", measure_timeout, limits::MEASURE_TIMEOUT_MS)?;
                let mut pr = PhotoResearch::new(port("PR", &path, baud, false)?, measure_timeout);
                match action {
                    PrAction::Identify => {
                        let id = pr.identify().await.map_err(CliError::from)?;
                        if json {
                            println!("{}", serde_json::to_string(&id).expect("json"));
                        } else {
                            println!("{} (serial {})", id.model, id.serial);
                        }
                    }
                    PrAction::Measure => {
                        let s = pr.measure_spectrum().await.map_err(CliError::from)?;
                        if json {
                            println!("{}", json!({"wavelength_nm": s.wavelength_nm, "radiance": s.radiance, "peak_nm": s.peak_nm, "integrated": s.integrated}));
                        } else {
                            println!("{} samples {}–{} nm, peak {} nm, integrated radiance {:.6e}", s.wavelength_nm.len(), s.wavelength_nm[0], s.wavelength_nm[s.wavelength_nm.len() - 1], s.peak_nm, s.integrated);
                        }
                    }
                }
                let _ = pr.leave_remote().await;
            }
            Device::Smc100 { port: path, baud, address, timeout, json, action } => {
                limits::address(address).map_err(|why| CliError::input(format!("--address: {why}")))?;
                let timeout = seconds("--timeout", timeout, limits::MOVE_TIMEOUT_MS)?;
                let mut smc = Smc100Chain::new(port("SMC100", &path, baud, true)?);
                let device = smc.port.device().to_string();
                match action {
                    Smc100Action::Home => {
                        let what = format!("{device}: homing axis {address}");
                        waiting(what, timeout, smc.home(address, timeout)).await.map_err(CliError::from)?
                    }
                    Smc100Action::Move { degrees } => {
                        limits::angle(degrees).map_err(|why| CliError::input(format!("move: DEG: {why}")))?;
                        let what = format!("{device}: moving axis {address} to {degrees}°");
                        waiting(what, timeout, smc.move_to(address, degrees, timeout)).await.map_err(CliError::from)?;
                    }
                    Smc100Action::Position => {}
                }
                let position = smc.position(address).await.map_err(CliError::from)?;
                let state = smc.state(address).await.map_err(CliError::from)?;
                if json {
                    println!("{}", json!({"position": position, "state": state_name(state.state)}));
                } else {
                    println!("axis {address}: {position:.4}°, {} (state {:02X})", state_name(state.state), state.state);
                }
            }
            Device::Grbl { port: path, baud, timeout, json, action } => {
                let timeout = seconds("--timeout", timeout, limits::MOVE_TIMEOUT_MS)?;
                let mut grbl = Grbl::new(port("GRBL", &path, baud, false)?);
                let device = grbl.port.device().to_string();
                match action {
                    GrblAction::Status => {}
                    GrblAction::Home => {
                        let what = format!("{device}: homing ($H)");
                        waiting(what, timeout, grbl.home(timeout)).await.map_err(CliError::from)?
                    }
                    GrblAction::Move { targets } => {
                        let words = grbl_targets(&targets)?;
                        let what = format!("{device}: moving to {}", targets.join(" "));
                        waiting(what, timeout, grbl.move_to(&words, timeout)).await.map_err(CliError::from)?;
                    }
                }
                let status = grbl.status().await.map_err(CliError::from)?;
                if json {
                    println!("{}", serde_json::to_string(&status).expect("json"));
                } else {
                    println!("{}: {:?}", status.state, status.position);
                }
            }
        }
        Ok(())
    })
}

/// `AXIS=VALUE` arguments as (letter, value): each axis once, each value a number within ±360.
fn grbl_targets(targets: &[String]) -> CliResult<Vec<(char, f64)>> {
    let mut words: Vec<(char, f64)> = Vec::new();
    for t in targets {
        let bad = || CliError::input(format!("move: `{t}`: expected AXIS=VALUE with AXIS one of X Y Z A B C"));
        let (axis, value) = t.split_once('=').ok_or_else(bad)?;
        let axis = axis.trim().to_ascii_uppercase();
        let letter = axis.chars().next().filter(|c| "XYZABC".contains(*c) && axis.len() == 1).ok_or_else(bad)?;
        let value: f64 = value.trim().parse().map_err(|_| bad())?;
        limits::angle(value).map_err(|why| CliError::input(format!("move: `{t}`: {why}")))?;
        if words.iter().any(|(l, _)| *l == letter) {
            return Err(CliError::input(format!("move: `{t}`: axis {letter} is given twice")));
        }
        words.push((letter, value));
    }
    if words.is_empty() {
        return Err(CliError::input("move: give at least one AXIS=VALUE"));
    }
    Ok(words)
}
