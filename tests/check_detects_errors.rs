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

/// A Gouraud vertex exactly at a point light under pure 1/d^2 falloff, in f32 as in f64
/// (the camera at the origin, the sphere's pole turned to it): its colour is ~1e31 and the
/// rasterizer interpolates it over the pole's triangles in f32. A vertex-lit pixel's
/// end-to-end tolerance scales with the largest vertex colour its triangle interpolates
/// (issue 29, item 9): without that term 4 of these pixels were beyond their ledger; now none
/// is, and an error of a fraction of the colour's ulps passes where rtol alone would fail.
#[test]
fn a_vertex_lit_pixel_is_held_to_its_largest_vertex_colour() {
    let s = parse(
        r#"
[render]
width = 200
height = 150
[camera]
position = [0, 0, 0]
target = [0, 0, -1]
fov_deg = 10
[[material]]
name = "m"
ka = 0.2
kd = 0.6
ks = 0.3
shininess = 16
[[light]]
type = "point"
position = [0, 0, -4]
ambient = 0.3
diffuse = 0.8
specular = 0.5
attenuation = [1, 0, 0]
[[object]]
primitive = "sphere"
segments = [12, 6]
translate = [0, 0, -5]
rotate_deg = [90, 0, 0]
material = "m"
shading = "gouraud"
"#,
    );
    let frame = Frame::new(&s);
    let ctx = ctx();
    let mut out = render_frame(
        &ctx,
        &frame,
        &RenderOptions {
            read_gbuffer: true,
            lighting_repeats: 1,
        },
    )
    .unwrap();
    assert_clean(ctx);
    let settings = CheckSettings::for_frame(&frame);
    let before = compare(&frame, &out, &settings);
    assert!(before.pass, "{}", before.summary());
    assert_eq!(before.end_to_end.pixels_failed, 0, "{}", before.summary());
    // The reference knows each vertex-lit pixel's largest vertex colour: take the pixel
    // where it most exceeds the value interpolated.
    let reference = deferred_phong::reference::render_reference(&frame, 0.0);
    let (i, v, m) = reference
        .pixels
        .iter()
        .enumerate()
        .map(|(i, p)| (i, p.shaded.value.x, p.shaded.vertex_max.x))
        .filter(|&(_, v, m)| v > 0.0 && m.is_finite())
        .max_by(|a, b| (a.2 / a.1).total_cmp(&(b.2 / b.1)))
        .unwrap();
    assert!(m > 1e25 && m > 1e3 * v, "the pole: {m} over a pixel of {v}");
    let ulps = deferred_phong::check::INTERP_ULPS * f32::EPSILON as f64;
    let f32_max = before.end_to_end.ledger.source_max()[0].1;
    assert!(f32_max >= ulps * m, "ledger {f32_max} against {}", ulps * m);
    // That pixel's interpolated colour moved by a quarter of the interpolation bound (in the
    // G-buffer and, copied, in the output): beyond rtol of its own value, within the
    // tolerance of its triangle's colours.
    let delta = 0.25 * ulps * m;
    let v = out.hdr[i][0] as f64;
    assert!(
        delta > 2.0 * settings.end_to_end.rtol * v,
        "{delta} against {v}"
    );
    out.hdr[i][0] = (v + delta) as f32;
    if let Some(g) = out.gbuffer.as_mut() {
        g.color[i][0] = out.hdr[i][0];
    }
    let after = compare(&frame, &out, &settings);
    assert!(after.pass, "{}", after.summary());
    assert_eq!(after.end_to_end.pixels_failed, 0, "{}", after.summary());
}
