//! Showing egui in a window on the compute device: the swapchain, one render pass, and a frame
//! that first records compute work (the viewer's tonemap) and then egui's draw, in one submission.
//! One frame is in flight at a time: the viewer renders between frames on the same queue anyway.

use super::context::Context;
use super::error::{GpuError, GpuResult};
use super::image::StorageImage;
use super::submit::{Recorder, SUBMIT_TIMEOUT_S};
use ash::{khr, vk};
use egui_ash_renderer::allocator::DefaultAllocator;
use egui_ash_renderer::{Options, RenderMode, Renderer};
use std::sync::Arc;

/// What a frame showed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameOutcome {
    Presented,
    /// The window is minimized or being resized: nothing was drawn; try again next frame.
    Skipped,
}

struct Swapchain {
    raw: vk::SwapchainKHR,
    extent: vk::Extent2D,
    views: Vec<vk::ImageView>,
    framebuffers: Vec<vk::Framebuffer>,
    /// Signalled when a swapchain image's drawing is done; one per image, because presentation
    /// may still wait on the previous one.
    rendered: Vec<vk::Semaphore>,
}

pub struct Presenter {
    ctx: Arc<Context>,
    loader: khr::swapchain::Device,
    format: vk::SurfaceFormatKHR,
    render_pass: vk::RenderPass,
    swapchain: Option<Swapchain>,
    stale: bool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    acquired: vk::Semaphore,
    renderer: Option<Renderer<DefaultAllocator>>,
    user_layout: vk::DescriptorSetLayout,
    user_pool: vk::DescriptorPool,
}

fn gpu_err(e: egui_ash_renderer::RendererError) -> GpuError {
    GpuError::NoPresentation(format!("egui renderer: {e}"))
}

impl Presenter {
    /// A presenter for the context's window (see [`Context::for_window`]).
    pub fn new(ctx: &Arc<Context>) -> GpuResult<Self> {
        let (surface_loader, surface) = ctx
            .surface
            .as_ref()
            .ok_or_else(|| GpuError::NoPresentation("this context was not opened for a window".into()))?;
        let d = &ctx.device;
        let formats = unsafe { surface_loader.get_physical_device_surface_formats(ctx.physical, *surface)? };
        // An sRGB target lets the hardware encode; the renderer is told which it got.
        let format = [vk::Format::B8G8R8A8_SRGB, vk::Format::R8G8B8A8_SRGB, vk::Format::B8G8R8A8_UNORM]
            .iter()
            .find_map(|f| formats.iter().find(|s| s.format == *f))
            .or(formats.first())
            .copied()
            .ok_or_else(|| GpuError::NoPresentation("the window surface offers no image format".into()))?;
        let attachment = [vk::AttachmentDescription::default()
            .format(format.format)
            .samples(vk::SampleCountFlags::TYPE_1)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .initial_layout(vk::ImageLayout::UNDEFINED)
            .final_layout(vk::ImageLayout::PRESENT_SRC_KHR)];
        let color = [vk::AttachmentReference::default().layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)];
        let subpass = [vk::SubpassDescription::default()
            .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
            .color_attachments(&color)];
        let dependency = [vk::SubpassDependency::default()
            .src_subpass(vk::SUBPASS_EXTERNAL)
            .src_stage_mask(vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT)
            .dst_stage_mask(vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT)
            .dst_access_mask(vk::AccessFlags::COLOR_ATTACHMENT_WRITE)];
        let render_pass = unsafe {
            d.create_render_pass(
                &vk::RenderPassCreateInfo::default()
                    .attachments(&attachment)
                    .subpasses(&subpass)
                    .dependencies(&dependency),
                None,
            )?
        };
        let cmd = unsafe {
            d.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(*ctx.command_pool.lock().unwrap())
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )?[0]
        };
        let fence =
            unsafe { d.create_fence(&vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED), None)? };
        let acquired = unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None)? };
        let user_layout = egui_ash_renderer::vulkan::create_vulkan_descriptor_set_layout(d).map_err(gpu_err)?;
        let user_pool = egui_ash_renderer::vulkan::create_vulkan_descriptor_pool(d, 4).map_err(gpu_err)?;
        let mut presenter = Presenter {
            ctx: ctx.clone(),
            loader: khr::swapchain::Device::new(&ctx.instance, d),
            format,
            render_pass,
            swapchain: None,
            stale: true,
            cmd,
            fence,
            acquired,
            renderer: None,
            user_layout,
            user_pool,
        };
        let options = Options {
            in_flight_frames: 1,
            srgb_framebuffer: matches!(format.format, vk::Format::B8G8R8A8_SRGB | vk::Format::R8G8B8A8_SRGB),
            ..Default::default()
        };
        let memory = unsafe { ctx.instance.get_physical_device_memory_properties(ctx.physical) };
        presenter.renderer = Some(
            Renderer::with_allocator(
                DefaultAllocator::new(memory),
                d.clone(),
                RenderMode::RenderPass(render_pass),
                options,
            )
            .map_err(gpu_err)?,
        );
        Ok(presenter)
    }

    /// Largest texture side egui may ask for.
    pub fn max_texture_side(&self) -> usize {
        self.ctx.info.max_image_dimension_2d as usize
    }

    /// Makes `image` drawable by egui (sampled through its sRGB view).
    pub fn register(&mut self, image: &StorageImage) -> GpuResult<egui::TextureId> {
        let set = egui_ash_renderer::vulkan::create_vulkan_descriptor_set(
            &self.ctx.device,
            self.user_layout,
            self.user_pool,
            image.sampled_view,
            image.sampler,
        )
        .map_err(gpu_err)?;
        Ok(self.renderer.as_mut().unwrap().add_user_texture(set))
    }

    /// Draws one frame of `size` pixels: `before` records compute work, then egui's primitives
    /// are drawn over a cleared target, then presented. Waits until the frame is done. Applies
    /// and empties `textures` (egui's texture changes), whether or not the frame is drawn.
    pub fn frame(
        &mut self,
        size: [u32; 2],
        textures: &mut egui::TexturesDelta,
        primitives: &[egui::ClippedPrimitive],
        pixels_per_point: f32,
        before: impl FnOnce(&mut Recorder),
    ) -> GpuResult<FrameOutcome> {
        self.upload_textures(textures)?;
        let outcome = self.draw(size, primitives, pixels_per_point, before);
        // After the frame has finished (draw waits for it), or when nothing was drawn.
        for id in textures.free.drain() {
            self.renderer.as_mut().unwrap().free_texture(id).map_err(gpu_err)?;
        }
        textures.clear();
        outcome
    }

    fn draw(
        &mut self,
        size: [u32; 2],
        primitives: &[egui::ClippedPrimitive],
        pixels_per_point: f32,
        before: impl FnOnce(&mut Recorder),
    ) -> GpuResult<FrameOutcome> {
        let d = self.ctx.device.clone();
        if size[0] == 0 || size[1] == 0 {
            return Ok(FrameOutcome::Skipped);
        }
        let extent_now = self.swapchain.as_ref().map(|s| s.extent);
        if self.stale || extent_now != Some(vk::Extent2D { width: size[0], height: size[1] }) {
            self.rebuild(size)?;
        }
        let Some(sc) = &self.swapchain else { return Ok(FrameOutcome::Skipped) };
        let index = match unsafe { self.loader.acquire_next_image(sc.raw, u64::MAX, self.acquired, vk::Fence::null()) }
        {
            Ok((i, suboptimal)) => {
                self.stale |= suboptimal;
                i
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.stale = true;
                return Ok(FrameOutcome::Skipped);
            }
            Err(e) => return Err(GpuError::while_running(e, "acquiring a window image")),
        };
        unsafe {
            d.reset_fences(&[self.fence])?;
            d.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())?;
            d.begin_command_buffer(
                self.cmd,
                &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
        }
        let mut rec = Recorder::external(&self.ctx, self.cmd);
        before(&mut rec);
        let clear = [vk::ClearValue { color: vk::ClearColorValue { float32: [0.08, 0.08, 0.08, 1.0] } }];
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(self.render_pass)
            .framebuffer(sc.framebuffers[index as usize])
            .render_area(vk::Rect2D { offset: vk::Offset2D::default(), extent: sc.extent })
            .clear_values(&clear);
        unsafe { d.cmd_begin_render_pass(self.cmd, &begin, vk::SubpassContents::INLINE) };
        let drawn = self.renderer.as_mut().unwrap().cmd_draw(self.cmd, sc.extent, pixels_per_point, primitives);
        unsafe {
            d.cmd_end_render_pass(self.cmd);
            d.end_command_buffer(self.cmd)?;
        }
        drawn.map_err(gpu_err)?;
        let waits = [self.acquired];
        let stages = [vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::COMPUTE_SHADER];
        let signals = [sc.rendered[index as usize]];
        let cmds = [self.cmd];
        let submit = vk::SubmitInfo::default()
            .wait_semaphores(&waits)
            .wait_dst_stage_mask(&stages)
            .command_buffers(&cmds)
            .signal_semaphores(&signals);
        let queue = *self.ctx.queue.lock().unwrap();
        unsafe { d.queue_submit(queue, &[submit], self.fence) }
            .map_err(|e| GpuError::while_running(e, "drawing the window"))?;
        let swapchains = [sc.raw];
        let indices = [index];
        let present =
            vk::PresentInfoKHR::default().wait_semaphores(&signals).swapchains(&swapchains).image_indices(&indices);
        match unsafe { self.loader.queue_present(queue, &present) } {
            Ok(suboptimal) => self.stale |= suboptimal,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
            Err(e) => return Err(GpuError::while_running(e, "presenting the window")),
        }
        match unsafe { d.wait_for_fences(&[self.fence], true, SUBMIT_TIMEOUT_S * 1_000_000_000) } {
            Ok(()) => {}
            Err(vk::Result::TIMEOUT) => {
                return Err(GpuError::Timeout { what: "drawing the window".into(), seconds: SUBMIT_TIMEOUT_S })
            }
            Err(e) => return Err(GpuError::while_running(e, "drawing the window")),
        }
        Ok(FrameOutcome::Presented)
    }

    fn upload_textures(&mut self, textures: &mut egui::TexturesDelta) -> GpuResult<()> {
        let queue = *self.ctx.queue.lock().unwrap();
        let pool = self.ctx.command_pool.lock().unwrap();
        for (id, deltas) in textures.set.drain() {
            for delta in deltas {
                self.renderer.as_mut().unwrap().set_texture(queue, *pool, id, &delta).map_err(gpu_err)?;
            }
        }
        Ok(())
    }

    fn rebuild(&mut self, size: [u32; 2]) -> GpuResult<()> {
        let (surface_loader, surface) = self.ctx.surface.as_ref().unwrap();
        let d = &self.ctx.device;
        unsafe { d.device_wait_idle()? };
        let caps = unsafe { surface_loader.get_physical_device_surface_capabilities(self.ctx.physical, *surface)? };
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: size[0].clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: size[1].clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        let old = self.swapchain.take();
        if extent.width == 0 || extent.height == 0 {
            if let Some(old) = old {
                self.destroy_swapchain(old);
            }
            return Ok(());
        }
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let modes = unsafe { surface_loader.get_physical_device_surface_present_modes(self.ctx.physical, *surface)? };
        // Mailbox, where offered, does not block on the display's refresh; FIFO is always there.
        let mode = if modes.contains(&vk::PresentModeKHR::MAILBOX) {
            vk::PresentModeKHR::MAILBOX
        } else {
            vk::PresentModeKHR::FIFO
        };
        let alpha = if caps.supported_composite_alpha.contains(vk::CompositeAlphaFlagsKHR::OPAQUE) {
            vk::CompositeAlphaFlagsKHR::OPAQUE
        } else {
            vk::CompositeAlphaFlagsKHR::INHERIT
        };
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(*surface)
            .min_image_count(count)
            .image_format(self.format.format)
            .image_color_space(self.format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::COLOR_ATTACHMENT)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(alpha)
            .present_mode(mode)
            .clipped(true)
            .old_swapchain(old.as_ref().map_or(vk::SwapchainKHR::null(), |o| o.raw));
        let created = unsafe { self.loader.create_swapchain(&info, None) };
        if let Some(old) = old {
            self.destroy_swapchain(old);
        }
        let raw = created?;
        let images = unsafe { self.loader.get_swapchain_images(raw)? };
        let mut sc = Swapchain { raw, extent, views: Vec::new(), framebuffers: Vec::new(), rendered: Vec::new() };
        for image in images {
            let view = unsafe {
                d.create_image_view(
                    &vk::ImageViewCreateInfo::default()
                        .image(image)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(self.format.format)
                        .subresource_range(super::image::color_range()),
                    None,
                )?
            };
            sc.views.push(view);
            let attachments = [view];
            let framebuffer = unsafe {
                d.create_framebuffer(
                    &vk::FramebufferCreateInfo::default()
                        .render_pass(self.render_pass)
                        .attachments(&attachments)
                        .width(extent.width)
                        .height(extent.height)
                        .layers(1),
                    None,
                )?
            };
            sc.framebuffers.push(framebuffer);
            sc.rendered.push(unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None)? });
        }
        self.swapchain = Some(sc);
        self.stale = false;
        Ok(())
    }

    fn destroy_swapchain(&self, sc: Swapchain) {
        let d = &self.ctx.device;
        unsafe {
            for f in sc.framebuffers {
                d.destroy_framebuffer(f, None);
            }
            for v in sc.views {
                d.destroy_image_view(v, None);
            }
            for s in sc.rendered {
                d.destroy_semaphore(s, None);
            }
            self.loader.destroy_swapchain(sc.raw, None);
        }
    }
}

impl Drop for Presenter {
    fn drop(&mut self) {
        let d = self.ctx.device.clone();
        unsafe {
            let _ = d.device_wait_idle();
        }
        // The renderer frees its own Vulkan objects on drop.
        self.renderer = None;
        if let Some(sc) = self.swapchain.take() {
            self.destroy_swapchain(sc);
        }
        unsafe {
            d.destroy_descriptor_pool(self.user_pool, None);
            d.destroy_descriptor_set_layout(self.user_layout, None);
            d.destroy_semaphore(self.acquired, None);
            d.destroy_fence(self.fence, None);
            d.free_command_buffers(*self.ctx.command_pool.lock().unwrap(), &[self.cmd]);
            d.destroy_render_pass(self.render_pass, None);
        }
    }
}
