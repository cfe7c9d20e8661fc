//! A host's own device ([`ExternalDevice`]): the renderer borrows it instead of opening one
//! ([`Context::from_external`]), declares which optional features the host enabled, and
//! shares the host's queue lock. Teardown then frees only this crate's memory.

use std::mem::ManuallyDrop;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};

use ash::vk;

use super::context::{new_allocator, Context};
use crate::error::{Error, Result};

/// A device a host renderer already has, for [`Context::from_external`].
///
/// The device must be Vulkan 1.3 with `dynamicRendering`, `synchronization2` and
/// `geometryShader` enabled, and `queue` (from `queue_family`) must support graphics and
/// compute. The caller keeps ownership and must keep everything alive while the context lives.
/// [`ExternalDevice::new`] declares no optional feature; set `shader_float64` /
/// `shader_float16` where the host enabled them, so `precision = "f64"` / `"f16"` can run.
#[derive(Clone)]
#[non_exhaustive]
pub struct ExternalDevice {
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pub queue_family: u32,
    /// The host enabled `shaderFloat64` (Vulkan 1.0 features) on `device`.
    pub shader_float64: bool,
    /// The host enabled `shaderFloat16` (Vulkan 1.2 features) on `device`.
    pub shader_float16: bool,
    /// The lock every submission to `queue` holds: the host takes it around its own
    /// `vkQueueSubmit`/`vkQueuePresentKHR` when it submits from more than one thread.
    pub queue_lock: Arc<Mutex<()>>,
}

impl ExternalDevice {
    /// A host's device with no optional feature declared and a new queue lock.
    pub fn new(
        entry: ash::Entry,
        instance: ash::Instance,
        physical: vk::PhysicalDevice,
        device: ash::Device,
        queue: vk::Queue,
        queue_family: u32,
    ) -> ExternalDevice {
        ExternalDevice {
            entry,
            instance,
            physical,
            device,
            queue,
            queue_family,
            shader_float64: false,
            shader_float16: false,
            queue_lock: Arc::new(Mutex::new(())),
        }
    }
}

impl Context {
    /// Render on a host renderer's device instead of opening one. No debug messenger or object
    /// names are installed; teardown frees this crate's memory and leaves the device alone.
    pub fn from_external(ext: &ExternalDevice) -> Result<Context> {
        // SAFETY: the host guarantees its instance and physical device are live.
        let properties = unsafe { ext.instance.get_physical_device_properties(ext.physical) };
        let device_name = properties
            .device_name_as_c_str()
            .map_or_else(|_| "?".into(), |n| n.to_string_lossy().into_owned());
        // SAFETY: the host guarantees its instance and physical device are live.
        let families = unsafe {
            ext.instance
                .get_physical_device_queue_family_properties(ext.physical)
        };
        let family = families
            .get(ext.queue_family as usize)
            .ok_or_else(|| Error::Invalid(format!("no queue family {}", ext.queue_family)))?;
        let want = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
        if !family.queue_flags.contains(want) {
            return Err(Error::Invalid(format!(
                "queue family {} lacks graphics or compute",
                ext.queue_family
            )));
        }
        let timestamps = properties.limits.timestamp_compute_and_graphics == vk::TRUE
            && family.timestamp_valid_bits > 0;
        let allocator = new_allocator(&ext.instance, &ext.device, ext.physical)?;
        Ok(Context {
            entry: ext.entry.clone(),
            instance: ext.instance.clone(),
            physical: ext.physical,
            device: ext.device.clone(),
            queue: ext.queue,
            queue_family: ext.queue_family,
            properties,
            device_name,
            timestamps,
            float64: ext.shader_float64,
            float16: ext.shader_float16,
            // The host's swapchain is the host's: this crate never presents on its device.
            swapchain: false,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            queue_lock: ext.queue_lock.clone(),
            allocations: AtomicU64::new(0),
            live_bytes: AtomicU64::new(0),
            debug_instance: None,
            debug_device: None,
            messenger: vk::DebugUtilsMessengerEXT::null(),
            messages: Arc::new(Mutex::new(Vec::new())),
            reported: 0,
            torn_down: false,
            owns_device: false,
        })
    }

    /// The handles of this context's device, e.g. to share it with other code.
    pub fn external(&self) -> ExternalDevice {
        ExternalDevice {
            entry: self.entry.clone(),
            instance: self.instance.clone(),
            physical: self.physical,
            device: self.device.clone(),
            queue: self.queue,
            queue_family: self.queue_family,
            shader_float64: self.float64,
            shader_float16: self.float16,
            queue_lock: self.queue_lock.clone(),
        }
    }
}
