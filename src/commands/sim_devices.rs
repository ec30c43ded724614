//! `tson sim-devices`: the rig's devices simulated on pseudo-terminals, for trying `tson acquire`
//! and `tson instrument` without hardware (and for the tests).

use std::path::PathBuf;

use clap::Args;
use tson_drivers::limits;
use tson_drivers::rig::RigConfig;
use tson_drivers::sim::Simulator;

use crate::error::{CliError, CliResult};

/// Simulate every serial device of rig.toml: prints one JSON line per device (`{"device", "path"}`:
/// a link to its pseudo-terminal) and, with --rig-out, the rig file with those ports; runs until
/// interrupted. The simulated sample and the faults come from rig.toml's [sample] and [faults],
/// which the flags override.
#[derive(Args, Debug)]
pub struct SimDevicesArgs {
    /// The rig file (rig.toml) whose serial devices are simulated.
    #[arg(long)]
    pub rig: PathBuf,
    /// Where the links to the pseudo-terminals go.
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
    /// Write rig.toml with each device's port set to its simulated one.
    #[arg(long)]
    pub rig_out: Option<PathBuf>,
    /// Simulated time runs this much faster than real time.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Probability that a reply is dropped.
    #[arg(long)]
    pub drop: Option<f64>,
    /// Probability that a reply is garbled (cut short or a character changed).
    #[arg(long)]
    pub garble: Option<f64>,
    /// Probability that a radiometer measurement fails with --error-code.
    #[arg(long)]
    pub device_error: Option<f64>,
    /// The radiometer's error code (1: weak light, 2: overload, 3: cannot sync).
    #[arg(long)]
    pub error_code: Option<i32>,
    /// Each device disappears after this many replies and comes back (at the same path).
    #[arg(long)]
    pub vanish_after: Option<u64>,
    /// SMC100 axes lose their reference after this many moves.
    #[arg(long)]
    pub unreference_after: Option<u64>,
    /// Seed of the simulated faults and measurement noise (default: rig.toml's [faults] seed, 0 where it has none).
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(args: SimDevicesArgs, _verbose: bool) -> CliResult {
    let mut config = RigConfig::read(&args.rig).map_err(CliError::from)?;
    // Each flag is held to the range of the [faults] field it stands for.
    let flag = |name: &str, check: Result<(), String>| check.map_err(|why| CliError::input(format!("{name}: {why}")));
    let f = &mut config.faults;
    if let Some(v) = args.speed {
        flag("--speed", limits::speed(v))?;
        f.speed = v;
    }
    for (name, value, slot) in [
        ("--drop", args.drop, &mut f.drop),
        ("--garble", args.garble, &mut f.garble),
        ("--device-error", args.device_error, &mut f.device_error),
    ] {
        if let Some(p) = value {
            flag(name, limits::fraction(p))?;
            *slot = p;
        }
    }
    if let Some(c) = args.error_code {
        flag("--error-code", limits::error_code(c))?;
        f.error_code = c;
    }
    for (name, value) in [("--vanish-after", args.vanish_after), ("--unreference-after", args.unreference_after)] {
        if let Some(n) = value {
            flag(name, limits::AFTER.check(n))?;
        }
    }
    f.vanish_after = args.vanish_after.or(f.vanish_after);
    f.unreference_after = args.unreference_after.or(f.unreference_after);
    f.seed = args.seed.unwrap_or(f.seed);
    std::fs::create_dir_all(&args.dir).map_err(|e| CliError::Failure(format!("{}: {e}", args.dir.display())))?;
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    runtime.block_on(async move {
        let sim = Simulator::start(config.clone(), &args.dir).map_err(CliError::from)?;
        let mut out = config.clone();
        for (name, link) in &sim.links {
            let absolute =
                std::fs::canonicalize(&args.dir).unwrap_or(args.dir.clone()).join(link.file_name().expect("name"));
            println!("{}", serde_json::json!({"device": name, "path": absolute.display().to_string()}));
            if let Some(d) = out.devices.get_mut(name) {
                d.port = Some(absolute.display().to_string());
            }
        }
        for (name, command) in &sim.exposure_commands {
            if let Some(d) = out.devices.get_mut(name) {
                d.exposure_command = Some(command.clone());
            }
        }
        if let Some(path) = &args.rig_out {
            let text = toml::to_string(&out).expect("toml");
            tson_engine::files::write_atomic(path, text)?;
        }
        use std::io::Write;
        let _ = std::io::stdout().flush();
        eprintln!("simulating {} device(s); Ctrl-C to stop", sim.links.len());
        let _ = tokio::signal::ctrl_c().await;
        drop(sim);
        Ok(())
    })
}
