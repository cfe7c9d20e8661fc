//! The viewer's side of a frame on the GPU: its command buffer, fence and acquire semaphore,
//! the HDR image the [`Renderer`] records into, and the copy of a picture or the blit of the
//! HDR image into the swapchain image, then present.
//!
//! Frames in flight: a ring of slots, each with its command buffer, fence, acquire semaphore
//! and staging buffer. [`Presenter::begin`] waits for the fence of the slot it takes (the
//! frame that used it last), which is what [`crate::renderer::HostImage`]'s contract asks of a
//! renderer made with as many frames in flight; the HDR image is shared (each renderer frame
//! begins with a barrier on the queue's earlier commands, the previous blit among them).
//!
//! A frame's commands, in order (the lit view):
//! 1. the renderer's passes, writing the HDR image and leaving it in `TRANSFER_SRC_OPTIMAL`;
//! 2. a barrier taking the swapchain image from `UNDEFINED` to `TRANSFER_DST_OPTIMAL`, at the
//!    transfer stage the acquire semaphore is waited at (so the passes start before the
//!    presentation engine lets the image go);
//! 3. `vkCmdBlitImage`: linear float to 8-bit sRGB, which is `render`'s PNG encoding;
//! 4. for a screenshot, a copy of the swapchain image into a host buffer;
//! 5. a barrier to `PRESENT_SRC_KHR`; the submission signals the image's `rendered`
//!    semaphore, which the present waits for.
//!
//! Other views copy a picture made on the host ([`crate::tools::views`]) from a staging
//! buffer instead of steps 1 and 3.
//!
//! Teardown ([`Presenter::destroy`]): wait idle; the screenshot buffer, the HDR image, each
//! slot's staging buffer, fence, semaphore and command pool, the swapchain, then the surface.

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::error::{Error, Result, VkContext};
use crate::frame::Frame;
use crate::renderer::{HostImage, Renderer};
use crate::tools::views::Picture;
use crate::vk::commands::FrameCommands;
use crate::vk::surface::Surface;
use crate::vk::swapchain::{Acquired, Swapchain};
use crate::vk::{Access, Buffer, Context, Image};

/// What goes into the swapchain image.
pub enum Content<'a> {
    /// The renderer records `frame` into the viewer's HDR image, blitted into the image.
    Lit {
        renderer: &'a mut Renderer,
        frame: &'a Frame,
    },
    /// A picture made on the host, copied into the image.
    Picture(&'a Picture),
}

/// The swapchain image a frame's commands write, and the command buffer recording them.
struct Target {
    cmd: vk::CommandBuffer,
    image: vk::Image,
    extent: vk::Extent2D,
    format: vk::Format,
}

/// The colour image's one mip level and layer.
const WHOLE: vk::ImageSubresourceLayers = vk::ImageSubresourceLayers {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    mip_level: 0,
    base_array_layer: 0,
    layer_count: 1,
};

/// Step 2: the swapchain image from `UNDEFINED` to `TRANSFER_DST_OPTIMAL`, at the transfer
/// stage the acquire semaphore is waited at.
fn to_dst(image: vk::Image) -> vk::ImageMemoryBarrier2<'static> {
    barrier(
        image,
        (
            vk::PipelineStageFlags2::ALL_TRANSFER,
            vk::AccessFlags2::NONE,
        ),
        (
            vk::PipelineStageFlags2::ALL_TRANSFER,
            vk::AccessFlags2::TRANSFER_WRITE,
        ),
        (
            vk::ImageLayout::UNDEFINED,
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
        ),
    )
}

/// One frame in flight's own objects.
struct Slot {
    /// Command pool and buffer, and the fence its last frame signals.
    commands: FrameCommands,
    /// Signalled when the image this slot acquired may be written.
    acquired: vk::Semaphore,
    /// A host picture for the swapchain image (written while the other slot's frame runs).
    staging: Option<Buffer>,
}

impl Slot {
    fn new(ctx: &Context, k: usize) -> Result<Slot> {
        let mut commands = FrameCommands::new(ctx, &format!("viewer frame {k}"))?;
        // SAFETY: a default create info on this device.
        let made = unsafe {
            ctx.device
                .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
        };
        match made {
            Ok(acquired) => {
                ctx.name(acquired, &format!("viewer image acquired {k}"));
                Ok(Slot {
                    commands,
                    acquired,
                    staging: None,
                })
            }
            Err(e) => {
                commands.destroy(ctx);
                Err(e).vk("vkCreateSemaphore")
            }
        }
    }

    /// The GPU must be done with the slot.
    fn destroy(&mut self, ctx: &Context) {
        if let Some(mut b) = self.staging.take() {
            b.destroy(ctx);
        }
        self.commands.destroy(ctx);
        if self.acquired != vk::Semaphore::null() {
            // SAFETY: nothing of this slot is pending (the caller waited idle); destroyed
            // once (nulled).
            unsafe { ctx.device.destroy_semaphore(self.acquired, None) };
            self.acquired = vk::Semaphore::null();
        }
    }
}

pub struct Presenter {
    surface: Option<Surface>,
    swapchain: Option<Swapchain>,
    vsync: bool,
    /// Set by an out-of-date or suboptimal acquire or present, and by a resize.
    stale: bool,
    slots: Vec<Slot>,
    /// The slot of the frame between `begin` and `finish` (after it, the next frame's).
    current: usize,
    hdr: Option<Image>,
    /// The HDR image's last access (its layout), for the renderer's first barrier.
    hdr_last: Access,
    shot: Option<Buffer>,
    /// The image index between `begin` and `finish`.
    index: Option<u32>,
}

impl Presenter {
    /// Take over `surface` (destroyed with the presenter), with `in_flight` frames at most.
    pub fn new(
        ctx: &Context,
        surface: Surface,
        vsync: bool,
        in_flight: usize,
    ) -> Result<Presenter> {
        let mut p = Presenter {
            surface: Some(surface),
            swapchain: None,
            vsync,
            stale: true,
            slots: Vec::new(),
            current: 0,
            hdr: None,
            hdr_last: Access::Nothing,
            shot: None,
            index: None,
        };
        for k in 0..in_flight.max(1) {
            match Slot::new(ctx, k) {
                Ok(slot) => p.slots.push(slot),
                Err(e) => {
                    p.destroy(ctx);
                    return Err(e);
                }
            }
        }
        Ok(p)
    }

    /// Whether the swapchain's images can be read back (screenshots).
    pub fn readable(&self) -> bool {
        self.swapchain.as_ref().is_some_and(|s| s.readable)
    }

    /// Mark the swapchain for recreation (the window was resized).
    pub fn resized(&mut self) {
        self.stale = true;
    }

    /// Wait for every frame in flight (before the renderer renders a frame of its own).
    pub fn wait_all(&self, ctx: &Context) -> Result<()> {
        let fences: Vec<vk::Fence> = self.slots.iter().map(|s| s.commands.fence()).collect();
        // SAFETY: the fences belong to this device.
        unsafe { ctx.device.wait_for_fences(&fences, true, u64::MAX) }.vk("vkWaitForFences")
    }

    /// Wait for the frame that last used the next slot, recreate the swapchain if it is stale
    /// (at `wanted`, where the surface leaves the size to it), and acquire an image. Returns
    /// the extent to render at, or `None` when there is nothing to draw into now (a
    /// minimized window, or a swapchain that went out of date: try again at the next redraw).
    pub fn begin(&mut self, ctx: &Context, wanted: vk::Extent2D) -> Result<Option<vk::Extent2D>> {
        self.slots[self.current].commands.wait(ctx)?;
        if self.stale || self.swapchain.is_none() {
            self.recreate(ctx, wanted)?;
        }
        let Some(swapchain) = &self.swapchain else {
            return Ok(None);
        };
        match swapchain.acquire(self.slots[self.current].acquired)? {
            Acquired::OutOfDate => {
                self.stale = true;
                Ok(None)
            }
            Acquired::Image { index, suboptimal } => {
                self.stale |= suboptimal;
                self.index = Some(index);
                Ok(Some(swapchain.extent))
            }
        }
    }

    fn recreate(&mut self, ctx: &Context, wanted: vk::Extent2D) -> Result<()> {
        let Some(surface) = &self.surface else {
            return Err(Error::Invalid("the viewer's surface is gone".into()));
        };
        // The old swapchain's images may still be presented: wait until the queue is idle.
        // SAFETY: waiting has no preconditions.
        unsafe { ctx.device.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
        let new = Swapchain::new(ctx, surface, wanted, self.vsync, self.swapchain.as_ref())?;
        if let Some(mut old) = self.swapchain.take() {
            old.destroy(ctx);
        }
        self.swapchain = new;
        self.stale = false;
        Ok(())
    }

    /// Record `content` into the acquired image, submit and present. With `screenshot`, also
    /// copy the image out and return it (RGB, row-major) once the frame completed.
    pub fn finish(
        &mut self,
        ctx: &Context,
        content: Content<'_>,
        screenshot: bool,
    ) -> Result<Option<Vec<[u8; 3]>>> {
        let (Some(index), Some(sc)) = (self.index.take(), self.swapchain.as_ref()) else {
            return Err(Error::Invalid("finish without begin".into()));
        };
        let (extent, format, image) = (sc.extent, sc.format, sc.images[index as usize]);
        let rendered = sc.rendered[index as usize];
        if screenshot && !sc.readable {
            return Err(Error::NoVulkan(
                "this window's swapchain images cannot be read back (no TRANSFER_SRC usage): \
                 no screenshot"
                    .into(),
            ));
        }
        let pixels = extent.width as u64 * extent.height as u64;
        if screenshot && self.shot.as_ref().is_none_or(|b| b.size < pixels * 4) {
            replace(
                ctx,
                &mut self.shot,
                "screenshot readback",
                pixels * 4,
                false,
            )?;
        }
        let slot = &mut self.slots[self.current];
        // The slot's previous frame completed (`begin` waited for it).
        let cmd = slot.commands.begin(ctx)?;
        let acquired = slot.acquired;
        let target = Target {
            cmd,
            image,
            extent,
            format,
        };
        match content {
            Content::Lit { renderer, frame } => self.record_lit(ctx, &target, renderer, frame)?,
            Content::Picture(p) => self.record_picture(ctx, &target, p)?,
        }
        self.record_to_present(ctx, &target, screenshot);
        let waits = [vk::SemaphoreSubmitInfo::default()
            .semaphore(acquired)
            .stage_mask(vk::PipelineStageFlags2::ALL_TRANSFER)];
        let signals = [vk::SemaphoreSubmitInfo::default()
            .semaphore(rendered)
            .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)];
        let done = self.current;
        self.slots[done].commands.submit(ctx, &waits, &signals)?;
        if let Some(sc) = &self.swapchain {
            self.stale |= sc.present(ctx, index)?;
        }
        self.current = (done + 1) % self.slots.len();
        if !screenshot {
            return Ok(None);
        }
        self.slots[done].commands.wait(ctx)?;
        let Some(bytes) = self.shot.as_ref().and_then(Buffer::mapped) else {
            return Err(Error::Invalid("the screenshot buffer is not mapped".into()));
        };
        let bgra = format == vk::Format::B8G8R8A8_SRGB;
        let rgb = bytes[..(pixels * 4) as usize]
            .chunks_exact(4)
            .map(|t| match bgra {
                true => [t[2], t[1], t[0]],
                false => [t[0], t[1], t[2]],
            })
            .collect();
        Ok(Some(rgb))
    }

    /// Steps 1 to 3: the renderer's passes into the HDR image, then its blit into the
    /// swapchain image.
    fn record_lit(
        &mut self,
        ctx: &Context,
        t: &Target,
        renderer: &mut Renderer,
        frame: &Frame,
    ) -> Result<()> {
        let want = crate::gpu::formats::formats(&frame.knobs)[2];
        if self
            .hdr
            .as_ref()
            .is_none_or(|i| i.extent != t.extent || i.format != want)
        {
            self.new_hdr(ctx, t.extent, want)?;
        }
        let Some(hdr) = &self.hdr else {
            return Err(Error::Invalid("no HDR image".into()));
        };
        renderer.record(
            ctx,
            frame,
            t.cmd,
            &HostImage {
                image: hdr.handle,
                view: hdr.view,
                format: hdr.format,
                extent: t.extent,
                before: self.hdr_last,
                after: Access::TransferRead,
            },
        )?;
        self.hdr_last = Access::TransferRead;
        let corner = [
            vk::Offset3D::default(),
            vk::Offset3D {
                x: t.extent.width as i32,
                y: t.extent.height as i32,
                z: 1,
            },
        ];
        let blit = vk::ImageBlit2::default()
            .src_subresource(WHOLE)
            .src_offsets(corner)
            .dst_subresource(WHOLE)
            .dst_offsets(corner);
        let blits = [blit];
        let info = vk::BlitImageInfo2::default()
            .src_image(hdr.handle)
            .src_image_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
            .dst_image(t.image)
            .dst_image_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .regions(&blits)
            .filter(vk::Filter::NEAREST);
        // SAFETY: `cmd` is recording; both images are in the layouts named (the renderer's
        // last barrier, `to_dst`), and the regions lie inside both.
        unsafe {
            ctx.device
                .cmd_pipeline_barrier2(t.cmd, &dependency(&[to_dst(t.image)]));
            ctx.device.cmd_blit_image2(t.cmd, &info);
        }
        Ok(())
    }

    /// A picture made on the host, through the slot's staging buffer into the swapchain
    /// image (in place of steps 1 and 3).
    fn record_picture(&mut self, ctx: &Context, t: &Target, p: &Picture) -> Result<()> {
        let extent = t.extent;
        if (p.width, p.height) != (extent.width, extent.height) {
            return Err(Error::Invalid(format!(
                "a {}x{} picture for a {}x{} window",
                p.width, p.height, extent.width, extent.height
            )));
        }
        let bytes_needed = extent.width as u64 * extent.height as u64 * 4;
        let staging = &mut self.slots[self.current].staging;
        if staging.as_ref().is_none_or(|b| b.size < bytes_needed) {
            replace(ctx, staging, "view picture staging", bytes_needed, true)?;
        }
        let Some(staging) = staging.as_mut() else {
            return Err(Error::Invalid("no staging buffer".into()));
        };
        let bgra = t.format == vk::Format::B8G8R8A8_SRGB;
        let bytes: Vec<u8> = p
            .rgb
            .iter()
            .flat_map(|c| match bgra {
                true => [c[2], c[1], c[0], 255],
                false => [c[0], c[1], c[2], 255],
            })
            .collect();
        // The bytes are already sRGB-encoded: a copy (unlike a blit) stores them as they
        // are, and the sRGB image shows them as the PNG does.
        staging.write(&bytes)?;
        let region = [copy_region(extent)];
        // SAFETY: `cmd` is recording; the host wrote the buffer before submission (made
        // visible by the submit), the image is in TRANSFER_DST_OPTIMAL.
        unsafe {
            let d = &ctx.device;
            d.cmd_pipeline_barrier2(t.cmd, &dependency(&[to_dst(t.image)]));
            d.cmd_copy_buffer_to_image(
                t.cmd,
                staging.handle,
                t.image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &region,
            );
        }
        Ok(())
    }

    /// Steps 4 and 5: for a screenshot the copy into the host buffer, then the barrier to
    /// `PRESENT_SRC_KHR`.
    fn record_to_present(&self, ctx: &Context, t: &Target, screenshot: bool) {
        let (d, cmd, image) = (&ctx.device, t.cmd, t.image);
        let written = (
            vk::PipelineStageFlags2::ALL_TRANSFER,
            vk::AccessFlags2::TRANSFER_WRITE,
        );
        let presented = (vk::PipelineStageFlags2::NONE, vk::AccessFlags2::NONE);
        match (&self.shot, screenshot) {
            (Some(shot), true) => {
                let read = (
                    vk::PipelineStageFlags2::ALL_TRANSFER,
                    vk::AccessFlags2::TRANSFER_READ,
                );
                let layouts = (
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                );
                let region = [copy_region(t.extent)];
                // The host reads the buffer after waiting for the fence.
                let host = vk::MemoryBarrier2::default()
                    .src_stage_mask(vk::PipelineStageFlags2::ALL_TRANSFER)
                    .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                    .dst_stage_mask(vk::PipelineStageFlags2::HOST)
                    .dst_access_mask(vk::AccessFlags2::HOST_READ);
                let to_present = barrier(
                    image,
                    read,
                    presented,
                    (
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        vk::ImageLayout::PRESENT_SRC_KHR,
                    ),
                );
                // SAFETY: `cmd` is recording; the layouts follow the barriers in order.
                unsafe {
                    d.cmd_pipeline_barrier2(
                        cmd,
                        &dependency(&[barrier(image, written, read, layouts)]),
                    );
                    d.cmd_copy_image_to_buffer(
                        cmd,
                        image,
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        shot.handle,
                        &region,
                    );
                    let memory = [host];
                    let images = [to_present];
                    let dep = vk::DependencyInfo::default()
                        .memory_barriers(&memory)
                        .image_memory_barriers(&images);
                    d.cmd_pipeline_barrier2(cmd, &dep);
                }
            }
            _ => {
                let layouts = (
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    vk::ImageLayout::PRESENT_SRC_KHR,
                );
                // SAFETY: `cmd` is recording; the image is in TRANSFER_DST_OPTIMAL.
                unsafe {
                    d.cmd_pipeline_barrier2(
                        cmd,
                        &dependency(&[barrier(image, written, presented, layouts)]),
                    );
                }
            }
        }
    }

    fn new_hdr(&mut self, ctx: &Context, extent: vk::Extent2D, format: vk::Format) -> Result<()> {
        // SAFETY: the physical device belongs to the context's instance.
        let features = unsafe {
            ctx.instance
                .get_physical_device_format_properties(ctx.physical, format)
        }
        .optimal_tiling_features;
        if !features.contains(vk::FormatFeatureFlags::BLIT_SRC) {
            return Err(Error::NoVulkan(format!(
                "device {} cannot blit from {format:?} (the lit image) to the window",
                ctx.device_name
            )));
        }
        if let Some(mut old) = self.hdr.take() {
            // The other frames in flight may still read it.
            self.wait_all(ctx)?;
            old.destroy(ctx);
        }
        let usage = vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::TRANSFER_SRC;
        self.hdr = Some(Image::new(ctx, "viewer HDR image", format, extent, usage)?);
        self.hdr_last = Access::Nothing;
        Ok(())
    }

    /// Wait for the device, then destroy everything in the order the module docs give.
    pub fn destroy(&mut self, ctx: &Context) {
        // SAFETY: waiting has no preconditions; afterwards nothing here is in use.
        let _ = unsafe { ctx.device.device_wait_idle() };
        if let Some(mut b) = self.shot.take() {
            b.destroy(ctx);
        }
        if let Some(mut i) = self.hdr.take() {
            i.destroy(ctx);
        }
        for s in &mut self.slots {
            s.destroy(ctx);
        }
        self.slots.clear();
        if let Some(mut s) = self.swapchain.take() {
            s.destroy(ctx);
        }
        if let Some(s) = self.surface.take() {
            s.destroy();
        }
    }
}

impl Drop for Presenter {
    fn drop(&mut self) {
        if self.surface.is_some() || !self.slots.is_empty() {
            log::error!("viewer presenter dropped without destroy(ctx): its objects leaked");
        }
    }
}

/// Replace `slot` with a new host-visible buffer of `size` bytes: `upload` (host writes,
/// transfer reads) or readback (transfer writes, host reads).
fn replace(
    ctx: &Context,
    slot: &mut Option<Buffer>,
    name: &str,
    size: u64,
    upload: bool,
) -> Result<()> {
    if let Some(mut old) = slot.take() {
        old.destroy(ctx);
    }
    let (usage, location) = match upload {
        true => (vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu),
        false => (vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu),
    };
    *slot = Some(Buffer::new(ctx, name, size, usage, location)?);
    Ok(())
}

/// The whole colour image of `extent` to or from a tightly packed buffer.
fn copy_region(extent: vk::Extent2D) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(
            vk::ImageSubresourceLayers::default()
                .aspect_mask(vk::ImageAspectFlags::COLOR)
                .layer_count(1),
        )
        .image_extent(vk::Extent3D {
            width: extent.width,
            height: extent.height,
            depth: 1,
        })
}

type Scope = (vk::PipelineStageFlags2, vk::AccessFlags2);

/// A whole-image colour barrier from `src` to `dst`, changing `layouts.0` to `layouts.1`.
fn barrier(
    image: vk::Image,
    src: Scope,
    dst: Scope,
    layouts: (vk::ImageLayout, vk::ImageLayout),
) -> vk::ImageMemoryBarrier2<'static> {
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(src.0)
        .src_access_mask(src.1)
        .dst_stage_mask(dst.0)
        .dst_access_mask(dst.1)
        .old_layout(layouts.0)
        .new_layout(layouts.1)
        .image(image)
        .subresource_range(crate::vk::resources::subresource(
            vk::ImageAspectFlags::COLOR,
        ))
}

fn dependency<'a>(images: &'a [vk::ImageMemoryBarrier2<'a>]) -> vk::DependencyInfo<'a> {
    vk::DependencyInfo::default().image_memory_barriers(images)
}
