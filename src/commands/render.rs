//! `vkmlt render`: a headless render to OpenEXR (and optionally PNG).

use super::common::{check_seconds, si, Budget, Driver, MltArgs, SceneArgs, Session};
use super::progress::{Phase, Progress};
use anyhow::{bail, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vkmlt::film::{Image, ToneCurve};
use vkmlt::integrator::{Integrator, IntegratorKind};

/// Samples (pt) or mutations (mlt) per pixel when neither a count nor --time is given.
const DEFAULT_PER_PIXEL: u32 = 64;

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output OpenEXR file (linear RGB, float32) [default: SCENE_STEM.exr in the working
    /// directory].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "pt")]
    pub integrator: IntegratorKind,
    /// Samples per pixel (pt, bdpt) [default: 64].
    #[arg(long, conflicts_with_all = ["time", "mutations_per_pixel"], allow_negative_numbers = true)]
    pub spp: Option<u32>,
    /// Mutations per pixel (mlt): chains x iterations / pixels [default: 64].
    #[arg(long, conflicts_with = "time", allow_negative_numbers = true)]
    pub mutations_per_pixel: Option<u32>,
    /// Render for this many seconds of wall time (loading, kernel compilation and the bootstrap
    /// included) instead of a fixed sample count.
    #[arg(long, allow_negative_numbers = true)]
    pub time: Option<f64>,
    #[command(flatten)]
    pub mlt: MltArgs,
    /// Metropolis chains run in parallel [default: 65536 on a GPU, 16384 on a CPU device].
    #[arg(long, allow_negative_numbers = true)]
    pub chains: Option<u32>,
    /// Also write an sRGB PNG preview, to FILE or, without a value, beside the EXR.
    #[arg(long, value_name = "FILE", num_args = 0..=1)]
    pub png: Option<Option<PathBuf>>,
    /// Exposure of the PNG preview, in stops (factor 2^STOPS).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Tone curve of the PNG preview.
    #[arg(long, value_enum, default_value = "linear")]
    pub tonemap: ToneCurve,
    /// Write the image so far (atomically) every this many seconds (wall time).
    #[arg(long, allow_negative_numbers = true)]
    pub checkpoint: Option<f64>,
    /// No progress, no summary and no list of the files written.
    #[arg(long)]
    pub quiet: bool,
}

/// `-o`, or SCENE_STEM.exr in the working directory.
fn output_path(args: &RenderArgs) -> PathBuf {
    args.output.clone().unwrap_or_else(|| {
        let stem = args.scene.scene.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "render".into());
        PathBuf::from(stem).with_extension("exr")
    })
}

/// `--png FILE`, or with `--png` alone the EXR's name with .png.
fn png_path(args: &RenderArgs, exr: &Path) -> Option<PathBuf> {
    args.png.as_ref().map(|p| p.clone().unwrap_or_else(|| exr.with_extension("png")))
}

pub fn run(args: RenderArgs) -> Result<()> {
    check_seconds("--time", args.time)?;
    check_seconds("--checkpoint", args.checkpoint)?;
    let mlt = args.integrator == IntegratorKind::Mlt;
    if !mlt && args.mutations_per_pixel.is_some() {
        bail!("--mutations-per-pixel is for --integrator mlt; pt and bdpt take --spp");
    }
    if mlt && args.spp.is_some() {
        bail!("--spp is for --integrator pt or bdpt; Metropolis takes --mutations-per-pixel");
    }
    let per_pixel = args.spp.or(args.mutations_per_pixel).unwrap_or(DEFAULT_PER_PIXEL);
    if args.time.is_none() && per_pixel == 0 {
        bail!("the sample count (--spp or --mutations-per-pixel) must be at least 1");
    }
    // Checked before the scene loads (the bootstrap's default depends on the image size).
    args.mlt.check(args.chains)?;
    let exr = output_path(&args);
    let png = png_path(&args, &exr);
    let outputs = [("-o", Some(exr.as_path())), ("--png", png.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene], &outputs)?;
    // --time is the wall time of the whole render, loading and set-up included.
    let start = Instant::now();
    let mut progress = Progress::new(args.quiet);
    progress.phase(Phase::Loading);
    let session = Session::open(&args.scene)?;
    let mlt_settings = session.mlt_settings(&args.mlt, args.chains)?;
    let (width, height, pixels) = (session.width, session.height, session.pixels());
    let mut integrator = session.start_integrator(args.integrator, &mlt_settings, &mut |p| progress.phase(p))?;
    if let Some(m) = integrator.as_metropolis() {
        if m.b == 0.0 {
            eprintln!("note: the bootstrap found no light (b = 0): the image is black");
        }
    }
    // Steps: samples per pixel (pt) or iterations per chain (mlt). A time budget leaves at
    // least one step after the set-up.
    let budget = match args.time {
        Some(t) => Budget::Seconds((t - start.elapsed().as_secs_f64()).max(1e-9)),
        None => Budget::Steps((per_pixel as u64 * pixels).div_ceil(integrator.paths_per_step(pixels)).max(1)),
    };
    let metadata = |integrator: &Integrator, seconds: f64| {
        session.metadata(&args.scene, args.scene.max_depth, seconds, integrator)
    };
    let unit = if mlt { "mutations" } else { "samples" };
    let mut driver = Driver::new();
    let mut last_checkpoint = Instant::now();
    while driver.pass(&mut integrator, budget)? {
        let paths = integrator.steps() * integrator.paths_per_step(pixels);
        let per_pixel_done = paths as f64 / pixels as f64;
        let rate = format!("{} {unit}/s", si(paths as f64 / driver.seconds));
        let (fraction, status) = match args.time {
            Some(t) => {
                let elapsed = start.elapsed().as_secs_f64();
                (elapsed / t, format!("{elapsed:.1}/{t} s, {per_pixel_done:.1} {unit} per pixel, {rate}"))
            }
            None => {
                (per_pixel_done / per_pixel as f64, format!("{per_pixel_done:.1}/{per_pixel} {unit} per pixel, {rate}"))
            }
        };
        progress.render(fraction, &status);
        if let Some(c) = args.checkpoint {
            if last_checkpoint.elapsed().as_secs_f64() >= c {
                let meta = metadata(&integrator, start.elapsed().as_secs_f64())?;
                write_outputs(&exr, png.as_deref(), &args, &integrator.image()?, &meta)?;
                last_checkpoint = Instant::now();
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    progress.finish();
    write_outputs(&exr, png.as_deref(), &args, &integrator.image()?, &metadata(&integrator, seconds)?)?;
    if !session.scene.has_light() {
        eprintln!("note: the scene has no light, so the image is black");
    }
    let guarded = integrator.guarded();
    if guarded > 0 {
        eprintln!("warning: {guarded} paths had a NaN, infinite or negative radiance and were dropped");
    }
    if !args.quiet {
        let paths = (integrator.steps() * integrator.paths_per_step(pixels)) as f64;
        let rays = si(integrator.rays() as f64 / driver.seconds);
        let rate = si(paths / driver.seconds);
        match integrator.as_metropolis() {
            None => println!(
                "{} {} spp ({} samples) at {width}x{height} in {seconds:.2} s: {rate} samples/s, {rays} rays/s, {guarded} guarded",
                integrator.name(),
                integrator.steps(),
                si(paths),
            ),
            Some(m) => {
                println!(
                    "{} mutations ({} chains x {}) at {width}x{height} in {seconds:.2} s (bootstrap {:.2} s): \
                     {rate} mutations/s, {rays} rays/s, {guarded} guarded",
                    si(paths),
                    m.chain_count,
                    m.stats.iterations,
                    m.stats.bootstrap_seconds,
                );
                println!("{}", m.diagnostics()?.report());
                println!(
                    "chain state: {} bytes/chain ({} MiB)",
                    m.bytes_per_chain(),
                    (m.bytes_per_chain() * m.chain_count as u64) >> 20
                );
            }
        }
        let written: Vec<String> = std::iter::once(&exr).chain(png.as_ref()).map(|p| p.display().to_string()).collect();
        println!("wrote {}", written.join(", "));
    }
    Ok(())
}

/// Writes the EXR and, if asked, the PNG; each file whole or not at all.
fn write_outputs(
    exr: &Path,
    png: Option<&Path>,
    args: &RenderArgs,
    image: &Image,
    metadata: &[(String, String)],
) -> Result<()> {
    image.write_exr(exr, metadata)?;
    if let Some(png) = png {
        image.write_png(png, args.exposure, args.tonemap)?;
    }
    Ok(())
}
