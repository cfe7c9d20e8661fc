//! Frames in flight, measured: the scene's animation recorded through
//! [`Renderer::record`] into a host's command buffers, as a presenting host drives it, with a
//! ring of `n` command buffers and fences, so the host builds and records frame `k + 1` while
//! the GPU runs frame `k` (`bench frames` runs it with 1 and with 2).
//!
//! Steady frame time is the wall time of frames `1..N` (the first compiles) over `N - 1`,
//! from the first frame's completion to the last one's; GPU time is the median frame span
//! from the renderer's timestamps. With one frame in flight the frame takes GPU + host; with
//! two, the host's part hides behind the GPU's where the device runs apart from the host.
//!
//! Teardown: wait idle; the ring's command buffers (fences and pools), the output image, then
//! the renderer.

use std::time::Instant;

use ash::vk;
use serde::Serialize;

use crate::error::{Result, VkContext};
use crate::frame::Frame;
use crate::renderer::{HostImage, Renderer};
use crate::scene::Scene;
use crate::tools::sequence::quantile;
use crate::vk::commands::FrameCommands;
use crate::vk::{Access, Context, Image};

/// One run with `frames_in_flight` frames in flight.
#[derive(Clone, Debug, Serialize)]
pub struct InFlight {
    pub frames_in_flight: usize,
    pub frames: u32,
    pub steady_frame_ms: f64,
    pub steady_gpu_ms: f64,
    /// steady_frame_ms / steady_gpu_ms: 1 when the GPU never waits for the host.
    pub frame_over_gpu: f64,
}

/// Record frames `0..frames` of `scene` with `n` frames in flight (see the module docs).
pub fn run(ctx: &Context, scene: &Scene, frames: u32, n: usize) -> Result<InFlight> {
    scene.validate("scene")?;
    let frames = frames.max(2);
    let mut renderer = Renderer::with_frames_in_flight(ctx, n)?;
    let mut ring = Vec::new();
    let mut image = None;
    let out = measure(ctx, &mut renderer, &mut ring, &mut image, scene, frames, n);
    // SAFETY: waiting has no preconditions; afterwards nothing below is in use.
    let _ = unsafe { ctx.device.device_wait_idle() };
    for mut c in ring {
        c.destroy(ctx);
    }
    if let Some(mut i) = image {
        i.destroy(ctx);
    }
    renderer.destroy(ctx);
    out
}

fn measure(
    ctx: &Context,
    renderer: &mut Renderer,
    ring: &mut Vec<FrameCommands>,
    image: &mut Option<Image>,
    scene: &Scene,
    frames: u32,
    n: usize,
) -> Result<InFlight> {
    for k in 0..n {
        ring.push(FrameCommands::new(ctx, &format!("in-flight bench {k}"))?);
    }
    let mut frame = Frame::new(scene);
    let extent = vk::Extent2D {
        width: frame.width,
        height: frame.height,
    };
    let format = crate::gpu::formats::formats(&frame.knobs)[2];
    let usage = vk::ImageUsageFlags::STORAGE
        | vk::ImageUsageFlags::COLOR_ATTACHMENT
        | vk::ImageUsageFlags::TRANSFER_SRC;
    let out = image.insert(Image::new(
        ctx,
        "in-flight bench output",
        format,
        extent,
        usage,
    )?);
    let d = &ctx.device;
    let mut gpu = Vec::new();
    let mut start = Instant::now();
    for k in 0..frames {
        let i = k as usize % n;
        // Frame k - n, the ring slot's previous frame, has completed.
        ring[i].wait(ctx)?;
        if k == 1 {
            // The first frame compiled its shaders: time from its completion on.
            // SAFETY: waiting has no preconditions.
            unsafe { d.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
            start = Instant::now();
        }
        if k > 1 {
            if let Some(t) = renderer.last_timings(ctx)? {
                gpu.push(t.frame_ms);
            }
        }
        let cmd = ring[i].begin(ctx)?;
        frame.update(&scene.at_frame(k));
        let target = HostImage {
            image: out.handle,
            view: out.view,
            format,
            extent,
            before: if k == 0 {
                Access::Nothing
            } else {
                Access::TransferRead
            },
            after: Access::TransferRead,
        };
        renderer.record(ctx, &frame, cmd, &target)?;
        ring[i].submit(ctx, &[], &[])?;
    }
    // SAFETY: waiting has no preconditions.
    unsafe { d.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
    let wall_ms = start.elapsed().as_secs_f64() * 1e3;
    if let Some(t) = renderer.last_timings(ctx)? {
        gpu.push(t.frame_ms);
    }
    let steady_frame_ms = wall_ms / (frames - 1) as f64;
    let steady_gpu_ms = quantile(&gpu, 0.5);
    Ok(InFlight {
        frames_in_flight: n,
        frames,
        steady_frame_ms,
        steady_gpu_ms,
        frame_over_gpu: steady_frame_ms / steady_gpu_ms,
    })
}
