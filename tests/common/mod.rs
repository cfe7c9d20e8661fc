//! Shared helpers for the lavapipe tests: open a validated device, check a scene against the
//! reference, and insist that the validation layer stayed silent and nothing leaked.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use deferred_phong::check::{check, CheckReport};
use deferred_phong::renderer::{render, RenderOptions, RenderOutput};
use deferred_phong::scene::{parse_scene, Scene};
use deferred_phong::vk::{Context, ContextOptions};

pub fn ctx() -> Context {
    Context::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .expect("a Vulkan device with VK_LAYER_KHRONOS_validation (lavapipe in CI)")
}

/// After the last render: no live allocations, then tear the device down and demand that the
/// validation layer said nothing, during the renders or about objects left at teardown.
pub fn assert_clean(ctx: Context) {
    let live = ctx.live_allocations();
    assert!(live.is_empty(), "allocations left alive: {live:?}");
    let msgs = ctx.finish();
    assert!(
        msgs.is_empty(),
        "validation layer said:\n{}",
        msgs.join("\n")
    );
}

pub fn scenes_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes"))
}

pub fn parse(text: &str) -> Scene {
    parse_scene(text, "test scene", scenes_dir()).unwrap_or_else(|e| panic!("{e}"))
}

/// A small test scene: camera, two materials, then `body` (lights and objects).
pub fn scene(render_extra: &str, body: &str) -> Scene {
    parse(&format!(
        r#"
[render]
width = 64
height = 48
{render_extra}

[camera]
position = [0.3, 1.2, 4.5]
target = [0, 0.2, 0]
fov_deg = 40
near = 0.1
far = 30

[[material]]
name = "a"
ka = [0.2, 0.15, 0.1]
kd = [0.6, 0.5, 0.4]
ks = [0.7, 0.7, 0.8]
shininess = 50

[[material]]
name = "b"
ka = 0.1
kd = [0.2, 0.5, 0.7]
ks = 0.4
shininess = 12

{body}
"#
    ))
}

/// `cloud` (a `[[light_cloud]]` table, or any lights) with a directional and an ambient light
/// over a floor, a Phong sphere and a Gouraud torus: per-fragment and vertex-lit pixels.
pub fn floor_sphere_torus(cloud: &str) -> Scene {
    scene(
        "",
        &format!(
            r#"
{cloud}

[[light]]
type = "directional"
direction = [0.3, -1, -0.2]
diffuse = 0.3
specular = 0.3

[[light]]
type = "ambient"
intensity = 0.05

[[object]]
primitive = "plane"
material = "b"
scale = 4

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.5, 0]
scale = 0.5

[[object]]
primitive = "torus"
material = "a"
shading = "gouraud"
translate = [1.2, 0.3, 0.4]
scale = 0.4
"#
        ),
    )
}

/// Check, print the report (visible with --nocapture), and demand a pass on a clean device.
pub fn check_passes(s: &Scene) -> CheckReport {
    let ctx = ctx();
    let report = check(&ctx, s).unwrap_or_else(|e| panic!("{e}"));
    println!("{}", report.to_json());
    assert!(report.pass, "check failed: {}", report.to_json());
    // A check over almost nothing proves nothing.
    assert!(
        report.end_to_end.pixels_compared > 1000,
        "too few pixels compared"
    );
    assert_clean(ctx);
    report
}

pub fn render_image(s: &Scene) -> RenderOutput {
    let ctx = ctx();
    let out = render(&ctx, s, &RenderOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_clean(ctx);
    out
}

/// Mean absolute difference of two images' RGB.
pub fn mean_diff(a: &RenderOutput, b: &RenderOutput) -> f64 {
    let sum: f64 = a
        .hdr
        .iter()
        .zip(&b.hdr)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs() as f64).sum::<f64>())
        .sum();
    sum / (3 * a.hdr.len()) as f64
}

pub fn max_channel(a: &RenderOutput) -> f32 {
    a.hdr
        .iter()
        .flat_map(|p| p[..3].iter().copied())
        .fold(0.0, f32::max)
}

/// The built `deferred-phong` binary.
pub fn cli() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_deferred-phong"))
}

/// A fresh folder under the system temp dir, removed when dropped.
pub fn temp_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("dp-{tag}-"))
        .tempdir()
        .unwrap()
}

/// The largest relative difference between two images, per channel (relative to the second,
/// floored at 1e-3).
pub fn max_rel_diff(a: &RenderOutput, b: &RenderOutput) -> f64 {
    a.hdr
        .iter()
        .zip(&b.hdr)
        .flat_map(|(p, q)| {
            (0..3).map(move |c| (p[c] - q[c]).abs() as f64 / q[c].abs().max(1e-3) as f64)
        })
        .fold(0.0, f64::max)
}

/// One test of the binary at a time while the guard lives: for binaries whose every test
/// keeps both cores busy (lavapipe's rasterizer threads and rayon's pool), where two at
/// once only contend (measured on two cores: tests/culling.rs 100 s two at a time, 61 s one
/// at a time; tests/stress.rs 33 s against 21 s), and for those that time the device
/// (tests/max_error.rs: a plan must not measure another test's load). A test that panicked
/// holding it leaves it usable.
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// A compute pipeline of GLSL `source` (entry `main`) on `layout`, for the tests that pin a
/// driver fact with a shader of their own (tests/driver_loop_limit.rs,
/// tests/lavapipe_stale_descriptor.rs).
pub fn compute_pipeline(
    ctx: &Context,
    layout: &deferred_phong::vk::descriptors::PassLayout,
    file: &str,
    source: &str,
) -> ash::vk::Pipeline {
    use ash::vk;
    let spirv = deferred_phong::vk::shader::compile_source(file, source, &[]).unwrap();
    let info = vk::ShaderModuleCreateInfo::default().code(&spirv);
    // SAFETY: SPIR-V from glslang; the module goes once the pipeline exists.
    unsafe {
        let module = ctx.device().create_shader_module(&info, None).unwrap();
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.pipeline_layout);
        let p = ctx
            .device()
            .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
            .unwrap()[0];
        ctx.device().destroy_shader_module(module, None);
        p
    }
}

/// Record one 1x1x1 dispatch of `pipeline` with `layout`'s set into the recording `cmd`.
pub fn record_dispatch(
    ctx: &Context,
    cmd: ash::vk::CommandBuffer,
    pipeline: ash::vk::Pipeline,
    layout: &deferred_phong::vk::descriptors::PassLayout,
) {
    use ash::vk;
    // SAFETY: `cmd` is recording; the pipeline and set are live.
    unsafe {
        ctx.device()
            .cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
        ctx.device().cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            layout.pipeline_layout,
            0,
            &[layout.set],
            &[],
        );
        ctx.device().cmd_dispatch(cmd, 1, 1, 1);
    }
}
