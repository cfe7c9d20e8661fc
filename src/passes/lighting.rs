//! Deferred lighting pass, brute force: one compute dispatch per light batch
//! (glsl/lighting.comp). Its variants are passes of their own beside it: after culling, one
//! dispatch per group of batches over the tiles' lists (lighting_culled.rs, the many-lights
//! part), and in f64 (lighting_f64.rs); the plan runs one of the three.
//!
//! On a CPU driver lights reach the inner loop through a uniform buffer, LIGHTS_PER_BATCH at a
//! time at a dynamic offset: on lavapipe that is 2.4-8x faster than a storage buffer
//! (docs/PLATFORM.md); on a GPU the plan has the shader read one storage buffer instead
//! (`LIGHTS_STORAGE`, `plan::batches`), a dispatch per `STORAGE_BATCH_LIGHTS`. The first
//! dispatch writes the output image, later ones add to it; the dependency between them is
//! declared like any other access (read-write of the output after a write).

use ash::vk;

use super::{FrameIo, Pass, Recorder};
use crate::error::Result;
use crate::gpu::layout::LightingPush;
use crate::plan::passes::PassId;
use crate::plan::Shader;
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Context, Use};
use bytemuck::Zeroable;

/// The brute-force pass's set, as glsl/lighting.comp declares it: the culled variant's table
/// begins with the same nine; the tenth is the whole light buffer, which the storage path
/// reads instead of binding 6.
pub const BINDINGS: [Binding; 10] = [
    Binding::image(0, "g_position"),           // G-buffer position
    Binding::image(1, "g_normal"),             // G-buffer normal
    Binding::image(2, "g_ids"),                // G-buffer ids
    Binding::image(3, "g_color"),              // G-buffer vertex-lit colour
    Binding::image(4, "out_hdr"),              // HDR output (accumulated)
    Binding::storage(5, "Materials"),          // materials
    Binding::uniform_dynamic(6, "LightBatch"), // one batch of lights
    Binding::uniform(7, "FrameBlock"),         // frame: background, size
    Binding::storage(30, "GObjects"),          // objects: material, shading
    Binding::storage(8, "Lights"),             // every light (the storage path)
];

/// The lighting pass: descriptor layout and this frame's pipeline variant.
pub struct LightingPass {
    layout: PassLayout,
    pipeline: vk::Pipeline,
}

impl LightingPass {
    pub fn new(ctx: &Context) -> Result<LightingPass> {
        let push = std::mem::size_of::<LightingPush>() as u32;
        let compute = vk::ShaderStageFlags::COMPUTE;
        let layout = PassLayout::new(ctx, "lighting", &BINDINGS, compute, (compute, push))?;
        Ok(LightingPass {
            layout,
            pipeline: vk::Pipeline::null(),
        })
    }
}

/// What the first nine of [`BINDINGS`] point at this frame, in table order: the G-buffer, the
/// output, the materials, one batch of the light buffer, the frame block and the objects.
pub(super) fn descriptors(io: &FrameIo<'_>) -> Vec<(&'static str, Descriptor)> {
    let g = io.gbuffer;
    let img = |v: vk::ImageView| Descriptor::StorageImage(v);
    let batch_bytes = io.batches.per_batch as u64 * io.batches.record.bytes();
    let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
    vec![
        ("g_position", img(g.position.view)),
        ("g_normal", img(g.normal.view)),
        ("g_ids", img(g.ids.view)),
        ("g_color", img(g.color.view)),
        ("out_hdr", img(io.output.view)),
        ("Materials", whole(io.scene.materials.handle())),
        (
            "LightBatch",
            Descriptor::Buffer(io.scene.lights.handle(), batch_bytes),
        ),
        ("FrameBlock", whole(io.scene.frame_ubo.handle())),
        ("GObjects", whole(io.scene.objects.handle())),
    ]
}

/// How the shaders of [`BINDINGS`] use them: the G-buffer and scene read, the output read and
/// written (later batches add to it).
pub(super) fn uses(io: &FrameIo<'_>) -> Vec<Use> {
    let s = io.scene;
    let mut u = super::uses_of(&io.gbuffer.colors(), Access::ComputeShaderRead);
    if !io.gbuffer.has_color {
        // The 1x1 stand-in bound at 3 (never read: nothing is vertex-lit) must still be in
        // the layout its descriptor names.
        u.push(Use::image(&io.gbuffer.color.r(), Access::ComputeShaderRead));
    }
    u.extend([
        Use::image(&io.output, Access::ComputeShaderReadWrite),
        Use::buffer(s.materials.handle(), Access::ComputeShaderRead),
        Use::buffer(s.lights.handle(), Access::ComputeShaderRead),
        Use::buffer(s.frame_ubo.handle(), Access::ComputeShaderRead),
        Use::buffer(s.objects.handle(), Access::ComputeShaderRead),
    ]);
    u
}

/// Bind `pipeline` and `layout`'s set at the dynamic `offsets` (one per dynamic binding, in
/// binding order) and push `push`.
pub(super) fn bind(
    rec: &Recorder<'_>,
    layout: &PassLayout,
    pipeline: vk::Pipeline,
    offsets: &[u32],
    push: &LightingPush,
) {
    let (d, cmd) = (&rec.ctx.device, rec.cmd);
    // SAFETY: `cmd` is recording; the caller prepared `pipeline` for this frame with
    // `layout`, keeps every offset plus its range inside the buffer it is bound to, and gives
    // one offset per dynamic binding; the push constants match the layout.
    unsafe {
        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
        d.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            layout.pipeline_layout,
            0,
            &[layout.set],
            offsets,
        );
        d.cmd_push_constants(
            cmd,
            layout.pipeline_layout,
            vk::ShaderStageFlags::COMPUTE,
            0,
            bytemuck::bytes_of(push),
        );
    }
}

/// Dispatch `k`'s push constants, `per` lights each: its lights `[k per, + count)`; the first
/// dispatch writes the output, the others add to it.
pub(super) fn batch_push(io: &FrameIo<'_>, k: u32, per: u32) -> LightingPush {
    let b = io.batches;
    let first = k * per;
    LightingPush {
        count: per.min(b.lights.saturating_sub(first)),
        first: (k == 0) as u32,
        window_base: first,
        ..Zeroable::zeroed()
    }
}

/// One workgroup per tile of the frame.
pub(super) fn tile_groups(io: &FrameIo<'_>) -> (u32, u32) {
    let tile = io.frame.knobs.tile;
    (
        io.extent.width.div_ceil(tile),
        io.extent.height.div_ceil(tile),
    )
}

impl Pass for LightingPass {
    fn id(&self) -> PassId {
        PassId::Lighting
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        cache: &mut PipelineCache,
        io: &FrameIo<'_>,
    ) -> Result<()> {
        if !crate::plan::passes::runs(io.passes, self.id()) {
            // Another variant lights the frame, or nothing is lit per fragment: no pipeline,
            // and the set is not bound this frame.
            return Ok(());
        }
        let v = io.variant(|s| s == Shader::Lighting)?;
        self.pipeline = cache.compute(ctx, v.file, &v.defines, self.layout.pipeline_layout)?;
        let mut d = descriptors(io);
        let all = io.scene.lights.handle();
        d.push(("Lights", Descriptor::Buffer(all, vk::WHOLE_SIZE)));
        self.layout.write(ctx, &d)
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        uses(io)
    }

    /// One dispatch per batch, each over every pixel: on the uniform path its window at the
    /// batch's offset, on the storage path its first light in the push constants.
    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let b = io.batches;
        let groups = tile_groups(io);
        let (per, dispatches) = b.brute_dispatches();
        for k in 0..dispatches {
            if k > 0 {
                // The previous batch's sums must land before this one reads them back.
                rec.declare(&[Use::image(&io.output, Access::ComputeShaderReadWrite)]);
            }
            // Whole batches: the offset + the batch range lies inside the light buffer (the
            // storage path reads binding 8 and leaves the window at the first batch).
            let offset = match b.storage {
                true => 0,
                false => (k as u64 * b.stride) as u32,
            };
            bind(rec, &self.layout, self.pipeline, &[offset], &batch_push(io, k, per));
            // SAFETY: `cmd` is recording with the pipeline and set bound just above.
            unsafe { rec.ctx.device.cmd_dispatch(rec.cmd, groups.0, groups.1, 1) };
        }
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        self.layout.destroy(ctx);
    }

    /// Not where nothing is lit per fragment: the raster pass wrote the output (the plan).
    fn repeatable(&self) -> bool {
        true
    }
}
