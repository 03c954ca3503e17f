//! `vkmlt render`: a headless render to OpenEXR (and optionally PNG).

use anyhow::{bail, Context as _, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vkmlt::film::Image;
use vkmlt::gpu::{Context, DeviceChoice};
use vkmlt::integrator::Integrator;
use vkmlt::mlt::{settings, MltSettings};
use vkmlt::scene::{self, LoadOptions};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// Samples (pt) or mutations (mlt) per pixel when neither a count nor --time is given.
const DEFAULT_PER_PIXEL: u32 = 64;

fn parse_pair(s: &str) -> Result<(f32, f32), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected LO,HI, got '{s}'"))?;
    let parse = |x: &str| x.trim().parse::<f32>().map_err(|e| format!("'{x}': {e}"));
    Ok((parse(a)?, parse(b)?))
}
/// Passes are sized to take about this long, so progress and --time stay responsive.
const TARGET_PASS_SECONDS: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum IntegratorArg {
    /// Path tracing with light sampling and multiple importance sampling.
    Pt,
    /// Primary-sample-space Metropolis light transport, many chains in parallel.
    Mlt,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RussianRoulette {
    On,
    Off,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The glTF 2.0 scene (.gltf or .glb).
    pub scene: PathBuf,
    /// Output OpenEXR file (linear RGB, float32).
    #[arg(short, long)]
    pub output: PathBuf,
    #[arg(long, value_enum, default_value = "pt")]
    pub integrator: IntegratorArg,
    /// Samples per pixel (pt) [default: 64].
    #[arg(long, conflicts_with_all = ["time", "mutations_per_pixel"])]
    pub spp: Option<u32>,
    /// Mutations per pixel (mlt): chains x iterations / pixels [default: 64].
    #[arg(long, conflicts_with = "time")]
    pub mutations_per_pixel: Option<u32>,
    /// Render for this many seconds instead of a fixed sample count.
    #[arg(long)]
    pub time: Option<f64>,
    /// Image width in pixels [default: from the camera's aspect, 512 on the long side].
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    pub height: Option<u32>,
    /// Most path segments, the camera segment included (1: emitters only; 2: direct lighting).
    #[arg(long, default_value_t = scene_gpu::DEFAULT_MAX_DEPTH)]
    pub max_depth: u32,
    /// Russian roulette on paths longer than --rr-depth segments.
    #[arg(long, value_enum, default_value = "on")]
    pub rr: RussianRoulette,
    /// Path length (segments) from which Russian roulette applies.
    #[arg(long, default_value_t = scene_gpu::DEFAULT_RR_DEPTH)]
    pub rr_depth: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// Vulkan device: an index or part of its name (see `vkmlt info`); env VKMLT_DEVICE.
    #[arg(long)]
    pub device: Option<String>,
    /// Camera to render, by name [default: the first one].
    #[arg(long)]
    pub camera: Option<String>,
    /// Also write an sRGB PNG preview.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Exposure of the PNG preview, in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Metropolis chains run in parallel.
    #[arg(long, default_value_t = settings::DEFAULT_CHAINS)]
    pub chains: u32,
    /// Probability of a large step (fresh samples) per mutation.
    #[arg(long, default_value_t = settings::DEFAULT_LARGE_STEP, allow_negative_numbers = true)]
    pub large_step: f32,
    /// Kelemen's small-step sizes LO,HI (exponentially distributed between them).
    #[arg(long, value_parser = parse_pair, default_value = "0.0009765625,0.015625")]
    pub mutation_size: (f32, f32),
    /// Independent paths that estimate b and seed the chains.
    #[arg(long, default_value_t = settings::DEFAULT_BOOTSTRAP)]
    pub bootstrap: u32,
    /// Path segments whose primary samples each chain stores (later ones are drawn fresh for
    /// every proposal); bounds the memory per chain.
    #[arg(long, default_value_t = settings::DEFAULT_STATE_DEPTH)]
    pub state_depth: u32,
    /// Write the image so far (atomically) every this many seconds.
    #[arg(long)]
    pub checkpoint: Option<f64>,
    /// No progress bar and no summary line.
    #[arg(long)]
    pub quiet: bool,
}

/// Image size from the arguments and the camera: 512 pixels on the long side by default.
fn image_size(args: &RenderArgs, aspect: Option<f32>) -> Result<(u32, u32)> {
    let aspect = aspect.filter(|a| a.is_finite() && *a > 0.0).unwrap_or(1.0);
    let (w, h) = match (args.width, args.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((w as f32 / aspect).round() as u32).max(1)),
        (None, Some(h)) => (((h as f32 * aspect).round() as u32).max(1), h),
        (None, None) if aspect >= 1.0 => (512, ((512.0 / aspect).round() as u32).max(1)),
        (None, None) => (((512.0 * aspect).round() as u32).max(1), 512),
    };
    if w == 0 || h == 0 {
        bail!("image size {w}x{h}: width and height must be at least 1 pixel");
    }
    Ok((w, h))
}

pub fn run(args: RenderArgs) -> Result<()> {
    if let Some(t) = args.time {
        if !(t.is_finite() && t > 0.0) {
            bail!("--time must be a positive number of seconds, not {t}");
        }
    }
    if let Some(c) = args.checkpoint {
        if !(c.is_finite() && c > 0.0) {
            bail!("--checkpoint must be a positive number of seconds, not {c}");
        }
    }
    if args.max_depth == 0 {
        bail!("--max-depth must be at least 1 (1 renders the emitters seen directly)");
    }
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
    let mlt_settings = MltSettings {
        chains: args.chains,
        bootstrap: args.bootstrap,
        large_step: args.large_step,
        mutation_size: args.mutation_size,
        state_depth: args.state_depth,
        ..Default::default()
    };
    if mlt {
        mlt_settings.validate().map_err(anyhow::Error::msg)?;
    }
    let scene = scene::load(&args.scene, &LoadOptions { camera: args.camera.clone() })?;
    for w in &scene.warnings {
        eprintln!("warning: {}: {w}", args.scene.display());
    }
    let (width, height) = image_size(&args, scene.camera.aspect)?;
    let ctx = Context::new(&DeviceChoice::from_arg_or_env(args.device.as_deref()))?;
    let buffers = SceneBuffers::upload(&ctx, &scene).context("cannot upload the scene to the GPU")?;
    let settings = FrameSettings {
        width,
        height,
        max_depth: args.max_depth,
        rr_depth: match args.rr {
            RussianRoulette::On => args.rr_depth,
            RussianRoulette::Off => 0,
        },
        seed: args.seed,
    };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &settings);
    let pixels = width as u64 * height as u64;
    let start = Instant::now();
    let mut integrator = if mlt {
        Integrator::metropolis(&ctx, &buffers, &frame, &mlt_settings)?
    } else {
        Integrator::path_tracer(&ctx, &buffers, &frame)?
    };
    if let Integrator::Mlt(m) = &integrator {
        if m.b == 0.0 {
            eprintln!("note: the bootstrap found no light (b = 0): the image is black");
        }
    }
    // Steps: samples per pixel (pt) or iterations per chain (mlt).
    let target_steps = (per_pixel as u64 * pixels).div_ceil(integrator.paths_per_step(pixels)).max(1);

    let progress = progress_bar(&args, target_steps);
    let render_start = Instant::now();
    let mut last_checkpoint = Instant::now();
    let metadata = |integrator: &Integrator, seconds: f64| {
        let mut m = vec![
            ("scene".to_string(), args.scene.display().to_string()),
            ("seed".into(), args.seed.to_string()),
            ("seconds".into(), format!("{seconds:.3}")),
            ("device".into(), ctx.info.name.clone()),
            ("max_depth".into(), args.max_depth.to_string()),
            ("width".into(), width.to_string()),
            ("height".into(), height.to_string()),
            ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ];
        m.extend(integrator.metadata());
        m
    };
    let mut per_pass = 1u32;
    loop {
        let n = match args.time {
            Some(_) => per_pass,
            None => per_pass.min((target_steps - integrator.steps()) as u32),
        };
        let pass_start = Instant::now();
        integrator.advance(n)?;
        let pass_seconds = pass_start.elapsed().as_secs_f64();
        let elapsed = render_start.elapsed().as_secs_f64();
        let paths = integrator.steps() * integrator.paths_per_step(pixels);
        progress.set_message(format!("{} paths/s", si(paths as f64 / elapsed)));
        let rate = n as f64 / pass_seconds.max(1e-6);
        let done = match args.time {
            Some(t) => {
                progress.set_position((elapsed * 1000.0).min(t * 1000.0) as u64);
                // Size the next pass to end near the deadline without overshooting it by much.
                per_pass = ((rate * (t - elapsed).min(TARGET_PASS_SECONDS)).floor() as u32).clamp(1, 1 << 16);
                elapsed >= t
            }
            None => {
                progress.set_position(integrator.steps());
                per_pass = ((rate * TARGET_PASS_SECONDS).floor() as u32).clamp(1, 1 << 16);
                integrator.steps() >= target_steps
            }
        };
        if done {
            break;
        }
        if let Some(c) = args.checkpoint {
            if last_checkpoint.elapsed().as_secs_f64() >= c {
                write_outputs(&args, &integrator.image()?, &metadata(&integrator, start.elapsed().as_secs_f64()))?;
                last_checkpoint = Instant::now();
            }
        }
    }
    let render_seconds = render_start.elapsed().as_secs_f64();
    let seconds = start.elapsed().as_secs_f64();
    progress.finish_and_clear();
    write_outputs(&args, &integrator.image()?, &metadata(&integrator, seconds))?;
    if scene.emissive_triangle_count() == 0 {
        eprintln!("note: the scene has no light, so the image is black");
    }
    let guarded = integrator.guarded();
    if guarded > 0 {
        eprintln!("warning: {guarded} paths had a NaN, infinite or negative radiance and were dropped");
    }
    if !args.quiet {
        let paths = (integrator.steps() * integrator.paths_per_step(pixels)) as f64;
        let rays = si(integrator.rays() as f64 / seconds);
        match &integrator {
            Integrator::Pt(p) => println!(
                "{} spp ({} samples) at {width}x{height} in {seconds:.2} s: {} samples/s, {rays} rays/s, {guarded} guarded",
                p.stats.samples,
                si(paths),
                si(paths / render_seconds),
            ),
            Integrator::Mlt(m) => {
                println!(
                    "{} mutations ({} chains x {}) at {width}x{height} in {seconds:.2} s (bootstrap {:.2} s): \
                     {} mutations/s, {rays} rays/s, acceptance {:.3}, b {:.5} +- {:.5}, {guarded} guarded",
                    si(paths),
                    m.chain_count,
                    m.stats.iterations,
                    m.stats.bootstrap_seconds,
                    si(paths / render_seconds),
                    m.stats.acceptance(),
                    m.b,
                    m.b_error,
                );
                let g = m.stats.gpu;
                println!(
                    "GPU time: bootstrap {:.3} s, prefix sum {:.4} s, chain starts {:.3} s, iterations {:.3} s; \
                     chain state {} bytes/chain ({} MiB)",
                    g.bootstrap,
                    g.scan,
                    g.init,
                    g.step,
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
        image.write_png(png, args.exposure)?;
    }
    Ok(())
}

fn progress_bar(args: &RenderArgs, steps: u64) -> ProgressBar {
    if args.quiet {
        return ProgressBar::hidden();
    }
    let (len, unit) = match args.time {
        Some(t) => ((t * 1000.0) as u64, "ms"),
        None => (steps, if args.integrator == IntegratorArg::Mlt { "iterations" } else { "spp" }),
    };
    let bar = ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{msg}}  ETA {{eta}}");
    bar.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

/// A number with an SI prefix: 1234567 -> "1.23M".
pub fn si(x: f64) -> String {
    let (v, p) = match x.abs() {
        a if a >= 1e9 => (x / 1e9, "G"),
        a if a >= 1e6 => (x / 1e6, "M"),
        a if a >= 1e3 => (x / 1e3, "k"),
        _ => (x, ""),
    };
    format!("{v:.3}{p}")
}
