//! Instance, physical device, logical device, queue, allocator and debug hooks.
//!
//! Headless unless asked: a window's surface extensions and `VK_KHR_swapchain` come with
//! [`ContextOptions`]. Teardown order (`Context::teardown`): wait idle, free the allocator's
//! memory blocks (it must go before the device), destroy the device, the debug
//! messenger, then the instance.
//!
//! Threading: `Context` is `Send` and `Sync`. Every handle in it is plain data; the allocator is
//! behind a mutex; the one thing Vulkan requires to be externally synchronized here, the queue
//! (`vkQueueSubmit2`), is only reached through [`Context::submit`], which holds `queue_lock`. A
//! host that shares the queue ([`Context::from_external`]) must not submit to it from another
//! thread while this crate does.

use std::ffi::{CStr, CString};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::{AllocationSizes, AllocatorDebugSettings};

use super::debug::messenger_info;
use crate::error::{Error, Result, VkContext};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// How to open the device.
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Enable VK_LAYER_KHRONOS_validation and record its warnings and errors.
    pub validate: bool,
    /// Pick the first device whose name contains this (case-insensitive).
    pub device: Option<String>,
    /// Extra instance extensions (a window's surface, as the viewer's `vk::surface::instance_extensions`).
    pub instance_extensions: Vec<&'static CStr>,
    /// Enable `VK_KHR_swapchain` on the device (presenting to a window); a device without it
    /// is refused.
    pub swapchain: bool,
}

/// An open Vulkan device with one graphics+compute queue.
///
/// Its fields are the crate's: a host reads them through the methods below, and reaches the
/// queue only through [`Context::submit`] (or, with a device of its own, through the lock it
/// shares in [`ExternalDevice::queue_lock`](crate::ExternalDevice::queue_lock)).
pub struct Context {
    pub(crate) entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    pub(crate) properties: vk::PhysicalDeviceProperties,
    pub(crate) device_name: String,
    /// Whether the queue can write timestamps.
    pub(crate) timestamps: bool,
    /// Whether `shaderFloat64` / `shaderFloat16` are enabled (`precision = "f64"` / `"f16"`;
    /// for a host's device, what its [`ExternalDevice`](crate::ExternalDevice) declares).
    pub(crate) float64: bool,
    pub(crate) float16: bool,
    /// Whether `VK_KHR_swapchain` is enabled ([`ContextOptions::swapchain`]).
    #[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
    pub(crate) swapchain: bool,
    pub(super) allocator: ManuallyDrop<Mutex<Allocator>>,
    /// Serializes queue submissions (Vulkan: a queue is externally synchronized); shared with
    /// every other context on the same queue ([`ExternalDevice::queue_lock`](crate::ExternalDevice::queue_lock)).
    pub(super) queue_lock: Arc<Mutex<()>>,
    /// Memory allocations made so far, and bytes of device memory in live allocations.
    pub(super) allocations: AtomicU64,
    pub(super) live_bytes: AtomicU64,
    pub(super) debug_instance: Option<ash::ext::debug_utils::Instance>,
    pub(super) debug_device: Option<ash::ext::debug_utils::Device>,
    pub(super) messenger: vk::DebugUtilsMessengerEXT,
    /// Where the messenger callback appends messages (its user data points into this Arc, which
    /// outlives the messenger: the instance is destroyed before the Arc is dropped).
    pub(super) messages: Arc<Mutex<Vec<String>>>,
    /// Messages already handed to a caller (by `finish`) or present before teardown.
    pub(super) reported: usize,
    pub(super) torn_down: bool,
    /// False for a host renderer's device ([`Context::from_external`](crate::Context::from_external)): teardown then frees only
    /// what this crate allocated and leaves the device and instance alone.
    pub(super) owns_device: bool,
}

fn no_driver(what: &str) -> Error {
    Error::NoVulkan(format!(
        "{what}. Install a Vulkan driver and loader; on Debian: \
         apt-get install libvulkan1 mesa-vulkan-drivers (lavapipe, a CPU driver)"
    ))
}

/// Step 1: check that the loader offers what `options` ask (the window's instance
/// extensions, the validation layer); returns whether VK_EXT_debug_utils is there (object
/// names and, with validation, its messages).
fn instance_support(entry: &ash::Entry, options: &ContextOptions) -> Result<bool> {
    // SAFETY: the entry points were loaded from the system loader above.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }
        .vk("vkEnumerateInstanceLayerProperties")?;
    let has_layer = |name: &CStr| {
        layers
            .iter()
            .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == name))
    };
    // SAFETY: as above; no layer name is passed.
    let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
        .vk("vkEnumerateInstanceExtensionProperties")?;
    let has_extension = |name: &CStr| {
        extensions
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(name))
    };
    let has_debug_utils = has_extension(ash::ext::debug_utils::NAME);
    if let Some(missing) = options
        .instance_extensions
        .iter()
        .find(|&&e| !has_extension(e))
    {
        return Err(Error::NoVulkan(format!(
            "the Vulkan loader offers no {} (a driver that presents to this display)",
            missing.to_string_lossy()
        )));
    }
    if options.validate && !has_layer(VALIDATION_LAYER) {
        return Err(Error::NoVulkan(
            "--validate needs VK_LAYER_KHRONOS_validation; on Debian: \
             apt-get install vulkan-validationlayers"
                .into(),
        ));
    }
    if options.validate && !has_debug_utils {
        return Err(Error::NoVulkan(
            "--validate needs the VK_EXT_debug_utils instance extension".into(),
        ));
    }
    Ok(has_debug_utils)
}

/// Step 2: the Vulkan 1.3 instance, with the validation layer and its messenger where asked.
fn create_instance(
    entry: &ash::Entry,
    options: &ContextOptions,
    has_debug_utils: bool,
    messenger_info: vk::DebugUtilsMessengerCreateInfoEXT<'static>,
) -> Result<ash::Instance> {
    let app = vk::ApplicationInfo::default()
        .application_name(c"deferred-phong")
        .engine_name(c"deferred-phong")
        .api_version(vk::API_VERSION_1_3);
    let layer_names: Vec<*const i8> = if options.validate {
        vec![VALIDATION_LAYER.as_ptr()]
    } else {
        vec![]
    };
    let mut ext_names: Vec<*const i8> = options
        .instance_extensions
        .iter()
        .map(|e| e.as_ptr())
        .collect();
    if has_debug_utils {
        ext_names.push(ash::ext::debug_utils::NAME.as_ptr());
    }
    let mut create = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layer_names)
        .enabled_extension_names(&ext_names);
    let mut messenger_info = messenger_info;
    if options.validate {
        // Also catch messages from vkCreateInstance / vkDestroyInstance themselves.
        create = create.push_next(&mut messenger_info);
    }
    // SAFETY: the create info and everything it points to live across the call.
    match unsafe { entry.create_instance(&create, None) } {
        Ok(i) => Ok(i),
        Err(e) => Err(match e {
                vk::Result::ERROR_INCOMPATIBLE_DRIVER => {
                    no_driver("no Vulkan 1.3 driver is installed")
                }
                e => Error::Vulkan {
                    call: "vkCreateInstance",
                    result: e,
                },
        }),
    }
}

/// Step 4: check the features the renderer needs (dynamicRendering, synchronization2,
/// geometryShader) and return the optional ones it uses where offered (shaderFloat64,
/// shaderFloat16: the `precision` knob's f64 and f16).
fn optional_features(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    device_name: &str,
) -> Result<(bool, bool)> {
    let mut f13 = vk::PhysicalDeviceVulkan13Features::default();
    let mut f12 = vk::PhysicalDeviceVulkan12Features::default();
    let (geometry_shader, float64) = {
        let mut f2 = vk::PhysicalDeviceFeatures2::default()
            .push_next(&mut f13)
            .push_next(&mut f12);
        // SAFETY: `physical` came from this instance; the chain points at live structs.
        unsafe { instance.get_physical_device_features2(physical, &mut f2) };
        (
            f2.features.geometry_shader,
            f2.features.shader_float64 == vk::TRUE,
        )
    };
    let float16 = f12.shader_float16 == vk::TRUE;
    // geometryShader only for gl_PrimitiveID in the fragment stage (the G-buffer's primitive
    // id, which the reference comparison uses to match triangles).
    if f13.dynamic_rendering == vk::FALSE
        || f13.synchronization2 == vk::FALSE
        || geometry_shader == vk::FALSE
    {
        return Err(Error::NoVulkan(format!(
            "device {device_name} lacks dynamicRendering, synchronization2 (Vulkan 1.3) \
             or geometryShader"
        )));
    }
    Ok((float64, float16))
}

/// Step 5: the logical device with its one queue, the required features and the optional
/// ones offered, and VK_KHR_swapchain where a window asks.
fn create_device(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
    options: &ContextOptions,
    float64: bool,
    float16: bool,
) -> Result<ash::Device> {
    // The f64 and f16 lighting variants (settings::Precision) where the device has them.
    let core = vk::PhysicalDeviceFeatures::default()
        .geometry_shader(true)
        .shader_float64(float64);
    let mut enable13 = vk::PhysicalDeviceVulkan13Features::default()
        .dynamic_rendering(true)
        .synchronization2(true);
    let mut enable12 = vk::PhysicalDeviceVulkan12Features::default().shader_float16(float16);
    if options.swapchain {
        // SAFETY: `physical` belongs to this instance.
        let available = unsafe { instance.enumerate_device_extension_properties(physical) }
            .vk("vkEnumerateDeviceExtensionProperties")?;
        let has = available
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(ash::khr::swapchain::NAME));
        if !has {
            return Err(Error::NoVulkan(
                "cannot present to a window (no VK_KHR_swapchain)".into(),
            ));
        }
    }
    let device_extensions: Vec<*const i8> = match options.swapchain {
        true => vec![ash::khr::swapchain::NAME.as_ptr()],
        false => vec![],
    };
    let priorities = [1.0f32];
    let queue_info = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(queue_family)
        .queue_priorities(&priorities)];
    let device_info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queue_info)
        .enabled_extension_names(&device_extensions)
        .enabled_features(&core)
        .push_next(&mut enable13)
        .push_next(&mut enable12);
    let device =
        // SAFETY: the create info and everything it chains live across the call.
        unsafe { instance.create_device(physical, &device_info, None) }.vk("vkCreateDevice")?;
    Ok(device)
}

impl Context {
    /// Open a device, in named steps: load the loader, check what `options` ask of it
    /// (`instance_support`), create the instance (`create_instance`) and the validation
    /// messenger, pick the device and its queue family (`pick_device`), check its features
    /// (`optional_features`), create the device (`create_device`) and the allocator.
    pub fn new(options: &ContextOptions) -> Result<Context> {
        // SAFETY: loading the system Vulkan loader; failure is reported, not assumed.
        let entry = unsafe { ash::Entry::load() }
            .map_err(|e| no_driver(&format!("cannot load the Vulkan loader ({e})")))?;

        let has_debug_utils = instance_support(&entry, options)?;
        let messages = Arc::new(Mutex::new(Vec::<String>::new()));
        let messenger_info = messenger_info(&messages);
        let instance = create_instance(&entry, options, has_debug_utils, messenger_info)?;

        // From here on, a failure must tear down what exists: build a partial context whose
        // Drop does that.
        let mut ctx = PartialContext {
            instance: instance.clone(),
            debug_instance: None,
            messenger: vk::DebugUtilsMessengerEXT::null(),
            device: None,
            armed: true,
        };
        if options.validate {
            let di = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: the instance is live; the user data outlives the messenger (see `messages`).
            ctx.messenger = unsafe { di.create_debug_utils_messenger(&messenger_info, None) }
                .vk("vkCreateDebugUtilsMessengerEXT")?;
            ctx.debug_instance = Some(di);
        } else if has_debug_utils {
            ctx.debug_instance = Some(ash::ext::debug_utils::Instance::new(&entry, &instance));
        }

        let (physical, queue_family, properties) = pick_device(&instance, options)?;
        let device_name = properties
            .device_name_as_c_str()
            .map_or_else(|_| "?".into(), |n| n.to_string_lossy().into_owned());

        let (float64, float16) = optional_features(&instance, physical, &device_name)?;
        let device = create_device(&instance, physical, queue_family, options, float64, float16)
            .map_err(|e| match e {
                Error::NoVulkan(m) => Error::NoVulkan(format!("device {device_name} {m}")),
                e => e,
            })?;
        ctx.device = Some(device.clone());
        // SAFETY: queue 0 of `queue_family` was requested in the create info.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        // SAFETY: `physical` belongs to this instance.
        let qprops = unsafe { instance.get_physical_device_queue_family_properties(physical) };
        let timestamps = properties.limits.timestamp_compute_and_graphics == vk::TRUE
            && qprops[queue_family as usize].timestamp_valid_bits > 0;

        let allocator = new_allocator(&instance, &device, physical)?;

        let debug_device = ctx
            .debug_instance
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&instance, &device));
        // Success: the Context takes over everything the partial context would have freed.
        ctx.armed = false;
        let debug_instance = ctx.debug_instance.take();
        let messenger = ctx.messenger;
        drop(ctx);
        log::info!(
            "device: {device_name} (Vulkan {}.{}, driver {}), validation {}, f64 {}, f16 {}",
            vk::api_version_major(properties.api_version),
            vk::api_version_minor(properties.api_version),
            properties.driver_version,
            if options.validate { "on" } else { "off" },
            if float64 { "yes" } else { "no" },
            if float16 { "yes" } else { "no" }
        );
        let c = Context {
            entry,
            instance,
            physical,
            device,
            queue,
            queue_family,
            properties,
            device_name,
            timestamps,
            float64,
            float16,
            swapchain: options.swapchain,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            queue_lock: Arc::new(Mutex::new(())),
            allocations: AtomicU64::new(0),
            live_bytes: AtomicU64::new(0),
            debug_instance,
            debug_device,
            messenger,
            messages,
            reported: 0,
            torn_down: false,
            owns_device: true,
        };
        c.name(c.queue, "main queue");
        Ok(c)
    }

    /// Give a Vulkan object a debug name (shown by the validation layer and by tools).
    pub fn name<H: vk::Handle>(&self, handle: H, name: &str) {
        if let Some(d) = &self.debug_device {
            let Ok(cname) = CString::new(name) else {
                return;
            };
            let info = vk::DebugUtilsObjectNameInfoEXT::default()
                .object_handle(handle)
                .object_name(&cname);
            // Naming is best effort: a failure only loses a label.
            // SAFETY: `handle` is a live object of this device; the name is NUL-terminated.
            let _ = unsafe { d.set_debug_utils_object_name(&info) };
        }
    }

    /// Validation-layer warnings and errors recorded so far (empty without `--validate`).
    pub fn validation_messages(&self) -> Vec<String> {
        self.messages.lock().map(|v| v.clone()).unwrap_or_default()
    }

    fn allocator(&self) -> std::sync::MutexGuard<'_, Allocator> {
        // A poisoned lock only means another thread panicked mid-allocation; the allocator
        // itself is still consistent enough to free memory.
        self.allocator.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One named sub-allocation from gpu-allocator, counted for [`Context::allocation_count`].
    pub(crate) fn allocate(&self, desc: &AllocationCreateDesc<'_>) -> Result<Allocation> {
        let a = self
            .allocator()
            .allocate(desc)
            .map_err(|source| Error::Allocation {
                name: desc.name.into(),
                source,
            })?;
        self.allocations.fetch_add(1, Ordering::Relaxed);
        self.live_bytes.fetch_add(a.size(), Ordering::Relaxed);
        log::debug!("allocated {} bytes for {:?}", a.size(), desc.name);
        Ok(a)
    }

    /// Return an allocation (its buffer or image must already be destroyed).
    pub(crate) fn free(&self, allocation: Allocation) {
        self.live_bytes
            .fetch_sub(allocation.size(), Ordering::Relaxed);
        if let Err(e) = self.allocator().free(allocation) {
            log::error!("freeing GPU memory failed: {e}");
        }
    }

    /// How many memory allocations this context has made since it was opened: a renderer's
    /// steady state makes none.
    pub fn allocation_count(&self) -> u64 {
        self.allocations.load(Ordering::Relaxed)
    }

    /// Bytes of GPU memory in this context's live allocations.
    pub fn device_bytes(&self) -> u64 {
        self.live_bytes.load(Ordering::Relaxed)
    }

    /// Submit to the context's queue; the only place this crate touches the queue.
    pub fn submit(&self, submits: &[vk::SubmitInfo2<'_>], fence: vk::Fence) -> Result<()> {
        let _guard = self.queue_lock.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: the queue is externally synchronized by `queue_lock`; the submit infos and the
        // command buffers they name are valid and fully recorded (the caller's contract).
        unsafe { self.device.queue_submit2(self.queue, submits, fence) }.vk("vkQueueSubmit2")
    }

    /// Present to the context's queue (`VK_KHR_swapchain`), under the same lock as
    /// [`Context::submit`]. Returns whether the swapchain is suboptimal.
    pub fn present(
        &self,
        swapchain: &ash::khr::swapchain::Device,
        info: &vk::PresentInfoKHR<'_>,
    ) -> std::result::Result<bool, vk::Result> {
        let _guard = self.queue_lock.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: the queue is externally synchronized by `queue_lock`; the present info and
        // what it names are valid (the caller's contract).
        unsafe { swapchain.queue_present(self.queue, info) }
    }

    /// Names of allocations still alive: empty after every render (checked by the tests).
    pub fn live_allocations(&self) -> Vec<String> {
        self.allocator()
            .generate_report()
            .allocations
            .iter()
            .map(|a| a.name.clone())
            .collect()
    }
}

impl Context {
    /// The logical device (to create the host's own objects on it).
    pub fn device(&self) -> &ash::Device {
        &self.device
    }

    /// The instance the device was created from.
    pub fn instance(&self) -> &ash::Instance {
        &self.instance
    }

    /// The physical device.
    pub fn physical_device(&self) -> vk::PhysicalDevice {
        self.physical
    }

    /// The family of the one queue: [`crate::Renderer::record`]'s command buffers must be
    /// submitted to a queue of it.
    pub fn queue_family(&self) -> u32 {
        self.queue_family
    }

    /// The device's name, as the driver reports it.
    pub fn device_name(&self) -> &str {
        &self.device_name
    }

    /// Tear the device down now and return every validation message, including what the layer
    /// says at vkDestroyDevice about objects still alive: tests call this to prove that
    /// teardown leaves nothing behind.
    pub fn finish(mut self) -> Vec<String> {
        self.teardown();
        let all = self.validation_messages();
        self.reported = all.len();
        all
    }

    /// Wait idle; drop the allocator (it frees its memory blocks, and logs leaked allocations,
    /// so it must go before the device); destroy the device, the messenger, the instance.
    fn teardown(&mut self) {
        if self.torn_down {
            return;
        }
        self.torn_down = true;
        // SAFETY: after waiting idle nothing is in flight; the allocator (and every allocation,
        // freed by their owners before) goes before the device, the device before the
        // messenger and instance; each is destroyed once (`torn_down`).
        unsafe {
            let _ = self.device.device_wait_idle();
            ManuallyDrop::drop(&mut self.allocator);
            if !self.owns_device {
                return;
            }
            self.device.destroy_device(None);
            if let Some(d) = &self.debug_instance {
                if self.messenger != vk::DebugUtilsMessengerEXT::null() {
                    d.destroy_debug_utils_messenger(self.messenger, None);
                }
            }
            self.instance.destroy_instance(None);
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        if !self.torn_down {
            self.reported = self.validation_messages().len();
            self.teardown();
        }
        // Anything the layer said during teardown has no caller left to read it: print it.
        let msgs = self.validation_messages();
        for m in &msgs[self.reported.min(msgs.len())..] {
            log::error!("validation layer at teardown: {m}");
        }
    }
}

/// gpu-allocator with 64 MiB blocks, logging leaked allocations when it is dropped.
pub(super) fn new_allocator(
    instance: &ash::Instance,
    device: &ash::Device,
    physical: vk::PhysicalDevice,
) -> Result<Allocator> {
    let mut debug_settings = AllocatorDebugSettings::default();
    debug_settings.log_leaks_on_shutdown = true;
    Allocator::new(&AllocatorCreateDesc {
        instance: instance.clone(),
        device: device.clone(),
        physical_device: physical,
        debug_settings,
        buffer_device_address: false,
        allocation_sizes: AllocationSizes::new(64 << 20, 64 << 20),
    })
    .map_err(|source| Error::Allocation {
        name: "allocator".into(),
        source,
    })
}

/// Cleans up a half-built context when `Context::new` fails part-way (while `armed`).
struct PartialContext {
    instance: ash::Instance,
    debug_instance: Option<ash::ext::debug_utils::Instance>,
    messenger: vk::DebugUtilsMessengerEXT,
    device: Option<ash::Device>,
    armed: bool,
}

impl Drop for PartialContext {
    fn drop(&mut self) {
        if !self.armed {
            return;
        }
        // SAFETY: the half-built objects are unused and destroyed once, device first.
        unsafe {
            if let Some(d) = self.device.take() {
                d.destroy_device(None);
            }
            if let (Some(d), false) = (
                &self.debug_instance,
                self.messenger == vk::DebugUtilsMessengerEXT::null(),
            ) {
                d.destroy_debug_utils_messenger(self.messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

fn pick_device(
    instance: &ash::Instance,
    options: &ContextOptions,
) -> Result<(vk::PhysicalDevice, u32, vk::PhysicalDeviceProperties)> {
    let devices =
        // SAFETY: the instance is live.
        unsafe { instance.enumerate_physical_devices() }.vk("vkEnumeratePhysicalDevices")?;
    if devices.is_empty() {
        return Err(no_driver("no Vulkan device found"));
    }
    let mut candidates = Vec::new();
    for pd in devices {
        // SAFETY: `pd` was enumerated from this instance.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map_or_else(|_| String::new(), |n| n.to_string_lossy().into_owned());
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        let want = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
        let Some(qf) = families.iter().position(|f| f.queue_flags.contains(want)) else {
            continue;
        };
        let rank = match props.device_type {
            vk::PhysicalDeviceType::DISCRETE_GPU => 0,
            vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
            vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
            vk::PhysicalDeviceType::CPU => 3,
            _ => 4,
        };
        candidates.push((rank, name, pd, qf as u32, props));
    }
    if let Some(want) = &options.device {
        let w = want.to_lowercase();
        let names: Vec<String> = candidates.iter().map(|c| c.1.clone()).collect();
        return candidates
            .into_iter()
            .find(|c| c.1.to_lowercase().contains(&w))
            .map(|c| (c.2, c.3, c.4))
            .ok_or_else(|| {
                Error::NoVulkan(format!(
                    "no Vulkan device matches --device {want:?}; available: {}",
                    names.join(", ")
                ))
            });
    }
    candidates.sort_by_key(|c| c.0);
    candidates
        .into_iter()
        .next()
        .map(|c| (c.2, c.3, c.4))
        .ok_or_else(|| no_driver("no Vulkan device has a graphics+compute queue"))
}
