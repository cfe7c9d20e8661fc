//! The `[render]` table and its one parser: every setting of a frame, in one registry.
//!
//! Each entry of [`KNOBS`] (the accuracy/speed knobs, which trade error for run time) and of
//! [`SCENE_KEYS`] (size, specular model, interpolation, background, plans) is a `[render]` key of
//! the scene file, a `--set KEY=VALUE` of the command line, and a field of [`RenderSettings`]
//! for library callers. The scene file's `[render]` table ([`apply_table`]) and `--set`
//! ([`apply`]) go through the same entries' `set`, so a key is parsed, validated and
//! described once; `sweep` walks [`KNOBS`], and the command line's `--set` help
//! ([`help`]) and docs/knobs.md's table ([`markdown_table`]) are generated from it. Adding a
//! knob: a field, an entry here, and the shader or pass that reads it (docs/architecture.md).
//!
//! A leaf: imports nothing from the crate but its error type.

use crate::error::{Error, Result};
use glam::DVec3;

/// Scene-wide render settings (`[render]`).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub specular: SpecularModel,
    pub interpolation: Interpolation,
    /// Linear RGB written where no object covers the pixel.
    pub background: DVec3,
    /// How the lighting pass picks the lights each pixel evaluates.
    pub culling: Culling,
    /// What culling may drop.
    pub light_budget: LightBudget,
    /// Precision, G-buffer layout and dispatch knobs ([`Knobs`]).
    pub knobs: Knobs,
    /// Compile and run only what the scene needs (`crate::plan`); false: the general
    /// pipeline, everything compiled in (`bench --specialization` compares the two).
    pub specialize: bool,
    /// The largest error the frame may have (`[render] max_error`): the knobs no key set
    /// explicitly are chosen by `tools::max_error` to keep it at the least predicted time.
    pub max_error: Option<MaxError>,
    /// Whether the knobs were chosen for `max_error` (the lab's planner, `deferred-phong
    /// plan`, sets it). The core does not plan: a frame with a `max_error` whose knobs were
    /// not planned is refused, with the command that plans it, instead of rendered with
    /// knobs that may not keep it.
    pub max_error_planned: bool,
    /// The `[render]` keys the scene file or the command line set (`max_error` leaves these
    /// as they are: an explicit knob wins).
    pub explicit: Explicit,
}

/// Which `[render]` keys were set, sorted. Not a setting: `==` holds between any two, so
/// settings that differ only in how they were written are the same settings.
#[derive(Clone, Debug, Default)]
pub struct Explicit(Vec<&'static str>);

impl PartialEq for Explicit {
    fn eq(&self, _: &Explicit) -> bool {
        true
    }
}

impl Explicit {
    pub fn contains(&self, key: &str) -> bool {
        self.0.contains(&key)
    }

    pub fn insert(&mut self, key: &'static str) {
        if let Err(at) = self.0.binary_search(&key) {
            self.0.insert(at, key);
        }
    }

    pub fn clear(&mut self) {
        self.0.clear();
    }
}

/// `[render] max_error`: how far each output channel may lie from the exact value.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MaxError {
    /// The same bound everywhere, in linear radiance (`1/256`, `1e-4`).
    Radiance(f64),
    /// Half a step of a `bits`-bit sRGB encoding of the channel at its own value (`8bit`,
    /// `16bit`): the encoded image is what the exact one would encode to, up to ties.
    Srgb(u32),
}

impl MaxError {
    /// Parse `E`: a number > 0 (or `a/b`), `8bit` or `16bit`.
    pub fn parse(v: &toml::Value) -> std::result::Result<MaxError, String> {
        if let toml::Value::String(s) = v {
            match s.trim() {
                "8bit" => return Ok(MaxError::Srgb(8)),
                "16bit" => return Ok(MaxError::Srgb(16)),
                _ => {}
            }
        }
        let e = number(v).map_err(|m| format!("{m}, 8bit or 16bit"))?;
        if e.is_finite() && e > 0.0 {
            Ok(MaxError::Radiance(e))
        } else {
            Err(format!("{} must be a finite number > 0", shown(v)))
        }
    }

    /// Parse a comma-separated list of `E` (`sweep --max-error 1/64,8bit`): each as
    /// [`MaxError::parse`] reads it; an empty list or a repeated `E` is refused.
    pub fn parse_list(text: &str) -> std::result::Result<Vec<MaxError>, String> {
        let mut out: Vec<MaxError> = Vec::new();
        for item in text.split(',').map(str::trim) {
            if item.is_empty() {
                return Err(format!("{text:?}: an empty entry (expected E1,E2,...)"));
            }
            let e = MaxError::parse(&value_of_text(item)).map_err(|m| format!("{item}: {m}"))?;
            if out.contains(&e) {
                return Err(format!("{item} is listed twice"));
            }
            out.push(e);
        }
        Ok(out)
    }

    /// How it reads in a scene file (`8bit`, `1/256` for the reciprocal of a power of two,
    /// else the number): [`MaxError::parse`] reads it back to the same value.
    pub fn name(self) -> String {
        match self {
            MaxError::Radiance(e) => crate::math::plain(e),
            MaxError::Srgb(b) => format!("{b}bit"),
        }
    }

    /// The bound at a channel whose exact value is `v` (linear radiance, >= 0), nondecreasing
    /// in `v` (docs/plans.md, "max_error"): for `Srgb(b)`, half the linear width of the
    /// code step at `v`, `0.5 / ((2^b - 1) srgb'(v))`; above 1, where every larger value
    /// encodes to the top code, the distance to that code's lower edge, `v - 1 + h(1)`.
    pub fn at(self, v: f64) -> f64 {
        match self {
            MaxError::Radiance(e) => e,
            MaxError::Srgb(bits) => {
                let steps = (2f64.powi(bits as i32)) - 1.0;
                let half = |x: f64| {
                    // d srgb / d x: 12.92 in the linear segment, 1.055/2.4 x^(1/2.4 - 1) above.
                    let slope = if x <= 0.003_130_8 {
                        12.92
                    } else {
                        1.055 / 2.4 * x.powf(1.0 / 2.4 - 1.0)
                    };
                    0.5 / (steps * slope)
                };
                let v = if v.is_nan() { 0.0 } else { v.max(0.0) };
                // (At the knee the power segment's slope, 12.73, is below the linear one's,
                // 12.92: the bound steps up there, and stays nondecreasing.)
                if v > 1.0 {
                    v - 1.0 + half(1.0)
                } else {
                    half(v)
                }
            }
        }
    }

    /// `(a, r)` with `at(v) >= max(a, r v)` for every `v >= 0`: the form of a certified
    /// culling budget (`light_error = a`, `light_error_relative = r`).
    pub fn envelope(self) -> (f64, f64) {
        match self {
            MaxError::Radiance(e) => (e, 0.0),
            MaxError::Srgb(_) => (self.at(0.0), self.at(1.0)),
        }
    }
}

/// Light culling (`[render] culling`): which lights each pixel evaluates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Culling {
    /// Chosen per frame by the cost model in `plan::culling` (the default).
    #[default]
    Auto,
    /// Every pixel evaluates every light (uniform-buffer batches).
    None,
    /// Per 16x16-pixel tile, from the box of the tile's lit surface points.
    Tiled,
    /// Per tile and view-depth slice (clusters), for tiles spanning a depth discontinuity.
    Clustered,
}

impl Culling {
    pub fn name(self) -> &'static str {
        match self {
            Culling::Auto => "auto",
            Culling::None => "none",
            Culling::Tiled => "tiled",
            Culling::Clustered => "clustered",
        }
    }
}

/// What culling may drop (`[render] light_error` or `light_cutoff`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LightBudget {
    /// A certified bound per pixel and channel, in linear radiance, on the sum of everything
    /// dropped; 0 drops only what contributes exactly nothing (the default).
    Error(f64),
    /// The anchors' rule: drop each light whose own bound over a tile is below this.
    Cutoff(f64),
    /// `light_error = E` with `light_error_relative = R`: per pixel and channel the bound is
    /// at most `max(E, R * lower)`, `lower` a certified lower bound of the pixel's exact
    /// value (lightcuts' relative criterion, with a certified total). `(E, R)`.
    Relative(f64, f64),
}

impl LightBudget {
    /// The absolute part of a certified budget (`None` for a cutoff).
    pub fn absolute(self) -> Option<f64> {
        match self {
            LightBudget::Error(e) | LightBudget::Relative(e, _) => Some(e),
            LightBudget::Cutoff(_) => None,
        }
    }

    /// The relative part (0 unless `light_error_relative` is set).
    pub fn relative(self) -> f64 {
        match self {
            LightBudget::Relative(_, r) => r,
            LightBudget::Error(_) | LightBudget::Cutoff(_) => 0.0,
        }
    }

    /// Drops only what contributes exactly nothing.
    pub fn is_exact(self) -> bool {
        matches!(self, LightBudget::Error(e) if e == 0.0)
            || matches!(self, LightBudget::Relative(e, r) if e == 0.0 && r == 0.0)
    }
}

impl Default for LightBudget {
    fn default() -> Self {
        LightBudget::Error(0.0)
    }
}

/// Which specular lobe every light uses (seed: "Phong vs. Blinn-Phong").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpecularModel {
    /// `max(0, r . v)^alpha` with `r = 2 (l . n) n - l`.
    Phong,
    /// `max(0, n . h)^alpha` with `h = (l + v) / |l + v|`.
    Blinn,
}

/// How normals (and Gouraud colours) are interpolated across a triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Perspective-correct (linear on the surface in view space). The default.
    Perspective,
    /// Linear in screen space (as GLSL `noperspective` would; see gbuffer.vert). Positions stay perspective-correct.
    Linear,
}

/// Arithmetic of the per-fragment lighting (`[render] precision`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f32 lighting of the f32 G-buffer (the default).
    #[default]
    F32,
    /// f64 throughout the lighting pass: each pixel's surface point, normal (and, for flat and
    /// Gouraud objects, vertex colours) are rebuilt in f64 from its triangle, as the reference
    /// does, then lit in f64. Needs `shaderFloat64`.
    F64,
    /// f16 arithmetic in the light loop (inputs and the sum stay f32). Needs `shaderFloat16`.
    F16,
}

/// How `x^e` is computed (`[render] pow`) for shininess and spot exponents.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum PowMode {
    /// Repeated squaring, unrolled at compile time, where the plan folded an integer
    /// shininess (every material shares it: `crate::plan`); GLSL `pow` elsewhere.
    #[default]
    Auto,
    /// GLSL `pow` (f64: `exp(e log x)` by the shader's own series, GLSL has no double pow).
    Builtin,
    /// Repeated squaring for the integer part of `e` (exact up to ~2 log2(e) roundings), times
    /// `pow(x, fract(e))` for the rest (none for integer exponents).
    Squaring,
    /// `exp2(e * log2(x))`: relative error about `|e log2 x|` ulps, the usual fast form.
    Exp2,
}

/// Where the lighting pass gets each pixel's view-space position (`[render] positions`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Positions {
    /// An RGBA32F attachment with the interpolated position (16 B/px).
    #[default]
    Stored,
    /// An R32F attachment with the view depth (-z, 4 B/px); x and y from the pixel centre's
    /// ray (coefficients built on the host in f64).
    Depth,
}

/// How normals are stored (`[render] normals`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Normals {
    /// RGBA32F (16 B/px).
    #[default]
    F32,
    /// Octahedral map, 2x16-bit snorm in an R32UI (4 B/px): angle error 0.0013 degrees mean,
    /// 0.0037 worst (encoding.rs test).
    Oct16,
    /// Octahedral map, 2x8-bit snorm in an R16UI (2 B/px): 0.34 degrees mean, 0.94 worst.
    Oct8,
}

/// Format of the output image (`[render] hdr`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Hdr {
    /// RGBA32F (16 B/px).
    #[default]
    F32,
    /// RGBA16F (8 B/px): 11-bit mantissa, largest value 65504 (beyond: saturated there).
    /// With more than one light batch each batch's partial sum is rounded to f16.
    F16,
}

/// Where the brute-force lighting reads its lights from (`[render] light_buffer`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum LightBuffer {
    /// The device's fast path: `uniform` on a CPU driver (lavapipe, where a storage-buffer
    /// light load measured 2.4-8x slower: docs/PLATFORM.md), `storage` on a GPU.
    #[default]
    Auto,
    /// Uniform-buffer batches of at most 64 KiB at a dynamic offset, one dispatch each.
    Uniform,
    /// The whole light buffer as one storage buffer, `STORAGE_BATCH_LIGHTS` lights per
    /// dispatch (culled frames always read uniform-buffer windows).
    Storage,
}

/// Workgroup sides `tile` accepts.
pub const TILES: [u32; 3] = [4, 8, 16];
/// The default workgroup side of the brute-force lighting dispatch.
pub const DEFAULT_TILE: u32 = 8;

/// The knobs besides culling and its budget, as one value (a field of [`RenderSettings`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct Knobs {
    pub precision: Precision,
    pub pow: PowMode,
    pub positions: Positions,
    pub normals: Normals,
    pub hdr: Hdr,
    /// Workgroup side of the brute-force lighting dispatch (the culled one uses the culling
    /// tile): 4, 8 or 16 (`TILES`).
    pub tile: u32,
    /// A certified budget may replace lights by the tile's far-field expansion
    /// (docs/many-lights.md, "Far field"); false: it only drops them.
    pub far_field: bool,
    /// Tiles walk the light hierarchy: whole nodes are left out where they add exactly 0, lie
    /// below the cutoff, or (far field) join the expansion through their moments
    /// (docs/many-lights.md, "Light hierarchy"); false (the default): every light is tested
    /// one by one.
    pub light_tree: bool,
    /// With the light hierarchy and a certified absolute budget (`light_error`, f32): each
    /// pixel walks the hierarchy itself instead of its tile's cut, taking far nodes as groups
    /// at its own point and certifying its own bound (docs/many-lights.md, "Per-pixel cut").
    pub pixel_cut: bool,
    /// Where the brute-force lighting reads its lights from.
    pub light_buffer: LightBuffer,
    /// Lab only, never set by a scene: conditions tests force on the culling shaders.
    #[cfg(feature = "lab")]
    #[serde(skip)]
    pub lab: LabHooks,
}

/// What tests force on the culling shaders (lab only), each compiled in only where set, so
/// every real frame compiles the shader it would anyway:
/// - bounds made unsound on purpose, to show `check` catches them (tests/sabotage.rs): the
///   divisors `remainder_divisor` (the far field's remainders, one light's and a group's:
///   `SABOTAGE_REMAINDER`) and `specular_divisor` (the specular factor's bound:
///   `SABOTAGE_SPECULAR`), and the factor `specular_floor_factor` on its lower bound (the
///   midpoint a left-out light's highlight is shaded at: `SABOTAGE_SPECULAR_FLOOR`); 0 and 1
///   leave a bound as it is;
/// - `loop_limit`: a loop account smaller than the driver's (`plan::defines::loop_limit`),
///   so that records are cut short and their fall-back can be held against the reference
///   without a million lights (tests/far_field.rs);
/// - `tree_wave`: a tile cut's frontier smaller than `TREE_WAVE`, so that a cut too large for
///   it falls back without a million lights, and `scratch_slots`: fewer tiles per level-2
///   dispatch than `SCRATCH_SLOTS`, so that the chunks' reuse of the scratch is held to one
///   dispatch's image (`plan::defines`; tests/far_field.rs);
/// - `loop_canary`: the culling pass checks its own loop account at its end (a loop of the
///   passes the account says are left must run whole; `FrameReport::loop_account_overruns`
///   counts the invocations where the driver's limiter stopped it).
#[cfg(feature = "lab")]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct LabHooks {
    pub remainder_divisor: u32,
    pub specular_divisor: u32,
    pub specular_floor_factor: u32,
    pub loop_limit: Option<u32>,
    pub tree_wave: Option<u32>,
    pub scratch_slots: Option<u32>,
    pub loop_canary: bool,
}

#[cfg(feature = "lab")]
impl LabHooks {
    /// The culling shaders' defines (none for a sound frame), each in place of the host's
    /// own where it sets one (TREE_WAVE).
    pub fn defines(&self) -> Vec<(String, String)> {
        let mut d = Vec::new();
        for (name, div) in [
            ("SABOTAGE_REMAINDER", self.remainder_divisor),
            ("SABOTAGE_SPECULAR", self.specular_divisor),
        ] {
            if div > 1 {
                d.push((name.to_string(), format!("{:?}", 1.0 / div as f32)));
            }
        }
        if self.specular_floor_factor > 1 {
            let f = self.specular_floor_factor as f32;
            d.push(("SABOTAGE_SPECULAR_FLOOR".to_string(), format!("{f:?}")));
        }
        if let Some(n) = self.tree_wave {
            d.push(("TREE_WAVE".to_string(), n.to_string()));
        }
        if self.loop_canary {
            d.push(("LOOP_CANARY".to_string(), "1".to_string()));
        }
        d
    }
}

impl Default for Knobs {
    fn default() -> Self {
        Knobs {
            precision: Precision::default(),
            pow: PowMode::default(),
            positions: Positions::default(),
            normals: Normals::default(),
            hdr: Hdr::default(),
            tile: DEFAULT_TILE,
            far_field: true,
            light_tree: false,
            pixel_cut: false,
            light_buffer: LightBuffer::Auto,
            #[cfg(feature = "lab")]
            lab: LabHooks::default(),
        }
    }
}

/// One `[render]` key: its name, accepted values, what it does (for a knob: what it trades),
/// its default sweep (knobs only), and how to read and set it on [`RenderSettings`].
#[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
pub struct Setting {
    pub name: &'static str,
    pub values: &'static str,
    pub trades: &'static str,
    /// The values `sweep` tries when `--set` does not name this knob's values (empty for the
    /// scene keys, which `sweep` does not vary).
    pub sweep: &'static [&'static str],
    set: fn(&mut RenderSettings, &toml::Value) -> std::result::Result<(), String>,
    get: fn(&RenderSettings) -> String,
}

#[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
impl Setting {
    /// Set this key on `s` from its text form (as in `--set`): text that reads as a TOML value
    /// (`8`, `0.5`, `true`, `[0.1, 0.1, 0.1]`) is that value, anything else a string
    /// (`f64`, `1/256`).
    pub fn set(&self, s: &mut RenderSettings, text: &str) -> Result<()> {
        self.set_value(s, &value_of_text(text.trim()))
            .map_err(|m| Error::Invalid(format!("{}: {m}", self.name)))
    }

    /// Set this key on `s` from a TOML value (as in a scene file); the message says why not.
    pub fn set_value(
        &self,
        s: &mut RenderSettings,
        v: &toml::Value,
    ) -> std::result::Result<(), String> {
        (self.set)(s, v).map_err(|m| format!("{m} (values: {})", self.values))?;
        s.explicit.insert(self.name);
        Ok(())
    }

    /// This key's value on `s` as text ("-" for a budget not in force).
    pub fn get(&self, s: &RenderSettings) -> String {
        (self.get)(s)
    }
}

/// `text` as the TOML value it spells, or as a string.
fn value_of_text(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    }
}

/// A TOML value in words, for messages.
fn shown(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}

/// One of a serde enum's lowercase names ([`Setting::set`] lists the accepted ones).
fn parse_enum<T: serde::de::DeserializeOwned>(v: &toml::Value) -> std::result::Result<T, String> {
    match v {
        toml::Value::String(s) => serde_json::from_value(serde_json::Value::String(s.clone()))
            .map_err(|_| format!("{s:?} is not one of the values")),
        other => Err(format!("{} is not one of the values", shown(other))),
    }
}

/// The name a knob value has in a scene file and on the command line (its serde name).
pub fn name_of<T: serde::Serialize>(t: &T) -> String {
    match serde_json::to_value(t) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".into(),
    }
}

/// A number, from a TOML number or from text (`"1/256"` as a convenience for 8-bit steps).
fn number(v: &toml::Value) -> std::result::Result<f64, String> {
    let parse = |t: &str| -> std::result::Result<f64, String> {
        t.trim()
            .parse::<f64>()
            .map_err(|_| format!("{t:?} is not a number"))
    };
    match v {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(x) => Ok(*x),
        toml::Value::String(s) => match s.split_once('/') {
            Some((a, b)) => Ok(parse(a)? / parse(b)?),
            None => parse(s),
        },
        other => Err(format!("{} is not a number", shown(other))),
    }
}

fn parse_budget(v: &toml::Value) -> std::result::Result<f64, String> {
    let x = number(v)?;
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("{} must be finite and >= 0", shown(v)))
    }
}

/// A whole number that fits a u32 (pixel counts, tile sides).
fn whole(v: &toml::Value) -> std::result::Result<u32, String> {
    let x = number(v)?;
    if x.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&x) {
        Ok(x as u32)
    } else {
        Err(format!("{} is not a whole number >= 0", shown(v)))
    }
}

fn boolean(v: &toml::Value) -> std::result::Result<bool, String> {
    match v {
        toml::Value::Boolean(b) => Ok(*b),
        toml::Value::String(s) if s == "true" || s == "false" => Ok(s == "true"),
        other => Err(format!("{} is not true or false", shown(other))),
    }
}

/// A colour: `[r, g, b]` (TOML or `--set`), `r,g,b` text, or one number for grey (as every
/// colour of a scene file).
fn rgb(v: &toml::Value) -> std::result::Result<DVec3, String> {
    let items: Vec<toml::Value> = match v {
        toml::Value::Array(a) => a.clone(),
        toml::Value::Integer(_) | toml::Value::Float(_) => return Ok(DVec3::splat(number(v)?)),
        toml::Value::String(s) => s.split(',').map(value_of_text).collect(),
        other => return Err(format!("{} is not [r, g, b]", shown(other))),
    };
    match items
        .iter()
        .map(number)
        .collect::<std::result::Result<Vec<f64>, String>>()?
    {
        c if c.len() == 3 => Ok(DVec3::new(c[0], c[1], c[2])),
        c => Err(format!("{} numbers, not [r, g, b]", c.len())),
    }
}

/// Every accuracy/speed knob, in the order `sweep` reports them.
pub static KNOBS: [Setting; 14] = [
    Setting {
        name: "culling",
        values: "auto, none, tiled, clustered",
        trades: "a culling pass (its cost) against the lights each pixel evaluates",
        sweep: &["none", "tiled", "clustered"],
        set: |s, v| {
            s.culling = parse_enum::<Culling>(v)?;
            Ok(())
        },
        get: |s| s.culling.name().into(),
    },
    Setting {
        name: "light_error",
        values: "a number >= 0 (or a/b)",
        trades: "a certified error bound per pixel and channel for fewer lights evaluated",
        sweep: &["0", "1/1024", "1/256"],
        set: |s, v| {
            let e = parse_budget(v)?;
            s.light_budget = match s.light_budget {
                LightBudget::Relative(_, r) => LightBudget::Relative(e, r),
                LightBudget::Error(_) | LightBudget::Cutoff(_) => LightBudget::Error(e),
            };
            Ok(())
        },
        get: |s| match s.light_budget {
            LightBudget::Error(e) | LightBudget::Relative(e, _) => crate::math::plain(e),
            LightBudget::Cutoff(_) => "-".into(),
        },
    },
    Setting {
        name: "light_error_relative",
        values: "a number >= 0 (or a/b)",
        trades: "a certified bound of max(light_error, R x the pixel's certified lower bound): fewer lights where pixels are bright",
        sweep: &[],
        set: |s, v| {
            let r = parse_budget(v)?;
            s.light_budget = match s.light_budget {
                LightBudget::Cutoff(_) => {
                    return Err("is a certified budget: set it with light_error, not together with light_cutoff".into())
                }
                LightBudget::Error(e) | LightBudget::Relative(e, _) => LightBudget::Relative(e, r),
            };
            Ok(())
        },
        get: |s| crate::math::plain(s.light_budget.relative()),
    },
    Setting {
        name: "light_cutoff",
        values: "a number > 0 (or a/b)",
        trades: "drops each light whose own bound over a tile is below it (bound reported)",
        sweep: &["1/4096", "1/1024", "1/256"],
        set: |s, v| {
            let t = parse_budget(v)?;
            if t <= 0.0 {
                return Err("must be > 0".into());
            }
            if s.light_budget.relative() > 0.0 {
                return Err(
                    "is the anchors' uncertified rule: it cannot be set together with light_error_relative"
                        .into(),
                );
            }
            s.light_budget = LightBudget::Cutoff(t);
            Ok(())
        },
        get: |s| match s.light_budget {
            LightBudget::Cutoff(t) => crate::math::plain(t),
            LightBudget::Error(_) | LightBudget::Relative(..) => "-".into(),
        },
    },
    Setting {
        name: "precision",
        values: "f32, f64, f16",
        trades: "lighting arithmetic: f64 rebuilds surfaces in f64 (slow, ~exact), f16 is cheap and coarse",
        sweep: &["f32", "f64", "f16"],
        set: |s, v| {
            s.knobs.precision = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.precision),
    },
    Setting {
        name: "pow",
        values: "auto, builtin, squaring, exp2",
        trades: "the cost and rounding of x^e in specular and spot terms",
        sweep: &["auto", "builtin", "squaring", "exp2"],
        set: |s, v| {
            s.knobs.pow = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.pow),
    },
    Setting {
        name: "positions",
        values: "stored, depth",
        trades: "12 B/px of G-buffer against rebuilding positions from depth (rounding)",
        sweep: &["stored", "depth"],
        set: |s, v| {
            s.knobs.positions = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.positions),
    },
    Setting {
        name: "normals",
        values: "f32, oct16, oct8",
        trades: "12 or 14 B/px of G-buffer against quantized normals (angle error)",
        sweep: &["f32", "oct16", "oct8"],
        set: |s, v| {
            s.knobs.normals = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.normals),
    },
    Setting {
        name: "hdr",
        values: "f32, f16",
        trades: "8 B/px of output against an 11-bit mantissa and 65504 maximum",
        sweep: &["f32", "f16"],
        set: |s, v| {
            s.knobs.hdr = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.hdr),
    },
    Setting {
        name: "tile",
        values: "8, 4, 16",
        trades: "workgroup size of the brute-force lighting (scheduling only; same image)",
        sweep: &["4", "8", "16"],
        set: |s, v| {
            let t = whole(v)?;
            if !TILES.contains(&t) {
                return Err(format!("{t} is not one of the values"));
            }
            s.knobs.tile = t;
            Ok(())
        },
        get: |s| s.knobs.tile.to_string(),
    },
    Setting {
        name: "far_field",
        values: "true, false",
        trades: "a certified budget replaces far lights by a per-tile expansion (its remainder bounded) instead of evaluating them",
        sweep: &["true", "false"],
        set: |s, v| {
            s.knobs.far_field = boolean(v)?;
            Ok(())
        },
        get: |s| s.knobs.far_field.to_string(),
    },
    Setting {
        name: "light_tree",
        values: "true, false",
        trades: "tiles walk a light hierarchy instead of testing every light: nodes go whole where they add exactly 0, lie below the cutoff, or (far field) join the expansion through their moments, bounded",
        sweep: &["false", "true"],
        set: |s, v| {
            s.knobs.light_tree = boolean(v)?;
            Ok(())
        },
        get: |s| s.knobs.light_tree.to_string(),
    },
    Setting {
        name: "pixel_cut",
        values: "true, false",
        trades: "with light_tree and a light_error budget, each pixel walks the light hierarchy itself (far nodes as groups at its own point, its own certified bound) instead of its tile's cut",
        sweep: &["false", "true"],
        set: |s, v| {
            s.knobs.pixel_cut = boolean(v)?;
            Ok(())
        },
        get: |s| s.knobs.pixel_cut.to_string(),
    },
    Setting {
        name: "light_buffer",
        values: "auto, uniform, storage",
        trades: "where the brute-force lighting reads lights: uniform-buffer batches (a CPU driver's fast path) or one storage buffer (a GPU's); the same image with hdr = f32",
        sweep: &[],
        set: |s, v| {
            s.knobs.light_buffer = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.knobs.light_buffer),
    },
];

/// The `[render]` keys that are not knobs: what the image is, not how it trades error for
/// time. (Their ranges, e.g. the largest image, are checked with the whole scene:
/// `Scene::validate`.)
pub static SCENE_KEYS: [Setting; 7] = [
    Setting {
        name: "width",
        values: "pixels, 1 to 16384",
        trades: "image width",
        sweep: &[],
        set: |s, v| {
            s.width = whole(v)?;
            Ok(())
        },
        get: |s| s.width.to_string(),
    },
    Setting {
        name: "height",
        values: "pixels, 1 to 16384",
        trades: "image height",
        sweep: &[],
        set: |s, v| {
            s.height = whole(v)?;
            Ok(())
        },
        get: |s| s.height.to_string(),
    },
    Setting {
        name: "specular",
        values: "blinn, phong",
        trades: "the specular lobe every light uses",
        sweep: &[],
        set: |s, v| {
            s.specular = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.specular),
    },
    Setting {
        name: "interpolation",
        values: "perspective, linear",
        trades: "how normals and Gouraud colours are interpolated across a triangle",
        sweep: &[],
        set: |s, v| {
            s.interpolation = parse_enum(v)?;
            Ok(())
        },
        get: |s| name_of(&s.interpolation),
    },
    Setting {
        name: "background",
        values: "[r, g, b] or one number for grey, linear",
        trades: "the colour of pixels no object covers",
        sweep: &[],
        set: |s, v| {
            s.background = rgb(v)?;
            Ok(())
        },
        get: |s| {
            let b = s.background;
            format!("[{}, {}, {}]", b.x, b.y, b.z)
        },
    },
    Setting {
        name: "specialize",
        values: "true, false",
        trades: "compile only what the scene needs (false: the general pipeline)",
        sweep: &[],
        set: |s, v| {
            s.specialize = boolean(v)?;
            Ok(())
        },
        get: |s| s.specialize.to_string(),
    },
    Setting {
        name: "max_error",
        values: "none, a number > 0 (or a/b), 8bit, 16bit",
        trades: "the largest error per channel: every knob not set explicitly is chosen to keep it in the least predicted time",
        sweep: &[],
        set: |s, v| {
            s.max_error = match v {
                toml::Value::String(t) if t.trim() == "none" => None,
                _ => Some(MaxError::parse(v)?),
            };
            Ok(())
        },
        get: |s| s.max_error.map_or("none".into(), MaxError::name),
    },
];

/// Every `[render]` key: the knobs, then the scene keys.
pub fn all() -> impl Iterator<Item = &'static Setting> {
    KNOBS.iter().chain(SCENE_KEYS.iter())
}

fn names(list: impl Iterator<Item = &'static Setting>) -> String {
    list.map(|k| k.name).collect::<Vec<_>>().join(", ")
}

/// The knobs of `s` that differ from `base`, as `k=v` (a budget knob not in force reads "-":
/// the one in force says it).
#[cfg(feature = "lab")]
pub fn changed(base: &RenderSettings, s: &RenderSettings) -> Vec<String> {
    KNOBS
        .iter()
        .filter(|k| k.get(base) != k.get(s) && k.get(s) != "-")
        .map(|k| format!("{}={}", k.name, k.get(s)))
        .collect()
}

/// The knob called `name` (what `sweep` varies).
#[cfg(feature = "lab")]
pub fn knob(name: &str) -> Result<&'static Setting> {
    KNOBS.iter().find(|k| k.name == name).ok_or_else(|| {
        Error::Invalid(format!(
            "no knob {name:?}; the knobs are {}",
            names(KNOBS.iter())
        ))
    })
}

/// The `[render]` key called `name`.
pub fn setting(name: &str) -> std::result::Result<&'static Setting, String> {
    all()
        .find(|k| k.name == name)
        .ok_or_else(|| format!("unknown key {name:?}; the keys are {}", names(all())))
}

/// Apply `KEY=VALUE` (any `[render]` key) to `s`.
#[cfg(feature = "lab")]
pub fn apply(s: &mut RenderSettings, assignment: &str) -> Result<()> {
    let (name, value) = assignment
        .split_once('=')
        .ok_or_else(|| Error::Invalid(format!("{assignment:?}: expected KEY=VALUE")))?;
    setting(name.trim()).map_err(Error::Invalid)?.set(s, value)
}

/// Apply a scene file's `[render]` table to `s`, key by key through the registry. Errors are
/// `(key, message)`; the caller adds the file and line. `light_error` and `light_cutoff` are
/// one budget: a table may name one of them.
pub fn apply_table<'a>(
    s: &mut RenderSettings,
    table: impl IntoIterator<Item = (&'a str, &'a toml::Value)>,
) -> std::result::Result<(), (String, String)> {
    let mut budget = None;
    for (key, value) in table {
        let entry = setting(key).map_err(|m| (key.to_string(), m))?;
        if key == "light_error" || key == "light_cutoff" {
            if let Some(other) = budget.replace(key) {
                return Err((
                    key.to_string(),
                    format!("set light_error or light_cutoff, not both (also {other})"),
                ));
            }
        }
        entry
            .set_value(s, value)
            .map_err(|m| (key.to_string(), m))?;
    }
    Ok(())
}

/// The help of `--set`, generated from the registry: one line per key with its values.
#[cfg(feature = "lab")]
pub fn help() -> String {
    let line = |k: &Setting| format!("  {:<14} {}: {}", k.name, k.values, k.trades);
    let mut s = String::from("knobs (accuracy against speed; `sweep` varies these):\n");
    for k in &KNOBS {
        s.push_str(&line(k));
        s.push('\n');
    }
    s.push_str("scene keys:\n");
    for k in &SCENE_KEYS {
        s.push_str(&line(k));
        s.push('\n');
    }
    s
}

/// The registry as a Markdown table (docs/knobs.md holds it between the `settings-table`
/// anchors; `tests/docs.rs` checks they agree).
#[cfg(feature = "lab")]
pub fn markdown_table() -> String {
    let mut s = String::from(
        "| key | values (default first) | what it does or trades | swept by default |\n|---|---|---|---|\n",
    );
    for k in all() {
        let sweep = if k.sweep.is_empty() {
            "-".to_string()
        } else {
            k.sweep.join(", ")
        };
        s.push_str(&format!(
            "| `{}` | {} | {} | {sweep} |\n",
            k.name, k.values, k.trades
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn every_knob_round_trips_its_sweep_values() {
        let mut s = crate::scene::builtin_scene().render;
        for k in all() {
            for v in k.sweep {
                k.set(&mut s, v).unwrap();
                let back = k.get(&s);
                let mut t = s.clone();
                k.set(&mut t, &back).unwrap();
                assert_eq!(s, t, "{}={v}", k.name);
            }
        }
        assert!(apply(&mut s, "tile=5").is_err());
        assert!(apply(&mut s, "precision=f128").is_err());
        assert!(apply(&mut s, "nothing=1").is_err());
        assert!(apply(&mut s, "light_error=-1").is_err());
        assert!(apply(&mut s, "width=wide").is_err());
        apply(&mut s, "width=320").unwrap();
        apply(&mut s, "background=[0.5, 0.25, 0]").unwrap();
        assert_eq!(s.background, DVec3::new(0.5, 0.25, 0.0));
        apply(&mut s, "background=0.5").unwrap();
        assert_eq!(s.background, DVec3::splat(0.5));
        assert!(apply(&mut s, "background=[1, 2]").is_err());
        apply(&mut s, "specialize=false").unwrap();
        assert!(!s.specialize);
        assert_eq!(s.width, 320);
        apply(&mut s, "light_cutoff=1/256").unwrap();
        assert_eq!(s.light_budget, LightBudget::Cutoff(1.0 / 256.0));
    }
}

#[cfg(test)]
mod table_tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_table_goes_through_the_same_entries_as_set() {
        let t: toml::Table = toml::from_str(
            "width = 64\nprecision = \"f16\"\nlight_cutoff = 0.004\nbackground = [0, 0, 1]",
        )
        .unwrap();
        let mut s = crate::scene::builtin_scene().render;
        apply_table(&mut s, t.iter().map(|(k, v)| (k.as_str(), v))).unwrap();
        let mut u = crate::scene::builtin_scene().render;
        for a in [
            "width=64",
            "precision=f16",
            "light_cutoff=0.004",
            "background=0,0,1",
        ] {
            apply(&mut u, a).unwrap();
        }
        assert_eq!(s, u);
        let both: toml::Table = toml::from_str("light_error = 0\nlight_cutoff = 0.1").unwrap();
        let e = apply_table(&mut s, both.iter().map(|(k, v)| (k.as_str(), v))).unwrap_err();
        assert!(e.1.contains("not both"), "{e:?}");
        let bad: toml::Table = toml::from_str("tile = 5").unwrap();
        let e = apply_table(&mut s, bad.iter().map(|(k, v)| (k.as_str(), v))).unwrap_err();
        assert_eq!(e.0, "tile");
    }

    #[test]
    fn the_help_names_every_key_and_value() {
        let h = help();
        for k in all() {
            assert!(h.contains(k.name) && h.contains(k.values), "{}", k.name);
        }
        assert!(h.contains("auto, builtin, squaring, exp2"));
    }
}
