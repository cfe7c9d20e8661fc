//! Buffers and images that own their memory, each with a debug name on the object and on its
//! allocation. Each has an explicit, idempotent `destroy` (object first, then its memory);
//! dropping one undestroyed logs a leak, since freeing needs the [`Context`].

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::Context;
use crate::error::{Error, Result, VkContext};

/// An image and its full view.
#[derive(Clone, Copy, Debug)]
pub struct ImageRef {
    pub image: vk::Image,
    pub view: vk::ImageView,
    pub format: vk::Format,
}

/// A buffer that owns its memory, for resources that live across frames and are replaced when
/// they must grow. Destroy it with [`Buffer::destroy`] (idempotent); dropping it undestroyed
/// logs a leak.
pub struct Buffer {
    pub handle: vk::Buffer,
    /// Usable size in bytes (the allocation may be larger).
    pub size: u64,
    allocation: Option<Allocation>,
    name: String,
}

impl Buffer {
    /// Make `slot` hold a buffer of at least `size` bytes: kept where it has one that large,
    /// else the old one is destroyed and a new one made (so `slot` is `None` if that fails).
    /// The one "grow this buffer if too small" of the passes; the caller makes sure the GPU
    /// no longer uses the old buffer.
    pub fn ensure(
        slot: &mut Option<Buffer>,
        ctx: &Context,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<()> {
        if slot.as_ref().is_some_and(|b| b.size >= size) {
            return Ok(());
        }
        if let Some(mut b) = slot.take() {
            b.destroy(ctx);
        }
        *slot = Some(Buffer::new(ctx, name, size, usage, location)?);
        Ok(())
    }

    pub fn new(
        ctx: &Context,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Buffer> {
        let size = size.max(16);
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: a valid create info on this context's device.
        let handle = unsafe { ctx.device.create_buffer(&info, None) }.vk("vkCreateBuffer")?;
        let mut b = Buffer {
            handle,
            size,
            allocation: None,
            name: name.to_string(),
        };
        ctx.name(handle, name);
        // SAFETY: `handle` was just created on this device.
        let requirements = unsafe { ctx.device.get_buffer_memory_requirements(handle) };
        let allocation = match allocate(ctx, name, requirements, location, true) {
            Ok(a) => a,
            Err(e) => {
                b.destroy(ctx);
                return Err(e);
            }
        };
        // SAFETY: the allocation satisfies `requirements` and is not bound to anything else.
        let bound = unsafe {
            ctx.device
                .bind_buffer_memory(handle, allocation.memory(), allocation.offset())
        };
        b.allocation = Some(allocation);
        if let Err(e) = bound.vk("vkBindBufferMemory") {
            b.destroy(ctx);
            return Err(e);
        }
        Ok(b)
    }

    /// The mapped bytes of a host-visible buffer.
    pub fn mapped(&self) -> Option<&[u8]> {
        let bytes = self.allocation.as_ref()?.mapped_slice()?;
        bytes.get(..self.size as usize)
    }

    pub fn mapped_mut(&mut self) -> Option<&mut [u8]> {
        let size = self.size as usize;
        self.allocation
            .as_mut()?
            .mapped_slice_mut()?
            .get_mut(..size)
    }

    /// Copy `bytes` to the start of a host-visible buffer.
    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let name = self.name.clone();
        match self.mapped_mut() {
            Some(dst) if dst.len() >= bytes.len() => {
                dst[..bytes.len()].copy_from_slice(bytes);
                Ok(())
            }
            _ => Err(Error::Invalid(format!(
                "buffer {name}: cannot upload {} bytes (not host-visible or too small)",
                bytes.len()
            ))),
        }
    }

    pub fn destroy(&mut self, ctx: &Context) {
        if self.handle != vk::Buffer::null() {
            // SAFETY: the caller guarantees the GPU no longer uses the buffer (every owner
            // waits for the device or its fence first).
            unsafe { ctx.device.destroy_buffer(self.handle, None) };
            self.handle = vk::Buffer::null();
        }
        if let Some(a) = self.allocation.take() {
            ctx.free(a);
        }
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        if self.handle != vk::Buffer::null() || self.allocation.is_some() {
            log::error!("buffer {:?} leaked (dropped without destroy)", self.name);
        }
    }
}

/// A 2D single-mip device-local image with a full view, owning its memory; like [`Buffer`],
/// destroyed explicitly.
pub struct Image {
    pub handle: vk::Image,
    pub view: vk::ImageView,
    pub format: vk::Format,
    #[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
    pub extent: vk::Extent2D,
    allocation: Option<Allocation>,
    name: String,
}

impl Image {
    pub fn new(
        ctx: &Context,
        name: &str,
        format: vk::Format,
        extent: vk::Extent2D,
        usage: vk::ImageUsageFlags,
    ) -> Result<Image> {
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width: extent.width,
                height: extent.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: a valid create info on this context's device.
        let handle = unsafe { ctx.device.create_image(&info, None) }.vk("vkCreateImage")?;
        let mut img = Image {
            handle,
            view: vk::ImageView::null(),
            format,
            extent,
            allocation: None,
            name: name.to_string(),
        };
        ctx.name(handle, name);
        if let Err(e) = img.bind_and_view(ctx, name) {
            img.destroy(ctx);
            return Err(e);
        }
        Ok(img)
    }

    fn bind_and_view(&mut self, ctx: &Context, name: &str) -> Result<()> {
        // SAFETY: `self.handle` was just created on this device.
        let requirements = unsafe { ctx.device.get_image_memory_requirements(self.handle) };
        let allocation = allocate(ctx, name, requirements, MemoryLocation::GpuOnly, false)?;
        // SAFETY: the memory handle is only used to bind this image, while the allocation lives.
        let (memory, offset) = (unsafe { allocation.memory() }, allocation.offset());
        self.allocation = Some(allocation);
        // SAFETY: the allocation satisfies `requirements` and is bound to nothing else.
        unsafe { ctx.device.bind_image_memory(self.handle, memory, offset) }
            .vk("vkBindImageMemory")?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(self.handle)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(self.format)
            .subresource_range(subresource(aspect_of(self.format)));
        // SAFETY: the image is bound to memory and the view matches its format and range.
        self.view =
            unsafe { ctx.device.create_image_view(&view_info, None) }.vk("vkCreateImageView")?;
        ctx.name(self.view, &format!("{name} view"));
        Ok(())
    }

    /// The image as passes see it.
    pub fn r(&self) -> ImageRef {
        ImageRef {
            image: self.handle,
            view: self.view,
            format: self.format,
        }
    }

    /// Destroy the view, the image, then free its memory (idempotent).
    pub fn destroy(&mut self, ctx: &Context) {
        // SAFETY: the caller guarantees the GPU no longer uses the image; each handle is
        // destroyed once (nulled afterwards).
        unsafe {
            if self.view != vk::ImageView::null() {
                ctx.device.destroy_image_view(self.view, None);
                self.view = vk::ImageView::null();
            }
            if self.handle != vk::Image::null() {
                ctx.device.destroy_image(self.handle, None);
                self.handle = vk::Image::null();
            }
        }
        if let Some(a) = self.allocation.take() {
            ctx.free(a);
        }
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        if self.handle != vk::Image::null() || self.allocation.is_some() {
            log::error!("image {:?} leaked (dropped without destroy)", self.name);
        }
    }
}

/// The aspect a whole-image view or barrier of `format` covers.
pub fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    if format == vk::Format::D32_SFLOAT {
        vk::ImageAspectFlags::DEPTH
    } else {
        vk::ImageAspectFlags::COLOR
    }
}

/// One named sub-allocation from gpu-allocator.
fn allocate(
    ctx: &Context,
    name: &str,
    requirements: vk::MemoryRequirements,
    location: MemoryLocation,
    linear: bool,
) -> Result<Allocation> {
    ctx.allocate(&AllocationCreateDesc {
        name,
        requirements,
        location,
        linear,
        allocation_scheme: AllocationScheme::GpuAllocatorManaged,
    })
}

/// The whole of a single-mip, single-layer image.
pub fn subresource(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// A resource freed through the context (its `destroy` is idempotent): what the helpers
/// below build and tear down.
pub trait Destroy {
    fn destroy(&mut self, ctx: &Context);
}

impl Destroy for Buffer {
    fn destroy(&mut self, ctx: &Context) {
        Buffer::destroy(self, ctx);
    }
}

impl Destroy for Image {
    fn destroy(&mut self, ctx: &Context) {
        Image::destroy(self, ctx);
    }
}

impl<T: Destroy> Destroy for Option<T> {
    fn destroy(&mut self, ctx: &Context) {
        if let Some(mut t) = self.take() {
            t.destroy(ctx);
        }
    }
}

/// Make one resource per spec, in order; where one fails, destroy those already made (newest
/// first) and return its error, so a half-built set leaves nothing behind.
pub fn make_all<S, T: Destroy>(
    ctx: &Context,
    specs: impl IntoIterator<Item = S>,
    mut make: impl FnMut(S) -> Result<T>,
) -> Result<Vec<T>> {
    let mut made: Vec<T> = Vec::new();
    for spec in specs {
        match make(spec) {
            Ok(t) => made.push(t),
            Err(e) => {
                destroy_reverse(ctx, made.iter_mut());
                return Err(e);
            }
        }
    }
    Ok(made)
}

/// Destroy `items` newest first: `items` in the order they were made, so the teardown order
/// is written once, as the creation order.
pub fn destroy_reverse<'a, T: Destroy + 'a>(
    ctx: &Context,
    items: impl DoubleEndedIterator<Item = &'a mut T>,
) {
    for t in items.rev() {
        t.destroy(ctx);
    }
}
