//! The lighting pass's culled variant (glsl/lighting_culled.comp; the many-lights part,
//! docs/many-lights.md): its bindings after the brute-force pass's nine (windows 1-11 of the
//! lights, the culling pass's outputs), their uses, and its dispatches, one per group of
//! LIGHT_WINDOWS batches over the tiles' light lists.

use ash::vk;

use super::{CullBuffers, FrameIo};
use crate::error::{Error, Result};
use crate::gpu::layout::{LightingPush, LIGHT_WINDOWS};
use crate::plan::CullPlan;
use crate::vk::descriptors::Descriptor;
use crate::vk::{Access, Buffer, Use};

/// The blocks of windows 1-11 (binding 6 is window 0, the brute-force pass's batch).
const WINDOWS: [&str; 11] = [
    "LightWindow1",
    "LightWindow2",
    "LightWindow3",
    "LightWindow4",
    "LightWindow5",
    "LightWindow6",
    "LightWindow7",
    "LightWindow8",
    "LightWindow9",
    "LightWindow10",
    "LightWindow11",
];
const _: () = assert!(WINDOWS.len() == LIGHT_WINDOWS as usize - 1);

/// Windows 1-11, then bindings 24, 9-12 and 31 (the table's order): this frame's culling
/// buffers, or, in a frame that does not cull, stand-ins (the 1x1 cluster and bound images of
/// its targets, a 16-byte buffer), never what an earlier frame left.
pub(super) fn descriptors(
    io: &FrameIo<'_>,
    stand_in: &Buffer,
    batch_bytes: u64,
) -> Result<Vec<(&'static str, Descriptor)>> {
    let g = io.gbuffer;
    let img = |v: vk::ImageView| Descriptor::StorageImage(v);
    let mut d: Vec<(&'static str, Descriptor)> = WINDOWS
        .iter()
        .map(|&w| (w, Descriptor::Buffer(io.scene.lights.handle(), batch_bytes)))
        .collect();
    if let Some((_, b)) = io.culling {
        let (Some(tiles), Some(lists), Some(work), Some(far)) =
            (&b.tiles, &b.lists, &b.work, &b.far)
        else {
            return Err(Error::Internal("culling buffers missing".into()));
        };
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        d.extend([
            ("Work", whole(work.handle)),
            ("Tiles", whole(tiles.handle)),
            ("Lists", whole(lists.handle)),
            ("cluster_image", img(g.cluster.view)),
            ("bound_image", img(g.bound.view)),
            ("Far", whole(far.handle)),
        ]);
    } else {
        let none = Descriptor::Buffer(stand_in.handle, vk::WHOLE_SIZE);
        d.extend([
            ("Work", none),
            ("Tiles", none),
            ("Lists", none),
            ("cluster_image", img(g.cluster.view)),
            ("bound_image", img(g.bound.view)),
            ("Far", none),
        ]);
    }
    Ok(d)
}

/// What the culled variant reads and writes besides the brute-force pass's uses.
pub(super) fn uses(io: &FrameIo<'_>) -> Vec<Use> {
    let mut u = Vec::new();
    if let Some((_, b)) = io.culling {
        for buf in [&b.tiles, &b.lists, &b.far].into_iter().flatten() {
            u.push(Use::buffer(buf.handle, Access::ComputeShaderRead));
        }
        if let Some(w) = &b.work {
            u.push(Use::buffer(w.handle, Access::IndirectAndComputeRead));
        }
        u.push(Use::image(
            &io.gbuffer.cluster.r(),
            Access::ComputeShaderRead,
        ));
        u.push(Use::image(
            &io.gbuffer.bound.r(),
            Access::ComputeShaderWrite,
        ));
    }
    u
}

/// One dispatch of the culled lighting: the dynamic offsets of its windows, its push
/// constants, and where its workgroups come from.
pub(super) struct Dispatch {
    pub offsets: Vec<u32>,
    pub push: LightingPush,
    /// `None`: one workgroup per level-2 tile; `Some((buffer, offset))`: the indirect
    /// arguments the culling pass wrote for this group.
    pub indirect: Option<(vk::Buffer, u64)>,
}

/// One dispatch per group of LIGHT_WINDOWS batches: the first over every tile, the others
/// indirect, over the tiles culling listed for the group. Windows past the last batch are
/// bound to the last one (a valid range) and never read: no list entry reaches them. Each
/// dispatch after the first adds to the output the one before it wrote.
pub(super) fn dispatches(
    io: &FrameIo<'_>,
    plan: &CullPlan,
    cull: &CullBuffers,
) -> Result<Vec<Dispatch>> {
    let b = io.batches;
    let offset = |batch: u32| (batch.min(b.count - 1) as u64 * b.stride) as u32;
    let Some(work) = &cull.work else {
        return Err(Error::Internal(
            "the culled lighting runs without the culling pass's work lists".into(),
        ));
    };
    let per_group = LIGHT_WINDOWS * b.per_batch;
    Ok((0..b.groups())
        .map(|k| Dispatch {
            offsets: (0..LIGHT_WINDOWS)
                .map(|w| offset(k * LIGHT_WINDOWS + w))
                .collect(),
            push: LightingPush {
                count: 0,
                first: (k == 0) as u32,
                window_base: k * per_group,
                tiles_x: plan.level2.0,
                tiles_base: plan.level1.0 * plan.level1.1,
                parent_ratio: plan.tile_px.0 / plan.tile_px.1,
                parent_tiles_x: plan.level1.0,
                tiles_total: plan.tiles(),
            },
            indirect: (k > 0).then_some((work.handle, 16 * k as u64)),
        })
        .collect())
}
