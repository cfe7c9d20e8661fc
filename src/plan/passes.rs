//! Which passes a frame runs, and why: one list, from which the renderer skips passes and
//! `deferred-phong plan` prints its "passes" part. A pass the list does not name always runs;
//! `tests/plan.rs` holds the list's names equal to the renderer's pass list, so a new pass
//! is named here too.

use crate::frame::Frame;
use crate::gpu::layout::LIGHT_WINDOWS;
use crate::settings::Culling;

use super::batches::LightBatches;
use super::culling::CullPlan;
use super::frame_plan::Plan;

/// The passes of a frame, in the order they run (the renderer builds its list from these).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PassId {
    Upload,
    GBuffer,
    Culling,
    Lighting,
    Readback,
}

impl PassId {
    /// Every pass, in the order a frame runs them.
    pub const ALL: [PassId; 5] = [
        PassId::Upload,
        PassId::GBuffer,
        PassId::Culling,
        PassId::Lighting,
        PassId::Readback,
    ];

    /// The name its timestamps, debug labels and `plan` carry.
    pub fn name(self) -> &'static str {
        match self {
            PassId::Upload => "upload",
            PassId::GBuffer => "gbuffer",
            PassId::Culling => "culling",
            PassId::Lighting => "lighting",
            PassId::Readback => "readback",
        }
    }
}

impl serde::Serialize for PassId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// One pass's decision for a frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PassDecision {
    pub pass: PassId,
    pub runs: bool,
    pub why: String,
    /// Its GPU time is part of the image's (`Timings::image_ms`: G-buffer + culling +
    /// lighting; upload and readback are transfers).
    pub image_time: bool,
}

/// Why `frame` gets the culling `cull` under `plan`.
pub fn culling_reason(frame: &Frame, plan: &Plan, cull: Option<&CullPlan>) -> String {
    match (frame.culling, cull) {
        (_, None) if !plan.per_fragment => "none: no Phong object".to_string(),
        (Culling::Auto, c) => format!(
            "auto chose {} ({} non-ambient lights; cost model in plan/culling.rs)",
            c.map_or("none", |c| c.culling.name()),
            frame.non_ambient_lights()
        ),
        (c, _) => format!("{} (set by [render] culling or --culling)", c.name()),
    }
}

/// Every pass's decision for `frame` under `plan`, with culling `cull` and `batches`.
pub fn decide(
    frame: &Frame,
    plan: &Plan,
    cull: Option<&CullPlan>,
    batches: &LightBatches,
) -> Vec<PassDecision> {
    let dispatches = match (plan.lighting_pass, cull) {
        (false, _) => "nothing lit per fragment: the raster pass writes the output".to_string(),
        (true, Some(_)) => format!(
            "{} dispatch(es) over the tile lists ({} lights per group of uniform-buffer windows)",
            batches.groups(),
            LIGHT_WINDOWS * batches.per_batch
        ),
        (true, None) => format!(
            "{} dispatch(es), one per batch of {} lights",
            batches.count, batches.per_batch
        ),
    };
    let d = |pass, runs, why: String, image_time| PassDecision {
        pass,
        runs,
        why,
        image_time,
    };
    vec![
        d(PassId::Upload, true, "changed streams only".into(), false),
        d(PassId::GBuffer, true, "raster pass".into(), true),
        d(
            PassId::Culling,
            cull.is_some(),
            culling_reason(frame, plan, cull),
            true,
        ),
        d(PassId::Lighting, plan.lighting_pass, dispatches, true),
        d(
            PassId::Readback,
            true,
            "submit-and-read-back mode only".into(),
            false,
        ),
    ]
}

/// Whether `pass` runs under `decisions` ([`decide`] decides every pass; one it did not
/// decide does not run).
pub fn runs(decisions: &[PassDecision], pass: PassId) -> bool {
    decisions.iter().any(|d| d.pass == pass && d.runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_names_every_pass_in_order() {
        let f = Frame::new(&crate::scene::builtin_scene());
        let plan = Plan::for_frame(&f);
        let batches = LightBatches {
            lights: 4,
            record: plan.light_record(),
            per_batch: 682,
            stride: 682 * 96,
            count: 1,
        };
        let d = decide(&f, &plan, None, &batches);
        let ids: Vec<PassId> = d.iter().map(|d| d.pass).collect();
        assert_eq!(ids, PassId::ALL);
        assert!(!runs(&d, PassId::Culling) && runs(&d, PassId::Lighting));
        // A pass the plan did not decide does not run.
        assert!(!runs(&d[..2], PassId::Lighting));
    }
}
