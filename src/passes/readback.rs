//! Readback: copy the HDR image (and, for `check`, the G-buffer) into host-visible buffers,
//! then decode them on the host. Used in submit-and-read-back mode only; a host that gives
//! the renderer its own image reads nothing back.

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{FrameIo, Pass, Recorder};
use crate::error::{Error, Result};
use crate::vk::commands::copy_image_to_buffer;
use crate::vk::pipelines::PipelineCache;
use crate::vk::resources::{destroy_reverse, make_all};
use crate::vk::{Access, Buffer, Context, Use};

/// Host-visible buffers for the HDR image and the four G-buffer colour attachments (16 bytes a
/// pixel each), grown when a frame needs more.
#[derive(Default)]
pub struct ReadbackBuffers {
    pub hdr: Option<Buffer>,
    /// Position, normal, ids, colour; allocated only once a frame asks for the G-buffer.
    pub gbuffer: Option<[Buffer; 4]>,
    /// Whether this frame copies the G-buffer.
    pub read_gbuffer: bool,
    /// The culling bound image (copied whenever the frame culls).
    pub bound: Option<Buffer>,
}

impl ReadbackBuffers {
    /// Make sure there is room for `pixels` (and the G-buffer if asked, the culling bound
    /// where the frame culls).
    pub fn reserve(
        &mut self,
        ctx: &Context,
        pixels: u64,
        read_gbuffer: bool,
        culls: bool,
    ) -> Result<()> {
        let bytes = pixels * 16;
        let make = |name: &str| {
            Buffer::new(
                ctx,
                name,
                bytes,
                vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
            )
        };
        let (dst, host) = (vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu);
        Buffer::ensure(&mut self.hdr, ctx, "hdr readback", bytes, dst, host)?;
        if culls {
            Buffer::ensure(&mut self.bound, ctx, "bound readback", bytes, dst, host)?;
        }
        self.read_gbuffer = read_gbuffer;
        if read_gbuffer && self.gbuffer.as_ref().is_none_or(|g| g[0].size < bytes) {
            if let Some(mut g) = self.gbuffer.take() {
                destroy_reverse(ctx, g.iter_mut());
            }
            let names = ["position", "normal", "ids", "color"];
            let made = make_all(ctx, names, |name| make(&format!("{name} readback")))?;
            self.gbuffer = made.try_into().ok();
        }
        Ok(())
    }

    /// The buffers this frame fills, with the images they come from.
    fn copies(&self, io: &FrameIo<'_>) -> Vec<(vk::Image, vk::Buffer)> {
        let mut c: Vec<(vk::Image, vk::Buffer)> = Vec::new();
        if let Some(b) = &self.hdr {
            c.push((io.output.image, b.handle));
        }
        if let (true, Some(g)) = (self.read_gbuffer, &self.gbuffer) {
            for (img, b) in io.gbuffer.colors().iter().zip(g) {
                c.push((img.image, b.handle));
            }
        }
        if let (Some(cull), Some(b)) = (io.culling, &self.bound) {
            c.push((cull.targets.bound.handle, b.handle));
        }
        c
    }

    /// What the host reads once the frame has finished: declared after the last pass.
    pub fn host_reads(&self, io: &FrameIo<'_>) -> Vec<Use> {
        self.copies(io)
            .into_iter()
            .map(|(_, b)| Use::buffer(b, Access::HostRead))
            .collect()
    }

    /// The first `pixels` texels of a read-back buffer of a 16-byte-per-texel image.
    pub fn read<T: bytemuck::Pod>(buffer: Option<&Buffer>, pixels: u64) -> Result<Vec<T>> {
        Ok(bytemuck::pod_collect_to_vec(Self::bytes(
            buffer, pixels, 16,
        )?))
    }

    /// The bytes of the first `pixels` texels of `texel` bytes each (see `crate::encoding`).
    pub fn bytes(buffer: Option<&Buffer>, pixels: u64, texel: usize) -> Result<&[u8]> {
        buffer
            .and_then(|b| b.mapped())
            .and_then(|m| m.get(..pixels as usize * texel))
            .ok_or_else(|| Error::Internal("readback buffer is missing or not host-visible".into()))
    }

    /// Destroy newest first: the G-buffer's copies, then the bound's and the output's.
    pub fn destroy(&mut self, ctx: &Context) {
        if let Some(mut g) = self.gbuffer.take() {
            destroy_reverse(ctx, g.iter_mut());
        }
        destroy_reverse(ctx, [&mut self.hdr, &mut self.bound].into_iter());
    }
}

/// Copies the output (and G-buffer) images to the readback buffers.
#[derive(Default)]
pub struct ReadbackPass;

impl Pass for ReadbackPass {
    fn id(&self) -> crate::plan::passes::PassId {
        crate::plan::passes::PassId::Readback
    }

    fn prepare(&mut self, _: &Context, _: &mut PipelineCache, _: &FrameIo<'_>) -> Result<()> {
        Ok(())
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        let Some(rb) = io.readback else {
            return Vec::new();
        };
        let mut u = vec![Use::image(&io.output, Access::TransferRead)];
        if rb.read_gbuffer {
            u.extend(super::uses_of(&io.gbuffer.colors(), Access::TransferRead));
        }
        if let Some(cull) = io.culling {
            u.push(Use::image(&cull.targets.bound.r(), Access::TransferRead));
        }
        u.extend(
            rb.copies(io)
                .into_iter()
                .map(|(_, b)| Use::buffer(b, Access::TransferWrite)),
        );
        u
    }

    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        if let Some(rb) = io.readback {
            for (image, buffer) in rb.copies(io) {
                copy_image_to_buffer(rec.ctx, rec.cmd, image, io.extent, buffer);
            }
        }
        Ok(())
    }

    fn destroy(&mut self, _: &Context) {}
}
