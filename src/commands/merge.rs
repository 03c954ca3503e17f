//! `vkmlt merge`: the partial EXRs of a sharded render (`vkmlt render --shard I/N`) put back
//! together into the image one render would have made (src/shard.rs says how exactly).

use anyhow::Result;
use clap::Args;
use std::path::{Path, PathBuf};
use vkmlt::film::ToneCurve;
use vkmlt::output::Format;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The partial EXRs, in any order (each written by `vkmlt render --shard I/N`).
    #[arg(required = true)]
    pub partials: Vec<PathBuf>,
    /// The merged OpenEXR image (linear RGB, float32).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Merge the shards that are there when some are missing (the image then holds their work
    /// alone; the header lists the missing ones).
    #[arg(long)]
    pub allow_partial: bool,
    /// Also write an sRGB PNG preview (linear tone curve) to FILE.
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// No summary.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: MergeArgs) -> Result<()> {
    let inputs: Vec<&Path> = args.partials.iter().map(PathBuf::as_path).collect();
    vkmlt::output::check_outputs(
        &inputs,
        &[("-o", Format::Exr, Some(&args.output)), ("--png", Format::Png, args.png.as_deref())],
    )?;
    let merged = vkmlt::shard::merge(&args.partials, args.allow_partial)?;
    merged.image.write_exr(&args.output, &merged.metadata)?;
    if let Some(png) = &args.png {
        merged.image.write_png(png, 0.0, ToneCurve::Linear)?;
    }
    if !merged.missing.is_empty() {
        let list: Vec<String> = merged.missing.iter().map(|i| i.to_string()).collect();
        eprintln!("warning: shards {} are missing: the image holds the others' work alone", list.join(", "));
    }
    if !args.quiet {
        let get = |key: &str| merged.metadata.iter().find(|(k, _)| k == key).map_or("?", |(_, v)| v.as_str());
        println!(
            "merged {} shards of a {} render ({}x{}) into {}",
            get("merged_shards"),
            get("integrator"),
            merged.image.width,
            merged.image.height,
            args.output.display()
        );
    }
    Ok(())
}
