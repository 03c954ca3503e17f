//! `vkmlt render`: a headless render to OpenEXR (and optionally PNG).

use anyhow::{bail, Context as _, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vkmlt::gpu::{Context, DeviceChoice};
use vkmlt::pt::PathTracer;
use vkmlt::scene::{self, LoadOptions};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// Samples per pixel when neither --spp nor --time is given.
const DEFAULT_SPP: u32 = 64;
/// Passes are sized to take about this long, so progress and --time stay responsive.
const TARGET_PASS_SECONDS: f64 = 0.5;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Integrator {
    /// Path tracing with light sampling and multiple importance sampling.
    Pt,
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
    pub integrator: Integrator,
    /// Samples per pixel [default: 64].
    #[arg(long, conflicts_with = "time")]
    pub spp: Option<u32>,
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
    if args.max_depth == 0 {
        bail!("--max-depth must be at least 1 (1 renders the emitters seen directly)");
    }
    let spp = args.spp.unwrap_or(DEFAULT_SPP);
    if args.time.is_none() && spp == 0 {
        bail!("--spp must be at least 1");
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
    let mut pt = PathTracer::new(&ctx, &buffers, &frame, &buffers.features)?;

    let progress = progress_bar(&args, spp);
    let start = Instant::now();
    let mut per_pass = 1u32;
    loop {
        let remaining = match args.time {
            Some(_) => per_pass,
            None => spp - pt.stats.samples,
        };
        let n = per_pass.min(remaining);
        let pass_start = Instant::now();
        pt.pass(n)?;
        let pass_seconds = pass_start.elapsed().as_secs_f64();
        let elapsed = start.elapsed().as_secs_f64();
        let samples_per_s = pt.stats.samples as f64 * (width * height) as f64 / elapsed;
        progress.set_message(format!("{} samples/s", si(samples_per_s)));
        match args.time {
            Some(t) => {
                progress.set_position((elapsed * 1000.0).min(t * 1000.0) as u64);
                if elapsed >= t {
                    break;
                }
                // Size the next pass to end near the deadline without overshooting it by much.
                let left = t - elapsed;
                let rate = n as f64 / pass_seconds.max(1e-6);
                per_pass = ((rate * left.min(TARGET_PASS_SECONDS)).floor() as u32).clamp(1, 1 << 16);
            }
            None => {
                progress.set_position(pt.stats.samples as u64);
                if pt.stats.samples >= spp {
                    break;
                }
                let rate = n as f64 / pass_seconds.max(1e-6);
                per_pass = ((rate * TARGET_PASS_SECONDS).floor() as u32).clamp(1, 1 << 16);
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    progress.finish_and_clear();
    let image = pt.image()?;
    let stats = pt.stats;
    let metadata = vec![
        ("scene".to_string(), args.scene.display().to_string()),
        ("integrator".into(), "pt".into()),
        ("samples_per_pixel".into(), stats.samples.to_string()),
        ("seed".into(), args.seed.to_string()),
        ("seconds".into(), format!("{seconds:.3}")),
        ("device".into(), ctx.info.name.clone()),
        ("max_depth".into(), args.max_depth.to_string()),
        ("guarded_samples".into(), stats.guarded.to_string()),
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
    ];
    image.write_exr(&args.output, &metadata)?;
    if let Some(png) = &args.png {
        image.write_png(png, args.exposure)?;
    }
    if scene.emissive_triangle_count() == 0 {
        eprintln!("note: the scene has no light, so the image is black");
    }
    if stats.guarded > 0 {
        eprintln!("warning: {} samples had a NaN, infinite or negative radiance and were dropped", stats.guarded);
    }
    if !args.quiet {
        let samples = stats.samples as f64 * (width * height) as f64;
        println!(
            "{} spp ({} samples) at {width}x{height} in {seconds:.2} s: {} samples/s, {} rays/s",
            stats.samples,
            si(samples),
            si(samples / seconds),
            si(stats.rays as f64 / seconds)
        );
    }
    Ok(())
}

fn progress_bar(args: &RenderArgs, spp: u32) -> ProgressBar {
    if args.quiet {
        return ProgressBar::hidden();
    }
    let (len, unit) = match args.time {
        Some(t) => ((t * 1000.0) as u64, "ms"),
        None => (spp as u64, "spp"),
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
