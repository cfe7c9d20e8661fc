//! `bench --specialization`: each scene of a documented set rendered by the general pipeline
//! (everything compiled in, `specialize = false`) and by its plan ([`crate::plan`]), in the
//! same run, through one renderer, timed in alternating rounds.
//!
//! The set (docs/plans.md): the built-in scene; a
//! point-light-only many-light scene (the lighting benchmark's wall under 1,024 point lights
//! sharing one attenuation); a directional-only scene; a one-material scene; a Gouraud-only
//! scene (the last three are the built-in geometry with the lights, materials or shading
//! changed).

use glam::DVec3;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::plan::Plan;
use crate::renderer::Renderer;
use crate::renderer::{RenderOptions, RenderOutput};
use crate::scene::{builtin_scene, Light, LightColor, Scene, ShadingModel};
use crate::vk::Context;

/// One scene of the set, by name.
pub fn scenes() -> Vec<(&'static str, Scene)> {
    let builtin = builtin_scene();
    let mut directional = builtin.clone();
    directional.lights = vec![
        Light::Directional {
            direction: DVec3::new(-0.4, -1.0, -0.3).normalize(),
            color: LightColor {
                ambient: DVec3::splat(0.05),
                diffuse: DVec3::new(0.8, 0.75, 0.7),
                specular: DVec3::splat(0.6),
            },
        },
        Light::Directional {
            direction: DVec3::new(0.7, -0.5, 0.2).normalize(),
            color: LightColor {
                ambient: DVec3::ZERO,
                diffuse: DVec3::new(0.2, 0.25, 0.4),
                specular: DVec3::splat(0.2),
            },
        },
    ];
    let mut one_material = builtin.clone();
    one_material.materials.truncate(1);
    for o in &mut one_material.objects {
        o.material = 0;
    }
    let mut gouraud = builtin.clone();
    for o in &mut gouraud.objects {
        o.shading = ShadingModel::Gouraud;
    }
    vec![
        ("built-in", builtin),
        (
            "point lights (1024)",
            crate::tools::bench::bench_scene(1024, 640, 360),
        ),
        ("directional only", directional),
        ("one material", one_material),
        ("Gouraud only", gouraud),
    ]
}

/// One pipeline's measurements on one scene.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PipelineRun {
    /// Median over the rounds, ms: first to last timestamp of the frame.
    pub frame_ms: f64,
    /// Median GPU time of G-buffer + culling + lighting, ms.
    pub gpu_ms: f64,
    pub gbuffer_ms: f64,
    pub cull_ms: f64,
    pub lighting_ms: f64,
    pub gbuffer_bytes_per_pixel: u32,
    /// Bytes of SPIR-V of the shaders this pipeline runs.
    pub spirv_bytes: usize,
}

/// One scene: both pipelines, the plan's speedup and the largest difference of the images.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SpecializationCase {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub lights: usize,
    pub general: PipelineRun,
    pub planned: PipelineRun,
    /// general gpu_ms / planned gpu_ms.
    pub speedup: f64,
    /// Largest |general - planned| of any pixel and channel.
    pub max_abs_diff: f64,
    /// What the plan left out.
    pub left_out: Vec<String>,
}

fn median(v: Vec<f64>) -> f64 {
    crate::metrics::Spread::of(v).median
}

/// SPIR-V bytes of the shaders `frame` runs with `plan` (culling variants included).
fn spirv_bytes(ctx: &Context, frame: &Frame, plan: &Plan) -> Result<usize> {
    let mut bytes = 0;
    for v in crate::plan::shader_variants(ctx, frame, plan) {
        bytes += 4 * crate::vk::shader::compile(v.file, &v.defines)?.len();
    }
    Ok(bytes)
}

/// Run the set: per scene, a warm-up of each pipeline, then `rounds` alternating timed renders.
pub fn run(
    ctx: &Context,
    rounds: u32,
    mut progress: impl FnMut(&str),
) -> Result<Vec<SpecializationCase>> {
    if rounds == 0 {
        return Err(Error::Invalid("--repeats must be at least 1".into()));
    }
    let mut r = Renderer::new(ctx)?;
    let out = (|| {
        let mut cases = Vec::new();
        for (name, scene) in scenes() {
            progress(name);
            scene.validate(name)?;
            let mut general = scene.clone();
            general.render.specialize = false;
            let frames = [Frame::new(&general), Frame::new(&scene)];
            let mut images: Vec<RenderOutput> = Vec::new();
            for f in &frames {
                images.push(r.render_frame(ctx, f, &RenderOptions::default())?);
            }
            let mut t: [[Vec<f64>; 5]; 2] = Default::default();
            for _ in 0..rounds {
                for (k, f) in frames.iter().enumerate() {
                    let o = r.render_frame(ctx, f, &RenderOptions::default())?;
                    if let Some(tm) = &o.timings {
                        let v = [
                            tm.frame_ms,
                            tm.image_ms(),
                            tm.gbuffer_ms,
                            tm.cull_ms,
                            tm.lighting_total_ms(),
                        ];
                        for (acc, x) in t[k].iter_mut().zip(v) {
                            acc.push(x);
                        }
                    }
                }
            }
            let mut runs = Vec::new();
            for (k, f) in frames.iter().enumerate() {
                let plan = Plan::for_frame(f);
                let [frame_ms, gpu_ms, gbuffer_ms, cull_ms, lighting_ms] =
                    std::mem::take(&mut t[k]).map(median);
                runs.push(PipelineRun {
                    frame_ms,
                    gpu_ms,
                    gbuffer_ms,
                    cull_ms,
                    lighting_ms,
                    gbuffer_bytes_per_pixel: plan.gbuffer_bytes_per_pixel(&f.knobs),
                    spirv_bytes: spirv_bytes(ctx, f, &plan)?,
                });
            }
            let max_abs_diff = images[0]
                .hdr
                .iter()
                .zip(&images[1].hdr)
                .flat_map(|(a, b)| (0..3).map(move |c| (a[c] as f64 - b[c] as f64).abs()))
                .fold(0.0, f64::max);
            let planned = runs.pop().unwrap_or_default();
            let general = runs.pop().unwrap_or_default();
            cases.push(SpecializationCase {
                scene: name.to_string(),
                width: frames[1].width,
                height: frames[1].height,
                lights: frames[1].lights.len(),
                speedup: general.gpu_ms / planned.gpu_ms,
                general,
                planned,
                max_abs_diff,
                left_out: Plan::for_frame(&frames[1]).left_out(),
            });
        }
        Ok(cases)
    })();
    r.destroy(ctx);
    out
}

/// The Markdown table `bench specialization` prints: each scene's general pipeline, then its
/// plan with the speedup and the largest difference between the two images.
pub fn table(cases: &[SpecializationCase]) -> String {
    let mut s = String::from(
        "| scene | lights | pipeline | frame ms | GPU ms | gbuffer | cull | lighting | G-buffer B/px | SPIR-V bytes | speedup | max abs diff |\n\
         |---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for c in cases {
        for (name, p) in [("general", &c.general), ("plan", &c.planned)] {
            let (speedup, diff) = if name == "plan" {
                (
                    format!("{:.2}x", c.speedup),
                    format!("{:.1e}", c.max_abs_diff),
                )
            } else {
                (String::new(), String::new())
            };
            s.push_str(&format!(
                "| {} | {} | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {} | {speedup} | {diff} |\n",
                c.scene,
                c.lights,
                p.frame_ms,
                p.gpu_ms,
                p.gbuffer_ms,
                p.cull_ms,
                p.lighting_ms,
                p.gbuffer_bytes_per_pixel,
                p.spirv_bytes
            ));
        }
    }
    s
}
