//! Compute pipelines built from reflected WGSL, cached per (kernel, override constants), and the
//! descriptor sets that bind named buffers to them.

use super::buffer::{Buffer, BufferDesc};
use super::context::Context;
use super::data_image::DataImage;
use super::error::{GpuError, GpuResult};
use super::image::StorageImage;
use super::shader::{self, BindingInfo, BindingKind};
use ash::vk;
use std::sync::{Arc, Mutex};

/// A kernel and its override values (as f64 bits, so the key is hashable and exact).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct KernelKey {
    pub name: String,
    pub constants: Vec<(String, u64)>,
}

pub struct Kernel {
    pub name: String,
    pub pipeline: vk::Pipeline,
    pub layout: vk::PipelineLayout,
    pub set_layout: vk::DescriptorSetLayout,
    pub bindings: Vec<BindingInfo>,
    pub params_size: u32,
    pub workgroup_size: [u32; 3],
}

impl Kernel {
    pub(crate) unsafe fn destroy(&self, device: &ash::Device) {
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }

    /// Invocations per workgroup along x (kernels here are one-dimensional).
    pub fn group_width(&self) -> u32 {
        self.workgroup_size[0]
    }
}

fn descriptor_type(kind: BindingKind) -> vk::DescriptorType {
    match kind {
        BindingKind::StorageRead | BindingKind::StorageReadWrite | BindingKind::DispatchParams => {
            vk::DescriptorType::STORAGE_BUFFER
        }
        BindingKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
    }
}

/// What a binding is given.
#[derive(Clone, Copy)]
enum Resource<'a> {
    Buffer(&'a Buffer),
    Image(ImageBinding<'a>),
}

/// A storage image as a kernel binds it: the viewer's display image or a data image.
#[derive(Clone, Copy)]
pub struct ImageBinding<'a> {
    view: vk::ImageView,
    _image: std::marker::PhantomData<&'a ()>,
}

impl StorageImage {
    pub fn binding(&self) -> ImageBinding<'_> {
        ImageBinding { view: self.storage_view, _image: std::marker::PhantomData }
    }
}

impl DataImage {
    pub fn binding(&self) -> ImageBinding<'_> {
        ImageBinding { view: self.view, _image: std::marker::PhantomData }
    }
}

/// A compile started by `Context::compile_ahead`; dropping it waits for the compile to end.
pub struct CompileAhead(Option<std::thread::JoinHandle<()>>);

impl Drop for CompileAhead {
    fn drop(&mut self) {
        if let Some(thread) = self.0.take() {
            let _ = thread.join();
        }
    }
}

/// A kernel's place in the context's cache: empty until its first compile succeeds. Its own
/// lock makes a second caller wait for a compile already running instead of starting another.
pub(crate) type KernelSlot = Arc<Mutex<Option<Arc<Kernel>>>>;

impl Context {
    /// The pipeline for `name` with these override constants, compiled on first use.
    pub fn kernel(self: &Arc<Self>, name: &str, constants: &[(&str, f64)]) -> GpuResult<Arc<Kernel>> {
        let mut sorted: Vec<(String, u64)> = constants.iter().map(|(k, v)| (k.to_string(), v.to_bits())).collect();
        sorted.sort();
        let key = KernelKey { name: name.into(), constants: sorted };
        let slot = self.kernels.lock().unwrap().entry(key).or_default().clone();
        let mut slot = slot.lock().unwrap();
        if let Some(k) = slot.as_ref() {
            return Ok(k.clone());
        }
        let compiled = shader::compile(name, constants)?;
        let kernel = Arc::new(self.create_pipeline(name, compiled)?);
        *slot = Some(kernel.clone());
        Ok(kernel)
    }

    /// Starts compiling a kernel that will be needed later, on another thread, so that its
    /// compile overlaps the work before it (a cold Metropolis start builds its two pipelines side
    /// by side; lavapipe translates a pipeline on the calling thread, though llvmpipe's own
    /// machine-code compile waits for the first dispatch). A failure is ignored here and
    /// reported by the `kernel` call that needs it. Dropping the guard waits for the compile, so
    /// no compile outlives the work that asked for it (an error path exits cleanly).
    pub fn compile_ahead(self: &Arc<Self>, name: &'static str, constants: Vec<(&'static str, f64)>) -> CompileAhead {
        let ctx = self.clone();
        CompileAhead(Some(std::thread::spawn(move || {
            let _ = ctx.kernel(name, &constants);
        })))
    }

    fn create_pipeline(&self, name: &str, compiled: shader::CompiledKernel) -> GpuResult<Kernel> {
        let images = compiled.bindings.iter().filter(|b| b.kind == BindingKind::StorageImage).count();
        let storage = compiled.bindings.len() - images;
        for (count, what, limit) in [
            (storage, "storage buffers", self.info.max_storage_buffers_per_kernel),
            (images, "storage images", self.info.max_storage_images_per_kernel),
        ] {
            if count > limit as usize {
                return Err(GpuError::Limit(format!(
                    "kernel '{name}' binds {count} {what}; {} allows {limit} per kernel",
                    self.info.name
                )));
            }
        }
        let d = &self.device;
        let set_bindings: Vec<_> = compiled
            .bindings
            .iter()
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b.binding)
                    .descriptor_type(descriptor_type(b.kind))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_layout = unsafe {
            d.create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&set_bindings), None)?
        };
        let set_layouts = [set_layout];
        let layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        let layout = unsafe { d.create_pipeline_layout(&layout_info, None)? };
        let module =
            unsafe { d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&compiled.spirv), None)? };
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default().stage(stage).layout(layout);
        let result = unsafe { d.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) };
        unsafe { d.destroy_shader_module(module, None) };
        let pipeline = result.map_err(|(_, e)| e)?[0];
        self.set_name(pipeline, name);
        Ok(Kernel {
            name: name.into(),
            pipeline,
            layout,
            set_layout,
            bindings: compiled.bindings,
            params_size: compiled.params_size,
            workgroup_size: compiled.workgroup_size,
        })
    }
}

/// A descriptor set binding named buffers to every binding a kernel declares.
pub struct Bindings {
    pub(crate) set: vk::DescriptorSet,
    /// The kernel's per-dispatch parameters, which `Recorder::dispatch` writes (None without).
    pub(crate) params: Option<Buffer>,
    pool: vk::DescriptorPool,
    ctx: Arc<Context>,
}

impl Bindings {
    /// Binds `buffers` by the names of the WGSL variables; each binding the kernel uses must be
    /// given, and nothing else.
    pub fn new(ctx: &Arc<Context>, kernel: &Kernel, buffers: &[(&str, &Buffer)]) -> GpuResult<Self> {
        for (name, _) in buffers {
            if !kernel.bindings.iter().any(|b| b.name == *name) {
                return Err(GpuError::Binding {
                    kernel: kernel.name.clone(),
                    message: format!("has no binding named '{name}'"),
                });
            }
        }
        Self::from_available(ctx, kernel, buffers)
    }

    /// Binds, by name, those of `available` that the kernel uses; each binding it uses must be there.
    pub fn from_available(ctx: &Arc<Context>, kernel: &Kernel, available: &[(&str, &Buffer)]) -> GpuResult<Self> {
        Self::with_images(ctx, kernel, available, &[])
    }

    /// As [`Bindings::from_available`], with storage images bound by name too (those the kernel
    /// does not use are left out, as buffers are).
    pub fn with_images(
        ctx: &Arc<Context>,
        kernel: &Kernel,
        buffers: &[(&str, &Buffer)],
        images: &[(&str, ImageBinding)],
    ) -> GpuResult<Self> {
        let err = |message: String| GpuError::Binding { kernel: kernel.name.clone(), message };
        let params = match kernel.params_size {
            0 => None,
            size => Some(Buffer::new(ctx, BufferDesc::gpu_only(&format!("{} parameters", kernel.name), size as u64))?),
        };
        let mut resolved = Vec::new();
        for b in &kernel.bindings {
            let resource = match b.kind {
                BindingKind::StorageImage => {
                    images.iter().find(|(n, _)| *n == b.name).map(|(_, i)| Resource::Image(*i))
                }
                BindingKind::DispatchParams => params.as_ref().map(Resource::Buffer),
                _ => buffers.iter().find(|(n, _)| *n == b.name).map(|(_, buf)| Resource::Buffer(buf)),
            };
            let resource = resource.ok_or_else(|| err(format!("binding '{}' was not given a resource", b.name)))?;
            resolved.push((b, resource));
        }
        let sizes: Vec<_> = [vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::STORAGE_IMAGE]
            .into_iter()
            .map(|ty| {
                let n = resolved.iter().filter(|(b, _)| descriptor_type(b.kind) == ty).count() as u32;
                vk::DescriptorPoolSize::default().ty(ty).descriptor_count(n.max(1))
            })
            .collect();
        let d = &ctx.device;
        let pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes), None)?
        };
        let layouts = [kernel.set_layout];
        let set = unsafe {
            d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(pool).set_layouts(&layouts),
            )
        };
        let set = match set {
            Ok(s) => s[0],
            Err(e) => {
                unsafe { d.destroy_descriptor_pool(pool, None) };
                return Err(e.into());
            }
        };
        let buffer_infos: Vec<[vk::DescriptorBufferInfo; 1]> = resolved
            .iter()
            .map(|(_, r)| match r {
                Resource::Buffer(buf) => {
                    [vk::DescriptorBufferInfo::default().buffer(buf.raw).offset(0).range(vk::WHOLE_SIZE)]
                }
                Resource::Image(_) => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let image_infos: Vec<[vk::DescriptorImageInfo; 1]> = resolved
            .iter()
            .map(|(_, r)| match r {
                Resource::Image(image) => {
                    [vk::DescriptorImageInfo::default().image_view(image.view).image_layout(vk::ImageLayout::GENERAL)]
                }
                Resource::Buffer(_) => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let writes: Vec<_> = resolved
            .iter()
            .enumerate()
            .map(|(i, (b, r))| {
                let write = vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(b.binding)
                    .descriptor_type(descriptor_type(b.kind));
                match r {
                    Resource::Buffer(_) => write.buffer_info(&buffer_infos[i]),
                    Resource::Image(_) => write.image_info(&image_infos[i]),
                }
            })
            .collect();
        unsafe { d.update_descriptor_sets(&writes, &[]) };
        Ok(Bindings { set, params, pool, ctx: ctx.clone() })
    }
}

impl Drop for Bindings {
    fn drop(&mut self) {
        unsafe { self.ctx.device.destroy_descriptor_pool(self.pool, None) };
    }
}
