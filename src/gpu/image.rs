//! A 2D RGBA8 image that a kernel writes (storage view, UNORM: the kernel stores sRGB-encoded
//! bytes) and a fragment shader samples (sRGB view: the hardware decodes to linear), so the
//! displayed image never leaves the GPU.

use super::buffer::{Buffer, BufferDesc};
use super::context::Context;
use super::error::{GpuError, GpuResult};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// How the image is used next: written by a kernel or sampled by a fragment shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageUse {
    KernelWrite,
    Sampled,
    /// Copied to a buffer (to read it back).
    CopySource,
}

pub struct StorageImage {
    pub raw: vk::Image,
    pub storage_view: vk::ImageView,
    pub sampled_view: vk::ImageView,
    pub sampler: vk::Sampler,
    pub width: u32,
    pub height: u32,
    /// The layout the last recorded transition left it in.
    pub(crate) layout: vk::ImageLayout,
    allocation: Option<Allocation>,
    ctx: Arc<Context>,
}

const STORAGE_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
const SAMPLED_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;

impl StorageImage {
    pub fn new(ctx: &Arc<Context>, name: &str, width: u32, height: u32) -> GpuResult<Self> {
        let limit = ctx.info.max_image_dimension_2d;
        if width == 0 || height == 0 || width > limit || height > limit {
            return Err(GpuError::Limit(format!(
                "image '{name}' of {width}x{height} is outside 1..={limit} pixels per side on {}",
                ctx.info.name
            )));
        }
        let d = &ctx.device;
        let info = vk::ImageCreateInfo::default()
            .flags(vk::ImageCreateFlags::MUTABLE_FORMAT)
            .image_type(vk::ImageType::TYPE_2D)
            .format(STORAGE_FORMAT)
            .extent(vk::Extent3D { width, height, depth: 1 })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let raw = unsafe { d.create_image(&info, None)? };
        let mut image = StorageImage {
            raw,
            storage_view: vk::ImageView::null(),
            sampled_view: vk::ImageView::null(),
            sampler: vk::Sampler::null(),
            width,
            height,
            layout: vk::ImageLayout::UNDEFINED,
            allocation: None,
            ctx: ctx.clone(),
        };
        // From here on, Drop frees whatever was created.
        image.allocation = Some(bind_memory(ctx, name, raw)?);
        // Each view is limited to its use: sRGB formats are not storage formats.
        let view = |format, usage| {
            let mut usage = vk::ImageViewUsageCreateInfo::default().usage(usage);
            let info = vk::ImageViewCreateInfo::default()
                .image(raw)
                .view_type(vk::ImageViewType::TYPE_2D)
                .format(format)
                .subresource_range(color_range())
                .push_next(&mut usage);
            unsafe { d.create_image_view(&info, None) }
        };
        image.storage_view = view(STORAGE_FORMAT, vk::ImageUsageFlags::STORAGE)?;
        image.sampled_view = view(SAMPLED_FORMAT, vk::ImageUsageFlags::SAMPLED)?;
        // Nearest when magnified, so a zoomed-in view shows the film's pixels as they are.
        let sampler = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::NEAREST)
            .min_filter(vk::Filter::LINEAR)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE);
        image.sampler = unsafe { d.create_sampler(&sampler, None)? };
        ctx.set_name(raw, name);
        Ok(image)
    }
}

impl StorageImage {
    /// Reads the image back: RGBA8 rows from the top (the bytes the kernel stored).
    pub fn download(&mut self) -> GpuResult<Vec<u8>> {
        let bytes = self.width as u64 * self.height as u64 * 4;
        let staging = Buffer::new(
            &self.ctx,
            BufferDesc {
                name: "display (download)".into(),
                size: bytes,
                usage: vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuToCpu,
            },
        )?;
        let ctx = self.ctx.clone();
        ctx.run("reading the display image", |rec| {
            rec.transition(self, ImageUse::CopySource);
            let region = vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default().aspect_mask(vk::ImageAspectFlags::COLOR).layer_count(1),
                )
                .image_extent(vk::Extent3D { width: self.width, height: self.height, depth: 1 });
            unsafe {
                ctx.device.cmd_copy_image_to_buffer(
                    rec.cmd,
                    self.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    staging.raw,
                    &[region],
                )
            };
        })?;
        staging.read_mapped()
    }
}

/// Device memory for `raw`, bound to it.
pub(crate) fn bind_memory(ctx: &Context, name: &str, raw: vk::Image) -> GpuResult<Allocation> {
    let requirements = unsafe { ctx.device.get_image_memory_requirements(raw) };
    let allocation = ctx
        .allocator
        .lock()
        .unwrap()
        .allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })
        .map_err(|source| GpuError::Allocation { name: name.into(), source })?;
    unsafe { ctx.device.bind_image_memory(raw, allocation.memory(), allocation.offset())? };
    Ok(allocation)
}

/// Destroys `raw` (its views already destroyed) and frees its memory, the reverse of
/// `bind_memory`.
pub(crate) fn destroy(ctx: &Context, raw: vk::Image, allocation: Option<Allocation>) {
    unsafe { ctx.device.destroy_image(raw, None) };
    if let Some(a) = allocation {
        let _ = ctx.allocator.lock().unwrap().free(a);
    }
}

pub(crate) fn color_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange::default().aspect_mask(vk::ImageAspectFlags::COLOR).level_count(1).layer_count(1)
}

impl Drop for StorageImage {
    fn drop(&mut self) {
        let d = &self.ctx.device;
        unsafe {
            d.destroy_sampler(self.sampler, None);
            d.destroy_image_view(self.sampled_view, None);
            d.destroy_image_view(self.storage_view, None);
        }
        destroy(&self.ctx, self.raw, self.allocation.take());
    }
}
