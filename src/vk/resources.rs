//! Buffers, images and every other Vulkan object a render creates, owned by one list.
//!
//! [`Resources`] records objects in creation order and [`Resources::destroy`] frees them in
//! reverse: views before their images, pipelines before their layouts, each allocation right
//! after the object bound to it. Every object and allocation carries a debug name.

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::Context;
use crate::error::{Error, Result, VkContext};

/// One owned Vulkan object.
enum Owned {
    Buffer(vk::Buffer, Option<Allocation>),
    Image(vk::Image, Option<Allocation>),
    ImageView(vk::ImageView),
    ShaderModule(vk::ShaderModule),
    Pipeline(vk::Pipeline),
    PipelineLayout(vk::PipelineLayout),
    DescriptorSetLayout(vk::DescriptorSetLayout),
    DescriptorPool(vk::DescriptorPool),
    QueryPool(vk::QueryPool),
    CommandPool(vk::CommandPool),
    Fence(vk::Fence),
}

/// Everything one render owns, destroyed in reverse creation order.
#[derive(Default)]
pub struct Resources {
    owned: Vec<Owned>,
}

/// An image and its full view.
#[derive(Clone, Copy, Debug)]
pub struct ImageRef {
    pub image: vk::Image,
    pub view: vk::ImageView,
    pub format: vk::Format,
}

impl Resources {
    /// Create a buffer, optionally filled with `data` (which needs a host-visible `location`).
    pub fn buffer(
        &mut self,
        ctx: &Context,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        data: Option<&[u8]>,
    ) -> Result<vk::Buffer> {
        let size = size.max(16);
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let buffer = unsafe { ctx.device.create_buffer(&info, None) }.vk("vkCreateBuffer")?;
        self.owned.push(Owned::Buffer(buffer, None));
        ctx.name(buffer, name);
        let requirements = unsafe { ctx.device.get_buffer_memory_requirements(buffer) };
        let allocation = allocate(ctx, name, requirements, location, true)?;
        let (memory, offset) = unsafe { (allocation.memory(), allocation.offset()) };
        // Owned from here on, so every error path below still frees it.
        let slot = match self.owned.last_mut() {
            Some(Owned::Buffer(_, slot)) => slot.insert(allocation),
            _ => return Err(Error::Invalid("resource list out of order".into())),
        };
        if let Some(bytes) = data {
            match slot.mapped_slice_mut() {
                Some(dst) if dst.len() >= bytes.len() => dst[..bytes.len()].copy_from_slice(bytes),
                _ => {
                    return Err(Error::Invalid(format!(
                        "buffer {name}: cannot upload {} bytes (not host-visible or too small)",
                        bytes.len()
                    )))
                }
            }
        }
        unsafe { ctx.device.bind_buffer_memory(buffer, memory, offset) }
            .vk("vkBindBufferMemory")?;
        Ok(buffer)
    }

    /// The mapped bytes of a host-visible buffer created here.
    pub fn mapped(&self, buffer: vk::Buffer) -> Option<&[u8]> {
        self.owned.iter().find_map(|o| match o {
            Owned::Buffer(b, Some(a)) if *b == buffer => a.mapped_slice(),
            _ => None,
        })
    }

    /// A 2D single-mip image in device memory, with a view of it.
    pub fn image(
        &mut self,
        ctx: &Context,
        name: &str,
        format: vk::Format,
        extent: vk::Extent2D,
        usage: vk::ImageUsageFlags,
    ) -> Result<ImageRef> {
        let aspect = aspect_of(format);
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
        let image = unsafe { ctx.device.create_image(&info, None) }.vk("vkCreateImage")?;
        self.owned.push(Owned::Image(image, None));
        ctx.name(image, name);
        let requirements = unsafe { ctx.device.get_image_memory_requirements(image) };
        let allocation = allocate(ctx, name, requirements, MemoryLocation::GpuOnly, false)?;
        let (memory, offset) = unsafe { (allocation.memory(), allocation.offset()) };
        if let Some(Owned::Image(_, slot)) = self.owned.last_mut() {
            *slot = Some(allocation);
        }
        unsafe { ctx.device.bind_image_memory(image, memory, offset) }.vk("vkBindImageMemory")?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(image)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(format)
            .subresource_range(subresource(aspect));
        let view =
            unsafe { ctx.device.create_image_view(&view_info, None) }.vk("vkCreateImageView")?;
        self.owned.push(Owned::ImageView(view));
        ctx.name(view, &format!("{name} view"));
        Ok(ImageRef {
            image,
            view,
            format,
        })
    }

    pub fn shader_module(
        &mut self,
        ctx: &Context,
        name: &str,
        spirv: &[u32],
    ) -> Result<vk::ShaderModule> {
        let info = vk::ShaderModuleCreateInfo::default().code(spirv);
        let m =
            unsafe { ctx.device.create_shader_module(&info, None) }.vk("vkCreateShaderModule")?;
        self.owned.push(Owned::ShaderModule(m));
        ctx.name(m, name);
        Ok(m)
    }

    pub fn set_layout(
        &mut self,
        ctx: &Context,
        name: &str,
        bindings: &[vk::DescriptorSetLayoutBinding<'_>],
    ) -> Result<vk::DescriptorSetLayout> {
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(bindings);
        let l = unsafe { ctx.device.create_descriptor_set_layout(&info, None) }
            .vk("vkCreateDescriptorSetLayout")?;
        self.owned.push(Owned::DescriptorSetLayout(l));
        ctx.name(l, name);
        Ok(l)
    }

    pub fn pipeline_layout(
        &mut self,
        ctx: &Context,
        name: &str,
        set_layout: vk::DescriptorSetLayout,
        push_constant_bytes: u32,
        stages: vk::ShaderStageFlags,
    ) -> Result<vk::PipelineLayout> {
        let sets = [set_layout];
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(stages)
            .size(push_constant_bytes)];
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&sets)
            .push_constant_ranges(&ranges);
        let l = unsafe { ctx.device.create_pipeline_layout(&info, None) }
            .vk("vkCreatePipelineLayout")?;
        self.owned.push(Owned::PipelineLayout(l));
        ctx.name(l, name);
        Ok(l)
    }

    /// Record a pipeline created by a pass.
    pub fn pipeline(&mut self, ctx: &Context, name: &str, p: vk::Pipeline) -> vk::Pipeline {
        self.owned.push(Owned::Pipeline(p));
        ctx.name(p, name);
        p
    }

    /// A pool with room for exactly one set of `layout`, and that set.
    pub fn descriptor_set(
        &mut self,
        ctx: &Context,
        name: &str,
        layout: vk::DescriptorSetLayout,
        bindings: &[vk::DescriptorSetLayoutBinding<'_>],
    ) -> Result<vk::DescriptorSet> {
        let sizes: Vec<vk::DescriptorPoolSize> = bindings
            .iter()
            .map(|b| vk::DescriptorPoolSize {
                ty: b.descriptor_type,
                descriptor_count: b.descriptor_count,
            })
            .collect();
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        let pool = unsafe { ctx.device.create_descriptor_pool(&info, None) }
            .vk("vkCreateDescriptorPool")?;
        self.owned.push(Owned::DescriptorPool(pool));
        ctx.name(pool, &format!("{name} pool"));
        let layouts = [layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool)
            .set_layouts(&layouts);
        let set = unsafe { ctx.device.allocate_descriptor_sets(&alloc) }
            .vk("vkAllocateDescriptorSets")?[0];
        ctx.name(set, name);
        Ok(set)
    }

    pub fn query_pool(&mut self, ctx: &Context, name: &str, count: u32) -> Result<vk::QueryPool> {
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(count.max(1));
        let q = unsafe { ctx.device.create_query_pool(&info, None) }.vk("vkCreateQueryPool")?;
        self.owned.push(Owned::QueryPool(q));
        ctx.name(q, name);
        Ok(q)
    }

    pub fn command_pool(&mut self, ctx: &Context, name: &str) -> Result<vk::CommandPool> {
        let info = vk::CommandPoolCreateInfo::default().queue_family_index(ctx.queue_family);
        let p = unsafe { ctx.device.create_command_pool(&info, None) }.vk("vkCreateCommandPool")?;
        self.owned.push(Owned::CommandPool(p));
        ctx.name(p, name);
        Ok(p)
    }

    pub fn fence(&mut self, ctx: &Context, name: &str) -> Result<vk::Fence> {
        let f = unsafe {
            ctx.device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        }
        .vk("vkCreateFence")?;
        self.owned.push(Owned::Fence(f));
        ctx.name(f, name);
        Ok(f)
    }

    /// Destroy everything in reverse creation order. Waits for the device first, so it is
    /// safe on every error path.
    pub fn destroy(&mut self, ctx: &Context) {
        let d = &ctx.device;
        unsafe {
            let _ = d.device_wait_idle();
        }
        while let Some(o) = self.owned.pop() {
            unsafe {
                match o {
                    Owned::Buffer(b, a) => {
                        d.destroy_buffer(b, None);
                        if let Some(a) = a {
                            ctx.free(a);
                        }
                    }
                    Owned::Image(i, a) => {
                        d.destroy_image(i, None);
                        if let Some(a) = a {
                            ctx.free(a);
                        }
                    }
                    Owned::ImageView(v) => d.destroy_image_view(v, None),
                    Owned::ShaderModule(m) => d.destroy_shader_module(m, None),
                    Owned::Pipeline(p) => d.destroy_pipeline(p, None),
                    Owned::PipelineLayout(l) => d.destroy_pipeline_layout(l, None),
                    Owned::DescriptorSetLayout(l) => d.destroy_descriptor_set_layout(l, None),
                    Owned::DescriptorPool(p) => d.destroy_descriptor_pool(p, None),
                    Owned::QueryPool(q) => d.destroy_query_pool(q, None),
                    Owned::CommandPool(p) => d.destroy_command_pool(p, None),
                    Owned::Fence(f) => d.destroy_fence(f, None),
                }
            }
        }
    }
}

impl Drop for Resources {
    fn drop(&mut self) {
        // `destroy` needs the context; reaching here non-empty is a bug we want to see.
        if !self.owned.is_empty() {
            log::error!(
                "{} Vulkan objects leaked (Resources dropped without destroy)",
                self.owned.len()
            );
        }
    }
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
