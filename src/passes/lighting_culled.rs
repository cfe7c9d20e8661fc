//! The lighting pass over the tiles' light lists (glsl/lighting_culled.comp; the many-lights
//! part, docs/many-lights.md), where the frame culls: one dispatch per group of LIGHT_WINDOWS
//! batches, the first over every tile, the others indirect over the tiles culling listed for
//! the group. With the per-pixel cut, the walk's dispatches instead: the first over every
//! tile, each later one indirect, with the arguments the walks still going wrote. Its set is
//! the brute-force pass's nine bindings (lighting.rs), windows 1-11 of the lights, the
//! culling pass's outputs and, in f64, the f64 scene (lighting_f64.rs).

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{CullBuffers, CullIo, FrameIo, Pass, Recorder};
use crate::error::{Error, Result};
use crate::gpu::layout::{LightingPush, LIGHT_WINDOWS, PIXEL_WALK_DISPATCHES};
use crate::plan::passes::PassId;
use crate::plan::{CullPlan, Shader};
use crate::settings::Precision;
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Buffer, Context, Use};

/// The culled pass's set, in the order its descriptors are written: the brute-force nine
/// (binding 6, `LightBatch`, is window 0), windows 1-11 (every window is written, so every
/// dynamic offset is valid), the culling pass's outputs, the f64 scene, the evaluated sum.
pub const BINDINGS: [Binding; 36] = [
    Binding::image(0, "g_position"),
    Binding::image(1, "g_normal"),
    Binding::image(2, "g_ids"),
    Binding::image(3, "g_color"),
    Binding::image(4, "out_hdr"),
    Binding::storage(5, "Materials"),
    Binding::uniform_dynamic(6, "LightBatch"),
    Binding::uniform(7, "FrameBlock"),
    Binding::storage(30, "GObjects"),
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
    Binding::storage(24, "Work"),        // per light group, the tiles it lights
    Binding::storage(9, "Tiles"),        // tile records
    Binding::storage(10, "Lists"),       // light lists
    Binding::image(11, "cluster_image"), // cluster (slice) per pixel
    Binding::image(12, "bound_image"),   // bound and lights evaluated
    Binding::storage(31, "Far"),         // far-field expansions
    Binding::storage(25, "Objects64"),
    Binding::storage(26, "Vertices64"),
    Binding::storage(27, "Indices"),
    Binding::storage(28, "Lights64"),
    Binding::storage(29, "Materials64"),
    Binding::storage(32, "Evaluated"), // lights the lit pixels evaluated (auto's memory)
    Binding::storage(33, "Tree"),      // the light hierarchy (the per-pixel cut)
    Binding::storage(34, "AllLights"), // every light, for the per-pixel cut's walk
    Binding::storage(35, "PixelWalks"), // each pixel's walk between dispatches
    Binding::storage(36, "WalkArgs"),   // the walk's dispatches
];
const _: () = assert!(LIGHT_WINDOWS == 12, "BINDINGS lists windows 1-11");

/// The culled lighting pass: its layout, this frame's pipeline, and what the f64 bindings
/// point at in an f32 or f16 frame.
pub struct CulledLightingPass {
    layout: PassLayout,
    pipeline: vk::Pipeline,
    /// Every binding is written every frame, never left pointing at a buffer that has since
    /// been destroyed ([`PassLayout::write`] says why): outside f64 the f64 scene's bindings
    /// point here.
    stand_in: Buffer,
}

impl CulledLightingPass {
    pub fn new(ctx: &Context) -> Result<CulledLightingPass> {
        let push = std::mem::size_of::<LightingPush>() as u32;
        let compute = vk::ShaderStageFlags::COMPUTE;
        let mut layout =
            PassLayout::new(ctx, "lighting culled", &BINDINGS, compute, (compute, push))?;
        let stand_in = Buffer::new(
            ctx,
            "lighting culled f64 stand-in",
            16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
        );
        match stand_in {
            Ok(stand_in) => Ok(CulledLightingPass {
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

/// The culling pass's outputs this frame, or the error a frame that culls without them is.
fn culled<'a>(io: &FrameIo<'a>) -> Result<CullIo<'a>> {
    io.culling.ok_or_else(|| {
        Error::Internal("the culled lighting runs in a frame that does not cull".into())
    })
}

/// One dispatch of the culled lighting: the dynamic offsets of its windows, its push
/// constants, and where its workgroups come from.
struct Dispatch {
    offsets: Vec<u32>,
    push: LightingPush,
    /// `None`: one workgroup per level-2 tile; `Some((buffer, offset))`: the indirect
    /// arguments the culling pass wrote for this group.
    indirect: Option<(vk::Buffer, u64)>,
}

/// One dispatch per group of LIGHT_WINDOWS batches: the first over every tile, the others
/// indirect, over the tiles culling listed for the group. Windows past the last batch are
/// bound to the last one (a valid range) and never read: no list entry reaches them. Each
/// dispatch after the first adds to the output the one before it wrote. With the per-pixel
/// cut, PIXEL_WALK_DISPATCHES of the walk (`walk_pass` k), each after the first indirect
/// from the walk's own arguments (written by the walks the one before did not finish).
fn dispatches(io: &FrameIo<'_>, plan: &CullPlan, cull: &CullBuffers) -> Result<Vec<Dispatch>> {
    let b = io.batches;
    let offset = |batch: u32| (batch.min(b.count - 1) as u64 * b.stride) as u32;
    let Some(work) = &cull.work else {
        return Err(Error::Internal(
            "the culled lighting runs without the culling pass's work lists".into(),
        ));
    };
    // What every dispatch shares: the tiles, the budget, the hierarchy's roots.
    let push = LightingPush {
        count: 0,
        first: 1,
        window_base: 0,
        tiles_x: plan.level2.0,
        tiles_base: plan.level1.0 * plan.level1.1,
        parent_ratio: plan.tile_px.0 / plan.tile_px.1,
        parent_tiles_x: plan.level1.0,
        tiles_total: plan.tiles(),
        limit: plan.limit,
        roots_first: io.scene.culling.tree_roots.0,
        roots_count: io.scene.culling.tree_roots.1,
        walk_pass: 0,
    };
    if plan.pixel_cut {
        let Some(args) = &cull.walk_args else {
            return Err(Error::Internal("the per-pixel cut runs without its dispatches".into()));
        };
        return Ok((0..PIXEL_WALK_DISPATCHES)
            .map(|k| Dispatch {
                offsets: vec![offset(0); LIGHT_WINDOWS as usize],
                push: LightingPush {
                    walk_pass: k,
                    ..push
                },
                indirect: (k > 0).then_some((args.handle, 16 * k as u64)),
            })
            .collect());
    }
    let per_group = LIGHT_WINDOWS * b.per_batch;
    // The sum `auto` learns from where nothing is read back: a host's frame (no read-back)
    // that asked for `auto` (render_frame learns from the bound image; the sum's atomics are
    // paid only where it is read).
    let sum = io.readback.is_none() && io.frame.culling == crate::settings::Culling::Auto;
    Ok((0..b.groups())
        .map(|k| Dispatch {
            offsets: (0..LIGHT_WINDOWS)
                .map(|w| offset(k * LIGHT_WINDOWS + w))
                .collect(),
            push: LightingPush {
                count: sum as u32,
                first: (k == 0) as u32,
                window_base: k * per_group,
                ..push
            },
            indirect: (k > 0).then_some((work.handle, 16 * k as u64)),
        })
        .collect())
}

impl Pass for CulledLightingPass {
    fn id(&self) -> PassId {
        PassId::LightingCulled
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
        let v = io.variant(|s| s == Shader::LightingCulled)?;
        self.pipeline = cache.compute(ctx, v.file, &v.defines, self.layout.pipeline_layout)?;
        let CullIo {
            buffers: b,
            targets: t,
            ..
        } = culled(io)?;
        let (Some(tiles), Some(lists), Some(work), Some(far), Some(evaluated)) =
            (&b.tiles, &b.lists, &b.work, &b.far, &b.evaluated)
        else {
            return Err(Error::Internal("culling buffers missing".into()));
        };
        let (Some(walks), Some(walk_args)) = (&b.walks, &b.walk_args) else {
            return Err(Error::Internal("culling buffers missing".into()));
        };
        let img = Descriptor::StorageImage;
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        let mut d = super::lighting::descriptors(io);
        let batch_bytes = io.batches.per_batch as u64 * io.batches.record.bytes();
        let window = Descriptor::Buffer(io.scene.lights.handle(), batch_bytes);
        d.extend(BINDINGS[9..20].iter().map(|w| (w.name, window)));
        d.extend([
            ("Work", whole(work.handle)),
            ("Tiles", whole(tiles.handle)),
            ("Lists", whole(lists.handle)),
            ("cluster_image", img(t.cluster.view)),
            ("bound_image", img(t.bound.view)),
            ("Far", whole(far.handle)),
        ]);
        let f64_mode = io.frame.knobs.precision == Precision::F64;
        d.extend(
            super::lighting_f64::scene64(io.scene).map(|(name, b)| match f64_mode {
                true => (name, whole(b)),
                false => (name, whole(self.stand_in.handle)),
            }),
        );
        d.push(("Evaluated", whole(evaluated.handle)));
        d.push(("Tree", whole(io.scene.culling.light_tree.handle())));
        d.push(("AllLights", whole(io.scene.lights.handle())));
        d.push(("PixelWalks", whole(walks.handle)));
        d.push(("WalkArgs", whole(walk_args.handle)));
        self.layout.write(ctx, &d)
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        let mut u = super::lighting::uses(io);
        let Some(CullIo {
            buffers: b,
            targets: t,
            ..
        }) = io.culling
        else {
            return u;
        };
        for buf in [&b.tiles, &b.lists, &b.far].into_iter().flatten() {
            u.push(Use::buffer(buf.handle, Access::ComputeShaderRead));
        }
        if let Some(w) = &b.work {
            u.push(Use::buffer(w.handle, Access::IndirectAndComputeRead));
        }
        // Zeroed by `record` before the first dispatch adds to them.
        for e in [&b.evaluated, &b.walk_args].into_iter().flatten() {
            u.push(Use::buffer(e.handle, Access::TransferWrite));
        }
        if let Some(w) = &b.walks {
            u.push(Use::buffer(w.handle, Access::ComputeShaderReadWrite));
        }
        let read = Access::ComputeShaderRead;
        u.push(Use::buffer(io.scene.culling.light_tree.handle(), read));
        u.push(Use::image(&t.cluster.r(), Access::ComputeShaderRead));
        u.push(Use::image(&t.bound.r(), Access::ComputeShaderWrite));
        if io.frame.knobs.precision == Precision::F64 {
            let read = Access::ComputeShaderRead;
            u.extend(super::lighting_f64::scene64(io.scene).map(|(_, b)| Use::buffer(b, read)));
        }
        u
    }

    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let CullIo {
            plan,
            buffers: cull,
            ..
        } = culled(io)?;
        let (Some(evaluated), Some(walk_args), Some(walks)) =
            (&cull.evaluated, &cull.walk_args, &cull.walks)
        else {
            return Err(Error::Internal("the culled lighting runs without its sums".into()));
        };
        for b in [evaluated, walk_args] {
            // SAFETY: the buffer has TRANSFER_DST, declared TransferWrite; WHOLE_SIZE fills it.
            unsafe { rec.ctx.device.cmd_fill_buffer(rec.cmd, b.handle, 0, vk::WHOLE_SIZE, 0) };
        }
        let rw = Access::ComputeShaderReadWrite;
        rec.declare(&[Use::buffer(evaluated.handle, rw)]);
        rec.declare(&[Use::buffer(walk_args.handle, Access::IndirectAndComputeReadWrite)]);
        for (k, d) in dispatches(io, &plan, cull)?.iter().enumerate() {
            if k > 0 {
                // The previous dispatch's sums must land before this one adds to them (and its
                // walks and arguments before this one goes on from them).
                rec.declare(&[Use::image(&io.output, Access::ComputeShaderReadWrite)]);
                if plan.pixel_cut {
                    rec.declare(&[
                        Use::buffer(walks.handle, rw),
                        Use::buffer(walk_args.handle, Access::IndirectAndComputeReadWrite),
                    ]);
                }
            }
            super::lighting::bind(rec, &self.layout, self.pipeline, &d.offsets, &d.push);
            let (device, cmd) = (&rec.ctx.device, rec.cmd);
            match d.indirect {
                // SAFETY: `cmd` is recording with the pipeline and set bound just above.
                None => unsafe { device.cmd_dispatch(cmd, plan.level2.0, plan.level2.1, 1) },
                // SAFETY: as above; `args` has INDIRECT_BUFFER usage and holds a
                // VkDispatchIndirectCommand at `at` (written by the culling pass, declared as
                // read by this pass).
                Some((args, at)) => unsafe { device.cmd_dispatch_indirect(cmd, args, at) },
            }
        }
        // The host reads the sums after the fence.
        rec.declare(&[
            Use::buffer(evaluated.handle, Access::HostRead),
            Use::buffer(walk_args.handle, Access::HostRead),
        ]);
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        self.layout.destroy(ctx);
        self.stand_in.destroy(ctx);
    }

    fn repeatable(&self) -> bool {
        true
    }
}
