//! The renderer's command buffer and fence, and the copy commands the passes record.

use ash::vk;

use super::Context;
use crate::error::{Result, VkContext};

/// One reusable primary command buffer with its pool and fence: begin (after the last
/// submission completed), record, submit, and the next frame records into the same buffer
/// again (the pool is reset, not reallocated). A ring of these is how a host keeps frames in
/// flight (`tools::in_flight`, the viewer's presenter).
///
/// The fence is created signalled and reset only just before a submission, so a frame that
/// was begun but never submitted (an error while recording) leaves the next `begin` free to go.
pub struct FrameCommands {
    pool: vk::CommandPool,
    pub cmd: vk::CommandBuffer,
    fence: vk::Fence,
}

impl FrameCommands {
    pub fn new(ctx: &Context, name: &str) -> Result<FrameCommands> {
        let info = vk::CommandPoolCreateInfo::default().queue_family_index(ctx.queue_family);
        // SAFETY: valid create infos on this context's device; on error what exists is destroyed.
        unsafe {
            let pool = ctx
                .device
                .create_command_pool(&info, None)
                .vk("vkCreateCommandPool")?;
            ctx.name(pool, &format!("{name} pool"));
            let mut me = FrameCommands {
                pool,
                cmd: vk::CommandBuffer::null(),
                fence: vk::Fence::null(),
            };
            let alloc = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            match ctx.device.allocate_command_buffers(&alloc) {
                Ok(c) => me.cmd = c[0],
                Err(e) => {
                    me.destroy(ctx);
                    return Err(e).vk("vkAllocateCommandBuffers");
                }
            }
            ctx.name(me.cmd, name);
            let signalled = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
            match ctx.device.create_fence(&signalled, None) {
                Ok(f) => me.fence = f,
                Err(e) => {
                    me.destroy(ctx);
                    return Err(e).vk("vkCreateFence");
                }
            }
            ctx.name(me.fence, &format!("{name} fence"));
            Ok(me)
        }
    }

    /// The fence the last submission signals (to wait for several at once).
    #[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
    pub fn fence(&self) -> vk::Fence {
        self.fence
    }

    /// Wait for the last submission to complete (at once if there was none).
    pub fn wait(&self, ctx: &Context) -> Result<()> {
        // SAFETY: the fence belongs to this device.
        unsafe { ctx.device.wait_for_fences(&[self.fence], true, u64::MAX) }.vk("vkWaitForFences")
    }

    /// Wait for the last submission, reset the pool and begin recording.
    pub fn begin(&mut self, ctx: &Context) -> Result<vk::CommandBuffer> {
        self.wait(ctx)?;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: no submission from this pool is pending (waited for above).
        unsafe {
            ctx.device
                .reset_command_pool(self.pool, vk::CommandPoolResetFlags::empty())
                .vk("vkResetCommandPool")?;
            ctx.device
                .begin_command_buffer(self.cmd, &begin)
                .vk("vkBeginCommandBuffer")?;
        }
        Ok(self.cmd)
    }

    /// End and submit the command buffer, after `waits` and signalling `signals`; the fence
    /// signals when it completes.
    pub fn submit(
        &mut self,
        ctx: &Context,
        waits: &[vk::SemaphoreSubmitInfo<'_>],
        signals: &[vk::SemaphoreSubmitInfo<'_>],
    ) -> Result<()> {
        // SAFETY: `cmd` is in the recording state (begun by `begin`), and the fence is
        // signalled (`begin` waited for it), so it may be reset for this submission.
        unsafe {
            ctx.device
                .end_command_buffer(self.cmd)
                .vk("vkEndCommandBuffer")?;
            ctx.device.reset_fences(&[self.fence]).vk("vkResetFences")?;
        }
        let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(self.cmd)];
        let submit = [vk::SubmitInfo2::default()
            .wait_semaphore_infos(waits)
            .command_buffer_infos(&cmds)
            .signal_semaphore_infos(signals)];
        ctx.submit(&submit, self.fence)
    }

    /// End, submit and wait for the command buffer.
    pub fn submit_and_wait(&mut self, ctx: &Context) -> Result<()> {
        self.submit(ctx, &[], &[])?;
        self.wait(ctx)
    }

    /// Destroy the fence and the pool (which frees its command buffer). The GPU must be idle.
    pub fn destroy(&mut self, ctx: &Context) {
        // SAFETY: nothing from this pool is pending; each handle is destroyed once.
        unsafe {
            if self.fence != vk::Fence::null() {
                ctx.device.destroy_fence(self.fence, None);
                self.fence = vk::Fence::null();
            }
            if self.pool != vk::CommandPool::null() {
                ctx.device.destroy_command_pool(self.pool, None);
                self.pool = vk::CommandPool::null();
            }
        }
    }
}

/// Copy the top-left `extent` of a colour image (in TRANSFER_SRC_OPTIMAL) into a tightly
/// packed buffer.
pub fn copy_image_to_buffer(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    extent: vk::Extent2D,
    buffer: vk::Buffer,
) {
    let region = [vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        })
        .image_extent(vk::Extent3D {
            width: extent.width,
            height: extent.height,
            depth: 1,
        })];
    // SAFETY: `cmd` is recording; the image is in TRANSFER_SRC_OPTIMAL (declared by the pass)
    // and the buffer holds at least extent.width * extent.height texels.
    unsafe {
        ctx.device.cmd_copy_image_to_buffer(
            cmd,
            image,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            buffer,
            &region,
        )
    };
}

/// Copy `size` bytes from the start of `src` to the start of `dst`.
pub fn copy_buffer(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    src: vk::Buffer,
    dst: vk::Buffer,
    size: u64,
) {
    let region = [vk::BufferCopy::default().size(size)];
    // SAFETY: `cmd` is recording; both buffers hold at least `size` bytes.
    unsafe { ctx.device.cmd_copy_buffer(cmd, src, dst, &region) };
}
