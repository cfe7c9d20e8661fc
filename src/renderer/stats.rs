//! What a renderer tells about its frames: GPU timings, counters over its life, its pass
//! list, and what `-v` logs of a frame's plan.

use super::{Renderer, Timings};
use crate::error::Result;
use crate::frame::Frame;
use crate::plan::{CullPlan, LightBatches, PassDecision, Plan};
use crate::vk::Context;

/// Counters over the renderer's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RendererStats {
    /// Frames rendered ([`Renderer::render_frame`]) or recorded ([`Renderer::record`]); a
    /// frame rendered again after its light lists overflowed counts once.
    pub frames: u64,
    /// GLSL compilations (a steady state makes none).
    pub shader_compiles: u64,
    pub pipelines_built: u64,
    /// Bytes copied to the GPU by the last frame (0 when nothing changed).
    pub bytes_uploaded_last: u64,
}

impl Renderer {
    /// GPU times of the last frame; `None` without timestamp support, or (after
    /// [`Renderer::record`]) while the host's submission has not finished.
    pub fn last_timings(&self, ctx: &Context) -> Result<Option<Timings>> {
        self.timings(ctx, false)
    }

    pub(super) fn timings(&self, ctx: &Context, wait: bool) -> Result<Option<Timings>> {
        self.same_device(ctx)?;
        // The newest frame whose timestamps are there: the last one, or (frames in flight,
        // not waiting) an earlier one that has completed.
        let recorded = (self.frames as usize).min(self.slots.len());
        for back in 0..recorded {
            let frame = self.frames - 1 - back as u64;
            let slot = &self.slots[frame as usize % self.slots.len()];
            let Some(ts) = &slot.timestamps else {
                return Ok(None);
            };
            if let Some((passes, frame_ms)) = ts.read(ctx, wait)? {
                let mut t = Timings::from_spans(passes, frame_ms, &slot.decisions);
                t.frame = frame;
                return Ok(Some(t));
            }
            if wait {
                break;
            }
        }
        Ok(None)
    }

    /// The names of the passes, in the order a frame runs them (as `plan` prints them).
    pub fn pass_names(&self) -> Vec<&'static str> {
        self.slots[0].passes.iter().map(|p| p.id().name()).collect()
    }

    pub fn stats(&self) -> RendererStats {
        RendererStats {
            frames: self.rendered,
            shader_compiles: self.cache.compiles,
            pipelines_built: self.cache.pipelines_built,
            bytes_uploaded_last: self.slots[self.last_slot()].scene.bytes_uploaded,
        }
    }
}

/// What `-v` says about a frame's plan, culling and light batches.
pub(super) fn log_decisions(
    frame: &Frame,
    plan: &Plan,
    culling: Option<&CullPlan>,
    batches: &LightBatches,
    decisions: &[PassDecision],
) {
    let left_out = match (plan.specialized, plan.left_out()) {
        (false, _) => "the general pipeline, nothing left out".to_string(),
        (true, l) if l.is_empty() => "the scene needs every feature".to_string(),
        (true, l) => format!("left out: {}", l.join("; ")),
    };
    log::info!(
        "plan: {} light(s), {} object(s), {}x{}; {left_out}",
        frame.lights.len(),
        frame.objects.len(),
        frame.width,
        frame.height,
    );
    // The plan's own reason, as `plan` prints it.
    let why = decisions
        .iter()
        .find(|d| d.pass == crate::plan::passes::PassId::Culling)
        .map_or("", |d| d.why.as_str());
    log::info!(
        "culling: {} ({why}); lights in {} batch(es) of {}",
        culling.map_or("none", |c| c.culling.name()),
        batches.count,
        batches.per_batch
    );
}

