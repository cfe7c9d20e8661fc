//! The accuracy/speed knobs and `sweep`: every knob value reaches the shaders, compact
//! G-buffers stay within their documented error, a sweep row's error is `check`'s, and the
//! CSV/JSON columns are the documented ones.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::*;

use deferred_phong::check::{check_with, CheckOptions};
use deferred_phong::frame::Frame;
use deferred_phong::plan::defines::cull_defines;
use deferred_phong::plan::{shader_defines, Shader};
use deferred_phong::renderer::{render, RenderOptions};
use deferred_phong::scene::Scene;
use deferred_phong::settings::{apply, KNOBS};
use deferred_phong::tools::sweep::{sweep, SweepOptions};
use deferred_phong::vk::shader::compile;

/// Point lights over a floor, a Phong sphere and a Gouraud torus, a directional and an
/// ambient light: every path the knobs touch (per-fragment and vertex-lit pixels, culling).
fn scene_with_lights(lights: u32) -> Scene {
    floor_sphere_torus(&format!(
        r#"
[[light_cloud]]
count = {lights}
seed = 5
type = "point"
bounds_min = [-3, 0.2, -3]
bounds_max = [3, 1.0, 2]
ambient = [0, 0]
diffuse = [0.05, 0.15]
specular = [0.05, 0.2]
attenuation = [2, 0, 1]
"#
    ))
}

fn set(s: &Scene, assignments: &[&str]) -> Scene {
    let mut s = s.clone();
    for a in assignments {
        apply(&mut s.render, a).unwrap();
    }
    s
}

/// The SPIR-V of every shader for `s` (brute force and, where it culls, the culled variants).
fn spirv_of(s: &Scene) -> Vec<Vec<u32>> {
    let frame = Frame::new(s);
    let mut out = Vec::new();
    for slices in [None, Some(1)] {
        let d = shader_defines(
            &frame,
            &deferred_phong::plan::Plan::for_frame(&frame),
            682,
            slices,
        );
        let lighting = Shader::lighting(frame.knobs.precision, slices.is_some()).file();
        for file in ["gbuffer.vert", "gbuffer.frag", lighting] {
            out.push(compile(file, &d).unwrap_or_else(|e| panic!("{file}: {e}")));
        }
        if slices.is_some() {
            let c = cull_defines(
                &d,
                2,
                1,
                deferred_phong::plan::DeviceLimits {
                    shared_memory: 32768,
                    loop_limit: 65_535,
                },
            );
            out.push(compile("cull.comp", &c).unwrap());
        }
    }
    out
}

/// A knob that changes nothing fails here: every value of every knob that is a shader variant
/// compiles to SPIR-V different from the default's, on the test scene or on the same scene
/// with one material (where the plan folds the shininess, so `pow = "auto"` differs from
/// `"builtin"` there, and only there).
#[test]
fn every_knob_value_reaches_the_shaders() {
    let mut one_material = scene_with_lights(8);
    one_material.materials.truncate(1);
    for o in &mut one_material.objects {
        o.material = 0;
    }
    let bases = [scene_with_lights(8), one_material];
    let defaults: Vec<_> = bases.iter().map(spirv_of).collect();
    for k in KNOBS.iter().filter(|k| {
        !matches!(
            k.name,
            "culling"
                | "light_error"
                | "light_cutoff"
                | "light_error_relative"
                | "far_field"
                | "light_tree"
                | "pixel_cut"
        )
    }) {
        for v in k.sweep {
            let a = format!("{}={v}", k.name);
            if set(&bases[0], &[&a]).render == bases[0].render {
                continue;
            }
            assert!(
                bases
                    .iter()
                    .zip(&defaults)
                    .any(|(b, d)| spirv_of(&set(b, &[&a])) != *d),
                "{a} compiles to the default's SPIR-V"
            );
        }
    }
    // far_field (and light_tree) act on a certified budget only: there they are shader
    // variants too.
    let budget = set(&bases[0], &["culling=tiled", "light_error=1/256"]);
    assert_ne!(
        spirv_of(&set(&budget, &["far_field=false"])),
        spirv_of(&budget),
        "far_field=false compiles to the default's SPIR-V"
    );
    // and so is light_tree, with the far field, and pixel_cut, with the light tree
    let tree = set(&budget, &["light_tree=true"]);
    assert_ne!(
        spirv_of(&tree),
        spirv_of(&budget),
        "light_tree=true compiles to the default's SPIR-V"
    );
    assert_ne!(
        spirv_of(&set(&tree, &["pixel_cut=true"])),
        spirv_of(&tree),
        "pixel_cut=true compiles to the light tree's SPIR-V"
    );
}

/// The numeric knobs change the image itself (and the budgets what culling keeps), each as
/// documented; `tile` and `pow = "exp2"` may not (llvmpipe's pow is exp2(e log2 x)).
#[test]
fn knobs_change_the_image_as_documented() {
    let ctx = ctx();
    let base = scene_with_lights(40);
    let opts = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let reference = render(&ctx, &base, &opts).unwrap();
    for a in [
        "precision=f64",
        "precision=f16",
        "pow=squaring",
        "positions=depth",
        "normals=oct16",
        "normals=oct8",
        "hdr=f16",
    ] {
        let out = render(&ctx, &set(&base, &[a]), &opts).unwrap();
        assert!(out.hdr != reference.hdr, "{a} rendered the default image");
    }
    let tiled = |b: &str| {
        let s = set(&base, &["culling=tiled", b]);
        render(&ctx, &s, &opts).unwrap()
    };
    let coarse = tiled("light_cutoff=1/64");
    let fine = tiled("light_cutoff=1/4096");
    let kept = |o: &deferred_phong::renderer::RenderOutput| {
        o.report
            .bound
            .as_ref()
            .unwrap()
            .iter()
            .map(|p| p[3] as f64)
            .sum::<f64>()
    };
    assert!(kept(&coarse) < kept(&fine), "light_cutoff changed no list");
    assert!(coarse.report.bound_max() > fine.report.bound_max());
    drop((reference, coarse, fine));
    assert_clean(ctx);
}

/// Positions rebuilt from depth and octahedral normals, read back and decoded as the lighting
/// pass decodes them, against the f32 G-buffer of the same frame.
#[test]
fn compact_gbuffers_stay_within_their_documented_error() {
    let ctx = ctx();
    let base = scene_with_lights(4);
    let opts = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let full = render(&ctx, &base, &opts).unwrap().gbuffer.unwrap();
    let compact = |a: &[&str]| {
        render(&ctx, &set(&base, a), &opts)
            .unwrap()
            .gbuffer
            .unwrap()
    };
    let angle = |a: [f32; 4], b: [f32; 4]| {
        let (a, b) = (
            glam::Vec4::from(a).truncate().as_dvec3(),
            glam::Vec4::from(b).truncate().as_dvec3(),
        );
        a.cross(b).length().atan2(a.dot(b)).to_degrees()
    };
    for (knob, worst_deg) in [("normals=oct16", 0.004), ("normals=oct8", 1.0)] {
        let g = compact(&[knob]);
        let mut n = 0;
        for i in 0..full.ids.len() {
            if full.lit_per_fragment(i) && g.ids[i] == full.ids[i] {
                let d = angle(full.normal[i], g.normal[i]);
                assert!(d <= worst_deg, "{knob}: pixel {i} off by {d} degrees");
                n += 1;
            }
        }
        assert!(n > 500, "{knob}: only {n} pixels compared");
    }
    // Depth: the rebuilt point is on the pixel centre's ray at the stored depth. The stored
    // point was interpolated by the rasterizer, also at the centre: they agree to a few f32
    // ulps of the depth (documented: "a few ulps").
    let g = compact(&["positions=depth"]);
    let mut worst = 0.0f64;
    for i in 0..full.ids.len() {
        if full.lit_per_fragment(i) && g.ids[i] == full.ids[i] {
            let a = glam::Vec4::from(full.position[i]).truncate().as_dvec3();
            let b = glam::Vec4::from(g.position[i]).truncate().as_dvec3();
            worst = worst.max((a - b).length() / a.z.abs());
        }
    }
    assert!(
        worst < 64.0 * f32::EPSILON as f64,
        "depth positions off by {worst} of the depth"
    );
    drop((full, g));
    assert_clean(ctx);
}

/// A sweep row's error is exactly `check --json`'s for the same settings, f64 is exact up to
/// the output's rounding, and the files have the documented columns.
#[test]
fn sweep_errors_equal_check_and_the_columns_are_the_documented_ones() {
    let ctx = ctx();
    let s = scene_with_lights(6);
    let options = SweepOptions {
        sets: vec![
            "precision=f32,f64".into(),
            "normals=f32,oct8".into(),
            "culling=auto,tiled".into(),
        ],
        repeats: 1,
        sample: None,
        max_errors: Vec::new(),
        cache: None,
        recalibrate: false,
        progress: None,
    };
    let report = sweep(&ctx, &s, &options).unwrap();
    assert_eq!(report.rows.len(), 8);
    assert!(report.rows[0].default && report.rows.iter().filter(|r| r.default).count() == 1);
    assert!(report.rows.iter().any(|r| r.pareto));
    for row in &report.rows {
        assert!(row.error.is_none(), "{}: {:?}", row.label, row.error);
        let mut one = s.clone();
        for (k, v) in &row.knobs {
            if v != "-" {
                apply(&mut one.render, &format!("{k}={v}")).unwrap();
            }
        }
        let c = check_with(&ctx, &one, &CheckOptions::default())
            .unwrap()
            .to_json();
        let r = row.to_json();
        for col in [
            "max_abs_error",
            "max_rel_error",
            "mean_abs_error",
            "p999_abs_error",
            "psnr_db",
            "pixels_compared",
            "pixels_excluded",
            "pixels_wrong",
            "pixels_ill_conditioned",
            "error_bound_max",
            "bound_max",
            "bound_violations",
            "lights_per_pixel_mean",
        ] {
            assert_eq!(r[col], c[col], "{}: {col}", row.label);
        }
        assert_eq!(r["culling_ran"], c["culling"], "{}", row.label);
    }
    // f64 is exact up to the f32 rounding of the output image (half an ulp, 2^-24 relative).
    let f64_row = report
        .rows
        .iter()
        .find(|r| r.label == "precision=f64")
        .unwrap();
    assert!(
        f64_row.max_rel_error <= 1.01 * 2f64.powi(-24),
        "f64 max rel {}",
        f64_row.max_rel_error
    );

    // The files, and their columns: CSV header and JSON keys are the one column list (+
    // error; tests/docs.rs holds docs/knobs.md's table to it), a cell for each in every row.
    let dir = tempfile::tempdir().unwrap();
    let written = report.write(dir.path(), "test").unwrap();
    assert_eq!(written.len(), 4);
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let mut want: Vec<&str> = deferred_phong::tools::sweep::columns();
    want.push("error");
    assert_eq!(header, want);
    assert_eq!(csv.lines().count(), 1 + report.rows.len());
    for line in csv.lines().skip(1) {
        // No cell here holds a comma (labels are k=v joined by spaces).
        assert_eq!(line.split(',').count(), header.len(), "{line}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
            .unwrap();
    for row in json["rows"].as_array().unwrap() {
        for c in &want {
            assert!(row.get(*c).is_some(), "JSON row lacks {c}");
        }
    }
    let png = std::fs::read(dir.path().join("pareto.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(dir.path().join("pareto.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Pareto front"));
    drop(report);
    assert_clean(ctx);
}

/// The issue's target on the built-in scene (here at 320x180): f64's max error at least 100x
/// below f32's (measured at 960x540: 360x, docs/measurements.md).
#[test]
fn f64_is_a_hundred_times_more_accurate_than_f32_on_the_built_in_scene() {
    let ctx = ctx();
    let mut s = deferred_phong::scene::builtin_scene();
    s.render.width = 320;
    s.render.height = 180;
    let err = |p: &str| {
        let r = check_with(&ctx, &set(&s, &[p]), &CheckOptions::default()).unwrap();
        assert!(r.pass, "{p} failed check");
        r.end_to_end.max_abs_error
    };
    let (e32, e64) = (err("precision=f32"), err("precision=f64"));
    assert!(e64 * 100.0 <= e32, "f64 {e64} against f32 {e32}");
    assert_clean(ctx);
}

/// The default sweep renders only what changes the frame it is given: on the built-in scene
/// (four lights, `auto` culling resolving to none) `culling=none` is its default, and the far
/// field's and the tree's knobs do nothing without culling; with culling each pair of them is
/// a row (the tree walks with or without the far field).
#[test]
fn the_default_sweep_renders_only_distinct_frames() {
    let ctx = ctx();
    let s = deferred_phong::scene::builtin_scene();
    let (configs, same) =
        deferred_phong::tools::sweep::distinct_configurations(&ctx, &s, &[]).unwrap();
    let left_out: Vec<&str> = same.iter().map(|(a, _)| a.as_str()).collect();
    for l in ["culling=none", "far_field=false", "light_tree=true"] {
        assert!(left_out.contains(&l), "{l} rendered: {same:?}");
    }
    assert!(same.iter().all(|(_, b)| b == "default"), "{same:?}");
    assert!(configs.len() > 10 && configs[0] == s.render);
    let culled = set(&s, &["culling=tiled", "light_error=1/256"]);
    let (configs, same) = deferred_phong::tools::sweep::distinct_configurations(
        &ctx,
        &culled,
        &[
            "far_field=true,false".into(),
            "light_tree=true,false".into(),
        ],
    )
    .unwrap();
    // every pair is its own frame: the tree walks with or without the far field
    assert_eq!(configs.len(), 4, "{same:?}");
    assert_clean(ctx);
}
