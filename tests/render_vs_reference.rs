//! Every feature of the model rendered on lavapipe and held against the f64 reference, end to
//! end and shading only, with the validation layer on and no leaks allowed.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;

const SPHERE: &str = r#"
[[object]]
primitive = "sphere"
segments = [20, 10]
material = "a"
shading = "phong"
translate = [0, 0.3, 0]
[[object]]
primitive = "plane"
segments = [2, 2]
material = "b"
shading = "phong"
translate = [0, -0.7, 0]
scale = 3
"#;

fn with_light(light: &str) -> String {
    format!("{light}\n{SPHERE}")
}

#[test]
fn ambient_light() {
    let s = scene(
        "",
        &with_light("[[light]]\ntype = \"ambient\"\nintensity = [0.5, 0.6, 0.7]"),
    );
    check_passes(&s);
}

#[test]
fn point_light_both_specular_models() {
    let light = r#"
[[light]]
type = "point"
position = [1.5, 2, 2]
ambient = 0.05
diffuse = [1, 0.9, 0.8]
specular = 1
attenuation = [0.05, 0.1, 1]
"#;
    for model in ["phong", "blinn"] {
        let s = scene(&format!("specular = \"{model}\""), &with_light(light));
        let r = check_passes(&s);
        assert!(r.shading_only.pixels_compared > 1000);
    }
    // The two models must give different images (the define reaches the shader).
    let a = render_image(&scene("specular = \"phong\"", &with_light(light)));
    let b = render_image(&scene("specular = \"blinn\"", &with_light(light)));
    assert!(
        mean_diff(&a, &b) > 1e-4,
        "Phong and Blinn-Phong rendered the same"
    );
}

#[test]
fn spot_light_cone_and_falloff() {
    let light = r#"
[[light]]
type = "spot"
position = [0, 3, 1]
direction = [0, -1, -0.2]
diffuse = 1
specular = 1
attenuation = [0, 0.1, 1]
cutoff_deg = 20
exponent = 10
"#;
    let s = scene("", &with_light(light));
    check_passes(&s);
    // The cone must cut: some lit pixels, and plenty of covered pixels left black.
    let out = render_image(&s);
    let black = out
        .hdr
        .iter()
        .filter(|p| p[0] == 0.0 && p[1] == 0.0)
        .count();
    assert!(max_channel(&out) > 0.1 && black > 200, "no visible cone");
}

#[test]
fn directional_light() {
    let light = r#"
[[light]]
type = "directional"
direction = [-0.3, -1, -0.5]
ambient = 0.1
diffuse = [0.9, 0.9, 1]
specular = 0.7
"#;
    check_passes(&scene("specular = \"blinn\"", &with_light(light)));
}

const THREE_LIGHTS: &str = r#"
[[light]]
type = "ambient"
intensity = 0.1
[[light]]
type = "point"
position = [-1.5, 2, 2.5]
attenuation = [0.02, 0.05, 1]
[[light]]
type = "directional"
direction = [1, -1, -1]
diffuse = 0.3
specular = 0.3
"#;

#[test]
fn each_shading_model() {
    let mut images = Vec::new();
    for shading in ["flat", "gouraud", "phong"] {
        let body = format!(
            "{THREE_LIGHTS}\n[[object]]\nprimitive = \"sphere\"\nsegments = [10, 6]\nmaterial = \"a\"\nshading = \"{shading}\"\nscale = 1.3\n"
        );
        let s = scene("", &body);
        check_passes(&s);
        images.push(render_image(&s));
    }
    // Coarse sphere: the three models must differ visibly.
    assert!(mean_diff(&images[0], &images[1]) > 1e-3);
    assert!(mean_diff(&images[1], &images[2]) > 1e-4);
}

#[test]
fn each_normal_weighting() {
    // A cube with shared corners: the three averages give different corner normals.
    let mut images = Vec::new();
    for normals in ["unweighted", "area", "angle"] {
        let body = format!(
            "{THREE_LIGHTS}\n[[object]]\nprimitive = \"cube\"\nmaterial = \"a\"\nshading = \"phong\"\nnormals = \"{normals}\"\nrotate_deg = [20, 30, 0]\n"
        );
        let s = scene("", &body);
        check_passes(&s);
        images.push(render_image(&s));
    }
    assert!(
        mean_diff(&images[0], &images[2]) > 1e-4,
        "weighting had no effect"
    );
}

#[test]
fn non_uniform_and_mirroring_transforms() {
    let obj = |scale: &str, shading: &str| {
        format!(
            "{THREE_LIGHTS}\n[[object]]\nprimitive = \"sphere\"\nsegments = [16, 8]\nmaterial = \"a\"\nshading = \"{shading}\"\nrotate_deg = [10, 0, 20]\nscale = {scale}\n"
        )
    };
    for shading in ["flat", "gouraud", "phong"] {
        check_passes(&scene("", &obj("[1.6, 0.6, 1.0]", shading)));
        check_passes(&scene("", &obj("[-1.0, 1.0, 1.0]", shading)));
    }
    // The sphere is symmetric under x -> -x, so mirroring it must not change the image: normals
    // that flipped inward would leave it dark.
    let plain = render_image(&scene("", &obj("[1.0, 1.0, 1.0]", "phong")));
    let mirrored = render_image(&scene("", &obj("[-1.0, 1.0, 1.0]", "phong")));
    assert!(max_channel(&plain) > 0.2);
    assert!(
        mean_diff(&plain, &mirrored) < 1e-3,
        "mirroring changed the lighting"
    );
    // A general 4x4 matrix with shear.
    let shear = format!(
        "{THREE_LIGHTS}\n[[object]]\nprimitive = \"torus\"\nmaterial = \"b\"\nmatrix = [[1, 0.4, 0, 0], [0, 0.7, 0, 0.2], [0.2, 0, 1.1, 0], [0, 0, 0, 1]]\n"
    );
    check_passes(&scene("", &shear));
}

#[test]
fn screen_linear_interpolation() {
    let body = format!(
        "{THREE_LIGHTS}\n[[object]]\nprimitive = \"plane\"\nmaterial = \"a\"\nshading = \"gouraud\"\nscale = 4\n[[object]]\nprimitive = \"sphere\"\nsegments = [8, 5]\nmaterial = \"b\"\nshading = \"phong\"\n"
    );
    let persp = scene("interpolation = \"perspective\"", &body);
    let linear = scene("interpolation = \"linear\"", &body);
    check_passes(&persp);
    check_passes(&linear);
    assert!(
        mean_diff(&render_image(&persp), &render_image(&linear)) > 1e-5,
        "interpolation mode had no effect"
    );
}

#[test]
fn obj_mtl_mesh() {
    let body = format!(
        "{THREE_LIGHTS}\n[[object]]\nmesh = \"pyramid.obj\"\nshading = \"phong\"\nrotate_deg = [0, 30, 0]\nscale = 1.2\n"
    );
    let s = scene("", &body);
    // Two OBJ models become two objects with the MTL's coefficients.
    assert_eq!(s.objects.len(), 2);
    let copper = &s.materials[s.objects[0].material];
    assert!(copper.name.ends_with("copper"));
    assert_eq!(
        copper.kd.to_array().map(|x| (x * 100.0).round()),
        [70.0, 27.0, 8.0]
    );
    assert!((copper.shininess - 12.8).abs() < 1e-5);
    assert!((copper.ka.x - 0.19).abs() < 1e-6 && (copper.ks.z - 0.09).abs() < 1e-6);
    check_passes(&s);
}

#[test]
fn many_lights_span_several_uniform_batches() {
    // More lights than one uniform-buffer batch holds: exercises accumulation across dispatches,
    // and flat/Gouraud objects walking the whole list in the vertex stage.
    let body = format!(
        r#"
[[light_cloud]]
count = 1500
seed = 3
bounds_min = [-3, 0.5, -2]
bounds_max = [3, 3, 3]
diffuse = [[0, 0, 0], [0.004, 0.004, 0.004]]
specular = [[0, 0, 0], [0.004, 0.004, 0.004]]
attenuation = [0.2, 0, 1]
{SPHERE}
[[object]]
primitive = "cube"
material = "b"
shading = "gouraud"
translate = [-1.3, 0, 0]
scale = 0.4
"#
    );
    let s = scene("", &body);
    let r = check_passes(&s);
    assert!(r.shading_only.pixels_compared > 500);
    let out = render_image(&s);
    assert!(out.report.batches.count >= 2, "{:?}", out.report.batches);
}

#[test]
fn all_features_scene_file() {
    let s = deferred_phong::scene::load_scene(&scenes_dir().join("all_features.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let f = s.features();
    assert!(f.ambient_lights > 0 && f.point_lights > 0 && f.spot_lights > 0);
    assert!(f.directional_lights > 0 && f.flat_objects > 0 && f.gouraud_objects > 0);
    check_passes(&s);
}

#[test]
fn builtin_scene_small() {
    let mut s = deferred_phong::scene::builtin_scene();
    s.render.width = 96;
    s.render.height = 54;
    check_passes(&s);
}

#[test]
fn geometry_crossing_the_near_plane_and_leaving_the_frustum() {
    // A floor far larger than the view passes under and behind the camera: the GPU clips it,
    // the reference rasterizes it homogeneously; both interpolation modes must agree.
    let body = format!(
        "{THREE_LIGHTS}\n[[object]]\nprimitive = \"plane\"\nsegments = [3, 3]\nmaterial = \"a\"\nshading = \"phong\"\ntranslate = [0, -0.5, 0]\nscale = 40\n[[object]]\nprimitive = \"plane\"\nsegments = [2, 2]\nmaterial = \"b\"\nshading = \"gouraud\"\ntranslate = [0, 2.5, 0]\nrotate_deg = [180, 0, 0]\nscale = 40\n"
    );
    for interp in ["perspective", "linear"] {
        let s = scene(&format!("interpolation = \"{interp}\""), &body);
        let r = check_passes(&s);
        assert!(r.end_to_end.nan_count == 0 && r.shading_only.pixels_compared > 800);
    }
}

/// The hierarchical f64 reference held against the exact one on the same frame: at every
/// pixel (lit per fragment or per vertex) the exact interval lies inside the tree's, the
/// tree's value is within its budget of the exact value, and it evaluates far fewer lights
/// than there are (a third here; 1.6% at a million lights). A GPU check through it passes, and an error of 2% on one lit pixel still
/// fails it.
#[test]
fn the_hierarchical_reference_encloses_the_exact_one() {
    use deferred_phong::check::{
        check_with, compare_to, reference_for, CheckOptions, CheckSettings, ReferenceChoice,
    };
    use deferred_phong::frame::Frame;
    use deferred_phong::knob_error::Needs;
    use deferred_phong::light_tree::{Budget, Method};
    use deferred_phong::reference::render_reference_sampled;
    use deferred_phong::renderer::{render_frame, RenderOptions};
    let lights = 6000;
    let s = floor_sphere_torus(&format!(
        r#"
[[light_cloud]]
count = {lights}
seed = 21
type = "point"
bounds_min = [-30, 0.1, -30]
bounds_max = [30, 1.2, 30]
ambient = [0, 0.002]
diffuse = [0.05, 0.2]
specular = [0.05, 0.15]
attenuation = [1, 0, 1]
"#
    ));
    let frame = Frame::new(&s);
    let eps = 2e-3;
    // about the check's own budget at a million lights (7.5e-3)
    let budget = Budget {
        rel: 1e-2,
        abs: 1e-8,
    };
    let exact = render_reference_sampled(&frame, eps, None, Method::Exact, &Needs::NONE, &|_| {});
    let tree = render_reference_sampled(
        &frame,
        eps,
        None,
        Method::Tree(budget),
        &Needs::NONE,
        &|_| {},
    );
    let mut used = 0.0f64;
    for (k, (e, t)) in exact.pixels.iter().zip(&tree.pixels).enumerate() {
        assert_eq!((e.object, e.primitive), (t.object, t.primitive));
        let (e, t) = (&e.shaded, &t.shaded);
        for c in 0..3 {
            let tiny = 1e-13 * e.value[c].abs();
            assert!(
                t.lo[c] <= e.lo[c] + tiny && e.hi[c] <= t.hi[c] + tiny,
                "pixel {k}: exact [{}, {}] not inside the tree's [{}, {}]",
                e.lo[c],
                e.hi[c],
                t.lo[c],
                t.hi[c]
            );
            let allowed = budget.rel * e.value[c] + budget.abs;
            let err = (t.value[c] - e.value[c]).abs();
            assert!(err <= allowed * 1.0001, "pixel {k}: {err} > {allowed}");
            used = used.max(err / allowed);
        }
    }
    let per_point = tree.evaluations as f64 / tree.shaded as f64;
    println!(
        "tree: {per_point:.0} evaluations per point of {lights} lights, bound max {:.3e}, \
         error up to {used:.3} of the budget",
        tree.bound_max
    );
    assert!(tree.bound_max > 0.0, "the tree replaced nothing");
    assert!(
        per_point < lights as f64 / 2.0,
        "{per_point} evaluations per point"
    );
    // the budget is spent, not wasted: the error is a measurable share of it
    assert!(used > 1e-3, "error at most {used} of the budget");

    // A GPU check through the tree (at the check's own budget) passes, and says so.
    let ctx = ctx();
    let options = CheckOptions {
        reference: ReferenceChoice::Tree,
        ..Default::default()
    };
    let report = check_with(&ctx, &s, &options).unwrap();
    let json = report.to_json();
    println!("{json}");
    assert!(report.pass, "{json}");
    assert_eq!(json["reference_method"], "tree");
    assert!(json["reference"]
        .as_str()
        .unwrap()
        .starts_with("hierarchical f64"));
    // ... and still catches an error of 2% on a well-lit pixel.
    let mut out = render_frame(
        &ctx,
        &frame,
        &RenderOptions {
            read_gbuffer: true,
            lighting_repeats: 1,
        },
    )
    .unwrap();
    let mut settings = CheckSettings::for_frame(&frame);
    settings.reference = ReferenceChoice::Tree;
    let reference = reference_for(&frame, &settings, None, None);
    let g = out.gbuffer.as_ref().unwrap();
    let i = (0..out.hdr.len())
        .filter(|&i| g.lit_per_fragment(i))
        .max_by(|&a, &b| out.hdr[a][0].total_cmp(&out.hdr[b][0]))
        .unwrap();
    out.hdr[i][0] *= 1.02;
    let bad = compare_to(&frame, &out, &settings, &reference, None);
    assert!(!bad.pass, "a 2% error passed: {}", bad.to_json());
    assert_clean(ctx);
}
