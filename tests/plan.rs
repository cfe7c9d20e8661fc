//! Plans: a specialized pipeline renders what the general one renders (within f32 rounding)
//! on every scene of `bench --specialization`'s set, and leaves out what it says it does.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::*;

use deferred_phong::frame::Frame;
use deferred_phong::plan::{report, Plan};
use deferred_phong::renderer::{render, RenderOptions};
use deferred_phong::tools::specialization::scenes;

#[test]
fn planned_and_general_images_agree_on_every_scene_of_the_set() {
    let ctx = ctx();
    // Beside the set: the built-in scene without its spot lights keeps ambient, point and
    // directional lights (the type branch) in compact 64-byte records.
    let mut no_spots = deferred_phong::scene::builtin_scene();
    no_spots
        .lights
        .retain(|l| !matches!(l, deferred_phong::scene::Light::Spot { .. }));
    let no_spots_plan = Plan::for_frame(&Frame::new(&no_spots));
    assert!(no_spots_plan.compact_lights && no_spots_plan.lights.directional);
    let extra = [("built-in without spots", no_spots)];
    for (name, mut s) in scenes().into_iter().chain(extra) {
        // Small images: the point-light scene keeps its 1,024 lights.
        s.render.width = 96;
        s.render.height = 54;
        let mut general = s.clone();
        general.render.specialize = false;
        let opts = RenderOptions::default();
        let a = render(&ctx, &general, &opts).unwrap();
        let b = render(&ctx, &s, &opts).unwrap();
        let mut worst = 0.0f64;
        for (p, q) in a.hdr.iter().zip(&b.hdr) {
            for c in 0..3 {
                let (x, y) = (p[c] as f64, q[c] as f64);
                worst = worst.max((x - y).abs() / x.abs().max(1e-3));
            }
        }
        // f32 rounding: the folded shininess is computed by squaring instead of pow
        // (about alpha ulps), everything else in the same order.
        assert!(
            worst <= 1e-5,
            "{name}: planned differs from general by {worst} (relative)"
        );
        let plan = Plan::for_frame(&Frame::new(&s));
        assert!(plan.specialized, "{name}");
    }
    assert_clean(ctx);
}

#[test]
fn the_plan_says_what_it_leaves_out_and_the_shaders_get_it() {
    let ctx = ctx();
    let by_name = |n: &str| scenes().into_iter().find(|(k, _)| *k == n).unwrap().1;
    let point = report(&ctx, &Frame::new(&by_name("point lights (1024)"))).unwrap();
    let has = |r: &deferred_phong::plan::PlanReport, what: &str| {
        r.left_out.iter().any(|l| l.contains(what))
    };
    assert!(has(&point, "no spot lights") && has(&point, "one light type"));
    assert!(has(&point, "every material has shininess 32"));
    assert!(has(&point, "vertex-stage lighting compiled out"));
    let lighting = &point
        .shaders
        .iter()
        .find(|(n, _)| n == "lighting.comp")
        .unwrap()
        .1;
    let get = |k: &str| {
        lighting
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(get("HAS_SPOT"), Some("0"));
    assert_eq!(get("SHININESS_INT"), Some("32"));
    assert_eq!(get("ATTENUATION_FOLDED"), Some("1"));

    let gouraud = report(&ctx, &Frame::new(&by_name("Gouraud only"))).unwrap();
    assert!(has(&gouraud, "no Phong object"));
    assert!(has(&gouraud, "no lighting pass"));
    for pass in ["culling", "lighting"] {
        assert!(gouraud.passes.iter().any(|(n, runs, _)| n == pass && !runs));
    }
    // The output image takes the colour attachment's place: 16 bytes per pixel less.
    assert_eq!(gouraud.gbuffer_bytes_per_pixel + 16, 60);
    assert!(!gouraud.attachments.iter().any(|(n, _, _)| n == "color"));
    assert!(gouraud.to_text().contains("colour attachment 3"));
    // No lighting pass, no lighting shader in the list.
    assert!(!gouraud.shaders.iter().any(|(n, _)| n == "lighting.comp"));

    let builtin = report(&ctx, &Frame::new(&by_name("built-in"))).unwrap();
    assert!(!has(&builtin, "no spot lights"));
    let text = builtin.to_text();
    assert!(text.contains("passes:") && text.contains("lighting.comp:"));
    assert_clean(ctx);
}

/// `plan` refuses what `render` refuses, with the same line (plan::limits).
#[test]
fn the_plan_refuses_what_the_renderer_refuses() {
    let ctx = ctx();
    let mut s = by_name_scene("Gouraud only");
    let one = s.lights[1].clone();
    s.lights.resize(70_000, one);
    let frame = Frame::new(&s);
    let planned = report(&ctx, &frame).map(|_| ()).unwrap_err().to_string();
    let rendered = deferred_phong::renderer::render_frame(
        &ctx,
        &frame,
        &deferred_phong::renderer::RenderOptions::default(),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(planned.contains("at most 65535"), "{planned}");
    assert_eq!(planned, rendered);
    assert_clean(ctx);
}

fn by_name_scene(n: &str) -> deferred_phong::scene::Scene {
    scenes().into_iter().find(|(k, _)| *k == n).unwrap().1
}

#[test]
fn the_plan_decides_for_every_pass_the_renderer_runs() {
    let ctx = ctx();
    let r = deferred_phong::renderer::Renderer::new(&ctx).unwrap();
    // A pass added to the renderer without its id in plan::passes::PassId fails here.
    let ids = deferred_phong::plan::passes::PassId::ALL.map(|p| p.name());
    assert_eq!(r.pass_names(), ids);
    r.destroy(&ctx);
    assert_clean(ctx);
}
