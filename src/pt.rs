//! The path tracer: independent samples per pixel, accumulated on the GPU.

use crate::film::Image;
use crate::gpu::{Bindings, Buffer, BufferDesc, Context, GpuError, GpuResult, Kernel};
use crate::layout::{GpuFrame, PtPass};
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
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

pub struct PathTracer {
    ctx: Arc<Context>,
    kernel: Arc<Kernel>,
    bindings: Bindings,
    film: Buffer,
    counters: Buffer,
    _frame: Buffer,
    _scene: Arc<SceneBuffers>,
    width: u32,
    height: u32,
    /// Pixels that already have the sample in progress (a viewer slice may end inside a sample).
    pub sweep: Sweep,
    pub stats: PtStats,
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

impl PathTracer {
    pub fn new(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
    ) -> GpuResult<Self> {
        check_image_size(ctx, frame)?;
        let pixels = frame.width as u64 * frame.height as u64;
        let kernel = ctx.kernel("pt", &features.constants())?;
        let film = Buffer::new(ctx, BufferDesc::gpu_only("pt film", pixels * 16))?;
        let counters = Buffer::new(ctx, BufferDesc::gpu_only("pt counters", 8))?;
        let mut frame_buf = Buffer::new(ctx, BufferDesc::constants("frame", std::mem::size_of::<GpuFrame>() as u64))?;
        frame_buf.write_mapped(bytemuck::bytes_of(frame))?;
        let mut named: Vec<(&str, &Buffer)> = scene.bindings().to_vec();
        named.extend([("frame", &frame_buf), ("film", &film), ("counters", &counters)]);
        let bindings = Bindings::from_available(ctx, &kernel, &named)?;
        ctx.run("clear pt film", |rec| {
            rec.fill(&film, 0);
            rec.fill(&counters, 0);
        })?;
        Ok(PathTracer {
            ctx: ctx.clone(),
            kernel,
            bindings,
            film,
            counters,
            _frame: frame_buf,
            _scene: scene.clone(),
            width: frame.width,
            height: frame.height,
            sweep: Sweep::new(frame.width * frame.height),
            stats: PtStats::default(),
        })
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
        let groups = crate::gpu::groups_for(count, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
        let what = format!(
            "path tracing samples {}..{} of pixels {first_pixel}..{}",
            self.stats.samples,
            self.stats.samples + samples,
            first_pixel + count
        );
        self.ctx.run(&what, |rec| {
            rec.fill(&self.counters, 0);
            rec.barrier();
            for (done, n) in self.ctx.info.dispatch_steps(samples) {
                let params =
                    PtPass { first_sample: self.stats.samples + done, samples: n, first_pixel, pixel_count: count };
                rec.dispatch(&self.kernel, &self.bindings, bytemuck::bytes_of(&params), groups);
                rec.barrier();
            }
        })?;
        let counts: Vec<u32> = bytemuck::cast_slice(&self.counters.download()?).to_vec();
        self.stats.rays += counts[0] as u64;
        self.stats.guarded += counts[1] as u64;
        Ok(())
    }

    /// Samples each pixel has: `stats.samples`, one more below `sweep.done`.
    pub fn samples_of(&self, pixel: u32) -> u32 {
        self.stats.samples + (pixel < self.sweep.done) as u32
    }

    /// The film's per-pixel sums (linear RGB and an unused fourth float), on the GPU.
    pub fn film(&self) -> &Buffer {
        &self.film
    }

    /// The mean of the samples so far, per pixel.
    pub fn image(&self) -> GpuResult<Image> {
        let data = self.film.download()?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&data);
        let pixels = sums.iter().enumerate().map(|(p, sum)| self.mean(p as u32, sum)).collect();
        Ok(Image { width: self.width, height: self.height, pixels })
    }

    /// One pixel's mean so far (reads back that pixel only).
    pub fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        let data = self.film.download_range(index as u64 * 16, 16)?;
        Ok(self.mean(index, &bytemuck::pod_read_unaligned(&data)))
    }

    fn mean(&self, pixel: u32, sum: &[f32; 4]) -> [f32; 3] {
        let scale = 1.0 / self.samples_of(pixel).max(1) as f32;
        [sum[0] * scale, sum[1] * scale, sum[2] * scale]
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
    let mut pt = PathTracer::new(ctx, scene, frame, features)?;
    while pt.stats.samples < spp {
        pt.pass(per_pass.max(1).min(spp - pt.stats.samples))?;
    }
    Ok((pt.image()?, pt.stats))
}
