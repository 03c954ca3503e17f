//! The per-pixel integrators: independent samples per pixel, accumulated on the GPU, by the
//! path sampler (pt) or the bidirectional one (bdpt, whose light-tracing strategy also splats
//! into a fixed-point film).

use crate::film::{Image, FILM_WORDS};
use crate::gpu::{Bindings, Buffer, BufferDesc, Context, DataImage, GpuError, GpuResult, Kernel, TEXEL_BYTES};
use crate::layout::{BdptPass, GpuFrame, PtPass};
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
use crate::shard::{add_splats, sample_mean, splat_scale, PartialFilm};
use crate::sweep::{Slice, Sweep};
use std::sync::Arc;

/// Totals of a render so far.
#[derive(Clone, Copy, Debug, Default)]
pub struct PtStats {
    /// Samples per pixel.
    pub samples: u32,
    pub rays: u64,
    /// Samples the guard dropped for a NaN, infinite or negative radiance.
    pub guarded: u64,
}

/// The sampler behind a per-pixel integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelSampler {
    /// shaders/shared/path.wgsl: a camera path with next-event estimation.
    Path,
    /// shaders/shared/bdpt.wgsl: every strategy of camera and light subpaths, MIS-weighted.
    Bidirectional,
}

/// Diagnostics of bdpt: one strategy (s light vertices, t camera vertices) alone, or without
/// MIS weights (pbrt's "visualize strategies").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StrategyFilter {
    pub only_s: Option<u32>,
    pub only_t: Option<u32>,
    pub unweighted: bool,
}

impl StrategyFilter {
    /// Every strategy, MIS-weighted: a render.
    pub const ALL: StrategyFilter = StrategyFilter { only_s: None, only_t: None, unweighted: false };
}

/// bdpt's light-tracing splats (a fixed-point film and what decodes it) and its subpaths.
struct Splats {
    film: Buffer,
    /// The subpath vertices of the invocations of one dispatch.
    vertices: DataImage,
    /// Pixels per dispatch, so that their vertices fit `vertices`.
    pixels_per_dispatch: u32,
    /// Values are multiplied by this before the film's scale (about 1 / the brightest emitter).
    scale: f32,
    /// Light subpaths traced so far (one per camera sample).
    light_paths: u64,
}

pub struct PathTracer {
    ctx: Arc<Context>,
    sampler: PixelSampler,
    kernel: Arc<Kernel>,
    bindings: Bindings,
    film: Buffer,
    splats: Option<Splats>,
    strategies: StrategyFilter,
    counters: Buffer,
    _frame: Buffer,
    _scene: Arc<SceneBuffers>,
    width: u32,
    height: u32,
    /// Pixels that already have the sample in progress (a viewer slice may end inside a sample).
    pub sweep: Sweep,
    pub stats: PtStats,
    /// The index of this render's first sample per pixel (a shard renders later ones).
    first_sample: u32,
}

/// An image side must lie in 1..=the device's largest 2D image side.
pub fn check_image_size(ctx: &Context, frame: &GpuFrame) -> GpuResult<()> {
    let limit = ctx.info.max_image_dimension_2d;
    if frame.width == 0 || frame.height == 0 || frame.width > limit || frame.height > limit {
        return Err(GpuError::Limit(format!(
            "image size {}x{} is outside 1..={limit} pixels per side, the limit of {}",
            frame.width, frame.height, ctx.info.name
        )));
    }
    Ok(())
}

/// Bytes of one subpath vertex's record (shaders/shared/bdpt.wgsl `VERTEX_TEXELS` texels).
pub const BDPT_VERTEX_BYTES: u64 = 80;
/// GPU memory for bdpt's subpath vertices, bytes: it bounds the pixels of one dispatch (a
/// CPU device fills its cores with far fewer invocations than a GPU).
const BDPT_VERTEX_MEMORY: (u64, u64) = (128 << 20, 512 << 20);

/// The invocations (pixels, or Metropolis chains on the bidirectional sampler) one dispatch may
/// run at this path length, and the vertex image's bytes.
pub(crate) fn bdpt_dispatch_size(ctx: &Context, scene: &SceneBuffers, max_depth: u32, pixels: u64) -> (u32, u64) {
    let per_pixel = 2 * (max_depth as u64 + 1) * BDPT_VERTEX_BYTES;
    let budget =
        if ctx.info.kind == ash::vk::PhysicalDeviceType::CPU { BDPT_VERTEX_MEMORY.0 } else { BDPT_VERTEX_MEMORY.1 };
    let limit = (scene.data_layout().capacity(&ctx.info.data_image) * TEXEL_BYTES).min(budget);
    // Whole workgroups, at least one.
    let n = (limit / per_pixel / 64 * 64).clamp(64, pixels.div_ceil(64) * 64);
    (n as u32, n * per_pixel)
}

/// The subpath vertices of one dispatch: an image of `bytes` (shaders/shared/bdpt.wgsl), in the
/// layout of the scene's data images (the kernels address all of them alike).
pub(crate) fn vertex_image(ctx: &Arc<Context>, scene: &SceneBuffers, name: &str, bytes: u64) -> GpuResult<DataImage> {
    DataImage::scratch(ctx, name, bytes.div_ceil(TEXEL_BYTES), scene.data_layout())
}

/// Subpath vertices `image` holds (GpuFrame::vertex_capacity).
pub(crate) fn vertex_capacity(image: &DataImage) -> u32 {
    (image.texels() * TEXEL_BYTES / BDPT_VERTEX_BYTES).min(u32::MAX as u64) as u32
}

impl PathTracer {
    /// A path tracer whose kernels carry `features` (usually the scene's own).
    pub fn new(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
    ) -> GpuResult<Self> {
        Self::with_sampler(ctx, scene, frame, features, PixelSampler::Path)
    }

    /// A per-pixel integrator on `sampler`.
    pub fn with_sampler(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
        sampler: PixelSampler,
    ) -> GpuResult<Self> {
        check_image_size(ctx, frame)?;
        let pixels = frame.width as u64 * frame.height as u64;
        let name = match sampler {
            PixelSampler::Path => "pt",
            PixelSampler::Bidirectional => "bdpt",
        };
        let kernel = ctx.kernel(name, &scene.constants(features))?;
        let film = Buffer::new(ctx, BufferDesc::gpu_only(&format!("{name} film"), pixels * 16))?;
        let counters = Buffer::new(ctx, BufferDesc::gpu_only(&format!("{name} counters"), 8))?;
        let splats = match sampler {
            PixelSampler::Path => None,
            PixelSampler::Bidirectional => {
                let (pixels_per_dispatch, bytes) = bdpt_dispatch_size(ctx, scene, frame.max_depth, pixels);
                Some(Splats {
                    film: Buffer::new(ctx, BufferDesc::gpu_only("bdpt light splats", pixels * FILM_WORDS as u64 * 4))?,
                    vertices: vertex_image(ctx, scene, "bdpt subpath vertices", bytes)?,
                    pixels_per_dispatch,
                    scale: 1.0 / scene.splat_radiance,
                    light_paths: 0,
                })
            }
        };
        let frame =
            GpuFrame { vertex_capacity: splats.as_ref().map_or(0, |sp| vertex_capacity(&sp.vertices)), ..*frame };
        let frame_buf = scene.frame_buffer(ctx, &frame)?;
        let mut named: Vec<(&str, &Buffer)> = scene.bindings();
        named.extend([("frame", &frame_buf), ("film", &film), ("counters", &counters)]);
        if let Some(sp) = &splats {
            named.push(("splat_film", &sp.film));
        }
        let mut images = scene.images();
        images.extend(splats.as_ref().map(|sp| ("path_vertices", sp.vertices.binding())));
        let bindings = Bindings::with_images(ctx, &kernel, &named, &images)?;
        ctx.run(&format!("clear {name} film"), |rec| {
            rec.fill(&film, 0);
            rec.fill(&counters, 0);
            if let Some(sp) = &splats {
                rec.fill(&sp.film, 0);
            }
        })?;
        Ok(PathTracer {
            ctx: ctx.clone(),
            sampler,
            kernel,
            bindings,
            film,
            splats,
            strategies: StrategyFilter::ALL,
            counters,
            _frame: frame_buf,
            _scene: scene.clone(),
            width: frame.width,
            height: frame.height,
            sweep: Sweep::new(frame.width * frame.height),
            stats: PtStats::default(),
            first_sample: 0,
        })
    }

    /// Starts the samples at index `first` (a shard's share of a render's samples); only before
    /// any sample.
    pub fn start_at_sample(&mut self, first: u32) {
        assert!(self.stats.samples == 0 && self.sweep.done == 0, "start_at_sample after sampling");
        self.first_sample = first;
    }

    pub fn sampler(&self) -> PixelSampler {
        self.sampler
    }

    /// Renders only some of bdpt's strategies from now on (diagnostics and tests).
    pub fn set_strategies(&mut self, strategies: StrategyFilter) {
        self.strategies = strategies;
    }

    pub fn pixels(&self) -> u32 {
        self.width * self.height
    }

    /// Adds `samples` samples to every pixel (first finishing a sample in progress). The image
    /// depends only on the seed and the total: sample k of a pixel uses the same numbers
    /// whatever passes or slices it was split into.
    pub fn pass(&mut self, samples: u32) -> GpuResult<()> {
        if self.sweep.done > 0 {
            self.slice(self.pixels() - self.sweep.done)?;
        }
        self.dispatch(samples, 0, self.pixels())?;
        self.stats.samples += samples;
        Ok(())
    }

    /// Traces up to `paths` paths: the next pixels of the sample in progress, or whole samples
    /// when starting one and `paths` covers them. Returns the paths traced (at least one).
    pub fn slice(&mut self, paths: u32) -> GpuResult<u32> {
        match self.sweep.plan(paths) {
            Slice::Steps(samples) => {
                self.pass(samples)?;
                Ok(samples * self.pixels())
            }
            Slice::Items { first, count } => {
                self.dispatch(1, first, count)?;
                if self.sweep.advance(count) {
                    self.stats.samples += 1;
                }
                Ok(count)
            }
        }
    }

    fn dispatch(&mut self, samples: u32, first_pixel: u32, count: u32) -> GpuResult<()> {
        let what = format!(
            "{} samples {}..{} of pixels {first_pixel}..{}",
            self.kernel.name,
            self.stats.samples,
            self.stats.samples + samples,
            first_pixel + count
        );
        // bdpt's subpath vertices bound the pixels of one dispatch.
        let chunk = self.splats.as_ref().map_or(count, |sp| sp.pixels_per_dispatch).max(1);
        self.ctx.run(&what, |rec| {
            rec.fill(&self.counters, 0);
            rec.barrier();
            for (done, n) in self.ctx.info.dispatch_steps(samples) {
                for first in (first_pixel..first_pixel + count).step_by(chunk as usize) {
                    let pixels = chunk.min(first_pixel + count - first);
                    let groups =
                        crate::gpu::groups_for(pixels, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
                    let pt = PtPass {
                        first_sample: self.first_sample + self.stats.samples + done,
                        samples: n,
                        first_pixel: first,
                        pixel_count: pixels,
                    };
                    let bdpt;
                    let params: &[u8] = match &self.splats {
                        None => bytemuck::bytes_of(&pt),
                        Some(sp) => {
                            let f = self.strategies;
                            bdpt = BdptPass {
                                first_sample: pt.first_sample,
                                samples: n,
                                first_pixel: first,
                                pixel_count: pixels,
                                splat_scale: sp.scale,
                                only_s: f.only_s.map_or(-1, |s| s as i32),
                                only_t: f.only_t.map_or(-1, |t| t as i32),
                                unweighted: f.unweighted as u32,
                            };
                            bytemuck::bytes_of(&bdpt)
                        }
                    };
                    rec.dispatch(&self.kernel, &self.bindings, params, groups);
                    rec.barrier();
                }
            }
        })?;
        let counts: Vec<u32> = bytemuck::cast_slice(&self.counters.download()?).to_vec();
        self.stats.rays += counts[0] as u64;
        self.stats.guarded += counts[1] as u64;
        if let Some(sp) = &mut self.splats {
            sp.light_paths += samples as u64 * count as u64;
        }
        Ok(())
    }

    /// bdpt's light-tracing film and its scale from film units to pixel values.
    pub fn splat_film(&self) -> Option<(&Buffer, f64)> {
        self.splats.as_ref().map(|sp| (&sp.film, splat_scale(sp.light_paths, sp.scale, self.pixels() as u64)))
    }

    /// Renders until every pixel has `spp` samples, in passes of at most `per_pass`.
    pub fn render_to(&mut self, spp: u32, per_pass: u32) -> GpuResult<(Image, PtStats)> {
        while self.stats.samples < spp {
            self.pass(per_pass.max(1).min(spp - self.stats.samples))?;
        }
        Ok((self.image()?, self.stats))
    }

    /// Samples each pixel has: `stats.samples`, one more below `sweep.done`.
    pub fn samples_of(&self, pixel: u32) -> u32 {
        self.stats.samples + (pixel < self.sweep.done) as u32
    }

    /// The film's per-pixel sums (linear RGB and an unused fourth float), on the GPU.
    pub fn film(&self) -> &Buffer {
        &self.film
    }

    /// The mean of the samples so far, per pixel (bdpt: with the light-tracing splats).
    pub fn image(&self) -> GpuResult<Image> {
        let data = self.film.download()?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&data);
        let mut pixels: Vec<[f32; 3]> = sums.iter().enumerate().map(|(p, sum)| self.mean(p as u32, sum)).collect();
        if let Some((film, scale)) = self.splat_film() {
            let words: Vec<u32> = bytemuck::cast_slice(&film.download()?).to_vec();
            for (p, w) in pixels.iter_mut().zip(words.chunks_exact(FILM_WORDS)) {
                add_splats(p, w, scale);
            }
        }
        Ok(Image { width: self.width, height: self.height, pixels })
    }

    /// The raw sums of whole samples (a shard's part of a render; `PartialFilm::image` makes
    /// the same image from them as `image`).
    pub fn partial_film(&self) -> GpuResult<PartialFilm> {
        if self.sweep.done > 0 {
            return Err(GpuError::Limit("the film holds a sample in progress".into()));
        }
        let data = self.film.download()?;
        let sums = bytemuck::cast_slice::<u8, [f32; 4]>(&data).iter().map(|s| [s[0], s[1], s[2]]).collect();
        let splats = match &self.splats {
            None => None,
            Some(sp) => Some(crate::shard::Splats {
                words: bytemuck::cast_slice(&sp.film.download()?).to_vec(),
                light_paths: sp.light_paths,
                value_scale: sp.scale,
            }),
        };
        Ok(PartialFilm::Samples { sums, samples: self.stats.samples, splats })
    }

    /// One pixel's mean so far (reads back that pixel only).
    pub fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        let data = self.film.download_range(index as u64 * 16, 16)?;
        let mut p = self.mean(index, &bytemuck::pod_read_unaligned(&data));
        if let Some((film, scale)) = self.splat_film() {
            let bytes = FILM_WORDS as u64 * 4;
            let words: [u32; FILM_WORDS] =
                bytemuck::pod_read_unaligned(&film.download_range(index as u64 * bytes, bytes)?);
            add_splats(&mut p, &words, scale);
        }
        Ok(p)
    }

    fn mean(&self, pixel: u32, sum: &[f32; 4]) -> [f32; 3] {
        sample_mean([sum[0], sum[1], sum[2]], self.samples_of(pixel))
    }
}

/// Renders `spp` samples per pixel in passes of at most `per_pass` (the image does not depend
/// on the split).
pub fn render(
    ctx: &Arc<Context>,
    scene: &Arc<SceneBuffers>,
    frame: &GpuFrame,
    features: &Features,
    spp: u32,
    per_pass: u32,
) -> GpuResult<(Image, PtStats)> {
    PathTracer::new(ctx, scene, frame, features)?.render_to(spp, per_pass)
}
