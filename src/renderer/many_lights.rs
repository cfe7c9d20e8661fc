//! What the renderer's frame loop does for light culling (the many-lights part,
//! docs/many-lights.md): render a frame again once where its light lists overflowed, and
//! read back what culling did (the certified bound, the lists, the light hierarchy), from
//! which `culling = "auto"` learns.

use super::{FrameReport, Output, RenderOptions, Renderer, TreeStats};
use crate::error::{Result, VkContext};
use crate::frame::Frame;
use crate::passes::{CullBuffers, CullIo, CullTargets, ReadbackBuffers};
use crate::plan::{CullPlan, LightBatches, Plan};
use crate::vk::Context;

impl Renderer {
    /// This frame's culling: the plan's, unless `auto` learned that brute force is faster
    /// here; the next slot's lists are grown if they overflowed and reserved for it.
    pub(super) fn plan_culling(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        plan: &Plan,
        batches: &LightBatches,
    ) -> Result<Option<CullPlan>> {
        // A host's culled frame on this slot has completed (the host's contract): learn from
        // what its pixels evaluated, as `render_frame` does from its read-back.
        let k = self.next_slot();
        if let Some((key, number)) = self.slots[k].cull.learn.take() {
            let cull = &mut self.slots[k].cull;
            // Its counters first (once): a frame whose lists overflowed evaluated its parents'
            // lists, which says nothing about culling that fits.
            cull.after_frame(ctx)?;
            if let (Some(mean), false) = (cull.evaluated_mean(), cull.overflowed_last) {
                self.auto.learn_key(key, number, mean);
            }
        }
        let culling = match self.auto.says_brute(frame, self.frames) {
            true => None,
            false => plan.culling(frame),
        };
        if let Some(plan) = &culling {
            // This slot's previous frame has completed (the host's contract): grow its lists
            // if they overflowed, then make room for this one.
            let cull = &mut self.slots[k].cull;
            cull.after_frame(ctx)?;
            cull.reserve(ctx, plan, frame.lights.len(), batches.groups())?;
        }
        Ok(culling)
    }

    /// Make the culling images cover the G-buffer's capacity (made by the first frame that
    /// culls; kept while frames stop culling, so toggling culling allocates nothing).
    pub(super) fn fit_cull_targets(&mut self, ctx: &Context) -> Result<()> {
        let Some(capacity) = self.targets.as_ref().map(|t| t.capacity) else {
            return Err(crate::Error::Internal("culling targets before the G-buffer".into()));
        };
        if self.cull_targets.as_ref().is_some_and(|t| t.covers(capacity)) {
            return Ok(());
        }
        if let Some(mut t) = self.cull_targets.take() {
            if self.slots.len() > 1 {
                // Another frame in flight may still use them.
                // SAFETY: waiting for idle has no preconditions.
                unsafe { ctx.device.device_wait_idle() }.vk("vkDeviceWaitIdle")?;
            }
            t.destroy(ctx);
        }
        self.cull_targets = Some(CullTargets::new(ctx, capacity)?);
        Ok(())
    }

    /// Record the frame into the renderer's command buffer, submit and wait; returns the
    /// frame's batches, plan, culling and the light-list entries it asked for.
    ///
    /// A frame whose light lists overflowed is right (those tiles used their parent's list)
    /// but slower than it needs to be: with the lists grown, it is rendered once more. With
    /// one frame in flight the second time they fit (the slot's buffer now holds what the
    /// first one asked for); with more, the retry records into the next slot, whose lists
    /// grew only if its own last frame overflowed, so it may overflow again (still right,
    /// and that slot grows for its next frame). A retry is not another frame in
    /// `stats().frames`.
    pub(super) fn submit_and_wait(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        options: &RenderOptions,
    ) -> Result<(LightBatches, Plan, Option<CullPlan>, u64)> {
        let repeats = options.lighting_repeats.max(1);
        let read = Some(options.read_gbuffer);
        let mut attempt = 0;
        loop {
            let cmd = self.commands.begin(ctx)?;
            let (batches, plan, culling) =
                self.record_frame(ctx, frame, cmd, Output::Own, repeats, read)?;
            self.commands.submit_and_wait(ctx)?;
            let k = self.last_slot();
            let entries = match culling {
                Some(_) => self.slots[k].cull.after_frame(ctx)?,
                None => 0,
            };
            attempt += 1;
            if !self.slots[k].cull.overflowed_last || culling.is_none() || attempt == 2 {
                return Ok((batches, plan, culling, entries));
            }
        }
    }

    /// Fill `report` with what culling `c` did in the last frame (after its fence): the
    /// certified bound per pixel, the list entries, overflow, the hierarchy's figures; and
    /// let `auto` learn whether culling paid.
    pub(super) fn culled_report(
        &mut self,
        frame: &Frame,
        c: CullPlan,
        list_entries: u64,
        report: &mut FrameReport,
    ) -> Result<()> {
        let pixels = frame.width as u64 * frame.height as u64;
        let bound: Vec<[f32; 4]> = ReadbackBuffers::read(self.readback.bound.as_ref(), pixels)?;
        let lit = bound.iter().filter(|p| p[3] > 0.0);
        let (n, sum) = lit.fold((0u64, 0.0f64), |(n, s), p| (n + 1, s + p[3] as f64));
        if n > 0 {
            self.auto.learn(frame, self.frames - 1, sum / n as f64);
        }
        let slot = &self.slots[self.last_slot()];
        report.culling = Some(c);
        report.bound = Some(bound);
        report.list_entries = list_entries;
        report.lists_overflowed = slot.cull.overflowed_last;
        report.loop_limited_records = slot.cull.loop_limited;
        report.loop_account_overruns = slot.cull.loop_overruns;
        report.tree = c.tree.then(|| {
            let bytes = slot.scene.culling.light_tree_bytes();
            let cut_tiles = slot.cull.tree_tiles.saturating_sub(slot.cull.tree_fallbacks).max(1);
            TreeStats {
                tree_ms: slot.scene.culling.tree_ms,
                nodes: bytes / std::mem::size_of::<crate::gpu::layout::GpuNode>() as u64,
                tree_bytes: bytes,
                far_nodes_per_tile_mean: slot.cull.tree_far_nodes as f64
                    / slot.cull.tree_tiles.max(1) as f64,
                far_nodes_third_order_per_tile_mean: slot.cull.tree_far_nodes_3 as f64
                    / slot.cull.tree_tiles.max(1) as f64,
                fallback_tiles: slot.cull.tree_fallbacks,
                cut_nodes_per_tile_mean: slot.cull.tree_cut_nodes as f64 / cut_tiles as f64,
                opened_leaves_per_tile_mean: slot.cull.tree_opened_leaves as f64
                    / cut_tiles as f64,
                fallback_full: slot.cull.tree_fallback_why[0],
                fallback_leaves: slot.cull.tree_fallback_why[1],
                fallback_loop_limit: slot.cull.tree_fallback_why[2],
                pixel_walk_dispatches: if c.pixel_cut { slot.cull.walk_dispatches } else { 0 },
                pixel_walks_cut_short: if c.pixel_cut { slot.cull.walks_cut_short } else { 0 },
            }
        });
        Ok(())
    }
}

/// What the passes get of a frame's culling: its plan, the slot's buffers, the images.
pub(super) fn cull_io<'a>(
    culling: Option<CullPlan>,
    buffers: &'a CullBuffers,
    targets: Option<&'a CullTargets>,
) -> Result<Option<CullIo<'a>>> {
    match (culling, targets) {
        (None, _) => Ok(None),
        (Some(plan), Some(targets)) => Ok(Some(CullIo {
            plan,
            buffers,
            targets,
        })),
        (Some(_), None) => Err(crate::Error::Internal("no culling targets".into())),
    }
}
