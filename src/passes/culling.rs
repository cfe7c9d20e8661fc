//! Light culling pass (glsl/cull.comp): per-tile light lists with a certified bound of what
//! they leave out, built on the GPU from the G-buffer.
//!
//! Two dispatches: level 1 over super tiles tests every light, level 2 over tiles
//! ([`crate::plan::culling::cull_tiles`]: 64 and 8 pixels tiled, 128 and 16 clustered; times `slices` depth slices)
//! tests its super tile's list. Each tile record ([`GpuTile`]) holds its list's place in the
//! list buffer and the summed bounds of the lights it dropped, from which the lighting pass
//! writes each pixel's bound. The tile records of both levels share one buffer (level 1 first),
//! and the lists share another, allocated by an atomic counter.
//!
//! No light is ever dropped for want of room: a tile whose list does not fit is flagged and
//! its pixels evaluate the parent's list (or every light). After the frame the host reads the
//! counter and, if anything overflowed, grows the list buffer for the next frame
//! ([`CullBuffers::after_frame`]).
//!
//! What a frame culls, with which tiles and budget, is decided in [`crate::plan::culling`].

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{FrameIo, Pass, Recorder};
use crate::error::Result;
use crate::gpu::layout::*;
use crate::plan::defines::tree_scratch_words;
use crate::plan::{CullPlan, Shader};
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::resources::destroy_reverse;
use crate::vk::{Access, Buffer, Context, Image, Use};

/// A culled frame's culling, for the passes: its plan, the buffers (this frame in flight's)
/// and the per-pixel images.
#[derive(Clone, Copy)]
pub struct CullIo<'a> {
    pub plan: CullPlan,
    pub buffers: &'a CullBuffers,
    pub targets: &'a CullTargets,
}

/// The per-pixel images culling and the culled lighting write: the depth slice each pixel is
/// in, and the certified bound of what culling dropped (rgb) with the lights evaluated (a),
/// 20 bytes per pixel. Made on the first frame that culls, `capacity` pixels on each side
/// like the G-buffer, and kept (a frame renders into their top-left corner).
pub struct CullTargets {
    pub capacity: vk::Extent2D,
    pub cluster: Image,
    pub bound: Image,
}

impl CullTargets {
    pub fn new(ctx: &Context, capacity: vk::Extent2D) -> Result<CullTargets> {
        use crate::gpu::formats::{BOUND_FORMAT, CLUSTER_FORMAT};
        let storage = vk::ImageUsageFlags::STORAGE;
        let mut cluster = Image::new(ctx, "cull cluster", CLUSTER_FORMAT, capacity, storage)?;
        let read = storage | vk::ImageUsageFlags::TRANSFER_SRC;
        match Image::new(ctx, "cull bound", BOUND_FORMAT, capacity, read) {
            Ok(bound) => Ok(CullTargets {
                capacity,
                cluster,
                bound,
            }),
            Err(e) => {
                cluster.destroy(ctx);
                Err(e)
            }
        }
    }

    /// Whether they cover `extent`.
    pub fn covers(&self, extent: vk::Extent2D) -> bool {
        self.capacity.width >= extent.width && self.capacity.height >= extent.height
    }

    /// Destroy in reverse creation order.
    pub fn destroy(&mut self, ctx: &Context) {
        destroy_reverse(ctx, [&mut self.cluster, &mut self.bound].into_iter());
    }
}

/// The buffers culling writes and the lighting pass reads, kept across frames.
#[derive(Default)]
pub struct CullBuffers {
    pub tiles: Option<Buffer>,
    pub lists: Option<Buffer>,
    /// The runs of level 1's lists ([`GpuRun`]), one per `RUN` list entries.
    pub list_runs: Option<Buffer>,
    /// Host-visible: x = list entries allocated, y = 1 if a tile overflowed (+ 2 per record whose
    /// hierarchy walk fell back), z = far nodes, w = records that walked the hierarchy.
    pub counters: Option<Buffer>,
    /// Per level-2 record, its far-field expansion (`FAR_VEC4S` vec4s; glsl/far_field.glsl).
    pub far: Option<Buffer>,
    /// The culled lighting's indirect dispatches: per light group, its arguments and the
    /// tiles whose lists touch the group (cull.comp, `Work`).
    pub work: Option<Buffer>,
    /// List entries the list buffer holds.
    pub capacity: u32,
    /// Set after a frame whose lists overflowed (the next frame gets more room).
    pub overflowed_last: bool,
    /// A culled frame was recorded whose counters the host has not read yet.
    pub pending: bool,
    /// Entries the last read frame asked for.
    pub asked_last: u64,
    /// The last read frame's hierarchy walk: far nodes summed over the level-2 records, and
    /// the records that walked it.
    pub tree_far_nodes: u64,
    pub tree_tiles: u64,
    /// Records whose walk did not fit its arrays or the budget: they tested every light.
    pub tree_fallbacks: u64,
    /// The light cuts of the records that took one: their nodes (left out whole, those that
    /// add exactly 0 included) and the leaves they opened, summed (`counters_b.y`, `.z`).
    pub tree_cut_nodes: u64,
    pub tree_opened_leaves: u64,
    /// Why records fell back (`counters_c`; a record may count under several): a full
    /// frontier, too many opened leaves, the driver's loop limit.
    pub tree_fallback_why: [u64; 3],
    /// Of the far nodes, those taken to third order (`counters_c.w`).
    pub tree_far_nodes_3: u64,
    /// Records the driver's loop limit left no room to cull (cull.comp's `counters_b.x`).
    pub loop_limited: u64,
    /// With the lab's `loop_canary`: invocations that passed more loops than their account
    /// (`counters_b.w`).
    pub loop_overruns: u64,
    /// The per-pixel cut (`CullPlan::pixel_cut`): each pixel's walk between the lighting's
    /// dispatches ([`GpuPixelWalk`], one per pixel of every level-2 tile; 16 bytes otherwise),
    /// and, host-visible, the walk's dispatches ([`PIXEL_WALK_DISPATCHES`] indirect
    /// arguments, the first's x the walks cut short).
    pub walks: Option<Buffer>,
    pub walk_args: Option<Buffer>,
    /// The hierarchy walk's device-memory waves and opened leaves, one region
    /// ([`tree_scratch_words`]) per level-2 tile of a dispatch chunk (16 bytes without the
    /// tile cut).
    pub tree_scratch: Option<Buffer>,
    /// The last read frame's per-pixel walk: the dispatches it took, and the pixels whose walk
    /// the last of them cut short (what was left dropped with its bound).
    pub walk_dispatches: u64,
    pub walks_cut_short: u64,
    /// Host-visible, written by the culled lighting's first dispatch: x, y the lights the lit
    /// pixels evaluated, summed (low and high word), z the pixels that evaluated any (what
    /// `auto` learns from on the `record` path, where nothing else is read back).
    pub evaluated: Option<Buffer>,
    /// A host's culled frame ([`crate::Renderer::record`]) to learn from once its fence
    /// passed: its key and frame number.
    pub learn: Option<(crate::plan::culling::AutoKey, u64)>,
}

impl CullBuffers {
    /// Make room for `plan`'s tile records, its lighting work for `groups` light groups, and
    /// lists for `lights` lights.
    pub fn reserve(
        &mut self,
        ctx: &Context,
        plan: &CullPlan,
        lights: usize,
        groups: u32,
    ) -> Result<()> {
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        if groups > MAX_LIGHT_GROUPS {
            return Err(crate::Error::Limit(format!(
                "{lights} lights make {groups} groups of {LIGHT_WINDOWS} uniform-buffer \
                 batches on this device; culling handles at most {MAX_LIGHT_GROUPS}"
            )));
        }
        let work_bytes = 16 * groups as u64 + 4 * groups as u64 * plan.tiles() as u64;
        let gpu = MemoryLocation::GpuOnly;
        let indirect = storage | vk::BufferUsageFlags::INDIRECT_BUFFER;
        Buffer::ensure(&mut self.work, ctx, "cull lighting work", work_bytes, indirect, gpu)?;
        let tile_bytes = plan.records() * std::mem::size_of::<GpuTile>() as u64;
        Buffer::ensure(&mut self.tiles, ctx, "cull tiles", tile_bytes, storage, gpu)?;
        let level1 = plan.level1.0 as u64 * plan.level1.1 as u64;
        let far_bytes = (plan.records() - level1).max(1) * FAR_RECORD_BYTES;
        Buffer::ensure(&mut self.far, ctx, "cull far field", far_bytes, storage, gpu)?;
        if self.counters.is_none() {
            let usage = storage | vk::BufferUsageFlags::TRANSFER_DST;
            let b = Buffer::new(ctx, "cull counters", COUNTER_BYTES, usage, MemoryLocation::GpuToCpu)?;
            self.counters = Some(b);
        }
        if self.evaluated.is_none() {
            let usage = storage | vk::BufferUsageFlags::TRANSFER_DST;
            let host = MemoryLocation::GpuToCpu;
            self.evaluated = Some(Buffer::new(ctx, "lights evaluated", 16, usage, host)?);
        }
        let walk_bytes = if plan.pixel_cut {
            let pixels = plan.tiles() as u64 * plan.tile_px.1 as u64 * plan.tile_px.1 as u64;
            pixels * std::mem::size_of::<GpuPixelWalk>() as u64
        } else {
            16
        };
        Buffer::ensure(&mut self.walks, ctx, "pixel walks", walk_bytes, storage, gpu)?;
        let scratch_bytes = if plan.tree && !plan.pixel_cut {
            let (cols, rows) = scratch_chunk(plan);
            let slots = cols as u64 * rows as u64;
            slots * tree_scratch_words(lights) * 4
        } else {
            16
        };
        let max = ctx.properties.limits.max_storage_buffer_range as u64;
        if scratch_bytes > max {
            return Err(crate::Error::Limit(format!(
                "the light tree's walk needs {scratch_bytes} bytes of scratch for {lights} \
                 lights; this device binds at most {max}"
            )));
        }
        let name = "tree walk scratch";
        Buffer::ensure(&mut self.tree_scratch, ctx, name, scratch_bytes, storage, gpu)?;
        if self.walk_args.is_none() {
            let usage = indirect | vk::BufferUsageFlags::TRANSFER_DST;
            let bytes = 16 * PIXEL_WALK_DISPATCHES as u64;
            let host = MemoryLocation::GpuToCpu;
            self.walk_args = Some(Buffer::new(ctx, "pixel walk dispatches", bytes, usage, host)?);
        }
        // First guess: a super tile may keep every light, a tile up to 1024 of them. A frame
        // that overflows is right but slow (its tiles fall back to the super tile's list or to
        // every light) and is then rendered again, so guess high.
        let guess = (level1 * lights as u64)
            .saturating_add((plan.records() - level1).saturating_mul(lights.min(1024) as u64));
        let max = ctx.properties.limits.max_storage_buffer_range as u64 / 4;
        let want = guess.max(self.capacity as u64).clamp(1024, max) as u32;
        if self.lists.is_none() || want > self.capacity {
            self.replace_lists(ctx, want)?;
        }
        Ok(())
    }

    /// A new list buffer of `entries` entries (and room for their runs) in place of the old.
    fn replace_lists(&mut self, ctx: &Context, entries: u32) -> Result<()> {
        for b in [&mut self.lists, &mut self.list_runs] {
            if let Some(mut b) = b.take() {
                b.destroy(ctx);
            }
        }
        let (bytes, usage) = (entries as u64 * 4, vk::BufferUsageFlags::STORAGE_BUFFER);
        let b = Buffer::new(ctx, "cull lists", bytes, usage, MemoryLocation::GpuOnly)?;
        self.lists = Some(b);
        let runs = (entries as u64 / RUN as u64 + 1) * std::mem::size_of::<GpuRun>() as u64;
        let b = Buffer::new(ctx, "cull list runs", runs, usage, MemoryLocation::GpuOnly)?;
        self.list_runs = Some(b);
        self.capacity = entries;
        Ok(())
    }

    /// After the frame's fence: if a list overflowed, grow the list buffer (to what the frame
    /// asked for, and a half more) for the next frame. Returns the entries the frame asked for.
    pub fn after_frame(&mut self, ctx: &Context) -> Result<u64> {
        if !self.pending {
            return Ok(self.asked_last);
        }
        self.pending = false;
        let Some(c) = self.counters.as_ref().and_then(|c| c.mapped()) else {
            return Ok(0);
        };
        let words: &[u32] = bytemuck::cast_slice(&c[..COUNTER_BYTES as usize]);
        self.loop_limited = words[4] as u64;
        self.loop_overruns = words[7] as u64;
        if self.loop_limited > 0 {
            log::info!(
                "{} culling records fell back to their parent's list (or every light): the \
                 driver's loop limit left no room to cull them",
                self.loop_limited
            );
        }
        let (asked, overflow) = (words[0] as u64, words[1] & 1 != 0);
        self.tree_fallbacks = (words[1] >> 1) as u64;
        self.tree_far_nodes = words[2] as u64;
        self.tree_tiles = words[3] as u64;
        self.tree_cut_nodes = words[5] as u64;
        self.tree_opened_leaves = words[6] as u64;
        self.tree_fallback_why = [words[8] as u64, words[9] as u64, words[10] as u64];
        self.tree_far_nodes_3 = words[11] as u64;
        log::debug!(
            "light tree: {} far nodes over {} records, {} fell back to every light",
            words[2],
            words[3],
            words[1] >> 1
        );
        self.overflowed_last = overflow;
        self.asked_last = asked;
        if let Some(a) = self.walk_args.as_ref().and_then(|b| b.mapped()) {
            let args: &[[u32; 4]] = bytemuck::cast_slice(&a[..16 * PIXEL_WALK_DISPATCHES as usize]);
            self.walk_dispatches = 1 + args[1..].iter().filter(|d| d[0] > 0).count() as u64;
            self.walks_cut_short = args[0][0] as u64;
        }
        if overflow {
            let max = ctx.properties.limits.max_storage_buffer_range as u64 / 4;
            let want = (asked + asked / 2).min(max) as u32;
            log::info!(
                "light lists overflowed ({asked} entries for {}): those tiles used their \
                 parent's list; growing to {want}",
                self.capacity
            );
            if want > self.capacity {
                self.replace_lists(ctx, want)?;
            }
        }
        Ok(asked)
    }

    /// The mean lights a lit pixel of the last culled frame evaluated, from `evaluated` (after
    /// its fence; `None`: no pixel evaluated any).
    pub fn evaluated_mean(&self) -> Option<f64> {
        let bytes = self.evaluated.as_ref().and_then(|b| b.mapped())?;
        let w: &[u32] = bytemuck::cast_slice(bytes.get(..16)?);
        let sum = w[0] as f64 + w[1] as f64 * 4294967296.0;
        (w[2] > 0).then(|| sum / w[2] as f64)
    }

    /// Destroy newest first (`reserve`'s order: the work, the records, the far field, the
    /// counters, the evaluated sum, the pixel walks and their dispatches, the tree walk's
    /// scratch, then the lists and their runs).
    pub fn destroy(&mut self, ctx: &Context) {
        let made = [
            &mut self.work,
            &mut self.tiles,
            &mut self.far,
            &mut self.counters,
            &mut self.evaluated,
            &mut self.walks,
            &mut self.walk_args,
            &mut self.tree_scratch,
            &mut self.lists,
            &mut self.list_runs,
        ];
        destroy_reverse(ctx, made.into_iter());
    }
}

/// The columns and rows of level-2 tiles one dispatch of the tile cut covers: as many whole
/// rows as the plan's `scratch_slots` tiles hold, else part of one row.
fn scratch_chunk(plan: &CullPlan) -> (u32, u32) {
    let (x, y) = (plan.level2.0.max(1), plan.level2.1.max(1));
    let slots = plan.scratch_slots.max(1);
    if slots >= x {
        (x, (slots / x).min(y))
    } else {
        (slots, 1)
    }
}

/// cull.comp's Counters block: three uvec4s (`counters`, `counters_b`, `counters_c`).
const COUNTER_BYTES: u64 = 48;

/// The culling pass: one layout, a pipeline per level.
pub struct CullPass {
    layout: PassLayout,
    pipelines: [vk::Pipeline; 2],
}

/// The culling pass's set, as cull.comp declares it.
pub const BINDINGS: [Binding; 17] = [
    Binding::image(0, "g_position"),    // G-buffer position
    Binding::image(1, "g_normal"),      // G-buffer normal
    Binding::image(2, "g_ids"),         // G-buffer ids
    Binding::storage(3, "Materials"),   // materials
    Binding::storage(4, "Lights"),      // all lights
    Binding::uniform(5, "FrameBlock"),  // frame
    Binding::storage(6, "Tiles"),       // tile records
    Binding::storage(7, "Lists"),       // light lists
    Binding::storage(8, "Counters"),    // counters
    Binding::image(9, "cluster_image"), // cluster (slice) per pixel
    Binding::storage(10, "Work"),       // the lighting's indirect work
    Binding::storage(11, "AllRuns"),    // runs of all lights (host)
    Binding::storage(12, "ListRuns"),   // runs of level 1's lists
    Binding::storage(13, "GObjects"),   // objects: material, shading
    Binding::storage(14, "Far"),        // far-field expansions (level 2)
    Binding::storage(15, "Tree"),       // the light hierarchy (host)
    Binding::storage(16, "TreeScratch"), // the tree walk's waves and opened leaves
];

impl CullPass {
    /// Record one dispatch of level `k` (0: level 1) over `size` workgroups with `push`.
    fn dispatch(&self, rec: &Recorder<'_>, k: usize, push: &CullPush, size: (u32, u32)) {
        let (d, cmd, layout) = (&rec.ctx.device, rec.cmd, self.layout.pipeline_layout);
        // SAFETY: `cmd` is recording; the pipelines were prepared for this frame and the push
        // constants match the layout's range.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipelines[k]);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                layout,
                0,
                &[self.layout.set],
                &[],
            );
            let bytes = bytemuck::bytes_of(push);
            d.cmd_push_constants(cmd, layout, vk::ShaderStageFlags::COMPUTE, 0, bytes);
            d.cmd_dispatch(cmd, size.0, size.1, 1);
        }
    }

    pub fn new(ctx: &Context) -> Result<CullPass> {
        let push = std::mem::size_of::<CullPush>() as u32;
        let compute = vk::ShaderStageFlags::COMPUTE;
        let layout = PassLayout::new(ctx, "culling", &BINDINGS, compute, (compute, push))?;
        Ok(CullPass {
            layout,
            pipelines: [vk::Pipeline::null(); 2],
        })
    }
}

impl Pass for CullPass {
    fn id(&self) -> crate::plan::passes::PassId {
        crate::plan::passes::PassId::Culling
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        cache: &mut PipelineCache,
        io: &FrameIo<'_>,
    ) -> Result<()> {
        let Some(CullIo {
            buffers: b,
            targets: t,
            ..
        }) = io.culling
        else {
            return Ok(());
        };
        let pl = self.layout.pipeline_layout;
        for (k, level) in [Shader::CullLevel1, Shader::CullLevel2].into_iter().enumerate() {
            let v = io.variant(|s| s == level)?;
            self.pipelines[k] = cache.compute(ctx, v.file, &v.defines, pl)?;
        }
        let (Some(tiles), Some(lists), Some(counters), Some(work), Some(runs), Some(far), Some(sc)) = (
            &b.tiles,
            &b.lists,
            &b.counters,
            &b.work,
            &b.list_runs,
            &b.far,
            &b.tree_scratch,
        ) else {
            return Err(crate::Error::Internal("culling buffers missing".into()));
        };
        let g = io.gbuffer;
        let img = |v: vk::ImageView| Descriptor::StorageImage(v);
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        self.layout.write(
            ctx,
            &[
                ("g_position", img(g.position.view)),
                ("g_normal", img(g.normal.view)),
                ("g_ids", img(g.ids.view)),
                ("Materials", whole(io.scene.materials.handle())),
                ("Lights", whole(io.scene.lights.handle())),
                ("FrameBlock", whole(io.scene.frame_ubo.handle())),
                ("Tiles", whole(tiles.handle)),
                ("Lists", whole(lists.handle)),
                ("Counters", whole(counters.handle)),
                ("cluster_image", img(t.cluster.view)),
                ("Work", whole(work.handle)),
                ("AllRuns", whole(io.scene.culling.light_runs.handle())),
                ("ListRuns", whole(runs.handle)),
                ("GObjects", whole(io.scene.objects.handle())),
                ("Far", whole(far.handle)),
                ("Tree", whole(io.scene.culling.light_tree.handle())),
                ("TreeScratch", whole(sc.handle)),
            ],
        )
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        let Some(CullIo {
            buffers: b,
            targets: t,
            ..
        }) = io.culling
        else {
            return Vec::new();
        };
        let g = io.gbuffer;
        let read = Access::ComputeShaderRead;
        let mut u = super::uses_of(&[g.position.r(), g.normal.r(), g.ids.r()], read);
        u.push(Use::image(&t.cluster.r(), Access::ComputeShaderWrite));
        u.extend([
            Use::buffer(io.scene.materials.handle(), read),
            Use::buffer(io.scene.objects.handle(), read),
            Use::buffer(io.scene.lights.handle(), read),
            Use::buffer(io.scene.culling.light_runs.handle(), read),
            Use::buffer(io.scene.culling.light_tree.handle(), read),
            Use::buffer(io.scene.frame_ubo.handle(), read),
        ]);
        for buf in [&b.tiles, &b.lists, &b.work, &b.list_runs, &b.far, &b.tree_scratch]
            .into_iter()
            .flatten()
        {
            u.push(Use::buffer(buf.handle, Access::ComputeShaderWrite));
        }
        if let Some(c) = &b.counters {
            u.push(Use::buffer(c.handle, Access::TransferWrite));
        }
        u
    }

    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let missing = || crate::Error::Internal("the culling pass runs without its buffers".into());
        let CullIo {
            plan, buffers: b, ..
        } = io.culling.ok_or_else(missing)?;
        let (Some(tiles), Some(lists), Some(counters), Some(work), Some(runs)) =
            (&b.tiles, &b.lists, &b.counters, &b.work, &b.list_runs)
        else {
            return Err(missing());
        };
        let d = &rec.ctx.device;
        // SAFETY: the counters buffer is COUNTER_BYTES with TRANSFER_DST, declared TransferWrite.
        unsafe { d.cmd_fill_buffer(rec.cmd, counters.handle, 0, COUNTER_BYTES, 0) };
        let rw = Access::ComputeShaderReadWrite;
        rec.declare(&[Use::buffer(counters.handle, rw)]);
        let ratio = plan.tile_px.0 / plan.tile_px.1;
        let levels = [
            (
                CullPush {
                    mode: plan.mode.code(),
                    // (cull.comp gives level 1 its share of a budget)
                    limit: plan.limit,
                    tile_px: plan.tile_px.0,
                    tiles_x: plan.level1.0,
                    out_base: 0,
                    parent_base: u32::MAX,
                    parent_ratio: 1,
                    parent_tiles_x: 0,
                    capacity: b.capacity,
                    tiles_total: plan.tiles(),
                    relative: plan.relative,
                    roots_first: io.scene.culling.tree_roots.0,
                    roots_count: io.scene.culling.tree_roots.1,
                    row_base: 0,
                    col_base: 0,
                },
                plan.level1,
            ),
            (
                CullPush {
                    mode: plan.mode.code(),
                    limit: plan.limit,
                    tile_px: plan.tile_px.1,
                    tiles_x: plan.level2.0,
                    out_base: plan.level1.0 * plan.level1.1,
                    parent_base: 0,
                    parent_ratio: ratio,
                    parent_tiles_x: plan.level1.0,
                    capacity: b.capacity,
                    tiles_total: plan.tiles(),
                    relative: plan.relative,
                    roots_first: io.scene.culling.tree_roots.0,
                    roots_count: io.scene.culling.tree_roots.1,
                    row_base: 0,
                    col_base: 0,
                },
                plan.level2,
            ),
        ];
        for (k, (push, groups)) in levels.iter().enumerate() {
            if k == 1 {
                // Level 2 reads level 1's records and lists, and adds to the work it started.
                rec.declare(&[
                    Use::buffer(tiles.handle, rw),
                    Use::buffer(lists.handle, rw),
                    Use::buffer(work.handle, rw),
                    Use::buffer(runs.handle, rw),
                ]);
            }
            // Level 2 with the tile cut: in chunks of rows (or of part of a row), each tile
            // of a chunk with its own scratch region; the next chunk reuses them once this
            // one is done.
            let (cols, rows) = if k == 1 && plan.tree && !plan.pixel_cut {
                scratch_chunk(&plan)
            } else {
                (groups.0.max(1), groups.1.max(1))
            };
            for row in (0..groups.1).step_by(rows as usize) {
                for col in (0..groups.0).step_by(cols as usize) {
                    if let (Some(sc), true) = (&b.tree_scratch, row + col > 0) {
                        rec.declare(&[Use::buffer(sc.handle, rw)]);
                    }
                    let push = CullPush {
                        row_base: row,
                        col_base: col,
                        ..*push
                    };
                    let size = (cols.min(groups.0 - col), rows.min(groups.1 - row));
                    self.dispatch(rec, k, &push, size);
                }
            }
        }
        // The host reads the counters after the fence.
        rec.declare(&[Use::buffer(counters.handle, Access::HostRead)]);
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        self.layout.destroy(ctx);
    }
}
