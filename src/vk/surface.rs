//! A window's Vulkan surface, made from the raw display and window handles a windowing crate
//! (winit) hands out: X11 through Xlib or XCB, and Wayland.
//!
//! Order: the instance needs the surface extensions ([`instance_extensions`], passed in
//! [`super::ContextOptions::instance_extensions`]) before the surface exists; the surface is
//! made after the device (it only needs the instance), checked against the device's queue,
//! and destroyed after the swapchain and before the instance.

use std::ffi::CStr;

use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};

use super::Context;
use crate::error::{Error, Result, VkContext};

/// The instance extensions a surface on `display` needs.
pub fn instance_extensions(display: RawDisplayHandle) -> Result<Vec<&'static CStr>> {
    let platform = match display {
        RawDisplayHandle::Xlib(_) => ash::khr::xlib_surface::NAME,
        RawDisplayHandle::Xcb(_) => ash::khr::xcb_surface::NAME,
        RawDisplayHandle::Wayland(_) => ash::khr::wayland_surface::NAME,
        other => {
            return Err(Error::NoVulkan(format!(
                "windows on {other:?} are not supported (X11 and Wayland are)"
            )))
        }
    };
    Ok(vec![ash::khr::surface::NAME, platform])
}

/// A `VkSurfaceKHR` with the instance functions that query it.
pub struct Surface {
    pub loader: ash::khr::surface::Instance,
    pub handle: vk::SurfaceKHR,
}

impl Surface {
    /// Make the surface of `window` on `display` and check that the context's queue can
    /// present to it.
    ///
    /// # Safety
    /// The handles must be valid and the window must outlive the surface (destroy the
    /// surface, [`Surface::destroy`], before the window goes).
    pub unsafe fn new(
        ctx: &Context,
        display: RawDisplayHandle,
        window: RawWindowHandle,
    ) -> Result<Surface> {
        let (entry, instance) = (&ctx.entry, &ctx.instance);
        // SAFETY: the handles are valid (the caller's contract) and the instance was created
        // with the platform's surface extension (`instance_extensions`).
        let handle = unsafe {
            match (display, window) {
                (RawDisplayHandle::Xlib(d), RawWindowHandle::Xlib(w)) => {
                    let dpy = d.display.map_or(std::ptr::null_mut(), |p| p.as_ptr());
                    let info = vk::XlibSurfaceCreateInfoKHR::default()
                        .dpy(dpy.cast())
                        .window(w.window);
                    ash::khr::xlib_surface::Instance::new(entry, instance)
                        .create_xlib_surface(&info, None)
                        .vk("vkCreateXlibSurfaceKHR")?
                }
                (RawDisplayHandle::Xcb(d), RawWindowHandle::Xcb(w)) => {
                    let conn = d.connection.map_or(std::ptr::null_mut(), |p| p.as_ptr());
                    let info = vk::XcbSurfaceCreateInfoKHR::default()
                        .connection(conn)
                        .window(w.window.get());
                    ash::khr::xcb_surface::Instance::new(entry, instance)
                        .create_xcb_surface(&info, None)
                        .vk("vkCreateXcbSurfaceKHR")?
                }
                (RawDisplayHandle::Wayland(d), RawWindowHandle::Wayland(w)) => {
                    let info = vk::WaylandSurfaceCreateInfoKHR::default()
                        .display(d.display.as_ptr())
                        .surface(w.surface.as_ptr());
                    ash::khr::wayland_surface::Instance::new(entry, instance)
                        .create_wayland_surface(&info, None)
                        .vk("vkCreateWaylandSurfaceKHR")?
                }
                (d, w) => {
                    return Err(Error::NoVulkan(format!(
                        "a window {w:?} on display {d:?}: only X11 and Wayland windows are \
                         supported"
                    )))
                }
            }
        };
        let surface = Surface {
            loader: ash::khr::surface::Instance::new(entry, instance),
            handle,
        };
        // SAFETY: physical device, queue family and surface all belong to this instance.
        let supported = unsafe {
            surface.loader.get_physical_device_surface_support(
                ctx.physical,
                ctx.queue_family,
                handle,
            )
        };
        match supported {
            Ok(true) => Ok(surface),
            Ok(false) => {
                surface.destroy();
                Err(Error::NoVulkan(format!(
                    "device {} cannot present to this window from its graphics queue",
                    ctx.device_name
                )))
            }
            Err(e) => {
                surface.destroy();
                Err(Error::Vulkan {
                    call: "vkGetPhysicalDeviceSurfaceSupportKHR",
                    result: e,
                })
            }
        }
    }

    /// Destroy the surface (its swapchain must be gone).
    pub fn destroy(self) {
        // SAFETY: the surface is no longer used by any swapchain (the caller's order).
        unsafe { self.loader.destroy_surface(self.handle, None) };
    }
}
