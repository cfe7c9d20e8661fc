//! A host renderer that owns submission: it lends its device, gives the renderer its own
//! command buffer and its own output image, and reads the image back itself.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ash::vk;
use common::{assert_clean, ctx, scene};
use deferred_phong::check::{compare, CheckSettings};
use deferred_phong::frame::Frame;
use deferred_phong::gpu::formats::HDR_FORMAT;
use deferred_phong::renderer::{HostImage, Renderer};
use deferred_phong::renderer::{RenderOptions, RenderOutput};
use deferred_phong::vk::commands::copy_image_to_buffer;
use deferred_phong::vk::{Access, Buffer, Context, Image};
use gpu_allocator::MemoryLocation;

const BODY: &str = r#"
[animation]
frames = 4
light_radius = 0.5

[[light]]
type = "point"
position = [-1, 2, 2]
attenuation = [0.05, 0, 1]

[[light]]
type = "directional"
direction = [0.3, -1, -0.4]
diffuse = 0.3

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.4, 0]
scale = 0.7

[[object]]
primitive = "plane"
material = "b"
shading = "flat"
scale = 3
"#;

/// What the host owns: its image, a readback buffer, a command pool and buffer, a fence.
struct Host {
    image: Image,
    readback: Buffer,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
}

impl Host {
    fn new(ctx: &Context, extent: vk::Extent2D) -> Host {
        let image = Image::new(
            ctx,
            "host output",
            HDR_FORMAT,
            extent,
            vk::ImageUsageFlags::STORAGE
                | vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::TRANSFER_SRC,
        )
        .unwrap();
        let readback = Buffer::new(
            ctx,
            "host readback",
            extent.width as u64 * extent.height as u64 * 16,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )
        .unwrap();
        // SAFETY: plain object creation on a live device.
        unsafe {
            let pool = ctx
                .device()
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default().queue_family_index(ctx.queue_family()),
                    None,
                )
                .unwrap();
            let cmd = ctx
                .device()
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(pool)
                        .command_buffer_count(1),
                )
                .unwrap()[0];
            let fence = ctx
                .device()
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .unwrap();
            Host {
                image,
                readback,
                pool,
                cmd,
                fence,
            }
        }
    }

    /// One host frame: the renderer records into the host's buffer, the host copies the image
    /// (left in TRANSFER_SRC_OPTIMAL by `after`) and waits.
    fn frame(
        &mut self,
        ctx: &Context,
        borrowed: &Context,
        r: &mut Renderer,
        frame: &Frame,
        before: Access,
    ) -> Vec<[f32; 4]> {
        self.submit(ctx, borrowed, r, frame, before);
        self.wait_read(ctx)
    }

    /// Record and submit a frame without waiting for it.
    fn submit(
        &mut self,
        ctx: &Context,
        borrowed: &Context,
        r: &mut Renderer,
        frame: &Frame,
        before: Access,
    ) {
        let extent = self.image.extent;
        let target = HostImage {
            image: self.image.handle,
            view: self.image.view,
            format: HDR_FORMAT,
            extent,
            before,
            after: Access::TransferRead,
        };
        let d = &ctx.device();
        // SAFETY: the previous submission was waited for, so the pool can be reset.
        unsafe {
            d.reset_command_pool(self.pool, vk::CommandPoolResetFlags::empty())
                .unwrap();
            d.begin_command_buffer(self.cmd, &vk::CommandBufferBeginInfo::default())
                .unwrap();
        }
        r.record(borrowed, frame, self.cmd, &target).unwrap();
        let to_host = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::COPY)
            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::HOST)
            .dst_access_mask(vk::AccessFlags2::HOST_READ)];
        // The image is in TRANSFER_SRC_OPTIMAL, as `after` promised; the buffer fits.
        copy_image_to_buffer(
            ctx,
            self.cmd,
            self.image.handle,
            extent,
            self.readback.handle,
        );
        // SAFETY: `cmd` is recording; the barrier and end name live objects.
        unsafe {
            d.cmd_pipeline_barrier2(
                self.cmd,
                &vk::DependencyInfo::default().memory_barriers(&to_host),
            );
            d.end_command_buffer(self.cmd).unwrap();
        }
        let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(self.cmd)];
        ctx.submit(
            &[vk::SubmitInfo2::default().command_buffer_infos(&cmds)],
            self.fence,
        )
        .unwrap();
    }

    /// Wait for the submitted frame and read its image.
    fn wait_read(&mut self, ctx: &Context) -> Vec<[f32; 4]> {
        let d = &ctx.device();
        // SAFETY: the fence was submitted by `submit`.
        unsafe {
            d.wait_for_fences(&[self.fence], true, u64::MAX).unwrap();
            d.reset_fences(&[self.fence]).unwrap();
        }
        bytemuck::pod_collect_to_vec(self.readback.mapped().unwrap())
    }

    fn destroy(mut self, ctx: &Context) {
        // SAFETY: everything submitted was waited for.
        unsafe {
            ctx.device().destroy_fence(self.fence, None);
            ctx.device().destroy_command_pool(self.pool, None);
        }
        self.readback.destroy(ctx);
        self.image.destroy(ctx);
    }
}

/// The same frame through the renderer's own submit-and-read-back mode, G-buffer included
/// (for `check`).
fn own_frame(ctx: &Context, r: &mut Renderer, frame: &Frame) -> RenderOutput {
    r.render_frame(
        ctx,
        frame,
        &RenderOptions {
            read_gbuffer: true,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn the_renderer_records_into_the_hosts_command_buffer_and_image() {
    let host_ctx = ctx();
    let borrowed = Context::from_external(&host_ctx.external()).unwrap();
    let s = scene("", BODY);
    let extent = vk::Extent2D {
        width: s.render.width,
        height: s.render.height,
    };
    let mut host = Host::new(&host_ctx, extent);
    let mut r = Renderer::new(&borrowed).unwrap();
    let mut before = Access::Nothing;
    let mut after_first = None;
    for k in 0..3 {
        let frame = Frame::new(&s.at_frame(k));
        let hosted = host.frame(&host_ctx, &borrowed, &mut r, &frame, before);
        // The image left in TRANSFER_SRC_OPTIMAL is where the next frame starts.
        before = Access::TransferRead;
        assert!(r.last_timings(&borrowed).unwrap().is_some());
        let counts = (r.stats().shader_compiles, borrowed.allocation_count());
        if let Some(first) = after_first {
            assert_eq!(counts, first, "frame {k} compiled or allocated");
        }
        after_first.get_or_insert(counts);
        // The same frame through the renderer's own submit-and-read-back mode, and its check.
        let own = own_frame(&borrowed, &mut r, &frame);
        assert_eq!(hosted, own.hdr, "frame {k}: host image differs");
        let report = compare(&frame, &own, &CheckSettings::for_frame(&frame));
        assert!(report.pass, "frame {k}: {}", report.to_json());
        if k == 0 {
            after_first = Some((r.stats().shader_compiles, borrowed.allocation_count()));
        }
    }
    // A wrong format is refused before anything is recorded.
    let bad = HostImage {
        image: host.image.handle,
        view: host.image.view,
        format: vk::Format::R8G8B8A8_UNORM,
        extent,
        before: Access::Nothing,
        after: Access::TransferRead,
    };
    let e = r
        .record(&borrowed, &Frame::new(&s), vk::CommandBuffer::null(), &bad)
        .unwrap_err();
    assert!(e.to_string().contains("format"), "{e}");
    r.destroy(&borrowed);
    assert!(borrowed.live_allocations().is_empty());
    drop(borrowed);
    host.destroy(&host_ctx);
    assert_clean(host_ctx);
}

/// A scene with nothing lit per fragment runs no lighting pass: the raster pass writes the
/// host's image directly (as a colour attachment), and that image equals the renderer's own
/// and passes `check`, frame after frame.
#[test]
fn a_vertex_lit_scene_is_rasterized_straight_into_the_hosts_image() {
    let host_ctx = ctx();
    let borrowed = Context::from_external(&host_ctx.external()).unwrap();
    let (_, mut s) = deferred_phong::tools::specialization::scenes()
        .into_iter()
        .find(|(n, _)| *n == "Gouraud only")
        .unwrap();
    s.render.width = 96;
    s.render.height = 54;
    let frame = Frame::new(&s);
    assert!(!deferred_phong::plan::Plan::for_frame(&frame).lighting_pass);
    let extent = vk::Extent2D {
        width: 96,
        height: 54,
    };
    let mut host = Host::new(&host_ctx, extent);
    let mut r = Renderer::new(&borrowed).unwrap();
    let mut before = Access::Nothing;
    for k in 0..2 {
        let hosted = host.frame(&host_ctx, &borrowed, &mut r, &frame, before);
        before = Access::TransferRead;
        let t = r.last_timings(&borrowed).unwrap().unwrap();
        assert!(t.lighting_ms.is_empty(), "frame {k} ran a lighting pass");
        let own = own_frame(&borrowed, &mut r, &frame);
        assert_eq!(hosted, own.hdr, "frame {k}: host image differs");
        let bg = frame.background.as_vec3().to_array();
        let background = own.hdr.iter().filter(|p| p[..3] == bg).count();
        assert!(background > 0 && background < own.hdr.len());
        let report = compare(&frame, &own, &CheckSettings::for_frame(&frame));
        assert!(report.pass, "frame {k}: {}", report.to_json());
    }
    r.destroy(&borrowed);
    assert!(borrowed.live_allocations().is_empty());
    drop(borrowed);
    host.destroy(&host_ctx);
    assert_clean(host_ctx);
}

/// Two frames in flight: the host records frame k + 1 into its second command buffer and
/// image before frame k completes (it waits only for frame k - 1's fence, its slot's
/// previous user); every image equals the one-in-flight renderer's, and validation is silent.
#[test]
fn two_frames_in_flight_render_what_one_does() {
    let host_ctx = ctx();
    let borrowed = Context::from_external(&host_ctx.external()).unwrap();
    let s = scene("", BODY);
    let extent = vk::Extent2D {
        width: s.render.width,
        height: s.render.height,
    };
    let mut hosts = [Host::new(&host_ctx, extent), Host::new(&host_ctx, extent)];
    let mut two = Renderer::with_frames_in_flight(&borrowed, 2).unwrap();
    assert_eq!(two.frames_in_flight(), 2);
    let mut one = Renderer::new(&borrowed).unwrap();
    let frames: Vec<Frame> = (0..6).map(|k| Frame::new(&s.at_frame(k % 4))).collect();
    let expected: Vec<Vec<[f32; 4]>> = frames
        .iter()
        .map(|f| {
            one.render_frame(&borrowed, f, &RenderOptions::default())
                .unwrap()
                .hdr
        })
        .collect();
    let mut pending: [Option<usize>; 2] = [None, None];
    for (k, frame) in frames.iter().enumerate() {
        let h = k % 2;
        if let Some(done) = pending[h].take() {
            let got = hosts[h].wait_read(&host_ctx);
            assert_eq!(
                got, expected[done],
                "frame {done} differs with two in flight"
            );
        }
        let before = if k < 2 {
            Access::Nothing
        } else {
            Access::TransferRead
        };
        hosts[h].submit(&host_ctx, &borrowed, &mut two, frame, before);
        pending[h] = Some(k);
    }
    for h in 0..2 {
        let done = pending[h].take().unwrap();
        assert_eq!(
            hosts[h].wait_read(&host_ctx),
            expected[done],
            "frame {done}"
        );
    }
    assert!(two.last_timings(&borrowed).unwrap().is_some());
    assert!(Renderer::with_frames_in_flight(&borrowed, 0).is_err());
    two.destroy(&borrowed);
    one.destroy(&borrowed);
    assert!(borrowed.live_allocations().is_empty());
    drop(borrowed);
    for h in hosts {
        h.destroy(&host_ctx);
    }
    assert_clean(host_ctx);
}

/// `culling = "auto"` learns on the `record` path too: a budget so tight it keeps every light
/// makes a culled frame cost more than brute force; once the host's fence has passed, the
/// renderer's next recorded frames light by brute force (no culling span), as
/// `render_frame`'s do (tests/culling.rs).
#[test]
fn auto_learns_from_a_hosts_recorded_frames() {
    let host_ctx = ctx();
    let borrowed = Context::from_external(&host_ctx.external()).unwrap();
    let mut s = common::floor_sphere_torus(
        r#"
[[light_cloud]]
count = 300
seed = 5
bounds_min = [-4, 0.2, -4]
bounds_max = [4, 1.5, 4]
ambient = [0, 0]
"#,
    );
    s.render.light_budget = deferred_phong::settings::LightBudget::Error(1e-9);
    let frame = Frame::new(&s);
    let extent = vk::Extent2D {
        width: s.render.width,
        height: s.render.height,
    };
    let mut host = Host::new(&host_ctx, extent);
    let mut r = Renderer::new(&borrowed).unwrap();
    let culled = |r: &Renderer| {
        let t = r.last_timings(&borrowed).unwrap().expect("timings");
        t.passes.iter().any(|p| p.name == "culling")
    };
    let mut before = Access::Nothing;
    let mut images = Vec::new();
    for k in 0..3 {
        images.push(host.frame(&host_ctx, &borrowed, &mut r, &frame, before));
        before = Access::TransferRead;
        assert_eq!(
            culled(&r),
            k == 0,
            "frame {k}: culled only before auto learned"
        );
    }
    assert!(images[1] == images[2]);
    r.destroy(&borrowed);
    host.destroy(&host_ctx);
    drop(borrowed);
    assert_clean(host_ctx);
}
