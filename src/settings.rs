//! The accuracy/speed knobs: every setting that trades error for run time, in one registry.
//!
//! Each knob is a `[render]` key of the scene file, a `--set KNOB=VALUE` of the command line
//! (`render` and `check`; `sweep --set KNOB=V1,V2,...` sweeps it), and a field of
//! [`RenderSettings`] for library callers.
//! `sweep` walks the same registry ([`KNOBS`]), so a knob added here is swept, documented in
//! `deferred-phong sweep --help` and settable everywhere at once.
//!
//! | knob | values (default first) | trades |
//! |---|---|---|
//! | `culling` | auto, none, tiled, clustered | a culling pass against lights evaluated per pixel |
//! | `light_error` | >= 0 (0) | certified error per pixel for fewer lights evaluated |
//! | `light_cutoff` | > 0 | the engines' per-light cutoff (bound still certified) |
//! | `precision` | f32, f64, f16 | lighting arithmetic: f64 rebuilds each surface from its triangle in f64 |
//! | `pow` | auto, builtin, squaring, exp2 | how `x^e` is computed for specular and spot exponents |
//! | `positions` | stored, depth | 16 B/px RGBA32F view position, or 4 B/px view depth and a ray per pixel |
//! | `normals` | f32, oct16, oct8 | 16 B/px, or octahedral 2x16 bits (4 B), 2x8 bits (2 B) |
//! | `hdr` | f32, f16 | the output image: 16 B/px RGBA32F or 8 B/px RGBA16F |
//! | `tile` | 8, 4, 16 | workgroup side of the brute-force lighting dispatch |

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
}

impl Default for LightBudget {
    fn default() -> Self {
        LightBudget::Error(0.0)
    }
}

/// Which specular lobe every light uses (seed: "Phong vs. Blinn-Phong").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpecularModel {
    /// `max(0, r . v)^alpha` with `r = 2 (l . n) n - l`.
    Phong,
    /// `max(0, n . h)^alpha` with `h = (l + v) / |l + v|`.
    Blinn,
}

/// How normals (and Gouraud colours) are interpolated across a triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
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
    /// tile): one of [`TILES`].
    pub tile: u32,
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
        }
    }
}

/// One knob: its name, accepted values, what it trades, its default sweep, and how to read
/// and set it on [`RenderSettings`].
pub struct Knob {
    pub name: &'static str,
    pub values: &'static str,
    pub trades: &'static str,
    /// The values `sweep` tries when `--set` does not name this knob's values.
    pub sweep: &'static [&'static str],
    set: fn(&mut RenderSettings, &str) -> std::result::Result<(), String>,
    get: fn(&RenderSettings) -> String,
}

impl Knob {
    /// Set this knob on `s` from its text form (as in `--set` or a scene file).
    pub fn set(&self, s: &mut RenderSettings, value: &str) -> Result<()> {
        (self.set)(s, value.trim()).map_err(|m| {
            Error::Invalid(format!(
                "knob {}={value}: {m} (values: {})",
                self.name, self.values
            ))
        })
    }

    /// This knob's value on `s` as text ("-" for a budget not in force).
    pub fn get(&self, s: &RenderSettings) -> String {
        (self.get)(s)
    }
}

/// Parse one of a serde enum's lowercase names ([`Knob::set`] lists the accepted ones).
fn parse_enum<T: serde::de::DeserializeOwned>(v: &str) -> std::result::Result<T, String> {
    serde_json::from_value(serde_json::Value::String(v.to_string()))
        .map_err(|_| format!("{v:?} is not one of the values"))
}

fn name_of<T: serde::Serialize>(t: &T) -> String {
    match serde_json::to_value(t) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".into(),
    }
}

fn parse_budget(v: &str) -> std::result::Result<f64, String> {
    let x = match v.split_once('/') {
        // "1/256" as a convenience for 8-bit steps.
        Some((a, b)) => {
            let (a, b): (f64, f64) = (
                a.trim()
                    .parse()
                    .map_err(|_| format!("{v:?} is not a number"))?,
                b.trim()
                    .parse()
                    .map_err(|_| format!("{v:?} is not a number"))?,
            );
            a / b
        }
        None => v.parse().map_err(|_| format!("{v:?} is not a number"))?,
    };
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("{v:?} must be finite and >= 0"))
    }
}

/// Every knob, in the order `sweep` reports them.
pub static KNOBS: [Knob; 9] = [
    Knob {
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
    Knob {
        name: "light_error",
        values: "a number >= 0 (or a/b)",
        trades: "a certified error bound per pixel and channel for fewer lights evaluated",
        sweep: &["0", "1/1024", "1/256"],
        set: |s, v| {
            s.light_budget = LightBudget::Error(parse_budget(v)?);
            Ok(())
        },
        get: |s| match s.light_budget {
            LightBudget::Error(e) => format!("{e}"),
            LightBudget::Cutoff(_) => "-".into(),
        },
    },
    Knob {
        name: "light_cutoff",
        values: "a number > 0 (or a/b)",
        trades: "drops each light whose own bound over a tile is below it (bound reported)",
        sweep: &["1/4096", "1/1024", "1/256"],
        set: |s, v| {
            let t = parse_budget(v)?;
            if t <= 0.0 {
                return Err("must be > 0".into());
            }
            s.light_budget = LightBudget::Cutoff(t);
            Ok(())
        },
        get: |s| match s.light_budget {
            LightBudget::Cutoff(t) => format!("{t}"),
            LightBudget::Error(_) => "-".into(),
        },
    },
    Knob {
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
    Knob {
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
    Knob {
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
    Knob {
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
    Knob {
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
    Knob {
        name: "tile",
        values: "4, 8, 16",
        trades: "workgroup size of the brute-force lighting (scheduling only; same image)",
        sweep: &["4", "8", "16"],
        set: |s, v| {
            let t: u32 = v.parse().map_err(|_| format!("{v:?} is not a number"))?;
            if !TILES.contains(&t) {
                return Err(format!("{t} is not one of the values"));
            }
            s.knobs.tile = t;
            Ok(())
        },
        get: |s| s.knobs.tile.to_string(),
    },
];

/// The knob called `name`.
pub fn knob(name: &str) -> Result<&'static Knob> {
    KNOBS.iter().find(|k| k.name == name).ok_or_else(|| {
        let names: Vec<&str> = KNOBS.iter().map(|k| k.name).collect();
        Error::Invalid(format!(
            "no knob {name:?}; the knobs are {}",
            names.join(", ")
        ))
    })
}

/// Apply `KNOB=VALUE` to `s`.
pub fn apply(s: &mut RenderSettings, assignment: &str) -> Result<()> {
    let (name, value) = assignment
        .split_once('=')
        .ok_or_else(|| Error::Invalid(format!("{assignment:?}: expected KNOB=VALUE")))?;
    knob(name.trim())?.set(s, value)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn every_knob_round_trips_its_sweep_values() {
        let mut s = crate::scene::builtin_scene().render;
        for k in &KNOBS {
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
        apply(&mut s, "light_cutoff=1/256").unwrap();
        assert_eq!(s.light_budget, LightBudget::Cutoff(1.0 / 256.0));
    }
}
