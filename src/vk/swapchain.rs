//! The window's swapchain: its images, the semaphores their presents wait on, and the
//! out-of-date handling every resize and minimize goes through.
//!
//! The images are 8-bit sRGB (`B8G8R8A8_SRGB` or `R8G8B8A8_SRGB`): a blit from the linear HDR
//! image encodes sRGB as it writes, which is what `render`'s PNG holds. They are created with
//! `TRANSFER_DST` usage (the blit and the viewer's copies) and, where the surface offers it,
//! `TRANSFER_SRC` (screenshots).
//!
//! Teardown ([`Swapchain::destroy`]): the device must be idle; the semaphores, then the
//! swapchain (which owns its images). A replacement is made with the old one as
//! `oldSwapchain`, then the old one is destroyed.

use ash::vk;

use super::surface::Surface;
use super::Context;
use crate::error::{Error, Result, VkContext};

/// The formats a swapchain may have, in order of preference.
const FORMATS: [vk::Format; 2] = [vk::Format::B8G8R8A8_SRGB, vk::Format::R8G8B8A8_SRGB];

/// What [`Swapchain::acquire`] got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Acquired {
    /// The image to render into; `suboptimal`: the surface changed (recreate after this frame).
    Image { index: u32, suboptimal: bool },
    /// The surface changed size or format: recreate before rendering.
    OutOfDate,
}

pub struct Swapchain {
    loader: ash::khr::swapchain::Device,
    pub handle: vk::SwapchainKHR,
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    pub images: Vec<vk::Image>,
    /// Whether the images can be copied from (screenshots).
    pub readable: bool,
    /// One per image, signalled by the submission that renders it, waited for by its present
    /// (per image, not per frame: a present holds its semaphore until the image is reacquired).
    pub rendered: Vec<vk::Semaphore>,
}

impl Swapchain {
    /// A swapchain of `surface` at `wanted` (used where the surface leaves the size to the
    /// swapchain, as Wayland does), replacing `old` if given. `vsync`: FIFO; otherwise
    /// MAILBOX or IMMEDIATE where offered. Returns `None` while the surface has no area (a
    /// minimized window).
    pub fn new(
        ctx: &Context,
        surface: &Surface,
        wanted: vk::Extent2D,
        vsync: bool,
        old: Option<&Swapchain>,
    ) -> Result<Option<Swapchain>> {
        let (s, pd) = (&surface.loader, ctx.physical);
        // SAFETY: the surface and physical device belong to the context's instance.
        let (caps, formats, modes) = unsafe {
            (
                s.get_physical_device_surface_capabilities(pd, surface.handle)
                    .vk("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?,
                s.get_physical_device_surface_formats(pd, surface.handle)
                    .vk("vkGetPhysicalDeviceSurfaceFormatsKHR")?,
                s.get_physical_device_surface_present_modes(pd, surface.handle)
                    .vk("vkGetPhysicalDeviceSurfacePresentModesKHR")?,
            )
        };
        let extent = match caps.current_extent.width {
            u32::MAX => vk::Extent2D {
                width: wanted
                    .width
                    .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: wanted
                    .height
                    .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            },
            _ => caps.current_extent,
        };
        if extent.width == 0 || extent.height == 0 {
            return Ok(None);
        }
        let blit_dst = |f: vk::Format| {
            // SAFETY: the physical device belongs to the context's instance.
            let p = unsafe { ctx.instance.get_physical_device_format_properties(pd, f) };
            p.optimal_tiling_features
                .contains(vk::FormatFeatureFlags::BLIT_DST)
        };
        let Some(format) = FORMATS.into_iter().find(|&f| {
            blit_dst(f)
                && formats
                    .iter()
                    .any(|sf| sf.format == f && sf.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR)
        }) else {
            let offered: Vec<String> = formats.iter().map(|f| format!("{:?}", f.format)).collect();
            return Err(Error::NoVulkan(format!(
                "the window's surface offers no 8-bit sRGB format a blit can write (offered: {})",
                offered.join(", ")
            )));
        };
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(Error::NoVulkan(
                "the window's surface images cannot be written by transfers (no TRANSFER_DST)"
                    .into(),
            ));
        }
        let readable = caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_SRC);
        let mut usage = vk::ImageUsageFlags::TRANSFER_DST;
        if readable {
            usage |= vk::ImageUsageFlags::TRANSFER_SRC;
        }
        let mode = [vk::PresentModeKHR::MAILBOX, vk::PresentModeKHR::IMMEDIATE]
            .into_iter()
            .find(|m| !vsync && modes.contains(m))
            .unwrap_or(vk::PresentModeKHR::FIFO);
        // One more than the least, so acquiring rarely waits for the presentation engine.
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let alpha = [
            vk::CompositeAlphaFlagsKHR::OPAQUE,
            vk::CompositeAlphaFlagsKHR::INHERIT,
            vk::CompositeAlphaFlagsKHR::PRE_MULTIPLIED,
            vk::CompositeAlphaFlagsKHR::POST_MULTIPLIED,
        ]
        .into_iter()
        .find(|&a| caps.supported_composite_alpha.contains(a))
        .unwrap_or(vk::CompositeAlphaFlagsKHR::OPAQUE);
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(surface.handle)
            .min_image_count(count)
            .image_format(format)
            .image_color_space(vk::ColorSpaceKHR::SRGB_NONLINEAR)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(usage)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(alpha)
            .present_mode(mode)
            .clipped(true)
            .old_swapchain(old.map_or(vk::SwapchainKHR::null(), |o| o.handle));
        let loader = ash::khr::swapchain::Device::new(&ctx.instance, &ctx.device);
        // SAFETY: a valid create info; the old swapchain (if any) is retired by this call and
        // destroyed by the caller once idle.
        let handle = unsafe { loader.create_swapchain(&info, None) }.vk("vkCreateSwapchainKHR")?;
        ctx.name(handle, "swapchain");
        let mut me = Swapchain {
            loader,
            handle,
            format,
            extent,
            images: Vec::new(),
            readable,
            rendered: Vec::new(),
        };
        // SAFETY: the swapchain was just created on this device.
        match unsafe { me.loader.get_swapchain_images(handle) } {
            Ok(images) => me.images = images,
            Err(e) => {
                me.destroy(ctx);
                return Err(e).vk("vkGetSwapchainImagesKHR");
            }
        }
        for (i, &image) in me.images.iter().enumerate() {
            ctx.name(image, &format!("swapchain image {i}"));
        }
        for i in 0..me.images.len() {
            // SAFETY: a default create info on this device.
            match unsafe {
                ctx.device
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
            } {
                Ok(sem) => {
                    ctx.name(sem, &format!("swapchain image {i} rendered"));
                    me.rendered.push(sem);
                }
                Err(e) => {
                    me.destroy(ctx);
                    return Err(e).vk("vkCreateSemaphore");
                }
            }
        }
        log::info!(
            "swapchain {}x{}, {} images {format:?}, {mode:?}",
            extent.width,
            extent.height,
            me.images.len()
        );
        Ok(Some(me))
    }

    /// The next image, signalling `ready` when the presentation engine is done with it.
    pub fn acquire(&self, ready: vk::Semaphore) -> Result<Acquired> {
        // SAFETY: the swapchain is live; `ready` is unsignalled with no pending wait (the
        // caller waited for the frame that last used it).
        match unsafe {
            self.loader
                .acquire_next_image(self.handle, u64::MAX, ready, vk::Fence::null())
        } {
            Ok((index, suboptimal)) => Ok(Acquired::Image { index, suboptimal }),
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(Acquired::OutOfDate),
            Err(e) => Err(e).vk("vkAcquireNextImageKHR"),
        }
    }

    /// Present image `index` once its `rendered` semaphore is signalled. Returns whether the
    /// swapchain must be recreated (out of date or suboptimal).
    pub fn present(&self, ctx: &Context, index: u32) -> Result<bool> {
        let waits = [self.rendered[index as usize]];
        let swapchains = [self.handle];
        let indices = [index];
        let info = vk::PresentInfoKHR::default()
            .wait_semaphores(&waits)
            .swapchains(&swapchains)
            .image_indices(&indices);
        match ctx.present(&self.loader, &info) {
            Ok(suboptimal) => Ok(suboptimal),
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(true),
            Err(e) => Err(e).vk("vkQueuePresentKHR"),
        }
    }

    /// Destroy the semaphores and the swapchain. Nothing may be in flight on them.
    pub fn destroy(&mut self, ctx: &Context) {
        // SAFETY: the device is idle for these objects (the caller's contract); each is
        // destroyed once (the vectors are drained, the handle nulled).
        unsafe {
            for s in self.rendered.drain(..) {
                ctx.device.destroy_semaphore(s, None);
            }
            if self.handle != vk::SwapchainKHR::null() {
                self.loader.destroy_swapchain(self.handle, None);
                self.handle = vk::SwapchainKHR::null();
            }
        }
        self.images.clear();
    }
}
