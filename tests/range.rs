//! The range window `range = R` (`att * clamp(1 - (d/R)^4, 0, 1)^2`, an opt-in departure from
//! the seed's falloff): the GPU against the f64 reference with the same window, exact culling
//! that drops lights beyond their range and changes nothing, per-light and folded ranges, and
//! the refusals of a range that means nothing.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::check;
use deferred_phong::plan::{Plan, Ranges};
use deferred_phong::renderer::{render, RenderOptions};
use deferred_phong::scene::{Culling, LightBudget, Scene};

/// A floor, a sphere and a torus under a cloud of point lights with `cloud_range`, plus a spot
/// and a point light with ranges of their own (`per_light`), a directional and an ambient one.
fn ranged(cloud_range: f64, per_light: bool, culling: Culling) -> Scene {
    let own = if per_light {
        r#"
[[light]]
type = "spot"
position = [0.5, 1.5, 0.5]
direction = [0, -1, 0]
cutoff_deg = 35
exponent = 4
diffuse = 2.0
specular = 1.0
attenuation = [0, 0, 1]
range = 1.7

[[light]]
type = "point"
position = [-1, 0.6, 1]
diffuse = [1.5, 1.0, 0.5]
attenuation = [0, 0.2, 1]
range = 2.5
"#
    } else {
        ""
    };
    let mut s = scene(
        "",
        &format!(
            r#"
[[light_cloud]]
count = 400
seed = 3
bounds_min = [-4, 0.1, -4]
bounds_max = [4, 0.8, 3]
diffuse = [0.1, 0.4]
specular = [0.05, 0.2]
attenuation = [0, 0, 1]
range = {cloud_range}
{own}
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
    );
    s.render.culling = culling;
    s.render.light_budget = LightBudget::Error(0.0);
    s
}

#[test]
fn range_windows_match_the_reference_and_exact_culling_drops_lights_beyond_them() {
    let ctx = ctx();
    for per_light in [false, true] {
        let brute_scene = ranged(0.9, per_light, Culling::None);
        let plan = Plan::specialize(&deferred_phong::frame::Frame::new(&brute_scene));
        // one shared range folds into the shaders (and keeps compact records); mixed do not
        match (per_light, plan.ranges) {
            (false, Ranges::Shared(r)) => assert_eq!(r, 0.9),
            (true, Ranges::PerLight) => assert!(!plan.compact_lights),
            (_, r) => panic!("per_light {per_light}: plan has {r:?}"),
        }
        let r = check(&ctx, &brute_scene).unwrap();
        assert!(
            r.pass,
            "brute force, per_light {per_light}: {}",
            r.to_json()
        );
        let brute = render(&ctx, &brute_scene, &RenderOptions::default()).unwrap();
        let culled_scene = ranged(0.9, per_light, Culling::Tiled);
        let culled = render(&ctx, &culled_scene, &RenderOptions::default()).unwrap();
        let bound = culled.report.bound.as_ref().unwrap();
        assert!(
            bound.iter().all(|b| b[..3] == [0.0; 3]),
            "exact culling certified a nonzero bound"
        );
        // A light 0.9 from a point reaches a disc of the floor: a few dozen of the 400.
        let lit: Vec<f64> = bound
            .iter()
            .filter(|b| b[3] > 0.0)
            .map(|b| b[3] as f64)
            .collect();
        let mean = lit.iter().sum::<f64>() / lit.len().max(1) as f64;
        assert!(
            mean < 120.0,
            "per_light {per_light}: {mean} lights per pixel"
        );
        let d = max_rel_diff(&culled, &brute);
        assert!(
            d < 1e-4,
            "per_light {per_light}: culled differs from brute force by {d}"
        );
        let r = check(&ctx, &culled_scene).unwrap();
        assert!(r.pass && r.culling.bound_max == 0.0, "{}", r.to_json());
    }
    assert_clean(ctx);
}

#[test]
fn a_budget_with_ranges_keeps_its_bound() {
    let ctx = ctx();
    let mut s = ranged(1.5, true, Culling::Tiled);
    s.render.light_budget = LightBudget::Error(1.0 / 256.0);
    let r = check(&ctx, &s).unwrap();
    println!("{}", r.to_json());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0);
    assert!(r.culling.bound_max <= (1.0 / 256.0) * (1.0 + 1e-4));
    assert_clean(ctx);
}

#[test]
fn the_window_is_one_at_the_light_zero_at_its_range_and_smooth_there() {
    use deferred_phong::lighting::range_window;
    assert_eq!(range_window(0.0, 2.0), 1.0);
    assert_eq!(range_window(2.0, 2.0), 0.0);
    assert_eq!(range_window(5.0, 2.0), 0.0);
    assert_eq!(range_window(f64::INFINITY, 2.0), 0.0);
    assert_eq!(
        range_window(1.0, 2.0),
        (1.0 - 1.0 / 16.0) * (1.0 - 1.0 / 16.0)
    );
    // zero slope at d = R: no visible edge
    let h = 1e-6;
    assert!((range_window(2.0 - h, 2.0) / h) < 1e-5);
}

#[test]
fn meaningless_ranges_are_refused_naming_the_field() {
    let base = |light: &str| {
        format!("[camera]\nposition = [0, 0, 3]\ntarget = [0, 0, 0]\n{light}\n[[object]]\nprimitive = \"sphere\"\n")
    };
    for (light, needle) in [
        (
            "[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nrange = 0\n",
            "light[0].range",
        ),
        (
            "[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nrange = -1\n",
            "light[0].range",
        ),
        (
            "[[light]]\ntype = \"spot\"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\ncutoff_deg = 20\nrange = nan\n",
            "light[0].range",
        ),
        (
            "[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nrange = 1e39\n",
            "light[0].range",
        ),
        (
            "[[light]]\ntype = \"directional\"\ndirection = [0, -1, 0]\nrange = 2\n",
            "`range` does not apply",
        ),
        (
            "[[light_cloud]]\ncount = 4\nbounds_min = [0, 0, 0]\nbounds_max = [1, 1, 1]\nrange = -2\n",
            "light_cloud[0].range",
        ),
    ] {
        let e = deferred_phong::scene::parse_scene(&base(light), "t.toml", scenes_dir())
            .err()
            .unwrap_or_else(|| panic!("accepted: {light}"))
            .to_string();
        assert!(e.contains(needle), "{light}: {e}");
        assert!(e.lines().count() == 1, "{e}");
    }
}

/// A quarter of a million lights with a range, checked over the whole image: the reference
/// visits only the lights that reach each point (light_grid.rs, the very same f64 sum), so it
/// takes seconds where summing every light at every pixel would take minutes.
#[test]
fn a_full_image_check_of_many_ranged_lights_scales() {
    let ctx = ctx();
    let mut s = scene(
        "",
        r#"
[[light_cloud]]
count = 250000
seed = 9
bounds_min = [-50, 0.1, -50]
bounds_max = [50, 0.8, 50]
diffuse = [0.02, 0.08]
specular = [0.01, 0.03]
attenuation = [1, 0, 1]
range = 0.8

[[object]]
primitive = "plane"
material = "b"
scale = 50

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.5, 0]
scale = 0.5
"#,
    );
    s.render.culling = Culling::Tiled;
    let started = std::time::Instant::now();
    let r = check(&ctx, &s).unwrap();
    println!("{} ({:.1} s)", r.to_json(), started.elapsed().as_secs_f64());
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.sampled, None);
    assert_eq!(r.culling.bound_max, 0.0);
    assert_clean(ctx);
}

/// Exact culling and a cutoff through the light hierarchy (`light_tree = true`): the walk
/// leaves out whole nodes that add exactly 0 (every light beyond its range of the tile) or
/// whose every light is below the cutoff, and tests the lights of the leaves it opens as the
/// flat pass tests its super tile's list, so each pixel evaluates the same lights: the same
/// counts, the same image (f32 summation aside), exact culling's bound 0, a cutoff's within
/// its certificate; every tile walks the tree (no fall-back).
#[test]
fn the_light_hierarchy_culls_ranged_lights_as_the_flat_pass_does() {
    let _one = one_at_a_time();
    let ctx = ctx();
    for (per_light, budget) in [
        (false, LightBudget::Error(0.0)),
        (true, LightBudget::Error(0.0)),
        (true, LightBudget::Cutoff(1.0 / 64.0)),
    ] {
        let mut s = ranged(0.9, per_light, Culling::Tiled);
        s.render.light_budget = budget;
        let flat = render(&ctx, &s, &RenderOptions::default()).unwrap();
        s.render.knobs.light_tree = true;
        let tree = render(&ctx, &s, &RenderOptions::default()).unwrap();
        let stats = tree.report.tree.expect("the frame walked the hierarchy");
        let what = format!("per_light {per_light}, {budget:?}");
        println!("{what}: {stats:?}");
        assert_eq!(stats.fallback_tiles, 0, "{what}: {stats:?}");
        let (a, b) = (
            flat.report.bound.as_ref().unwrap(),
            tree.report.bound.as_ref().unwrap(),
        );
        for (k, (p, q)) in a.iter().zip(b).enumerate() {
            assert_eq!(p[3], q[3], "{what}: pixel {k} evaluates other lights");
            if budget.is_exact() {
                assert_eq!(q[..3], [0.0; 3], "{what}: pixel {k}");
            }
        }
        let d = max_rel_diff(&tree, &flat);
        assert!(d < 1e-5, "{what}: the tree's image differs by {d}");
        let r = check(&ctx, &s).unwrap();
        assert!(
            r.pass && r.culling.bound_violations == 0,
            "{what}: {}",
            r.to_json()
        );
    }
    assert_clean(ctx);
}

/// A floor seen towards its horizon under 3,000 lights of range 0.6, for the wedge test.
fn horizon(culling: Culling) -> Scene {
    let mut s = scene(
        "",
        r#"
[[light_cloud]]
count = 3000
seed = 11
bounds_min = [-20, 0.1, -20]
bounds_max = [20, 0.5, 8]
diffuse = [0.1, 0.4]
specular = [0.05, 0.2]
attenuation = [0, 0, 1]
range = 0.6

[[object]]
primitive = "plane"
material = "b"
scale = 20
"#,
    );
    let c = &mut s.camera;
    (c.position, c.target) = (
        glam::DVec3::new(0.0, 0.5, 8.0),
        glam::DVec3::new(0.0, 0.1, -20.0),
    );
    (c.fov_deg, c.far) = (60.0, 80.0);
    s.render.culling = culling;
    s.render.light_budget = LightBudget::Error(0.0);
    s
}

/// Exact culling holds a tile to the pyramid of its pixel rays, not only to its view-space
/// box (eq:wedge-distance): towards the horizon and off the screen's centre a tile's points
/// are a thin diagonal strip whose box is far wider. Per tile, from the G-buffer's points in
/// f64: every light that reaches one of its pixels is kept, none beyond the lights that reach
/// its box, and the tiles together keep under half of the box's count (a third here; all of
/// it without the wedge); the image is brute force's.
#[test]
fn exact_culling_holds_a_deep_tile_to_its_wedge() {
    use deferred_phong::scene::Light;
    use glam::DVec3;
    let ctx = ctx();
    let s = horizon(Culling::Tiled);
    let frame = deferred_phong::frame::Frame::new(&s);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let out = render(&ctx, &s, &options).unwrap();
    let brute = render(&ctx, &horizon(Culling::None), &RenderOptions::default()).unwrap();
    let d = max_rel_diff(&out, &brute);
    assert!(d < 1e-4, "culled differs from brute force by {d}");
    let g = out.gbuffer.as_ref().unwrap();
    let bound = out.report.bound.as_ref().unwrap();
    let tile = out.report.culling.as_ref().unwrap().tile_px.1 as usize;
    let range = 0.6;
    let lights: Vec<DVec3> = frame
        .lights
        .iter()
        .filter_map(|l| match l {
            Light::Point { position, .. } => Some(*position),
            _ => None,
        })
        .collect();
    assert_eq!(lights.len(), 3000);
    let (w, h) = (s.render.width as usize, s.render.height as usize);
    let (mut kept_sum, mut box_sum, mut tiles) = (0.0, 0.0, 0);
    for ty in 0..h.div_ceil(tile) {
        for tx in 0..w.div_ceil(tile) {
            let mut points = Vec::new();
            let mut kept = None;
            for y in ty * tile..((ty + 1) * tile).min(h) {
                for x in tx * tile..((tx + 1) * tile).min(w) {
                    let i = y * w + x;
                    if g.lit_per_fragment(i) {
                        let p = g.position[i];
                        points.push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                        let k = bound[i][3] as f64;
                        assert!(kept.is_none_or(|c| c == k), "one list a tile");
                        kept = Some(k);
                    }
                }
            }
            let Some(kept) = kept else { continue };
            let lo = points.iter().fold(DVec3::splat(f64::MAX), |a, p| a.min(*p));
            let hi = points.iter().fold(DVec3::splat(f64::MIN), |a, p| a.max(*p));
            let reach_pixel = lights
                .iter()
                .filter(|l| points.iter().any(|p| l.distance(*p) < range * (1.0 - 1e-3)))
                .count() as f64;
            let reach_box = lights
                .iter()
                .filter(|l| (l.clamp(lo, hi) - **l).length() < range * (1.0 + 1e-3))
                .count() as f64;
            assert!(
                kept >= reach_pixel && kept <= reach_box,
                "tile ({tx}, {ty}): kept {kept}, reaching a pixel {reach_pixel}, its box {reach_box}"
            );
            kept_sum += kept;
            box_sum += reach_box;
            tiles += 1;
        }
    }
    assert!(tiles > 20, "{tiles} lit tiles");
    assert!(
        kept_sum < 0.5 * box_sum,
        "the tiles keep {kept_sum} lights, their boxes reach {box_sum}"
    );
    assert_clean(ctx);
}
