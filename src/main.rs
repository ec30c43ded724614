//! `tson`: the command line over the tson engine. Each subcommand is a thin layer in
//! `commands/`; errors carry their context up to `main`, which prints them once and picks the exit
//! code (2 for usage and input errors, 1 for everything else).

mod backend;
mod commands;
mod error;
mod figures;
mod interrupt;
mod report_page;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "tson", version, about = "GPU analysis engine for the reflectance of rough materials (TSON model)")]
struct Cli {
    /// Report the GPU adapter and timings on standard error.
    #[arg(long, short, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Eval(commands::eval::EvalArgs),
    Grid(commands::grid::GridArgs),
    FitPoints(commands::fit_points::FitPointsArgs),
    Fit(commands::fit_maps::FitArgs),
    FitMany(commands::fit_many::FitManyArgs),
    Simulate(commands::simulate::SimulateArgs),
    Plan(commands::plan::PlanArgs),
    Profile(commands::profile::ProfileArgs),
    Texture(commands::texture::TextureArgs),
    Report(commands::report::ReportArgs),
    Instrument(commands::instrument::InstrumentArgs),
    SimDevices(commands::sim_devices::SimDevicesArgs),
    Acquire(commands::acquire::AcquireArgs),
    Render(commands::render::RenderArgs),
    View(commands::view::ViewArgs),
    Demo(commands::demo::DemoArgs),
    Bench(commands::bench::BenchArgs),
    Kernel(commands::kernel::KernelArgs),
    Captures(commands::captures::CapturesArgs),
}

fn main() {
    // Mesa's device-select layer complains about XDG_RUNTIME_DIR on every instance; it selects
    // nothing we need. Set before any thread exists.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    // Output piped into `head` ends quietly, as a Unix tool does, rather than panicking on EPIPE.
    // SAFETY: restores the default disposition of one signal before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let on_tokio =
        matches!(cli.command, Command::Acquire(_) | Command::View(_) | Command::SimDevices(_) | Command::Instrument(_));
    if !on_tokio {
        interrupt::install();
    }
    let result = match cli.command {
        Command::Eval(args) => commands::eval::run(args, cli.verbose),
        Command::Grid(args) => commands::grid::run(args, cli.verbose),
        Command::FitPoints(args) => commands::fit_points::run(args, cli.verbose),
        Command::Fit(args) => commands::fit_maps::run(args, cli.verbose),
        Command::FitMany(args) => commands::fit_many::run(args, cli.verbose),
        Command::Simulate(args) => commands::simulate::run(args, cli.verbose),
        Command::Plan(args) => commands::plan::run(args, cli.verbose),
        Command::Profile(args) => commands::profile::run(args, cli.verbose),
        Command::Texture(args) => commands::texture::run(args, cli.verbose),
        Command::Report(args) => commands::report::run(args, cli.verbose),
        Command::Instrument(args) => commands::instrument::run(args, cli.verbose),
        Command::SimDevices(args) => commands::sim_devices::run(args, cli.verbose),
        Command::Acquire(args) => commands::acquire::run(args, cli.verbose),
        Command::Render(args) => commands::render::run(args, cli.verbose),
        Command::View(args) => commands::view::run(args, cli.verbose),
        Command::Demo(args) => commands::demo::run(args, cli.verbose),
        Command::Bench(args) => commands::bench::run(args, cli.verbose),
        Command::Kernel(args) => commands::kernel::run(args, cli.verbose),
        Command::Captures(args) => commands::captures::run(args, cli.verbose),
    };
    if let Err(e) = result {
        eprintln!("tson: error: {e}");
        std::process::exit(e.exit_code());
    }
}
