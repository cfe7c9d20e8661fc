//! `bench --many-lights`: brute force against culling, in one run, on a documented scene family.
//!
//! The family ([`scene`]): a square floor whose side grows with the light count so that there
//! are always [`DENSITY`] lights per unit area, a sphere and a torus near the origin, seeded
//! point lights 0.1 to 1 above the floor (diffuse 0.02-0.08, specular 0.02-0.05, attenuation
//! `[1, 0, 1]`, no ambient term), one fixed camera, 640x360. The spot variant aims every light
//! straight down with a 15-degree cone (exponent 4).
//!
//! Per light count it renders brute force (`culling = "none"`) and the culled configurations,
//! each once, and measures every culled image against the exact f64 sum
//! at `sample` seeded pixels (`check --sample`). Brute force beyond `brute_max_evals`
//! light-pixel evaluations is not run: its time is extrapolated from the measured per-evaluation
//! rate of the largest brute-force run of the same variant (`brute_extrapolated: true`).

use std::path::Path;

use serde::Serialize;

use crate::check::{compare_sampled, sample_mask, CheckSettings};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::render::{RenderOptions, RenderOutput};
use crate::renderer::Renderer;
use crate::scene::{parse_scene, Culling, LightBudget, Scene};
use crate::vk::Context;

/// Lights per unit of floor area.
pub const DENSITY: f64 = 25.0;

/// One measured configuration.
#[derive(Clone, Debug, Serialize)]
pub struct ManyLightsCase {
    pub lights: u32,
    /// "point" or "spot".
    pub variant: &'static str,
    pub culling: &'static str,
    pub light_error: Option<f64>,
    pub light_cutoff: Option<f64>,
    pub cull_ms: f64,
    pub shade_ms: f64,
    /// Whole frame on the GPU (first to last timestamp).
    pub frame_ms: f64,
    /// Brute force's frame time for the same scene (measured or extrapolated).
    pub brute_ms: f64,
    pub brute_extrapolated: bool,
    /// brute_ms / frame_ms.
    pub speedup: f64,
    pub lights_per_pixel_mean: f64,
    pub lights_per_pixel_max: u64,
    pub bound_max: f64,
    /// Largest |gpu - exact| over the sampled pixels (per channel).
    pub measured_max_abs_error: f64,
    /// Sampled pixels where the error exceeded tolerance + bound (must be 0).
    pub bound_violations: u64,
    pub sampled_pixels: u64,
}

/// The scene of `lights` lights ("point" or "spot").
pub fn scene(lights: u32, variant: &str) -> Result<Scene> {
    let half = ((lights as f64 / DENSITY).sqrt() / 2.0).max(3.0);
    let spot = if variant == "spot" {
        "direction = [0, -1, 0]\ncutoff_deg = 15\nexponent = 4\n"
    } else {
        ""
    };
    let text = format!(
        r#"
[render]
width = 640
height = 360

[camera]
position = [0, 4, 9]
target = [0, 0, 0]
fov_deg = 50
far = 1000

[[material]]
name = "floor"
ka = 0.1
kd = 0.6
ks = 0.3
shininess = 16

[[material]]
name = "a"
ka = 0.1
kd = [0.7, 0.5, 0.4]
ks = 0.6
shininess = 48

[[light_cloud]]
count = {lights}
seed = 5
type = "{variant}"
bounds_min = [{lo}, 0.1, {lo}]
bounds_max = [{half}, 1.0, {half}]
ambient = [0, 0]
diffuse = [0.02, 0.08]
specular = [0.02, 0.05]
attenuation = [1, 0, 1]
{spot}
[[object]]
primitive = "plane"
material = "floor"
scale = {half}

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 1, 0]

[[object]]
primitive = "torus"
material = "a"
translate = [2.5, 0.6, 1]
scale = 0.8
"#,
        lo = -half,
    );
    parse_scene(&text, "many-lights bench scene", Path::new("."))
}

/// The configurations measured per light count and variant.
fn configurations(variant: &str, lights: u32) -> Vec<(Culling, LightBudget)> {
    let tau = 1.0 / 256.0;
    if variant == "spot" {
        return vec![(Culling::Tiled, LightBudget::Error(0.0))];
    }
    let mut c = vec![
        (Culling::Tiled, LightBudget::Cutoff(tau)),
        (Culling::Clustered, LightBudget::Cutoff(tau)),
    ];
    // A certified budget keeps nearly every light of this family (the far field): run it
    // only where brute force itself is affordable.
    if lights <= 10_000 {
        c.push((Culling::Tiled, LightBudget::Error(tau)));
    }
    c
}

fn frame_ms(out: &RenderOutput) -> (f64, f64, f64) {
    out.timings.as_ref().map_or((0.0, 0.0, 0.0), |t| {
        (t.frame_ms, t.cull_ms, t.lighting_ms.iter().sum())
    })
}

/// Render `scene` once through `r`. No warm-up frame: the times are GPU timestamps, which
/// leave out shader compilation, and the frames are long (seconds) next to any cold start.
fn measure(ctx: &Context, r: &mut Renderer, scene: &Scene) -> Result<(Frame, RenderOutput)> {
    scene.validate("many-lights bench scene")?;
    let frame = Frame::new(scene);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let out = r.render_frame(ctx, &frame, &options)?;
    Ok((frame, out))
}

/// Run the benchmark for each of `counts` (point lights, then the spot variant), measuring
/// errors at `sample` pixels; `progress` gets a line per finished case.
pub fn run(
    ctx: &Context,
    counts: &[u32],
    sample: u32,
    brute_max_evals: u64,
    mut progress: impl FnMut(&ManyLightsCase),
) -> Result<Vec<ManyLightsCase>> {
    if counts.is_empty() {
        return Err(Error::Invalid(
            "--counts needs at least one light count".into(),
        ));
    }
    let mut r = Renderer::new(ctx)?;
    let result = (|| {
        let mut cases = Vec::new();
        for variant in ["point", "spot"] {
            // ms per light-pixel evaluation of the largest brute-force run so far
            let mut rate: Option<f64> = None;
            for &n in counts {
                let base = scene(n, variant)?;
                let mut brute = base.clone();
                brute.render.culling = Culling::None;
                // Brute force evaluates every light at every per-fragment-lit pixel: run it,
                // or (past the cap, with a rate measured) extrapolate from the first culled
                // render's lit pixels, which are the same pixels.
                let evals = |out: &RenderOutput| {
                    out.gbuffer.as_ref().map_or(0, |g| g.lit_pixels()).max(1) * n as u64
                };
                let pixels = (brute.render.width * brute.render.height) as u64;
                let extrapolate = rate.filter(|_| n as u64 * pixels > brute_max_evals);
                let mut brute_ms = None;
                if extrapolate.is_none() {
                    let (_, out) = measure(ctx, &mut r, &brute)?;
                    let ms = frame_ms(&out).0;
                    rate = Some(ms / evals(&out) as f64);
                    brute_ms = Some(ms);
                }
                for (culling, budget) in configurations(variant, n) {
                    let mut s = base.clone();
                    s.render.culling = culling;
                    s.render.light_budget = budget;
                    let (frame, out) = measure(ctx, &mut r, &s)?;
                    let brute_ms = *brute_ms
                        .get_or_insert_with(|| extrapolate.unwrap_or(0.0) * evals(&out) as f64);
                    let mask = sample_mask(&out, sample);
                    let report =
                        compare_sampled(&frame, &out, &CheckSettings::for_frame(&frame), &mask);
                    let (ms, cull, shade) = frame_ms(&out);
                    let (light_error, light_cutoff) = match budget {
                        LightBudget::Error(e) => (Some(e), None),
                        LightBudget::Cutoff(t) => (None, Some(t)),
                    };
                    let c = ManyLightsCase {
                        lights: n,
                        variant: if variant == "spot" { "spot" } else { "point" },
                        culling: culling.name(),
                        light_error,
                        light_cutoff,
                        cull_ms: cull,
                        shade_ms: shade,
                        frame_ms: ms,
                        brute_ms,
                        brute_extrapolated: extrapolate.is_some(),
                        speedup: brute_ms / ms,
                        lights_per_pixel_mean: report.culling.lights_per_pixel_mean,
                        lights_per_pixel_max: report.culling.lights_per_pixel_max,
                        bound_max: report.culling.bound_max,
                        measured_max_abs_error: report.end_to_end.max_abs_error,
                        bound_violations: report.culling.bound_violations,
                        sampled_pixels: report.sampled.unwrap_or(0),
                    };
                    progress(&c);
                    cases.push(c);
                }
            }
        }
        Ok(cases)
    })();
    r.destroy(ctx);
    result
}
