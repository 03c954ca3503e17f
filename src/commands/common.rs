//! What the render, bench and scale commands share: scene and Metropolis options, opening a
//! scene on a device, and advancing an integrator toward a sample or time budget.

use super::progress::Phase;
use anyhow::{bail, Context as _, Result};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
pub use vkmlt::format::si;
use vkmlt::gpu::{Context, DeviceChoice};
use vkmlt::integrator::{Integrator, IntegratorKind};
use vkmlt::layout::GpuFrame;
use vkmlt::mlt::{seconds_until, settings, MltSettings, MltStart};
use vkmlt::scene::features::Features;
use vkmlt::scene::{self, motion, LoadOptions, Scene};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// Passes are sized to take about this long, so progress and time budgets stay responsive.
const TARGET_PASS_SECONDS: f64 = 0.5;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RussianRoulette {
    On,
    Off,
}

#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// The glTF 2.0 scene (.gltf or .glb).
    pub scene: PathBuf,
    /// Image width in pixels [default: from the camera's aspect, 512 on the long side].
    #[arg(long, allow_negative_numbers = true)]
    pub width: Option<u32>,
    /// Image height in pixels [default: from the camera's aspect, 512 on the long side].
    #[arg(long, allow_negative_numbers = true)]
    pub height: Option<u32>,
    /// Most path segments, the camera segment included (1: emitters only; 2: direct lighting).
    #[arg(long, default_value_t = scene_gpu::DEFAULT_MAX_DEPTH, allow_negative_numbers = true)]
    pub max_depth: u32,
    /// Russian roulette on paths longer than --rr-depth segments.
    #[arg(long, value_enum, default_value = "on")]
    pub rr: RussianRoulette,
    /// Path length (segments) from which Russian roulette applies.
    #[arg(long, default_value_t = scene_gpu::DEFAULT_RR_DEPTH, allow_negative_numbers = true)]
    pub rr_depth: u32,
    /// Seed of every random number of the render: the same seed gives the same image.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub seed: u32,
    /// Vulkan device: an index or part of its name (see `vkmlt info`); env VKMLT_DEVICE
    /// [default: a discrete GPU, else an integrated one, else any, e.g. lavapipe].
    #[arg(long)]
    pub device: Option<String>,
    /// Camera to render, by name [default: the first one].
    #[arg(long)]
    pub camera: Option<String>,
    /// Compile the kernels with every material feature instead of only the scene's (to measure
    /// what specialization saves).
    #[arg(long)]
    pub all_features: bool,
    /// Let the scene's buffer and image URIs name files outside its directory (absolute paths,
    /// file: URIs, '..'); without it a scene reads only the files beside it.
    #[arg(long)]
    pub allow_outside_files: bool,
    /// The glTF animation that poses the scene, by name or index [default: the first, if any].
    #[arg(long)]
    pub animation: Option<String>,
    /// The moment of the animation to render, in its seconds [default: 0].
    #[arg(long, allow_negative_numbers = true, conflicts_with = "frame")]
    pub time_point: Option<f32>,
    /// Render frame N of the animation (the moment N / --fps seconds).
    #[arg(long, requires = "fps", allow_negative_numbers = true)]
    pub frame: Option<u32>,
    /// Frames per second of --frame.
    #[arg(long, requires = "frame", allow_negative_numbers = true)]
    pub fps: Option<f32>,
    /// Shutter open and close, in the animation's seconds: the scene moves between them (motion
    /// blur); OPEN,OPEN renders the instant [default: 1/48 s from --time-point; half a frame
    /// from --frame].
    #[arg(long, value_name = "OPEN,CLOSE", value_parser = parse_shutter, allow_hyphen_values = true,
          conflicts_with_all = ["time_point", "frame"])]
    pub shutter: Option<(f32, f32)>,
    /// How to store a mesh that several nodes draw: on, once, with a top-level BVH over the
    /// nodes (instances); off, each node's own triangles under one BVH (faster, more memory);
    /// auto, on unless the mesh stands still and such meshes draw at most 2^20 triangles in all.
    #[arg(long, value_enum, default_value = "auto")]
    pub instancing: vkmlt::scene::instances::Mode,
}

impl SceneArgs {
    pub fn load_options(&self) -> Result<LoadOptions> {
        let (time, shutter_seconds) = match (self.time_point, self.frame, self.fps) {
            (Some(t), _, _) => (t, motion::DEFAULT_SHUTTER_SECONDS),
            (None, Some(n), Some(fps)) if fps.is_finite() && fps > 0.0 => (n as f32 / fps, 0.5 / fps),
            (None, Some(_), Some(fps)) => bail!("--fps must be a positive number of frames per second, not {fps}"),
            _ => (0.0, motion::DEFAULT_SHUTTER_SECONDS),
        };
        let shutter = self.shutter.unwrap_or((time, time + shutter_seconds));
        Ok(LoadOptions {
            camera: self.camera.clone(),
            allow_outside_files: self.allow_outside_files,
            animation: self.animation.clone(),
            time: shutter.0,
            shutter: Some(shutter),
            instancing: self.instancing,
        })
    }
}

/// `--shutter OPEN,CLOSE` (checked by the loader, whose message names the flag).
fn parse_shutter(s: &str) -> Result<(f32, f32), String> {
    parse_two(s, "OPEN,CLOSE")
}

fn parse_pair(s: &str) -> Result<(f32, f32), String> {
    parse_two(s, "LO,HI")
}

fn parse_two(s: &str, form: &str) -> Result<(f32, f32), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected {form}, got '{s}'"))?;
    let parse = |x: &str| x.trim().parse::<f32>().map_err(|e| format!("'{x}': {e}"));
    Ok((parse(a)?, parse(b)?))
}

/// `--mutation-size`: fixed sizes, or tuned per path length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MutationSize {
    Fixed(f32, f32),
    Adaptive,
}

fn parse_mutation_size(s: &str) -> Result<MutationSize, String> {
    if s.trim() == "adaptive" {
        return Ok(MutationSize::Adaptive);
    }
    parse_pair(s).map(|(lo, hi)| MutationSize::Fixed(lo, hi))
}

#[derive(Args, Debug, Clone)]
pub struct MltArgs {
    /// What the chains sample: multiplexed paths of the bidirectional sampler (one length per
    /// chain, one strategy per proposal), or the path sampler's paths.
    #[arg(long, value_enum, default_value_t = settings::MltSampler::Bdpt)]
    pub sampler: settings::MltSampler,
    /// Probability of a large step (fresh samples) per mutation.
    #[arg(long, default_value_t = settings::DEFAULT_LARGE_STEP, allow_negative_numbers = true)]
    pub large_step: f32,
    /// Kelemen's small-step sizes LO,HI, as fractions of the unit interval of each primary
    /// sample (exponentially distributed between them), or `adaptive`: the default sizes scaled
    /// per path length toward --target-acceptance (Robbins-Monro, diminishing).
    #[arg(long, value_parser = parse_mutation_size, default_value = "0.0009765625,0.015625", allow_hyphen_values = true)]
    pub mutation_size: MutationSize,
    /// The acceptance of small steps that `--mutation-size adaptive` aims at.
    #[arg(long, default_value_t = settings::DEFAULT_TARGET_ACCEPTANCE, allow_negative_numbers = true)]
    pub target_acceptance: f32,
    /// Probability that a small step is a lens step (bdpt sampler): it moves the camera subpath
    /// and keeps the light subpath and the strategy.
    #[arg(long, default_value_t = settings::DEFAULT_LENS_STEP, allow_negative_numbers = true)]
    pub lens_step: f32,
    /// Splat large steps as the chain's plain Metropolis expected values only, without Kelemen
    /// et al.'s weighting of a large step's proposal as an independent sample.
    #[arg(long)]
    pub no_large_step_weighting: bool,
    /// Let chains sample the emitters the camera sees directly (paths of one segment), as every
    /// other length, instead of rendering them with stratified samples per pixel (bdpt sampler).
    #[arg(long)]
    pub direct_emission_by_chains: bool,
    /// Paths of at most this many segments are rendered apart from the chains with stratified
    /// samples per pixel (1: emitters seen directly; 2: also direct lighting; path-traced up to
    /// 2, where the camera's leading bounces off and through smooth glass are not counted;
    /// bidirectional beyond), so the chains spend their mutations on the longer paths (bdpt
    /// sampler).
    #[arg(long, default_value_t = settings::DEFAULT_DIRECT_DEPTH, value_parser = clap::value_parser!(u32).range(1..))]
    pub direct_depth: u32,
    /// Restarts' bootstraps only estimate b and start the chains, instead of also joining the
    /// image as a sampler beside the chains (weighted by the balance heuristic).
    #[arg(long)]
    pub bootstrap_not_in_image: bool,
    /// Restart every chain from a fresh bootstrap every N iterations (0: never), so chains stuck
    /// on rare bright starts leave them; each restart's bootstrap joins the estimate of b.
    /// [default: as many iterations as make 16 mutations per bootstrap path]
    #[arg(long, allow_negative_numbers = true)]
    pub restart_every: Option<u32>,
    /// Independent paths that estimate b and seed the chains [default: 4 per pixel, within
    /// 65536..=16777216].
    #[arg(long, allow_negative_numbers = true)]
    pub bootstrap: Option<u32>,
    /// Path segments whose primary samples each chain stores (later ones are drawn fresh for
    /// every proposal); bounds the memory per chain.
    #[arg(long, default_value_t = settings::DEFAULT_STATE_DEPTH, allow_negative_numbers = true)]
    pub state_depth: u32,
    /// Small-step sizes LO,HI of a moving scene's time, as fractions of the shutter interval
    /// (the seed lecture's exponential time mutation), or `off`: small steps keep the time.
    #[arg(long, value_parser = parse_time_mutation_size, default_value = "0.0009765625,0.0625", allow_hyphen_values = true)]
    pub time_mutation_size: TimeMutationSize,
}

/// `--time-mutation-size`: sizes, or off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeMutationSize(Option<(f32, f32)>);

fn parse_time_mutation_size(s: &str) -> Result<TimeMutationSize, String> {
    if s.trim() == "off" {
        return Ok(TimeMutationSize(None));
    }
    parse_pair(s).map(|p| TimeMutationSize(Some(p)))
}

impl MltArgs {
    /// Checks these settings before a scene is open (the chain count and bootstrap defaults,
    /// which depend on the device and the image, come with `Session::mlt_settings`).
    pub fn check(&self, chains: Option<u32>) -> Result<()> {
        self.settings(chains.unwrap_or(1), 1).map(|_| ())
    }

    /// The settings for `chains` chains on an image of `pixels` pixels.
    pub fn settings(&self, chains: u32, pixels: u64) -> Result<MltSettings> {
        let bootstrap = self.bootstrap.unwrap_or_else(|| settings::default_bootstrap(pixels));
        let s = MltSettings {
            chains,
            bootstrap,
            large_step: self.large_step,
            mutation_size: match self.mutation_size {
                MutationSize::Fixed(lo, hi) => (lo, hi),
                MutationSize::Adaptive => settings::DEFAULT_MUTATION_SIZE,
            },
            adaptive_acceptance: (self.mutation_size == MutationSize::Adaptive).then_some(self.target_acceptance),
            sampler: self.sampler,
            lens_step: self.lens_step,
            large_weighting: !self.no_large_step_weighting,
            direct_emission: !self.direct_emission_by_chains,
            direct_depth: self.direct_depth,
            bootstrap_in_image: !self.bootstrap_not_in_image,
            restart_iterations: self.restart_every.unwrap_or_else(|| settings::default_restart(bootstrap, chains)),
            bootstrap_follows_time: self.bootstrap.is_none(),
            restart_follows_bootstrap: self.restart_every.is_none(),
            state_depth: self.state_depth,
            time_mutation_size: self.time_mutation_size.0,
            ..Default::default()
        };
        s.validate().map_err(anyhow::Error::msg)?;
        Ok(s)
    }
}

/// A scene loaded and uploaded to the chosen device, with the frame constants of a render.
pub struct Session {
    pub scene: Scene,
    pub ctx: Arc<Context>,
    pub buffers: Arc<SceneBuffers>,
    pub frame: GpuFrame,
    pub width: u32,
    pub height: u32,
    /// What the kernels are specialized to.
    pub features: Features,
}

impl Session {
    pub fn open(args: &SceneArgs) -> Result<Self> {
        Self::open_with(args, |choice| Ok(Context::new(choice)?))
    }

    /// As [`Session::open`], with the device opened by `open_device` once the scene has loaded
    /// (the viewer opens one that can present to its window).
    pub fn open_with(
        args: &SceneArgs,
        open_device: impl FnOnce(&DeviceChoice) -> Result<Arc<Context>>,
    ) -> Result<Self> {
        if args.max_depth == 0 {
            bail!("--max-depth must be at least 1 (1 renders the emitters seen directly)");
        }
        let scene = scene::load(&args.scene, &args.load_options()?)?;
        for w in &scene.warnings {
            eprintln!("warning: {}: {w}", args.scene.display());
        }
        let (width, height) = image_size(args.width, args.height, scene.camera.aspect)?;
        let ctx = open_device(&DeviceChoice::from_arg_or_env(args.device.as_deref()))?;
        let buffers = SceneBuffers::upload(&ctx, &scene)
            .with_context(|| format!("cannot upload {} to the GPU", args.scene.display()))?;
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
        let features = if args.all_features { Features::all_for(&buffers.features) } else { buffers.features };
        Ok(Session { scene, ctx, buffers, frame, width, height, features })
    }

    pub fn pixels(&self) -> u64 {
        self.width as u64 * self.height as u64
    }

    /// The Metropolis settings of `args` for this device and image: `chains`, or the device's
    /// default count.
    pub fn mlt_settings(&self, args: &MltArgs, chains: Option<u32>) -> Result<MltSettings> {
        args.settings(chains.unwrap_or_else(|| settings::default_chains(&self.ctx.info)), self.pixels())
    }

    /// What an EXR written from `integrator` records (see `vkmlt.*` attributes).
    pub fn metadata(
        &self,
        args: &SceneArgs,
        max_depth: u32,
        seconds: f64,
        integrator: &Integrator,
    ) -> Result<Vec<(String, String)>> {
        let mut m = vec![
            ("scene".to_string(), args.scene.display().to_string()),
            ("seed".into(), args.seed.to_string()),
            ("seconds".into(), format!("{seconds:.3}")),
            ("device".into(), self.ctx.info.name.clone()),
            ("max_depth".into(), max_depth.to_string()),
            ("width".into(), self.width.to_string()),
            ("height".into(), self.height.to_string()),
            ("version".into(), env!("CARGO_PKG_VERSION").into()),
            ("kernel_features".into(), self.features.describe()),
        ];
        m.extend(self.pose());
        m.extend(integrator.header()?);
        Ok(m)
    }

    /// The animation and moment that posed the scene, for the headers that record it.
    pub fn pose(&self) -> Vec<(String, String)> {
        match self.scene.posed_by {
            None => Vec::new(),
            Some((index, time)) => {
                let mut m = vec![
                    ("animation".into(), format!("{index} '{}'", self.scene.animations[index].name)),
                    ("time_point".into(), format!("{time}")),
                ];
                if let Some(motion) = &self.scene.motion {
                    m.push(("shutter".into(), format!("{},{}", motion.shutter.0, motion.shutter.1)));
                    m.push(("motion_keys".into(), motion.keys.len().to_string()));
                }
                m
            }
        }
    }

    pub fn integrator(&self, kind: IntegratorKind, mlt: &MltSettings) -> Result<Integrator> {
        self.start_integrator(kind, mlt, None, &mut |_| {})
    }

    /// As [`Session::integrator`], saying each phase of the start as it begins (the bootstrap
    /// runs in pieces, so its progress shows).
    pub fn start_integrator(
        &self,
        kind: IntegratorKind,
        mlt: &MltSettings,
        deadline: Option<Instant>,
        report: &mut dyn FnMut(Phase),
    ) -> Result<Integrator> {
        report(Phase::Compiling);
        let (ctx, buffers, frame, features) = (&self.ctx, &self.buffers, &self.frame, &self.features);
        Ok(match kind {
            IntegratorKind::Pt => Integrator::path_tracer(ctx, buffers, frame, features)?,
            IntegratorKind::Bdpt => Integrator::bidirectional(ctx, buffers, frame, features)?,
            IntegratorKind::Mlt => {
                let mut start = MltStart::new(ctx, buffers, frame, features, mlt)?;
                // Twenty pieces: a bootstrap is seconds long on a CPU device.
                let piece = mlt.bootstrap.div_ceil(20).max(1);
                let began = Instant::now();
                let allowance = deadline.map(|d| settings::BOOTSTRAP_TIME_SHARE * seconds_until(d));
                let mut pieces = 0;
                while start.remaining() > 0 {
                    report(Phase::Bootstrap(start.done as f64 / start.total() as f64));
                    let clock = Instant::now();
                    start.bootstrap(piece)?;
                    pieces += 1;
                    // The second piece's rate sets how many paths fit the allowance (the first
                    // piece's time includes the kernel's compile on lavapipe).
                    if let (Some(allowance), 2) = (allowance, pieces) {
                        let rate = piece as f64 / clock.elapsed().as_secs_f64().max(1e-6);
                        start.cut_bootstrap_to_time(rate, allowance - began.elapsed().as_secs_f64());
                    }
                }
                report(Phase::Bootstrap(1.0));
                report(Phase::StartingChains);
                let mut m = start.finish()?;
                m.deadline = deadline;
                Integrator::new(m)
            }
        })
    }
}

/// Image size from the arguments and the camera: 512 pixels on the long side by default.
pub fn image_size(width: Option<u32>, height: Option<u32>, aspect: Option<f32>) -> Result<(u32, u32)> {
    let aspect = aspect.filter(|a| a.is_finite() && *a > 0.0).unwrap_or(1.0);
    let (w, h) = match (width, height) {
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

/// How far to advance.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    /// Until the integrator has done this many steps (samples per pixel, or iterations).
    Steps(u64),
    /// Until this many seconds of rendering have passed in total.
    Seconds(f64),
}

/// Advances an integrator in passes, keeping the seconds spent in it.
pub struct Driver {
    /// Seconds spent advancing so far (what happens between calls is not counted).
    pub seconds: f64,
    per_pass: u32,
}

impl Driver {
    pub fn new() -> Self {
        Driver { seconds: 0.0, per_pass: 1 }
    }

    /// Runs one pass toward `budget`; returns false once the budget is met (nothing is run then).
    pub fn pass(&mut self, integrator: &mut Integrator, budget: Budget) -> Result<bool> {
        if integrator.exhausted() {
            return Ok(false);
        }
        let n = match budget {
            Budget::Steps(total) if integrator.steps() >= total => return Ok(false),
            Budget::Steps(total) => self.per_pass.min((total - integrator.steps()) as u32),
            Budget::Seconds(t) if self.seconds >= t => return Ok(false),
            Budget::Seconds(_) => self.per_pass,
        };
        let start = Instant::now();
        integrator.advance(n)?;
        let seconds = start.elapsed().as_secs_f64();
        self.seconds += seconds;
        let rate = n as f64 / seconds.max(1e-6);
        let next = match budget {
            // End near the deadline without overshooting it by much.
            Budget::Seconds(t) => rate * (t - self.seconds).min(TARGET_PASS_SECONDS),
            Budget::Steps(_) => rate * TARGET_PASS_SECONDS,
        };
        self.per_pass = (next.floor() as u32).clamp(1, 1 << 16);
        Ok(true)
    }
}

/// Longest time budget, in seconds (30 days): beyond it a render is a mistyped value.
pub const MAX_SECONDS: f64 = 30.0 * 24.0 * 3600.0;

/// Checks an optional time budget.
pub fn check_seconds(name: &str, value: Option<f64>) -> Result<()> {
    if let Some(t) = value {
        if !(t.is_finite() && t > 0.0 && t <= MAX_SECONDS) {
            bail!("{name} must be a number of seconds in (0, {MAX_SECONDS}] (30 days), not {t}");
        }
    }
    Ok(())
}
