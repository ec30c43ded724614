//! `tson instrument`: one device at a time over its serial port — a Photo Research
//! spectroradiometer, an SMC100 axis, a GRBL controller — for setting up a rig and checking it.

use std::time::Duration;

use clap::{Args, Subcommand};
use serde_json::json;
use tson_drivers::grbl::Grbl;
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
        #[arg(long)]
        port: String,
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
        #[arg(long)]
        port: String,
        #[arg(long, default_value_t = 57600)]
        baud: u32,
        #[arg(long)]
        address: u8,
        /// Print JSON (the flag may follow the action).
        #[arg(long, global = true)]
        json: bool,
        #[command(subcommand)]
        action: Smc100Action,
    },
    /// A GRBL controller.
    Grbl {
        #[arg(long)]
        port: String,
        #[arg(long, default_value_t = 115_200)]
        baud: u32,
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
    Home,
    /// Move to DEG (absolute) and wait for the move to end.
    Move {
        #[arg(allow_negative_numbers = true)]
        degrees: f64,
    },
    Position,
}

#[derive(Subcommand, Debug)]
pub enum GrblAction {
    Status,
    Home,
    /// Move to AXIS=VALUE... (absolute, rapid) and wait until Idle.
    Move {
        targets: Vec<String>,
    },
}

fn port(device: &str, path: &str, baud: u32, xon_xoff: bool) -> LinePort {
    LinePort::new(PortSettings {
        device: format!("{device} at {path}"),
        path: path.to_string(),
        baud,
        xon_xoff,
        timeout: Duration::from_secs(2),
    })
}

pub fn run(args: InstrumentArgs, _verbose: bool) -> CliResult {
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    runtime.block_on(async move {
        match args.device {
            Device::Pr { port: path, baud, measure_timeout, json, action } => {
                let mut pr = PhotoResearch::new(port("PR", &path, baud, false), Duration::from_secs_f64(measure_timeout));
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
            Device::Smc100 { port: path, baud, address, json, action } => {
                let mut smc = Smc100Chain::new(port("SMC100", &path, baud, true));
                let timeout = Duration::from_secs(300);
                match action {
                    Smc100Action::Home => smc.home(address, timeout).await.map_err(CliError::from)?,
                    Smc100Action::Move { degrees } => {
                        smc.move_to(address, degrees, timeout).await.map_err(CliError::from)?;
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
            Device::Grbl { port: path, baud, json, action } => {
                let mut grbl = Grbl::new(port("GRBL", &path, baud, false));
                let timeout = Duration::from_secs(300);
                match action {
                    GrblAction::Status => {}
                    GrblAction::Home => grbl.home(timeout).await.map_err(CliError::from)?,
                    GrblAction::Move { targets } => {
                        let mut words = Vec::new();
                        for t in &targets {
                            let bad = || CliError::input(format!("`{t}`: expected AXIS=VALUE with AXIS one of X Y Z A B C"));
                            let (axis, value) = t.split_once('=').ok_or_else(bad)?;
                            let letter = axis.trim().to_ascii_uppercase().chars().next().filter(|c| "XYZABC".contains(*c) && axis.trim().len() == 1).ok_or_else(bad)?;
                            words.push((letter, value.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad)?));
                        }
                        if words.is_empty() {
                            return Err(CliError::input("move: give at least one AXIS=VALUE"));
                        }
                        grbl.move_to(&words, timeout).await.map_err(CliError::from)?;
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
