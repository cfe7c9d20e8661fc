//! What the renderer runs for a frame, as data: the shader list with each one's defines
//! ([`shader_variants`], which the passes compile and `bench specialization` measures), and
//! the report `deferred-phong plan` prints ([`report`]).

// The `deferred-phong plan` report is the lab's; the shader list is the core's.
#![cfg_attr(not(feature = "lab"), allow(unused_imports))]

use serde_json::json;

use crate::frame::Frame;
#[cfg(feature = "lab")]
use crate::gpu::formats::bytes_of;
use crate::gpu::formats::{
    formats, BOUND_FORMAT, CLUSTER_FORMAT, COLOR_FORMAT, DEPTH_FORMAT, IDS_FORMAT,
};
use crate::gpu::layout::glsl_defines;
use crate::plan::{CullPlan, LightBatches};

use super::defines::{cull_defines, shader_defines, DeviceLimits};
use super::frame_plan::Plan;
use super::passes::decide;

/// Every shader the renderer runs, one variant of the frame each: the file it is compiled
/// from, and the label `plan` prints and the passes look it up by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shader {
    /// The raster pass's vertex stage (and vertex or face lighting).
    GBufferVert,
    /// The raster pass's fragment stage: the G-buffer.
    GBufferFrag,
    /// Light culling, level 1 (super tiles) and level 2 (tiles or clusters).
    CullLevel1,
    CullLevel2,
    /// The brute-force lighting pass (f32, or f16 arithmetic).
    Lighting,
    /// The brute-force lighting pass in f64.
    LightingF64,
    /// The lighting pass after culling (f32, f16 or f64).
    LightingCulled,
}

impl Shader {
    /// Its file in `glsl/`.
    pub fn file(self) -> &'static str {
        match self {
            Shader::GBufferVert => "gbuffer.vert",
            Shader::GBufferFrag => "gbuffer.frag",
            Shader::CullLevel1 | Shader::CullLevel2 => "cull.comp",
            Shader::Lighting => "lighting.comp",
            Shader::LightingF64 => "lighting_f64.comp",
            Shader::LightingCulled => "lighting_culled.comp",
        }
    }

    /// How `plan` names it: the file, with the level for the two culling variants.
    pub fn label(self) -> String {
        match self {
            Shader::CullLevel1 => cull_label(1),
            Shader::CullLevel2 => cull_label(2),
            s => s.file().to_string(),
        }
    }

    /// The lighting pass's shader for a frame of `precision`, culled or not.
    pub fn lighting(precision: crate::settings::Precision, culled: bool) -> Shader {
        match (culled, precision) {
            (true, _) => Shader::LightingCulled,
            (false, crate::settings::Precision::F64) => Shader::LightingF64,
            (false, _) => Shader::Lighting,
        }
    }
}

/// One shader a frame compiles: which, its file, its label (the culling levels share a
/// file) and its `#define`s.
pub struct ShaderVariant {
    pub shader: Shader,
    pub file: &'static str,
    #[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
    pub label: String,
    pub defines: Vec<(String, String)>,
}

/// The shaders `frame` runs under `plan` on `ctx`'s device (batch size and shared memory from
/// its limits), as the passes compile them.
#[cfg(feature = "lab")]
pub fn shader_variants(ctx: &crate::vk::Context, frame: &Frame, plan: &Plan) -> Vec<ShaderVariant> {
    let batches = plan.light_batches(ctx, frame);
    let cull = plan.culling(frame);
    variants(frame, plan, &batches, cull.as_ref(), DeviceLimits::of(ctx))
}

/// Defines only the culling pass and the culled lighting read: the G-buffer shaders and the
/// brute-force lighting do not get them, so toggling culling (or a culling knob) recompiles
/// neither (`shader_defines` makes the full list).
const CULL_ONLY: [&str; 7] = [
    "CULL_TILE",
    "CULLING",
    "FAR_FIELD",
    "LIGHT_TREE",
    "PIXEL_CUT",
    "SLICES",
    "LIGHT_WINDOWS",
];

/// Defines the G-buffer shaders do not read (besides [`CULL_ONLY`]): the lighting
/// dispatch's workgroup side and batch size.
const LIGHTING_ONLY: [&str; 2] = ["TILE", "LIGHTS_PER_BATCH"];

fn without(defines: &[(String, String)], names: &[&str]) -> Vec<(String, String)> {
    defines
        .iter()
        .filter(|(k, _)| !names.contains(&k.as_str()))
        .cloned()
        .collect()
}

/// The shaders a frame compiles, each with its `#define`s, given its light batches, its
/// culling and the device's compute shared memory: the one list the passes take their
/// variants from and `plan` prints. Each shader gets the defines it reads.
pub fn variants(
    frame: &Frame,
    plan: &Plan,
    batches: &LightBatches,
    cull: Option<&CullPlan>,
    device: DeviceLimits,
) -> Vec<ShaderVariant> {
    #[cfg(feature = "lab")]
    let device = DeviceLimits {
        loop_limit: frame.knobs.lab.loop_limit.unwrap_or(device.loop_limit),
        ..device
    };
    let defines = shader_defines(frame, plan, batches.per_batch, cull.map(|c| c.slices));
    let variant = |shader: Shader, defines: Vec<(String, String)>| ShaderVariant {
        shader,
        file: shader.file(),
        label: shader.label(),
        defines,
    };
    let raster = without(&without(&defines, &CULL_ONLY), &LIGHTING_ONLY);
    let mut v = vec![
        variant(Shader::GBufferVert, raster.clone()),
        variant(Shader::GBufferFrag, raster),
    ];
    if let Some(c) = cull {
        // Level 1 (super tiles) is never sliced.
        for (shader, level, slices) in [(Shader::CullLevel1, 1, 1), (Shader::CullLevel2, 2, c.slices)] {
            let d = cull_defines(&without(&defines, &["CULLING"]), level, slices, device);
            // the lab's sabotage (tests/sabotage.rs), compiled in only where set
            #[cfg(feature = "lab")]
            let d = {
                let lab = frame.knobs.lab.defines();
                let own = d.into_iter().filter(|(k, _)| lab.iter().all(|(l, _)| l != k));
                own.chain(lab.iter().cloned()).collect()
            };
            v.push(variant(shader, d));
        }
    }
    // Where nothing is lit per fragment there is no lighting pass, and no shader for it.
    if plan.lighting_pass {
        let shader = Shader::lighting(frame.knobs.precision, cull.is_some());
        let mut d = match shader {
            Shader::LightingCulled => without(&defines, &["CULLING"]),
            _ => without(&defines, &CULL_ONLY),
        };
        if shader == Shader::Lighting && batches.storage {
            // The brute-force pass reads every light from one storage buffer (plan::batches).
            d.push(("LIGHTS_STORAGE".into(), "1".into()));
        }
        if cull.is_some_and(|c| c.pixel_cut) {
            // The per-pixel cut walks in the lighting pass, in as many dispatches as the
            // driver's loop limit makes it need.
            d.push(("LOOP_LIMIT".into(), device.loop_limit.to_string()));
            // It bounds what it leaves out there itself.
            #[cfg(feature = "lab")]
            d.extend(frame.knobs.lab.defines());
        }
        v.push(variant(shader, d));
    }
    v
}

/// The label of culling level `level`'s shader variant.
pub fn cull_label(level: u32) -> String {
    format!("cull.comp (level {level})")
}

/// Everything `deferred-phong plan` prints: the plan and what the renderer will run for it.
#[cfg(feature = "lab")]
#[derive(Clone, Debug, serde::Serialize)]
pub struct PlanReport {
    pub plan: Plan,
    /// (pass, runs, why).
    pub passes: Vec<(String, bool, String)>,
    /// (attachment, Vulkan format, bytes per pixel).
    pub attachments: Vec<(String, String, u32)>,
    pub gbuffer_bytes_per_pixel: u32,
    /// The culling the frame gets, and why.
    pub culling: String,
    /// The culling mode that runs ("none", "tiled", "clustered").
    pub culling_mode: String,
    /// The budget culling runs under, as a scene sets it, and what it promises (`None`
    /// without culling).
    pub budget: Option<String>,
    /// The shaders compiled for the frame, each with the `#define`s it gets.
    pub shaders: Vec<(String, Vec<(String, String)>)>,
    pub left_out: Vec<String>,
}

/// What the renderer runs for `frame` on `ctx`'s device (batch size from its limits); a
/// frame the renderer would refuse is refused here with the same line ([`super::limits`]).
#[cfg(feature = "lab")]
pub fn report(ctx: &crate::vk::Context, frame: &Frame) -> crate::Result<PlanReport> {
    let plan = Plan::for_frame(frame);
    let batches = plan.light_batches(ctx, frame);
    super::limits::check(ctx, frame, &batches)?;
    let cull = plan.culling(frame);
    let shaders = shader_variants(ctx, frame, &plan)
        .into_iter()
        .map(|v| (v.label, v.defines))
        .collect();
    let decisions = decide(frame, &plan, cull.as_ref(), &batches);
    let culling_why = decisions
        .iter()
        .find(|d| d.pass == super::passes::PassId::Culling)
        .map_or_else(String::new, |d| d.why.clone());
    let passes = decisions
        .into_iter()
        .map(|d| (d.pass.name().to_string(), d.runs, d.why))
        .collect();
    let [pf, nf, hf] = formats(&frame.knobs);
    let color = plan.color_attachment().then_some(("color", COLOR_FORMAT));
    let attachments = [
        Some(("position", pf)),
        Some(("normal", nf)),
        Some(("ids", IDS_FORMAT)),
        color,
        Some(("depth", DEPTH_FORMAT)),
        Some(("output", hf)),
        // The culling pass's images exist (full size) only where the frame culls.
        cull.map(|_| ("cluster", CLUSTER_FORMAT)),
        cull.map(|_| ("bound", BOUND_FORMAT)),
    ]
    .into_iter()
    .flatten()
    .map(|(n, f)| {
        let b = bytes_of(f);
        (n.to_string(), format!("{f:?}"), b)
    })
    .collect();
    let budget = cull.map(|_| budget_promise(frame.light_budget));
    Ok(PlanReport {
        plan,
        passes,
        attachments,
        gbuffer_bytes_per_pixel: plan.gbuffer_bytes_per_pixel(&frame.knobs),
        culling: culling_why,
        culling_mode: cull.map_or("none", |c| c.culling.name()).to_string(),
        budget,
        shaders,
        left_out: {
            let mut l = plan.left_out();
            if cull.is_none() && plan.per_fragment {
                l.push("brute force (the culling choice): no culling pass, no cluster and bound images (20 B/px)".into());
            }
            l
        },
    })
}

/// A culling budget as a scene sets it, and what it promises per pixel and channel.
#[cfg(feature = "lab")]
fn budget_promise(b: crate::settings::LightBudget) -> String {
    use crate::settings::LightBudget;
    let p = crate::math::plain;
    match b {
        b if b.is_exact() => {
            "light_error = 0: drops only lights that contribute exactly nothing".into()
        }
        LightBudget::Error(e) => format!(
            "light_error = {}: what culling drops or approximates is certified at most {} per \
             pixel and channel",
            p(e),
            p(e)
        ),
        LightBudget::Relative(e, r) => format!(
            "light_error = {}, light_error_relative = {}: certified at most max({}, {} x the \
             pixel's certified lower bound) per pixel and channel",
            p(e),
            p(r),
            p(e),
            p(r)
        ),
        LightBudget::Cutoff(t) => format!(
            "light_cutoff = {}: the anchors' rule, each light dropped where its own bound over a \
             tile is below {}; nothing is promised in advance (the bound of what it dropped is \
             still certified per pixel: render --bound, check)",
            p(t),
            p(t)
        ),
    }
}

#[cfg(feature = "lab")]
impl PlanReport {
    /// The plan a `max_error` planner made: culling's reason names it where the planner
    /// (not the scene or the command line) chose the culling.
    pub fn planned_by(&mut self, max_error: &str, culling_explicit: bool) {
        if culling_explicit {
            return;
        }
        let culling = self
            .passes
            .iter()
            .find(|p| p.0 == "culling")
            .is_some_and(|p| p.1);
        let why = format!(
            "{} (chosen by max_error {max_error})",
            if culling {
                self.culling_mode.as_str()
            } else {
                "none"
            }
        );
        for p in &mut self.passes {
            if p.0 == "culling" {
                p.2 = why.clone();
            }
        }
        self.culling = why;
    }

    pub fn to_json(&self) -> serde_json::Value {
        let pairs = |d: &[(String, String)]| {
            d.iter()
                .map(|(k, v)| (k.clone(), json!(v)))
                .collect::<serde_json::Map<_, _>>()
        };
        json!({
            "plan": self.plan,
            "passes": self.passes.iter().map(|(n, r, w)| json!({"pass": n, "runs": r, "why": w})).collect::<Vec<_>>(),
            "attachments": self.attachments.iter().map(|(n, f, b)| json!({"attachment": n, "format": f, "bytes_per_pixel": b})).collect::<Vec<_>>(),
            "gbuffer_bytes_per_pixel": self.gbuffer_bytes_per_pixel,
            "culling": self.culling,
            "budget": self.budget,
            "shaders": self.shaders.iter().map(|(n, d)| json!({"shader": n, "defines": pairs(d)})).collect::<Vec<_>>(),
            "left_out": self.left_out,
        })
    }

    /// The text `plan` prints.
    pub fn to_text(&self) -> String {
        let mut s = String::from("passes:\n");
        for (n, runs, why) in &self.passes {
            let mark = if *runs { "runs   " } else { "skipped" };
            s.push_str(&format!("  {n:<9} {mark}  {why}\n"));
        }
        s.push_str(&format!(
            "attachments ({} bytes per pixel of G-buffer, position to depth; then the images \
             the lighting and culling passes write):\n",
            self.gbuffer_bytes_per_pixel
        ));
        for (n, f, b) in &self.attachments {
            s.push_str(&format!("  {n:<9} {f:<22} {b:>2} B/px\n"));
        }
        if !self.plan.lighting_pass {
            s.push_str(
                "  (the output is the raster pass's colour attachment 3: no lighting pass)\n",
            );
        }
        s.push_str(&format!("culling: {}\n", self.culling));
        if let Some(b) = &self.budget {
            s.push_str(&format!("budget: {b}\n"));
        }
        s.push_str("left out:\n");
        if self.left_out.is_empty() {
            s.push_str("  (nothing: the scene uses every feature the plan can leave out)\n");
        }
        for r in &self.left_out {
            s.push_str(&format!("  - {r}\n"));
        }
        s.push_str("shaders and their defines:\n");
        for (n, d) in &self.shaders {
            let d: Vec<String> = d
                .iter()
                .filter(|(k, _)| !glsl_defines().iter().any(|(c, _)| c == k))
                .map(|(k, v)| format!("{k}={v}"))
                .collect();
            s.push_str(&format!("  {n}: {}\n", d.join(" ")));
        }
        s
    }
}
