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
    /// Put the partial EXRs of a sharded render (`render --shard I/N`) together into one image.
    Merge(commands::merge::MergeArgs),
    /// List Vulkan devices; with a scene, its statistics, BVH build figures and features.
    Info(commands::info::InfoArgs),
    /// Error against a reference over time, for each integrator, as a table, CSV and plot.
    Bench(commands::bench::BenchArgs),
    /// Metropolis throughput and error against the number of chains.
    Scale(commands::scale::ScaleArgs),
    /// Put the CSV tables of several `scale` runs (e.g. Slurm array tasks) into one, with its plot.
    ScaleMerge(commands::scale::ScaleMergeArgs),
    /// Open a window that shows the render converge, with its controls.
    View(commands::view::ViewArgs),
    /// Print a shell completion script (e.g. `vkmlt completions bash > /etc/bash_completion.d/vkmlt`).
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => commands::render::run(args),
        Command::Merge(args) => commands::merge::run(args),
        Command::Info(args) => commands::info::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Scale(args) => commands::scale::run(args),
        Command::ScaleMerge(args) => commands::scale::run_merge(args),
        Command::View(args) => commands::view::run(args),
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut <Cli as clap::CommandFactory>::command(),
                "vkmlt",
                &mut std::io::stdout(),
            );
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", vkmlt::format::error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod readme {
    //! README.md must stay true to the command line: its synopsis lists exactly each command's
    //! options, and every command line it shows parses.
    use super::Cli;
    use clap::{CommandFactory, Parser};
    use std::collections::BTreeSet;

    const README: &str = include_str!("../README.md");

    /// The synopsis block's entries: the subcommand and the long options it names (`-o` is
    /// `--output`; NAME_OPTIONS stands for the options its own definition lists).
    fn synopsis() -> Vec<(String, BTreeSet<String>)> {
        let block = README.split("## Commands").nth(1).and_then(|s| s.split("```").nth(1)).expect("a synopsis block");
        let flags_of = |line: &str| -> BTreeSet<String> {
            line.split(|c: char| c.is_whitespace() || "[]|".contains(c))
                .filter_map(|w| match w {
                    "-o" => Some("--output".to_string()),
                    w if w.starts_with("--") => Some(w.to_string()),
                    _ => None,
                })
                .collect()
        };
        // The block ends with the definitions of the option groups ("  NAME_OPTIONS: ...", each
        // of which may span lines), starting with SCENE_OPTIONS.
        let start = block.find("  SCENE_OPTIONS:").expect("a SCENE_OPTIONS line");
        let (commands, definitions) = block.split_at(start);
        let mut groups: Vec<(String, BTreeSet<String>)> = Vec::new();
        for line in definitions.lines() {
            if let Some((name, rest)) = line.trim_start().split_once("_OPTIONS:") {
                groups.push((format!("{name}_OPTIONS"), BTreeSet::new()));
                groups.last_mut().unwrap().1.extend(flags_of(rest));
            } else if let Some((_, flags)) = groups.last_mut() {
                flags.extend(flags_of(line));
            }
        }
        let mut entries: Vec<(String, BTreeSet<String>)> = Vec::new();
        for line in commands.lines() {
            let mut words = line.split_whitespace();
            if line.starts_with("vkmlt ") {
                words.next();
                let name = words.next().unwrap_or_default().to_string();
                // A command shown in two forms (bench) lists its options over both.
                let entry = match entries.iter().position(|(n, _)| *n == name) {
                    Some(i) => entries.remove(i),
                    None => (name, BTreeSet::new()),
                };
                entries.push(entry);
            }
            let Some((_, flags)) = entries.last_mut() else { continue };
            flags.extend(flags_of(line));
            for (name, group) in &groups {
                if line.split(|c: char| c.is_whitespace() || "[]".contains(c)).any(|w| w == name) {
                    flags.extend(group.iter().cloned());
                }
            }
        }
        entries
    }

    #[test]
    fn the_synopsis_lists_every_option_of_every_command() {
        let entries = synopsis();
        for cmd in Cli::command().get_subcommands() {
            let name = cmd.get_name();
            let listed = entries
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, f)| f.clone())
                .unwrap_or_else(|| panic!("README's synopsis has no `vkmlt {name}`"));
            let actual: BTreeSet<String> = cmd
                .get_arguments()
                .filter_map(|a| a.get_long())
                .filter(|l| *l != "help" && *l != "version")
                .map(|l| format!("--{l}"))
                .collect();
            assert_eq!(listed, actual, "README's synopsis of `vkmlt {name}` (left) against its options (right)");
        }
    }

    #[test]
    fn every_command_line_shown_parses() {
        let mut checked = 0;
        for line in README.lines() {
            for part in line.split("&&") {
                let Some((_, args)) = part.split_once("cargo run --release -- ") else { continue };
                // In prose the command ends at its closing backtick.
                let args = args.split('`').next().unwrap_or_default();
                let args: Vec<&str> = args.split_whitespace().collect();
                let parsed = Cli::try_parse_from(std::iter::once("vkmlt").chain(args.iter().copied()));
                assert!(parsed.is_ok(), "README: `vkmlt {}` does not parse: {}", args.join(" "), parsed.err().unwrap());
                checked += 1;
            }
        }
        assert!(checked >= 2, "README shows the render and view commands");
    }
}
