//! The scene model: what is rendered, after parsing and validation.
//!
//! Everything here is f64 and in world space. The renderer and the CPU reference both start
//! from a validated [`Scene`]; nothing downstream re-checks ranges.

mod animation;
mod builtin;
mod file;
mod obj;
pub mod primitives;

use std::sync::Arc;

use glam::{DMat4, DVec3};

use crate::error::{Error, Result};

pub use animation::Animation;
#[cfg(feature = "lab")]
pub use animation::MAX_FRAMES;
pub use builtin::builtin_scene;
pub use file::{load_scene, parse_scene};
// The `[render]` table's types live with its parser (crate::settings); the scene holds one.
pub use crate::settings::{Culling, Interpolation, LightBudget, RenderSettings, SpecularModel};

/// Largest image side we accept (lavapipe's maxImageDimension2D; also sane for the reference).
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Largest pixel count: keeps the G-buffer and output (84 B/pixel) and the readback buffers
/// (up to 80 B/pixel) under ~6 GiB.
pub const MAX_PIXELS: u64 = 32 * 1024 * 1024;
/// Largest light count accepted from a scene (96 B per light on the GPU).
pub const MAX_LIGHTS: usize = 1 << 20;

/// Where a surface's lighting is evaluated (seed: "Shading Models").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShadingModel {
    /// Once per face, at its centroid, with the face normal `(p1 - p0) x (p2 - p0)`.
    Flat,
    /// Once per vertex with the vertex normal; colours interpolated.
    Gouraud,
    /// Once per fragment (in the deferred compute pass) with the interpolated normal.
    Phong,
}

/// How vertex normals average the normals of incident faces (seed: "Vertex Normals").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalWeighting {
    Unweighted,
    Area,
    Angle,
}

/// A pinhole camera (`[camera]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub position: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f64,
    pub near: f64,
    pub far: f64,
}

/// Material coefficients, per colour channel (seed: "Phong Lighting Model").
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub ka: DVec3,
    pub kd: DVec3,
    pub ks: DVec3,
    /// Shininess exponent alpha.
    pub shininess: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            ka: DVec3::splat(0.2),
            kd: DVec3::splat(0.7),
            ks: DVec3::splat(0.3),
            shininess: 32.0,
        }
    }
}

/// The separate ambient, diffuse and specular intensities every non-ambient light carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightColor {
    pub ambient: DVec3,
    pub diffuse: DVec3,
    pub specular: DVec3,
}

/// Distance falloff `1 / (a d^2 + b d + c)`, times the window `W(d) = clamp(1 - (d/R)^4, 0,
/// 1)^2` where a `range` R is given (an opt-in departure from the seed's model, the window
/// Unreal, Frostbite and Filament use: the light is exactly 0 from `d = R` on, so culling
/// drops it there exactly; docs/equations.md, "Range window").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attenuation {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    /// `R > 0`, or `None`: the seed's unbounded falloff.
    pub range: Option<f64>,
}

impl Attenuation {
    /// No falloff: `c = 1`.
    pub const NONE: Attenuation = Attenuation {
        a: 0.0,
        b: 0.0,
        c: 1.0,
        range: None,
    };
}

/// The four idealized light sources of the seed.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// Contributes `k_a * intensity` everywhere.
    Ambient { intensity: DVec3 },
    Point {
        position: DVec3,
        color: LightColor,
        attenuation: Attenuation,
    },
    Spot {
        position: DVec3,
        /// Unit axis `l0` the spot points along (from the light into the scene).
        direction: DVec3,
        color: LightColor,
        attenuation: Attenuation,
        /// Cone half-angle theta, in (0, 90] degrees.
        cutoff_deg: f64,
        /// Falloff exponent applied to `l0 . (-l)`.
        exponent: f64,
    },
    Directional {
        /// Unit direction the light travels (from the light into the scene).
        direction: DVec3,
        color: LightColor,
    },
}

/// The fields some light types have, each by an exhaustive `match`: a new type fails to
/// compile here until it says what it has, and the callers (plans, culling, animation,
/// stress scaling) then handle it without a silent `if let` skip.
impl Light {
    /// Where a positional light sits (point, spot).
    pub fn position(&self) -> Option<DVec3> {
        match self {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(*position),
            Light::Ambient { .. } | Light::Directional { .. } => None,
        }
    }

    /// [`Light::position`], to move it.
    pub fn position_mut(&mut self) -> Option<&mut DVec3> {
        match self {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(position),
            Light::Ambient { .. } | Light::Directional { .. } => None,
        }
    }

    /// The distance falloff of a positional light.
    pub fn attenuation(&self) -> Option<&Attenuation> {
        match self {
            Light::Point { attenuation, .. } | Light::Spot { attenuation, .. } => Some(attenuation),
            Light::Ambient { .. } | Light::Directional { .. } => None,
        }
    }

    /// The ambient, diffuse and specular intensities (every type but the ambient light).
    pub fn color(&self) -> Option<&LightColor> {
        match self {
            Light::Point { color, .. }
            | Light::Spot { color, .. }
            | Light::Directional { color, .. } => Some(color),
            Light::Ambient { .. } => None,
        }
    }

    /// The ambient light (lights everything with `k_a * intensity`).
    pub fn is_ambient(&self) -> bool {
        match self {
            Light::Ambient { .. } => true,
            Light::Point { .. } | Light::Spot { .. } | Light::Directional { .. } => false,
        }
    }
}

/// A triangle mesh in model space, counter-clockwise faces seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// One drawable: a mesh, its material, how it is shaded and where it is.
#[derive(Clone, Debug)]
pub struct Object {
    pub name: String,
    pub mesh: Arc<Mesh>,
    /// Index into [`Scene::materials`].
    pub material: usize,
    pub shading: ShadingModel,
    pub normals: NormalWeighting,
    /// Model-to-world transform (any invertible affine map; mirroring allowed).
    pub transform: DMat4,
}

/// A `[[light_cloud]]`: `count` copies of `template` with positions uniform in `bounds` and
/// colours uniform in the ranges, from a generator seeded with `seed` (the same cloud always
/// gives the same lights, and a larger count keeps the smaller one's lights first).
#[derive(Clone, Debug, PartialEq)]
pub struct LightCloud {
    /// Where its lights start in [`Scene::lights`].
    pub first: usize,
    pub count: u32,
    pub seed: u64,
    /// A point or spot light; its position and colour are drawn per member.
    pub template: Light,
    pub bounds: (DVec3, DVec3),
    /// `(low, high)` per channel.
    pub ambient: (DVec3, DVec3),
    pub diffuse: (DVec3, DVec3),
    pub specular: (DVec3, DVec3),
}

impl LightCloud {
    /// The cloud's lights, in order.
    pub fn generate(&self) -> Vec<Light> {
        let mut rng = crate::rng::SeededRng::new(self.seed);
        (0..self.count)
            .map(|_| {
                let position = rng.in_box(self.bounds.0, self.bounds.1);
                let drawn = LightColor {
                    ambient: rng.in_box(self.ambient.0, self.ambient.1),
                    diffuse: rng.in_box(self.diffuse.0, self.diffuse.1),
                    specular: rng.in_box(self.specular.0, self.specular.1),
                };
                let mut light = self.template.clone();
                if let Some(p) = light.position_mut() {
                    *p = position;
                }
                match &mut light {
                    Light::Point { color, .. } | Light::Spot { color, .. } => *color = drawn,
                    Light::Ambient { .. } | Light::Directional { .. } => {}
                }
                light
            })
            .collect()
    }
}

/// A complete, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub render: RenderSettings,
    pub camera: Camera,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    /// The `[[light_cloud]]` tables whose lights are in `lights` (kept so their counts can
    /// change: [`Scene::set_cloud_count`]).
    pub clouds: Vec<LightCloud>,
    pub objects: Vec<Object>,
    /// `[animation]`: how [`Scene::at_frame`] moves camera and lights.
    pub animation: Option<Animation>,
}

impl Scene {
    /// The scene at frame `k` of its animation (itself without one).
    pub fn at_frame(&self, k: u32) -> Scene {
        match &self.animation {
            Some(a) if k > 0 => a.apply(self, k),
            _ => self.clone(),
        }
    }

    /// Give light cloud `i` `count` members (the first `min(old, count)` stay as they were);
    /// the lights after it move along.
    pub fn set_cloud_count(&mut self, i: usize, count: u32) -> Result<()> {
        let Some(cloud) = self.clouds.get(i) else {
            return Err(Error::Invalid(format!(
                "light cloud {i}: the scene has {}",
                self.clouds.len()
            )));
        };
        let old = cloud.count as usize;
        if cloud.first + old > self.lights.len() {
            return Err(Error::Invalid(format!(
                "light cloud {i}: the scene's lights changed since it was loaded"
            )));
        }
        if self.lights.len() - old + count as usize > MAX_LIGHTS {
            return Err(Error::Limit(format!(
                "light cloud {i} at {count} lights: at most {MAX_LIGHTS} in a scene"
            )));
        }
        let mut resized = cloud.clone();
        resized.count = count;
        let first = resized.first;
        self.lights.splice(first..first + old, resized.generate());
        self.clouds[i] = resized;
        for c in &mut self.clouds[i + 1..] {
            c.first = c.first - old + count as usize;
        }
        Ok(())
    }

    /// What this scene uses, for choosing shader variants and reporting.
    pub fn features(&self) -> SceneFeatures {
        let mut f = SceneFeatures::default();
        for l in &self.lights {
            match l {
                Light::Ambient { .. } => f.ambient_lights += 1,
                Light::Point { .. } => f.point_lights += 1,
                Light::Spot { .. } => f.spot_lights += 1,
                Light::Directional { .. } => f.directional_lights += 1,
            }
        }
        for o in &self.objects {
            match o.shading {
                ShadingModel::Flat => f.flat_objects += 1,
                ShadingModel::Gouraud => f.gouraud_objects += 1,
                ShadingModel::Phong => f.phong_objects += 1,
            }
            f.triangles += o.mesh.triangles.len();
        }
        f
    }

    /// Check every value the renderer relies on. `origin` names the scene (a file path or
    /// "built-in scene") and starts every error location.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let err = |field: String, message: String| Error::Scene {
            location: format!("{origin}: {field}"),
            message,
        };
        validate_render(&self.render).map_err(|(k, m)| err(k, m))?;
        validate_camera(&self.camera).map_err(|(k, m)| err(k, m))?;
        for (i, m) in self.materials.iter().enumerate() {
            validate_material(m)
                .map_err(|(k, e)| err(format!("material[{i}] ({}).{k}", m.name), e))?;
        }
        if let Some(a) = &self.animation {
            a.validate()
                .map_err(|(k, m)| err(format!("animation.{k}"), m))?;
        }
        if self.lights.len() > MAX_LIGHTS {
            return Err(err(
                "light".into(),
                format!("{} lights; at most {MAX_LIGHTS}", self.lights.len()),
            ));
        }
        for (i, l) in self.lights.iter().enumerate() {
            validate_light(l).map_err(|(k, m)| err(format!("light[{i}].{k}"), m))?;
        }

        for (i, o) in self.objects.iter().enumerate() {
            validate_object(o, self.materials.len())
                .map_err(|(k, e)| err(format!("object[{i}] ({}).{k}", o.name), e))?;
        }
        Ok(())
    }
}

/// The `[render]` table's values: size, background, budget, tile. Errors name the field.
fn validate_render(r: &RenderSettings) -> std::result::Result<(), (String, String)> {
    if r.width == 0 || r.height == 0 || r.width > MAX_IMAGE_SIDE || r.height > MAX_IMAGE_SIDE {
        return Err((
            "render.width/height".into(),
            format!(
                "{}x{} is out of range: each side must be 1..={MAX_IMAGE_SIDE}",
                r.width, r.height
            ),
        ));
    }
    if r.width as u64 * r.height as u64 > MAX_PIXELS {
        return Err((
            "render.width/height".into(),
            format!("{}x{} has more than {MAX_PIXELS} pixels", r.width, r.height),
        ));
    }
    check_rgb(r.background, false).map_err(|m| ("render.background".into(), m))?;
    let values = match r.light_budget {
        LightBudget::Error(v) => vec![("render.light_error", v)],
        LightBudget::Cutoff(v) => vec![("render.light_cutoff", v)],
        LightBudget::Relative(e, r) => vec![
            ("render.light_error", e),
            ("render.light_error_relative", r),
        ],
    };
    for (field, v) in values {
        if !(v.is_finite() && (0.0..=F32_MAX).contains(&v)) {
            return Err((
                field.into(),
                format!("{} must be finite, >= 0 and fit f32", num(v)),
            ));
        }
    }

    if !crate::settings::TILES.contains(&r.knobs.tile) {
        return Err((
            "render.tile".into(),
            format!(
                "{} is not one of {:?}",
                r.knobs.tile,
                crate::settings::TILES
            ),
        ));
    }
    Ok(())
}

/// The camera: finite, a view direction, an up not along it, a field of view, near and far.
fn validate_camera(c: &Camera) -> std::result::Result<(), (String, String)> {
    for (name, v) in [("position", c.position), ("target", c.target), ("up", c.up)] {
        check_finite3(v).map_err(|m| (format!("camera.{name}"), m))?;
    }
    let Some(forward) = crate::math::unit_or_none(c.target - c.position) else {
        return Err((
            "camera.target".into(),
            "target equals position (or their difference is not finite): the view \
             direction is undefined"
                .into(),
        ));
    };
    let up = crate::math::unit_or_none(c.up).unwrap_or(DVec3::ZERO);
    if forward.cross(up).length() <= 1e-12 {
        return Err((
            "camera.up".into(),
            "up is zero or parallel to the view direction".into(),
        ));
    }
    if !(c.fov_deg.is_finite() && c.fov_deg > 0.0 && c.fov_deg < 180.0) {
        return Err((
            "camera.fov_deg".into(),
            format!("{} must be in (0, 180)", num(c.fov_deg)),
        ));
    }
    if !(c.near.is_finite() && c.far.is_finite() && c.near > 0.0 && c.far > c.near) {
        return Err((
            "camera.near/far".into(),
            format!(
                "need 0 < near < far, got near {} far {}",
                num(c.near),
                num(c.far)
            ),
        ));
    }
    // Reversed-Z depth is near / distance (geometry::projection_matrix): a near below f32's
    // smallest normal number makes every depth 0 (or a denormal the GPU may flush), and one
    // beyond f32 cannot be uploaded. Any larger far works (huge far = infinite far).
    if c.near < f32::MIN_POSITIVE as f64 || c.near > F32_MAX {
        return Err((
            "camera.near".into(),
            format!(
                "{} is outside f32's normal range [1.1754944e-38, 3.4028235e38]: depth is \
                 near / distance in f32",
                num(c.near)
            ),
        ));
    }
    Ok(())
}

/// One material: coefficients in range, a finite shininess >= 0 that fits f32. Errors name
/// the key.
fn validate_material(m: &Material) -> std::result::Result<(), (String, String)> {
    let f = |k: &str| k.to_string();
    check_rgb(m.ka, false).map_err(|e| (f("ka"), e))?;
    check_rgb(m.kd, false).map_err(|e| (f("kd"), e))?;
    check_rgb(m.ks, false).map_err(|e| (f("ks"), e))?;
    if !(m.shininess.is_finite() && m.shininess >= 0.0) {
        return Err((
            f("shininess"),
            format!("{} must be finite and >= 0", num(m.shininess)),
        ));
    }
    check_f32(m.shininess).map_err(|e| (f("shininess"), e))?;
    Ok(())
}

/// One object: a material of the scene's `materials`, a finite affine transform that fits f32
/// and is invertible (saying why not), finite vertices and triangles within them. Errors name
/// the key.
fn validate_object(o: &Object, materials: usize) -> std::result::Result<(), (String, String)> {
    let f = |k: &str| k.to_string();
    if o.material >= materials {
        return Err((f("material"), "material index out of range".into()));
    }
    if !o.transform.to_cols_array().iter().all(|x| x.is_finite()) {
        return Err((f("transform"), "transform has NaN or Inf".into()));
    }
    if let Some(x) = o
        .transform
        .to_cols_array()
        .iter()
        .find(|x| x.abs() > F32_MAX)
    {
        return Err((
            f("transform"),
            format!(
                "an entry {} does not fit f32 (the GPU computes in f32; at most \
                 3.4028235e38)",
                num(*x)
            ),
        ));
    }
    let m3 = glam::DMat3::from_mat4(o.transform);
    let det = m3.determinant();
    if det == 0.0 || !det.is_finite() {
        // Say why: a column of zeros, columns that are dependent, or a determinant that
        // only leaves f64's range because the scales multiply to something huge or tiny.
        let cols = [m3.x_axis, m3.y_axis, m3.z_axis];
        let reason = if let Some(k) = cols
            .iter()
            .position(|c| c.max_element() == 0.0 && c.min_element() == 0.0)
        {
            format!("column {k} of the transform is zero: it flattens the object")
        } else {
            let unit = glam::DMat3::from_cols(
                cols[0] / cols[0].length(),
                cols[1] / cols[1].length(),
                cols[2] / cols[2].length(),
            );
            if unit.determinant().abs() > 1e-12 {
                let scales =
                    DVec3::new(cols[0].length(), cols[1].length(), cols[2].length());
                format!(
                    "the product of the axis scales {} {} f64's range",
                    vec3(scales),
                    if det == 0.0 {
                        "underflows"
                    } else {
                        "overflows"
                    }
                )
            } else {
                "the transform is singular: its axes are linearly dependent".to_string()
            }
        };
        return Err((f("transform"), reason));
    }
    let row3 = o.transform.row(3);
    if row3 != glam::DVec4::new(0.0, 0.0, 0.0, 1.0) {
        return Err((
            f("matrix"),
            format!(
                "last row must be [0, 0, 0, 1] (affine), got [{}, {}, {}, {}]",
                num(row3.x),
                num(row3.y),
                num(row3.z),
                num(row3.w)
            ),
        ));
    }
    let n = o.mesh.positions.len();
    for (k, p) in o.mesh.positions.iter().enumerate() {
        check_finite3(*p).map_err(|m| (f(&format!("vertex[{k}]")), m))?;
    }
    for (k, t) in o.mesh.triangles.iter().enumerate() {
        if t.iter().any(|&v| v as usize >= n) {
            return Err((
                f(&format!("triangle[{k}]")),
                format!("index {t:?} out of range for {n} vertices"),
            ));
        }
    }
    Ok(())
}

fn validate_light(l: &Light) -> std::result::Result<(), (&'static str, String)> {
    let color = |c: &LightColor| -> std::result::Result<(), (&'static str, String)> {
        check_rgb(c.ambient, false).map_err(|m| ("ambient", m))?;
        check_rgb(c.diffuse, false).map_err(|m| ("diffuse", m))?;
        check_rgb(c.specular, false).map_err(|m| ("specular", m))
    };
    let att = |a: &Attenuation| -> std::result::Result<(), (&'static str, String)> {
        let v = [a.a, a.b, a.c];
        for x in v {
            check_f32(x).map_err(|m| ("attenuation", m))?;
            // In the denominator a coefficient that f32 flushes to 0 changes the falloff by
            // orders of magnitude (1 / 1e-320 against the 1e-30 floor): refuse it.
            if x > 0.0 && x < f32::MIN_POSITIVE as f64 {
                return Err((
                    "attenuation",
                    format!(
                        "{} is below f32's smallest normal number 1.1754944e-38 (use 0 or a \
                         larger value)",
                        num(x)
                    ),
                ));
            }
        }
        if let Some(r) = a.range {
            check_range(r).map_err(|m| ("range", m))?;
        }
        if !v.iter().all(|x| x.is_finite() && *x >= 0.0) || v.iter().sum::<f64>() <= 0.0 {
            return Err((
                "attenuation",
                format!(
                    "[{}, {}, {}]: a, b, c must be finite, >= 0 and not all zero",
                    num(a.a),
                    num(a.b),
                    num(a.c)
                ),
            ));
        }
        Ok(())
    };
    let dir = |d: DVec3| -> std::result::Result<(), (&'static str, String)> {
        check_finite3(d).map_err(|m| ("direction", m))?;
        if (d.length() - 1.0).abs() > 1e-9 {
            return Err(("direction", "must be a unit vector (non-zero)".into()));
        }
        Ok(())
    };
    match l {
        Light::Ambient { intensity } => check_rgb(*intensity, false).map_err(|m| ("intensity", m)),
        Light::Point {
            position,
            color: c,
            attenuation,
        } => {
            check_finite3(*position).map_err(|m| ("position", m))?;
            color(c)?;
            att(attenuation)
        }
        Light::Spot {
            position,
            direction,
            color: c,
            attenuation,
            cutoff_deg,
            exponent,
        } => {
            check_finite3(*position).map_err(|m| ("position", m))?;
            dir(*direction)?;
            color(c)?;
            att(attenuation)?;
            if !(cutoff_deg.is_finite() && *cutoff_deg > 0.0 && *cutoff_deg <= 90.0) {
                let c = num(*cutoff_deg);
                return Err(("cutoff_deg", format!("{c} must be in (0, 90]")));
            }
            if !(exponent.is_finite() && *exponent >= 0.0) {
                let e = num(*exponent);
                return Err(("exponent", format!("{e} must be finite and >= 0")));
            }
            check_f32(*exponent).map_err(|m| ("exponent", m))?;
            Ok(())
        }
        Light::Directional {
            direction,
            color: c,
        } => {
            dir(*direction)?;
            color(c)
        }
    }
}

/// A number as it should appear in a message: the shortest text that reads back as the same
/// f64, in exponent form when very large or small (`1e-320`, not 320 digits).
pub fn num(x: f64) -> String {
    format!("{x:?}")
}

/// A vector for messages, each component as [`num`] writes it.
pub fn vec3(v: DVec3) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

/// Largest magnitude the GPU can hold: every number reaches the shaders as an f32.
pub const F32_MAX: f64 = f32::MAX as f64;

/// A finite number that fits f32 (a larger one would reach the GPU as Inf).
/// A light's `range`: the window divides by it, so zero, negative, NaN, subnormal or beyond
/// f32 has no meaning.
pub fn check_range(r: f64) -> std::result::Result<(), String> {
    if r.is_finite() && r >= f32::MIN_POSITIVE as f64 && r <= f32::MAX as f64 {
        return Ok(());
    }
    Err(format!(
        "{} must be a positive f32 number (at least 1.1754944e-38, at most 3.4028235e38)",
        num(r)
    ))
}

fn check_f32(x: f64) -> std::result::Result<(), String> {
    if !x.is_finite() {
        Err(format!("{} is not finite", num(x)))
    } else if x.abs() > F32_MAX {
        Err(format!(
            "{} does not fit f32 (the GPU computes in f32; at most 3.4028235e38)",
            num(x)
        ))
    } else {
        Ok(())
    }
}

fn check_finite3(v: DVec3) -> std::result::Result<(), String> {
    if !v.is_finite() {
        return Err(format!("{} has NaN or Inf", vec3(v)));
    }
    if v.abs().max_element() > F32_MAX {
        return Err(format!(
            "{} does not fit f32 (the GPU computes in f32; at most 3.4028235e38)",
            vec3(v)
        ));
    }
    Ok(())
}

fn check_rgb(v: DVec3, allow_negative: bool) -> std::result::Result<(), String> {
    check_finite3(v)?;
    if !allow_negative && v.min_element() < 0.0 {
        return Err(format!("{} has a negative component", vec3(v)));
    }
    Ok(())
}

/// Counts of what a scene uses (roadmap: leave out what it does not need).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFeatures {
    pub ambient_lights: usize,
    pub point_lights: usize,
    pub spot_lights: usize,
    pub directional_lights: usize,
    pub flat_objects: usize,
    pub gouraud_objects: usize,
    pub phong_objects: usize,
    pub triangles: usize,
}
