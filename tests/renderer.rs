//! The persistent renderer: frames after the first compile and allocate nothing, every frame
//! still matches the f64 reference, targets are reused or grown as the size asks, and a new
//! shader variant is built once and then cached.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ash::vk;

use common::{assert_clean, ctx, scene};
use deferred_phong::check::{compare, CheckSettings};
use deferred_phong::frame::Frame;
use deferred_phong::renderer::Renderer;
use deferred_phong::renderer::{render, RenderOptions};
use deferred_phong::scene::{Light, Scene, ShadingModel, SpecularModel};

const LIT: &str = r#"
[animation]
frames = 3
orbit_deg = 12
light_radius = 0.7
seed = 5

[[light]]
type = "ambient"
intensity = 0.05

[[light]]
type = "point"
position = [-1.5, 2.5, 2]
diffuse = [0.9, 0.8, 0.7]
attenuation = [0.02, 0.1, 1]

[[light]]
type = "spot"
position = [1, 3, 1]
direction = [-0.2, -1, -0.3]
cutoff_deg = 35
exponent = 4

[[object]]
primitive = "sphere"
material = "a"
translate = [-0.6, 0.4, 0]
scale = 0.6

[[object]]
primitive = "torus"
material = "b"
shading = "gouraud"
translate = [0.8, 0.3, 0]
scale = 0.5

[[object]]
primitive = "plane"
material = "b"
scale = 3
"#;

fn lit_scene() -> Scene {
    scene("", LIT)
}

fn with_gbuffer() -> RenderOptions {
    RenderOptions {
        read_gbuffer: true,
        ..Default::default()
    }
}

fn light_positions(s: &Scene) -> Vec<glam::DVec3> {
    s.lights
        .iter()
        .filter_map(|l| match l {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(*position),
            _ => None,
        })
        .collect()
}

#[test]
fn three_frames_with_moving_lights_match_the_reference_and_reuse_everything() {
    let ctx = ctx();
    let s = lit_scene();
    let mut r = Renderer::new(&ctx).unwrap();
    let mut after_first = None;
    let mut images = Vec::new();
    for k in 0..3 {
        let sk = s.at_frame(k);
        if k > 0 {
            assert_ne!(light_positions(&sk), light_positions(&s.at_frame(k - 1)));
        }
        let frame = Frame::new(&sk);
        let out = r.render_frame(&ctx, &frame, &with_gbuffer()).unwrap();
        let report = compare(&frame, &out, &CheckSettings::for_frame(&frame));
        assert!(report.pass, "frame {k}: {}", report.to_json());
        assert!(report.end_to_end.pixels_compared > 1000);
        let now = (
            r.stats().shader_compiles,
            ctx.allocation_count(),
            ctx.device_bytes(),
        );
        match after_first {
            None => {
                assert!(
                    now.0 > 0 && now.1 > 0,
                    "the first frame compiles and allocates"
                );
                after_first = Some(now);
            }
            Some(first) => assert_eq!(now, first, "frame {k} compiled or allocated"),
        }
        if k > 0 {
            // Only the changed streams went up: frame constants, objects (camera), lights.
            let uploaded = r.stats().bytes_uploaded_last;
            assert!(
                uploaded > 0 && uploaded < 16 * 1024,
                "{uploaded} bytes uploaded"
            );
        }
        images.push(out.hdr);
    }
    assert_ne!(images[0], images[1], "moving lights must change the image");
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn an_updated_frame_keeps_geometry_on_the_gpu_until_it_changes() {
    let ctx = ctx();
    let mut s = lit_scene();
    let mut frame = Frame::new(&s);
    let mut r = Renderer::new(&ctx).unwrap();
    r.render_frame(&ctx, &frame, &with_gbuffer()).unwrap();
    // Moved camera and lights: only frame constants, objects and lights go up.
    frame.update(&s.at_frame(1));
    let out = r.render_frame(&ctx, &frame, &with_gbuffer()).unwrap();
    let small = r.stats().bytes_uploaded_last;
    assert!(small > 0 && small < 2048, "{small} bytes uploaded");
    assert!(compare(&frame, &out, &CheckSettings::for_frame(&frame)).pass);
    // A shading change rebuilds that object's vertices: they are uploaded and still right.
    assert_ne!(s.objects[0].shading, ShadingModel::Flat);
    s.objects[0].shading = ShadingModel::Flat;
    frame.update(&s.at_frame(1));
    let out = r.render_frame(&ctx, &frame, &with_gbuffer()).unwrap();
    assert!(r.stats().bytes_uploaded_last > 10 * small);
    let report = compare(&frame, &out, &CheckSettings::for_frame(&frame));
    assert!(report.pass, "{}", report.to_json());
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn an_unchanged_frame_uploads_nothing_and_renders_the_same_image() {
    let ctx = ctx();
    let frame = Frame::new(&lit_scene());
    let mut r = Renderer::new(&ctx).unwrap();
    let a = r
        .render_frame(&ctx, &frame, &RenderOptions::default())
        .unwrap();
    let b = r
        .render_frame(&ctx, &frame, &RenderOptions::default())
        .unwrap();
    assert_eq!(r.stats().bytes_uploaded_last, 0);
    assert_eq!(a.hdr, b.hdr);
    assert_eq!(r.stats().frames, 2);
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn smaller_frames_reuse_the_targets_and_larger_ones_grow_them() {
    let ctx = ctx();
    let mut s = lit_scene();
    let mut r = Renderer::new(&ctx).unwrap();
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    let allocs = ctx.allocation_count();
    s.render.width = 40;
    s.render.height = 30;
    let small = r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(
        ctx.allocation_count(),
        allocs,
        "a smaller frame reallocated"
    );
    assert_eq!((small.width, small.height, small.hdr.len()), (40, 30, 1200));
    // The same pixels as a renderer made for exactly this size.
    let fresh = render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(small.hdr, fresh.hdr);
    let allocs = ctx.allocation_count();
    s.render.width = 100;
    let big = r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert!(
        ctx.allocation_count() > allocs,
        "a wider frame must grow the targets"
    );
    assert_eq!(big.hdr.len(), 100 * 30);
    // A host whose window shrank lets the larger images go: less device memory, and the next
    // frame's images are made at its size and render the same pixels.
    // (Culling fixed: `auto` may choose differently from frame to frame, and culling has
    // images of its own.)
    s.render.culling = deferred_phong::settings::Culling::None;
    s.render.width = 100;
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    let bytes = ctx.device_bytes();
    let smaller = vk::Extent2D {
        width: 40,
        height: 30,
    };
    r.fit_targets(&ctx, smaller).unwrap();
    assert!(
        ctx.device_bytes() < bytes,
        "fit_targets kept the large images"
    );
    s.render.width = 40;
    let refit = r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    let exact = render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(refit.hdr, exact.hdr);
    let allocs = ctx.allocation_count();
    r.fit_targets(&ctx, smaller).unwrap();
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(
        ctx.allocation_count(),
        allocs,
        "targets that fit were let go"
    );
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn a_new_shader_variant_is_built_once_then_cached() {
    let ctx = ctx();
    let mut s = lit_scene();
    let mut r = Renderer::new(&ctx).unwrap();
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    let blinn = r.stats();
    s.render.specular = SpecularModel::Phong;
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    let phong = r.stats();
    assert!(phong.shader_compiles > blinn.shader_compiles);
    assert!(phong.pipelines_built > blinn.pipelines_built);
    s.render.specular = SpecularModel::Blinn;
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(r.stats().shader_compiles, phong.shader_compiles);
    assert_eq!(r.stats().pipelines_built, phong.pipelines_built);
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn a_renderer_refuses_another_device() {
    let a = ctx();
    let b = ctx();
    let mut r = Renderer::new(&a).unwrap();
    let e = r
        .render(&b, &lit_scene(), &RenderOptions::default())
        .unwrap_err();
    assert!(e.to_string().contains("another device"), "{e}");
    r.destroy(&a);
    assert_clean(a);
    assert_clean(b);
}

#[test]
fn a_hand_edited_frame_with_bad_indices_is_an_error_and_the_renderer_recovers() {
    let ctx = ctx();
    let good = Frame::new(&lit_scene());
    let mut r = Renderer::new(&ctx).unwrap();
    let mut bad = good.clone();
    bad.objects[0].material = 99;
    let e = r
        .render_frame(&ctx, &bad, &RenderOptions::default())
        .unwrap_err();
    assert!(e.to_string().contains("material"), "{e}");
    let mut bad = good.clone();
    let mut t = (*bad.objects[1].triangles).clone();
    t[0][0] = 1_000_000;
    bad.objects[1].triangles = std::sync::Arc::new(t);
    let e = r
        .render_frame(&ctx, &bad, &RenderOptions::default())
        .unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    // The failed frames staged nothing that sticks: a good frame renders right.
    let out = r.render_frame(&ctx, &good, &with_gbuffer()).unwrap();
    assert!(compare(&good, &out, &CheckSettings::for_frame(&good)).pass);
    r.destroy(&ctx);
    assert_clean(ctx);
}

#[test]
fn values_that_leave_f32_only_in_view_space_are_an_error() {
    // Each position fits f32, but the camera sits 3e38 away from the object the other way:
    // the model-view translation is about 6e38.
    let ctx = ctx();
    let mut s = lit_scene();
    s.camera.position = glam::DVec3::new(0.0, 0.0, 3e38);
    s.camera.target = glam::DVec3::ZERO;
    s.objects[0].transform =
        glam::DMat4::from_translation(glam::DVec3::new(0.0, 0.0, -3e38)) * s.objects[0].transform;
    let mut r = Renderer::new(&ctx).unwrap();
    let e = r.render(&ctx, &s, &RenderOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("object[0]") && e.to_string().contains("f32"),
        "{e}"
    );
    r.destroy(&ctx);
    assert_clean(ctx);
}

/// The core does not plan: a scene's `max_error` is refused, with the command that plans it,
/// on every path a host has (a scene, a frame, a recorded frame), and nothing is left behind;
/// once planned (the planner's `Choice::apply`, or a host that set the knobs and says so) it
/// renders.
#[test]
fn an_unplanned_max_error_is_refused_on_every_path() {
    let ctx = ctx();
    let mut s = lit_scene();
    s.render.max_error = Some(deferred_phong::settings::MaxError::Srgb(8));
    let mut r = Renderer::new(&ctx).unwrap();
    let says = |e: deferred_phong::Error| {
        let m = e.to_string();
        assert!(
            m.contains("max_error = 8bit") && m.contains("deferred-phong plan"),
            "{m}"
        );
    };
    says(r.render(&ctx, &s, &RenderOptions::default()).unwrap_err());
    says(render(&ctx, &s, &RenderOptions::default()).unwrap_err());
    says(
        r.render_frame(&ctx, &Frame::new(&s), &RenderOptions::default())
            .unwrap_err(),
    );
    assert_eq!(r.stats().frames, 0, "a refused frame is no frame");
    s.render.max_error_planned = true;
    r.render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert_eq!(r.stats().frames, 1);
    r.destroy(&ctx);
    assert_clean(ctx);
}

/// A host animating a value the plan folds into the shaders (the one light's colour, the one
/// material's shininess) through one frame sequence (`Frame::update`) compiles for the first
/// change and then never again: the renderer stops folding what changes, and every frame
/// still matches the reference. A frame of another sequence is planned afresh.
#[test]
fn a_folded_value_that_changes_is_loaded_instead_of_compiled_per_frame() {
    const ONE: &str = r#"
[[light]]
type = "point"
position = [-1.5, 2.5, 2]
diffuse = [0.9, 0.8, 0.7]
attenuation = [0.02, 0.1, 1]

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.4, 0]

[[object]]
primitive = "plane"
material = "a"
scale = 3
"#;
    let ctx = ctx();
    let mut s = scene("", ONE);
    let mut r = Renderer::new(&ctx).unwrap();
    let mut compiles = Vec::new();
    let mut frame = Frame::new(&s);
    for k in 0..5 {
        if let Light::Point { color, .. } = &mut s.lights[0] {
            color.diffuse = glam::DVec3::splat(0.5 + 0.1 * k as f64);
        }
        s.materials[0].shininess = 20.0 + k as f64;
        frame.update(&s);
        let out = r.render_frame(&ctx, &frame, &with_gbuffer()).unwrap();
        assert!(
            compare(&frame, &out, &CheckSettings::for_frame(&frame)).pass,
            "frame {k}"
        );
        compiles.push(r.stats().shader_compiles);
    }
    // Frame 0 folds both; frame 1 sees them change and compiles once more without them.
    assert_eq!(compiles[1], 2 * compiles[0], "{compiles:?}");
    assert!(
        compiles[2..].iter().all(|&c| c == compiles[1]),
        "{compiles:?}"
    );
    // A new sequence folds its values again: frame 0's variants, from the cache.
    s.materials[0].shininess = 20.0;
    if let Light::Point { color, .. } = &mut s.lights[0] {
        color.diffuse = glam::DVec3::splat(0.5);
    }
    r.render_frame(&ctx, &Frame::new(&s), &with_gbuffer())
        .unwrap();
    assert_eq!(r.stats().shader_compiles, compiles[1], "{compiles:?}");
    r.destroy(&ctx);
    assert_clean(ctx);
}

/// The storage-buffer light path (`light_buffer = "storage"`, a GPU's; lavapipe's `auto` is
/// the uniform path) sums the same lights in the same order: with hdr = f32 the image is the
/// uniform path's bit for bit, over 1,500 lights (three uniform batches, one storage dispatch,
/// Phong and Gouraud pixels), and `check` passes. With hdr = f16 the one dispatch rounds
/// once where two batches rounded twice: `check` holds it too.
#[test]
fn the_storage_light_path_is_the_uniform_path_bit_for_bit() {
    let cloud = r#"
[[light_cloud]]
count = 1500
seed = 3
bounds_min = [-3, 0.2, -3]
bounds_max = [3, 1.5, 3]
ambient = [0, 0]
"#;
    let with = |extra: &str| {
        let mut s = common::floor_sphere_torus(cloud);
        for a in extra.split_whitespace() {
            deferred_phong::settings::apply(&mut s.render, a).unwrap();
        }
        s
    };
    let ctx = ctx();
    let mut r = Renderer::new(&ctx).unwrap();
    let mut image = |s: &Scene| {
        let f = Frame::new(s);
        let out = r.render_frame(&ctx, &f, &RenderOptions::default()).unwrap();
        (out.report.batches, out.hdr)
    };
    let (ub, uniform) = image(&with("light_buffer=uniform culling=none"));
    let (sb, storage) = image(&with("light_buffer=storage culling=none"));
    assert!(!ub.storage && sb.storage);
    assert!(ub.brute_dispatches().1 >= 2, "{ub:?}");
    assert_eq!(sb.brute_dispatches().1, 1, "{sb:?}");
    assert!(
        uniform
            .iter()
            .map(|p| p[0].to_bits())
            .collect::<std::collections::HashSet<_>>()
            .len()
            > 64
    );
    assert!(uniform == storage, "the storage path's image differs");
    r.destroy(&ctx);
    assert_clean(ctx);
    for extra in [
        "light_buffer=storage culling=none",
        "light_buffer=storage culling=none hdr=f16",
    ] {
        common::check_passes(&with(extra));
    }
}
