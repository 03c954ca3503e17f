//! The GPU layer: the only code that touches ash.

mod buffer;
mod context;
mod data_image;
mod error;
mod image;
mod kernel;
mod present;
mod prune;
pub mod shader;
mod submit;

pub use buffer::{Buffer, BufferDesc};
pub use context::{
    list_devices, validation_layer_available, Context, DeviceChoice, DeviceInfo, WindowTarget, VALIDATION_ERRORS,
};
pub use data_image::{DataImage, DataImageLimits, DataLayout, DATA_ROW_BITS, TEXEL_BYTES};
pub use error::{GpuError, GpuResult};
pub use image::{ImageUse, StorageImage};
pub use kernel::{Bindings, CompileAhead, ImageBinding, Kernel};
pub use present::{FrameOutcome, Presenter};
pub use submit::Recorder;

/// Workgroups covering `items` invocations with groups of `width`, spread over x and y so that
/// no dimension exceeds `max_x` groups, in rows of equal length: lavapipe hands rows to its
/// threads, so a full row and a row of one group ran on one core (2048x2048 pixels, 65536
/// groups as 65535 + 1: 143k path-traced samples/s against 281k at 2047x2047).
/// Kernels flatten with `id.x + id.y * num_workgroups.x * width`.
pub fn groups_for(items: u32, width: u32, max_x: u32) -> [u32; 3] {
    let groups = items.div_ceil(width);
    let rows = groups.div_ceil(max_x.max(1)).max(1);
    [groups.div_ceil(rows), rows, 1]
}

#[cfg(test)]
mod tests {
    #[test]
    fn workgroup_rows_cover_the_items_in_rows_of_equal_length() {
        for (items, max_x) in [(0, 65535), (1, 65535), (4194304, 65535), (4194240, 65535), (8294400, 65535), (1000, 3)]
        {
            let [x, y, z] = super::groups_for(items, 64, max_x);
            assert!(x <= max_x && z == 1, "{items}: {x} x {y}");
            assert!(x as u64 * y as u64 * 64 >= items as u64, "{items}: {x} x {y} too few");
            // At most one group short of equal rows: every row but the last is full.
            assert!((x as u64 * (y as u64 - 1)) * 64 < items as u64 || items == 0, "{items}: {x} x {y} too many rows");
        }
        assert_eq!(super::groups_for(4194304, 64, 65535), [32768, 2, 1]);
    }
}
