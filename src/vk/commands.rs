//! One-shot command buffers and the image barriers the passes need.

use ash::vk;

use super::resources::subresource;
use super::{Context, Resources};
use crate::error::{Result, VkContext};

/// Allocate a primary command buffer from a fresh pool and begin recording.
pub fn begin(ctx: &Context, res: &mut Resources, name: &str) -> Result<vk::CommandBuffer> {
    let pool = res.command_pool(ctx, &format!("{name} pool"))?;
    let info = vk::CommandBufferAllocateInfo::default()
        .command_pool(pool)
        .level(vk::CommandBufferLevel::PRIMARY)
        .command_buffer_count(1);
    let cmd =
        unsafe { ctx.device.allocate_command_buffers(&info) }.vk("vkAllocateCommandBuffers")?[0];
    ctx.name(cmd, name);
    let begin =
        vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
    unsafe { ctx.device.begin_command_buffer(cmd, &begin) }.vk("vkBeginCommandBuffer")?;
    Ok(cmd)
}

/// End, submit and wait for the command buffer.
pub fn submit_and_wait(ctx: &Context, res: &mut Resources, cmd: vk::CommandBuffer) -> Result<()> {
    unsafe { ctx.device.end_command_buffer(cmd) }.vk("vkEndCommandBuffer")?;
    let fence = res.fence(ctx, "frame fence")?;
    let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(cmd)];
    let submit = [vk::SubmitInfo2::default().command_buffer_infos(&cmds)];
    unsafe { ctx.device.queue_submit2(ctx.queue, &submit, fence) }.vk("vkQueueSubmit2")?;
    unsafe { ctx.device.wait_for_fences(&[fence], true, u64::MAX) }.vk("vkWaitForFences")?;
    Ok(())
}

/// A layout transition / memory dependency for a whole colour or depth image.
#[derive(Clone, Copy)]
pub struct ImageBarrier {
    pub image: vk::Image,
    pub aspect: vk::ImageAspectFlags,
    pub from: (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout),
    pub to: (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout),
}

pub fn barriers(ctx: &Context, cmd: vk::CommandBuffer, images: &[ImageBarrier]) {
    let b: Vec<vk::ImageMemoryBarrier2> = images
        .iter()
        .map(|i| {
            vk::ImageMemoryBarrier2::default()
                .src_stage_mask(i.from.0)
                .src_access_mask(i.from.1)
                .old_layout(i.from.2)
                .dst_stage_mask(i.to.0)
                .dst_access_mask(i.to.1)
                .new_layout(i.to.2)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(i.image)
                .subresource_range(subresource(i.aspect))
        })
        .collect();
    let dep = vk::DependencyInfo::default().image_memory_barriers(&b);
    unsafe { ctx.device.cmd_pipeline_barrier2(cmd, &dep) };
}

/// A global memory dependency (buffers, or images already in the right layout).
pub fn memory_barrier(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    from: (vk::PipelineStageFlags2, vk::AccessFlags2),
    to: (vk::PipelineStageFlags2, vk::AccessFlags2),
) {
    let m = [vk::MemoryBarrier2::default()
        .src_stage_mask(from.0)
        .src_access_mask(from.1)
        .dst_stage_mask(to.0)
        .dst_access_mask(to.1)];
    let dep = vk::DependencyInfo::default().memory_barriers(&m);
    unsafe { ctx.device.cmd_pipeline_barrier2(cmd, &dep) };
}

/// Copy a whole colour image (in TRANSFER_SRC_OPTIMAL) into a tightly packed buffer.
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
