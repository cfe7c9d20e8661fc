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
    /// Brute force (glsl/lighting.comp): the core frame's.
    Lighting,
    /// Over the tiles' light lists (glsl/lighting_culled.comp), where the frame culls.
    LightingCulled,
    /// In f64 (glsl/lighting_f64.comp), for `precision = "f64"` without culling.
    LightingF64,
    Readback,
}

impl PassId {
    /// Every pass, in the order a frame runs them.
    pub const ALL: [PassId; 7] = [
        PassId::Upload,
        PassId::GBuffer,
        PassId::Culling,
        PassId::Lighting,
        PassId::LightingCulled,
        PassId::LightingF64,
        PassId::Readback,
    ];

    /// The name `plan` and the debug labels carry.
    pub fn name(self) -> &'static str {
        match self {
            PassId::Upload => "upload",
            PassId::GBuffer => "gbuffer",
            PassId::Culling => "culling",
            PassId::Lighting => "lighting",
            PassId::LightingCulled => "lighting culled",
            PassId::LightingF64 => "lighting f64",
            PassId::Readback => "readback",
        }
    }

    /// The name of its timestamp span: every lighting variant's is "lighting" (at most one
    /// runs in a frame, and `Timings::lighting_ms` is the frame's lighting whichever it is).
    pub fn span(self) -> &'static str {
        match self {
            PassId::Lighting | PassId::LightingCulled | PassId::LightingF64 => "lighting",
            other => other.name(),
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
    let f64_lighting = frame.knobs.precision == crate::settings::Precision::F64;
    let unlit = "nothing lit per fragment: the raster pass writes the output";
    // Each lighting variant: whether it runs, and why (or which variant runs instead).
    let brute = match (plan.lighting_pass, cull, f64_lighting) {
        (false, ..) => (false, unlit.to_string()),
        (true, Some(_), _) => (false, "the frame culls: lighting culled runs".into()),
        (true, None, true) => (false, "precision = \"f64\": lighting f64 runs".into()),
        (true, None, false) => {
            let (per, n) = batches.brute_dispatches();
            let from = match batches.storage {
                true => "of a storage buffer",
                false => "of uniform-buffer batches",
            };
            (true, format!("{n} dispatch(es) of up to {per} lights {from}"))
        }
    };
    let culled = match (plan.lighting_pass, cull) {
        (false, _) => (false, unlit.to_string()),
        (true, None) => (false, "the frame does not cull".into()),
        (true, Some(_)) => (
            true,
            format!(
                "{} dispatch(es) over the tile lists ({} lights per group of uniform-buffer \
                 windows)",
                batches.groups(),
                LIGHT_WINDOWS * batches.per_batch
            ),
        ),
    };
    let in_f64 = match (plan.lighting_pass, cull, f64_lighting) {
        (false, ..) => (false, unlit.to_string()),
        (true, Some(_), _) => (false, "the frame culls: lighting culled runs".into()),
        (true, None, false) => (false, "precision is not f64".into()),
        (true, None, true) => (
            true,
            format!(
                "{} dispatch(es), one per batch of {} lights, in f64",
                batches.count, batches.per_batch
            ),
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
        d(PassId::Lighting, brute.0, brute.1, true),
        d(PassId::LightingCulled, culled.0, culled.1, true),
        d(PassId::LightingF64, in_f64.0, in_f64.1, true),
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
            storage: false,
        };
        let d = decide(&f, &plan, None, &batches);
        let ids: Vec<PassId> = d.iter().map(|d| d.pass).collect();
        assert_eq!(ids, PassId::ALL);
        assert!(!runs(&d, PassId::Culling) && runs(&d, PassId::Lighting));
        // A pass the plan did not decide does not run.
        assert!(!runs(&d[..2], PassId::Lighting));
    }
}
