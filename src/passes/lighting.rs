//! Deferred lighting pass, brute force: one compute dispatch per light batch
//! (glsl/lighting.comp). Its other variants sit beside it: after culling, one dispatch per
//! group of batches over the tiles' lists (lighting_culled.rs, the many-lights part), and in
//! f64 (lighting_f64.rs).
//!
//! Lights reach the inner loop through a uniform buffer, LIGHTS_PER_BATCH at a time at a
//! dynamic offset: on lavapipe that is ~8x faster than a storage buffer (docs/PLATFORM.md).
//! The first batch writes the output image, later ones add to it; the dependency between
//! batches is declared like any other access (read-write of the output after a write).

use ash::vk;

use super::{FrameIo, Pass, Recorder};
use crate::plan::Shader;
use crate::error::Result;
use crate::gpu::layout::{LightingPush, LIGHT_WINDOWS};
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Buffer, Context, Use};
use bytemuck::Zeroable;
use gpu_allocator::MemoryLocation;

/// The lighting pass's set, as its three shaders declare it: the brute-force pass
/// (lighting.comp) uses the first nine; the culled one (lighting_culled.comp) also windows
/// 1-11 of the lights (binding 6 is window 0; every window is written, so every dynamic
/// offset is valid) and the culling pass's outputs; the f64 one (lighting_f64.comp, and the
/// culled one in f64) the scene in f64 (surface64.glsl).
pub const BINDINGS: [Binding; 31] = [
    Binding::image(0, "g_position"),         // G-buffer position
    Binding::image(1, "g_normal"),           // G-buffer normal
    Binding::image(2, "g_ids"),              // G-buffer ids
    Binding::image(3, "g_color"),            // G-buffer vertex-lit colour
    Binding::image(4, "out_hdr"),            // HDR output (accumulated)
    Binding::storage(5, "Materials"),        // materials
    Binding::uniform_dynamic(6, "LightBatch"), // one batch of lights (culled: window 0)
    Binding::uniform(7, "FrameBlock"),       // frame: background, size
    Binding::storage(30, "GObjects"),        // objects: material, shading
    // Culled: windows 1-11.
    Binding::uniform_dynamic(13, "LightWindow1"),
    Binding::uniform_dynamic(14, "LightWindow2"),
    Binding::uniform_dynamic(15, "LightWindow3"),
    Binding::uniform_dynamic(16, "LightWindow4"),
    Binding::uniform_dynamic(17, "LightWindow5"),
    Binding::uniform_dynamic(18, "LightWindow6"),
    Binding::uniform_dynamic(19, "LightWindow7"),
    Binding::uniform_dynamic(20, "LightWindow8"),
    Binding::uniform_dynamic(21, "LightWindow9"),
    Binding::uniform_dynamic(22, "LightWindow10"),
    Binding::uniform_dynamic(23, "LightWindow11"),
    // Culled: the culling pass's outputs.
    Binding::storage(24, "Work"),            // per light group, the tiles it lights
    Binding::storage(9, "Tiles"),            // tile records
    Binding::storage(10, "Lists"),           // light lists
    Binding::image(11, "cluster_image"),     // cluster (slice) per pixel
    Binding::image(12, "bound_image"),       // bound and lights evaluated
    Binding::storage(31, "Far"),             // far-field expansions
    // f64: the scene in f64, and the index buffer.
    Binding::storage(25, "Objects64"),
    Binding::storage(26, "Vertices64"),
    Binding::storage(27, "Indices"),
    Binding::storage(28, "Lights64"),
    Binding::storage(29, "Materials64"),
];
const _: () = assert!(LIGHT_WINDOWS == 12, "BINDINGS lists windows 1-11");

/// The lighting pass: descriptor layout and this frame's pipeline variant.
pub struct LightingPass {
    layout: PassLayout,
    pipeline: vk::Pipeline,
    /// What the bindings this frame's variant does not use point at (the culled variant's
    /// buffers in a brute-force frame, the f64 scene in an f32 one): every binding is
    /// written every frame, never left pointing at a buffer that has since been destroyed
    /// ([`PassLayout::write`] says why).
    stand_in: Buffer,
}

impl LightingPass {
    pub fn new(ctx: &Context) -> Result<LightingPass> {
        let push = std::mem::size_of::<LightingPush>() as u32;
        let compute = vk::ShaderStageFlags::COMPUTE;
        let mut layout = PassLayout::new(ctx, "lighting", &BINDINGS, compute, (compute, push))?;
        let stand_in = Buffer::new(
            ctx,
            "lighting unused-binding stand-in",
            16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
        );
        match stand_in {
            Ok(stand_in) => Ok(LightingPass {
                layout,
                pipeline: vk::Pipeline::null(),
                stand_in,
            }),
            Err(e) => {
                layout.destroy(ctx);
                Err(e)
            }
        }
    }
}

impl LightingPass {
    /// Bind the set at the light buffer's dynamic `offsets` (binding 6, then windows 1-11) and
    /// push `push`.
    fn bind(&self, rec: &Recorder<'_>, offsets: &[u32], push: &LightingPush) {
        let (d, cmd) = (&rec.ctx.device, rec.cmd);
        let layout = self.layout.pipeline_layout;
        // SAFETY: `cmd` is recording with this pass's pipeline bound; the caller keeps every
        // offset plus the batch range inside the light buffer (one offset per dynamic binding);
        // the push constants match the layout.
        unsafe {
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                layout,
                0,
                &[self.layout.set],
                offsets,
            );
            d.cmd_push_constants(
                cmd,
                layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytemuck::bytes_of(push),
            );
        }
    }

    /// Bind as [`Self::bind`] and dispatch `groups`.
    fn dispatch(
        &self,
        rec: &Recorder<'_>,
        offsets: &[u32],
        push: &LightingPush,
        groups: (u32, u32),
    ) {
        self.bind(rec, offsets, push);
        // SAFETY: `cmd` is recording with the pipeline and set bound just above.
        unsafe { rec.ctx.device.cmd_dispatch(rec.cmd, groups.0, groups.1, 1) };
    }

    /// Bind as [`Self::bind`] and dispatch with the arguments at `offset` in `args`.
    fn dispatch_indirect(
        &self,
        rec: &Recorder<'_>,
        offsets: &[u32],
        push: &LightingPush,
        args: vk::Buffer,
        offset: u64,
    ) {
        self.bind(rec, offsets, push);
        // SAFETY: `args` has INDIRECT_BUFFER usage and holds a VkDispatchIndirectCommand at
        // `offset` (written by the culling pass, declared as read by this pass).
        unsafe { rec.ctx.device.cmd_dispatch_indirect(rec.cmd, args, offset) };
    }
}

impl Pass for LightingPass {
    fn id(&self) -> crate::plan::passes::PassId {
        crate::plan::passes::PassId::Lighting
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        cache: &mut PipelineCache,
        io: &FrameIo<'_>,
    ) -> Result<()> {
        if !crate::plan::passes::runs(io.passes, self.id()) {
            // Nothing lit per fragment: no pipeline, and the set is not bound this frame.
            return Ok(());
        }
        let v = io.variant(Shader::is_lighting)?;
        self.pipeline = cache.compute(ctx, v.file, &v.defines, self.layout.pipeline_layout)?;
        let g = io.gbuffer;
        let img = |v: vk::ImageView| Descriptor::StorageImage(v);
        let batch_bytes = io.batches.per_batch as u64 * io.batches.record.bytes();
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        let mut descriptors = vec![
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
        ];
        // The culled and f64 variants' bindings, stand-ins where this frame's variant does not
        // use them (lighting_culled.rs, lighting_f64.rs).
        descriptors.extend(super::lighting_culled::descriptors(io, &self.stand_in, batch_bytes)?);
        descriptors.extend(super::lighting_f64::descriptors(io, &self.stand_in));
        self.layout.write(ctx, &descriptors)
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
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
        u.extend(super::lighting_culled::uses(io));
        u.extend(super::lighting_f64::uses(io));
        u
    }

    /// One dispatch per batch, each over every pixel; culled: one per run of list entries.
    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let b = io.batches;
        let tile = io.frame.knobs.tile;
        let groups = (
            io.extent.width.div_ceil(tile),
            io.extent.height.div_ceil(tile),
        );
        // SAFETY: `cmd` is recording; the pipeline was prepared for this frame.
        unsafe {
            rec.ctx
                .device
                .cmd_bind_pipeline(rec.cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline)
        };
        let offset = |batch: u32| (batch.min(b.count - 1) as u64 * b.stride) as u32;
        if let Some((plan, cull)) = io.culling {
            for (k, d) in super::lighting_culled::dispatches(io, &plan, cull)?.iter().enumerate() {
                if k > 0 {
                    // The previous dispatch's sums must land before this one adds to them.
                    rec.declare(&[Use::image(&io.output, Access::ComputeShaderReadWrite)]);
                }
                match d.indirect {
                    None => self.dispatch(rec, &d.offsets, &d.push, plan.level2),
                    Some((args, at)) => self.dispatch_indirect(rec, &d.offsets, &d.push, args, at),
                }
            }
            return Ok(());
        }
        let mut offsets = vec![0; LIGHT_WINDOWS as usize];
        for k in 0..b.count {
            if k > 0 {
                // The previous batch's sums must land before this one reads them back.
                rec.declare(&[Use::image(&io.output, Access::ComputeShaderReadWrite)]);
            }
            let first = k * b.per_batch;
            let count = b.per_batch.min(b.lights.saturating_sub(first));
            let push = LightingPush {
                count,
                first: (k == 0) as u32,
                window_base: first,
                ..Zeroable::zeroed()
            };
            // Whole batches: `offset` + the batch range lies inside the light buffer.
            offsets[0] = offset(k);
            self.dispatch(rec, &offsets, &push, groups);
        }
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        self.layout.destroy(ctx);
        self.stand_in.destroy(ctx);
    }

    /// Not where nothing is lit per fragment: the raster pass wrote the output (the plan).
    fn repeatable(&self) -> bool {
        true
    }
}
