//! Buffers: a plain struct with its raw handle, created from a `BufferDesc`, freed on drop.

use super::context::Context;
use super::error::{GpuError, GpuResult};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct BufferDesc {
    pub name: String,
    /// Size in bytes (at least 4: Vulkan has no empty buffers, and kernels see arrays of one).
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
}

impl BufferDesc {
    /// A storage buffer in device memory, usable as copy source and destination.
    pub fn gpu_only(name: &str, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::STORAGE_BUFFER
                | vk::BufferUsageFlags::TRANSFER_DST
                | vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::GpuOnly,
        }
    }
    /// Read-only constants the host writes directly: a storage buffer (kernels use no uniform
    /// buffers; see `DISPATCH_PARAMS_BINDING`).
    pub fn constants(name: &str, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::STORAGE_BUFFER,
            location: MemoryLocation::CpuToGpu,
        }
    }
    pub(crate) fn staging(name: &str, size: u64, location: MemoryLocation) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST,
            location,
        }
    }
}

pub struct Buffer {
    pub raw: vk::Buffer,
    pub desc: BufferDesc,
    allocation: Option<Allocation>,
    ctx: Arc<Context>,
}

impl Buffer {
    pub fn new(ctx: &Arc<Context>, desc: BufferDesc) -> GpuResult<Self> {
        let size = desc.size.max(4);
        if desc.usage.contains(vk::BufferUsageFlags::STORAGE_BUFFER) && size > ctx.info.max_storage_buffer_range {
            return Err(GpuError::Limit(format!(
                "buffer '{}' needs {} bytes, more than one storage binding may hold on {} ({} bytes)",
                desc.name, size, ctx.info.name, ctx.info.max_storage_buffer_range
            )));
        }
        let info =
            vk::BufferCreateInfo::default().size(size).usage(desc.usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        let raw = unsafe { ctx.device.create_buffer(&info, None)? };
        let requirements = unsafe { ctx.device.get_buffer_memory_requirements(raw) };
        let allocation = ctx.allocator.lock().unwrap().allocate(&AllocationCreateDesc {
            name: &desc.name,
            requirements,
            location: desc.location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(source) => {
                unsafe { ctx.device.destroy_buffer(raw, None) };
                return Err(GpuError::Allocation { name: desc.name.clone(), source });
            }
        };
        unsafe { ctx.device.bind_buffer_memory(raw, allocation.memory(), allocation.offset())? };
        ctx.set_name(raw, &desc.name);
        Ok(Buffer { raw, desc: BufferDesc { size, ..desc }, allocation: Some(allocation), ctx: ctx.clone() })
    }

    /// A device-local storage buffer holding `data` (copied through a staging buffer).
    pub fn with_data(ctx: &Arc<Context>, name: &str, data: &[u8]) -> GpuResult<Self> {
        let buffer = Buffer::new(ctx, BufferDesc::gpu_only(name, data.len() as u64))?;
        buffer.upload(data)?;
        Ok(buffer)
    }

    pub fn size(&self) -> u64 {
        self.desc.size
    }

    /// Writes `data` at the start of a host-visible buffer.
    pub fn write_mapped(&mut self, data: &[u8]) -> GpuResult<()> {
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| GpuError::Limit(format!("buffer '{}' is not host-visible", self.desc.name)))?;
        slice[..data.len()].copy_from_slice(data);
        Ok(())
    }

    pub(crate) fn read_mapped(&self) -> GpuResult<Vec<u8>> {
        let slice = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .ok_or_else(|| GpuError::Limit(format!("buffer '{}' is not host-visible", self.desc.name)))?;
        Ok(slice[..self.desc.size as usize].to_vec())
    }

    /// Copies `data` into this buffer from the host (through a staging buffer).
    pub fn upload(&self, data: &[u8]) -> GpuResult<()> {
        if data.is_empty() {
            return Ok(());
        }
        let name = format!("{} (upload)", self.desc.name);
        let mut staging =
            Buffer::new(&self.ctx, BufferDesc::staging(&name, data.len() as u64, MemoryLocation::CpuToGpu))?;
        staging.write_mapped(data)?;
        self.ctx.run(&name, |rec| rec.copy(&staging, self, data.len() as u64))
    }

    /// Reads the whole buffer back to the host.
    pub fn download(&self) -> GpuResult<Vec<u8>> {
        self.download_range(0, self.desc.size)
    }

    /// Reads `bytes` bytes from `offset` back to the host.
    pub fn download_range(&self, offset: u64, bytes: u64) -> GpuResult<Vec<u8>> {
        if offset + bytes > self.desc.size {
            return Err(GpuError::Limit(format!(
                "reading bytes {offset}..{} of buffer '{}' of {} bytes",
                offset + bytes,
                self.desc.name,
                self.desc.size
            )));
        }
        let name = format!("{} (download)", self.desc.name);
        let staging = Buffer::new(&self.ctx, BufferDesc::staging(&name, bytes, MemoryLocation::GpuToCpu))?;
        self.ctx.run(&name, |rec| rec.copy_range(self, offset, &staging, bytes))?;
        staging.read_mapped()
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        unsafe { self.ctx.device.destroy_buffer(self.raw, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator.lock().unwrap().free(a);
        }
    }
}
