//! Every `#define` a shader gets, assembled here and nowhere else: the constant codes that tie
//! GLSL to Rust ([`crate::gpu::layout::glsl_defines`]), the frame's variant (interpolation,
//! specular model, knobs), what its plan leaves out, its light batch size and culling tiles,
//! and the culling pass's own ([`cull_defines`]). The pipeline cache keys on these lists, so
//! a frame with other decisions gets another pipeline and nothing else can tell them apart.

use crate::frame::Frame;
use crate::gpu::layout::{glsl_defines, LIGHT_WINDOWS};
use crate::settings::{Hdr, Interpolation, Normals, Positions, PowMode, Precision, SpecularModel};

use super::culling::cull_tiles;
use super::frame_plan::{Plan, Ranges};

/// Every `#define` any shader sees, in one place so Rust and GLSL cannot drift apart: the
/// constants below, and the frame's variant (interpolation, specular model) and the device's
/// light batch size. The pipeline cache keys on this list.
///
/// `slices`: `None` for unculled lighting, else the depth slices per culling tile (1: tiled).
pub fn shader_defines(
    frame: &Frame,
    plan: &Plan,
    lights_per_batch: u32,
    slices: Option<u32>,
) -> Vec<(String, String)> {
    let mut d = glsl_defines();
    let flag = |b: bool| (b as u32).to_string();
    d.push((
        "LINEAR_INTERPOLATION".into(),
        flag(frame.interpolation == Interpolation::Linear),
    ));
    d.push((
        "SPECULAR_BLINN".into(),
        flag(frame.specular == SpecularModel::Blinn),
    ));
    d.push(("LIGHTS_PER_BATCH".into(), lights_per_batch.to_string()));
    // The accuracy knobs (src/settings.rs), each read by the shaders it names.
    let k = &frame.knobs;
    let precision = match k.precision {
        Precision::F32 => 32,
        Precision::F64 => 64,
        Precision::F16 => 16,
    };
    d.push(("PRECISION".into(), precision.to_string()));
    let pow = match k.pow {
        PowMode::Builtin => 0,
        PowMode::Squaring => 1,
        PowMode::Exp2 => 2,
        PowMode::Auto => 3,
    };
    d.push(("POW_MODE".into(), pow.to_string()));
    d.push((
        "POSITIONS_DEPTH".into(),
        flag(k.positions == Positions::Depth),
    ));
    let oct = match k.normals {
        Normals::F32 => 0,
        Normals::Oct16 => 16,
        Normals::Oct8 => 8,
    };
    d.push(("NORMALS_OCT".into(), oct.to_string()));
    d.push(("HDR_F16".into(), flag(k.hdr == Hdr::F16)));
    // What the frame's plan leaves out (src/plan/frame_plan.rs).
    d.extend(plan.defines(k.precision));
    d.extend(spec_pow_defines(plan.shininess, frame.specular, k.pow));
    // The culled lighting runs one workgroup per culling tile (its indirect dispatches name
    // tiles); the brute-force one takes the `tile` knob.
    let tile = slices.map_or(k.tile, |s| cull_tiles(s).1);
    d.push(("TILE".into(), tile.to_string()));
    d.push(("CULL_TILE".into(), tile.to_string()));
    d.push(("CULLING".into(), flag(slices.is_some())));
    d.push((
        "FAR_FIELD".into(),
        flag(slices.is_some() && super::culling::far_field(frame)),
    ));
    d.push((
        "LIGHT_TREE".into(),
        flag(slices.is_some() && super::culling::light_tree(frame)),
    ));
    // The hierarchy's children per node (the per-pixel cut's unrolled loops).
    d.push((
        "TREE_BRANCH".into(),
        format!("{}u", crate::gpu::tree::BRANCH),
    ));
    d.push((
        "PIXEL_CUT".into(),
        flag(slices == Some(1) && super::culling::pixel_cut(frame)),
    ));
    d.push(("SLICES".into(), slices.unwrap_or(1).to_string()));
    d.push(("LIGHT_WINDOWS".into(), LIGHT_WINDOWS.to_string()));
    d
}

/// How `spec_pow` raises the specular term to the shininess, decided here instead of by the
/// preprocessor: `BLINN_SQUARED` (1: Blinn-Phong takes `(n.h)^2 = (n.s)^2 / s.s` and raises it
/// to alpha/2, one square root and one division fewer per light) where an even integer
/// shininess >= 2 is folded and `pow` squares (squaring or auto); and `SPEC_POW_CHAIN`, the
/// repeated squaring for a folded integer exponent (<= 2^16) as straight-line GLSL: `b` holds
/// `x^(2^k)` at bit `k`, `r` the product of the bits set.
pub fn spec_pow_defines(
    shininess: Option<f64>,
    specular: SpecularModel,
    pow: PowMode,
) -> Vec<(String, String)> {
    let squares = matches!(pow, PowMode::Squaring | PowMode::Auto);
    let int = shininess
        .filter(|a| a.fract() == 0.0 && (0.0..=65536.0).contains(a))
        .map(|a| a as u32);
    let blinn_squared = specular == SpecularModel::Blinn
        && squares
        && int.is_some_and(|n| n >= 2 && n % 2 == 0);
    let mut d = vec![("BLINN_SQUARED".to_string(), (blinn_squared as u32).to_string())];
    if let (Some(n), true) = (int, squares) {
        let e = if blinn_squared { n / 2 } else { n };
        let mut chain = Vec::new();
        for k in 0..=16 {
            let bit = 1u32 << k;
            if k > 0 {
                if e < bit {
                    break;
                }
                chain.push("b *= b;");
            }
            if e & bit != 0 {
                chain.push("r *= b;");
            }
        }
        d.push(("SPEC_POW_CHAIN".into(), chain.join(" ")));
    }
    d
}

impl Plan {
    /// The `#define`s of this plan (every shader gets them; `precision` picks how the folded
    /// attenuation is written: f64 literals for the f64 lighting).
    pub fn defines(&self, precision: Precision) -> Vec<(String, String)> {
        let flag = |b: bool| (b as u32).to_string();
        let mut d = vec![
            ("HAS_AMBIENT_LIGHTS".to_string(), flag(self.lights.ambient)),
            ("HAS_POINT".to_string(), flag(self.lights.point)),
            ("HAS_SPOT".to_string(), flag(self.lights.spot)),
            ("HAS_DIRECTIONAL".to_string(), flag(self.lights.directional)),
            ("AMBIENT_TERM".to_string(), flag(self.ambient_term)),
            ("SPECULAR_TERM".to_string(), flag(self.specular_term)),
            ("VERTEX_LIGHTING".to_string(), flag(self.vertex_lighting)),
            ("SHADE_POINTS".to_string(), flag(self.shade_points)),
            ("DIRECT_OUTPUT".to_string(), flag(!self.lighting_pass)),
            ("LIGHT_COMPACT".to_string(), flag(self.compact_lights)),
            (
                "ATTENUATION_FOLDED".to_string(),
                flag(self.attenuation.is_some()),
            ),
            // Within a quarter of the arithmetic's largest value (f64 never gets there from
            // f32 intensities... or from any finite one it holds: it is not scaled).
            (
                "BRACKET_SCALED".to_string(),
                flag(match precision {
                    Precision::F64 => false,
                    Precision::F16 => self.bracket_max >= f64::from(crate::gpu::encoding::F16_MAX) / 4.0,
                    _ => self.bracket_max >= f32::MAX as f64 / 4.0,
                }),
            ),
        ];
        // The exact values the records hold: f32 (shortest round-trip form), or f64 with the
        // `lf` suffix for the f64 lighting.
        let lit = |x: f64| match precision {
            Precision::F64 => format!("{x:?}lf"),
            _ => format!("{:?}", x as f32),
        };
        if let Some(a) = self.shininess {
            d.push(("SHININESS".into(), lit(a)));
            // Squaring is unrolled for integers up to 2^16 (at most 32 products).
            if a.fract() == 0.0 && (0.0..=65536.0).contains(&a) {
                d.push(("SHININESS_INT".into(), format!("{}", a as u32)));
            }
        }
        // Shared intensities as GLSL vec3 constructors of the exact record values.
        let names = ["LIGHT_LA_SHARED", "LIGHT_LD_SHARED", "LIGHT_LS_SHARED"];
        for (name, v) in names.iter().zip(self.intensities) {
            if let Some([r, g, b]) = v {
                let ty = match precision {
                    Precision::F64 => "dvec3",
                    _ => "vec3",
                };
                d.push((
                    (*name).into(),
                    format!("{ty}({}, {}, {})", lit(r), lit(g), lit(b)),
                ));
            }
        }
        let (has_range, folded) = match self.ranges {
            Ranges::None => (false, None),
            Ranges::Shared(r) => (true, Some(r)),
            Ranges::PerLight => (true, None),
        };
        d.push(("HAS_RANGE".into(), flag(has_range)));
        d.push(("RANGE_FOLDED".into(), flag(folded.is_some())));
        if let Some(r) = folded {
            d.push(("ATT_RANGE".into(), lit(r)));
        }
        if let Some([a, b, c]) = self.attenuation {
            d.push(("ATT_A".into(), lit(a)));
            d.push(("ATT_B".into(), lit(b)));
            d.push(("ATT_C".into(), lit(c)));
            d.push(("ATT_DISTANCE".into(), flag(a != 0.0 || b != 0.0)));
        }
        d
    }
}

/// What the culling shaders are compiled for besides the frame: the device's compute shared
/// memory (bytes) and its loop limit (`LOOP_LIMIT`: the loop iterations one shader invocation
/// may run in all, 0 for none; [`loop_limit`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceLimits {
    pub shared_memory: u32,
    pub loop_limit: u32,
}

impl DeviceLimits {
    pub fn of(ctx: &crate::vk::Context) -> DeviceLimits {
        DeviceLimits {
            shared_memory: ctx.properties.limits.max_compute_shared_memory_size,
            loop_limit: loop_limit(ctx),
        }
    }
}

/// llvmpipe's loop limit, as the loop passes a shader invocation runs in all: gallivm gives
/// each shader function one loop limiter, set to 65,535 at its entry and decremented at every
/// back edge of every loop, never reset; where it reaches 0 every loop stops, silently
/// (measured by tests/driver_loop_limit.rs: a loop's exit pass takes one too, so two loops
/// ran 40,000 and 25,534 iterations) (Mesa, gallivm/lp_bld_ir_common.c, `loop_limiter`;
/// measured here: a million-light culling pass whose hierarchy walk spent it wrote lists it
/// never filled, 3.1 of error against a certified 2.2e-3; docs/many-lights.md, "The driver's
/// loop limit").
pub const CPU_LOOP_LIMIT: u32 = 65_534;

/// The loop limit the culling pass keeps to on `ctx`'s device: [`CPU_LOOP_LIMIT`] on a CPU
/// driver (llvmpipe; another CPU driver only loses some culling to the account), 0 (none) on
/// a GPU.
pub fn loop_limit(ctx: &crate::vk::Context) -> u32 {
    if ctx.properties.device_type == ash::vk::PhysicalDeviceType::CPU {
        CPU_LOOP_LIMIT
    } else {
        0
    }
}

/// Nodes one wave of cull.comp's hierarchy walk holds (`TREE_WAVE`), and leaves it may open
/// (`TREE_NEAR`: 32 lights each); a tile whose walk needs more tests every light instead.
/// They live in device memory (`tree_scratch_words` a tile, glsl/cull_shared.glsl), so they
/// are not bounded by the 32 KiB of shared memory that held 512 and 1,024.
pub const TREE_WAVE: u32 = 32768;
pub const TREE_NEAR: u32 = 8192;

/// Words of one tile's scratch region for the hierarchy walk of `lights` lights (cull_shared.glsl's
/// `scratch_words`): two waves of node indices and costs, the opened leaves, a bit per leaf;
/// a wave holds at most the tree's nodes, the opened leaves at most its leaves.
pub fn tree_scratch_words(lights: usize) -> u64 {
    let leaves = lights.div_ceil(crate::gpu::layout::RUN) as u64;
    let wave = crate::gpu::tree::node_count(lights).min(TREE_WAVE as u64);
    4 * wave + leaves.min(TREE_NEAR as u64) + leaves.div_ceil(32)
}

/// cull.comp's defines: the frame's `defines` with SLICES replaced (level 1 is never sliced),
/// WG (the workgroup's invocations: 256 at level 1, one per pixel of a tile at level 2; on
/// lavapipe a barrier costs more the more invocations wait at it, and level 2 has many small
/// tiles), CULL_LEVEL, and KEEP_WORDS, the words of pass A's verdict bits: what
/// `shared_memory` bytes leave after cull.comp's other shared arrays (12.2 KiB at level 1 with
/// the budget's 384 bins, 3.8 KiB to spare, and at level 2 with FAR_FIELD the far terms'
/// reduction, 10 more floats per invocation, and with LIGHT_TREE the walk's counters), at most
/// 16 KiB.
pub fn cull_defines(
    defines: &[(String, String)],
    level: u32,
    slices: u32,
    device: DeviceLimits,
) -> Vec<(String, String)> {
    let shared_memory = device.shared_memory;
    let tile = cull_tiles(slices).1;
    let threads = if level == 1 {
        256
    } else {
        (tile * tile).max(64)
    };
    let on = |name: &str| defines.iter().any(|(k, v)| k == name && v == "1");
    let far = level == 2 && on("FAR_FIELD");
    // the walk's counters and the groups' expansion (its waves live in device memory)
    let tree = level == 2 && on("LIGHT_TREE");
    let reserved = 16384
        + if far {
            // s_part holds the 19 second-order terms per invocation instead of 9; s_far and
            // s_tree_far all 34 per channel
            let (terms, terms_2) = (crate::far_field::TERMS as u32, crate::far_field::TERMS_2 as u32);
            (terms_2 - 9) * 4 * threads + 2 * 3 * terms * 4 + 256
        } else {
            0
        }
        + if tree { 4 * 64 } else { 0 };
    let keep_words = (shared_memory.saturating_sub(reserved) / 4).clamp(1, 4096);
    defines
        .iter()
        .map(|(k, v)| {
            if k == "SLICES" {
                (k.clone(), slices.to_string())
            } else {
                (k.clone(), v.clone())
            }
        })
        .chain([
            ("KEEP_WORDS".to_string(), keep_words.to_string()),
            ("WG".to_string(), threads.to_string()),
            ("CULL_LEVEL".to_string(), level.to_string()),
            ("TREE_WAVE".to_string(), TREE_WAVE.to_string()),
            ("TREE_NEAR".to_string(), TREE_NEAR.to_string()),
            ("LOOP_LIMIT".to_string(), device.loop_limit.to_string()),
        ])
        .collect()
}
