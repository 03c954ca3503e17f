//! Recording and submitting command buffers on the one compute queue.

use super::buffer::Buffer;
use super::context::Context;
use super::error::{GpuError, GpuResult};
use super::image::{color_range, ImageUse, StorageImage};
use super::kernel::{Bindings, Kernel};
use ash::vk;
use std::sync::Arc;

/// How long one submission may run before it is reported as hung, in seconds.
pub const SUBMIT_TIMEOUT_S: u64 = 600;

/// Records commands into one command buffer; see [`Context::run`].
pub struct Recorder<'a> {
    ctx: &'a Context,
    pub(crate) cmd: vk::CommandBuffer,
    /// Timestamp queries of this submission, and how many were written.
    timestamps: Option<(vk::QueryPool, u32)>,
    written: u32,
}

impl<'a> Recorder<'a> {
    /// Records into a command buffer someone else submits (the viewer's frame).
    pub(crate) fn external(ctx: &'a Context, cmd: vk::CommandBuffer) -> Self {
        Recorder { ctx, cmd, timestamps: None, written: 0 }
    }

    /// Makes `image` ready for its next use, after everything recorded before.
    pub fn transition(&mut self, image: &mut StorageImage, to: ImageUse) {
        use vk::{AccessFlags as A, ImageLayout as L, PipelineStageFlags as S};
        let (layout, dst_stage, dst_access) = match to {
            ImageUse::KernelWrite => (L::GENERAL, S::COMPUTE_SHADER, A::SHADER_WRITE),
            ImageUse::Sampled => (L::SHADER_READ_ONLY_OPTIMAL, S::FRAGMENT_SHADER, A::SHADER_READ),
            ImageUse::CopySource => (L::TRANSFER_SRC_OPTIMAL, S::TRANSFER, A::TRANSFER_READ),
        };
        let (src_stage, src_access) = match image.layout {
            L::GENERAL => (S::COMPUTE_SHADER, A::SHADER_WRITE),
            L::SHADER_READ_ONLY_OPTIMAL => (S::FRAGMENT_SHADER, A::empty()),
            L::TRANSFER_SRC_OPTIMAL => (S::TRANSFER, A::empty()),
            _ => (S::TOP_OF_PIPE, A::empty()),
        };
        let barrier = vk::ImageMemoryBarrier::default()
            .src_access_mask(src_access)
            .dst_access_mask(dst_access)
            .old_layout(image.layout)
            .new_layout(layout)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image.raw)
            .subresource_range(color_range());
        unsafe {
            self.ctx.device.cmd_pipeline_barrier(
                self.cmd,
                src_stage,
                dst_stage,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier],
            )
        };
        image.layout = layout;
    }

    /// Records the time at which all earlier commands have finished (no-op without timestamps:
    /// see [`Context::run_timed`]).
    pub fn timestamp(&mut self) {
        if let Some((pool, capacity)) = self.timestamps {
            if self.written < capacity {
                unsafe {
                    self.ctx.device.cmd_write_timestamp(
                        self.cmd,
                        vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                        pool,
                        self.written,
                    )
                };
                self.written += 1;
            }
        }
    }

    /// Dispatches `groups` workgroups of `kernel` with `params` as its per-dispatch
    /// parameters (see `DISPATCH_PARAMS_BINDING`), written into `bindings`' parameter buffer in
    /// the command stream, between barriers.
    pub fn dispatch(&mut self, kernel: &Kernel, bindings: &Bindings, params: &[u8], groups: [u32; 3]) {
        assert_eq!(
            params.len(),
            kernel.params_size as usize,
            "kernel '{}' takes {} bytes of per-dispatch parameters",
            kernel.name,
            kernel.params_size
        );
        if let Some(buffer) = &bindings.params {
            // Earlier dispatches have read the old values; this one must see the new ones.
            self.barrier();
            unsafe { self.ctx.device.cmd_update_buffer(self.cmd, buffer.raw, 0, params) };
            self.barrier();
        }
        let d = &self.ctx.device;
        unsafe {
            d.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::COMPUTE, kernel.pipeline);
            d.cmd_bind_descriptor_sets(
                self.cmd,
                vk::PipelineBindPoint::COMPUTE,
                kernel.layout,
                0,
                &[bindings.set],
                &[],
            );
            d.cmd_dispatch(self.cmd, groups[0], groups[1], groups[2]);
        }
    }

    /// Makes every earlier shader or transfer write visible to every later shader or transfer.
    pub fn barrier(&mut self) {
        let barrier = vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(
                vk::AccessFlags::SHADER_READ
                    | vk::AccessFlags::SHADER_WRITE
                    | vk::AccessFlags::TRANSFER_READ
                    | vk::AccessFlags::TRANSFER_WRITE,
            );
        let stages = vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER;
        unsafe {
            self.ctx.device.cmd_pipeline_barrier(
                self.cmd,
                stages,
                stages,
                vk::DependencyFlags::empty(),
                &[barrier],
                &[],
                &[],
            )
        };
    }

    pub fn copy(&mut self, src: &Buffer, dst: &Buffer, bytes: u64) {
        self.copy_range(src, 0, dst, bytes);
    }

    /// Copies `bytes` bytes from `src` at `offset` to the start of `dst`.
    pub fn copy_range(&mut self, src: &Buffer, offset: u64, dst: &Buffer, bytes: u64) {
        let region = vk::BufferCopy::default().src_offset(offset).size(bytes);
        unsafe { self.ctx.device.cmd_copy_buffer(self.cmd, src.raw, dst.raw, &[region]) };
    }

    /// Fills a whole buffer with the 32-bit word `value`.
    pub fn fill(&mut self, buffer: &Buffer, value: u32) {
        unsafe { self.ctx.device.cmd_fill_buffer(self.cmd, buffer.raw, 0, vk::WHOLE_SIZE, value) };
    }
}

impl Context {
    /// Records `record` into a command buffer, submits it and waits until it has finished.
    /// `what` names the work in errors (a lost device says what was running).
    pub fn run(self: &Arc<Self>, what: &str, record: impl FnOnce(&mut Recorder)) -> GpuResult<()> {
        self.submit(what, None, record).map(|_| ())
    }

    /// As [`Context::run`], with up to `timestamps` calls of [`Recorder::timestamp`] allowed;
    /// returns the seconds between consecutive timestamps (empty where the queue has none).
    pub fn run_timed(
        self: &Arc<Self>,
        what: &str,
        timestamps: u32,
        record: impl FnOnce(&mut Recorder),
    ) -> GpuResult<Vec<f64>> {
        if self.info.timestamp_period_ns == 0.0 || timestamps < 2 {
            return self.run(what, record).map(|_| Vec::new());
        }
        let info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(timestamps);
        let pool = unsafe { self.device.create_query_pool(&info, None)? };
        let result = self.submit(what, Some((pool, timestamps)), record).and_then(|written| {
            let mut ticks = vec![0u64; written as usize];
            if written > 0 {
                unsafe {
                    self.device.get_query_pool_results(
                        pool,
                        0,
                        &mut ticks,
                        vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                    )?
                };
            }
            let period = self.info.timestamp_period_ns as f64 * 1e-9;
            Ok(ticks.windows(2).map(|w| w[1].wrapping_sub(w[0]) as f64 * period).collect())
        });
        unsafe { self.device.destroy_query_pool(pool, None) };
        result
    }

    fn submit(
        self: &Arc<Self>,
        what: &str,
        timestamps: Option<(vk::QueryPool, u32)>,
        record: impl FnOnce(&mut Recorder),
    ) -> GpuResult<u32> {
        let d = &self.device;
        let pool = self.command_pool.lock().unwrap();
        let cmd = unsafe {
            d.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(*pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )?[0]
        };
        let result = (|| {
            unsafe {
                d.begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )?
            };
            if let Some((pool, count)) = timestamps {
                unsafe { d.cmd_reset_query_pool(cmd, pool, 0, count) };
            }
            let mut rec = Recorder { ctx: self, cmd, timestamps, written: 0 };
            record(&mut rec);
            let written = rec.written;
            unsafe { d.end_command_buffer(cmd)? };
            let fence = unsafe { d.create_fence(&vk::FenceCreateInfo::default(), None)? };
            let cmds = [cmd];
            let submit = vk::SubmitInfo::default().command_buffers(&cmds);
            let submitted = {
                let queue = self.queue.lock().unwrap();
                unsafe { d.queue_submit(*queue, &[submit], fence) }
            };
            let waited =
                submitted.and_then(|_| unsafe { d.wait_for_fences(&[fence], true, SUBMIT_TIMEOUT_S * 1_000_000_000) });
            unsafe { d.destroy_fence(fence, None) };
            match waited {
                Ok(()) => Ok(written),
                Err(vk::Result::TIMEOUT) => Err(GpuError::Timeout { what: what.into(), seconds: SUBMIT_TIMEOUT_S }),
                Err(e) => Err(GpuError::while_running(e, what)),
            }
        })();
        unsafe { d.free_command_buffers(*pool, &[cmd]) };
        result
    }
}
