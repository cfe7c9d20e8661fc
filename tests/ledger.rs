//! The error ledger (docs/accuracy.md, "The error ledger"): each lossy knob's model bounds
//! what the knob measurably does on every pixel of a set of scenes (so `check` passes them),
//! a model shrunk below the knob's real error fails, and an error the knobs do not explain
//! still fails.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{check, compare, CheckSettings};
use deferred_phong::frame::Frame;
use deferred_phong::renderer::{render_frame, RenderOptions};
use deferred_phong::scene::{builtin_scene, load_scene, Scene};
use deferred_phong::settings::apply;

/// The knobs whose error the ledger models, alone and all together.
const LOSSY: [&[&str]; 6] = [
    &["normals=oct8"],
    &["normals=oct16"],
    &["positions=depth"],
    &["hdr=f16"],
    &["precision=f16"],
    &[
        "normals=oct8",
        "positions=depth",
        "hdr=f16",
        "precision=f16",
    ],
];

fn scenes() -> Vec<(&'static str, Scene)> {
    let mut builtin = builtin_scene();
    builtin.render.width = 96;
    builtin.render.height = 72;
    let mut features = load_scene(&scenes_dir().join("all_features.toml")).unwrap();
    features.render.width = 80;
    features.render.height = 60;
    let cloud = floor_sphere_torus(
        r#"
[[light_cloud]]
count = 24
seed = 5
bounds_min = [-3, 0.3, -3]
bounds_max = [3, 1.5, 3]
diffuse = [[0.1, 0.1, 0.1], [0.5, 0.5, 0.5]]
specular = [[0.1, 0.1, 0.1], [0.5, 0.5, 0.5]]
attenuation = [0.5, 0.2, 1]
"#,
    );
    vec![
        ("built-in", builtin),
        ("all_features.toml", features),
        ("cloud", cloud),
    ]
}

fn with(scene: &Scene, knobs: &[&str]) -> Scene {
    let mut s = scene.clone();
    for k in knobs {
        apply(&mut s.render, k).unwrap();
    }
    s
}

/// Every lossy knob passes `check` on every scene: no pixel's error exceeds its ledger, and
/// the knob's term is part of it.
#[test]
fn each_lossy_knob_stays_within_its_ledger() {
    let ctx = ctx();
    for (name, scene) in scenes() {
        for knobs in LOSSY {
            let s = with(&scene, knobs);
            let r = check(&ctx, &s).unwrap();
            let j = r.to_json();
            println!(
                "{name} {knobs:?}: max abs {:.3e}, bound max {:.3e}, ledger {}",
                r.end_to_end.max_abs_error,
                r.end_to_end.ledger.bound_max(),
                j["ledger"]
            );
            assert!(r.pass, "{name} {knobs:?}: {j}");
            assert_eq!(r.end_to_end.pixels_wrong + r.shading_only.pixels_wrong, 0);
            // The knob's source is in the ledger (end to end, where it acts).
            for k in knobs.iter() {
                // The ledger's sources are named for the knobs.
                let source = k.split('=').next().unwrap();
                let max = j["ledger"][source]["max"].as_f64().unwrap();
                assert!(max > 0.0, "{name} {k}: no {source} term in {}", j["ledger"]);
            }
        }
    }
    assert_clean(ctx);
}

/// A knob's model shrunk below what the knob really does fails `check`: the models are not
/// vacuous. (oct16 and depth move the built-in scene less than f32's own tolerance already
/// allows, so shrinking their models cannot fail; docs/accuracy.md.)
#[test]
fn a_shrunk_model_fails() {
    let ctx = ctx();
    let mut scene = builtin_scene();
    scene.render.width = 96;
    scene.render.height = 72;
    for (knob, scale) in [
        ("normals=oct8", 1.0 / 8.0),
        ("hdr=f16", 1.0 / 4.0),
        ("precision=f16", 1.0 / 32.0),
    ] {
        let frame = Frame::new(&with(&scene, &[knob]));
        let out = render_frame(
            &ctx,
            &frame,
            &RenderOptions {
                read_gbuffer: true,
                lighting_repeats: 1,
            },
        )
        .unwrap();
        let settings = CheckSettings::for_frame(&frame);
        assert!(
            compare(&frame, &out, &settings).pass,
            "{knob} as documented"
        );
        let mut shrunk = settings;
        shrunk.knob_scale = scale;
        let r = compare(&frame, &out, &shrunk);
        let wrong = r.end_to_end.pixels_wrong + r.shading_only.pixels_wrong;
        println!("{knob} model x {scale}: {wrong} pixels wrong");
        assert!(
            !r.pass && wrong > 0,
            "{knob}: a model x {scale} still passes"
        );
    }
    assert_clean(ctx);
}

/// With each lossy knob on, 2% more radiance on every pixel is still caught where the
/// knob's ledger is tighter than 2%: on most lit pixels for oct8 and f16 output, on a good
/// share for f16 lighting (whose Vulkan pow rule is loose near highlights).
#[test]
fn two_percent_beyond_the_knobs_fails() {
    let ctx = ctx();
    let mut scene = builtin_scene();
    scene.render.width = 96;
    scene.render.height = 72;
    for (knob, share) in [
        ("normals=oct8", 0.5),
        ("hdr=f16", 0.9),
        ("precision=f16", 0.2),
    ] {
        let frame = Frame::new(&with(&scene, &[knob]));
        let mut out = render_frame(
            &ctx,
            &frame,
            &RenderOptions {
                read_gbuffer: true,
                lighting_repeats: 1,
            },
        )
        .unwrap();
        // Lit pixels bright enough that 2% is far above the absolute tolerance.
        let bright = out
            .hdr
            .iter()
            .filter(|p| p[..3].iter().any(|&c| c > 0.05))
            .count();
        for p in out.hdr.iter_mut() {
            for c in &mut p[..3] {
                *c *= 1.02;
            }
        }
        let r = compare(&frame, &out, &CheckSettings::for_frame(&frame));
        let wrong = r.end_to_end.pixels_wrong;
        println!("{knob}: 2% caught on {wrong} of {bright} bright pixels");
        assert!(!r.pass);
        assert!(
            wrong as f64 >= share * bright as f64,
            "{knob}: 2% caught on only {wrong} of {bright} bright pixels"
        );
    }
    assert_clean(ctx);
}
