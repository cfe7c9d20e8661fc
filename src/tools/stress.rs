//! `stress`: a built-in catalogue of stiff and extreme inputs, each with its defined behaviour.
//!
//! Every case is a small generated scene and one expectation: either it is **refused** at
//! validation with a message naming a field, or it **renders** with no NaN or Inf, passes
//! `check`, and has a stated property (the image equals the unscaled scene within f32
//! rounding, pixels saturate at f32's largest value, a vertex normal stays put...). [`run`]
//! renders every accepted case through one [`Renderer`] and reports per case what happened;
//! a case misbehaves when its outcome differs from its expectation. `deferred-phong stress`
//! prints the table and exits 1 if any case misbehaves.
//!
//! Each rendered case also reports how `check` classified its out-of-tolerance pixels
//! (ill-conditioned or wrong, see [`crate::conditioning`]); the "ill-conditioned" class holds
//! scenes whose f64 image f32 cannot reach, which must pass for that reason.

use std::path::Path;

use glam::{DMat4, DVec3};
use serde::Serialize;

use crate::check::{compare, CheckSettings};
use crate::error::Result;
use crate::frame::Frame;
use crate::geometry::vertex_normals;
use crate::renderer::Renderer;
use crate::renderer::{RenderOptions, RenderOutput};
use crate::scene::{parse_scene, Mesh, NormalWeighting, Scene};
use crate::vk::Context;

/// What a case must do.
#[derive(Clone, Debug)]
pub enum Expect {
    /// Validation refuses it with a message containing this field (and `reason`, if given).
    Refused {
        field: &'static str,
        reason: &'static str,
    },
    /// It renders with no NaN or Inf, `check` passes, and `property` holds.
    Renders(Property),
}

/// The extra property a rendered case states.
#[derive(Clone, Debug)]
pub enum Property {
    /// Nothing beyond no NaN/Inf and a passing check.
    CheckPasses,
    /// The image equals that of the same scene with every length divided by `scale`, to a
    /// mean difference of `rel` times the brightest channel.
    EqualsUnscaled { scale: f64, rel: f64 },
    /// `check` passes because at least this many out-of-tolerance pixels are ill-conditioned
    /// (f32 rounding of their inputs explains them; see `conditioning`), none wrong.
    IllConditioned { at_least: u64 },
    /// At least this many pixels saturated at f32's largest value.
    Saturates { at_least: u64 },
    /// At most this many pixels brighter than `above`.
    AtMostLit { pixels: usize, above: f32 },
    /// The vertex normal of mesh vertex `vertex` of object 0 is within `tol` of `normal`.
    VertexNormal {
        vertex: usize,
        normal: [f64; 3],
        tol: f64,
    },
}

/// One case of the catalogue.
pub struct Case {
    pub name: String,
    pub class: &'static str,
    /// The scene as TOML (meshes resolve nowhere: primitives only), or built in code.
    source: Source,
    pub expect: Expect,
}

enum Source {
    Toml(String),
    Built(Box<dyn Fn() -> Result<Scene> + Send + Sync>),
}

/// What happened to one case.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    pub name: String,
    pub class: &'static str,
    pub expectation: String,
    pub outcome: String,
    pub ok: bool,
    pub max_abs_error: Option<f64>,
    pub pixels_failed: Option<u64>,
    pub pixels_ill_conditioned: Option<u64>,
    pub pixels_wrong: Option<u64>,
    pub pixels_saturated: Option<u64>,
}

/// Small images: the catalogue is about numbers, not pixels.
const SIZE: (u32, u32) = (48, 32);

/// A camera, two materials, a floor and a sphere, into which each case splices its lights,
/// objects and overrides.
fn base_toml(render: &str, camera: &str, materials: &str, body: &str) -> String {
    let (w, h) = SIZE;
    let camera = if camera.is_empty() {
        "position = [0, 1.5, 4]\ntarget = [0, 0.3, 0]\nfov_deg = 45\nnear = 0.1\nfar = 50"
    } else {
        camera
    };
    format!(
        "[render]\nwidth = {w}\nheight = {h}\n{render}\n\n[camera]\n{camera}\n\n\
         [[material]]\nname = \"a\"\nka = 0.1\nkd = [0.6, 0.5, 0.4]\nks = 0.5\nshininess = 32\n\n\
         [[material]]\nname = \"b\"\nka = 0.1\nkd = [0.3, 0.5, 0.7]\nks = 0.2\nshininess = 8\n\n\
         {materials}\n{body}\n"
    )
}

const OBJECTS: &str = "[[object]]\nprimitive = \"sphere\"\nmaterial = \"a\"\ntranslate = [0, 0.5, 0]\nscale = 0.6\n\n\
[[object]]\nprimitive = \"sphere\"\nmaterial = \"b\"\nshading = \"gouraud\"\ntranslate = [1.1, 0.4, 0]\nscale = 0.4\n\n\
[[object]]\nprimitive = \"plane\"\nmaterial = \"b\"\nscale = 3\n";

const LIGHT: &str =
    "[[light]]\ntype = \"point\"\nposition = [1.5, 2.5, 2]\nattenuation = [0.02, 0.05, 1]\n";

fn lit(extra: &str) -> String {
    base_toml("", "", "", &format!("{LIGHT}\n{extra}\n{OBJECTS}"))
}

impl Case {
    /// The case's scene, validated (an error for the cases that must be refused).
    pub fn scene(&self) -> Result<Scene> {
        match &self.source {
            Source::Toml(t) => parse_scene(t, "stress", Path::new("")),
            Source::Built(f) => f().and_then(|s| s.validate("stress").map(|_| s)),
        }
    }

    /// A case from scene text and its expectation.
    pub fn from_toml(name: &str, class: &'static str, toml: String, expect: Expect) -> Case {
        Case {
            name: name.into(),
            class,
            source: Source::Toml(toml),
            expect,
        }
    }
}

fn refused(
    name: &str,
    class: &'static str,
    toml: String,
    field: &'static str,
    reason: &'static str,
) -> Case {
    Case {
        name: name.into(),
        class,
        source: Source::Toml(toml),
        expect: Expect::Refused { field, reason },
    }
}

fn renders(name: &str, class: &'static str, toml: String, property: Property) -> Case {
    Case {
        name: name.into(),
        class,
        source: Source::Toml(toml),
        expect: Expect::Renders(property),
    }
}

/// `scene` with every length (camera, near/far, objects, light positions) times `k`; without
/// distance falloff the true image does not change.
pub fn scaled(mut s: Scene, k: f64) -> Scene {
    s.camera.position *= k;
    s.camera.target *= k;
    s.camera.near *= k;
    s.camera.far *= k;
    for o in &mut s.objects {
        o.transform = DMat4::from_scale(DVec3::splat(k)) * o.transform;
    }
    for l in &mut s.lights {
        if let Some(position) = l.position_mut() {
            *position *= k;
        }
    }
    s
}

/// A scene without falloff, for the scale cases.
fn unattenuated() -> String {
    base_toml(
        "",
        "",
        "",
        &format!(
            "[[light]]\ntype = \"point\"\nposition = [1.5, 2.5, 2]\n\n\
             [[light]]\ntype = \"spot\"\nposition = [-1, 3, 1]\ndirection = [0.3, -1, -0.2]\ncutoff_deg = 35\nexponent = 2\n\n{OBJECTS}"
        ),
    )
}

/// Six faces around the origin in z = 0 (normal +Z) and a near-straight sliver of area 1e-9
/// standing in the XZ plane on the origin, with an angle of almost pi there: angle weighting
/// would tilt the origin's normal by 26 degrees if the sliver voted.
pub fn sliver_fan_mesh() -> Mesh {
    let mut positions = vec![DVec3::ZERO];
    for k in 0..6 {
        let a = k as f64 * std::f64::consts::TAU / 6.0;
        positions.push(DVec3::new(a.cos(), a.sin(), 0.0));
    }
    let mut triangles: Vec<[u32; 3]> = (0..6).map(|k| [0, 1 + k, 1 + (k + 1) % 6]).collect();
    positions.push(DVec3::new(1.0, 0.0, 0.0));
    positions.push(DVec3::new(-1.0, 0.0, 2e-9));
    triangles.push([0, 7, 8]);
    Mesh {
        positions,
        triangles,
    }
}

/// [`sliver_fan_mesh`] seen from above.
fn sliver_fan() -> Result<Scene> {
    let mut s = parse_scene(&lit(""), "stress", Path::new(""))?;
    let mut o = s.objects[0].clone();
    o.mesh = std::sync::Arc::new(sliver_fan_mesh());
    o.normals = NormalWeighting::Angle;
    o.transform = DMat4::from_rotation_x(-std::f64::consts::FRAC_PI_2);
    s.objects = vec![o];
    Ok(s)
}

/// The catalogue.
pub fn catalogue() -> Vec<Case> {
    let mut c = Vec::new();
    // 1. Values beyond f32 are refused, naming the field.
    for (name, extra, field) in [
        ("kd 1e39", "[[material]]\nname = \"x\"\nkd = 1e39\n", "material[2] (x).kd"),
        ("shininess 1e39", "[[material]]\nname = \"x\"\nshininess = 1e39\n", "material[2] (x).shininess"),
        ("intensity 1e39", "[[light]]\ntype = \"ambient\"\nintensity = 1e39\n", "light[1].intensity"),
        ("diffuse 3.5e38", "[[light]]\ntype = \"directional\"\ndirection = [0, -1, 0]\ndiffuse = 3.5e38\n", "light[1].diffuse"),
        ("spot exponent 1e39", "[[light]]\ntype = \"spot\"\nposition = [0, 2, 0]\ndirection = [0, -1, 0]\ncutoff_deg = 30\nexponent = 1e39\n", "light[1].exponent"),
        ("light at 1e39", "[[light]]\ntype = \"point\"\nposition = [0, 1e39, 0]\n", "light[1].position"),
        ("attenuation 1e39", "[[light]]\ntype = \"point\"\nposition = [0, 2, 0]\nattenuation = [1e39, 0, 1]\n", "light[1].attenuation"),
        ("attenuation 1e-320", "[[light]]\ntype = \"point\"\nposition = [0, 2, 0]\nattenuation = [0, 0, 1e-320]\n", "light[1].attenuation"),
        ("scale 1e39", "[[object]]\nprimitive = \"cube\"\nscale = 1e39\n", "object[0]"),
    ] {
        c.push(refused(name, "beyond f32", lit(extra), field, ""));
    }
    c.push(refused(
        "background 1e39",
        "beyond f32",
        base_toml("background = 1e39", "", "", &format!("{LIGHT}\n{OBJECTS}")),
        "render.background",
        "",
    ));
    // 2. True reasons, short messages.
    c.push(refused(
        "scales multiply below f64",
        "messages",
        lit("[[object]]\nprimitive = \"cube\"\nscale = [1e-120, 1e-120, 1e-120]\n"),
        "object[0]",
        "underflows",
    ));
    c.push(refused(
        "zero scale axis",
        "messages",
        lit("[[object]]\nprimitive = \"cube\"\nscale = [1, 0, 1]\n"),
        "object[0].scale",
        "zero y axis",
    ));
    c.push(refused(
        "dependent axes",
        "messages",
        lit("[[object]]\nprimitive = \"cube\"\nmatrix = [[1,1,0,0],[1,1,0,0],[0,0,1,0],[0,0,0,1]]\n"),
        "object[0]",
        "linearly dependent",
    ));
    c.push(refused(
        "camera on its target",
        "messages",
        base_toml(
            "",
            "position = [0, 1, 0]\ntarget = [0, 1, 0]",
            "",
            &format!("{LIGHT}\n{OBJECTS}"),
        ),
        "camera.target",
        "",
    ));
    c.push(refused(
        "up along the view",
        "messages",
        base_toml(
            "",
            "position = [0, 3, 0]\ntarget = [0, 0, 0]\nup = [0, 1, 0]",
            "",
            &format!("{LIGHT}\n{OBJECTS}"),
        ),
        "camera.up",
        "",
    ));
    c.push(renders(
        "direction 1e-320",
        "messages",
        lit("[[light]]\ntype = \"directional\"\ndirection = [1e-320, -1e-320, 0]\ndiffuse = 0.3\n"),
        Property::CheckPasses,
    ));
    // 3. Depth and camera.
    c.push(refused(
        "near 1e-40",
        "depth",
        base_toml(
            "",
            "position = [0, 1.5, 4]\ntarget = [0, 0.3, 0]\nnear = 1e-40",
            "",
            &format!("{LIGHT}\n{OBJECTS}"),
        ),
        "camera.near",
        "normal range",
    ));
    c.push(refused(
        "near 1e39",
        "depth",
        base_toml(
            "",
            "position = [0, 1.5, 4]\ntarget = [0, 0.3, 0]\nnear = 1e39\nfar = 1e40",
            "",
            &format!("{LIGHT}\n{OBJECTS}"),
        ),
        "camera.near",
        "",
    ));
    for (name, cam) in [
        ("near 1e-6 far 1e6", "position = [0, 1.5, 4]\ntarget = [0, 0.3, 0]\nnear = 1e-6\nfar = 1e6"),
        ("far 1e300 (infinite)", "position = [0, 1.5, 4]\ntarget = [0, 0.3, 0]\nnear = 0.01\nfar = 1e300"),
        ("fov 1e-3 degrees", "position = [0, 1.5, 4000]\ntarget = [0, 0.3, 0]\nfov_deg = 1e-3\nnear = 3000\nfar = 5000"),
        ("fov 179 degrees", "position = [0, 1.5, 0.8]\ntarget = [0, 0.3, 0]\nfov_deg = 179\nnear = 0.01"),
    ] {
        c.push(renders(
            name,
            "depth",
            base_toml("", cam, "", &format!("{LIGHT}\n{OBJECTS}")),
            Property::CheckPasses,
        ));
    }
    // 4. Scale: lengths neither overflow nor underflow.
    for k in [1e-20, 1e-10, 1e10, 1e20] {
        c.push(Case {
            name: format!("scene scaled by {k:e}"),
            class: "scale",
            source: Source::Built(Box::new(move || {
                let s = parse_scene(&unattenuated(), "stress", Path::new(""))?;
                Ok(scaled(s, k))
            })),
            expect: Expect::Renders(Property::EqualsUnscaled {
                scale: k,
                rel: 2e-3,
            }),
        });
    }
    // 5. Distant lights.
    for (name, light, prop) in [
        (
            "unattenuated light 1e19 away",
            "[[light]]\ntype = \"point\"\nposition = [0, 1e19, 0]\ndiffuse = 0.5\n",
            Property::CheckPasses,
        ),
        (
            "unattenuated light 1e30 away",
            "[[light]]\ntype = \"point\"\nposition = [1e30, 1e30, 0]\ndiffuse = 0.5\n",
            Property::CheckPasses,
        ),
        (
            "quadratic light 1e20 away is dark",
            "[[light]]\ntype = \"point\"\nposition = [0, 1e20, 0]\nattenuation = [1, 0, 0]\ndiffuse = 1e30\n",
            Property::CheckPasses,
        ),
        (
            "spot 1e20 away",
            "[[light]]\ntype = \"spot\"\nposition = [0, 1e20, 0]\ndirection = [0, -1, 0]\ncutoff_deg = 5\n",
            Property::CheckPasses,
        ),
    ] {
        c.push(renders(name, "distant lights", lit(light), prop));
    }
    // 6. Output beyond f32 saturates, never NaN.
    c.push(renders(
        "ambient 1e30 on ka 1e30",
        "output overflow",
        base_toml(
            "",
            "",
            "[[material]]\nname = \"hot\"\nka = 1e30\n",
            "[[light]]\ntype = \"ambient\"\nintensity = 1e30\n\n[[object]]\nprimitive = \"sphere\"\nmaterial = \"hot\"\nshading = \"gouraud\"\n\n[[object]]\nprimitive = \"plane\"\nmaterial = \"a\"\nscale = 3\n",
        ),
        Property::Saturates { at_least: 50 },
    ));
    c.push(renders(
        "three ambient lights of 2e38",
        "output overflow",
        base_toml(
            "",
            "",
            "[[material]]\nname = \"white\"\nka = 1\n",
            "[[light]]\ntype = \"ambient\"\nintensity = 2e38\n[[light]]\ntype = \"ambient\"\nintensity = 2e38\n[[light]]\ntype = \"ambient\"\nintensity = 2e38\n\n[[object]]\nprimitive = \"sphere\"\nmaterial = \"white\"\n",
        ),
        Property::Saturates { at_least: 100 },
    ));
    c.push(renders(
        "terminator under kd 1e30 x light 1e30",
        "output overflow",
        base_toml(
            "",
            "",
            "[[material]]\nname = \"hot\"\nka = 0\nkd = 1e30\nks = 0\n",
            "[[light]]\ntype = \"point\"\nposition = [1, 3, 3]\ndiffuse = 1e30\nspecular = 0\n\n[[object]]\nprimitive = \"sphere\"\nmaterial = \"hot\"\n",
        ),
        Property::Saturates { at_least: 50 },
    ));
    c.push(renders(
        "spot of 3e38 whose cone misses",
        "output overflow",
        lit("[[light]]\ntype = \"spot\"\nposition = [0, 3, 0]\ndirection = [0, 1, 0]\ncutoff_deg = 10\ndiffuse = 3e38\nspecular = 3e38\n"),
        Property::CheckPasses,
    ));
    // 7. Exponents.
    for (name, mat) in [
        (
            "shininess 0",
            "[[material]]\nname = \"x\"\nshininess = 0\nks = 0.3\n",
        ),
        (
            "shininess 1e4",
            "[[material]]\nname = \"x\"\nshininess = 1e4\nks = 1\n",
        ),
        (
            "shininess 1e6",
            "[[material]]\nname = \"x\"\nshininess = 1e6\nks = 1\n",
        ),
    ] {
        c.push(renders(
            name,
            "exponents",
            base_toml(
                "specular = \"phong\"",
                "",
                mat,
                &format!("{LIGHT}\n[[object]]\nprimitive = \"sphere\"\nmaterial = \"x\"\n\n[[object]]\nprimitive = \"sphere\"\nmaterial = \"a\"\ntranslate = [1.2, 0, 0]\nscale = 0.5\n"),
            ),
            Property::CheckPasses,
        ));
    }
    for e in ["0", "1e4", "1e6"] {
        c.push(renders(
            &format!("spot exponent {e}"),
            "exponents",
            lit(&format!(
                "[[light]]\ntype = \"spot\"\nposition = [0, 3, 0]\ndirection = [0, -1, 0]\ncutoff_deg = 40\nexponent = {e}\n"
            )),
            Property::CheckPasses,
        ));
    }
    c.push(renders(
        "spot exponent 1e6 lights at most its axis",
        "exponents",
        base_toml(
            "",
            "",
            "",
            "[[light]]\ntype = \"spot\"\nposition = [0, 3, 0]\ndirection = [0, -1, 0]\ncutoff_deg = 40\nexponent = 1e6\n\n[[object]]\nprimitive = \"plane\"\nmaterial = \"a\"\nscale = 3\n",
        ),
        // Above the background (0.03): only pixels within 0.3 degrees of the axis.
        Property::AtMostLit {
            pixels: 4,
            above: 0.05,
        },
    ));
    // 8. Attenuation and intensities.
    for (name, light) in [
        ("c = 0, light just above the floor", "[[light]]\ntype = \"point\"\nposition = [0.3, 0.01, 0.2]\nattenuation = [1, 0, 0]\ndiffuse = 1e-3\n"),
        ("tiny constant 1e-30 with a dim light", "[[light]]\ntype = \"point\"\nposition = [0, 2, 0]\nattenuation = [0, 0, 1e-30]\ndiffuse = 1e-30\nspecular = 1e-30\n"),
        ("intensity 1e-30", "[[light]]\ntype = \"point\"\nposition = [0, 2, 0]\ndiffuse = 1e-30\n"),
        ("coincident lights", "[[light]]\ntype = \"point\"\nposition = [1.5, 2.5, 2]\nattenuation = [0.02, 0.05, 1]\n"),
        ("light 1e-7 above the floor", "[[light]]\ntype = \"point\"\nposition = [0.2, 1e-7, 0.1]\n"),
        ("light 1e-9 above the floor", "[[light]]\ntype = \"point\"\nposition = [0.2, 1e-9, 0.1]\n"),
    ] {
        c.push(renders(name, "attenuation", lit(light), Property::CheckPasses));
    }
    // A Gouraud vertex exactly at a point light, in f32 as in f64 (the camera at the origin,
    // the sphere's pole turned to it), under pure 1/d^2 with an ambient term: a vertex colour
    // of ~1e31 interpolated over the pole's triangles (the interpolation's f32 rounding is
    // of that colour, not of the pixel's value: `check::INTERP_ULPS`).
    c.push(renders(
        "Gouraud vertex at a point light (1/d^2, ambient)",
        "attenuation",
        "[render]\nwidth = 96\nheight = 72\n[camera]\nposition = [0, 0, 0]\ntarget = [0, 0, -1]\nfov_deg = 12\n\
         [[material]]\nname = \"m\"\nka = 0.2\nkd = 0.6\nks = 0.3\nshininess = 16\n\
         [[light]]\ntype = \"point\"\nposition = [0, 0, -4]\nambient = 0.3\ndiffuse = 0.8\nspecular = 0.5\nattenuation = [1, 0, 0]\n\
         [[object]]\nprimitive = \"sphere\"\nsegments = [12, 6]\ntranslate = [0, 0, -5]\nrotate_deg = [90, 0, 0]\nmaterial = \"m\"\nshading = \"gouraud\"\n"
            .to_string(),
        Property::CheckPasses,
    ));
    // 9. Transforms.
    for (name, obj) in [
        ("mirrored", "[[object]]\nprimitive = \"torus\"\nmaterial = \"a\"\nscale = [-0.5, 0.5, 0.5]\ntranslate = [-1.2, 0.4, 0]\n"),
        ("near-singular scale 1e-6", "[[object]]\nprimitive = \"sphere\"\nmaterial = \"a\"\nscale = [0.5, 1e-6, 0.5]\ntranslate = [-1.2, 0.4, 0]\n"),
        ("sheared", "[[object]]\nprimitive = \"cube\"\nmaterial = \"a\"\nmatrix = [[0.4, 0.3, 0, -1.2], [0, 0.4, 0, 0.4], [0, 0.2, 0.4, 0], [0, 0, 0, 1]]\n"),
    ] {
        c.push(renders(name, "transforms", lit(obj), Property::CheckPasses));
    }
    // 10. Degenerate geometry.
    c.push(Case {
        name: "sliver touching a flat fan".into(),
        class: "geometry",
        source: Source::Built(Box::new(sliver_fan)),
        expect: Expect::Renders(Property::VertexNormal {
            vertex: 0,
            normal: [0.0, 0.0, 1.0],
            tol: 1e-9,
        }),
    });
    c.push(Case {
        name: "pixel-centre ties (plane straight down, 33 x 33)".into(),
        class: "geometry",
        source: Source::Toml(
            "[render]\nwidth = 33\nheight = 33\n[camera]\nposition = [0, 4, 0]\ntarget = [0, 0, 0]\nup = [0, 0, -1]\nfov_deg = 40\n\
             [[light]]\ntype = \"point\"\nposition = [0.3, 2, 0.2]\n\
             [[object]]\nprimitive = \"plane\"\nsegments = [4, 4]\nscale = 2\n"
                .to_string(),
        ),
        expect: Expect::Renders(Property::CheckPasses),
    });
    c.push(renders(
        "two faces 2e-9 apart",
        "geometry",
        lit("[[object]]\nprimitive = \"plane\"\nmaterial = \"a\"\ntranslate = [0, 2e-9, 0]\nscale = 3\n"),
        Property::CheckPasses,
    ));
    // 11. Ill-conditioned pixels: a light closer to the floor than f32 resolves positions
    // 1000 units from the eye (ulp 6e-5), seen through a 1e-4-degree lens so that pixels
    // are 5e-5 apart. The f64 image is unreachable for f32; `check` must say why it differs.
    let far_floor = |light: &str, shading: &str| {
        format!(
            "[render]\nwidth = 33\nheight = 33\n[camera]\nposition = [0, 1000, 0.001]\n\
             target = [0, 0, 0]\nfov_deg = 0.0001\nnear = 1\nfar = 2000\n\
             [[material]]\nname = \"a\"\nka = 0\nkd = 0.8\nks = 0.5\nshininess = 32\n\
             {light}\n[[object]]\nprimitive = \"plane\"\nmaterial = \"a\"\n\
             shading = \"{shading}\"\nscale = 3\n"
        )
    };
    for (name, light, shading) in [
        ("point light 1e-5 above a floor 1000 away", "[[light]]\ntype = \"point\"\nposition = [3e-6, 1e-5, 2e-6]\nattenuation = [1, 0, 0]\n", "phong"),
        ("spot light 1e-5 above a floor 1000 away", "[[light]]\ntype = \"spot\"\nposition = [3e-6, 1e-5, 2e-6]\ndirection = [0.1, -1, 0]\ncutoff_deg = 80\nexponent = 4\nattenuation = [1, 0, 0]\n", "phong"),
        ("light 1e-5 above a Gouraud vertex 1000 away", "[[light]]\ntype = \"point\"\nposition = [2.99999, 1e-5, 2.999992]\nattenuation = [1, 0, 0]\n", "gouraud"),
    ] {
        c.push(renders(
            name,
            "ill-conditioned",
            far_floor(light, shading),
            Property::IllConditioned { at_least: 1 },
        ));
    }
    c.push(renders(
        "degenerate triangles in a primitive (torus, 3 x 3)",
        "geometry",
        lit("[[object]]\nprimitive = \"torus\"\nsegments = [3, 3]\nminor_radius = 0.1\nmaterial = \"a\"\ntranslate = [-1.2, 0.4, 0]\n"),
        Property::CheckPasses,
    ));
    c
}

/// Render every case (accepted ones through `renderer`) and say what happened.
pub fn run(ctx: &Context, cases: &[Case], mut progress: impl FnMut(usize)) -> Result<Vec<Outcome>> {
    let mut renderer = Renderer::new(ctx)?;
    let mut out = Vec::with_capacity(cases.len());
    for (k, case) in cases.iter().enumerate() {
        let o = run_case(ctx, &mut renderer, case);
        progress(k + 1);
        match o {
            Ok(o) => out.push(o),
            Err(e) => {
                renderer.destroy(ctx);
                return Err(e);
            }
        }
    }
    renderer.destroy(ctx);
    Ok(out)
}

fn describe(e: &Expect) -> String {
    match e {
        Expect::Refused { field, reason: "" } => format!("refused: {field}"),
        Expect::Refused { field, reason } => format!("refused: {field} ({reason})"),
        Expect::Renders(p) => match p {
            Property::CheckPasses => "renders, check passes".into(),
            Property::EqualsUnscaled { scale, .. } => {
                format!("renders, check passes, equals the scene unscaled by {scale:e}")
            }
            Property::IllConditioned { at_least } => {
                format!("renders, check passes with >= {at_least} pixels ill-conditioned, 0 wrong")
            }
            Property::Saturates { at_least } => {
                format!("renders, check passes, >= {at_least} pixels saturated")
            }
            Property::AtMostLit { pixels, above } => {
                format!("renders, check passes, <= {pixels} pixels above {above:e}")
            }
            Property::VertexNormal { vertex, normal, .. } => {
                format!("renders, check passes, vertex {vertex} normal {normal:?}")
            }
        },
    }
}

fn run_case(ctx: &Context, renderer: &mut Renderer, case: &Case) -> Result<Outcome> {
    let mut o = Outcome {
        name: case.name.clone(),
        class: case.class,
        expectation: describe(&case.expect),
        outcome: String::new(),
        ok: false,
        max_abs_error: None,
        pixels_failed: None,
        pixels_ill_conditioned: None,
        pixels_wrong: None,
        pixels_saturated: None,
    };
    let scene = match (case.scene(), &case.expect) {
        (Err(e), Expect::Refused { field, reason }) => {
            let m = e.to_string();
            o.ok = m.contains(field) && m.contains(reason) && m.len() < 300;
            o.outcome = format!("refused: {m}");
            return Ok(o);
        }
        (Err(e), Expect::Renders(_)) => {
            o.outcome = format!("refused: {e}");
            return Ok(o);
        }
        (Ok(_), Expect::Refused { .. }) => {
            o.outcome = "accepted".into();
            return Ok(o);
        }
        (Ok(s), Expect::Renders(_)) => s,
    };
    let Expect::Renders(property) = &case.expect else {
        return Ok(o);
    };
    let frame = Frame::new(&scene);
    let options = RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    };
    let image = match renderer.render_frame(ctx, &frame, &options) {
        Ok(i) => i,
        Err(e) => {
            o.outcome = format!("render failed: {e}");
            return Ok(o);
        }
    };
    let report = compare(&frame, &image, &CheckSettings::for_frame(&frame));
    let e = &report.end_to_end;
    o.max_abs_error = Some(e.max_abs_error);
    let sh = &report.shading_only;
    o.pixels_failed = Some(e.pixels_failed + sh.pixels_failed);
    o.pixels_ill_conditioned = Some(e.pixels_ill_conditioned + sh.pixels_ill_conditioned);
    o.pixels_wrong = Some(e.pixels_wrong + sh.pixels_wrong);
    o.pixels_saturated = Some(image.report.saturated_pixels);
    let non_finite = image
        .hdr
        .iter()
        .flat_map(|p| p[..3].iter())
        .filter(|c| !c.is_finite())
        .count();
    let ill = e.pixels_ill_conditioned + sh.pixels_ill_conditioned;
    let (holds, what) = check_property(ctx, renderer, &scene, &image, property, ill)?;
    o.ok = report.pass && non_finite == 0 && holds;
    o.outcome = format!(
        "check {}, {non_finite} NaN/Inf, {what}",
        if report.pass { "passes" } else { "FAILS" }
    );
    Ok(o)
}

fn check_property(
    ctx: &Context,
    renderer: &mut Renderer,
    scene: &Scene,
    image: &RenderOutput,
    property: &Property,
    ill_conditioned: u64,
) -> Result<(bool, String)> {
    Ok(match property {
        Property::CheckPasses => (true, "as stated".into()),
        Property::IllConditioned { at_least } => (
            ill_conditioned >= *at_least,
            format!("{ill_conditioned} pixels ill-conditioned"),
        ),
        Property::EqualsUnscaled { scale, rel } => {
            let base = scaled(scene.clone(), 1.0 / scale);
            let b = renderer.render(ctx, &base, &RenderOptions::default())?;
            let peak = b
                .hdr
                .iter()
                .flat_map(|p| p[..3].iter().copied())
                .fold(0.0f32, f32::max) as f64;
            let mean = image
                .hdr
                .iter()
                .zip(&b.hdr)
                .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs() as f64).sum::<f64>())
                .sum::<f64>()
                / (3 * b.hdr.len()) as f64;
            (
                mean <= rel * peak,
                format!("mean difference {mean:.2e} of peak {peak:.2e}"),
            )
        }
        Property::Saturates { at_least } => (
            image.report.saturated_pixels >= *at_least,
            format!("{} pixels saturated", image.report.saturated_pixels),
        ),
        Property::AtMostLit { pixels, above } => {
            let lit = image
                .hdr
                .iter()
                .filter(|p| p[..3].iter().any(|c| c > above))
                .count();
            (lit <= *pixels, format!("{lit} pixels lit"))
        }
        Property::VertexNormal {
            vertex,
            normal,
            tol,
        } => {
            let o = &scene.objects[0];
            let n = vertex_normals(&o.mesh, o.normals)
                .get(*vertex)
                .copied()
                .unwrap_or(DVec3::ZERO);
            let d = (n - DVec3::from(*normal)).length();
            (d <= *tol, format!("normal off by {d:.1e}"))
        }
    })
}

/// One case planned for one `E` ([`audit`]).
#[derive(Clone, Debug, Serialize)]
pub struct AuditRow {
    pub name: String,
    pub class: &'static str,
    #[serde(flatten)]
    pub audit: crate::tools::max_error::Audit,
}

/// `stress --max-error`: plan every case that renders for each of `es`, render the choice
/// and measure it against its `E` (`max_error` must never claim an `E` the frame breaks).
pub fn audit(
    ctx: &Context,
    cases: &[Case],
    es: &[crate::settings::MaxError],
    options: &crate::tools::max_error::PlanOptions<'_>,
    mut progress: impl FnMut(usize),
) -> Result<Vec<AuditRow>> {
    let mut out = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        if let (Expect::Renders(_), Ok(scene)) = (&case.expect, case.scene()) {
            for a in crate::tools::max_error::audit(ctx, &scene, es, options)? {
                out.push(AuditRow {
                    name: case.name.clone(),
                    class: case.class,
                    audit: a,
                });
            }
        }
        progress(k + 1);
    }
    Ok(out)
}

/// The Markdown table `stress --max-error` prints.
pub fn audit_table(rows: &[AuditRow]) -> String {
    let mut s = String::from(
        "| case | class | max_error | plan | planned x E | measured x E | check | ok |\n\
         |---|---|---|---|---:|---:|---|---|\n",
    );
    for r in rows {
        let a = &r.audit;
        let plan = match (&a.chosen, &a.refused) {
            (Some(c), _) if a.kept => format!("keeps E: {c}"),
            (Some(c), _) => format!("NOT kept (explicit knobs): {c}"),
            (None, Some(why)) => format!("refused: {why}"),
            (None, None) => "-".into(),
        };
        let num = |x: f64| {
            if x.is_nan() {
                "-".to_string()
            } else {
                format!("{x:.3}")
            }
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.name,
            r.class,
            a.max_error,
            plan.replace('|', "/"),
            num(a.planned_share),
            num(a.measured_share),
            match (&a.chosen, a.check_passed) {
                (None, _) => "-",
                (_, true) => "passes",
                (_, false) => "FAILS",
            },
            if a.violated() { "**VIOLATED**" } else { "yes" }
        ));
    }
    s
}

/// The Markdown table `stress` prints.
pub fn table(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "| case | class | expectation | outcome | max abs error | out-of-tolerance px | ill-conditioned px | wrong px | saturated px | ok |\n\
         |---|---|---|---|---:|---:|---:|---:|---:|---|\n",
    );
    let opt = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
    for o in outcomes {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            o.name,
            o.class,
            o.expectation,
            o.outcome.replace('|', "/"),
            o.max_abs_error.map_or("-".into(), |e| format!("{e:.1e}")),
            opt(o.pixels_failed),
            opt(o.pixels_ill_conditioned),
            opt(o.pixels_wrong),
            opt(o.pixels_saturated),
            if o.ok { "yes" } else { "**NO**" }
        ));
    }
    s
}
