//! Data that kernels read at addresses that differ between lanes (the scene's BVH nodes,
//! triangles, shading records and materials; bdpt's subpath vertices, written too), in a 2D-array
//! RGBA32UI storage image read with textureLoad: texel k is at column k mod 2^DATA_ROW_BITS of row k >> DATA_ROW_BITS, in layers
//! of 2^layer_row_bits rows (shaders/shared/scene.wgsl `data_texel`).
//!
//! Why an image: llvmpipe turns each storage-buffer load at an address that differs between
//! lanes into a loop over the lanes, while an image load is one gather. The BVH traversal reads
//! its nodes and triangles at such addresses: with them in images the path tracer ran 3.3x as
//! fast on lavapipe (Cornell box, bit-identical images), and 10-15% more with shading and
//! materials. Layers also lift the 128 MiB that one storage binding holds there.

use super::buffer::{Buffer, BufferDesc};
use super::context::Context;
use super::error::{GpuError, GpuResult};
use super::image::{bind_memory, color_range, destroy};
use ash::vk;
use gpu_allocator::vulkan::Allocation;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// Texels per row, as a power of two: 4096, the least maxImageDimension2D Vulkan allows
/// (shaders/shared/scene.wgsl DATA_ROW_BITS).
pub const DATA_ROW_BITS: u32 = 12;
pub const TEXEL_BYTES: u64 = 16;
pub const FORMAT: vk::Format = vk::Format::R32G32B32A32_UINT;

/// What a device allows of one data image (the format's image properties).
#[derive(Clone, Copy, Debug, Default)]
pub struct DataImageLimits {
    /// Rows per layer (the image's height).
    pub max_rows: u32,
    pub max_layers: u32,
    pub max_bytes: u64,
}

/// The rows of one layer, as a power of two: the scene's kernels are compiled with it
/// (override DATA_LAYER_ROW_BITS).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DataLayout {
    pub layer_row_bits: u32,
}

impl DataLayout {
    /// The largest layers the device allows.
    pub fn for_device(limits: &DataImageLimits) -> Self {
        DataLayout { layer_row_bits: limits.max_rows.max(1).ilog2() }
    }

    /// (rows of the image, layers) holding `texels`: one layer as high as needed, or full layers.
    pub fn extent(&self, texels: u64) -> (u32, u32) {
        let rows = texels.div_ceil(1 << DATA_ROW_BITS).max(1);
        let layer_rows = 1u64 << self.layer_row_bits;
        if rows <= layer_rows {
            (rows as u32, 1)
        } else {
            (layer_rows as u32, rows.div_ceil(layer_rows).min(u32::MAX as u64) as u32)
        }
    }

    /// The most texels one image holds on the device in this layout.
    pub fn capacity(&self, limits: &DataImageLimits) -> u64 {
        let rows = (1u64 << self.layer_row_bits).min(limits.max_rows as u64) * limits.max_layers as u64;
        (rows << DATA_ROW_BITS).min(limits.max_bytes / TEXEL_BYTES)
    }

    /// Checks that `texels` fit the device in this layout; the error names the data and the limit.
    pub fn check(&self, name: &str, texels: u64, limits: &DataImageLimits, device: &str) -> GpuResult<()> {
        let (rows, layers) = self.extent(texels);
        let bytes = (rows as u64) * (layers as u64) * (TEXEL_BYTES << DATA_ROW_BITS);
        let refuse = |what: String| {
            Err(GpuError::Limit(format!(
                "{name}: {texels} texels of {TEXEL_BYTES} bytes ({layers} layers of {rows} rows of {} \
                 texels); {device} allows {what}",
                1u32 << DATA_ROW_BITS
            )))
        };
        if rows > limits.max_rows {
            return refuse(format!("{} rows per layer", limits.max_rows));
        }
        if layers > limits.max_layers {
            return refuse(format!("{} layers", limits.max_layers));
        }
        if bytes > limits.max_bytes {
            return refuse(format!("{} bytes per image", limits.max_bytes));
        }
        Ok(())
    }
}

/// One data image, ready for kernels (layout GENERAL).
pub struct DataImage {
    raw: vk::Image,
    pub(crate) view: vk::ImageView,
    bytes: u64,
    rows: u32,
    layers: u32,
    allocation: Option<Allocation>,
    ctx: Arc<Context>,
}

impl DataImage {
    /// Uploads `texels` in `layout`; texels past their end read as zero.
    pub fn upload(ctx: &Arc<Context>, name: &str, texels: &[[u32; 4]], layout: DataLayout) -> GpuResult<Self> {
        let image = Self::create(ctx, name, texels.len() as u64, layout)?;
        image.fill(name, Some(texels))?;
        Ok(image)
    }

    /// An image of at least `texels` that kernels write before they read it (bdpt's subpath
    /// vertices); its contents start undefined.
    pub fn scratch(ctx: &Arc<Context>, name: &str, texels: u64, layout: DataLayout) -> GpuResult<Self> {
        let image = Self::create(ctx, name, texels, layout)?;
        image.fill(name, None)?;
        Ok(image)
    }

    fn create(ctx: &Arc<Context>, name: &str, texels: u64, layout: DataLayout) -> GpuResult<Self> {
        let limits = ctx.info.data_image;
        layout.check(name, texels, &limits, &ctx.info.name)?;
        let (rows, layers) = layout.extent(texels);
        let width = 1u32 << DATA_ROW_BITS;
        let d = &ctx.device;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(FORMAT)
            .extent(vk::Extent3D { width, height: rows, depth: 1 })
            .mip_levels(1)
            .array_layers(layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_DST)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let raw = unsafe { d.create_image(&info, None)? };
        let bytes = rows as u64 * layers as u64 * (TEXEL_BYTES << DATA_ROW_BITS);
        // From here on, Drop frees whatever was created.
        let mut image =
            DataImage { raw, view: vk::ImageView::null(), bytes, rows, layers, allocation: None, ctx: ctx.clone() };
        image.allocation = Some(bind_memory(ctx, name, raw)?);
        let view = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(vk::ImageViewType::TYPE_2D_ARRAY)
            .format(FORMAT)
            .subresource_range(color_range().layer_count(layers));
        image.view = unsafe { d.create_image_view(&view, None)? };
        ctx.set_name(raw, name);
        Ok(image)
    }

    /// Device memory, bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    pub fn layers(&self) -> u32 {
        self.layers
    }

    pub fn texels(&self) -> u64 {
        ((self.rows as u64) * (self.layers as u64)) << DATA_ROW_BITS
    }

    /// Replaces the contents with `texels` (texels past their end read as zero).
    pub fn write(&self, name: &str, texels: &[[u32; 4]]) -> GpuResult<()> {
        if texels.len() as u64 > self.texels() {
            return Err(GpuError::Limit(format!("{name}: {} texels for an image of {}", texels.len(), self.texels())));
        }
        self.fill(name, Some(texels))
    }

    /// Copies `texels` in through a staging buffer (None: leaves the contents undefined) and
    /// leaves the image in layout GENERAL, for kernels.
    fn fill(&self, name: &str, texels: Option<&[[u32; 4]]>) -> GpuResult<()> {
        let (rows, layers) = (self.rows, self.layers);
        let staging = match texels {
            Some(texels) => {
                let mut padded = texels.to_vec();
                padded.resize((rows as usize * layers as usize) << DATA_ROW_BITS, [0; 4]);
                let data: &[u8] = bytemuck::cast_slice(&padded);
                let desc =
                    BufferDesc::staging(&format!("{name} (upload)"), data.len() as u64, MemoryLocation::CpuToGpu);
                let mut staging = Buffer::new(&self.ctx, desc)?;
                staging.write_mapped(data)?;
                Some(staging)
            }
            None => None,
        };
        let d = &self.ctx.device;
        let range = color_range().layer_count(layers);
        let barrier = |old, new, src, dst| {
            vk::ImageMemoryBarrier::default()
                .src_access_mask(src)
                .dst_access_mask(dst)
                .old_layout(old)
                .new_layout(new)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(self.raw)
                .subresource_range(range)
        };
        self.ctx.run(&format!("prepare {name}"), |rec| {
            use vk::{AccessFlags as A, ImageLayout as L, PipelineStageFlags as S};
            let none = vk::DependencyFlags::empty();
            let access = A::SHADER_READ | A::SHADER_WRITE;
            let Some(staging) = &staging else {
                let to_use = barrier(L::UNDEFINED, L::GENERAL, A::empty(), access);
                unsafe {
                    d.cmd_pipeline_barrier(rec.cmd, S::TOP_OF_PIPE, S::COMPUTE_SHADER, none, &[], &[], &[to_use])
                };
                return;
            };
            let region = vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default().aspect_mask(vk::ImageAspectFlags::COLOR).layer_count(layers),
                )
                .image_extent(vk::Extent3D { width: 1 << DATA_ROW_BITS, height: rows, depth: 1 });
            let to_copy = barrier(L::UNDEFINED, L::TRANSFER_DST_OPTIMAL, A::empty(), A::TRANSFER_WRITE);
            let to_use = barrier(L::TRANSFER_DST_OPTIMAL, L::GENERAL, A::TRANSFER_WRITE, access);
            unsafe {
                d.cmd_pipeline_barrier(rec.cmd, S::TOP_OF_PIPE, S::TRANSFER, none, &[], &[], &[to_copy]);
                d.cmd_copy_buffer_to_image(rec.cmd, staging.raw, self.raw, L::TRANSFER_DST_OPTIMAL, &[region]);
                d.cmd_pipeline_barrier(rec.cmd, S::TRANSFER, S::COMPUTE_SHADER, none, &[], &[], &[to_use]);
            }
        })
    }
}

impl Drop for DataImage {
    fn drop(&mut self) {
        unsafe { self.ctx.device.destroy_image_view(self.view, None) };
        destroy(&self.ctx, self.raw, self.allocation.take());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: DataImageLimits = DataImageLimits { max_rows: 16384, max_layers: 2048, max_bytes: 1 << 34 };

    #[test]
    fn small_data_takes_one_layer_of_the_rows_it_needs_and_large_data_full_layers() {
        let layout = DataLayout::for_device(&LIMITS);
        assert_eq!(layout.layer_row_bits, 14);
        assert_eq!(layout.extent(0), (1, 1));
        assert_eq!(layout.extent(4096), (1, 1));
        assert_eq!(layout.extent(4097), (2, 1));
        assert_eq!(layout.extent(16384 << 12), (16384, 1));
        assert_eq!(layout.extent((16384 << 12) + 1), (16384, 2));
        let tiny = DataLayout { layer_row_bits: 0 };
        assert_eq!(tiny.extent(3 * 4096 + 1), (1, 4));
    }

    #[test]
    fn data_beyond_the_device_is_refused_by_name() {
        let layout = DataLayout::for_device(&LIMITS);
        assert!(layout.check("triangles", 30_000_000 * 3, &LIMITS, "dev").is_ok());
        assert_eq!(layout.capacity(&LIMITS), 1 << 30);
        assert!(layout.check("BVH nodes", 1 << 30, &LIMITS, "dev").is_ok());
        assert!(layout.check("BVH nodes", (1 << 30) + 1, &LIMITS, "dev").is_err());
        let few_layers = DataImageLimits { max_layers: 2, ..LIMITS };
        let err = layout.check("triangles", 3 << 26, &few_layers, "dev").unwrap_err().to_string();
        assert!(err.contains("triangles") && err.contains("dev allows 2 layers"), "{err}");
        let few_bytes = DataImageLimits { max_bytes: 1 << 30, ..LIMITS };
        let err = layout.check("BVH nodes", 1 << 27, &few_bytes, "dev").unwrap_err().to_string();
        assert!(err.contains("BVH nodes") && err.contains("bytes per image"), "{err}");
    }
}
