//! `tson`: the command line over the tson engine. Each subcommand is a thin layer in
//! `commands/`; errors carry their context up to `main`, which prints them once and picks the exit
//! code (2 for usage and input errors, 3 for warnings under `--strict`, 1 for everything else).

mod backend;
mod commands;
mod error;
mod examples;
mod figures;
mod format;
mod interrupt;
mod report_page;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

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
    Export(commands::export::ExportArgs),
    View(commands::view::ViewArgs),
    Demo(commands::demo::DemoArgs),
    Bench(commands::bench::BenchArgs),
    Kernel(commands::kernel::KernelArgs),
    Captures(commands::captures::CapturesArgs),
}

/// The command line, each subcommand's long help ending with its examples.
fn command() -> clap::Command {
    examples::attach(Cli::command())
}

fn parse() -> Cli {
    Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit())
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
    let cli = parse();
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
        Command::Export(args) => commands::export::run(args, cli.verbose),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every subcommand at every depth, as (path after `tson`, command).
    fn subcommands() -> Vec<(String, clap::Command)> {
        fn walk(c: &clap::Command, path: &str, out: &mut Vec<(String, clap::Command)>) {
            for sub in c.get_subcommands().filter(|s| s.get_name() != "help") {
                let here =
                    if path.is_empty() { sub.get_name().to_string() } else { format!("{path} {}", sub.get_name()) };
                out.push((here.clone(), sub.clone()));
                walk(sub, &here, out);
            }
        }
        let mut out = Vec::new();
        let mut root = command();
        root.build();
        walk(&root, "", &mut out);
        out
    }

    #[test]
    fn every_option_and_subcommand_says_what_it_is() {
        let mut root = command();
        root.build();
        let mut empty = Vec::new();
        let mut commands = vec![(String::new(), root)];
        commands.extend(subcommands());
        for (path, c) in &commands {
            if !path.is_empty() && c.get_about().is_none_or(|a| a.to_string().trim().is_empty()) {
                empty.push(format!("tson {path} (the subcommand)"));
            }
            for arg in c.get_arguments().filter(|a| !matches!(a.get_id().as_str(), "help" | "version")) {
                if arg.get_help().is_none_or(|h| h.to_string().trim().is_empty()) {
                    let name =
                        arg.get_long().map_or_else(|| arg.get_id().to_string().to_uppercase(), |l| format!("--{l}"));
                    empty.push(format!("tson {path} {name}"));
                }
            }
        }
        assert!(empty.is_empty(), "no help for:\n{}", empty.join("\n"));
    }

    /// The subcommand path a parsed command line reaches.
    fn reached(matches: &clap::ArgMatches) -> String {
        let mut path = Vec::new();
        let mut at = matches;
        while let Some((name, sub)) = at.subcommand() {
            path.push(name.to_string());
            at = sub;
        }
        path.join(" ")
    }

    #[test]
    fn every_subcommand_ends_its_long_help_with_examples_that_parse() {
        let paths: Vec<String> = subcommands().into_iter().map(|(p, _)| p).collect();
        for (path, _) in examples::EXAMPLES {
            assert!(paths.iter().any(|p| p == path), "examples for `tson {path}`, which is no subcommand");
        }
        for (path, mut c) in subcommands() {
            let Some((_, examples)) = examples::EXAMPLES.iter().find(|(p, _)| *p == path) else {
                panic!("`tson {path}` has no examples in src/examples.rs")
            };
            assert!((1..=2).contains(&examples.len()), "`tson {path}`: {} examples", examples.len());
            let help = c.render_long_help().to_string();
            assert!(help.trim_end().ends_with(&examples::help_text(examples)), "`tson {path} --help` ends:\n{help}");
            for example in *examples {
                let words = examples::words(example);
                assert_eq!(words[0], "tson", "{example}");
                let matches = command().try_get_matches_from(&words).unwrap_or_else(|e| panic!("{example}: {e}"));
                let at = reached(&matches);
                assert!(at == path || at.starts_with(&format!("{path} ")), "{example} reaches `tson {at}`");
                Cli::from_arg_matches(&matches).unwrap_or_else(|e| panic!("{example}: {e}"));
            }
        }
    }
}
