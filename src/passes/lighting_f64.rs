//! The lighting pass in f64 (glsl/lighting_f64.comp), for `precision = "f64"` without
//! culling: each surface rebuilt in f64 from its triangle and lit from the f64 scene at
//! bindings 25-29 (surface64.glsl), one dispatch per batch of lights as the brute-force pass
//! does (lighting.rs). The culled variant in f64 binds the same five streams
//! (`scene64`).

use ash::vk;

use super::{FrameIo, Pass, Recorder, SceneBuffers};
use crate::error::Result;
use crate::gpu::layout::LightingPush;
use crate::plan::passes::PassId;
use crate::plan::Shader;
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Context, Use};

/// The f64 pass's set, as glsl/lighting_f64.comp declares it: the G-buffer's ids (which
/// triangle, material and shading: the f32 position and normal are not read, and glslang
/// leaves their declarations out), the output, the frame and objects, then the scene in f64.
pub const BINDINGS: [Binding; 9] = [
    Binding::image(2, "g_ids"),
    Binding::image(4, "out_hdr"),
    Binding::uniform(7, "FrameBlock"),
    Binding::storage(30, "GObjects"),
    Binding::storage(25, "Objects64"),
    Binding::storage(26, "Vertices64"),
    Binding::storage(27, "Indices"),
    Binding::storage(28, "Lights64"),
    Binding::storage(29, "Materials64"),
];

/// The f64 scene streams bound at 25-29, in binding order, with their blocks' names.
pub(super) fn scene64(s: &SceneBuffers) -> [(&'static str, vk::Buffer); 5] {
    [
        ("Objects64", s.f64.objects64.handle()),
        ("Vertices64", s.f64.vertices64.handle()),
        ("Indices", s.indices.handle()),
        ("Lights64", s.f64.lights64.handle()),
        ("Materials64", s.f64.materials64.handle()),
    ]
}

/// The f64 lighting pass: descriptor layout and this frame's pipeline.
pub struct F64LightingPass {
    layout: PassLayout,
    pipeline: vk::Pipeline,
}

impl F64LightingPass {
    pub fn new(ctx: &Context) -> Result<F64LightingPass> {
        let push = std::mem::size_of::<LightingPush>() as u32;
        let compute = vk::ShaderStageFlags::COMPUTE;
        let layout = PassLayout::new(ctx, "lighting f64", &BINDINGS, compute, (compute, push))?;
        Ok(F64LightingPass {
            layout,
            pipeline: vk::Pipeline::null(),
        })
    }
}

impl Pass for F64LightingPass {
    fn id(&self) -> PassId {
        PassId::LightingF64
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        cache: &mut PipelineCache,
        io: &FrameIo<'_>,
    ) -> Result<()> {
        if !crate::plan::passes::runs(io.passes, self.id()) {
            return Ok(());
        }
        let v = io.variant(|s| s == Shader::LightingF64)?;
        self.pipeline = cache.compute(ctx, v.file, &v.defines, self.layout.pipeline_layout)?;
        let (g, img) = (io.gbuffer, Descriptor::StorageImage);
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        let mut d = vec![
            ("g_ids", img(g.ids.view)),
            ("out_hdr", img(io.output.view)),
            ("FrameBlock", whole(io.scene.frame_ubo.handle())),
            ("GObjects", whole(io.scene.objects.handle())),
        ];
        d.extend(scene64(io.scene).map(|(name, b)| (name, whole(b))));
        self.layout.write(ctx, &d)
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        let (g, s, read) = (io.gbuffer, io.scene, Access::ComputeShaderRead);
        let mut u = vec![Use::image(&g.ids.r(), read)];
        u.extend([
            Use::image(&io.output, Access::ComputeShaderReadWrite),
            Use::buffer(s.frame_ubo.handle(), read),
            Use::buffer(s.objects.handle(), read),
        ]);
        u.extend(scene64(s).map(|(_, b)| Use::buffer(b, read)));
        u
    }

    /// One dispatch per batch of lights (push constants only: the f64 lights are read from
    /// a storage buffer, no window is bound).
    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let groups = super::lighting::tile_groups(io);
        for k in 0..io.batches.count {
            if k > 0 {
                // The previous batch's sums must land before this one reads them back.
                rec.declare(&[Use::image(&io.output, Access::ComputeShaderReadWrite)]);
            }
            let push = super::lighting::batch_push(io, k, io.batches.per_batch);
            super::lighting::bind(rec, &self.layout, self.pipeline, &[], &push);
            // SAFETY: `cmd` is recording with the pipeline and set bound just above.
            unsafe { rec.ctx.device.cmd_dispatch(rec.cmd, groups.0, groups.1, 1) };
        }
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        self.layout.destroy(ctx);
    }

    fn repeatable(&self) -> bool {
        true
    }
}
