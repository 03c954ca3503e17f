//! The one error type of the GPU layer.

use ash::vk;

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("the Vulkan loader could not be loaded ({0}); install a Vulkan driver, e.g. Debian's mesa-vulkan-drivers")]
    Loader(#[from] ash::LoadingError),
    #[error("no Vulkan device found{0}; install a Vulkan driver, e.g. Debian's mesa-vulkan-drivers (lavapipe)")]
    NoDevice(String),
    #[error("no Vulkan device matches '{want}' (from {origin}); the devices are: {devices} (`vkmlt info` lists them)")]
    NoMatchingDevice { want: String, origin: &'static str, devices: String },
    #[error("the GPU device was lost while running '{0}'")]
    DeviceLost(String),
    #[error("'{what}' timed out after {seconds} s on the GPU")]
    Timeout { what: String, seconds: u64 },
    #[error("Vulkan call failed: {0}")]
    Vulkan(#[from] vk::Result),
    #[error("GPU memory allocation failed for '{name}': {source}")]
    Allocation { name: String, source: gpu_allocator::AllocationError },
    #[error("shader '{0}' not found")]
    ShaderNotFound(String),
    /// A WGSL parse or validation error, already located at the file and line of its source.
    #[error("{0}")]
    Shader(String),
    #[error("kernel '{kernel}': {message}")]
    Binding { kernel: String, message: String },
    #[error("{0}")]
    Limit(String),
    /// The window cannot be shown with Vulkan (no surface extension, no presenting device).
    #[error("{0}")]
    NoPresentation(String),
}

pub type GpuResult<T> = Result<T, GpuError>;

impl GpuError {
    /// Maps a failed wait or submit to a device-lost error that names what was running.
    pub fn while_running(result: vk::Result, what: &str) -> Self {
        if result == vk::Result::ERROR_DEVICE_LOST {
            GpuError::DeviceLost(what.to_string())
        } else {
            GpuError::Vulkan(result)
        }
    }
}
