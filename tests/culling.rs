//! Light culling on lavapipe: tiled and clustered, held against brute force and the f64
//! reference; the certified bound is never below the measured error, a budget is honoured,
//! exact culling changes nothing, and a tile holding every light drops none.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{CheckOptions, CheckReport, Checker};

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
        let bound = out.report.bound.as_ref().unwrap();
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
    let bound = out.report.bound.as_ref().unwrap();
    let lit: Vec<_> = bound.iter().filter(|b| b[3] > 0.0).collect();
    assert!(!lit.is_empty());
    // every point light and the directional one (the ambient one is folded)
    assert!(lit.iter().all(|b| b[3] as u32 == 100_001), "{:?}", lit[0]);
    assert!(out.report.list_entries >= 100_001);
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
    assert!(few.report.culling.is_none());
    // Many point lights, exact: nothing to cull exactly, brute force.
    let exact = render(&ctx, &many(200, "point"), &RenderOptions::default()).unwrap();
    assert!(exact.report.culling.is_none());
    // Spot lights, or a budget: tiled.
    let spots = render(&ctx, &many(200, "spot"), &RenderOptions::default()).unwrap();
    assert_eq!(spots.report.culling.unwrap().culling, Culling::Tiled);
    let mut b = many(200, "point");
    b.render.light_budget = LightBudget::Error(1e-3);
    let budget = render(&ctx, &b, &RenderOptions::default()).unwrap();
    assert_eq!(budget.report.culling.unwrap().culling, Culling::Tiled);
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
    assert_eq!(
        first.report.culling.map(|p| p.culling),
        Some(Culling::Tiled)
    );
    for _ in 0..AUTO_RETRY_FRAMES {
        let next = r.render_frame(&ctx, &frame, &o).unwrap();
        assert!(
            next.report.culling.is_none(),
            "auto kept culling a frame it learned does not pay"
        );
        assert_eq!(next.hdr.len(), first.hdr.len());
    }
    let retried = r.render_frame(&ctx, &frame, &o).unwrap();
    assert!(
        retried.report.culling.is_some(),
        "auto never tried culling again"
    );
    // An explicit choice is never overridden.
    let mut t = s.clone();
    t.render.culling = Culling::Tiled;
    let explicit = r.render_frame(&ctx, &Frame::new(&t), &o).unwrap();
    assert!(explicit.report.culling.is_some());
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
    let bound = out.report.bound.as_ref().unwrap();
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
        let b = o.report.bound.as_ref().unwrap();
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
    let b = out.report.bound.as_ref().expect("tiled culling ran");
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

/// No tile keeps fewer lights than its specular floor (tools::specular_floor): each light a
/// tile leaves out is certified by its own bound, one value for the tile, so a certificate
/// within the budget leaves out at most the floor's lights, through the flat tests and
/// through the light cut alike. The floor is not vacuous here: a floor lit by 1,500 lights
/// with a broad highlight (shininess 12) keeps hundreds per tile.
#[test]
fn no_tile_keeps_fewer_lights_than_its_specular_floor() {
    use deferred_phong::tools::specular_floor::{sampled_tiles, tile_floor};
    let _one = one_at_a_time();
    let ctx = ctx();
    let e = 1.0 / 256.0;
    for tree in [false, true] {
        let mut s = with(many(1500, "point"), Culling::Tiled, LightBudget::Error(e));
        s.render.knobs.light_tree = tree;
        let frame = deferred_phong::frame::Frame::new(&s);
        let options = RenderOptions {
            read_gbuffer: true,
            ..Default::default()
        };
        let out = render(&ctx, &s, &options).unwrap();
        let plan = out.report.culling.expect("tiled culling");
        assert!(out.report.tree.is_some() == tree);
        let bound = out.report.bound.as_ref().expect("a culled frame's bound");
        // (the floor's argument needs the certificate within the budget)
        assert!(bound
            .iter()
            .all(|b| b[..3].iter().all(|&c| c as f64 <= e * (1.0 + 1e-6))));
        let mask = vec![true; out.hdr.len()];
        let (mut tiles, mut floors) = (0, 0);
        for ((tx, ty), pixels) in sampled_tiles(&out, &mask, plan.tile_px.1, usize::MAX) {
            if pixels.is_empty() {
                continue;
            }
            let floor = tile_floor(&frame, &pixels, e);
            let t = plan.tile_px.1;
            let kept = (ty * t..((ty + 1) * t).min(out.height))
                .flat_map(|y| (tx * t..((tx + 1) * t).min(out.width)).map(move |x| (x, y)))
                .map(|(x, y)| (y * out.width + x) as usize)
                .filter(|&i| out.gbuffer.as_ref().unwrap().lit_per_fragment(i))
                .map(|i| bound[i][3] as u64)
                .min()
                .unwrap();
            assert!(
                kept >= floor,
                "tree {tree}: tile ({tx}, {ty}) keeps {kept} lights, below its floor {floor}"
            );
            tiles += 1;
            floors += floor;
        }
        println!("tree {tree}: {tiles} tiles, floor mean {}", floors / tiles);
        assert!(
            tiles > 20 && floors / tiles > 100,
            "{tiles} tiles, floors {floors}"
        );
    }
    assert_clean(ctx);
}
