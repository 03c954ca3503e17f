//! The `vkmlt` command line.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "vkmlt", version, about = "Metropolis light transport on Vulkan compute")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a glTF scene to an OpenEXR image.
    Render(commands::render::RenderArgs),
    /// List Vulkan devices; with a scene, its statistics, BVH build figures and features.
    Info(commands::info::InfoArgs),
    /// Error against a reference over time, for each integrator, as a table, CSV and plot.
    Bench(commands::bench::BenchArgs),
    /// Metropolis throughput and error against the number of chains.
    Scale(commands::scale::ScaleArgs),
    /// Open a window that shows the render converge, with its controls.
    View(commands::view::ViewArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => commands::render::run(args),
        Command::Info(args) => commands::info::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Scale(args) => commands::scale::run(args),
        Command::View(args) => commands::view::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", vkmlt::format::error_chain(&e));
            ExitCode::FAILURE
        }
    }
}
