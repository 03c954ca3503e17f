//! The GPU layer: the only code that touches ash.

mod buffer;
mod context;
mod error;
mod image;
mod kernel;
mod present;
pub mod shader;
mod submit;

pub use buffer::{Buffer, BufferDesc};
pub use context::{
    list_devices, validation_layer_available, Context, DeviceChoice, DeviceInfo, WindowTarget, VALIDATION_ERRORS,
};
pub use error::{GpuError, GpuResult};
pub use image::{ImageUse, StorageImage};
pub use kernel::{Bindings, Kernel};
pub use present::{FrameOutcome, Presenter};
pub use submit::Recorder;

/// Workgroups covering `items` invocations with groups of `width`, spread over x and y so that
/// no dimension exceeds `max_x` groups. Kernels flatten with `id.x + id.y * num_workgroups.x * width`.
pub fn groups_for(items: u32, width: u32, max_x: u32) -> [u32; 3] {
    let groups = items.div_ceil(width);
    let x = groups.min(max_x);
    [x, groups.div_ceil(x.max(1)), 1]
}
