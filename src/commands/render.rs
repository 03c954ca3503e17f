//! `vkmlt render`: a headless render to OpenEXR (and optionally PNG).

use super::common::{check_seconds, si, Budget, Driver, IntegratorArg, MltArgs, SceneArgs, Session};
use anyhow::{bail, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vkmlt::film::{Image, ToneCurve};
use vkmlt::integrator::Integrator;

/// Samples (pt) or mutations (mlt) per pixel when neither a count nor --time is given.
const DEFAULT_PER_PIXEL: u32 = 64;

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output OpenEXR file (linear RGB, float32).
    #[arg(short, long)]
    pub output: PathBuf,
    #[arg(long, value_enum, default_value = "pt")]
    pub integrator: IntegratorArg,
    /// Samples per pixel (pt) [default: 64].
    #[arg(long, conflicts_with_all = ["time", "mutations_per_pixel"], allow_negative_numbers = true)]
    pub spp: Option<u32>,
    /// Mutations per pixel (mlt): chains x iterations / pixels [default: 64].
    #[arg(long, conflicts_with = "time", allow_negative_numbers = true)]
    pub mutations_per_pixel: Option<u32>,
    /// Render for this many seconds instead of a fixed sample count.
    #[arg(long, allow_negative_numbers = true)]
    pub time: Option<f64>,
    #[command(flatten)]
    pub mlt: MltArgs,
    /// Metropolis chains run in parallel [default: 65536 on a GPU, 16384 on a CPU device].
    #[arg(long, allow_negative_numbers = true)]
    pub chains: Option<u32>,
    /// Also write an sRGB PNG preview.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Exposure of the PNG preview, in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Tone curve of the PNG preview.
    #[arg(long, value_enum, default_value = "linear")]
    pub tonemap: ToneCurve,
    /// Write the image so far (atomically) every this many seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub checkpoint: Option<f64>,
    /// No progress bar and no summary line.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: RenderArgs) -> Result<()> {
    check_seconds("--time", args.time)?;
    check_seconds("--checkpoint", args.checkpoint)?;
    let mlt = args.integrator == IntegratorArg::Mlt;
    if !mlt && args.mutations_per_pixel.is_some() {
        bail!("--mutations-per-pixel is for --integrator mlt; the path tracer takes --spp");
    }
    if mlt && args.spp.is_some() {
        bail!("--spp is for --integrator pt; Metropolis takes --mutations-per-pixel");
    }
    let per_pixel = args.spp.or(args.mutations_per_pixel).unwrap_or(DEFAULT_PER_PIXEL);
    if args.time.is_none() && per_pixel == 0 {
        bail!("the sample count (--spp or --mutations-per-pixel) must be at least 1");
    }
    // Checked before the scene loads (the bootstrap's default depends on the image size).
    args.mlt.check(args.chains)?;
    let outputs = [("-o", Some(args.output.as_path())), ("--png", args.png.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene], &outputs)?;
    let session = Session::open(&args.scene)?;
    let mlt_settings = session.mlt_settings(&args.mlt, args.chains)?;
    let (width, height, pixels) = (session.width, session.height, session.pixels());
    let start = Instant::now();
    let mut integrator = session.integrator(args.integrator, &mlt_settings)?;
    if let Integrator::Mlt(m) = &integrator {
        if m.b == 0.0 {
            eprintln!("note: the bootstrap found no light (b = 0): the image is black");
        }
    }
    // Steps: samples per pixel (pt) or iterations per chain (mlt).
    let budget = match args.time {
        Some(t) => Budget::Seconds(t),
        None => Budget::Steps((per_pixel as u64 * pixels).div_ceil(integrator.paths_per_step(pixels)).max(1)),
    };
    let metadata = |integrator: &Integrator, seconds: f64| {
        session.metadata(&args.scene, args.scene.max_depth, seconds, integrator)
    };

    let progress = progress_bar(&args, budget);
    let mut driver = Driver::new();
    let mut last_checkpoint = Instant::now();
    while driver.pass(&mut integrator, budget)? {
        let paths = integrator.steps() * integrator.paths_per_step(pixels);
        progress.set_message(format!("{} paths/s", si(paths as f64 / driver.seconds)));
        progress.set_position(match budget {
            Budget::Seconds(t) => (driver.seconds.min(t) * 1000.0) as u64,
            Budget::Steps(_) => integrator.steps(),
        });
        if let Some(c) = args.checkpoint {
            if last_checkpoint.elapsed().as_secs_f64() >= c {
                write_outputs(&args, &integrator.image()?, &metadata(&integrator, start.elapsed().as_secs_f64())?)?;
                last_checkpoint = Instant::now();
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    progress.finish_and_clear();
    write_outputs(&args, &integrator.image()?, &metadata(&integrator, seconds)?)?;
    if !session.scene.has_light() {
        eprintln!("note: the scene has no light, so the image is black");
    }
    let guarded = integrator.guarded();
    if guarded > 0 {
        eprintln!("warning: {guarded} paths had a NaN, infinite or negative radiance and were dropped");
    }
    if !args.quiet {
        let paths = (integrator.steps() * integrator.paths_per_step(pixels)) as f64;
        let rays = si(integrator.rays() as f64 / seconds);
        let rate = si(paths / driver.seconds);
        match &integrator {
            Integrator::Pt(p) => println!(
                "{} spp ({} samples) at {width}x{height} in {seconds:.2} s: {rate} samples/s, {rays} rays/s, {guarded} guarded",
                p.stats.samples,
                si(paths),
            ),
            Integrator::Mlt(m) => {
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
    }
    Ok(())
}

/// Writes the EXR and, if asked, the PNG; each file whole or not at all.
fn write_outputs(args: &RenderArgs, image: &Image, metadata: &[(String, String)]) -> Result<()> {
    image.write_exr(&args.output, metadata)?;
    if let Some(png) = &args.png {
        image.write_png(png, args.exposure, args.tonemap)?;
    }
    Ok(())
}

fn progress_bar(args: &RenderArgs, budget: Budget) -> ProgressBar {
    if args.quiet {
        return ProgressBar::hidden();
    }
    let (len, unit) = match budget {
        Budget::Seconds(t) => ((t * 1000.0) as u64, "ms"),
        Budget::Steps(n) => (n, if args.integrator == IntegratorArg::Mlt { "iterations" } else { "spp" }),
    };
    let bar = ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{msg}}  ETA {{eta}}");
    bar.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}
