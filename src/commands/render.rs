//! `vkmlt render`: a headless render to OpenEXR (and optionally PNG).

use super::common::{check_seconds, si, Budget, Driver, MltArgs, SceneArgs, Session};
use super::progress::{Phase, Progress};
use anyhow::{bail, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vkmlt::film::{Image, ToneCurve};
use vkmlt::integrator::{Integrator, IntegratorKind};
use vkmlt::mlt::{MltSampler, MltSettings};
use vkmlt::output::Format;
use vkmlt::shard::{Partial, Shard};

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
    /// included) instead of a fixed sample count. Metropolis cuts its default bootstrap to a
    /// quarter of the time left when it starts, and skips a restart that could not end in time.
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
    /// Render shard I of N (0 <= I < N): its share of the samples per pixel (pt, bdpt) or of the
    /// chains and the bootstrap (mlt), written as a partial EXR that `vkmlt merge` puts together
    /// with the others. Needs a fixed count (--spp or --mutations-per-pixel), not --time.
    #[arg(long, value_name = "I/N", value_parser = Shard::parse, conflicts_with = "time")]
    pub shard: Option<Shard>,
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
    let outputs = [("-o", Format::Exr, Some(exr.as_path())), ("--png", Format::Png, png.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene], &outputs)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    if !mlt {
        shard.check_split(per_pixel as u64, "samples per pixel").map_err(anyhow::Error::msg)?;
    }
    // --time is the wall time of the whole render, loading and set-up included.
    let start = Instant::now();
    let prefix = args.shard.map_or(String::new(), |s| format!("shard {}: ", s.label()));
    let mut progress = Progress::new(args.quiet).with_prefix(prefix.clone());
    progress.phase(Phase::Loading);
    let mut session = Session::open(&args.scene)?;
    let total_settings = session.mlt_settings(&args.mlt, args.chains)?;
    let pixels = session.pixels();
    // This shard's part: pt and bdpt its samples per pixel, Metropolis its chains and bootstrap
    // (with its own seed) for as many iterations as the whole render's chains run.
    let (first_sample, end_sample) = shard.range(per_pixel as u64);
    let mlt_settings = match mlt {
        true => shard.mlt_settings(&total_settings).map_err(anyhow::Error::msg)?,
        false => total_settings.clone(),
    };
    if mlt {
        session.frame.seed = shard.seed(session.frame.seed);
    }
    let (width, height) = (session.width, session.height);
    let deadline = args.time.map(|t| start + Duration::from_secs_f64(t));
    let mut integrator =
        session.start_integrator(args.integrator, &mlt_settings, deadline, &mut |p| progress.phase(p))?;
    if let Some(pixel_integrator) = integrator.as_pixel_integrator_mut() {
        pixel_integrator.start_at_sample(first_sample as u32);
    }
    if let Some(m) = integrator.as_metropolis().filter(|m| m.b == 0.0) {
        // With light in the scene, a bootstrap too small to find it (or a sampler that cannot).
        let hint = match (session.scene.has_light(), mlt_settings.sampler) {
            (false, _) => String::new(),
            (true, MltSampler::Path) => format!(" ({UNREACHED_LIGHT}; --sampler bdpt can)"),
            (true, MltSampler::Bdpt) => " (a larger --bootstrap may find it)".into(),
        };
        let n = m.bootstrap_paths();
        let paths = if n == 1 { "its one path".to_string() } else { format!("its {n} paths") };
        eprintln!("{prefix}note: the bootstrap found no light in {paths} (b = 0): the image is black{hint}");
    }
    // Steps: samples per pixel (pt) or iterations per chain (mlt). A time budget leaves at
    // least one step after the set-up.
    let total_steps = match mlt {
        true => (per_pixel as u64 * pixels).div_ceil(total_settings.chains as u64).max(1),
        false => end_sample - first_sample,
    };
    let budget = match args.time {
        Some(t) => Budget::Seconds((t - start.elapsed().as_secs_f64()).max(1e-9)),
        None => Budget::Steps(total_steps),
    };
    let shard_settings = partial_settings(&args, &session, &total_settings, per_pixel);
    let outputs =
        Outputs { exr: &exr, png: png.as_deref(), args: &args, shard_settings: &shard_settings, width, height };
    let metadata = |integrator: &Integrator, seconds: f64| {
        session.metadata(&args.scene, args.scene.max_depth, seconds, integrator)
    };
    let unit = if mlt { "mutations" } else { "samples" };
    let mut driver = Driver::new();
    // Rates are over the steps' time, so they count the rays traced in it (not the bootstrap's).
    let rays_before_steps = integrator.rays();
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
                let of = (total_steps * integrator.paths_per_step(pixels)) as f64 / pixels as f64;
                let fraction = integrator.steps() as f64 / total_steps as f64;
                (fraction, format!("{per_pixel_done:.1}/{of:.0} {unit} per pixel, {rate}"))
            }
        };
        progress.render(fraction, &status);
        if let Some(c) = args.checkpoint {
            if last_checkpoint.elapsed().as_secs_f64() >= c {
                outputs.write(&integrator, metadata(&integrator, start.elapsed().as_secs_f64())?)?;
                last_checkpoint = Instant::now();
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    progress.finish();
    let image = outputs.write(&integrator, metadata(&integrator, seconds)?)?;
    if !session.scene.has_light() {
        eprintln!("{prefix}note: the scene has no light, so the image is black");
    } else if args.integrator == IntegratorKind::Pt && image.pixels.iter().all(|p| *p == [0.0; 3]) {
        eprintln!(
            "{prefix}note: no sample reached a light, so the image is black ({UNREACHED_LIGHT}; bdpt and mlt can)"
        );
    }
    let guarded = integrator.guarded();
    if guarded > 0 {
        eprintln!("{prefix}warning: {guarded} paths had a NaN, infinite or negative radiance and were dropped");
    }
    if !args.quiet {
        let paths = (integrator.steps() * integrator.paths_per_step(pixels)) as f64;
        let rays = si((integrator.rays() - rays_before_steps) as f64 / driver.seconds);
        let rate = si(paths / driver.seconds);
        match integrator.as_metropolis() {
            None => println!(
                "{prefix}{} {} spp ({} samples) at {width}x{height} in {seconds:.2} s: {rate} samples/s, {rays} rays/s, {guarded} guarded",
                integrator.name(),
                integrator.steps(),
                si(paths),
            ),
            Some(m) => {
                // Without light the chains' one step traces nothing: a rate would be of nothing.
                let rates = if m.b == 0.0 {
                    "no path traced (b = 0)".to_string()
                } else {
                    format!("{rate} mutations/s, {rays} rays/s")
                };
                println!(
                    "{prefix}{} mutations ({} chains x {}) at {width}x{height} in {seconds:.2} s (bootstraps of {} paths, \
                     {} restarts: {:.2} s): {rates}, {guarded} guarded",
                    si(paths),
                    m.chain_count,
                    m.stats.iterations,
                    si(m.bootstrap_paths() as f64),
                    m.stats.restarts,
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
        println!("{prefix}wrote {}", written.join(", "));
    }
    Ok(())
}

/// Why a scene with light can come out black for the path sampler.
const UNREACHED_LIGHT: &str =
    "the path sampler cannot reach lights that only smooth glass or mirrors let through, such as a point light inside glass";

/// What every shard of one render must share, recorded in each partial for `vkmlt merge`.
fn partial_settings(args: &RenderArgs, session: &Session, mlt: &MltSettings, per_pixel: u32) -> Vec<(String, String)> {
    let f = &session.frame;
    let mut out: Vec<(String, String)> = vec![
        ("scene_hash".into(), format!("{:016x}", session.scene.content_hash)),
        ("integrator".into(), args.integrator.name().into()),
        ("width".into(), session.width.to_string()),
        ("height".into(), session.height.to_string()),
        ("max_depth".into(), f.max_depth.to_string()),
        ("rr_depth".into(), f.rr_depth.to_string()),
        ("seed".into(), args.scene.seed.to_string()),
        ("per_pixel".into(), per_pixel.to_string()),
        ("camera".into(), args.scene.camera.clone().unwrap_or_default()),
        ("kernel_features".into(), session.features.describe()),
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
    ];
    out.extend(session.pose());
    if args.integrator == IntegratorKind::Mlt {
        out.push(("mlt".into(), format!("{mlt:?}")));
    }
    out
}

/// Where a render's image goes: the EXR (a partial one for a shard) and, if asked, the PNG;
/// each file whole or not at all.
struct Outputs<'a> {
    exr: &'a Path,
    png: Option<&'a Path>,
    args: &'a RenderArgs,
    shard_settings: &'a [(String, String)],
    width: u32,
    height: u32,
}

impl Outputs<'_> {
    /// Writes the image and returns it.
    fn write(&self, integrator: &Integrator, metadata: Vec<(String, String)>) -> Result<Image> {
        let image = match self.args.shard {
            None => {
                let image = integrator.image()?;
                image.write_exr(self.exr, &metadata)?;
                image
            }
            Some(shard) => {
                let film = integrator.partial_film()?;
                let (width, height) = (self.width, self.height);
                let settings = self.shard_settings.to_vec();
                let partial = Partial { shard, width, height, film, settings, metadata };
                partial.write(self.exr)?;
                partial.film.image(width, height)
            }
        };
        if let Some(png) = self.png {
            image.write_png(png, self.args.exposure, self.args.tonemap)?;
        }
        Ok(image)
    }
}
