//! The check must be able to fail: wrong pixels, lost geometry, NaN and a wrong model are
//! each caught.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{compare, CheckSettings};
use deferred_phong::frame::Frame;
use deferred_phong::renderer::{render_frame, RenderOptions, RenderOutput};
use deferred_phong::scene::SpecularModel;

fn rendered() -> (Frame, RenderOutput) {
    let s = scene(
        "specular = \"phong\"",
        r#"
[[light]]
type = "point"
position = [1, 2, 2]
[[light]]
type = "ambient"
intensity = 0.1
[[object]]
primitive = "sphere"
material = "a"
shading = "phong"
"#,
    );
    let frame = Frame::new(&s);
    let ctx = ctx();
    let out = render_frame(
        &ctx,
        &frame,
        &RenderOptions {
            read_gbuffer: true,
            lighting_repeats: 1,
        },
    )
    .unwrap();
    assert_clean(ctx);
    (frame, out)
}

fn lit_pixel(out: &RenderOutput) -> usize {
    out.hdr
        .iter()
        .position(|p| p[0] > 0.2)
        .expect("a lit pixel")
}

#[test]
fn unmodified_render_passes() {
    let (frame, out) = rendered();
    assert!(compare(&frame, &out, &CheckSettings::for_frame(&frame)).pass);
}

#[test]
fn one_percent_error_in_one_pixel_fails() {
    let (frame, mut out) = rendered();
    let i = lit_pixel(&out);
    out.hdr[i][1] *= 1.01;
    let r = compare(&frame, &out, &CheckSettings::for_frame(&frame));
    assert!(!r.pass);
    assert_eq!(r.end_to_end.pixels_failed, 1);
    assert_eq!(r.shading_only.pixels_failed, 1);
    // A well-conditioned pixel: f32 rounding of its inputs does not explain 1%.
    assert_eq!(r.end_to_end.pixels_wrong, 1);
    assert_eq!(r.shading_only.pixels_wrong, 1);
    assert_eq!(r.end_to_end.pixels_ill_conditioned, 0);
    let w = frame.width as usize;
    assert_eq!(
        r.end_to_end.worst_pixel,
        Some(((i % w) as u32, (i / w) as u32))
    );
}

#[test]
fn nan_is_counted_and_fails() {
    let (frame, mut out) = rendered();
    let i = lit_pixel(&out);
    out.hdr[i][0] = f32::NAN;
    let r = compare(&frame, &out, &CheckSettings::for_frame(&frame));
    assert!(!r.pass);
    assert_eq!(r.end_to_end.nan_count, 1);
}

#[test]
fn lost_geometry_exceeds_the_exclusion_limit() {
    let (frame, mut out) = rendered();
    // Pretend the GPU drew nothing over a block of covered pixels.
    let g = out.gbuffer.as_mut().unwrap();
    let mut n = 0;
    for ids in g.ids.iter_mut().filter(|i| i[0] != 0).take(200) {
        ids[0] = 0;
        n += 1;
    }
    assert_eq!(n, 200);
    let r = compare(&frame, &out, &CheckSettings::for_frame(&frame));
    assert!(!r.pass && r.end_to_end.pixels_excluded >= 200);
}

#[test]
fn wrong_specular_model_in_the_reference_fails() {
    let (mut frame, out) = rendered();
    frame.specular = SpecularModel::Blinn; // the GPU rendered Phong
    let r = compare(&frame, &out, &CheckSettings::for_frame(&frame));
    assert!(!r.pass && r.shading_only.pixels_failed > 10);
}

/// The tolerance of a pixel comes from its own terms: a shininess-1e6 bead elsewhere in the
/// scene (whose highlight f32's pow may get 33% wrong) must not hide a 1% error on a
/// shininess-32 object, and a spot light with exponent 1e4 on the bead's side does not either.
#[test]
fn a_one_percent_error_is_caught_beside_a_shininess_1e6_bead() {
    let s = parse(
        r#"
[render]
width = 64
height = 48
specular = "phong"

[camera]
position = [0.3, 1.2, 4.5]
target = [0, 0.2, 0]
fov_deg = 40

[[material]]
name = "plain"
ka = 0.1
kd = [0.6, 0.5, 0.4]
ks = 0.5
shininess = 32

[[material]]
name = "bead"
ka = 0.1
kd = 0.3
ks = 1
shininess = 1e6

[[light]]
type = "point"
position = [1, 2, 2]

[[light]]
type = "spot"
position = [1.5, 2, 0]
direction = [0, -1, 0]
cutoff_deg = 30
exponent = 1e4

[[object]]
primitive = "sphere"
material = "plain"
translate = [-0.5, 0.2, 0]
scale = 0.8

[[object]]
primitive = "sphere"
material = "bead"
translate = [1.3, 0.2, 0]
scale = 0.2
"#,
    );
    let frame = Frame::new(&s);
    let ctx = ctx();
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let mut out = render_frame(&ctx, &frame, &options).unwrap();
    assert_clean(ctx);
    let settings = CheckSettings::for_frame(&frame);
    let report = compare(&frame, &out, &settings);
    assert!(report.pass, "{}", report.to_json());
    // A lit pixel of the shininess-32 sphere (object id 1), made 1% too bright.
    let g = out.gbuffer.as_ref().unwrap();
    let i = (0..out.hdr.len())
        .find(|&i| g.ids[i][0] == 1 && out.hdr[i][0] > 0.2)
        .expect("a lit pixel of the plain sphere");
    out.hdr[i][0] *= 1.01;
    let report = compare(&frame, &out, &settings);
    assert!(!report.pass, "a 1% error passed: {}", report.to_json());
    assert!(report.end_to_end.pixels_failed >= 1);
    assert!(report.end_to_end.pixels_wrong >= 1 && report.shading_only.pixels_wrong >= 1);
}

/// A dim light 1e-4 above a floor 1000 units from the eye (f32 resolves 6e-5 there): the
/// pixels next to it are ill-conditioned and pass as such, while a 2% error on a pixel far
/// from it (lit by a directional light; the dim one adds < 1e-7 there) is still wrong.
#[test]
fn ill_conditioned_pixels_pass_but_do_not_hide_a_wrong_one() {
    let s = deferred_phong::scene::parse_scene(
        r#"
[render]
width = 33
height = 33
[camera]
position = [0, 1000, 0.001]
target = [0, 0, 0]
fov_deg = 0.01
near = 1
far = 2000
[[material]]
name = "a"
ka = 0
kd = 0.8
ks = 0.5
shininess = 32
[[light]]
type = "point"
position = [0.00003, 0.0001, 0.00002]
attenuation = [1, 0, 0]
diffuse = 1e-6
specular = 1e-6
[[light]]
type = "directional"
direction = [0.3, -1, 0.2]
[[object]]
primitive = "plane"
material = "a"
scale = 3
"#,
        "ill.toml",
        std::path::Path::new("."),
    )
    .unwrap();
    let frame = Frame::new(&s);
    let ctx = ctx();
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let mut out = render_frame(&ctx, &frame, &options).unwrap();
    assert_clean(ctx);
    let settings = CheckSettings::for_frame(&frame);
    let report = compare(&frame, &out, &settings);
    let e = &report.end_to_end;
    assert!(report.pass, "{}", report.to_json());
    assert!(
        e.pixels_ill_conditioned > 0 && e.pixels_wrong == 0,
        "{}",
        report.to_json()
    );
    // The corner pixel is 0.12 from the dim light: well conditioned.
    assert!(out.hdr[0][0] > 0.1, "{:?}", out.hdr[0]);
    out.hdr[0][0] *= 1.02;
    let report = compare(&frame, &out, &settings);
    assert!(!report.pass, "{}", report.to_json());
    assert_eq!(report.end_to_end.pixels_wrong, 1, "{}", report.to_json());
}
