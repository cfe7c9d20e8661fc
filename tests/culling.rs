//! Light culling on lavapipe: tiled and clustered, held against brute force and the f64
//! reference; the certified bound is never below the measured error, a budget is honoured,
//! exact culling changes nothing, and a tile holding every light drops none.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{check, CheckOptions, CheckReport, Checker};

/// `check` through one reference per exact image: the scenes a test checks differ in
/// their culling, budget and far field, not in the image they approximate.
fn checked(checker: &mut Checker, ctx: &deferred_phong::vk::Context, s: &Scene) -> CheckReport {
    checker.check(ctx, s, &CheckOptions::default()).unwrap()
}
use deferred_phong::renderer::{render, RenderOptions, RenderOutput};
use deferred_phong::scene::{Culling, LightBudget, Scene};

/// A floor with a sphere and a torus under `lights` seeded point (or spot) lights.
fn many(lights: u32, kind: &str) -> Scene {
    let extra = if kind == "spot" {
        "direction = [0, -1, 0]\ncutoff_deg = 12\nexponent = 8\n"
    } else {
        ""
    };
    scene(
        "",
        &format!(
            r#"
[[light_cloud]]
count = {lights}
seed = 11
type = "{kind}"
bounds_min = [-4, 0.1, -4]
bounds_max = [4, 0.8, 3]
ambient = [0, 0]
diffuse = [0.02, 0.06]
specular = [0.01, 0.04]
attenuation = [4, 0, 1]
{extra}
[[light]]
type = "directional"
direction = [0.3, -1, -0.2]
diffuse = 0.1
specular = 0.05

[[light]]
type = "ambient"
intensity = 0.05

[[object]]
primitive = "plane"
material = "b"
scale = 5

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.5, 0]
scale = 0.5

[[object]]
primitive = "torus"
material = "a"
translate = [1.2, 0.3, 0.4]
scale = 0.4
"#
        ),
    )
}

fn with(mut s: Scene, culling: Culling, budget: LightBudget) -> Scene {
    s.render.culling = culling;
    s.render.light_budget = budget;
    s
}

/// A cutoff-1/256 tiled render of `lights` point lights (with the G-buffer read back), its
/// frame, and a mask of `n` sampled lit pixels.
fn tiled_cutoff_sampled(
    ctx: &deferred_phong::vk::Context,
    lights: u32,
    n: u32,
) -> (deferred_phong::frame::Frame, RenderOutput, Vec<bool>) {
    use deferred_phong::check::sample_mask;
    use deferred_phong::renderer::render_frame;
    let mut s = with(
        many(lights, "point"),
        Culling::Tiled,
        LightBudget::Cutoff(1.0 / 256.0),
    );
    // One row of super tiles (64 pixels) is all the case needs.
    s.render.width = 48;
    s.render.height = 32;
    let frame = deferred_phong::frame::Frame::new(&s);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let out = render_frame(ctx, &frame, &options).unwrap();
    let mask = sample_mask(&out, n);
    (frame, out, mask)
}

#[test]
fn culled_images_pass_check_and_the_bound_covers_the_error() {
    let _one = one_at_a_time();
    use deferred_phong::scene::SpecularModel;
    let ctx = ctx();
    let mut checker = Checker::default();
    // Both specular models: the bound's specular factor has a cone argument for each.
    for (culling, specular) in [
        (Culling::Tiled, SpecularModel::Phong),
        (Culling::Clustered, SpecularModel::Phong),
        (Culling::Tiled, SpecularModel::Blinn),
    ] {
        for budget in [
            LightBudget::Cutoff(1.0 / 256.0),
            LightBudget::Error(1.0 / 256.0),
        ] {
            let mut s = with(many(300, "point"), culling, budget);
            s.render.specular = specular;
            let r = checked(&mut checker, &ctx, &s);
            let c = &r.culling;
            println!("{culling:?} {specular:?} {budget:?}: {}", r.to_json());
            assert!(
                r.pass,
                "{culling:?} {specular:?} {budget:?}: {}",
                r.to_json()
            );
            assert_eq!(c.culling, culling.name());
            assert_eq!(c.bound_violations, 0);
            // Something was dropped (else this proves nothing) ...
            assert!(c.lights_per_pixel_mean < 300.0, "{}", r.to_json());
            // ... and the bound covers what that cost.
            assert!(
                r.end_to_end.max_abs_error <= c.bound_max + 1e-3,
                "{}",
                r.to_json()
            );
            // The verdict says what it rests on: the budget and its bound against f32's.
            let summary = r.summary();
            let budget_text = match budget {
                LightBudget::Cutoff(_) => "light_cutoff = 1/256",
                _ => "light_error = 1/256",
            };
            let want = format!(
                "culling's certified bound ({}, {budget_text})",
                culling.name()
            );
            assert!(summary.contains(&want), "{summary}");
            assert!(summary.contains("x the f32 tolerance"), "{summary}");
            if let LightBudget::Error(eps) = budget {
                assert!(c.bound_max <= eps * (1.0 + 1e-4), "{}", r.to_json());
            } else {
                // the anchors' rule really does lose light here
                assert!(r.end_to_end.max_abs_error > 1e-3, "{}", r.to_json());
            }
        }
    }
    assert_clean(ctx);
}

/// 250,000 lights: one super tile has more candidates than pass A's verdict bits hold, so
/// level 1 marks runs dropped whole and gives the rest their verdicts again in pass B (the
/// 1M-light path). Checked at sampled pixels against the exact f64 sum over every light.
#[test]
fn runs_dropped_whole_past_the_shared_memory_verdicts_keep_the_bound() {
    let _one = one_at_a_time();
    use deferred_phong::check::{compare_sampled, CheckSettings};
    let ctx = ctx();
    let (frame, out, mask) = tiled_cutoff_sampled(&ctx, 250_000, 60);
    let r = compare_sampled(&frame, &out, &CheckSettings::for_frame(&frame), &mask);
    println!("{}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    assert!(
        r.culling.lights_per_pixel_mean < 250_000.0 / 2.0,
        "{}",
        r.to_json()
    );
    assert!(r.end_to_end.max_abs_error <= r.culling.bound_max + 1e-3);
    assert_clean(ctx);
}

#[test]
fn exact_culling_of_spot_lights_equals_brute_force() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let base = many(400, "spot");
    let brute = render(
        &ctx,
        &with(base.clone(), Culling::None, LightBudget::Error(0.0)),
        &RenderOptions::default(),
    )
    .unwrap();
    let mut checker = Checker::default();
    for culling in [Culling::Tiled, Culling::Clustered] {
        let s = with(base.clone(), culling, LightBudget::Error(0.0));
        let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
        let bound = out.bound.as_ref().unwrap();
        assert!(
            bound.iter().all(|b| b[..3] == [0.0; 3]),
            "exact culling certified a nonzero bound"
        );
        let mean_lights = bound.iter().map(|b| b[3] as f64).sum::<f64>()
            / bound.iter().filter(|b| b[3] > 0.0).count().max(1) as f64;
        assert!(
            mean_lights < 200.0,
            "{culling:?}: cones were not culled ({mean_lights})"
        );
        let d = max_rel_diff(&out, &brute);
        assert!(d < 1e-4, "{culling:?}: differs from brute force by {d}");
        let r = checked(&mut checker, &ctx, &s);
        assert!(r.pass && r.culling.bound_max == 0.0, "{}", r.to_json());
    }
    assert_clean(ctx);
}

/// One 16x16 tile sees 100,000 point lights and keeps them all (exact culling of point lights
/// cannot drop one): the list outgrows the buffer's first guess, the frame is redone with room,
/// the pixels walk their list in runs (lavapipe ends a shader loop after 65,535 iterations),
/// and the image equals brute force.
#[test]
fn a_tile_holding_every_light_drops_none() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let mut s = many(100_000, "point");
    s.render.width = 16;
    s.render.height = 16;
    let brute = render(
        &ctx,
        &with(s.clone(), Culling::None, LightBudget::Error(0.0)),
        &RenderOptions::default(),
    )
    .unwrap();
    let out = render(
        &ctx,
        &with(s, Culling::Tiled, LightBudget::Error(0.0)),
        &RenderOptions::default(),
    )
    .unwrap();
    let bound = out.bound.as_ref().unwrap();
    let lit: Vec<_> = bound.iter().filter(|b| b[3] > 0.0).collect();
    assert!(!lit.is_empty());
    // every point light and the directional one (the ambient one is folded)
    assert!(lit.iter().all(|b| b[3] as u32 == 100_001), "{:?}", lit[0]);
    assert!(out.list_entries >= 100_001);
    // The same terms summed in another order: f32 rounding, at most n * 2^-23 relative.
    let d = max_rel_diff(&out, &brute);
    assert!(
        d < 100_001.0 * f32::EPSILON as f64,
        "differs from brute force by {d}"
    );
    // The vertex stage loops over every light: with a Gouraud object, more than 65,535 lights
    // are refused with the reason, not rendered wrong.
    let mut over = many(65_534, "point");
    over.objects[1].shading = deferred_phong::scene::ShadingModel::Gouraud;
    let e = render(&ctx, &over, &RenderOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most 65535 with flat or Gouraud"), "{e}");
    assert_clean(ctx);
}

#[test]
fn auto_says_what_it_picked() {
    let _one = one_at_a_time();
    let ctx = ctx();
    // Few lights: brute force.
    let few = render(&ctx, &many(8, "point"), &RenderOptions::default()).unwrap();
    assert!(few.culling.is_none());
    // Many point lights, exact: nothing to cull exactly, brute force.
    let exact = render(&ctx, &many(200, "point"), &RenderOptions::default()).unwrap();
    assert!(exact.culling.is_none());
    // Spot lights, or a budget: tiled.
    let spots = render(&ctx, &many(200, "spot"), &RenderOptions::default()).unwrap();
    assert_eq!(spots.culling.unwrap().culling, Culling::Tiled);
    let mut b = many(200, "point");
    b.render.light_budget = LightBudget::Error(1e-3);
    let budget = render(&ctx, &b, &RenderOptions::default()).unwrap();
    assert_eq!(budget.culling.unwrap().culling, Culling::Tiled);
    assert_clean(ctx);
}

#[test]
fn both_budgets_at_once_are_refused_with_the_field() {
    let _one = one_at_a_time();
    let text = "[render]\nlight_error = 0.01\nlight_cutoff = 0.01\n";
    let e = deferred_phong::scene::parse_scene(text, "s.toml", std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        // The file, the line and the key: "s.toml:2:15: render.light_error: ... not both".
        e.contains("s.toml:2:") && e.contains("render.light_") && e.contains("not both"),
        "{e}"
    );
    let mut s = many(10, "point");
    s.render.light_budget = LightBudget::Error(f64::NAN);
    let e = s.validate("x").unwrap_err().to_string();
    assert!(e.contains("render.light_error"), "{e}");
}

/// `check --sample N` compares exactly N lit pixels against the exact sum, and still catches a
/// 1% error at one of them.
#[test]
fn a_sampled_check_compares_n_pixels_and_catches_an_error() {
    let _one = one_at_a_time();
    use deferred_phong::check::{compare_sampled, CheckSettings};
    let ctx = ctx();
    let (frame, mut out, mask) = tiled_cutoff_sampled(&ctx, 300, 40);
    assert_eq!(mask.iter().filter(|&&m| m).count(), 40);
    let settings = CheckSettings::for_frame(&frame);
    let r = compare_sampled(&frame, &out, &settings, &mask);
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.sampled, Some(40));
    assert_eq!(r.end_to_end.pixels_compared, 40);
    assert!(r.to_json()["reference"]
        .as_str()
        .unwrap()
        .contains("40 sampled"));
    // Too bright at a sampled pixel: culling only ever darkens (the bound allows the GPU value
    // below the exact one, never above), and 0.5 more is above it whatever was dropped.
    let i = mask.iter().position(|&m| m).unwrap();
    out.hdr[i][0] += 0.5;
    let r = compare_sampled(&frame, &out, &settings, &mask);
    assert!(
        !r.pass && r.culling.bound_violations >= 1,
        "{}",
        r.to_json()
    );
    assert_clean(ctx);
}

/// `auto` learns: a budget so tight it keeps every light makes culling cost more than brute
/// force (storage-buffer loads), so the renderer's next frames are not culled; after
/// AUTO_RETRY_FRAMES it tries again.
#[test]
fn auto_stops_culling_where_it_does_not_pay_and_retries_later() {
    let _one = one_at_a_time();
    use deferred_phong::frame::Frame;
    use deferred_phong::plan::culling::AUTO_RETRY_FRAMES;
    use deferred_phong::renderer::Renderer;
    let ctx = ctx();
    let mut s = many(300, "point");
    s.render.light_budget = LightBudget::Error(1e-9);
    let frame = Frame::new(&s);
    let mut r = Renderer::new(&ctx).unwrap();
    let o = RenderOptions::default();
    let first = r.render_frame(&ctx, &frame, &o).unwrap();
    assert_eq!(first.culling.map(|p| p.culling), Some(Culling::Tiled));
    for _ in 0..AUTO_RETRY_FRAMES {
        let next = r.render_frame(&ctx, &frame, &o).unwrap();
        assert!(
            next.culling.is_none(),
            "auto kept culling a frame it learned does not pay"
        );
        assert_eq!(next.hdr.len(), first.hdr.len());
    }
    let retried = r.render_frame(&ctx, &frame, &o).unwrap();
    assert!(retried.culling.is_some(), "auto never tried culling again");
    // An explicit choice is never overridden.
    let mut t = s.clone();
    t.render.culling = Culling::Tiled;
    let explicit = r.render_frame(&ctx, &Frame::new(&t), &o).unwrap();
    assert!(explicit.culling.is_some());
    r.destroy(&ctx);
    assert_clean(ctx);
}

/// `light_error_relative = R`: every pixel's certified bound is at most max(E, R * its exact
/// value) (the lower bound it is measured against is certified, so the exact value is at least
/// that), the measured error stays within the bound, and it drops more than E alone would.
#[test]
fn a_relative_budget_holds_max_of_absolute_and_relative_per_pixel() {
    let _one = one_at_a_time();
    use deferred_phong::check::{compare_to, reference_for, CheckSettings};
    use deferred_phong::renderer::render_frame;
    let ctx = ctx();
    let (e, r) = (1.0 / 4096.0, 0.05);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let absolute = deferred_phong::frame::Frame::new(&with(
        many(300, "point"),
        Culling::Tiled,
        LightBudget::Error(e),
    ));
    let abs_out = render_frame(&ctx, &absolute, &options).unwrap();
    let frame = deferred_phong::frame::Frame::new(&with(
        many(300, "point"),
        Culling::Tiled,
        LightBudget::Relative(e, r),
    ));
    let out = render_frame(&ctx, &frame, &options).unwrap();
    let settings = CheckSettings::for_frame(&frame);
    let reference = reference_for(&frame, &settings, None, None);
    let report = compare_to(&frame, &out, &settings, &reference, None);
    println!("{}", report.to_json());
    assert!(report.pass, "{}", report.to_json());
    assert_eq!(report.culling.bound_violations, 0);
    let bound = out.bound.as_ref().unwrap();
    let g = out.gbuffer.as_ref().unwrap();
    let mut above_absolute = 0;
    for (i, (b, px)) in bound.iter().zip(&reference.pixels).enumerate() {
        if !g.lit_per_fragment(i) {
            continue;
        }
        for (c, (bound, exact)) in b.iter().zip(px.shaded.value.to_array()).enumerate().take(3) {
            let allowed = e.max(r * exact) * (1.0 + 1e-4);
            assert!(
                (*bound as f64) <= allowed,
                "pixel {i} channel {c}: bound {bound} above max({e}, {r} x {exact})"
            );
            above_absolute += (*bound as f64 > e * (1.0 + 1e-4)) as u32;
        }
    }
    // the relative part was used, and paid: fewer lights than the absolute budget alone
    assert!(above_absolute > 0, "no pixel used its relative budget");
    let mean = |o: &RenderOutput| {
        let b = o.bound.as_ref().unwrap();
        b.iter().map(|x| x[3] as f64).sum::<f64>() / b.iter().filter(|x| x[3] > 0.0).count() as f64
    };
    assert!(
        mean(&out) < mean(&abs_out),
        "relative {} lights per pixel, absolute {}",
        mean(&out),
        mean(&abs_out)
    );
    assert_clean(ctx);
}

/// A wider, denser cloud than `many` (3,000 lights over a 12x10 floor, a sphere), seen from
/// above as a many-lights view of a floor (tiles of small boxes): most lights are far from
/// most tiles. `render_extra`: more `[render]` keys.
fn far_cloud(
    render_extra: &str,
    culling: Culling,
    specular: deferred_phong::scene::SpecularModel,
    eps: f64,
) -> Scene {
    far_cloud_of(3000, render_extra, culling, specular, eps)
}

/// [`far_cloud`] with `count` lights.
fn far_cloud_of(
    count: u32,
    render_extra: &str,
    culling: Culling,
    specular: deferred_phong::scene::SpecularModel,
    eps: f64,
) -> Scene {
    let mut s = scene(
        render_extra,
        &format!(
            r#"
[[light_cloud]]
count = {count}
seed = 4
bounds_min = [-6, 0.1, -6]
bounds_max = [6, 0.9, 4]
diffuse = [0.01, 0.04]
specular = [0.0, 0.01]
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 6

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.5, 0]
scale = 0.5
"#
        ),
    );
    s.render.culling = culling;
    s.render.light_budget = LightBudget::Error(eps);
    s.render.specular = specular;
    // 12 x 8 tiles of 8 pixels: most lights far from most tiles.
    s.render.width = 96;
    s.render.height = 64;
    s.camera.position = glam::DVec3::new(0.0, 5.0, 1.5);
    s.camera.target = glam::DVec3::ZERO;
    s
}

/// The far field: with a certified budget, level-2 tiles replace far lights by a local
/// expansion whose remainder is part of the bound. It must pass check against the exact sum
/// (the far field may err either way, by at most its bound), keep every bound within the
/// budget, and evaluate fewer lights per pixel than dropping alone; tiled and clustered,
/// Phong and Blinn-Phong.
#[test]
fn the_far_field_keeps_the_bound_and_evaluates_fewer_lights() {
    let _one = one_at_a_time();
    use deferred_phong::scene::SpecularModel;
    let ctx = ctx();
    let eps = 1.0 / 512.0;
    let cloud = |far: bool, culling: Culling, specular: SpecularModel, eps: f64| {
        far_cloud(&format!("far_field = {far}"), culling, specular, eps)
    };
    // (far field off, then on) for tiled Phong; on alone for the others
    let mut lights = Vec::new();
    let mut checker = Checker::default();
    for (culling, specular, far, eps) in [
        // The Phong cases together: they share one reference.
        (Culling::Tiled, SpecularModel::Phong, false, eps),
        (Culling::Tiled, SpecularModel::Phong, true, eps),
        (Culling::Clustered, SpecularModel::Phong, true, eps),
        (Culling::Tiled, SpecularModel::Blinn, true, eps),
    ] {
        let s = cloud(far, culling, specular, eps);
        let r = checked(&mut checker, &ctx, &s);
        println!("{culling:?} {specular:?} far {far}: {}", r.to_json());
        assert!(r.pass, "{culling:?} far {far}: {}", r.to_json());
        assert_eq!(r.culling.bound_violations, 0);
        assert!(r.culling.bound_max <= eps * (1.0 + 1e-4), "{}", r.to_json());
        assert!(
            r.end_to_end.max_abs_error <= r.culling.bound_max + 1e-3,
            "{}",
            r.to_json()
        );
        lights.push(r.culling.lights_per_pixel_mean);
    }
    // measured 2,900 against 900 lights per pixel at 3,000 lights
    assert!(
        lights[1] < 0.6 * lights[0],
        "far field {} lights per pixel, without {}",
        lights[1],
        lights[0]
    );
    assert_clean(ctx);
}

/// Enough far lights that each invocation's blocked sum of the expansion (FarSum, blocks of
/// 128 lights) folds several blocks into its total: 20,000 lights over a plane 4x wider than
/// the floor, whose tiles take most of them far (more than 64 x 128 per tile). The bound must hold with its shorter rounding
/// chain: check passes, bound <= budget, no violation.
#[test]
fn the_blocked_far_sum_keeps_the_bound() {
    let _one = one_at_a_time();
    use deferred_phong::scene::SpecularModel;
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut s = far_cloud_of(20_000, "", Culling::Tiled, SpecularModel::Phong, eps);
    s.render.width = 48;
    s.render.height = 32;
    // spread the cloud 4x wider (a 48x40 plane of lights around the 12x10 floor): far from
    // every tile
    for l in &mut s.lights {
        if let Some(p) = l.position_mut() {
            p.x *= 4.0;
            p.z *= 4.0;
        }
    }
    let r = check(&ctx, &s).unwrap();
    println!("{}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    assert!(r.culling.bound_max <= eps * (1.0 + 1e-4), "{}", r.to_json());
    // most of the 20,000 lights went to the far field (the blocks filled)
    assert!(
        r.culling.lights_per_pixel_mean < 20_000.0 - 64.0 * 128.0,
        "{}",
        r.to_json()
    );
    assert_clean(ctx);
}

/// The light hierarchy (`light_tree = true`): level 2 walks it, far groups join the expansion
/// through their moments and far leaves light by light, each with its remainder in the bound.
/// The image must pass check (tiled and clustered), every bound stay within the budget with no
/// violation, the walk must take far nodes and fit on every tile (no fallback to every light),
/// and the frame agree with the flat far field's within both bounds.
#[test]
fn the_light_hierarchy_keeps_the_bound() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut s = far_cloud(
        "far_field = true\nlight_tree = true",
        Culling::Tiled,
        deferred_phong::scene::SpecularModel::Phong,
        eps,
    );
    let mut checker = Checker::default();
    let r = checked(&mut checker, &ctx, &s);
    println!("tree: {}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    assert!(r.culling.bound_max <= eps * (1.0 + 1e-4), "{}", r.to_json());
    assert!(r.end_to_end.max_abs_error <= r.culling.bound_max + 1e-3);
    // clustered: the walk runs per depth slice
    let mut clustered = s.clone();
    clustered.render.culling = Culling::Clustered;
    let rc = checked(&mut checker, &ctx, &clustered);
    assert_eq!(checker.references, 1, "one reference for both");
    assert!(rc.pass, "clustered: {}", rc.to_json());
    assert_eq!(rc.culling.bound_violations, 0);
    assert!(
        rc.culling.bound_max <= eps * (1.0 + 1e-4),
        "{}",
        rc.to_json()
    );
    // A renderer keeps the tree while the lights do not change: the second frame is the same.
    let out = {
        let frame = deferred_phong::frame::Frame::new(&s);
        let mut r = deferred_phong::renderer::Renderer::new(&ctx).unwrap();
        let first = r
            .render_frame(&ctx, &frame, &RenderOptions::default())
            .unwrap();
        let again = r
            .render_frame(&ctx, &frame, &RenderOptions::default())
            .unwrap();
        r.destroy(&ctx);
        assert_eq!(first.tree, again.tree);
        assert_eq!(first.hdr, again.hdr);
        first
    };
    let tree = out.tree.expect("the frame walked the hierarchy");
    println!("{tree:?}");
    assert!(tree.far_nodes_per_tile_mean > 1.0, "{tree:?}");
    assert_eq!(tree.fallback_tiles, 0, "{tree:?}");
    assert!(
        tree.nodes > 94 && tree.tree_bytes == tree.nodes * 368,
        "{tree:?}"
    );
    // the flat far field's image: the two differ by at most both bounds (and f32)
    s.render.knobs.light_tree = false;
    let flat = render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert!(flat.tree.is_none());
    let (a, b) = (out.bound.as_ref().unwrap(), flat.bound.as_ref().unwrap());
    for (k, (p, q)) in out.hdr.iter().zip(&flat.hdr).enumerate() {
        for c in 0..3 {
            let slack = a[k][c] + b[k][c] + 1e-3 * p[c].abs().max(q[c].abs()) + 1e-5;
            assert!(
                (p[c] - q[c]).abs() <= slack,
                "pixel {k}: {p:?} against {q:?}"
            );
        }
    }
    assert_clean(ctx);
}

/// A tight, bright cluster of 640 lights (20 leaves, 3 roots) 20 units over a floor: every tile
/// takes whole groups into its far field through their moments (about the roots, not the 20
/// leaves light by light), and the image, whose far field is then all group expansion (its
/// error coherent), still passes check within the bound.
#[test]
fn far_groups_join_by_their_moments_within_the_bound() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 64.0;
    let mut s = scene(
        "far_field = true\nlight_tree = true",
        r#"
[[light_cloud]]
count = 640
seed = 9
bounds_min = [-0.4, 19.6, -0.4]
bounds_max = [0.4, 20.0, 0.4]
diffuse = [0.1, 0.4]
specular = [0, 0]
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 4
"#,
    );
    s.render.culling = Culling::Tiled;
    s.render.light_budget = LightBudget::Error(eps);
    s.render.specular = deferred_phong::scene::SpecularModel::Phong;
    s.render.width = 96;
    s.render.height = 64;
    s.camera.position = glam::DVec3::new(0.0, 5.0, 3.0);
    s.camera.target = glam::DVec3::ZERO;
    let r = check(&ctx, &s).unwrap();
    println!("groups: {}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    assert!(r.culling.bound_max <= eps * (1.0 + 1e-4), "{}", r.to_json());
    let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let tree = out.tree.expect("the frame walked the hierarchy");
    println!("{tree:?}");
    assert_eq!(tree.fallback_tiles, 0, "{tree:?}");
    assert!(
        tree.far_nodes_per_tile_mean > 0.5 && tree.far_nodes_per_tile_mean <= 10.0,
        "{tree:?}"
    );
    assert!(r.culling.lights_per_pixel_mean < 320.0, "{}", r.to_json());
    // The second moments are used, not only bounded: the expansion errs by 1.2e-5 here, and
    // 9.2e-5 with the M2 term left out of eq:far-group (both well inside the loose bound).
    assert!(r.end_to_end.max_abs_error < 4e-5, "{}", r.to_json());
    assert_clean(ctx);
}

/// One bright light over a floor with a loose budget: tiles at a short distance take it into
/// their far field, where its Taylor error is coherent (over many lights the errors of
/// different directions cancel, and no measurement could tell a remainder bound a hundred
/// times too small). The image must still pass check with the far field's two-sided bound.
#[test]
fn a_single_far_light_errs_within_its_remainder() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let mut s = scene(
        "",
        r#"
[[light]]
type = "point"
position = [0.2, 0.5, -0.3]
diffuse = 10
specular = 0
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 4
"#,
    );
    s.render.width = 128;
    s.render.height = 96;
    s.camera.position = glam::DVec3::new(0.0, 5.0, 1.5);
    s.camera.target = glam::DVec3::ZERO;
    s.render.culling = Culling::Tiled;
    s.render.light_budget = LightBudget::Error(1.0 / 8.0);
    let r = check(&ctx, &s).unwrap();
    println!("{}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    // the far field took the light in some tiles, and kept it in others
    assert!(
        r.culling.lights_per_pixel_mean > 0.05 && r.culling.lights_per_pixel_mean < 0.95,
        "{}",
        r.to_json()
    );
    assert_clean(ctx);
}

/// `render --heatmap` and `render --bound FILE.png`: the pictures many-light users look at.
/// The lights per pixel are the culling pass's own counts (every light without culling, grey
/// where no light loop ran); the picture has the image at one pixel per value and a colour
/// bar beside it; a non-PNG heatmap and a heatmap of a frame sequence are refused before
/// anything is written.
#[test]
fn heatmaps_show_the_lights_each_pixel_evaluated() {
    let _one = one_at_a_time();
    use deferred_phong::tools::heatmap::{bound_per_pixel, colour, lights_per_pixel};
    // The 10,000-light bench scene with 1,024 of them, small.
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let file = d.join("ml.toml");
    std::fs::write(
        &file,
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/benches/scenes/many-lights-down-10k.toml"
        ))
        .unwrap()
        .replace("count = 10000", "count = 1024"),
    )
    .unwrap();
    let ctx = ctx();
    let mut s = deferred_phong::scene::load_scene(&file).unwrap();
    s.render.width = 96;
    s.render.height = 54;
    deferred_phong::settings::apply(&mut s.render, "culling=tiled").unwrap();
    let frame = deferred_phong::frame::Frame::new(&s);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let out = render(&ctx, &s, &options).unwrap();
    let counts = lights_per_pixel(&out, frame.non_ambient_lights());
    let b = out.bound.as_ref().expect("tiled culling ran");
    let g = out.gbuffer.as_ref().unwrap();
    for (i, c) in counts.iter().enumerate() {
        if g.lit_per_fragment(i) {
            assert_eq!(*c, b[i][3] as f64);
        } else {
            assert!(c.is_nan());
        }
    }
    let lit: Vec<f64> = counts.iter().copied().filter(|c| !c.is_nan()).collect();
    let fewest = lit.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        fewest < 1024.0,
        "culling leaves lights out somewhere: {fewest}"
    );
    assert!(bound_per_pixel(&out).iter().any(|&x| x > 0.0));
    let mut brute = s.clone();
    deferred_phong::settings::apply(&mut brute.render, "culling=none").unwrap();
    let out2 = render(&ctx, &brute, &options).unwrap();
    let all = lights_per_pixel(&out2, frame.non_ambient_lights());
    assert!(all.iter().all(|c| c.is_nan() || *c == 1024.0));
    assert!(bound_per_pixel(&out2).iter().all(|&x| x == 0.0));
    assert_clean(ctx);

    // The command line.
    let run = cli()
        .args(["render", "--width", "48", "--height", "27", "--out"])
        .arg(d.join("img.png"))
        .arg("--heatmap")
        .arg(d.join("heat.png"))
        .arg("--bound")
        .arg(d.join("bound.png"))
        .args(["--culling", "tiled"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for name in ["heat.png", "bound.png"] {
        let img = image::open(d.join(name)).unwrap().to_rgb8();
        // Under 160 rows the image is drawn at k pixels per value, filling the picture.
        let k = deferred_phong::tools::heatmap::zoom(27);
        assert!(img.width() > 48 * k && img.height() == 27 * k, "{name}");
        // The image part shows more than one colour, all of them the map's or grey.
        let mut seen = std::collections::BTreeSet::new();
        for y in 0..27 {
            for x in 0..48 {
                seen.insert(img.get_pixel(x * k, y * k).0);
            }
        }
        assert!(seen.len() > 2, "{name}: {seen:?}");
        let near = |a: [u8; 3], b: [u8; 3]| (0..3).all(|k| a[k].abs_diff(b[k]) <= 2);
        let on_map = |c: [u8; 3]| {
            c == [128, 128, 128] || (0..=1024).any(|k| near(colour(k as f64 / 1024.0), c))
        };
        assert!(seen.iter().all(|&c| on_map(c)), "{name}");
    }
    for bad in [
        vec!["--heatmap", "h.exr"],
        vec!["--heatmap", "h.png", "--frames", "2", "--out", "f-%d.png"],
    ] {
        let run = cli()
            .current_dir(d)
            .args(["render", "--width", "16", "--height", "9"])
            .args(&bad)
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(2), "{bad:?}");
        assert!(!d.join("h.exr").exists() && !d.join("h.png").exists());
    }
}
