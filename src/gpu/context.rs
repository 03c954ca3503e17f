//! The Vulkan instance, the chosen device with one compute queue, the memory allocator and the
//! kernel cache. One `Context` serves a whole run (and a whole test binary).

use super::data_image::{self, DataImageLimits};
use super::error::{GpuError, GpuResult};
use super::kernel::{KernelKey, KernelSlot};
use ash::{ext, khr, vk};
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};
use std::collections::HashMap;
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Messages of severity "error" the validation layer reported in this process.
pub static VALIDATION_ERRORS: AtomicU64 = AtomicU64::new(0);

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// What a run needs to know about its device.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub kind: vk::PhysicalDeviceType,
    pub driver: String,
    pub api_version: (u32, u32, u32),
    /// Largest range of one storage-buffer binding, in bytes.
    pub max_storage_buffer_range: u64,
    /// Largest single allocation, in bytes.
    pub max_allocation_size: u64,
    /// Most storage buffers one kernel may bind (32 on lavapipe).
    pub max_storage_buffers_per_kernel: u32,
    /// Most storage images one kernel may bind (Vulkan guarantees 4; bdpt's kernels bind 5).
    pub max_storage_images_per_kernel: u32,
    pub max_workgroup_count: [u32; 3],
    /// Largest 2D image side, in pixels (a film larger than this cannot be shown or copied).
    pub max_image_dimension_2d: u32,
    /// What one data image (`gpu::DataImage`) may hold.
    pub data_image: DataImageLimits,
    /// Nanoseconds per timestamp tick; 0 when the compute queue has no timestamps.
    pub timestamp_period_ns: f32,
    pub device_local_bytes: u64,
    /// Mesa's llvmpipe (lavapipe) ends every loop of an invocation once the invocation has run
    /// 65535 loop iterations in all (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS), silently. On such
    /// a device each dispatch does one sample or one Metropolis iteration per invocation.
    pub bounded_loops: bool,
}

impl DeviceInfo {
    /// `steps` steps per invocation split into dispatches this device runs correctly: as
    /// (first step, steps) pairs, one step each where loops are bounded (see `bounded_loops`).
    pub fn dispatch_steps(&self, steps: u32) -> impl Iterator<Item = (u32, u32)> {
        let per_dispatch = if self.bounded_loops { 1 } else { steps.max(1) };
        (0..steps).step_by(per_dispatch as usize).map(move |first| (first, per_dispatch.min(steps - first)))
    }

    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
            vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
            vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
            vk::PhysicalDeviceType::CPU => "CPU",
            _ => "other",
        }
    }
}

pub struct Context {
    _entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    debug: Option<(ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) debug_device: Option<ext::debug_utils::Device>,
    pub(crate) device: ash::Device,
    pub(crate) queue: Mutex<vk::Queue>,
    pub(crate) allocator: ManuallyDrop<Mutex<Allocator>>,
    pub(crate) command_pool: Mutex<vk::CommandPool>,
    pub(crate) kernels: Mutex<HashMap<KernelKey, KernelSlot>>,
    pub(crate) physical: vk::PhysicalDevice,
    /// The window surface of a viewer's context (its queue can also draw and present to it).
    pub(crate) surface: Option<(khr::surface::Instance, vk::SurfaceKHR)>,
    pub info: DeviceInfo,
}

/// A window to present to: the context is then opened on a device, and with a queue, that can
/// draw to it as well as compute.
#[derive(Clone, Copy, Debug)]
pub struct WindowTarget {
    pub display: RawDisplayHandle,
    pub window: RawWindowHandle,
}

/// Which device to open: `None` picks a discrete GPU, else an integrated one, else any (lavapipe).
/// `Some(s)`: an index into the device list, or a case-insensitive substring of the name.
#[derive(Clone, Debug, Default)]
pub struct DeviceChoice {
    pub want: Option<String>,
    /// Where `want` came from, for errors: "--device" or "VKMLT_DEVICE".
    pub origin: &'static str,
}

impl DeviceChoice {
    /// The choice from `--device`, else from the environment variable `VKMLT_DEVICE`.
    pub fn from_arg_or_env(arg: Option<&str>) -> Self {
        match arg {
            Some(a) => DeviceChoice { want: Some(a.to_string()), origin: "--device" },
            None => DeviceChoice {
                want: std::env::var("VKMLT_DEVICE").ok().filter(|s| !s.is_empty()),
                origin: "VKMLT_DEVICE",
            },
        }
    }
}

fn validation_requested() -> bool {
    std::env::var("VKMLT_VALIDATE").is_ok_and(|v| v == "1")
}

/// Whether the Khronos validation layer is installed (Debian: vulkan-validationlayers).
pub fn validation_layer_available() -> bool {
    let Ok(entry) = (unsafe { ash::Entry::load() }) else {
        return false;
    };
    let layers = unsafe { entry.enumerate_instance_layer_properties() }.unwrap_or_default();
    layers.iter().any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER))
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    _user: *mut c_void,
) -> vk::Bool32 {
    let message = unsafe { (*data).message_as_c_str() }.map(|m| m.to_string_lossy().into_owned()).unwrap_or_default();
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        VALIDATION_ERRORS.fetch_add(1, Ordering::Relaxed);
        eprintln!("vulkan validation error: {message}");
    } else {
        eprintln!("vulkan validation warning: {message}");
    }
    vk::FALSE
}

fn create_instance(entry: &ash::Entry, validate: bool, window: Option<&WindowTarget>) -> GpuResult<ash::Instance> {
    let app = vk::ApplicationInfo::default().application_name(c"vkmlt").api_version(vk::API_VERSION_1_2);
    let mut layers = Vec::new();
    let mut extensions = Vec::new();
    if let Some(w) = window {
        let needed = ash_window::enumerate_required_extensions(w.display).map_err(|e| {
            GpuError::NoPresentation(format!("this display's kind of window cannot be drawn with Vulkan ({e})"))
        })?;
        extensions.extend_from_slice(needed);
    }
    if validate {
        let available = unsafe { entry.enumerate_instance_layer_properties()? };
        let found = available.iter().any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
        if !found {
            return Err(GpuError::NoDevice(
                ": VKMLT_VALIDATE=1 but the validation layer is not installed (Debian: vulkan-validationlayers)".into(),
            ));
        }
        layers.push(VALIDATION_LAYER.as_ptr());
        extensions.push(ext::debug_utils::NAME.as_ptr());
    }
    let info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions);
    unsafe { entry.create_instance(&info, None) }.map_err(|e| match (e, window) {
        (vk::Result::ERROR_EXTENSION_NOT_PRESENT, Some(_)) => {
            GpuError::NoPresentation("the Vulkan driver offers no window-surface extension for this display".into())
        }
        (e, _) => e.into(),
    })
}

/// A queue family that computes, draws and presents to `surface`.
fn presenting_queue_family(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    surface: &(khr::surface::Instance, vk::SurfaceKHR),
) -> Option<u32> {
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    let both = vk::QueueFlags::COMPUTE | vk::QueueFlags::GRAPHICS;
    (0..families.len() as u32).find(|&i| {
        families[i as usize].queue_flags.contains(both)
            && unsafe { surface.0.get_physical_device_surface_support(pd, i, surface.1) }.unwrap_or(false)
    })
}

fn compute_queue_family(instance: &ash::Instance, pd: vk::PhysicalDevice) -> Option<u32> {
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    // Prefer a family with compute but no graphics (dedicated compute), then any with compute.
    let compute = |f: &vk::QueueFamilyProperties| f.queue_flags.contains(vk::QueueFlags::COMPUTE);
    families
        .iter()
        .position(|f| compute(f) && !f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        .or_else(|| families.iter().position(compute))
        .map(|i| i as u32)
}

fn device_info(instance: &ash::Instance, pd: vk::PhysicalDevice, index: usize, family: u32) -> DeviceInfo {
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut maint3 = vk::PhysicalDeviceMaintenance3Properties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut driver).push_next(&mut maint3);
    unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
    let props = props2.properties;
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    let has_timestamps = families[family as usize].timestamp_valid_bits > 0;
    let memory = unsafe { instance.get_physical_device_memory_properties(pd) };
    let device_local_bytes = memory.memory_heaps[..memory.memory_heap_count as usize]
        .iter()
        .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
        .map(|h| h.size)
        .max()
        .unwrap_or(0);
    let v = props.api_version;
    DeviceInfo {
        index,
        name: props.device_name_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        kind: props.device_type,
        driver: format!(
            "{} {}",
            driver.driver_name_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            driver.driver_info_as_c_str().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        )
        .trim()
        .to_string(),
        api_version: (vk::api_version_major(v), vk::api_version_minor(v), vk::api_version_patch(v)),
        max_storage_buffer_range: props.limits.max_storage_buffer_range as u64,
        max_allocation_size: maint3.max_memory_allocation_size,
        max_storage_buffers_per_kernel: props.limits.max_per_stage_descriptor_storage_buffers,
        max_storage_images_per_kernel: props.limits.max_per_stage_descriptor_storage_images,
        max_workgroup_count: props.limits.max_compute_work_group_count,
        max_image_dimension_2d: props.limits.max_image_dimension2_d,
        data_image: data_image_limits(instance, pd),
        timestamp_period_ns: if has_timestamps { props.limits.timestamp_period } else { 0.0 },
        device_local_bytes,
        bounded_loops: driver.driver_id == vk::DriverId::MESA_LLVMPIPE,
    }
}

/// The data images' format as storage images on `pd` (all zero if the device refuses it, which
/// Vulkan does not allow: RGBA32UI storage images are required).
fn data_image_limits(instance: &ash::Instance, pd: vk::PhysicalDevice) -> DataImageLimits {
    let props = unsafe {
        instance.get_physical_device_image_format_properties(
            pd,
            data_image::FORMAT,
            vk::ImageType::TYPE_2D,
            vk::ImageTiling::OPTIMAL,
            vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_DST,
            vk::ImageCreateFlags::empty(),
        )
    };
    match props {
        Ok(p) => DataImageLimits {
            max_rows: p.max_extent.height,
            max_layers: p.max_array_layers,
            max_bytes: p.max_resource_size,
        },
        Err(_) => DataImageLimits::default(),
    }
}

/// Every Vulkan 1.2 device with a compute queue (that can also present to `surface`, if given),
/// in the loader's order.
fn enumerate(
    instance: &ash::Instance,
    surface: Option<&(khr::surface::Instance, vk::SurfaceKHR)>,
) -> GpuResult<Vec<(vk::PhysicalDevice, u32, DeviceInfo)>> {
    let devices = unsafe { instance.enumerate_physical_devices()? };
    Ok(devices
        .into_iter()
        .enumerate()
        .filter_map(|(i, pd)| {
            let family = match surface {
                Some(s) => presenting_queue_family(instance, pd, s)?,
                None => compute_queue_family(instance, pd)?,
            };
            let info = device_info(instance, pd, i, family);
            (info.api_version >= (1, 2, 0)).then_some((pd, family, info))
        })
        .collect())
}

/// The devices this machine offers (for `vkmlt info`), without opening any.
pub fn list_devices() -> GpuResult<Vec<DeviceInfo>> {
    let entry = unsafe { ash::Entry::load()? };
    let instance = create_instance(&entry, false, None)?;
    let list = enumerate(&instance, None);
    unsafe { instance.destroy_instance(None) };
    Ok(list?.into_iter().map(|(_, _, info)| info).collect())
}

fn pick(
    candidates: Vec<(vk::PhysicalDevice, u32, DeviceInfo)>,
    choice: &DeviceChoice,
) -> GpuResult<(vk::PhysicalDevice, u32, DeviceInfo)> {
    let names: Vec<String> = candidates.iter().map(|c| format!("{}: {}", c.2.index, c.2.name)).collect();
    if candidates.is_empty() {
        return Err(GpuError::NoDevice(String::new()));
    }
    let Some(want) = &choice.want else {
        let rank = |k: vk::PhysicalDeviceType| match k {
            vk::PhysicalDeviceType::DISCRETE_GPU => 0,
            vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
            vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
            vk::PhysicalDeviceType::CPU => 3,
            _ => 4,
        };
        return Ok(candidates.into_iter().min_by_key(|c| (rank(c.2.kind), c.2.index)).unwrap());
    };
    let found = if let Ok(index) = want.parse::<usize>() {
        candidates.into_iter().find(|c| c.2.index == index)
    } else {
        let lower = want.to_lowercase();
        candidates.into_iter().find(|c| c.2.name.to_lowercase().contains(&lower))
    };
    found.ok_or_else(|| GpuError::NoMatchingDevice {
        want: want.clone(),
        origin: choice.origin,
        devices: names.join(", "),
    })
}

impl Context {
    /// Opens the chosen device, with the validation layer when `VKMLT_VALIDATE=1`.
    pub fn new(choice: &DeviceChoice) -> GpuResult<Arc<Self>> {
        Self::with_validation(choice, validation_requested())
    }

    pub fn with_validation(choice: &DeviceChoice, validate: bool) -> GpuResult<Arc<Self>> {
        Self::open(choice, validate, None)
    }

    /// Opens the chosen device on a queue that also draws and presents to `window`
    /// (with the validation layer when `VKMLT_VALIDATE=1`).
    pub fn for_window(choice: &DeviceChoice, window: WindowTarget) -> GpuResult<Arc<Self>> {
        Self::open(choice, validation_requested(), Some(window))
    }

    fn open(choice: &DeviceChoice, validate: bool, window: Option<WindowTarget>) -> GpuResult<Arc<Self>> {
        let entry = unsafe { ash::Entry::load()? };
        let instance = create_instance(&entry, validate, window.as_ref())?;
        let surface = match window {
            None => None,
            Some(w) => match unsafe { ash_window::create_surface(&entry, &instance, w.display, w.window, None) } {
                Ok(s) => Some((khr::surface::Instance::new(&entry, &instance), s)),
                Err(e) => {
                    unsafe { instance.destroy_instance(None) };
                    return Err(GpuError::NoPresentation(format!(
                        "cannot create a Vulkan surface for the window ({e})"
                    )));
                }
            },
        };
        let chosen = enumerate(&instance, surface.as_ref()).and_then(|c| pick(c, choice));
        let (physical, queue_family, info) = match chosen {
            Ok(c) => c,
            Err(e) => {
                let e = match (e, &surface) {
                    (GpuError::NoDevice(which), Some(_)) => GpuError::NoPresentation(format!(
                        "no Vulkan device{which} can both compute and present to this window"
                    )),
                    (GpuError::NoMatchingDevice { want, origin, .. }, Some(_)) => GpuError::NoPresentation(format!(
                        "no Vulkan device matching '{want}' ({origin}) can both compute and present to this window"
                    )),
                    (e, _) => e,
                };
                unsafe {
                    if let Some((loader, s)) = &surface {
                        loader.destroy_surface(*s, None);
                    }
                    instance.destroy_instance(None)
                };
                return Err(e);
            }
        };
        let debug = if validate {
            let loader = ext::debug_utils::Instance::new(&entry, &instance);
            let create = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::ERROR | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(debug_callback));
            let messenger = unsafe { loader.create_debug_utils_messenger(&create, None)? };
            Some((loader, messenger))
        } else {
            None
        };

        // Every feature a kernel uses is enabled here and nowhere else. The kernels use only
        // core Vulkan 1.2 compute: storage buffers, 32-bit integer atomics on storage buffers
        // (core for the compute stage), push constants and timestamp queries.
        let features = vk::PhysicalDeviceFeatures::default();
        let priorities = [1.0];
        let queues =
            [vk::DeviceQueueCreateInfo::default().queue_family_index(queue_family).queue_priorities(&priorities)];
        // A viewer's device also needs swapchains.
        let extensions = [khr::swapchain::NAME.as_ptr()];
        let mut create = vk::DeviceCreateInfo::default().queue_create_infos(&queues).enabled_features(&features);
        if surface.is_some() {
            create = create.enabled_extension_names(&extensions);
        }
        let device = unsafe { instance.create_device(physical, &create, None)? };
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|source| GpuError::Allocation { name: "allocator".into(), source })?;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        let command_pool = unsafe { device.create_command_pool(&pool_info, None)? };
        let debug_device = debug.as_ref().map(|_| ext::debug_utils::Device::new(&instance, &device));
        Ok(Arc::new(Context {
            _entry: entry,
            instance,
            debug,
            debug_device,
            device,
            queue: Mutex::new(queue),
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            command_pool: Mutex::new(command_pool),
            kernels: Mutex::new(HashMap::new()),
            physical,
            surface,
            info,
        }))
    }

    /// Gives a Vulkan object a debug name (shown by the validation layer and by debuggers).
    pub(crate) fn set_name<H: vk::Handle>(&self, handle: H, name: &str) {
        if let Some(d) = &self.debug_device {
            if let Ok(cname) = std::ffi::CString::new(name) {
                let info = vk::DebugUtilsObjectNameInfoEXT::default().object_handle(handle).object_name(&cname);
                let _ = unsafe { d.set_debug_utils_object_name(&info) };
            }
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        unsafe {
            let _ = self.device.device_wait_idle();
            for (_, slot) in self.kernels.get_mut().unwrap().drain() {
                if let Some(kernel) = slot.lock().unwrap().take() {
                    kernel.destroy(&self.device);
                }
            }
            self.device.destroy_command_pool(*self.command_pool.get_mut().unwrap(), None);
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
            if let Some((loader, surface)) = &self.surface {
                loader.destroy_surface(*surface, None);
            }
            if let Some((loader, messenger)) = &self.debug {
                loader.destroy_debug_utils_messenger(*messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}
