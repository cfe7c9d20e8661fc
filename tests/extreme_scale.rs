//! The whole scene scaled by 1e-20 and by 1e20 (camera, near/far, objects, lights; no distance
//! falloff, so the true image does not change): lavapipe's `length()` would underflow or
//! overflow there (the Gouraud object lost all but its ambient term at 1e-20, everything went
//! dark at 1e20). With the overflow-free lengths the image equals the unscaled one within f32
//! rounding, and `check` passes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::scene::Scene;

const BODY: &str = r#"
[[light]]
type = "point"
position = [-1.5, 2.5, 2]
diffuse = [0.9, 0.8, 0.7]

[[light]]
type = "spot"
position = [1, 3, 1]
direction = [-0.2, -1, -0.3]
cutoff_deg = 40
exponent = 2

[[object]]
primitive = "sphere"
material = "a"
translate = [-0.6, 0.4, 0]
scale = 0.6

[[object]]
primitive = "sphere"
material = "b"
shading = "gouraud"
translate = [0.8, 0.4, 0]
scale = 0.5

[[object]]
primitive = "cube"
material = "b"
shading = "flat"
translate = [0, -0.6, -1]
scale = [2, 0.2, 1]
"#;

fn scaled(s: &Scene, k: f64) -> Scene {
    deferred_phong::tools::stress::scaled(s.clone(), k)
}

#[test]
fn a_scene_scaled_by_1e_minus_20_and_1e20_renders_as_unscaled() {
    let base = scene("", BODY);
    let reference = render_image(&base);
    for k in [1e-20, 1e20] {
        let s = scaled(&base, k);
        let report = check_passes(&s);
        assert_eq!(report.end_to_end.nan_count + report.end_to_end.inf_count, 0);
        let img = render_image(&s);
        let diff = mean_diff(&img, &reference);
        let brightest = max_channel(&reference) as f64;
        // Rasterization of the scaled geometry moves edges by a pixel here and there; the
        // shading itself agrees to f32 rounding. Lost terms would be a large difference.
        assert!(diff < 2e-3 * brightest, "scale {k:e}: mean diff {diff:e}");
    }
}

/// near = 1e-6 with far = 1e6 z-fought under a conventional [0, 1] depth mapping (514 of
/// 14,400 pixels showed the floor through the objects); reversed-Z resolves it, and a far of
/// 1e300 becomes an infinite far plane.
#[test]
fn a_huge_depth_range_does_not_z_fight() {
    let body = r#"
[[light]]
type = "point"
position = [2, 4, 3]

[[object]]
primitive = "sphere"
material = "a"
translate = [0, 0.5, 0]

[[object]]
primitive = "cube"
material = "b"
translate = [1.2, 0.3, 0.5]
scale = 0.3

[[object]]
primitive = "plane"
material = "b"
scale = 4
"#;
    for far in [1e6, 1e300] {
        let mut s = scene("", body);
        s.camera.near = 1e-6;
        s.camera.far = far;
        let report = check_passes(&s);
        assert!(
            report.end_to_end.pixels_excluded <= 8,
            "far {far:e}: {} pixels disagree on the visible surface",
            report.end_to_end.pixels_excluded
        );
    }
}

/// In-range inputs whose products leave f32 (k_a 1e30 under an ambient light of 1e30; a spot
/// of 3e38 whose cone misses everything, where `0 * Inf` must give 0): such pixels are written
/// as f32::MAX and counted, never as Inf or NaN (Gouraud interpolation included), the rest of
/// the image is untouched, and `check` agrees where the f64 reference is beyond f32 too.
/// (The `stress` catalogue also covers a huge diffuse term, whose terminator pixels are the
/// ill-conditioned ones.)
#[test]
fn radiance_beyond_f32_saturates_and_is_counted_never_nan() {
    let s = parse(
        r#"
[render]
width = 64
height = 48

[camera]
position = [0, 1.2, 4.5]
target = [0, 0.2, 0]
fov_deg = 40

[[material]]
name = "hot"
ka = 1e30
kd = 0.5
ks = 0.5

[[material]]
name = "plain"
ka = 0
kd = [0.6, 0.5, 0.4]
ks = 0.3

[[light]]
type = "ambient"
intensity = 1e30

[[light]]
type = "point"
position = [1, 3, 3]

[[light]]
type = "spot"
position = [0, 3, 0]
direction = [0, 1, 0]
cutoff_deg = 10
diffuse = 3e38
specular = 3e38

[[object]]
primitive = "sphere"
material = "hot"
translate = [-0.8, 0.3, 0]
scale = 0.5

[[object]]
primitive = "sphere"
material = "hot"
shading = "gouraud"
translate = [0, 0.3, 0]
scale = 0.5

[[object]]
primitive = "sphere"
material = "plain"
translate = [0.8, 0.3, 0]
scale = 0.5
"#,
    );
    let ctx = ctx();
    let out = deferred_phong::renderer::render(&ctx, &s, &Default::default()).unwrap();
    assert_clean(ctx);
    assert!(
        out.report.saturated_pixels > 100,
        "{} saturated",
        out.report.saturated_pixels
    );
    assert!(
        out.hdr.iter().all(|p| p[..3].iter().all(|c| c.is_finite())),
        "Inf or NaN written"
    );
    // The plain sphere is lit normally: some pixels are bright but far from f32's limit.
    assert!(out.hdr.iter().any(|p| p[0] > 0.05 && p[0] < 10.0));
    let report = check_passes(&s);
    assert_eq!(
        report.end_to_end.pixels_saturated,
        out.report.saturated_pixels
    );
}

/// A light whose three terms each approach f32's largest value under a small falloff
/// (intensities 3e38, `c = 1e3`): the bracket `k_a L_a + k_d (n.l) L_d + k_s spec L_s`
/// overflows f32 although the light's contribution (about 1e36) does not. Where the bracket
/// overflowed, the shader scales each term by the falloff first: no pixel saturates and the
/// image passes check (without, 94 of 768 pixels at 32x24 saturated and were called wrong:
/// issue 18's first class). Per fragment and per vertex.
#[test]
fn a_bracket_beyond_f32_under_a_small_falloff_is_not_saturated() {
    for shading in ["phong", "gouraud"] {
        let s = parse(&format!(
            r#"
[render]
width = 48
height = 36

[camera]
position = [0, 1.5, 4]
target = [0, 0, 0]
fov_deg = 45

[[material]]
name = "m"
ka = 1
kd = 1
ks = 1
shininess = 4

[[light]]
type = "point"
position = [0, 2, 1]
ambient = 3e38
diffuse = 3e38
specular = 3e38
attenuation = [0, 0, 1e3]

[[light]]
type = "point"
position = [1, 2, 1]
ambient = 1e37
diffuse = 1e37
specular = 1e37
attenuation = [0, 0, 2e3]

[[object]]
primitive = "sphere"
material = "m"
shading = "{shading}"
"#
        ));
        let report = check_passes(&s);
        assert_eq!(report.end_to_end.pixels_saturated, 0, "{shading}");
        // the lit pixels are as bright as the physics says (about 1e35), not dark
        let brightest = max_channel(&render_image(&s));
        assert!(
            brightest > 1e34 && brightest.is_finite(),
            "{shading}: {brightest}"
        );
    }
}

/// A plane seen straight down at odd image sizes: its triangles' diagonals run exactly through
/// pixel centres. The reference follows the device's top-left rule, so no pixel disagrees on
/// which triangle it shows (before, 41 of 1,089 did at 33x33 and the check failed).
#[test]
fn pixel_centre_ties_follow_the_top_left_rule() {
    for side in [33u32, 65] {
        let s = parse(&format!(
            r#"
[render]
width = {side}
height = {side}
[camera]
position = [0, 4, 0]
target = [0, 0, 0]
up = [0, 0, -1]
fov_deg = 40
[[light]]
type = "point"
position = [0.3, 2, 0.2]
[[object]]
primitive = "plane"
segments = [4, 4]
scale = 2
"#
        ));
        let report = check_passes(&s);
        assert_eq!(report.end_to_end.pixels_excluded, 0, "{side}x{side}");
    }
}

fn two_faces(gap: f64) -> deferred_phong::scene::Scene {
    parse(&format!(
        r#"
[render]
width = 64
height = 48
[camera]
position = [0, 2, 3]
target = [0, 0, 0]
[[material]]
name = "red"
kd = [0.8, 0.1, 0.1]
[[material]]
name = "blue"
kd = [0.1, 0.1, 0.8]
[[light]]
type = "point"
position = [0.5, 2, 1]
[[object]]
primitive = "plane"
material = "red"
scale = 2
[[object]]
primitive = "plane"
material = "blue"
translate = [0, {gap}, 0]
scale = 2
"#
    ))
}

/// Two faces 2e-9 apart: no depth buffer can tell which is in front, so whichever the device
/// shows is compared against that face (2,188 pixels were excluded before, failing the
/// check). 0.01 apart nothing is ambiguous, and showing the farther face is still caught.
#[test]
fn faces_closer_than_the_depth_resolution_are_ambiguous_not_wrong() {
    let report = check_passes(&two_faces(2e-9));
    assert!(report.end_to_end.pixels_depth_ambiguous > 500);
    assert_eq!(report.end_to_end.pixels_excluded, 0);

    let s = two_faces(0.01);
    let frame = deferred_phong::frame::Frame::new(&s);
    let ctx = ctx();
    let options = deferred_phong::renderer::RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let mut out = deferred_phong::renderer::render_frame(&ctx, &frame, &options).unwrap();
    assert_clean(ctx);
    let settings = deferred_phong::check::CheckSettings::for_frame(&frame);
    let report = deferred_phong::check::compare(&frame, &out, &settings);
    assert!(report.pass && report.end_to_end.pixels_depth_ambiguous == 0);
    // Pretend the device showed the farther (red, object 1) face in many pixels.
    let g = out.gbuffer.as_mut().unwrap();
    let mut changed = 0;
    for ids in g.ids.iter_mut().filter(|i| i[0] == 2).take(200) {
        ids[0] = 1;
        changed += 1;
    }
    assert_eq!(changed, 200);
    let report = deferred_phong::check::compare(&frame, &out, &settings);
    assert!(
        !report.pass,
        "wrong visibility passed: {}",
        report.to_json()
    );
    assert_eq!(report.end_to_end.pixels_depth_ambiguous, 0);
}

/// A mirror of shininess 1e30 seen head on, lit from the eye (issue 18): f32 rounds the
/// highlight's base `r.v` of the pixels near the axis to exactly 1 (lobe 1) where f64 keeps
/// `1 - 1e-12` (lobe 0). No perturbation of the inputs reaches 1 in f64; the classifier's
/// rounding range of f32's own results does, so those pixels are ill-conditioned, not wrong,
/// and a 2% error on a pixel away from the lobe is still wrong.
#[test]
fn a_highlight_f32_aligns_exactly_is_ill_conditioned() {
    let mirror = |shininess: &str| {
        parse(&format!(
            r#"
[render]
width = 33
height = 33
[camera]
position = [0, 4, 0]
target = [0, 0, 0]
up = [0, 0, -1]
fov_deg = 0.02
[[light]]
type = "point"
position = [0, 4, 0]
diffuse = 0.5
specular = 1
[[material]]
name = "mirror"
ka = 0
kd = 0.2
ks = 1
shininess = {shininess}
[[object]]
primitive = "plane"
material = "mirror"
scale = 2
"#
        ))
    };
    let r = check_passes(&mirror("1e30"));
    let (e, sh) = (&r.end_to_end, &r.shading_only);
    println!("{}", r.to_json());
    assert!(e.pixels_ill_conditioned > 100 && sh.pixels_ill_conditioned > 100);
    assert!(
        e.max_abs_error > 0.5,
        "the lobe is there: {}",
        e.max_abs_error
    );
    // Shininess 1e30 makes every pixel of this image aligned; at shininess 1 nothing is
    // ill-conditioned and an injected 2% is wrong.
    let s = mirror("1");
    let ctx = ctx();
    let frame = deferred_phong::frame::Frame::new(&s);
    let mut out = deferred_phong::renderer::render_frame(
        &ctx,
        &frame,
        &deferred_phong::renderer::RenderOptions {
            read_gbuffer: true,
            lighting_repeats: 1,
        },
    )
    .unwrap();
    let settings = deferred_phong::check::CheckSettings::for_frame(&frame);
    assert!(deferred_phong::check::compare(&frame, &out, &settings).pass);
    out.hdr[16 * 33 + 3][0] *= 1.02;
    let bad = deferred_phong::check::compare(&frame, &out, &settings);
    assert_eq!(bad.end_to_end.pixels_wrong, 1, "{}", bad.to_json());
    drop(out);
    assert_clean(ctx);
}
