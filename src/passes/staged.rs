//! One stream of scene data on the GPU: a host-visible staging buffer, a device-local buffer,
//! and the bytes last sent, so a frame stages only what changed (upload.rs says how the
//! streams are kept; the [`super::UploadPass`] copies the staged ones).

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::error::{Error, Result};
use crate::vk::{Buffer, Context};

/// One stream: staging and device buffers, and a copy of the bytes last sent.
pub struct Staged {
    name: &'static str,
    usage: vk::BufferUsageFlags,
    pub(super) staging: Option<Buffer>,
    pub(super) device: Option<Buffer>,
    /// The bytes last sent (empty: nothing, or forgotten).
    pub(super) last: Vec<u8>,
    /// Bytes to copy this frame (0: unchanged).
    pub(super) pending: u64,
}

impl Staged {
    pub(super) fn new(name: &'static str, usage: vk::BufferUsageFlags) -> Staged {
        Staged {
            name,
            usage,
            staging: None,
            device: None,
            last: Vec::new(),
            pending: 0,
        }
    }

    /// The device-local buffer (null before the first frame).
    pub fn handle(&self) -> vk::Buffer {
        self.device
            .as_ref()
            .map_or(vk::Buffer::null(), |b| b.handle)
    }

    fn capacity(&self) -> u64 {
        self.device.as_ref().map_or(0, |b| b.size)
    }

    pub(super) fn update(&mut self, ctx: &Context, bytes: &[u8]) -> Result<()> {
        self.update_in(ctx, bytes, 0)
    }

    /// Stage `bytes`, in a buffer of at least `min_size` bytes (the rest is never read).
    pub(super) fn update_in(&mut self, ctx: &Context, bytes: &[u8], min_size: u64) -> Result<()> {
        let len = bytes.len() as u64;
        let need = len.max(min_size);
        if self.device.is_some()
            && need <= self.capacity()
            && !self.last.is_empty()
            && bytes == self.last.as_slice()
        {
            self.pending = 0;
            return Ok(());
        }
        if self.device.is_none() || need > self.capacity() {
            let size = need.max(self.capacity() + self.capacity() / 2).max(256);
            self.destroy(ctx);
            log::debug!("{}: {} byte buffers", self.name, size);
            self.staging = Some(Buffer::new(
                ctx,
                &format!("{} staging", self.name),
                size,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?);
            self.device = Some(Buffer::new(
                ctx,
                self.name,
                size,
                self.usage | vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuOnly,
            )?);
        }
        let staging = self
            .staging
            .as_mut()
            .ok_or_else(|| Error::Invalid(format!("{}: no staging buffer", self.name)))?;
        staging.write(bytes)?;
        self.last.clear();
        self.last.extend_from_slice(bytes);
        self.pending = len;
        Ok(())
    }

    pub(super) fn destroy(&mut self, ctx: &Context) {
        for mut b in [self.device.take(), self.staging.take()]
            .into_iter()
            .flatten()
        {
            b.destroy(ctx);
        }
        self.last.clear();
    }

    /// Forget what was sent, so the next frame uploads it again.
    pub(super) fn forget(&mut self) {
        self.last.clear();
        self.pending = 0;
    }
}
