//! `bench --many-lights`: brute force against culling, in one run, on a documented scene family.
//!
//! The family ([`scene`]): a square floor whose side grows with the light count so that there
//! are always [`DENSITY`] lights per unit area, a sphere and a torus near the origin, seeded
//! point lights 0.1 to 1 above the floor (diffuse 0.02-0.08, specular 0.02-0.05, attenuation
//! `[1, 0, 1]`, no ambient term), one fixed camera, 640x360. The spot variant aims every light
//! straight down with a 15-degree cone (exponent 4). The range variant gives every point light
//! the window `range = RANGE` (the anchors' workloads: Forward+ and clustered shading papers
//! light scenes of 1,024 to 100,000+ lights of finite radius), culled exactly by range.
//!
//! Per light count it renders brute force (`culling = "none"`) and the culled configurations,
//! each once, and measures every culled image against the exact f64 sum
//! at `sample` seeded pixels (`check --sample`). Brute force beyond `brute_max_evals`
//! light-pixel evaluations is not run: its time is extrapolated from the measured per-evaluation
//! rate of the largest brute-force run of the same variant (`brute_extrapolated: true`).

use std::path::Path;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::check::{compare_sampled, sample_mask, CheckSettings};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::lighting::shade;
use crate::renderer::Renderer;
use crate::renderer::{RenderOptions, RenderOutput};
use crate::scene::{parse_scene, Culling, Light, LightBudget, Material, Scene};
use crate::tools::specular_floor::{left_out_within, specular_floor, FloorSummary};
use crate::vk::Context;

/// Lights per unit of floor area.
pub const DENSITY: f64 = 25.0;

/// The range of the range variant's lights: about pi R^2 DENSITY = 79 lights reach a floor
/// point, whatever the count, as in the published setups, where a light's radius is fixed and
/// the scene grows with the count.
pub const RANGE: f64 = 1.0;

/// The sampled tiles the specular floor is measured at (each costs lights x 64 exact
/// evaluations: 6.4 s a tile at a million lights on two cores).
pub const FLOOR_TILES: usize = 16;

/// The variants, in the order `run` measures them.
pub const VARIANTS: [&str; 3] = ["point", "spot", "range"];

/// One measured configuration.
#[derive(Clone, Debug, Serialize)]
pub struct ManyLightsCase {
    pub lights: u32,
    /// "point", "spot" or "range".
    pub variant: &'static str,
    /// Which of [`RULES`] this row measured.
    pub rule: &'static str,
    pub culling: &'static str,
    pub light_error: Option<f64>,
    pub light_error_relative: Option<f64>,
    pub light_cutoff: Option<f64>,
    /// The certified budget could replace far lights by each tile's expansion.
    pub far_field: bool,
    /// Level 2 walked the light hierarchy (`light_tree`), its host build time, the far nodes
    /// per level-2 record (mean), the records whose walk fell back to every light, and the
    /// size of a light cut (mean over the records that took one: nodes left out whole, leaves
    /// opened, whose 32 lights each were tested one by one).
    pub light_tree: bool,
    /// Each pixel walked the hierarchy itself (`pixel_cut`; docs/many-lights.md, "Per-pixel
    /// cut"): no tile cut, and `light_tree`'s cut sizes are 0.
    pub pixel_cut: bool,
    pub tree_ms: Option<f64>,
    pub far_nodes_per_tile_mean: Option<f64>,
    pub tree_fallback_tiles: Option<u64>,
    pub cut_nodes_per_tile_mean: Option<f64>,
    pub opened_leaves_per_tile_mean: Option<f64>,
    /// Device bytes: the light buffer, the hierarchy, and the light lists the frame wrote.
    pub light_buffer_bytes: u64,
    pub tree_bytes: u64,
    pub list_bytes: u64,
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
    /// What a culling unit one pixel wide would keep under the same rule and bound, at the
    /// sampled pixels ([`lights_needed`]): how far tiles are from the floor of this bound.
    pub lights_needed_per_pixel_mean: f64,
    pub lights_needed_per_pixel_max: u64,
    /// The certified rows with tiles (an absolute `light_error`): the lights a tile's list
    /// must hold whatever leaves out the rest, where each light left out is certified by its
    /// own bound, one value per tile ([`crate::tools::specular_floor`]), mean and max over
    /// up to [`FLOOR_TILES`] sampled tiles. `lights / mean` bounds the lighting's speedup.
    pub specular_floor_per_tile_mean: Option<f64>,
    pub specular_floor_per_tile_max: Option<u64>,
    pub bound_max: f64,
    /// Largest |gpu - exact| over the sampled pixels (per channel).
    pub measured_max_abs_error: f64,
    /// Sampled pixels where the error exceeded tolerance + bound (must be 0).
    pub bound_violations: u64,
    pub sampled_pixels: u64,
}

/// The scene of `lights` lights of `variant` (one of [`VARIANTS`]).
pub fn scene(lights: u32, variant: &str) -> Result<Scene> {
    let half = ((lights as f64 / DENSITY).sqrt() / 2.0).max(3.0);
    let (kind, extra) = match variant {
        "point" => ("point", String::new()),
        "spot" => (
            "spot",
            "direction = [0, -1, 0]\ncutoff_deg = 15\nexponent = 4\n".into(),
        ),
        "range" => ("point", format!("range = {RANGE}\n")),
        v => {
            return Err(Error::Invalid(format!(
                "many-lights variant `{v}`: expected one of {}",
                VARIANTS.join(", ")
            )))
        }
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
type = "{kind}"
bounds_min = [{lo}, 0.1, {lo}]
bounds_max = [{half}, 1.0, {half}]
ambient = [0, 0]
diffuse = [0.02, 0.08]
specular = [0.02, 0.05]
attenuation = [1, 0, 1]
{extra}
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

/// The rules `--rules` picks from (each variant measures some of them: `configurations`):
/// a cutoff tiled, clustered and through the light tree; exact culling the same three ways
/// (spot and range variants); a certified `light_error` with the far field, without it,
/// through the light tree (one cut per tile), and per pixel (`pixel_cut`); and the certified
/// budget with a relative 2%.
pub const RULES: [&str; 11] = [
    "cutoff",
    "cutoff-clustered",
    "cutoff-tree",
    "exact",
    "exact-clustered",
    "exact-tree",
    "certified",
    "certified-no-far",
    "certified-tree",
    "certified-pixel",
    "relative",
];

/// One configuration a variant measures: its name in [`RULES`], culling, budget, far field,
/// light tree, per-pixel cut.
type Configuration = (&'static str, Culling, LightBudget, bool, bool, bool);

/// The configurations measured per light count and variant.
fn configurations(variant: &str) -> Vec<Configuration> {
    use Culling::{Clustered, Tiled};
    let tau = 1.0 / 256.0;
    let exact = LightBudget::Error(0.0);
    match variant {
        "spot" => return vec![("exact", Tiled, exact, true, false, false)],
        // exact: every light beyond its range is exactly 0 (through the light hierarchy:
        // whole nodes beyond their range go at once)
        "range" => {
            return vec![
                ("exact", Tiled, exact, true, false, false),
                ("exact-clustered", Clustered, exact, true, false, false),
                ("exact-tree", Tiled, exact, true, true, false),
            ]
        }
        _ => {}
    }
    let (cutoff, certified) = (LightBudget::Cutoff(tau), LightBudget::Error(tau));
    // Every rule at every count (issue 31: the table shows error against run time for each),
    // brute force extrapolated past `--brute-max-evals`: the cutoff three ways, a certified
    // budget with the far field and without (dropping alone keeps nearly every light of this
    // family), the light hierarchy against the flat far field (the `light_tree` knob), its cut
    // per pixel instead of per tile (`pixel_cut`), and lightcuts' 2% (Weber's law), certified,
    // with the absolute 1/256 as its floor.
    vec![
        ("cutoff", Tiled, cutoff, true, false, false),
        ("cutoff-clustered", Clustered, cutoff, true, false, false),
        ("cutoff-tree", Tiled, cutoff, true, true, false),
        ("certified", Tiled, certified, true, false, false),
        ("certified-no-far", Tiled, certified, false, false, false),
        ("certified-tree", Tiled, certified, true, true, false),
        ("certified-pixel", Tiled, certified, true, true, true),
        (
            "relative",
            Tiled,
            LightBudget::Relative(tau, 0.02),
            true,
            false,
            false,
        ),
    ]
}

/// The lights a culling unit of one pixel would keep under `budget`: at a single surface point
/// (`p`, unit normal `n`, material `m`, view space) the culling bound of a light is its exact
/// contribution (largest channel, f64), so this counts the lights that contribute at least the
/// cutoff there (or, for a budget, all but the smallest whose sum fits). Ambient lights are
/// folded (not counted), directional ones always kept.
pub fn lights_needed(frame: &Frame, p: DVec3, n: DVec3, m: &Material, budget: LightBudget) -> u64 {
    let mut kept = 0u64;
    let mut droppable: Vec<f64> = Vec::new();
    // A relative budget: max(E, R * the pixel's exact value, its smallest channel).
    let budget = match budget {
        LightBudget::Relative(e, r) => {
            let value = shade(&frame.lights, m, p, n, frame.specular).min_element();
            LightBudget::Error(e.max(r * value))
        }
        b => b,
    };
    for l in &frame.lights {
        match l {
            Light::Ambient { .. } => continue,
            Light::Directional { .. } => {
                kept += 1;
                continue;
            }
            Light::Point { .. } | Light::Spot { .. } => {}
        }
        let bound = shade(std::slice::from_ref(l), m, p, n, frame.specular).max_element();
        match budget {
            LightBudget::Cutoff(t) if bound < t => {}
            LightBudget::Error(_) if bound == 0.0 => {}
            LightBudget::Error(e) if e > 0.0 => droppable.push(bound),
            _ => kept += 1,
        }
    }
    if let LightBudget::Error(e) = budget {
        kept += (droppable.len() - left_out_within(&mut droppable, e)) as u64;
    }
    kept
}

/// [`lights_needed`] at the `mask`ed pixels of `out`: (mean, max).
fn needed_at(frame: &Frame, out: &RenderOutput, mask: &[bool], budget: LightBudget) -> (f64, u64) {
    let Some(g) = out.gbuffer.as_ref() else {
        return (0.0, 0);
    };
    let v3 = |a: [f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let counts: Vec<u64> = (0..mask.len())
        .into_par_iter()
        .filter(|&i| mask[i] && g.lit_per_fragment(i))
        .map(|i| {
            let m = &frame.materials[(g.ids[i][2] as usize).min(frame.materials.len() - 1)];
            let n = v3(g.normal[i]).normalize_or_zero();
            lights_needed(frame, v3(g.position[i]), n, m, budget)
        })
        .collect();
    let max = counts.iter().copied().max().unwrap_or(0);
    (
        counts.iter().sum::<u64>() as f64 / counts.len().max(1) as f64,
        max,
    )
}

/// The specular floor of an absolute `light_error` per tile (not the per-pixel cut, `pixel`)
/// at the sampled tiles of `out`, measured once per budget in `cache`: it depends on the scene
/// and the budget, not the rule.
fn floor_of(
    cache: &mut Vec<(u64, Option<FloorSummary>)>,
    frame: &Frame,
    out: &RenderOutput,
    mask: &[bool],
    budget: LightBudget,
    pixel: bool,
) -> Option<FloorSummary> {
    let e = match budget {
        LightBudget::Error(e) if e > 0.0 && !pixel => e,
        _ => return None,
    };
    if let Some(f) = cache.iter().find(|f| f.0 == e.to_bits()) {
        return f.1;
    }
    let tile = out.report.culling.map_or(1, |c| c.tile_px.1);
    let f = specular_floor(frame, out, mask, tile, e, FLOOR_TILES);
    cache.push((e.to_bits(), f));
    f
}

fn frame_ms(out: &RenderOutput) -> (f64, f64, f64) {
    out.timings.as_ref().map_or((0.0, 0.0, 0.0), |t| {
        (t.frame_ms, t.cull_ms, t.lighting_ms.iter().sum())
    })
}

/// Render `scene` once through `r`. Call [`warm_up`] first: llvmpipe compiles a compute
/// shader at its first dispatch, inside the timestamps (900 ms for the culling pass).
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

/// Render `scene` once at 64x36, so that `measure` finds every shader it runs compiled.
fn warm_up(ctx: &Context, r: &mut Renderer, scene: &Scene) -> Result<()> {
    let mut small = scene.clone();
    small.render.width = 64;
    small.render.height = 36;
    measure(ctx, r, &small).map(|_| ())
}

/// Run the benchmark for each of `counts` and `variants` (of [`VARIANTS`], in that order)
/// and each of `rules` a variant measures (of [`RULES`]; empty: all), at `size` (`None`: the
/// family's 640x360), measuring errors at `sample` pixels; `progress` gets a line per finished
/// case.
#[allow(clippy::too_many_arguments)]
pub fn run(
    ctx: &Context,
    counts: &[u32],
    variants: &[String],
    rules: &[String],
    size: Option<(u32, u32)>,
    sample: u32,
    brute_max_evals: u64,
    mut progress: impl FnMut(&ManyLightsCase),
) -> Result<Vec<ManyLightsCase>> {
    if counts.is_empty() {
        return Err(Error::Invalid(
            "--counts needs at least one light count".into(),
        ));
    }
    for v in variants {
        if !VARIANTS.contains(&v.as_str()) {
            return Err(Error::Invalid(format!(
                "--variants: `{v}` is not one of {}",
                VARIANTS.join(", ")
            )));
        }
    }
    for w in rules {
        if !RULES.contains(&w.as_str()) {
            return Err(Error::Invalid(format!(
                "--rules: `{w}` is not one of {}",
                RULES.join(", ")
            )));
        }
    }
    let chosen = |rule: &str| rules.is_empty() || rules.iter().any(|w| w == rule);
    let mut r = Renderer::new(ctx)?;
    let result = (|| {
        let mut cases = Vec::new();
        for variant in VARIANTS
            .into_iter()
            .filter(|v| variants.iter().any(|w| w == v))
        {
            // ms per light-pixel evaluation of the largest brute-force run so far
            let mut rate: Option<f64> = None;
            for &n in counts {
                let mut floors: Vec<(u64, Option<FloorSummary>)> = Vec::new();
                let mut base = scene(n, variant)?;
                if let Some((w, h)) = size {
                    (base.render.width, base.render.height) = (w, h);
                }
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
                    if rate.is_none() {
                        warm_up(ctx, &mut r, &brute)?;
                    }
                    let (_, out) = measure(ctx, &mut r, &brute)?;
                    let ms = frame_ms(&out).0;
                    rate = Some(ms / evals(&out) as f64);
                    brute_ms = Some(ms);
                }
                for (rule, culling, budget, far_field, tree, pixel) in configurations(variant) {
                    if !chosen(rule) {
                        continue;
                    }
                    let mut s = base.clone();
                    s.render.culling = culling;
                    s.render.light_budget = budget;
                    s.render.knobs.far_field = far_field;
                    s.render.knobs.light_tree = tree;
                    s.render.knobs.pixel_cut = pixel;
                    if n == counts[0] {
                        warm_up(ctx, &mut r, &s)?;
                    }
                    let (frame, out) = measure(ctx, &mut r, &s)?;
                    let brute_ms = *brute_ms
                        .get_or_insert_with(|| extrapolate.unwrap_or(0.0) * evals(&out) as f64);
                    let mask = sample_mask(&out, sample);
                    let report =
                        compare_sampled(&frame, &out, &CheckSettings::for_frame(&frame), &mask);
                    let (ms, cull, shade) = frame_ms(&out);
                    let needed = needed_at(&frame, &out, &mask, budget);
                    let floor = floor_of(&mut floors, &frame, &out, &mask, budget, pixel);
                    let (light_error, light_cutoff) = match budget {
                        LightBudget::Error(e) | LightBudget::Relative(e, _) => (Some(e), None),
                        LightBudget::Cutoff(t) => (None, Some(t)),
                    };
                    let c = ManyLightsCase {
                        lights: n,
                        variant,
                        rule,
                        culling: culling.name(),
                        light_error,
                        light_error_relative: (budget.relative() > 0.0)
                            .then_some(budget.relative()),
                        light_cutoff,
                        far_field: far_field && crate::plan::culling::far_field(&frame),
                        light_tree: out.report.tree.is_some(),
                        pixel_cut: crate::plan::culling::pixel_cut(&frame),
                        tree_ms: out.report.tree.map(|t| t.tree_ms),
                        far_nodes_per_tile_mean: out.report.tree.map(|t| t.far_nodes_per_tile_mean),
                        tree_fallback_tiles: out.report.tree.map(|t| t.fallback_tiles),
                        cut_nodes_per_tile_mean: out.report.tree.map(|t| t.cut_nodes_per_tile_mean),
                        opened_leaves_per_tile_mean: out
                            .report
                            .tree
                            .map(|t| t.opened_leaves_per_tile_mean),
                        light_buffer_bytes: out.report.batches.buffer_bytes(),
                        tree_bytes: out.report.tree.map_or(0, |t| t.tree_bytes),
                        list_bytes: 4 * out.report.list_entries,
                        cull_ms: cull,
                        shade_ms: shade,
                        frame_ms: ms,
                        brute_ms,
                        brute_extrapolated: extrapolate.is_some(),
                        speedup: brute_ms / ms,
                        lights_per_pixel_mean: report.culling.lights_per_pixel_mean,
                        lights_per_pixel_max: report.culling.lights_per_pixel_max,
                        lights_needed_per_pixel_mean: needed.0,
                        lights_needed_per_pixel_max: needed.1,
                        specular_floor_per_tile_mean: floor.map(|f| f.mean),
                        specular_floor_per_tile_max: floor.map(|f| f.max),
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

/// The Markdown table `bench many-lights` prints.
pub fn table(cases: &[ManyLightsCase]) -> String {
    let mut s = String::from(
        "| lights | variant | culling | budget | frame ms | cull ms | brute ms | speedup | lights/px mean | max | needed/px mean | specular floor/tile | bound max | measured max err | violations |\n\
         |---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for c in cases {
        let budget = match (c.light_error, c.light_error_relative, c.light_cutoff) {
            (Some(e), Some(r), _) => format!("light_error {e}, relative {r}"),
            (Some(e), None, _) if c.pixel_cut => format!("light_error {e}, per-pixel cut"),
            (Some(e), None, _) if c.light_tree => format!("light_error {e}, light tree"),
            (Some(e), None, _) if c.far_field => format!("light_error {e}"),
            (Some(e), None, _) if e > 0.0 => format!("light_error {e}, no far field"),
            (Some(e), None, _) => format!("light_error {e}"),
            (_, _, Some(t)) if c.light_tree => format!("light_cutoff {t}, light tree"),
            (_, _, Some(t)) => format!("light_cutoff {t}"),
            _ => "-".into(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} | {:.1}{} | {:.1}x | {:.1} | {} | {:.1} | {} | {:.3e} | {:.3e} | {} |\n",
            c.lights,
            c.variant,
            c.culling,
            budget,
            c.frame_ms,
            c.cull_ms,
            c.brute_ms,
            if c.brute_extrapolated { " (extrapolated)" } else { "" },
            c.speedup,
            c.lights_per_pixel_mean,
            c.lights_per_pixel_max,
            c.lights_needed_per_pixel_mean,
            c.specular_floor_per_tile_mean
                .map_or("-".into(), |m| format!("{m:.1}")),
            c.bound_max,
            c.measured_max_abs_error,
            c.bound_violations
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// `--rules` names every configuration some variant measures, and only those.
    #[test]
    fn every_rule_names_one_configuration() {
        let mut named: Vec<&str> = VARIANTS
            .iter()
            .flat_map(|v| configurations(v))
            .map(|c| c.0)
            .collect();
        named.sort_unstable();
        named.dedup();
        let mut rules = RULES.to_vec();
        rules.sort_unstable();
        assert_eq!(named, rules);
    }

    #[test]
    fn lights_needed_follows_the_rule() {
        let frame = Frame::new(&scene(400, "point").unwrap());
        let m = &frame.materials[0];
        // a floor point below the camera's target, normal up (view space)
        let p = frame.objects[0].model_view.transform_point3(DVec3::ZERO);
        let n = frame.objects[0]
            .normal_matrix
            .mul_vec3(DVec3::Y)
            .normalize();
        let all = lights_needed(&frame, p, n, m, LightBudget::Cutoff(0.0));
        assert_eq!(all, 400);
        let none = lights_needed(&frame, p, n, m, LightBudget::Cutoff(1e9));
        assert_eq!(none, 0);
        let cut = lights_needed(&frame, p, n, m, LightBudget::Cutoff(1.0 / 256.0));
        assert!(0 < cut && cut < 400, "{cut}");
        // a budget keeps what it cannot afford to drop, and no more as it loosens
        let tight = lights_needed(&frame, p, n, m, LightBudget::Error(1e-6));
        let loose = lights_needed(&frame, p, n, m, LightBudget::Error(1e-1));
        assert!(loose <= tight && tight <= 400, "{loose} {tight}");
        assert_eq!(lights_needed(&frame, p, n, m, LightBudget::Error(1e9)), 0);
    }
}
