//! The path tracer: independent samples per pixel, accumulated on the GPU.

use crate::film::Image;
use crate::gpu::{Bindings, Buffer, BufferDesc, Context, GpuError, GpuResult, Kernel};
use crate::layout::GpuFrame;
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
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
        let mut frame_buf = Buffer::new(ctx, BufferDesc::uniform("frame", std::mem::size_of::<GpuFrame>() as u64))?;
        frame_buf.write_mapped(bytemuck::bytes_of(frame))?;
        let mut named: Vec<(&str, &Buffer)> = scene.bindings().to_vec();
        named.extend([("frame", &frame_buf), ("film", &film), ("counters", &counters)]);
        let bindings = Bindings::new(ctx, &kernel, &named)?;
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
            stats: PtStats::default(),
        })
    }

    /// Adds `samples` samples to every pixel. The image depends only on the seed and the total:
    /// sample k of a pixel uses the same numbers whatever passes it was split into.
    pub fn pass(&mut self, samples: u32) -> GpuResult<()> {
        let pixels = self.width * self.height;
        let groups = crate::gpu::groups_for(pixels, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
        let immediates: [u32; 2] = [self.stats.samples, samples];
        let what = format!("path tracing samples {}..{}", self.stats.samples, self.stats.samples + samples);
        self.ctx.run(&what, |rec| {
            rec.fill(&self.counters, 0);
            rec.barrier();
            rec.dispatch(&self.kernel, &self.bindings, bytemuck::bytes_of(&immediates), groups);
        })?;
        let counts: Vec<u32> = bytemuck::cast_slice(&self.counters.download()?).to_vec();
        self.stats.samples += samples;
        self.stats.rays += counts[0] as u64;
        self.stats.guarded += counts[1] as u64;
        Ok(())
    }

    /// The mean of the samples so far, per pixel.
    pub fn image(&self) -> GpuResult<Image> {
        let data = self.film.download()?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&data);
        let scale = 1.0 / self.stats.samples.max(1) as f32;
        let pixels = sums.iter().map(|s| [s[0] * scale, s[1] * scale, s[2] * scale]).collect();
        Ok(Image { width: self.width, height: self.height, pixels })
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
