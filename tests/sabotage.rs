//! Sabotage: the culling pass's certified bounds made unsound on purpose (the lab's
//! `Knobs::lab`, compiled into the culling shaders only when set) must be caught by
//! `check`. A certificate the checker would accept however wrong it is proves nothing; these
//! tests show that a bound shrunk below what the dropped or expanded lights really add is a
//! failed check with bound violations, while the same frame with the sound bound passes.
//! (How far a bound may be shrunk before that shows is a measure of its slack: the specular
//! bound has almost none at a highlight, the far field's remainder about 7x.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{CheckOptions, CheckReport, Checker};
use deferred_phong::scene::{Culling, LightBudget, Scene};
use deferred_phong::settings::LabHooks;

fn checked(checker: &mut Checker, ctx: &deferred_phong::vk::Context, s: &Scene) -> CheckReport {
    checker.check(ctx, s, &CheckOptions::default()).unwrap()
}

/// A floor seen from straight above with one specular-only light above it, between camera
/// and floor, so that its highlight lies inside the image; a cutoff above the light's bound
/// drops it from every tile, and each pixel's certified bound is then that light's bound
/// over its tile. At the highlight the bound is nearly attained (the tile's cones are narrow,
/// the lobe's peak is 1), so half of it is less than what the light adds there.
fn highlight(specular: &str) -> Scene {
    let mut s = scene(
        &format!("specular = \"{specular}\"\nculling = \"tiled\"\nlight_cutoff = 4"),
        r#"
[[light]]
type = "point"
position = [0.15, 1.0, 0.1]
ambient = 0
diffuse = 0
specular = 1.0
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 3
"#,
    );
    s.camera.position = glam::DVec3::new(0.0, 3.0, 0.0);
    s.camera.target = glam::DVec3::ZERO;
    s.camera.up = glam::DVec3::new(0.0, 0.0, -1.0);
    s
}

/// The specular bound halved (`SABOTAGE_SPECULAR` = 1/2): check fails with violations at the
/// highlight, Phong and Blinn-Phong; with the sound bound the same frame passes with none.
#[test]
fn a_halved_specular_bound_is_caught() {
    let _one = one_at_a_time();
    let ctx = ctx();
    for specular in ["phong", "blinn"] {
        let mut checker = Checker::default();
        let mut s = highlight(specular);
        let sound = checked(&mut checker, &ctx, &s);
        println!("{specular}, sound: {}", sound.to_json());
        assert!(sound.pass, "{specular}: {}", sound.to_json());
        assert_eq!(sound.culling.bound_violations, 0, "{}", sound.to_json());
        assert!(
            sound.culling.bound_max > 0.0 && sound.culling.lights_per_pixel_max == 0,
            "the light must be dropped from every tile: {}",
            sound.to_json()
        );
        s.render.knobs.lab = LabHooks {
            specular_divisor: 2,
            ..LabHooks::default()
        };
        let bad = checked(&mut checker, &ctx, &s);
        println!("{specular}, specular bound / 2: {}", bad.to_json());
        assert!(
            !bad.pass,
            "{specular}: a halved specular bound passed: {}",
            bad.to_json()
        );
        assert!(bad.culling.bound_violations > 0, "{}", bad.to_json());
    }
    assert_clean(ctx);
}

/// Lights over a floor, seen from above, under a certified budget with the far field: most
/// of each tile's lights join its expansion, whose remainder is most of the bound.
fn far_floor(count: u32, eps: f64) -> Scene {
    let mut s = scene(
        "culling = \"tiled\"\nspecular = \"phong\"",
        &format!(
            r#"
[[light_cloud]]
count = {count}
seed = 7
bounds_min = [-3, 0.6, -3]
bounds_max = [3, 1.2, 3]
ambient = [0, 0]
diffuse = [0.1, 0.3]
specular = [0, 0]
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 5
"#
        ),
    );
    s.render.light_budget = LightBudget::Error(eps);
    s.render.culling = Culling::Tiled;
    s.render.width = 64;
    s.render.height = 64;
    s.camera.position = glam::DVec3::new(0.0, 4.0, 0.0);
    s.camera.target = glam::DVec3::ZERO;
    s.camera.up = glam::DVec3::new(0.0, 0.0, -1.0);
    s
}

/// The far field's remainders (one light's, eq:far-remainder and eq:far-remainder-3; the
/// hierarchy's groups share the factor) shrunk 100x: the budget takes nearer lights into the
/// expansion than it may, and check fails with violations. Shrunk 10x (and 4x), it is not
/// caught, and cannot be on any scene: the remainder bounds every pixel of the tile and every
/// light position at once, and the expansion's real error reaches at most 0.145 of it for one
/// light (src/far_field.rs's tests, over 6,000 patches), so a bound shrunk by less than about
/// 7x still covers the error. Measured here: 10x, error 4.1e-4 and no violation; 100x, 10
/// violations (docs/many-lights.md, "Sabotage").
#[test]
fn shrunk_far_field_remainders_are_caught() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut checker = Checker::default();
    let mut s = far_floor(FAR_LIGHTS, eps);
    let sound = checked(&mut checker, &ctx, &s);
    println!("sound: {}", sound.to_json());
    assert!(sound.pass, "{}", sound.to_json());
    assert_eq!(sound.culling.bound_violations, 0, "{}", sound.to_json());
    for divisor in [10, 100] {
        s.render.knobs.lab = LabHooks {
            remainder_divisor: divisor,
            ..LabHooks::default()
        };
        let bad = checked(&mut checker, &ctx, &s);
        println!(
            "remainders / {divisor}: violations {}, error {} against bound {}",
            bad.culling.bound_violations, bad.end_to_end.max_abs_error, bad.culling.bound_max
        );
        if divisor == 100 {
            assert!(
                !bad.pass && bad.culling.bound_violations > 0,
                "remainders shrunk 100x passed: {}",
                bad.to_json()
            );
        }
    }
    assert_clean(ctx);
}

/// The per-pixel cut's group remainders (eq:pixel-group-remainder) shrunk: pixels take nearer
/// groups than they may, and check fails with violations; sound, the same frame passes.
/// Measured here: 100x, no violation (error 2.5e-4); 1000x, 2 violations (error 2.7e-3
/// against a bound of 3.9e-3); 10000x, 757: the per-pixel remainder's slack on this floor is
/// between 100x and 1000x (docs/many-lights.md, "Per-pixel cut"). The test holds 10000x.
#[test]
fn shrunk_per_pixel_remainders_are_caught() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 256.0;
    let mut checker = Checker::default();
    let mut s = far_floor(FAR_LIGHTS, eps);
    s.render.knobs.light_tree = true;
    s.render.knobs.pixel_cut = true;
    s.render.width = 32;
    s.render.height = 32;
    let sound = checked(&mut checker, &ctx, &s);
    println!("sound: {}", sound.to_json());
    assert!(sound.pass, "{}", sound.to_json());
    assert_eq!(sound.culling.bound_violations, 0, "{}", sound.to_json());
    for divisor in [100u32, 1000, 10000] {
        s.render.knobs.lab = LabHooks {
            remainder_divisor: divisor,
            ..LabHooks::default()
        };
        let bad = checked(&mut checker, &ctx, &s);
        println!(
            "remainders / {divisor}: violations {}, error {} against bound {}, lights {}",
            bad.culling.bound_violations,
            bad.end_to_end.max_abs_error,
            bad.culling.bound_max,
            bad.culling.lights_per_pixel_mean
        );
        if divisor == 10000 {
            assert!(
                !bad.pass && bad.culling.bound_violations > 0,
                "per-pixel remainders shrunk {divisor}x passed: {}",
                bad.to_json()
            );
        }
    }
    assert_clean(ctx);
}

/// 200 lights, 0.6 to 1.2 over the floor, a tenth to three tenths bright: most of a tile's
/// lights go into its far field.
const FAR_LIGHTS: u32 = 200;

/// A floor seen from above under a cloud of specular-only lights (Blinn-Phong), with a loose
/// certified budget and the far field: most lights are left out, each shaded at the midpoint
/// of its highlight's interval over the tile ([specular_lower, S], cull_lists.glsl). That
/// lower bound doubled (`SABOTAGE_SPECULAR_FLOOR`) moves every midpoint up past what the half
/// widths in the bound cover: check fails with violations (measured: 238 at 2x, 2,072 at 4x),
/// where the sound frame passes with none (error 0.088 against a bound of 0.104) and leaves
/// more than half the lights out.
#[test]
fn a_raised_specular_floor_is_caught() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let eps = 1.0 / 8.0;
    let mut s = scene(
        "culling = \"tiled\"\nspecular = \"blinn\"",
        r#"
[[light_cloud]]
count = 600
seed = 3
bounds_min = [-2, 0.8, -2]
bounds_max = [2, 1.4, 2]
ambient = [0, 0]
diffuse = [0, 0]
specular = [0.05, 0.1]
attenuation = [1, 0, 1]

[[object]]
primitive = "plane"
material = "b"
scale = 5
"#,
    );
    s.render.light_budget = LightBudget::Error(eps);
    s.render.width = 48;
    s.render.height = 48;
    s.camera.position = glam::DVec3::new(0.0, 4.0, 0.0);
    s.camera.target = glam::DVec3::ZERO;
    s.camera.up = glam::DVec3::new(0.0, 0.0, -1.0);
    let mut checker = Checker::default();
    let sound = checked(&mut checker, &ctx, &s);
    println!("sound: {}", sound.to_json());
    assert!(sound.pass, "{}", sound.to_json());
    assert_eq!(sound.culling.bound_violations, 0, "{}", sound.to_json());
    assert!(
        sound.culling.lights_per_pixel_mean < 300.0,
        "most lights must be left out: {}",
        sound.to_json()
    );
    s.render.knobs.lab = LabHooks {
        specular_floor_factor: 2,
        ..LabHooks::default()
    };
    let bad = checked(&mut checker, &ctx, &s);
    println!("specular floor x 2: {}", bad.to_json());
    assert!(
        !bad.pass,
        "a doubled specular floor passed: {}",
        bad.to_json()
    );
    assert!(bad.culling.bound_violations > 0, "{}", bad.to_json());
    assert_clean(ctx);
}
