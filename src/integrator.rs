//! The integrators behind one progressive interface, as the command line and the viewer use them:
//! the path tracer and bdpt (`pt::PathTracer`) and Metropolis (`mlt::Mlt`) implement [`Method`].

use crate::film::Image;
use crate::gpu::{Buffer, Context, GpuResult};
use crate::layout::GpuFrame;
use crate::mlt::{Mlt, MltSettings};
use crate::pt::{PathTracer, PixelSampler};
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
use crate::shard::PartialFilm;
use std::sync::Arc;

/// Which integrator: the command line's `--integrator` and the viewer's menu.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorKind {
    /// Path tracing with light sampling and multiple importance sampling.
    Pt,
    /// Bidirectional path tracing: every connection of camera and light subpaths, MIS-weighted.
    Bdpt,
    /// Primary-sample-space Metropolis light transport, many chains in parallel.
    Mlt,
}

impl IntegratorKind {
    pub const ALL: [IntegratorKind; 3] = [IntegratorKind::Pt, IntegratorKind::Bdpt, IntegratorKind::Mlt];

    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Pt => "pt",
            IntegratorKind::Bdpt => "bdpt",
            IntegratorKind::Mlt => "mlt",
        }
    }

    /// What one step of it is, per pixel: a sample (pt, bdpt) or a mutation (mlt).
    pub fn step_unit(self) -> &'static str {
        match self {
            IntegratorKind::Pt | IntegratorKind::Bdpt => "samples",
            IntegratorKind::Mlt => "mutations",
        }
    }
}

/// See [`Method::film_view`].
pub struct FilmView<'a> {
    pub buffer: &'a Buffer,
    /// The Metropolis fixed-point film (else float sums of samples).
    pub fixed_point: bool,
    /// The Metropolis film: film units to pixel values.
    pub scale: f32,
    /// The Metropolis film: a second part of `buffer` added at its own scale (the bootstrap of
    /// the epoch in progress): its first pixel and its scale (0: none).
    pub part_first_pixel: u32,
    pub part_scale: f32,
    /// Float films: samples every pixel has; pixels below `sweep_pixels` have one more.
    pub samples: u32,
    pub sweep_pixels: u32,
    /// A fixed-point film added to the first: bdpt's light-tracing splats, Metropolis' direct
    /// emission (the short paths rendered apart from the chains).
    pub splats: Option<SplatView<'a>>,
}

/// A fixed-point film that a display adds to an integrator's own.
pub struct SplatView<'a> {
    pub buffer: &'a Buffer,
    /// Where its pixels start in `buffer`.
    pub first_pixel: u32,
    /// Film units to pixel values.
    pub scale: f32,
}

/// What every integrator does.
pub trait Method {
    fn kind(&self) -> IntegratorKind;
    /// Advances by `steps`: samples per pixel (pt, bdpt) or iterations of every chain (mlt).
    fn advance(&mut self, steps: u32) -> GpuResult<()>;
    /// Traces about `paths` paths (the next items of the step in progress); returns how many.
    fn slice(&mut self, paths: u32) -> GpuResult<u32>;
    /// Steps done so far, with the fraction of the step in progress.
    fn progress(&self) -> f64;
    /// Completed steps so far.
    fn steps(&self) -> u64;
    /// Paths traced per step: one per pixel (pt, bdpt) or per chain (mlt).
    fn paths_per_step(&self, pixels: u64) -> u64;
    fn rays(&self) -> u64;
    /// Samples, splats or proposals the guard dropped (NaN, infinite or negative).
    fn guarded(&self) -> u64;
    /// The film on the GPU and how its words become pixel values (for the viewer's display).
    fn film_view(&self) -> FilmView<'_>;
    /// The linear RGB of one pixel so far (reads back that pixel only).
    fn pixel(&self, index: u32) -> GpuResult<[f32; 3]>;
    fn image(&self) -> GpuResult<Image>;
    /// What the EXR header records of this integrator's own state.
    fn metadata(&self) -> GpuResult<Vec<(String, String)>>;
    /// The raw sums behind `image` (whole steps only), for a shard's partial EXR.
    fn partial_film(&self) -> GpuResult<PartialFilm>;
    /// Metropolis' own state (b, chains, diagnostics), for the readouts that show it.
    fn as_metropolis(&self) -> Option<&Mlt> {
        None
    }
    fn as_metropolis_mut(&mut self) -> Option<&mut Mlt> {
        None
    }
    /// The per-pixel integrators (pt, bdpt), e.g. to start a shard's samples at its first.
    fn as_pixel_integrator_mut(&mut self) -> Option<&mut PathTracer> {
        None
    }
}

/// One integrator, whichever it is.
pub struct Integrator(Box<dyn Method>);

impl std::ops::Deref for Integrator {
    type Target = dyn Method;
    fn deref(&self) -> &Self::Target {
        &*self.0
    }
}

impl std::ops::DerefMut for Integrator {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut *self.0
    }
}

impl Integrator {
    pub fn new(method: impl Method + 'static) -> Self {
        Integrator(Box::new(method))
    }

    /// A path tracer whose kernels carry `features` (usually the scene's own).
    pub fn path_tracer(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
    ) -> GpuResult<Self> {
        Ok(Self::new(PathTracer::new(ctx, scene, frame, features)?))
    }

    /// A bidirectional path tracer.
    pub fn bidirectional(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
    ) -> GpuResult<Self> {
        let sampler = PixelSampler::Bidirectional;
        Ok(Self::new(PathTracer::with_sampler(ctx, scene, frame, features, sampler)?))
    }

    pub fn metropolis(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
        s: &MltSettings,
    ) -> GpuResult<Self> {
        Ok(Self::new(Mlt::new(ctx, scene, frame, features, s)?))
    }

    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// Whether nothing is left to sample: Metropolis whose bootstrap found no light (b = 0), once
    /// its first step has made the black image (steps that trace nothing would count billions of
    /// mutations).
    pub fn exhausted(&self) -> bool {
        self.steps() >= 1 && self.as_metropolis().is_some_and(|m| m.b == 0.0)
    }

    /// Advances by about `paths` traced paths (at least one): a slice of a step for the viewer,
    /// which must stay responsive even where one step over every pixel or chain takes seconds.
    pub fn advance_paths(&mut self, paths: u64) -> GpuResult<()> {
        let mut left = paths.max(1);
        while left > 0 {
            let done = self.slice(left.min(u32::MAX as u64) as u32)?;
            left = left.saturating_sub(done as u64);
        }
        Ok(())
    }

    /// What the EXR header records of this integrator (reads the chains back for the
    /// Metropolis diagnostics).
    pub fn header(&self) -> GpuResult<Vec<(String, String)>> {
        let mut out = vec![("integrator".to_string(), self.name().to_string())];
        out.extend(self.metadata()?);
        out.push(("guarded_samples".into(), self.guarded().to_string()));
        Ok(out)
    }
}

impl Method for PathTracer {
    fn kind(&self) -> IntegratorKind {
        match self.sampler() {
            PixelSampler::Path => IntegratorKind::Pt,
            PixelSampler::Bidirectional => IntegratorKind::Bdpt,
        }
    }
    fn advance(&mut self, steps: u32) -> GpuResult<()> {
        self.pass(steps)
    }
    fn slice(&mut self, paths: u32) -> GpuResult<u32> {
        PathTracer::slice(self, paths)
    }
    fn progress(&self) -> f64 {
        self.stats.samples as f64 + self.sweep.fraction()
    }
    fn steps(&self) -> u64 {
        self.stats.samples as u64
    }
    fn paths_per_step(&self, pixels: u64) -> u64 {
        pixels
    }
    fn rays(&self) -> u64 {
        self.stats.rays
    }
    fn guarded(&self) -> u64 {
        self.stats.guarded
    }
    fn film_view(&self) -> FilmView<'_> {
        FilmView {
            buffer: self.film(),
            fixed_point: false,
            scale: 1.0,
            part_first_pixel: 0,
            part_scale: 0.0,
            samples: self.stats.samples,
            sweep_pixels: self.sweep.done,
            splats: self.splat_film().map(|(buffer, scale)| SplatView { buffer, first_pixel: 0, scale: scale as f32 }),
        }
    }
    fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        PathTracer::pixel(self, index)
    }
    fn image(&self) -> GpuResult<Image> {
        PathTracer::image(self)
    }
    fn metadata(&self) -> GpuResult<Vec<(String, String)>> {
        Ok(vec![("samples_per_pixel".into(), self.stats.samples.to_string())])
    }
    fn partial_film(&self) -> GpuResult<PartialFilm> {
        PathTracer::partial_film(self)
    }
    fn as_pixel_integrator_mut(&mut self) -> Option<&mut PathTracer> {
        Some(self)
    }
}

impl Method for Mlt {
    fn kind(&self) -> IntegratorKind {
        IntegratorKind::Mlt
    }
    fn advance(&mut self, steps: u32) -> GpuResult<()> {
        self.iterate(steps)
    }
    fn slice(&mut self, paths: u32) -> GpuResult<u32> {
        Mlt::slice(self, paths)
    }
    fn progress(&self) -> f64 {
        self.stats.iterations as f64 + self.sweep.fraction()
    }
    fn steps(&self) -> u64 {
        self.stats.iterations as u64
    }
    fn paths_per_step(&self, _pixels: u64) -> u64 {
        self.chain_count as u64
    }
    fn rays(&self) -> u64 {
        self.stats.rays
    }
    fn guarded(&self) -> u64 {
        self.stats.guarded + self.stats.bootstrap_guarded
    }
    fn film_view(&self) -> FilmView<'_> {
        let (part_first_pixel, part_weight) = self.bootstrap_film().unwrap_or((0, 0.0));
        FilmView {
            buffer: self.film(),
            fixed_point: true,
            scale: self.film_scale() as f32,
            part_first_pixel,
            part_scale: (self.film_scale() * part_weight) as f32,
            samples: 0,
            sweep_pixels: 0,
            splats: self.direct_scale().map(|scale| SplatView {
                buffer: self.film(),
                first_pixel: self.pixels(),
                scale: scale as f32,
            }),
        }
    }
    fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        Mlt::pixel(self, index)
    }
    fn image(&self) -> GpuResult<Image> {
        Mlt::image(self)
    }
    fn metadata(&self) -> GpuResult<Vec<(String, String)>> {
        let s = &self.stats;
        let mut out: Vec<(String, String)> = vec![
            ("sampler".into(), format!("{:?}", self.sampler).to_lowercase()),
            ("chains".into(), self.chain_count.to_string()),
            ("iterations_per_chain".into(), s.iterations.to_string()),
            ("mutations".into(), s.mutations.to_string()),
            ("acceptance".into(), format!("{:.4}", s.acceptance())),
            ("b".into(), format!("{:.6e}", self.b)),
            ("b_standard_error".into(), format!("{:.3e}", self.b_error)),
            ("bootstrap_paths".into(), self.bootstrap_paths().to_string()),
            ("restart_every".into(), self.restart_iterations().to_string()),
            ("restarts".into(), s.restarts.to_string()),
            ("bootstrap_seconds".into(), format!("{:.3}", s.bootstrap_seconds)),
            (
                "direct_emission_samples_per_pixel".into(),
                self.direct_samples().map_or("none (chains)".into(), |n| n.to_string()),
            ),
            ("direct_depth".into(), self.direct_depth().to_string()),
            ("bootstrap_in_image".into(), self.bootstrap_in_image().to_string()),
            ("bytes_per_chain".into(), self.bytes_per_chain().to_string()),
        ];
        out.extend(self.diagnostics()?.metadata());
        Ok(out)
    }
    fn partial_film(&self) -> GpuResult<PartialFilm> {
        Mlt::partial_film(self)
    }
    fn as_metropolis(&self) -> Option<&Mlt> {
        Some(self)
    }
    fn as_metropolis_mut(&mut self) -> Option<&mut Mlt> {
        Some(self)
    }
}
