//! The viewer's display image: a kernel tonemaps the film straight into an image that egui
//! samples, so the displayed pixels never leave the GPU.

use crate::film::ToneCurve;
use crate::gpu::{groups_for, Bindings, Context, GpuResult, ImageUse, Kernel, Recorder, StorageImage};
use crate::integrator::Integrator;
use crate::layout::DisplayParams;
use std::sync::Arc;

/// Immediates of shaders/view_tonemap.wgsl.
pub struct Display {
    ctx: Arc<Context>,
    kernel: Arc<Kernel>,
    bindings: Bindings,
    pub image: StorageImage,
}

impl Display {
    /// A display of the integrator's film (width x height pixels).
    pub fn new(ctx: &Arc<Context>, integrator: &Integrator, width: u32, height: u32) -> GpuResult<Self> {
        let image = StorageImage::new(ctx, "display", width, height)?;
        let (kernel, bindings) = Self::bind(ctx, integrator, &image)?;
        Ok(Display { ctx: ctx.clone(), kernel, bindings, image })
    }

    fn bind(ctx: &Arc<Context>, integrator: &Integrator, image: &StorageImage) -> GpuResult<(Arc<Kernel>, Bindings)> {
        let view = integrator.film_view();
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let constants = [("FIXED_POINT_FILM", flag(view.fixed_point)), ("LIGHT_SPLATS", flag(view.splats.is_some()))];
        let kernel = ctx.kernel("view_tonemap", &constants)?;
        // Without splats the binding is never read (LIGHT_SPLATS is off), but it is declared.
        let buffers = [("film", view.buffer), ("splats", view.splats.as_ref().map_or(view.buffer, |s| s.buffer))];
        let bindings = Bindings::with_images(ctx, &kernel, &buffers, &[("image", image.binding())])?;
        Ok((kernel, bindings))
    }

    /// Shows another integrator (after a restart) in the same image.
    pub fn rebind(&mut self, integrator: &Integrator) -> GpuResult<()> {
        (self.kernel, self.bindings) = Self::bind(&self.ctx, integrator, &self.image)?;
        Ok(())
    }

    /// Records the tonemap of the integrator's film so far, leaving the image ready to sample.
    pub fn record(&mut self, rec: &mut Recorder, integrator: &Integrator, exposure: f32, curve: ToneCurve) {
        let view = integrator.film_view();
        let params = DisplayParams {
            width: self.image.width,
            height: self.image.height,
            film_scale: view.scale,
            splat_scale: view.splats.as_ref().map_or(0.0, |s| s.scale),
            splat_first_pixel: view.splats.as_ref().map_or(0, |s| s.first_pixel),
            part_scale: view.part_scale,
            part_first_pixel: view.part_first_pixel,
            exposure_scale: exposure.exp2(),
            curve: curve.index(),
            samples: view.samples,
            sweep_pixels: view.sweep_pixels,
        };
        let pixels = self.image.width * self.image.height;
        let groups = groups_for(pixels, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
        // The film was written by earlier submissions.
        rec.barrier();
        rec.transition(&mut self.image, ImageUse::KernelWrite);
        rec.dispatch(&self.kernel, &self.bindings, bytemuck::bytes_of(&params), groups);
        rec.transition(&mut self.image, ImageUse::Sampled);
    }
}
