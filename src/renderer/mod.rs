//! The persistent renderer: created once for a [`Context`], it renders frame after frame,
//! keeping everything that can be kept.
//!
//! What it owns, and when each is replaced:
//!
//! | what | kept until |
//! |---|---|
//! | SPIR-V and pipelines ([`PipelineCache`]) | never: keyed by (shader, defines), a new variant adds one |
//! | descriptor and pipeline layouts (one per pass) | never |
//! | G-buffer and HDR images ([`GBufferTargets`]) | a frame is wider or taller than them, or asks for other formats (knobs), or the host lets them go ([`Renderer::fit_targets`]) |
//! | culling images ([`CullTargets`], the many-lights part) | made by the first frame that culls; replaced when the G-buffer grows past them |
//! | scene buffers, staging included ([`SceneBuffers`]) | a stream outgrows its buffer |
//! | readback buffers | a frame has more pixels, or first asks for the G-buffer |
//! | command pool, command buffer, fence | never |
//!
//! Per frame in flight ([`Renderer::with_frames_in_flight`]; one with [`Renderer::new`]), a
//! slot of its own: the passes with their descriptor sets, the scene's staging and device
//! buffers, the light lists and their counters, and a timestamp pool. Frame `k` uses slot
//! `k % n`; the G-buffer and readback are shared, and with more than one slot every frame
//! begins with a barrier on all earlier commands of the queue.
//!
//! Per frame it converts the [`Frame`] to its GPU form and uploads only the streams whose bytes
//! changed; a frame with the same scene and moved lights or camera compiles nothing and
//! allocates nothing (`tests/renderer.rs` proves it, `bench --frames` measures it).
//!
//! Two ways to run a frame:
//! - [`Renderer::render_frame`]: record, submit, wait, read the image back (the CLI, `check`).
//! - [`Renderer::record`]: record into the host's command buffer, writing the host's image; the
//!   host submits and synchronizes (see [`HostImage`] for the exact contract).
//!
//! Teardown ([`Renderer::destroy`]): wait for the device; destroy the command pool and fence,
//! the timestamp pool, every pass's layouts, the cached pipelines, the culling images, the
//! G-buffer images, the scene buffers (and light lists) and the readback buffers, each freeing
//! its memory right after its object.
//!
//! What the frame loop does for culling (whether a frame culls, its lists, the overflow retry,
//! the report) is in `many_lights.rs`; the read-back decoding in `read.rs`.
//!
//! Threading: `Renderer` is `Send` (move it to a render thread) but every method takes
//! `&mut self`, so one thread drives it at a time, as Vulkan requires for its command pool.

use ash::vk;

mod many_lights;
mod oneshot;
mod read;
mod results;
mod stats;

pub use stats::RendererStats;

pub use oneshot::render;
pub use results::{count_saturated, FrameReport, GBuffer, RenderOptions, RenderOutput, Timings, TreeStats};
// The lab's ways to run one frame (`check`, the benchmarks).
#[cfg(feature = "lab")]
pub use oneshot::{render_frame, render_warm, FirstUse};
#[cfg(feature = "lab")]
pub use results::saturate_f32;

use crate::error::{Error, Result, VkContext};
use crate::frame::Frame;
use crate::passes::*;
use crate::plan::{AutoMemory, CullPlan, LightBatches, PassDecision, Plan, Varying};
use crate::scene::Scene;
use crate::vk::commands::FrameCommands;
use crate::vk::pipelines::PipelineCache;
use crate::vk::timestamps::Timestamps;
use crate::vk::{Access, Context, ImageRef, Resource, Tracker, Use};

/// The host's output image for [`Renderer::record`].
///
/// Requirements: `format` the `hdr` knob's format ([`Renderer::output_format`]:
/// `R32G32B32A32_SFLOAT` by default), created with
/// `STORAGE` and `COLOR_ATTACHMENT` usage (a scene with nothing lit per fragment has no
/// lighting pass: the raster pass writes its colours straight into the image), one mip level
/// and layer, at least `frame.width x frame.height`, and `view` a 2D colour view of it. The
/// renderer writes the top-left `frame.width x frame.height`.
///
/// Synchronization: the recorded commands begin with a barrier from `before` (the last access
/// the host made to the image before these commands, with its layout; [`Access::Nothing`]
/// discards the contents, which the frame overwrites anyway) to the first write (the lighting
/// pass's compute-shader write in `GENERAL`, or the raster pass's colour-attachment write),
/// and end with a barrier from that last write to `after` (for example
/// [`Access::FragmentShaderSampledRead`] to sample it, leaving it in
/// `SHADER_READ_ONLY_OPTIMAL`, or [`Access::TransferRead`] to copy from it, leaving it in
/// `TRANSFER_SRC_OPTIMAL`). The host must submit the command buffer to a queue of
/// `ctx.queue_family`, in the order the frames were recorded.
///
/// Frames in flight: a renderer made with [`Renderer::with_frames_in_flight`]`(ctx, n)`
/// keeps `n` sets of per-frame resources and uses them in turn, so before recording frame `k`
/// (or calling `render_frame`) the host must have seen frame `k - n` complete, typically by
/// waiting for the fence of its own ring slot `k % n`, as `tools::in_flight` and
/// `tests/host_integration.rs` do. With `n = 1` ([`Renderer::new`]) that is the previous
/// frame. An image the host keeps per frame needs nothing more; one image shared by frames in
/// flight is safe too, since each frame begins with a barrier on every earlier command of
/// the queue.
#[derive(Clone, Copy, Debug)]
pub struct HostImage {
    pub image: vk::Image,
    pub view: vk::ImageView,
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    pub before: Access,
    pub after: Access,
}

/// Where a frame's lighting pass writes.
#[derive(Clone, Copy)]
enum Output {
    /// The renderer's own HDR image, then read back.
    Own,
    Host(HostImage),
}

/// A renderer for one device. See the module documentation.
pub struct Renderer {
    device: vk::Device,
    /// The per-frame resources, one set per frame in flight; frame `n` uses `slots[n % len]`.
    slots: Vec<Slot>,
    cache: PipelineCache,
    targets: Option<GBufferTargets>,
    /// The culling images, made by the first frame that culls (the many-lights part).
    cull_targets: Option<CullTargets>,
    readback: ReadbackBuffers,
    /// What `culling = "auto"` learned from earlier frames.
    auto: AutoMemory,
    /// Which folded values changed between frames (no longer folded: `plan::Varying`).
    varying: Varying,
    commands: FrameCommands,
    /// The shaders the last frame compiled, with their defines (the plan's list).
    shaders: Vec<crate::plan::ShaderVariant>,
    /// The decisions `-v` last logged, so a sequence logs each change once.
    logged: Option<(Plan, Option<CullPlan>, LightBatches)>,
    /// Frames recorded, overflow retries included: frame `k` uses slot `k % n`.
    frames: u64,
    /// Frames rendered or recorded for the caller (`stats().frames`; no retries).
    rendered: u64,
    destroyed: bool,
}

/// What one frame in flight owns: everything the host writes or the GPU reads per frame
/// (staging and scene buffers, descriptor sets inside the passes, light lists and their
/// counters, timestamps). The G-buffer images, readback buffers and pipelines are shared.
struct Slot {
    /// The frame, in order: [`crate::plan::passes::PassId::ALL`]. Adding a pass: one line in
    /// [`Renderer::with_frames_in_flight`] and its id there (`tests/plan.rs` holds the two
    /// equal).
    passes: Vec<Box<dyn Pass + Send>>,
    scene: SceneBuffers,
    cull: CullBuffers,
    timestamps: Option<Timestamps>,
    /// Which passes this slot's last frame ran, and which make the image's time.
    decisions: Vec<PassDecision>,
}

/// Builds one pass.
type PassBuilder = fn(&Context) -> Result<Box<dyn Pass + Send>>;

/// The most frames [`Renderer::with_frames_in_flight`] takes.
pub const MAX_FRAMES_IN_FLIGHT: usize = 3;

impl Renderer {
    /// A renderer with one frame in flight (each frame completes before the next is
    /// recorded: what [`Renderer::render_frame`] does anyway).
    pub fn new(ctx: &Context) -> Result<Renderer> {
        Renderer::with_frames_in_flight(ctx, 1)
    }

    /// A renderer whose host may record up to `n` frames (1 to [`MAX_FRAMES_IN_FLIGHT`])
    /// before the first of them completes: see [`HostImage`] for the contract. Each frame in
    /// flight has its own staging, scene buffers, descriptor sets, light lists and
    /// timestamps; with more than one, each frame's commands begin with a barrier on
    /// everything before them on the queue (frames share the G-buffer).
    pub fn with_frames_in_flight(ctx: &Context, n: usize) -> Result<Renderer> {
        if !(1..=MAX_FRAMES_IN_FLIGHT).contains(&n) {
            return Err(Error::Invalid(format!(
                "{n} frames in flight: 1 to {MAX_FRAMES_IN_FLIGHT}"
            )));
        }
        // The frame's pass list, in the order the passes run.
        let builders: [PassBuilder; 7] = [
            |_| Ok(Box::new(UploadPass)),
            |ctx| Ok(Box::new(GBufferPass::new(ctx)?)),
            |ctx| Ok(Box::new(CullPass::new(ctx)?)),
            |ctx| Ok(Box::new(LightingPass::new(ctx)?)),
            |ctx| Ok(Box::new(CulledLightingPass::new(ctx)?)),
            |ctx| Ok(Box::new(F64LightingPass::new(ctx)?)),
            |_| Ok(Box::new(ReadbackPass)),
        ];
        let commands = FrameCommands::new(ctx, "frame commands")?;
        let mut r = Renderer {
            device: ctx.device.handle(),
            slots: Vec::new(),
            cache: PipelineCache::default(),
            targets: None,
            cull_targets: None,
            readback: ReadbackBuffers::default(),
            auto: Default::default(),
            varying: Varying::default(),
            commands,
            logged: None,
            shaders: Vec::new(),
            frames: 0,
            rendered: 0,
            destroyed: false,
        };
        let built = (|| {
            for _ in 0..n {
                let mut slot = Slot {
                    passes: Vec::new(),
                    scene: SceneBuffers::default(),
                    cull: CullBuffers::default(),
                    timestamps: None,
                    decisions: Vec::new(),
                };
                let made: Result<()> = (|| {
                    for b in builders {
                        slot.passes.push(b(ctx)?);
                    }
                    slot.timestamps = Timestamps::new(ctx, 32)?;
                    Ok(())
                })();
                // Pushed even when half-built, so `destroy` frees what exists.
                r.slots.push(slot);
                made?;
            }
            Ok(())
        })();
        match built {
            Ok(()) => Ok(r),
            Err(e) => {
                r.destroy(ctx);
                Err(e)
            }
        }
    }

    /// Validate `scene` and render it (submit, wait, read back).
    pub fn render(
        &mut self,
        ctx: &Context,
        scene: &Scene,
        options: &RenderOptions,
    ) -> Result<RenderOutput> {
        scene.validate("scene")?;
        self.render_frame(ctx, &Frame::new(scene), options)
    }

    /// Render a prepared frame: record every pass, submit, wait, and read the image back.
    pub fn render_frame(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        options: &RenderOptions,
    ) -> Result<RenderOutput> {
        self.guarded(ctx, |r| {
            // Record, submit, wait (again where light lists overflowed: many_lights.rs).
            let (batches, plan, culling, list_entries) = r.submit_and_wait(ctx, frame, options)?;
            r.rendered += 1;
            // Read the image (and the G-buffer where asked) back, decoded as the knobs say.
            let hdr = r.read_hdr(frame)?;
            let gbuffer = match options.read_gbuffer {
                true => Some(r.read_gbuffer(frame, &plan, &hdr)?),
                false => None,
            };
            let saturated_pixels = crate::renderer::count_saturated(&hdr);
            if saturated_pixels > 0 {
                log::warn!(
                    "{saturated_pixels} pixels overflowed f32 and were written as 3.4028235e38"
                );
            }
            let timings = r.timings(ctx, true)?;
            if let Some(t) = &timings {
                // The first frame's spans include the driver's first-use compiles.
                let first = if r.frames == 1 { " (first frame)" } else { "" };
                log::info!("frame {}{first}: {}", r.frames - 1, t.summary());
            }
            let mut report = FrameReport {
                saturated_pixels,
                batches,
                culling: None,
                bound: None,
                list_entries: 0,
                lists_overflowed: false,
                loop_limited_records: 0,
                loop_account_overruns: 0,
                tree: None,
            };
            if let Some(c) = culling {
                r.culled_report(frame, c, list_entries, &mut report)?;
            }
            Ok(RenderOutput {
                width: frame.width,
                height: frame.height,
                hdr,
                gbuffer,
                timings,
                report,
            })
        })
    }

    /// The format [`Renderer::record`] needs of the host's image for a frame with `knobs` (the
    /// `hdr` knob's; `R32G32B32A32_SFLOAT` by default).
    pub fn output_format(knobs: &crate::settings::Knobs) -> vk::Format {
        crate::gpu::formats::formats(knobs)[2]
    }

    /// Record a frame into the host's command buffer `cmd` (recording, outside a render
    /// pass), writing `target`. Submission and synchronization are the host's: see
    /// [`HostImage`]. Timings are available from [`Renderer::last_timings`] once it ran.
    pub fn record(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        cmd: vk::CommandBuffer,
        target: &HostImage,
    ) -> Result<()> {
        let want = Renderer::output_format(&frame.knobs);
        if target.format != want {
            return Err(Error::Invalid(format!(
                "host image format {:?}: the lighting pass writes {want:?} (knob hdr)",
                target.format
            )));
        }
        if target.extent.width < frame.width || target.extent.height < frame.height {
            return Err(Error::Invalid(format!(
                "host image is {}x{}, the frame {}x{}",
                target.extent.width, target.extent.height, frame.width, frame.height
            )));
        }
        self.guarded(ctx, |r| {
            let (_, _, culling) = r.record_frame(ctx, frame, cmd, Output::Host(*target), 1, None)?;
            r.rendered += 1;
            // `auto` learns from this frame once the host's fence passed (many_lights.rs).
            if culling.is_some() {
                let k = r.last_slot();
                let key = crate::plan::culling::AutoKey::of(frame);
                r.slots[k].cull.learn = Some((key, r.frames - 1));
            }
            Ok(())
        })
    }

    /// Run `f` after refusing a context of another device (everything a frame touches belongs
    /// to one). If `f` fails, staged data may never have reached the GPU, so the next frame
    /// uploads everything again.
    fn guarded<T>(&mut self, ctx: &Context, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        self.same_device(ctx)?;
        let out = f(self);
        if out.is_err() {
            for s in &mut self.slots {
                s.scene.invalidate();
            }
        }
        out
    }

    /// Prepare every pass for `frame` and record the frame into `cmd`: the passes, and the
    /// final barrier to the host's reads of the readback buffers (own image) or to the host's
    /// `after` access (host image).
    fn record_frame(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        cmd: vk::CommandBuffer,
        output: Output,
        repeats: u32,
        read_gbuffer: Option<bool>,
    ) -> Result<(LightBatches, Plan, Option<CullPlan>)> {
        let (batches, plan, culling) = self.prepare(ctx, frame, read_gbuffer, repeats)?;
        let in_flight = self.slots.len();
        let k = self.next_slot();
        let slot = &mut self.slots[k];
        // The frame's common variant (the G-buffer and lighting shaders'), from the plan's list.
        let defines = self
            .shaders
            .iter()
            .find(|v| v.shader == crate::plan::Shader::GBufferVert)
            .map(|v| &v.defines)
            .ok_or_else(|| Error::Internal("the plan has no G-buffer shader".into()))?;
        let Some(targets) = self.targets.as_ref() else {
            return Err(Error::Internal("no render targets".into()));
        };
        let (image, readback) = match output {
            Output::Own => (targets.hdr.r(), Some(&self.readback)),
            Output::Host(h) => (
                ImageRef {
                    image: h.image,
                    view: h.view,
                    format: h.format,
                },
                None,
            ),
        };
        let io = FrameIo {
            frame,
            extent: frame_extent(frame),
            plan,
            defines,
            scene: &slot.scene,
            gbuffer: targets,
            output: image,
            batches,
            culling: many_lights::cull_io(culling, &slot.cull, self.cull_targets.as_ref())?,
            readback,
            passes: &slot.decisions,
            shaders: &self.shaders,
        };
        for p in slot.passes.iter_mut() {
            p.prepare(ctx, &mut self.cache, &io)?;
        }
        if in_flight > 1 {
            // Frames in flight share the G-buffer: this frame's first writes wait for every
            // earlier command on the queue (the previous frame's reads among them).
            let all = vk::MemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
                .src_access_mask(vk::AccessFlags2::MEMORY_WRITE | vk::AccessFlags2::MEMORY_READ)
                .dst_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
                .dst_access_mask(vk::AccessFlags2::MEMORY_WRITE | vk::AccessFlags2::MEMORY_READ);
            let barriers = [all];
            // SAFETY: `cmd` is recording, outside a render pass (the host's contract).
            unsafe {
                ctx.device.cmd_pipeline_barrier2(
                    cmd,
                    &vk::DependencyInfo::default().memory_barriers(&barriers),
                )
            };
        }
        let mut tracker = Tracker::new();
        let last = match output {
            Output::Own => self.readback.host_reads(&io),
            Output::Host(h) => {
                tracker.assume(Resource::image(&image), h.before);
                vec![Use::image(&image, h.after)]
            }
        };
        // The frame: for each pass, the barriers its declared uses need, then its commands,
        // inside a named timestamp span. The lighting pass may repeat for benchmarks.
        let mut timestamps = slot.timestamps.as_mut();
        if let Some(ts) = timestamps.as_deref_mut() {
            ts.reset(ctx, cmd);
        }
        let runs = |pass: &(dyn Pass + Send)| crate::plan::passes::runs(io.passes, pass.id());
        for pass in slot.passes.iter().map(|p| p.as_ref()).filter(|p| runs(*p)) {
            let times = if pass.repeatable() { repeats } else { 1 };
            for _ in 0..times {
                let mut rec = Recorder {
                    ctx,
                    cmd,
                    tracker: &mut tracker,
                };
                rec.declare(&pass.uses(&io));
                let span = timestamps
                    .as_deref_mut()
                    .and_then(|t| t.begin(ctx, cmd, pass.name()));
                pass.record(&mut rec, &io)?;
                if let Some(ts) = timestamps.as_deref_mut() {
                    ts.end(ctx, cmd, span);
                }
            }
        }
        tracker.transition(ctx, cmd, &last);
        // Its counters are read once, after the frame completes (`CullBuffers::after_frame`).
        slot.cull.pending = culling.is_some();
        self.frames += 1;
        Ok((batches, plan, culling))
    }

    fn same_device(&self, ctx: &Context) -> Result<()> {
        if ctx.device.handle() == self.device {
            Ok(())
        } else {
            Err(Error::Invalid(
                "this renderer was created for another device".into(),
            ))
        }
    }

    /// The slot the next recorded frame uses.
    fn next_slot(&self) -> usize {
        self.frames as usize % self.slots.len()
    }

    fn last_slot(&self) -> usize {
        (self.frames.max(1) as usize - 1) % self.slots.len()
    }

    /// How many frames the host may have in flight ([`Renderer::with_frames_in_flight`]).
    pub fn frames_in_flight(&self) -> usize {
        self.slots.len()
    }

    /// Let go of G-buffer images larger than `extent` in either dimension (a host's window
    /// made smaller): the next frame makes them at its own size. Frames otherwise only grow
    /// the images, so that alternating sizes settle. Waits for the device when it lets go of
    /// anything (frames in flight may still use them).
    pub fn fit_targets(&mut self, ctx: &Context, extent: vk::Extent2D) -> Result<()> {
        self.same_device(ctx)?;
        let larger = self
            .targets
            .as_ref()
            .is_some_and(|t| t.capacity.width > extent.width || t.capacity.height > extent.height);
        if !larger {
            return Ok(());
        }
        if let Some(mut t) = self.targets.take() {
            // SAFETY: waiting for idle has no preconditions; afterwards the images are unused.
            unsafe { ctx.device.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
            log::debug!(
                "G-buffer {}x{} let go for {}x{}",
                t.capacity.width,
                t.capacity.height,
                extent.width,
                extent.height
            );
            t.destroy(ctx);
        }
        Ok(())
    }

    /// Everything shared by both modes: limits, targets, uploads, readback room, variant.
    fn prepare(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        read_gbuffer: Option<bool>,
        repeats: u32,
    ) -> Result<(LightBatches, Plan, Option<CullPlan>)> {
        // A value folded into the shaders that changes between frames is loaded instead.
        let plan = self.varying.apply(frame, Plan::for_frame(frame));
        let batches = plan.light_batches(ctx, frame);
        // Whether and how it culls (the many-lights part, many_lights.rs).
        let culling = self.plan_culling(ctx, frame, &plan, &batches)?;
        let in_flight = self.slots.len();
        let k = self.next_slot();
        crate::plan::limits::check(ctx, frame, &batches)?;
        let decisions = crate::plan::passes::decide(frame, &plan, culling.as_ref(), &batches);
        if self.logged != Some((plan, culling, batches)) {
            self.logged = Some((plan, culling, batches));
            stats::log_decisions(frame, &plan, culling.as_ref(), &batches, &decisions);
        }
        self.slots[k].decisions = decisions;
        let extent = frame_extent(frame);
        let formats = crate::gpu::formats::formats(&frame.knobs);
        let fits = |t: &GBufferTargets| {
            t.capacity.width >= extent.width
                && t.capacity.height >= extent.height
                && t.formats == formats
                && t.has_color == plan.color_attachment()
        };
        if !self.targets.as_ref().is_some_and(fits) {
            // Grow to cover both the old and the new size, so alternating sizes settle.
            let old = self.targets.as_ref().map_or(extent, |t| t.capacity);
            let capacity = vk::Extent2D {
                width: old.width.max(extent.width),
                height: old.height.max(extent.height),
            };
            if let Some(mut t) = self.targets.take() {
                if in_flight > 1 {
                    // Another frame in flight may still use them.
                    // SAFETY: waiting for idle has no preconditions.
                    unsafe { ctx.device.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
                }
                t.destroy(ctx);
            }
            log::debug!("G-buffer {}x{}", capacity.width, capacity.height);
            self.targets = Some(GBufferTargets::new(
                ctx,
                capacity,
                formats,
                plan.color_attachment(),
            )?);
        }
        if culling.is_some() {
            self.fit_cull_targets(ctx)?;
        }
        self.slots[k].scene.update(
            ctx,
            frame,
            &batches,
            culling.as_ref().is_some_and(|c| c.tree),
        )?;
        if let Some(g) = read_gbuffer {
            let pixels = extent.width as u64 * extent.height as u64;
            self.readback.reserve(ctx, pixels, g, culling.is_some())?;
        }
        // One span per pass, the repeated lighting pass counted `repeats` times.
        let slot = &mut self.slots[k];
        let spans = slot.passes.len() as u32 + repeats;
        if slot
            .timestamps
            .as_ref()
            .is_some_and(|t| t.span_capacity() < spans)
        {
            if let Some(mut t) = slot.timestamps.take() {
                t.destroy(ctx);
            }
            slot.timestamps = Timestamps::new(ctx, 2 * spans)?;
        }
        let device = crate::plan::DeviceLimits::of(ctx);
        self.shaders = crate::plan::variants(frame, &plan, &batches, culling.as_ref(), device);
        Ok((batches, plan, culling))
    }

    /// Wait for the device and destroy everything, in the order the module docs give.
    pub fn destroy(mut self, ctx: &Context) {
        self.destroy_all(ctx);
    }

    fn destroy_all(&mut self, ctx: &Context) {
        if self.destroyed {
            return;
        }
        if self.same_device(ctx).is_err() {
            // Destroying through another device would be undefined behaviour: leak instead.
            log::error!("Renderer::destroy called with another device's context; leaking it");
            return;
        }
        self.destroyed = true;
        // SAFETY: waiting for idle has no preconditions; afterwards nothing is in flight.
        let _ = unsafe { ctx.device.device_wait_idle() };
        self.commands.destroy(ctx);
        for slot in &mut self.slots {
            if let Some(mut t) = slot.timestamps.take() {
                t.destroy(ctx);
            }
            for p in slot.passes.iter_mut().rev() {
                p.destroy(ctx);
            }
        }
        self.cache.destroy(ctx);
        if let Some(mut t) = self.cull_targets.take() {
            t.destroy(ctx);
        }
        if let Some(mut t) = self.targets.take() {
            t.destroy(ctx);
        }
        for slot in &mut self.slots {
            slot.scene.destroy(ctx);
            slot.cull.destroy(ctx);
        }
        self.readback.destroy(ctx);
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        if !self.destroyed {
            log::error!("Renderer dropped without destroy(ctx): its Vulkan objects leaked");
        }
    }
}

fn frame_extent(frame: &Frame) -> vk::Extent2D {
    vk::Extent2D {
        width: frame.width,
        height: frame.height,
    }
}

#[cfg(test)]
mod tests {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}

    #[test]
    fn context_is_send_and_sync_and_renderer_is_send() {
        send::<crate::vk::Context>();
        sync::<crate::vk::Context>();
        send::<super::Renderer>();
    }
}
