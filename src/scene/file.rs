//! TOML scene files. Parsing is serde; every value is then range-checked by
//! [`Scene::validate`], so an error always names the file and the line or field.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat4, DVec3, DVec4};
use serde::Deserialize;

use super::primitives::Primitive;
use super::*;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    /// Each key goes through the settings registry (`crate::settings`), the one parser of
    /// `[render]` and `--set`; spans give errors their line.
    render: Option<std::collections::BTreeMap<String, toml::Spanned<toml::Value>>>,
    camera: Option<CameraFile>,
    #[serde(default)]
    material: Vec<MaterialFile>,
    #[serde(default)]
    light: Vec<LightFile>,
    #[serde(default)]
    light_cloud: Vec<LightCloudFile>,
    #[serde(default)]
    object: Vec<ObjectFile>,
    animation: Option<AnimationFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnimationFile {
    frames: Option<u32>,
    orbit_deg: Option<f64>,
    light_radius: Option<f64>,
    light_cycles: Option<f64>,
    seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    position: [f64; 3],
    target: [f64; 3],
    up: Option<[f64; 3]>,
    fov_deg: Option<f64>,
    near: Option<f64>,
    far: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialFile {
    name: String,
    ka: Option<Rgb>,
    kd: Option<Rgb>,
    ks: Option<Rgb>,
    shininess: Option<f64>,
}

/// A colour written either as `0.5` (grey) or `[r, g, b]`.
#[derive(Deserialize, Clone, Copy)]
#[serde(untagged)]
enum Rgb {
    Grey(f64),
    Rgb([f64; 3]),
}

impl Rgb {
    fn get(self) -> DVec3 {
        match self {
            Rgb::Grey(g) => DVec3::splat(g),
            Rgb::Rgb(c) => DVec3::from(c),
        }
    }
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum LightType {
    Ambient,
    Point,
    Spot,
    Directional,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightFile {
    #[serde(rename = "type")]
    kind: LightType,
    intensity: Option<Rgb>,
    position: Option<[f64; 3]>,
    direction: Option<[f64; 3]>,
    ambient: Option<Rgb>,
    diffuse: Option<Rgb>,
    specular: Option<Rgb>,
    attenuation: Option<[f64; 3]>,
    /// The range window's R (point and spot lights).
    range: Option<f64>,
    cutoff_deg: Option<f64>,
    exponent: Option<f64>,
}

/// `count` point (or spot) lights with positions uniform in a box and colours uniform in
/// ranges, from a seeded generator: the same file always gives the same lights.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightCloudFile {
    count: u32,
    #[serde(default)]
    seed: u64,
    #[serde(rename = "type")]
    kind: Option<LightType>,
    bounds_min: [f64; 3],
    bounds_max: [f64; 3],
    /// `[low, high]` ranges; each channel is drawn independently.
    ambient: Option<[Rgb; 2]>,
    diffuse: Option<[Rgb; 2]>,
    specular: Option<[Rgb; 2]>,
    attenuation: Option<[f64; 3]>,
    /// Every member's range window R (one value: the anchors' setups give all lights one).
    range: Option<f64>,
    direction: Option<[f64; 3]>,
    cutoff_deg: Option<f64>,
    exponent: Option<f64>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Scale {
    Uniform(f64),
    Axes([f64; 3]),
}

/// A primitive's `segments`: `16`, `[16]` (both directions) or `[32, 16]`.
#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum Segments {
    One(u32),
    List(Vec<u32>),
}

impl Segments {
    fn get(&self) -> std::result::Result<[u32; 2], String> {
        match self {
            Segments::One(n) => Ok([*n, *n]),
            Segments::List(v) if v.len() == 1 => Ok([v[0], v[0]]),
            Segments::List(v) if v.len() == 2 => Ok([v[0], v[1]]),
            Segments::List(v) => Err(format!(
                "{} numbers: give one (both directions) or two ([around, along])",
                v.len()
            )),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: Option<String>,
    mesh: Option<String>,
    primitive: Option<Primitive>,
    /// One number (both directions) or two.
    segments: Option<Segments>,
    minor_radius: Option<f64>,
    material: Option<String>,
    shading: Option<ShadingModel>,
    normals: Option<NormalWeighting>,
    translate: Option<[f64; 3]>,
    rotate_deg: Option<[f64; 3]>,
    scale: Option<Scale>,
    /// Row-major 4x4, applied to column vectors.
    matrix: Option<[[f64; 4]; 4]>,
}

/// Largest `segments` product accepted for a primitive (keeps meshes in the millions).
const MAX_SEGMENTS: u64 = 1 << 22;
/// Largest light-cloud count.
const MAX_CLOUD: u32 = MAX_LIGHTS as u32;

/// Read and validate a scene file; meshes are resolved relative to its folder.
pub fn load_scene(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_scene(&text, &path.display().to_string(), &dir)
}

/// Parse a scene from TOML text. `origin` names it in errors; `dir` resolves mesh paths.
pub fn parse_scene(text: &str, origin: &str, dir: &Path) -> Result<Scene> {
    let file: SceneFile = toml::from_str(text).map_err(|e| {
        let mut message = e.message().to_string();
        let location = match e.span() {
            Some(span) => {
                let (line, col) = line_col(text, span.start);
                // serde's "missing field" points at the table's header: name the table.
                let header = text.lines().nth(line - 1).unwrap_or("").trim();
                if header.starts_with('[') && message.starts_with("missing field") {
                    message = format!("{header} {message}");
                }
                format!("{origin}:{line}:{col}")
            }
            None => origin.to_string(),
        };
        Error::Scene { location, message }
    })?;
    let scene = build(file, text, origin, dir)?;
    scene.validate(origin)?;
    Ok(scene)
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

fn build(file: SceneFile, text: &str, origin: &str, dir: &Path) -> Result<Scene> {
    let err = |field: String, message: String| Error::Scene {
        location: format!("{origin}: {field}"),
        message,
    };
    let def = super::builtin_scene();
    // The file's defaults, then each key as `--set` would apply it.
    let mut render = RenderSettings {
        width: 640,
        height: 480,
        specular: SpecularModel::Blinn,
        interpolation: Interpolation::Perspective,
        ..def.render.clone()
    };
    if let Some(table) = &file.render {
        crate::settings::apply_table(
            &mut render,
            table.iter().map(|(k, v)| (k.as_str(), v.get_ref())),
        )
        .map_err(|(key, message)| {
            let at = table
                .get(&key)
                .map(|v| line_col(text, v.span().start))
                .map_or(String::new(), |(line, col)| format!(":{line}:{col}"));
            Error::Scene {
                location: format!("{origin}{at}: render.{key}"),
                message,
            }
        })?;
    }
    let camera = match file.camera {
        Some(c) => camera_of(c),
        None => def.camera.clone(),
    };

    let mut materials = materials_of(&file.material).map_err(|(k, m)| err(k, m))?;

    let mut lights = Vec::new();
    for (i, l) in file.light.iter().enumerate() {
        lights.push(light(l).map_err(|(k, m)| err(format!("light[{i}].{k}"), m))?);
    }
    let mut clouds = Vec::new();
    for (i, c) in file.light_cloud.iter().enumerate() {
        clouds
            .push(cloud(c, &mut lights).map_err(|(k, m)| err(format!("light_cloud[{i}].{k}"), m))?);
    }

    let mut objects = Vec::new();
    for (i, o) in file.object.iter().enumerate() {
        let f = |k: &str| format!("object[{i}].{k}");
        let transform = transform(o).map_err(|(k, m)| err(f(k), m))?;
        let name = o.name.clone().unwrap_or_else(|| format!("object{i}"));
        let named = match &o.material {
            Some(n) => Some(
                materials
                    .iter()
                    .position(|m| &m.name == n)
                    .ok_or_else(|| err(f("material"), format!("no material named {n:?}")))?,
            ),
            None => None,
        };
        let default_material = |materials: &mut Vec<Material>| {
            named.unwrap_or_else(|| {
                materials
                    .iter()
                    .position(|m| m.name == "default")
                    .unwrap_or_else(|| {
                        materials.push(Material::default());
                        materials.len() - 1
                    })
            })
        };
        let shading = o.shading.unwrap_or(ShadingModel::Phong);
        let normals = o.normals.unwrap_or(NormalWeighting::Angle);
        match (&o.mesh, o.primitive) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(err(
                    f("mesh"),
                    "give exactly one of `mesh` and `primitive`".into(),
                ))
            }
            (None, Some(p)) => {
                let mesh = primitive_mesh(o, p).map_err(|(k, m)| err(f(k), m))?;
                let material = default_material(&mut materials);
                objects.push(Object {
                    name,
                    mesh: Arc::new(mesh),
                    material,
                    shading,
                    normals,
                    transform,
                });
            }
            (Some(mesh), None) => {
                let path: PathBuf = dir.join(mesh);
                // The mesh's own error (its path, the line), after where the scene names it.
                let parts =
                    super::obj::load_obj(&path).map_err(|e| err(f("mesh"), e.to_string()))?;
                for part in parts {
                    let material = match (named, part.material) {
                        (Some(m), _) => m,
                        (None, Some(mut m)) => {
                            m.name = format!("{mesh}:{}", m.name);
                            match materials.iter().position(|o| o.name == m.name) {
                                Some(k) => k,
                                None => {
                                    materials.push(m);
                                    materials.len() - 1
                                }
                            }
                        }
                        (None, None) => default_material(&mut materials),
                    };
                    objects.push(Object {
                        name: format!("{name}/{}", part.name),
                        mesh: Arc::new(part.mesh),
                        material,
                        shading,
                        normals,
                        transform,
                    });
                }
            }
        }
    }
    if materials.is_empty() {
        materials.push(Material::default());
    }
    let animation = file.animation.map(animation_of);
    Ok(Scene {
        render,
        camera,
        materials,
        lights,
        clouds,
        objects,
        animation,
    })
}

type FieldResult<T> = std::result::Result<T, (&'static str, String)>;

/// The `[[material]]`s, with their defaults; a name given twice is an error.
fn materials_of(file: &[MaterialFile]) -> std::result::Result<Vec<Material>, (String, String)> {
    let mut materials: Vec<Material> = Vec::new();
    for (i, m) in file.iter().enumerate() {
        if materials.iter().any(|o| o.name == m.name) {
            return Err((
                format!("material[{i}].name"),
                format!("duplicate material name {:?}", m.name),
            ));
        }
        let d = Material::default();
        materials.push(Material {
            name: m.name.clone(),
            ka: m.ka.map_or(d.ka, Rgb::get),
            kd: m.kd.map_or(d.kd, Rgb::get),
            ks: m.ks.map_or(d.ks, Rgb::get),
            shininess: m.shininess.unwrap_or(d.shininess),
        });
    }
    Ok(materials)
}

/// `[camera]`, with its defaults.
fn camera_of(c: CameraFile) -> Camera {
    Camera {
        position: c.position.into(),
        target: c.target.into(),
        up: c.up.map_or(DVec3::Y, DVec3::from),
        fov_deg: c.fov_deg.unwrap_or(45.0),
        near: c.near.unwrap_or(0.1),
        far: c.far.unwrap_or(100.0),
    }
}

/// `[animation]`, with its defaults (validated with the scene).
fn animation_of(a: AnimationFile) -> Animation {
    let d = Animation::default();
    Animation {
        frames: a.frames.unwrap_or(d.frames),
        orbit_deg: a.orbit_deg.unwrap_or(d.orbit_deg),
        light_radius: a.light_radius.unwrap_or(d.light_radius),
        light_cycles: a.light_cycles.unwrap_or(d.light_cycles),
        seed: a.seed.unwrap_or(d.seed),
    }
}

/// The mesh of an object given as `primitive = p`: its `segments` (each at least 1, a
/// plane's square, none for a cube, at most MAX_SEGMENTS cells) and a torus's
/// `minor_radius` (> 0). Errors name the key.
fn primitive_mesh(o: &ObjectFile, p: Primitive) -> FieldResult<Mesh> {
    let seg = match &o.segments {
        Some(s) => s.get().map_err(|m| ("segments", m))?,
        None => p.default_segments(),
    };
    if seg.contains(&0) {
        return Err((
            "segments",
            format!("{seg:?}: each count must be at least 1"),
        ));
    }
    match p {
        Primitive::Plane if seg[0] != seg[1] => {
            return Err((
                "segments",
                format!("{seg:?}: a plane has N x N cells: give one number (N, or [N])"),
            ))
        }
        Primitive::Cube if o.segments.is_some() => {
            return Err((
                "segments",
                "a cube has no segments (its six faces are two triangles each)".into(),
            ))
        }
        _ => {}
    }
    if seg[0] as u64 * seg[1] as u64 > MAX_SEGMENTS {
        return Err((
            "segments",
            format!("{seg:?} is more than {MAX_SEGMENTS} cells"),
        ));
    }
    let minor = o.minor_radius.unwrap_or(0.35);
    if !(minor.is_finite() && minor > 0.0) {
        return Err(("minor_radius", format!("{} must be > 0", num(minor))));
    }
    Ok(p.mesh(seg, minor))
}

fn need<T>(v: Option<T>, field: &'static str, kind: &str) -> FieldResult<T> {
    v.ok_or((field, format!("a {kind} light needs `{field}`")))
}

fn unit(d: [f64; 3]) -> FieldResult<DVec3> {
    let v = DVec3::from(d);
    crate::math::unit_or_none(v).ok_or_else(|| {
        (
            "direction",
            format!("{} cannot be normalized (zero, NaN or Inf)", vec3(v)),
        )
    })
}

fn att(a: Option<[f64; 3]>, range: Option<f64>) -> FieldResult<Attenuation> {
    if let Some(r) = range {
        crate::scene::check_range(r).map_err(|m| ("range", m))?;
    }
    let [a, b, c] = a.unwrap_or([0.0, 0.0, 1.0]);
    Ok(Attenuation { a, b, c, range })
}

fn light(l: &LightFile) -> FieldResult<Light> {
    let grey = |c: Option<Rgb>, d: f64| c.map_or(DVec3::splat(d), Rgb::get);
    let color = LightColor {
        ambient: grey(l.ambient, 0.0),
        diffuse: grey(l.diffuse, 1.0),
        specular: grey(l.specular, 1.0),
    };
    let only = |ok: &[&str]| -> FieldResult<()> {
        let given = [
            ("intensity", l.intensity.is_some()),
            ("position", l.position.is_some()),
            ("direction", l.direction.is_some()),
            ("ambient", l.ambient.is_some()),
            ("diffuse", l.diffuse.is_some()),
            ("specular", l.specular.is_some()),
            ("attenuation", l.attenuation.is_some()),
            ("range", l.range.is_some()),
            ("cutoff_deg", l.cutoff_deg.is_some()),
            ("exponent", l.exponent.is_some()),
        ];
        for (name, set) in given {
            if set && !ok.contains(&name) {
                return Err((
                    "type",
                    format!("`{name}` does not apply to this light type"),
                ));
            }
        }
        Ok(())
    };
    const COLOR: [&str; 3] = ["ambient", "diffuse", "specular"];
    Ok(match l.kind {
        LightType::Ambient => {
            only(&["intensity"])?;
            Light::Ambient {
                intensity: need(l.intensity, "intensity", "ambient")?.get(),
            }
        }
        LightType::Point => {
            only(&[&COLOR[..], &["position", "attenuation", "range"]].concat())?;
            Light::Point {
                position: need(l.position, "position", "point")?.into(),
                color,
                attenuation: att(l.attenuation, l.range)?,
            }
        }
        LightType::Spot => {
            only(
                &[
                    &COLOR[..],
                    &[
                        "position",
                        "direction",
                        "attenuation",
                        "range",
                        "cutoff_deg",
                        "exponent",
                    ],
                ]
                .concat(),
            )?;
            Light::Spot {
                position: need(l.position, "position", "spot")?.into(),
                direction: unit(need(l.direction, "direction", "spot")?)?,
                color,
                attenuation: att(l.attenuation, l.range)?,
                cutoff_deg: need(l.cutoff_deg, "cutoff_deg", "spot")?,
                exponent: l.exponent.unwrap_or(1.0),
            }
        }
        LightType::Directional => {
            only(&[&COLOR[..], &["direction"]].concat())?;
            Light::Directional {
                direction: unit(need(l.direction, "direction", "directional")?)?,
                color,
            }
        }
    })
}

fn cloud(c: &LightCloudFile, out: &mut Vec<Light>) -> FieldResult<LightCloud> {
    if c.count > MAX_CLOUD || out.len() + c.count as usize > MAX_LIGHTS {
        return Err((
            "count",
            format!("{} lights; at most {MAX_LIGHTS} in a scene", c.count),
        ));
    }
    let lo = DVec3::from(c.bounds_min);
    let hi = DVec3::from(c.bounds_max);
    if !(lo.is_finite() && hi.is_finite() && lo.cmple(hi).all()) {
        return Err(("bounds_min", "need finite bounds_min <= bounds_max".into()));
    }
    let range = |r: Option<[Rgb; 2]>, d: (f64, f64)| {
        r.map_or((DVec3::splat(d.0), DVec3::splat(d.1)), |[a, b]| {
            (a.get(), b.get())
        })
    };
    let ambient = range(c.ambient, (0.0, 0.0));
    let diffuse = range(c.diffuse, (0.0, 1.0));
    let specular = range(c.specular, (0.0, 1.0));
    for (name, (a, b)) in [
        ("ambient", ambient),
        ("diffuse", diffuse),
        ("specular", specular),
    ] {
        if !a.cmple(b).all() {
            return Err((name, "range [low, high] needs low <= high".into()));
        }
    }
    let kind = c.kind.unwrap_or(LightType::Point);
    if !matches!(kind, LightType::Point | LightType::Spot) {
        return Err(("type", "a light cloud holds point or spot lights".into()));
    }
    let direction = match (kind, c.direction) {
        (LightType::Spot, Some(d)) => unit(d)?,
        (LightType::Spot, None) => {
            return Err(("direction", "spot clouds need `direction`".into()))
        }
        (_, Some(_)) => return Err(("direction", "only spot clouds take `direction`".into())),
        _ => DVec3::NEG_Y,
    };
    let attenuation = att(c.attenuation.or(Some([1.0, 0.0, 1.0])), c.range)?;
    let color = LightColor {
        ambient: DVec3::ZERO,
        diffuse: DVec3::ZERO,
        specular: DVec3::ZERO,
    };
    let template = match kind {
        LightType::Spot => Light::Spot {
            position: DVec3::ZERO,
            direction,
            color,
            attenuation,
            cutoff_deg: c.cutoff_deg.unwrap_or(30.0),
            exponent: c.exponent.unwrap_or(1.0),
        },
        _ => Light::Point {
            position: DVec3::ZERO,
            color,
            attenuation,
        },
    };
    let cloud = LightCloud {
        first: out.len(),
        count: c.count,
        seed: c.seed,
        template,
        bounds: (lo, hi),
        ambient,
        diffuse,
        specular,
    };
    out.extend(cloud.generate());
    Ok(cloud)
}

fn transform(o: &ObjectFile) -> FieldResult<DMat4> {
    if let Some(m) = o.matrix {
        if o.translate.is_some() || o.rotate_deg.is_some() || o.scale.is_some() {
            return Err((
                "matrix",
                "give either `matrix` or translate/rotate_deg/scale".into(),
            ));
        }
        let rows = m.map(DVec4::from);
        return Ok(DMat4::from_cols(rows[0], rows[1], rows[2], rows[3]).transpose());
    }
    let t = DVec3::from(o.translate.unwrap_or([0.0; 3]));
    let r = DVec3::from(o.rotate_deg.unwrap_or([0.0; 3])) * (std::f64::consts::PI / 180.0);
    let s = match o.scale {
        None => DVec3::ONE,
        Some(Scale::Uniform(s)) => DVec3::splat(s),
        Some(Scale::Axes(a)) => a.into(),
    };
    if !(t.is_finite() && r.is_finite() && s.is_finite()) {
        return Err(("translate", "transform has NaN or Inf".into()));
    }
    if let Some(k) = s.to_array().iter().position(|&x| x == 0.0) {
        let axis = ["x", "y", "z"][k];
        return Err(("scale", format!("{} has a zero {axis} axis", vec3(s))));
    }
    // Scale, then rotate about X, Y, Z in that order, then translate.
    Ok(DMat4::from_translation(t)
        * DMat4::from_rotation_z(r.z)
        * DMat4::from_rotation_y(r.y)
        * DMat4::from_rotation_x(r.x)
        * DMat4::from_scale(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Scene {
        parse_scene(text, "t.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
    }

    const CLOUD: &str = "[[light_cloud]]\ncount = 50\nseed = SEED\nbounds_min = [-1, 0, -1]\nbounds_max = [1, 2, 1]\n";

    #[test]
    fn light_clouds_are_reproducible_and_inside_their_box() {
        let a = parse(&CLOUD.replace("SEED", "1"));
        let b = parse(&CLOUD.replace("SEED", "1"));
        let c = parse(&CLOUD.replace("SEED", "2"));
        assert_eq!(a.lights, b.lights);
        assert_ne!(a.lights, c.lights);
        assert_eq!(a.lights.len(), 50);
        for l in &a.lights {
            let Light::Point {
                position, color, ..
            } = l
            else {
                panic!("not a point light")
            };
            assert!(position.cmpge(DVec3::new(-1.0, 0.0, -1.0)).all());
            assert!(position.cmple(DVec3::new(1.0, 2.0, 1.0)).all());
            assert!(color.diffuse.cmple(DVec3::ONE).all() && color.diffuse.min_element() >= 0.0);
        }
    }

    #[test]
    fn a_cloud_count_changes_in_place_keeping_its_first_members() {
        let two = format!(
            "{}{}",
            CLOUD.replace("SEED", "1"),
            CLOUD
                .replace("SEED", "2")
                .replace("count = 50", "count = 3")
        );
        let mut s = parse(&two);
        let second: Vec<Light> = s.lights[50..].to_vec();
        assert_eq!((s.clouds[0].first, s.clouds[1].first), (0, 50));
        let before = s.lights.clone();
        s.set_cloud_count(0, 100).unwrap();
        assert_eq!(s.lights.len(), 103);
        assert_eq!(&s.lights[..50], &before[..50]);
        assert_eq!(&s.lights[100..], &second[..]);
        assert_eq!(s.clouds[1].first, 100);
        s.set_cloud_count(0, 25).unwrap();
        assert_eq!(&s.lights[..25], &before[..25]);
        assert_eq!(&s.lights[25..], &second[..]);
        // Back to the file's count: the file's lights exactly.
        s.set_cloud_count(0, 50).unwrap();
        assert_eq!(s.lights, before);
        assert!(s.set_cloud_count(2, 1).is_err());
        s.lights.truncate(10);
        assert!(s.set_cloud_count(1, 6).is_err());
    }

    #[test]
    fn defaults_grey_colours_and_transform_order() {
        let s = parse(
            "[[material]]\nname = \"m\"\nkd = 0.25\n[[object]]\nprimitive = \"cube\"\nmaterial = \"m\"\ntranslate = [1, 2, 3]\nrotate_deg = [90, 90, 0]\nscale = 2\n",
        );
        assert_eq!((s.render.width, s.render.height), (640, 480));
        assert_eq!(s.render.specular, SpecularModel::Blinn);
        let m = &s.materials[s.objects[0].material];
        assert_eq!(m.kd, DVec3::splat(0.25));
        assert_eq!(m.ks, Material::default().ks);
        // T * Rz * Ry * Rx * S: +Y scaled to 2, turned by Rx(90) to +Z, by Ry(90) to +X.
        let p = s.objects[0].transform.transform_point3(DVec3::Y);
        assert!((p - DVec3::new(3.0, 2.0, 3.0)).length() < 1e-12, "{p}");
        assert_eq!(s.objects[0].shading, ShadingModel::Phong);
        assert_eq!(s.objects[0].normals, NormalWeighting::Angle);
    }

    #[test]
    fn matrix_is_row_major() {
        let s = parse(
            "[[object]]\nprimitive = \"cube\"\nmatrix = [[1, 0, 0, 5], [0, 1, 0, 6], [0, 0, 1, 7], [0, 0, 0, 1]]\n",
        );
        let p = s.objects[0].transform.transform_point3(DVec3::ZERO);
        assert_eq!(p, DVec3::new(5.0, 6.0, 7.0));
    }
}
