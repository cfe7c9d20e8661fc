//! The far field and the light hierarchy of a certified culling budget (docs/many-lights.md,
//! "Far field", "Light hierarchy"): held against the exact f64 sum, every bound within its
//! budget, no violation, fewer lights per pixel than dropping alone. (Split from
//! tests/culling.rs, which holds culling itself: one binary each stays under a minute.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{check, CheckOptions, CheckReport, Checker};
use deferred_phong::renderer::{render, RenderOptions};
use deferred_phong::scene::{Culling, LightBudget, Scene};

/// `check` through one reference per exact image: the scenes a test checks differ in
/// their culling, budget and far field, not in the image they approximate.
fn checked(checker: &mut Checker, ctx: &deferred_phong::vk::Context, s: &Scene) -> CheckReport {
    checker.check(ctx, s, &CheckOptions::default()).unwrap()
}

/// A budget `eps` kept: the check passes, no pixel's error exceeds its certified bound, and
/// no bound exceeds the budget (f32's rounding of it aside).
fn keeps_budget(r: &CheckReport, eps: f64, what: &str) {
    assert!(r.pass, "{what}: {}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0, "{what}: {}", r.to_json());
    assert!(
        r.culling.bound_max <= eps * (1.0 + 1e-4),
        "{what}: {}",
        r.to_json()
    );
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
        keeps_budget(&r, eps, &format!("{culling:?} far {far}"));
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
    keeps_budget(&r, eps, "blocked far sum");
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
    keeps_budget(&r, eps, "hierarchy, tiled");
    assert!(r.end_to_end.max_abs_error <= r.culling.bound_max + 1e-3);
    // clustered: the walk runs per depth slice
    let mut clustered = s.clone();
    clustered.render.culling = Culling::Clustered;
    let rc = checked(&mut checker, &ctx, &clustered);
    assert_eq!(checker.references, 1, "one reference for both");
    keeps_budget(&rc, eps, "clustered");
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
        assert_eq!(first.report.tree, again.report.tree);
        assert_eq!(first.hdr, again.hdr);
        first
    };
    let tree = out.report.tree.expect("the frame walked the hierarchy");
    println!("{tree:?}");
    assert!(tree.far_nodes_per_tile_mean > 1.0, "{tree:?}");
    assert_eq!(tree.fallback_tiles, 0, "{tree:?}");
    // The cut's size: its far nodes are among the nodes it left out whole, and it opened
    // some leaves but not all of them (the cloud's far lights went as nodes).
    let leaves = (3000f64 / 32.0).ceil(); // far_cloud's lights
    assert!(
        tree.cut_nodes_per_tile_mean >= tree.far_nodes_per_tile_mean
            && tree.opened_leaves_per_tile_mean > 0.0
            && tree.opened_leaves_per_tile_mean < leaves,
        "{tree:?}"
    );
    assert!(
        tree.nodes > 94
            && tree.tree_bytes
                == tree.nodes * std::mem::size_of::<deferred_phong::gpu::layout::GpuNode>() as u64,
        "{tree:?}"
    );
    // the flat far field's image: the two differ by at most both bounds (and f32)
    s.render.knobs.light_tree = false;
    let flat = render(&ctx, &s, &RenderOptions::default()).unwrap();
    assert!(flat.report.tree.is_none());
    let (a, b) = (
        out.report.bound.as_ref().unwrap(),
        flat.report.bound.as_ref().unwrap(),
    );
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
/// leaves light by light), to third order (eq:far-group-3: its bound is the smaller there), and
/// the image, whose far field is then all group expansion (its error coherent), still passes
/// check within the bound.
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
    keeps_budget(&r, eps, "far groups");
    let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let tree = out.report.tree.expect("the frame walked the hierarchy");
    println!("{tree:?}");
    assert_eq!(tree.fallback_tiles, 0, "{tree:?}");
    assert!(
        tree.far_nodes_per_tile_mean > 0.5 && tree.far_nodes_per_tile_mean <= 10.0,
        "{tree:?}"
    );
    assert!(
        tree.far_nodes_third_order_per_tile_mean == tree.far_nodes_per_tile_mean,
        "{tree:?}"
    );
    assert!(r.culling.lights_per_pixel_mean < 320.0, "{}", r.to_json());
    // The third-order terms are used, not only bounded: the expansion errs by 5.1e-7 here; to
    // second order it erred by 1.2e-5, and by 9.2e-5 with the M2 term left out of
    // eq:far-group (all well inside the loose bound). (This cluster's third moments are
    // small: with M3 left out it errs by 6.4e-7.)
    assert!(r.end_to_end.max_abs_error < 2e-6, "{}", r.to_json());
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

/// The driver's loop limit (docs/many-lights.md, "The driver's loop limit"): a record whose
/// tests would run past it is cut short and falls back as an overflowed one (its pixels
/// evaluate the parent's list, or every light; nothing dropped), counted in
/// `loop_limited_records`. Forced here with a smaller account than llvmpipe's: without the far
/// field at a limit where only level 2 is cut (level 1's lists, and their drops, stand), and
/// through the light hierarchy at one where every level-2 record is; the image passes check
/// within its bound, with no violation.
#[test]
fn records_cut_short_by_the_loop_limit_fall_back_soundly() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut checker = Checker::default();
    for (tree, limit) in [(false, LIMIT_LEVEL2_CUT), (true, 100)] {
        let mut s = far_cloud_of(
            3000,
            // flat without the far field: level 1 then spends half the budget, not an eighth
            &format!("far_field = {tree}\nlight_tree = {tree}"),
            Culling::Tiled,
            deferred_phong::scene::SpecularModel::Phong,
            eps,
        );
        s.render.knobs.lab.loop_limit = Some(limit);
        // 6 x 4 tiles (every pixel of a record cut short evaluates every light)
        s.render.width = 48;
        s.render.height = 32;
        let r = checked(&mut checker, &ctx, &s);
        let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
        println!(
            "tree {tree}, loop limit {limit}: {} records cut short; {}",
            out.report.loop_limited_records,
            r.to_json()
        );
        keeps_budget(&r, eps, &format!("tree {tree}, loop limit {limit}"));
        let level2 = 6 * 4;
        if tree {
            // every record: nothing dropped anywhere
            assert!(out.report.loop_limited_records >= level2, "{}", r.to_json());
            assert_eq!(r.culling.bound_max, 0.0, "{}", r.to_json());
            // and every walk fell back for the loop limit, and for nothing else
            let t = out.report.tree.expect("the frame walked the hierarchy");
            assert!(
                t.fallback_tiles == level2
                    && t.fallback_loop_limit == t.fallback_tiles
                    && t.fallback_full == 0
                    && t.fallback_leaves == 0,
                "{t:?}"
            );
        } else {
            // level 2 only: level 1's lists (and their drops) stand
            assert_eq!(out.report.loop_limited_records, level2, "{}", r.to_json());
            assert!(r.culling.bound_max > 0.0, "{}", r.to_json());
        }
    }
    assert_clean(ctx);
}

/// The 40,000-light cloud (1,250 leaves) over its floor seen from above at 48x32, whose tile
/// cuts need more frontier places than the 512 the workgroup's shared memory held
/// (`fallback_full` on every tile before the frontier moved to device memory).
fn forty_thousand_from_above() -> deferred_phong::scene::Scene {
    let mut s = far_cloud_of(
        40_000,
        "far_field = true\nlight_tree = true",
        Culling::Tiled,
        deferred_phong::scene::SpecularModel::Phong,
        1.0 / 256.0,
    );
    s.render.width = 48;
    s.render.height = 32;
    s.camera.position = glam::DVec3::new(0.0, 5.0, 1.5);
    s.camera.target = glam::DVec3::ZERO;
    s
}

/// A light cut too large for its frontier: the 40,000-light cloud with the lab's frontier of
/// 64 places. Every tile falls back to testing every light, says why (`fallback_full`), and
/// the frame passes check within its budget.
#[test]
fn a_cut_too_large_for_its_frontier_falls_back_soundly() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut s = forty_thousand_from_above();
    s.render.knobs.lab.tree_wave = Some(64);
    let r = check(&ctx, &s).unwrap();
    println!("{}", r.to_json());
    keeps_budget(&r, eps, "a cut too large");
    let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = out.report.tree.expect("the frame walked the hierarchy");
    println!("{t:?}");
    assert!(
        t.fallback_tiles == 6 * 4 && t.fallback_full == t.fallback_tiles,
        "{t:?}"
    );
    // (a fallen-back tile tests every light: it still drops and expands them one by one)
    assert!(
        r.culling.lights_per_pixel_mean < 40_000.0,
        "{}",
        r.to_json()
    );
    assert_clean(ctx);
}

/// The same 40,000 lights with the frontier in device memory: every tile takes its cut, with
/// more opened leaves than the 1,024 shared memory held (the cloud lies close under the
/// camera: most leaves are near some tile), the frame passes check within its budget, and
/// dispatching level 2 in chunks (the lab's `scratch_slots`: a tile at a time, 24
/// dispatches reusing the scratch, or two rows at a time) gives the same image and bounds to
/// the bit. The descent charges its loops once for the workgroup
/// (not for the longest of 16 lanes): the lab's canary holds the account to the driver's
/// limiter in every workgroup.
#[test]
fn a_large_cut_fits_the_device_frontier_in_any_chunks() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut s = forty_thousand_from_above();
    s.render.knobs.lab.loop_canary = true;
    let r = check(&ctx, &s).unwrap();
    println!("{}", r.to_json());
    keeps_budget(&r, eps, "a large cut");
    let whole = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = whole.report.tree.expect("the frame walked the hierarchy");
    println!("{t:?}");
    assert_eq!(t.fallback_tiles, 0, "{t:?}");
    assert!(t.opened_leaves_per_tile_mean > 1024.0, "{t:?}");
    assert_eq!(whole.report.loop_account_overruns, 0, "{t:?}");
    assert!(
        r.culling.lights_per_pixel_mean < 40_000.0,
        "{}",
        r.to_json()
    );
    // one tile a dispatch (24), and two rows of six a dispatch (2)
    for slots in [1, 12] {
        s.render.knobs.lab.scratch_slots = Some(slots);
        let chunked = render(&ctx, &s, &RenderOptions::default()).unwrap();
        assert!(
            whole.hdr == chunked.hdr,
            "{slots} a chunk: the image differs"
        );
        assert!(
            whole.report.bound == chunked.report.bound,
            "{slots} a chunk: the bounds differ"
        );
        assert_eq!(chunked.report.loop_account_overruns, 0);
    }
    assert_clean(ctx);
}

/// A loop account level 1's tests fit and level 2's do not: past the fixed LOOP_SLICE (6,144),
/// a budget over 3,000 lights takes about 90 passes with 256 invocations (level 1) and about
/// 160 over a super tile's list of some 2,500 with 64 (level 2; cull_shared.glsl,
/// budget_loops).
const LIMIT_LEVEL2_CUT: u32 = 6_144 + 120;

/// The adversarial layouts' scene body: clumps touching the floor, a sheet straddling the
/// wall's plane, mixed attenuations, a dense cloud, a tight clump a little over the floor and
/// a cloud high over the room, with a floor and a wall.
fn adversarial_body() -> String {
    let cloud = |count: u32, seed: u32, lo: [f64; 3], hi: [f64; 3], att: &str| {
        format!(
            "[[light_cloud]]\ncount = {count}\nseed = {seed}\nbounds_min = {lo:?}\n\
             bounds_max = {hi:?}\ndiffuse = [0.02, 0.1]\nspecular = [0.0, 0.02]\n\
             attenuation = {att}\n\n"
        )
    };
    [
        // touching the floor: a clump 0.005 to 0.05 over it
        cloud(256, 1, [0.5, 0.005, 0.2], [1.1, 0.05, 0.8], "[1, 0, 1]"),
        // straddling the wall's plane (z = -1.5): half behind it
        cloud(256, 2, [-2.0, 0.2, -1.56], [2.0, 1.6, -1.44], "[1, 0, 1]"),
        // mixed attenuations over the room
        cloud(384, 3, [-3.0, 0.1, -1.4], [3.0, 1.5, 3.0], "[0, 1, 1]"),
        cloud(
            384,
            4,
            [-3.0, 0.1, -1.4],
            [3.0, 1.5, 3.0],
            "[0.3, 0.7, 0.2]",
        ),
        // a dense cloud over the floor
        cloud(1024, 5, [-3.0, 0.1, -1.4], [3.0, 1.5, 3.0], "[1, 0, 1]"),
        // a tight clump 0.3 over the floor: a small group at a short distance
        cloud(64, 6, [-1.02, 0.28, 0.48], [-0.98, 0.32, 0.52], "[1, 0, 1]"),
        // a cloud high over the room: whole groups, third order
        cloud(1024, 7, [-2.0, 6.0, -1.0], [2.0, 7.0, 3.0], "[1, 0, 1]"),
    ]
    .concat()
        + r#"
[[object]]
primitive = "plane"
material = "b"
scale = 3

[[object]]
primitive = "plane"
material = "a"
rotate_deg = [90, 0, 0]
translate = [0, 1.5, -1.5]
scale = 3
"#
}

/// The layouts a far field gets wrong first, through the hierarchy and its third-order groups,
/// seen at a grazing angle (docs/many-lights.md, "Light hierarchy"): a tight clump of lights
/// touching the floor, a sheet of lights straddling a wall's plane (half of them behind it:
/// tiles whose horizon cuts a node), a wall meeting the floor, clouds of three attenuations
/// (nodes that mix them may not join as groups), a dense cloud over the floor, a tight clump
/// a little over it and a cloud high over the room (groups near and far). Under a
/// budget, Phong and Blinn-Phong: check passes with no violation and every bound within the
/// budget, and the frames took whole nodes, third order among them.
#[test]
fn adversarial_layouts_keep_the_bound_through_the_hierarchy() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let body = adversarial_body();
    let mut checker = Checker::default();
    for specular in [
        deferred_phong::scene::SpecularModel::Phong,
        deferred_phong::scene::SpecularModel::Blinn,
    ] {
        let mut s = scene("far_field = true\nlight_tree = true", &body);
        s.render.culling = Culling::Tiled;
        s.render.light_budget = LightBudget::Error(eps);
        s.render.specular = specular;
        s.render.width = 64;
        s.render.height = 40;
        // grazing: 0.35 over the floor, looking along it at the wall
        s.camera.position = glam::DVec3::new(0.4, 0.35, 2.8);
        s.camera.target = glam::DVec3::new(0.0, 0.3, -1.5);
        let r = checked(&mut checker, &ctx, &s);
        println!("{specular:?}: {}", r.to_json());
        keeps_budget(&r, eps, &format!("adversarial, {specular:?}"));
        let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
        let tree = out.report.tree.expect("the frame walked the hierarchy");
        println!("{tree:?}");
        assert!(tree.fallback_tiles < 8 * 5, "{tree:?}");
        assert!(tree.far_nodes_per_tile_mean > 0.0, "{tree:?}");
        assert!(tree.far_nodes_third_order_per_tile_mean > 0.0, "{tree:?}");
    }
    assert_clean(ctx);
}

/// The per-pixel cut (`pixel_cut`: each pixel walks the hierarchy itself, glsl/pixel_cut.glsl)
/// on the adversarial layouts, grazing, Phong and Blinn-Phong: check passes with no violation
/// and every bound within the budget (there, every light is near some pixel: the cut leaves
/// out few, measured 3,303 of 3,392 lights per pixel evaluated). Then a diffuse cloud far over
/// a floor, where groups must go whole: fewer than half the lights (plus groups) per pixel
/// (measured 477 of 2,048, error 7.5e-6 against a bound of 3.9e-3; with a specular part the
/// lobe's nodes must open, 1,869: there is no specular expansion).
#[test]
fn the_per_pixel_cut_keeps_its_bound_on_adversarial_layouts() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let body = adversarial_body();
    let mut checker = Checker::default();
    let knobs = "far_field = true\nlight_tree = true\npixel_cut = true";
    for specular in [
        deferred_phong::scene::SpecularModel::Phong,
        deferred_phong::scene::SpecularModel::Blinn,
    ] {
        let mut s = scene(knobs, &body);
        s.render.culling = Culling::Tiled;
        s.render.light_budget = LightBudget::Error(eps);
        s.render.specular = specular;
        s.render.width = 48;
        s.render.height = 30;
        s.camera.position = glam::DVec3::new(0.4, 0.35, 2.8);
        s.camera.target = glam::DVec3::new(0.0, 0.3, -1.5);
        let r = checked(&mut checker, &ctx, &s);
        println!("{specular:?}: {}", r.to_json());
        keeps_budget(&r, eps, &format!("per-pixel cut, {specular:?}"));
    }
    let far = r#"
[[light_cloud]]
count = 2048
seed = 9
bounds_min = [-3.0, 10.0, -3.0]
bounds_max = [3.0, 12.0, 3.0]
ambient = [0, 0]
diffuse = [0.02, 0.1]
specular = [0, 0]
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 3
"#;
    let mut s = scene(knobs, far);
    s.render.culling = Culling::Tiled;
    s.render.light_budget = LightBudget::Error(eps);
    s.render.width = 24;
    s.render.height = 24;
    s.camera.position = glam::DVec3::new(0.0, 4.0, 0.0);
    s.camera.target = glam::DVec3::ZERO;
    s.camera.up = glam::DVec3::new(0.0, 0.0, -1.0);
    let r = checked(&mut checker, &ctx, &s);
    println!("far cloud: {}", r.to_json());
    keeps_budget(&r, eps, "per-pixel cut, far cloud");
    assert!(
        r.culling.lights_per_pixel_mean < 0.5 * 2048.0,
        "the per-pixel cut took no far group: {}",
        r.to_json()
    );
    assert_clean(ctx);
}

/// A per-pixel walk goes on where the driver's loop limit stops it: 100,000 lights of the
/// bench's down scene, whose walks need more than one dispatch's loop passes at many pixels.
/// Before walks resumed in a later dispatch, what was left at the limit went with its bound,
/// and bounds reached 1,830 at some pixels of this scene at 80x45 (and, counting one pass a
/// look, before `PIXEL_LOOK`, 327 pixels of this frame erred past their bound). Now every
/// walk ends within the budget and no pixel errs past its bound.
#[test]
fn a_per_pixel_walk_past_the_loop_limit_goes_on_in_the_next_dispatch() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/scenes/many-lights-down-100k.toml"
    ))
    .unwrap();
    let mut s =
        deferred_phong::scene::parse_scene(&text, "down 100k", std::path::Path::new(".")).unwrap();
    s.render.width = 24;
    s.render.height = 14;
    for a in [
        "light_error=1/256",
        "specular=phong",
        "light_tree=true",
        "pixel_cut=true",
    ] {
        deferred_phong::settings::apply(&mut s.render, a).unwrap();
    }
    let mut checker = Checker::default();
    let r = checked(&mut checker, &ctx, &s);
    let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = out.report.tree.expect("the frame walked the hierarchy");
    println!("{t:?}\n{}", r.to_json());
    keeps_budget(&r, 1.0 / 256.0, "100k down, per-pixel cut");
    assert!(
        t.pixel_walk_dispatches > 1,
        "no walk needed a second dispatch: {t:?}"
    );
    assert_eq!(t.pixel_walks_cut_short, 0, "{t:?}");
    assert_clean(ctx);
}

/// Resuming changes nothing: the far cloud through the per-pixel cut in one dispatch, and
/// with a loop account small enough that each walk takes several (the lab's `loop_limit`),
/// gives the same image and bounds to the bit (the walk carries everything it needs in its
/// PixelWalk). With an account that lets a dispatch look at one node, the walks run out of
/// dispatches (PIXEL_WALK_DISPATCHES), are cut short, and stay certified.
#[test]
fn a_resumed_per_pixel_walk_is_the_same_walk() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut s = far_cloud_of(
        3000,
        "far_field = true\nlight_tree = true\npixel_cut = true",
        Culling::Tiled,
        deferred_phong::scene::SpecularModel::Phong,
        eps,
    );
    s.render.width = 32;
    s.render.height = 24;
    let whole = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = whole.report.tree.expect("the frame walked the hierarchy");
    assert_eq!(
        (t.pixel_walk_dispatches, t.pixel_walks_cut_short),
        (1, 0),
        "{t:?}"
    );
    // About 100 node looks a dispatch (PIXEL_PASSES = 6,000 - 3,000).
    s.render.knobs.lab.loop_limit = Some(6000);
    let split = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = split.report.tree.expect("the frame walked the hierarchy");
    println!("split: {t:?}");
    assert!(t.pixel_walk_dispatches >= 3, "{t:?}");
    assert_eq!(t.pixel_walks_cut_short, 0, "{t:?}");
    assert!(whole.hdr == split.hdr, "the split walks' image differs");
    assert!(
        whole.report.bound == split.report.bound,
        "the split walks' bounds differ"
    );
    // One look a dispatch (PIXEL_PASSES 65 against a look's 27 and a leaf's 33): cut short.
    s.render.knobs.lab.loop_limit = Some(130);
    let mut checker = Checker::default();
    let r = checked(&mut checker, &ctx, &s);
    let out = render(&ctx, &s, &RenderOptions::default()).unwrap();
    let t = out.report.tree.expect("the frame walked the hierarchy");
    println!("cut short: {t:?}\n{}", r.to_json());
    assert!(t.pixel_walks_cut_short > 0, "{t:?}");
    assert!(r.pass, "{}", r.to_json());
    assert_eq!(r.culling.bound_violations, 0, "{}", r.to_json());
    assert_clean(ctx);
}
