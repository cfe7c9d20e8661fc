//! The lighting-pass benchmark: light-fragment evaluations per second on the GPU against a
//! plain CPU loop of the same formula, measured in the same run.
//!
//! The scene is a plane filling the view, lit per fragment (Phong shading, Blinn-Phong
//! specular) by `n` point lights from a seeded cloud. The GPU time is the fastest of
//! `repeats` lighting passes from timestamp queries (the raster pass is excluded); the CPU
//! time is the fastest of `repeats` runs of an f32 loop over the GPU's own G-buffer, one pixel
//! per rayon task, both cores busy.

use std::sync::Arc;
use std::time::Instant;

use glam::{DMat4, DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::renderer::{render_frame, RenderOptions};
use crate::scene::*;
use crate::vk::Context;

/// One measured case.
#[derive(Clone, Debug, Serialize)]
pub struct BenchCase {
    pub lights: u32,
    pub width: u32,
    pub height: u32,
    /// Light-fragment evaluations in one pass: lit pixels x lights.
    pub evaluations: u64,
    pub gpu_ms: f64,
    pub cpu_ms: f64,
    pub gpu_evals_per_s: f64,
    pub cpu_evals_per_s: f64,
    /// GPU throughput / CPU throughput.
    pub gpu_over_cpu: f64,
    /// Largest relative difference between the GPU and CPU images (a sanity check).
    pub max_rel_diff: f64,
    pub light_batches: u32,
    /// Every light had its own L_a and L_s (`--varied-intensities`), else they shared them.
    pub varied_intensities: bool,
    /// What the frame's plan left out (`deferred-phong plan`'s list).
    pub left_out: Vec<String>,
}

/// The benchmark scene: a 2x2 plane facing the camera, filling the image.
pub fn bench_scene(lights: u32, width: u32, height: u32) -> Scene {
    bench_scene_with(lights, width, height, false)
}

/// [`bench_scene`]; `varied`: each light its own L_a and L_s (else all share them, and
/// differ in position and L_d only).
pub fn bench_scene_with(lights: u32, width: u32, height: u32, varied: bool) -> Scene {
    let mut rng = crate::rng::SeededRng::new(0x2545_F491_4F6C_DD1D);
    let mut next = || rng.unit();
    let n = lights as f64;
    let lights = (0..lights)
        .map(|_| Light::Point {
            position: DVec3::new(2.0 * next() - 1.0, 2.0 * next() - 1.0, 0.05 + 0.5 * next()),
            color: LightColor {
                diffuse: DVec3::new(next(), next(), next()) / n,
                ambient: match varied {
                    true => DVec3::new(next(), next(), next()) * 0.02,
                    false => DVec3::splat(0.01),
                },
                specular: match varied {
                    true => DVec3::new(next(), next(), next()) * (2.0 / n),
                    false => DVec3::splat(1.0 / n),
                },
            },
            attenuation: Attenuation {
                a: 4.0,
                b: 0.5,
                c: 1.0,
                range: None,
            },
        })
        .collect();
    Scene {
        render: RenderSettings {
            width,
            height,
            specular: SpecularModel::Blinn,
            interpolation: Interpolation::Perspective,
            background: DVec3::ZERO,
            culling: Culling::None,
            light_budget: LightBudget::default(),
            knobs: Default::default(),
            specialize: true,
            max_error: None,
            max_error_planned: false,
            explicit: Default::default(),
        },
        camera: Camera {
            position: DVec3::new(0.0, 0.0, 1.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            fov_deg: 60.0,
            near: 0.01,
            far: 10.0,
        },
        materials: vec![Material {
            name: "bench".into(),
            ka: DVec3::splat(0.1),
            kd: DVec3::splat(0.6),
            ks: DVec3::splat(0.4),
            shininess: 32.0,
        }],
        lights,
        clouds: Vec::new(),
        objects: vec![Object {
            name: "wall".into(),
            mesh: Arc::new(primitives::plane(1)),
            material: 0,
            shading: ShadingModel::Phong,
            normals: NormalWeighting::Angle,
            // The plane faces +Y; turn it to face +Z and stretch it past the view.
            transform: DMat4::from_rotation_x(std::f64::consts::FRAC_PI_2)
                * DMat4::from_scale(DVec3::new(2.0, 1.0, 2.0)),
        }],
        animation: None,
    }
}

/// The CPU baseline: the same point-light Blinn-Phong loop in f32, per pixel, on all cores.
fn cpu_lighting(frame: &Frame, positions: &[[f32; 4]], normals: &[[f32; 4]], out: &mut [Vec3]) {
    struct L {
        p: Vec3,
        a: Vec3,
        d: Vec3,
        s: Vec3,
        att: [f32; 3],
    }
    let lights: Vec<L> = frame
        .lights
        .iter()
        .filter_map(|l| match l {
            Light::Point {
                position,
                color,
                attenuation: t,
            } => Some(L {
                p: position.as_vec3(),
                a: color.ambient.as_vec3(),
                d: color.diffuse.as_vec3(),
                s: color.specular.as_vec3(),
                att: [t.a as f32, t.b as f32, t.c as f32],
            }),
            // The bench scene has point lights only (`bench_scene`).
            Light::Ambient { .. } | Light::Spot { .. } | Light::Directional { .. } => None,
        })
        .collect();
    let m = &frame.materials[0];
    let (ka, kd, ks, alpha) = (
        m.ka.as_vec3(),
        m.kd.as_vec3(),
        m.ks.as_vec3(),
        m.shininess as f32,
    );
    out.par_iter_mut().enumerate().for_each(|(i, o)| {
        let p = Vec3::from_slice(&positions[i][..3]);
        let n = Vec3::from_slice(&normals[i][..3]).normalize_or_zero();
        let v = (-p).normalize_or_zero();
        let mut sum = Vec3::ZERO;
        for l in &lights {
            let to = l.p - p;
            let d = to.length();
            let dir = if d > 0.0 { to / d } else { Vec3::ZERO };
            let att = 1.0 / (l.att[0] * d * d + l.att[1] * d + l.att[2]).max(1e-30);
            let nl = n.dot(dir);
            let nh = n.dot((dir + v).normalize_or_zero());
            let spec = if nl > 0.0 && nh > 0.0 {
                nh.powf(alpha)
            } else {
                0.0
            };
            sum += att * (ka * l.a + kd * nl.max(0.0) * l.d + ks * spec * l.s);
        }
        *o = sum;
    });
}

/// Measure one case.
pub fn run_case(
    ctx: &Context,
    lights: u32,
    width: u32,
    height: u32,
    repeats: u32,
    varied: bool,
) -> Result<BenchCase> {
    let scene = bench_scene_with(lights, width, height, varied);
    scene.validate("benchmark scene")?;
    let frame = Frame::new(&scene);
    // The first repeat is the warm-up (JIT, caches); timing takes the fastest of the rest.
    let out = render_frame(
        ctx,
        &frame,
        &RenderOptions {
            read_gbuffer: true,
            lighting_repeats: repeats + 1,
        },
    )?;
    let t = out
        .timings
        .as_ref()
        .ok_or_else(|| Error::Limit("this device has no timestamp queries".into()))?;
    let gpu_ms = t.lighting_ms[1..]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let g = out
        .gbuffer
        .as_ref()
        .ok_or_else(|| Error::Invalid("no G-buffer".into()))?;
    let lit = g.ids.iter().filter(|i| i[0] != 0).count() as u64;
    let mut cpu = vec![Vec3::ZERO; g.position.len()];
    let mut cpu_ms = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        cpu_lighting(&frame, &g.position, &g.normal, &mut cpu);
        cpu_ms = cpu_ms.min(t0.elapsed().as_secs_f64() * 1e3);
    }
    let mut max_rel = 0.0f64;
    for (i, (c, gp)) in cpu.iter().zip(&out.hdr).enumerate() {
        if g.ids[i][0] == 0 {
            continue;
        }
        for k in 0..3 {
            let r = (c[k] - gp[k]).abs() as f64 / (c[k].abs() as f64).max(1e-6);
            max_rel = max_rel.max(r);
        }
    }
    let evaluations = lit * lights as u64;
    let per_s = |ms: f64| evaluations as f64 / (ms * 1e-3);
    Ok(BenchCase {
        lights,
        width,
        height,
        evaluations,
        gpu_ms,
        cpu_ms,
        gpu_evals_per_s: per_s(gpu_ms),
        cpu_evals_per_s: per_s(cpu_ms),
        gpu_over_cpu: per_s(gpu_ms) / per_s(cpu_ms),
        max_rel_diff: max_rel,
        light_batches: out.report.batches.count,
        varied_intensities: varied,
        left_out: crate::plan::Plan::for_frame(&frame).left_out(),
    })
}

/// Image size for `lights` lights: 1280x720, shrunk (keeping 16:9) so one pass stays under
/// about `max_evals` light-fragment evaluations.
pub fn case_size(lights: u32, max_evals: u64) -> (u32, u32) {
    let full = 1280u64 * 720;
    let pixels = full.min(max_evals / lights.max(1) as u64).max(16 * 9);
    let scale = (pixels as f64 / full as f64).sqrt();
    let w = ((1280.0 * scale) as u32).max(16);
    (w, (w * 9 / 16).max(9))
}

impl BenchCase {
    /// The Markdown header of [`BenchCase::row`]'s table.
    pub const HEADER: &'static str = "| lights | image | GPU ms | CPU ms | GPU evals/s | CPU evals/s | GPU/CPU |\n|---:|---|---:|---:|---:|---:|---:|";

    /// This case as a row of the table `bench lighting` prints.
    pub fn row(&self) -> String {
        format!(
            "| {} | {}x{} | {:.2} | {:.2} | {:.1} M | {:.1} M | {:.2} |",
            self.lights,
            self.width,
            self.height,
            self.gpu_ms,
            self.cpu_ms,
            self.gpu_evals_per_s / 1e6,
            self.cpu_evals_per_s / 1e6,
            self.gpu_over_cpu
        )
    }
}
