//! A host renderer over deferred-phong's core, through its public API alone.
//!
//! It does what an engine embedding the crate does: it creates its own Vulkan 1.3 instance and
//! device, lends them to the crate ([`ExternalDevice`]), owns the output image, the command
//! buffer, the fence and the readback, has the [`Renderer`] record each frame into its command
//! buffer ([`Renderer::record`]), submits, and reads the image back itself. Each frame is held
//! against the same frame rendered by the renderer's own submit-and-read-back mode
//! ([`Renderer::render_frame`]), bit for bit. Exit status 0 when every frame matches.
//!
//! Built against `deferred-phong` with `default-features = false` (`.ci/run` runs it), so it
//! sees exactly the facade a host gets: no lab module, no clap, plotters or winit.
//!
//! Teardown order (the host's objects last, the device after everything made on it): the
//! renderer, the crate's context (its allocations), then the host's fence, command pool,
//! readback buffer and image with their memory, the device, the instance.

use std::ffi::CStr;
use std::process::ExitCode;

use deferred_phong::ash::{self, vk};
use deferred_phong::{
    builtin_scene, Access, Context, ExternalDevice, Frame, HostImage, RenderOptions, Renderer,
};

/// A failure, as a message (the host prints it and exits non-zero).
type Result<T> = std::result::Result<T, String>;

fn vkr(what: &str) -> impl FnOnce(vk::Result) -> String + '_ {
    move |e| format!("{what}: {e}")
}

/// The host's own device: Vulkan 1.3, one graphics+compute queue, with the features the
/// crate requires (`dynamicRendering`, `synchronization2`, `geometryShader`).
struct HostDevice {
    entry: ash::Entry,
    instance: ash::Instance,
    physical: vk::PhysicalDevice,
    device: ash::Device,
    queue: vk::Queue,
    family: u32,
}

impl HostDevice {
    fn new() -> Result<HostDevice> {
        // SAFETY: loading the system Vulkan loader; failure is reported.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| format!("Vulkan loader: {e}"))?;
        let app = vk::ApplicationInfo::default()
            .application_name(c"deferred-phong host example")
            .api_version(vk::API_VERSION_1_3);
        // SAFETY: a plain instance; the create info lives for the call.
        let instance = unsafe {
            entry.create_instance(
                &vk::InstanceCreateInfo::default().application_info(&app),
                None,
            )
        }
        .map_err(vkr("vkCreateInstance"))?;
        match HostDevice::open(&entry, &instance) {
            Ok((physical, device, queue, family)) => Ok(HostDevice {
                entry,
                instance,
                physical,
                device,
                queue,
                family,
            }),
            Err(e) => {
                // SAFETY: nothing was created from the instance that still lives.
                unsafe { instance.destroy_instance(None) };
                Err(e)
            }
        }
    }

    fn open(
        entry: &ash::Entry,
        instance: &ash::Instance,
    ) -> Result<(vk::PhysicalDevice, ash::Device, vk::Queue, u32)> {
        let _ = entry;
        // SAFETY: the instance is live.
        let physicals =
            unsafe { instance.enumerate_physical_devices() }.map_err(vkr("physical devices"))?;
        let want = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
        let (physical, family) = physicals
            .iter()
            .find_map(|&p| {
                // SAFETY: `p` came from this instance.
                let props = unsafe { instance.get_physical_device_properties(p) };
                if props.api_version < vk::API_VERSION_1_3 {
                    return None;
                }
                // SAFETY: as above.
                let families = unsafe { instance.get_physical_device_queue_family_properties(p) };
                let f = families.iter().position(|f| f.queue_flags.contains(want))?;
                Some((p, f as u32))
            })
            .ok_or("no Vulkan 1.3 device with a graphics+compute queue")?;
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&priorities)];
        let features = vk::PhysicalDeviceFeatures::default().geometry_shader(true);
        let mut v13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true);
        let info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_features(&features)
            .push_next(&mut v13);
        // SAFETY: `physical` is from this instance; the create info and its chain live for
        // the call.
        let device = unsafe { instance.create_device(physical, &info, None) }
            .map_err(vkr("vkCreateDevice"))?;
        // SAFETY: queue 0 of `family` was created with the device.
        let queue = unsafe { device.get_device_queue(family, 0) };
        Ok((physical, device, queue, family))
    }

    /// A memory type index with `flags` among `bits`.
    fn memory_type(&self, bits: u32, flags: vk::MemoryPropertyFlags) -> Result<u32> {
        // SAFETY: the physical device is live.
        let props = unsafe {
            self.instance
                .get_physical_device_memory_properties(self.physical)
        };
        (0..props.memory_type_count)
            .find(|&i| {
                bits & (1 << i) != 0
                    && props.memory_types[i as usize]
                        .property_flags
                        .contains(flags)
            })
            .ok_or_else(|| format!("no memory type with {flags:?}"))
    }

    fn destroy(self) {
        // SAFETY: everything made on the device was destroyed before (see the module
        // documentation's order).
        unsafe {
            self.device.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}

/// What the host owns for its frames: the output image, a readback buffer, a command pool
/// and buffer, a fence.
struct HostFrame {
    image: vk::Image,
    image_memory: vk::DeviceMemory,
    view: vk::ImageView,
    extent: vk::Extent2D,
    format: vk::Format,
    readback: vk::Buffer,
    readback_memory: vk::DeviceMemory,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
}

impl HostFrame {
    fn new(host: &HostDevice, extent: vk::Extent2D, format: vk::Format) -> Result<HostFrame> {
        let d = &host.device;
        let mut f = HostFrame {
            image: vk::Image::null(),
            image_memory: vk::DeviceMemory::null(),
            view: vk::ImageView::null(),
            extent,
            format,
            readback: vk::Buffer::null(),
            readback_memory: vk::DeviceMemory::null(),
            pool: vk::CommandPool::null(),
            cmd: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
        };
        // Whatever fails part-way, `destroy` frees what was made (null handles are skipped).
        match f.create(host, d) {
            Ok(()) => Ok(f),
            Err(e) => {
                f.destroy(d);
                Err(e)
            }
        }
    }

    fn create(&mut self, host: &HostDevice, d: &ash::Device) -> Result<()> {
        let usage = vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(self.format)
            .extent(vk::Extent3D {
                width: self.extent.width,
                height: self.extent.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .usage(usage);
        let bytes = self.extent.width as u64 * self.extent.height as u64 * 16;
        // SAFETY: plain object creation and binding on a live device; every handle made is
        // stored in `self` before the next call, so `destroy` frees it on failure.
        unsafe {
            self.image = d.create_image(&info, None).map_err(vkr("image"))?;
            let req = d.get_image_memory_requirements(self.image);
            let ty =
                host.memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::DEVICE_LOCAL)?;
            self.image_memory = d
                .allocate_memory(
                    &vk::MemoryAllocateInfo::default()
                        .allocation_size(req.size)
                        .memory_type_index(ty),
                    None,
                )
                .map_err(vkr("image memory"))?;
            d.bind_image_memory(self.image, self.image_memory, 0)
                .map_err(vkr("bind image"))?;
            let range = vk::ImageSubresourceRange::default()
                .aspect_mask(vk::ImageAspectFlags::COLOR)
                .level_count(1)
                .layer_count(1);
            self.view = d
                .create_image_view(
                    &vk::ImageViewCreateInfo::default()
                        .image(self.image)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(self.format)
                        .subresource_range(range),
                    None,
                )
                .map_err(vkr("image view"))?;
            self.readback = d
                .create_buffer(
                    &vk::BufferCreateInfo::default()
                        .size(bytes)
                        .usage(vk::BufferUsageFlags::TRANSFER_DST),
                    None,
                )
                .map_err(vkr("readback buffer"))?;
            let req = d.get_buffer_memory_requirements(self.readback);
            let ty = host.memory_type(
                req.memory_type_bits,
                vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT,
            )?;
            self.readback_memory = d
                .allocate_memory(
                    &vk::MemoryAllocateInfo::default()
                        .allocation_size(req.size)
                        .memory_type_index(ty),
                    None,
                )
                .map_err(vkr("readback memory"))?;
            d.bind_buffer_memory(self.readback, self.readback_memory, 0)
                .map_err(vkr("bind readback"))?;
            self.pool = d
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default().queue_family_index(host.family),
                    None,
                )
                .map_err(vkr("command pool"))?;
            self.cmd = d
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(self.pool)
                        .command_buffer_count(1),
                )
                .map_err(vkr("command buffer"))?[0];
            self.fence = d
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .map_err(vkr("fence"))?;
        }
        Ok(())
    }

    /// One frame: the renderer records into the host's command buffer, writing the host's
    /// image and leaving it ready for a copy (`after`); the host copies it to its readback
    /// buffer, submits, waits, and reads.
    fn render(
        &self,
        host: &HostDevice,
        ctx: &Context,
        r: &mut Renderer,
        frame: &Frame,
        before: Access,
    ) -> Result<Vec<[f32; 4]>> {
        let d = &host.device;
        let target = HostImage {
            image: self.image,
            view: self.view,
            format: self.format,
            extent: self.extent,
            before,
            after: Access::TransferRead,
        };
        // SAFETY: the previous submission was waited for, so the pool may be reset.
        unsafe {
            d.reset_command_pool(self.pool, vk::CommandPoolResetFlags::empty())
                .map_err(vkr("reset pool"))?;
            d.begin_command_buffer(self.cmd, &vk::CommandBufferBeginInfo::default())
                .map_err(vkr("begin"))?;
        }
        r.record(ctx, frame, self.cmd, &target)
            .map_err(|e| format!("record: {e}"))?;
        let region = vk::BufferImageCopy::default()
            .image_subresource(
                vk::ImageSubresourceLayers::default()
                    .aspect_mask(vk::ImageAspectFlags::COLOR)
                    .layer_count(1),
            )
            .image_extent(vk::Extent3D {
                width: self.extent.width,
                height: self.extent.height,
                depth: 1,
            });
        let to_host = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::COPY)
            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::HOST)
            .dst_access_mask(vk::AccessFlags2::HOST_READ)];
        let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(self.cmd)];
        // SAFETY: `cmd` is recording; the image is in TRANSFER_SRC_OPTIMAL, as `after` asked,
        // and the buffer holds it. The queue is shared with the crate: the submit holds the
        // queue's one lock (`ExternalDevice::queue_lock`, which `ctx` shares).
        unsafe {
            d.cmd_copy_image_to_buffer(
                self.cmd,
                self.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                self.readback,
                &[region],
            );
            d.cmd_pipeline_barrier2(
                self.cmd,
                &vk::DependencyInfo::default().memory_barriers(&to_host),
            );
            d.end_command_buffer(self.cmd).map_err(vkr("end"))?;
            ctx.submit(
                &[vk::SubmitInfo2::default().command_buffer_infos(&cmds)],
                self.fence,
            )
            .map_err(|e| format!("submit: {e}"))?;
            d.wait_for_fences(&[self.fence], true, u64::MAX)
                .map_err(vkr("wait"))?;
            d.reset_fences(&[self.fence]).map_err(vkr("reset fence"))?;
        }
        let n = self.extent.width as usize * self.extent.height as usize;
        let mut out = vec![[0f32; 4]; n];
        // SAFETY: the memory is host-visible and coherent, the copy finished (fence), and
        // `out` has exactly the buffer's bytes.
        unsafe {
            let p = d
                .map_memory(
                    self.readback_memory,
                    0,
                    vk::WHOLE_SIZE,
                    vk::MemoryMapFlags::empty(),
                )
                .map_err(vkr("map"))?;
            std::ptr::copy_nonoverlapping(p as *const [f32; 4], out.as_mut_ptr(), n);
            d.unmap_memory(self.readback_memory);
        }
        Ok(out)
    }

    fn destroy(&mut self, d: &ash::Device) {
        // SAFETY: nothing submitted is pending (every submission was waited for); null
        // handles are ignored by the destroy calls.
        unsafe {
            d.destroy_fence(self.fence, None);
            d.destroy_command_pool(self.pool, None);
            d.destroy_buffer(self.readback, None);
            d.free_memory(self.readback_memory, None);
            d.destroy_image_view(self.view, None);
            d.destroy_image(self.image, None);
            d.free_memory(self.image_memory, None);
        }
    }
}

fn run(host: &HostDevice) -> Result<u32> {
    let ctx = Context::from_external(&ExternalDevice::new(
        host.entry.clone(),
        host.instance.clone(),
        host.physical,
        host.device.clone(),
        host.queue,
        host.family,
    ))
    .map_err(|e| e.to_string())?;
    let mut scene = builtin_scene();
    scene.render.width = 48;
    scene.render.height = 32;
    let format = Renderer::output_format(&scene.render.knobs);
    let extent = vk::Extent2D {
        width: scene.render.width,
        height: scene.render.height,
    };
    let mut frames = HostFrame::new(host, extent, format)?;
    let mut renderer = Renderer::new(&ctx).map_err(|e| e.to_string())?;
    let result = (|| {
        let mut frame = Frame::new(&scene);
        let mut mismatched = 0;
        // The first frame discards the image's contents; later ones follow the copy.
        let mut before = Access::Nothing;
        for k in 0..3 {
            frame.update(&scene.at_frame(k));
            let mine = frames.render(host, &ctx, &mut renderer, &frame, before)?;
            before = Access::TransferRead;
            let own = renderer
                .render_frame(&ctx, &frame, &RenderOptions::default())
                .map_err(|e| e.to_string())?;
            let same = own.hdr.len() == mine.len()
                && own
                    .hdr
                    .iter()
                    .zip(&mine)
                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
            // Identical images could both be wrong the same way: a lit frame has many values.
            let mut values: Vec<[u32; 4]> = mine.iter().map(|p| p.map(f32::to_bits)).collect();
            values.sort_unstable();
            values.dedup();
            if values.len() < 64 {
                return Err(format!(
                    "frame {k} has {} distinct pixel values",
                    values.len()
                ));
            }
            let timings = renderer.last_timings(&ctx).map_err(|e| e.to_string())?;
            println!(
                "frame {k}: {}x{} recorded into the host's command buffer, {} with the \
                 renderer's own read-back{}",
                extent.width,
                extent.height,
                if same { "identical" } else { "DIFFERENT" },
                timings.map_or(String::new(), |t| format!(
                    ", {:.2} ms on the GPU",
                    t.frame_ms
                )),
            );
            mismatched += u32::from(!same);
        }
        Ok(mismatched)
    })();
    renderer.destroy(&ctx);
    let leaks = ctx.finish();
    frames.destroy(&host.device);
    if !leaks.is_empty() {
        return Err(format!("teardown left {} validation messages", leaks.len()));
    }
    result
}

fn main() -> ExitCode {
    let host = match HostDevice::new() {
        Ok(h) => h,
        Err(e) => {
            eprintln!("deferred-phong-host: error: {e}");
            return ExitCode::from(2);
        }
    };
    // SAFETY: the physical device is live.
    let props = unsafe { host.instance.get_physical_device_properties(host.physical) };
    let name = props
        .device_name_as_c_str()
        .map_or("?", |n: &CStr| n.to_str().unwrap_or("?"))
        .to_string();
    println!("host device: {name}");
    let status = match run(&host) {
        Ok(0) => ExitCode::SUCCESS,
        Ok(n) => {
            eprintln!("deferred-phong-host: error: {n} frames differed");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("deferred-phong-host: error: {e}");
            ExitCode::from(2)
        }
    };
    host.destroy();
    status
}
