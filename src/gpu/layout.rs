//! GPU-visible data: `#[repr(C)]` Pod twins of the scene types, built from f64 host values.
//!
//! Every struct's size and field offsets are asserted at compile time against the GLSL layout
//! in `glsl/common.glsl` (std140 for uniform blocks, std430 for storage blocks; both are the
//! same here because every member is a vec4 or mat4). A mismatch fails the build, not the image.

use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};
use glam::{DMat3, DMat4, DVec3};

use crate::scene::{Light, Material};

/// Light type codes: shared with GLSL as `#define`s (see [`glsl_defines`]).
pub const LIGHT_AMBIENT: u32 = 0;
pub const LIGHT_POINT: u32 = 1;
pub const LIGHT_SPOT: u32 = 2;
pub const LIGHT_DIRECTIONAL: u32 = 3;
/// Shading model codes stored in the G-buffer.
pub const SHADING_FLAT: u32 = 0;
pub const SHADING_GOURAUD: u32 = 1;
pub const SHADING_PHONG: u32 = 2;

/// The `SHADING_*` code of a shading model (objects' records, and the G-buffer's ids as
/// `encoding::decode_ids` expands them).
pub fn shading_code(s: crate::scene::ShadingModel) -> u32 {
    use crate::scene::ShadingModel;
    match s {
        ShadingModel::Flat => SHADING_FLAT,
        ShadingModel::Gouraud => SHADING_GOURAUD,
        ShadingModel::Phong => SHADING_PHONG,
    }
}

/// `struct Light` in common.glsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLight {
    /// xyz: view-space position (point, spot); w: light type code.
    pub position_type: [f32; 4],
    /// xyz: view-space unit direction the light travels (spot axis l0, directional); w: cos(theta).
    pub direction_cos: [f32; 4],
    /// rgb: ambient intensity (the ambient light's L_a too); w: spot exponent.
    pub ambient_exponent: [f32; 4],
    /// rgb: diffuse intensity; w: attenuation a.
    pub diffuse_a: [f32; 4],
    /// rgb: specular intensity; w: attenuation b.
    pub specular_b: [f32; 4],
    /// x: attenuation c; y: range R of the window (0: none); zw: unused.
    pub c_pad: [f32; 4],
}
const _: () = assert!(size_of::<GpuLight>() == 96);
const _: () = assert!(offset_of!(GpuLight, direction_cos) == 16);
const _: () = assert!(offset_of!(GpuLight, ambient_exponent) == 32);
const _: () = assert!(offset_of!(GpuLight, diffuse_a) == 48);
const _: () = assert!(offset_of!(GpuLight, specular_b) == 64);
const _: () = assert!(offset_of!(GpuLight, c_pad) == 80);

/// `struct Light` in common.glsl with `LIGHT_COMPACT`: [`GpuLight`] without the spot cone,
/// for plans with no spot light (64 bytes instead of 96: 1,024 lights per 64 KiB batch
/// instead of 682, and two fewer vec4 loads where a loop reads the whole record).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLightCompact {
    /// xyz: view-space position (point), or the unit direction the light travels
    /// (directional); w: light type code.
    pub position_type: [f32; 4],
    /// rgb: ambient intensity; w: attenuation c.
    pub ambient_c: [f32; 4],
    /// rgb: diffuse intensity; w: attenuation a.
    pub diffuse_a: [f32; 4],
    /// rgb: specular intensity; w: attenuation b.
    pub specular_b: [f32; 4],
}
const _: () = assert!(size_of::<GpuLightCompact>() == 64);
const _: () = assert!(offset_of!(GpuLightCompact, ambient_c) == 16);
const _: () = assert!(offset_of!(GpuLightCompact, diffuse_a) == 32);
const _: () = assert!(offset_of!(GpuLightCompact, specular_b) == 48);

impl GpuLightCompact {
    /// The same light, without the cone and the range: `None` for a spot light, which needs
    /// the cone. (A plan makes records compact only where no light has a range of its own: the
    /// shaders then take a shared range from the plan's `ATT_RANGE`.)
    pub fn of(l: &GpuLight) -> Option<GpuLightCompact> {
        let [p, d, a, df, sp, c] = [
            l.position_type,
            l.direction_cos,
            l.ambient_exponent,
            l.diffuse_a,
            l.specular_b,
            l.c_pad,
        ];
        let kind = p[3] as u32;
        let where_ = match kind {
            LIGHT_SPOT => return None,
            LIGHT_DIRECTIONAL => [d[0], d[1], d[2], p[3]],
            _ => p,
        };
        Some(GpuLightCompact {
            position_type: where_,
            ambient_c: [a[0], a[1], a[2], c[0]],
            diffuse_a: df,
            specular_b: sp,
        })
    }
}

/// The light record layout a plan uploads (common.glsl's `LIGHT_COMPACT`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum LightRecord {
    /// [`GpuLight`], 96 bytes: every light type.
    Full,
    /// [`GpuLightCompact`], 64 bytes: no spot lights.
    Compact,
}

impl LightRecord {
    pub fn bytes(self) -> u64 {
        match self {
            LightRecord::Full => size_of::<GpuLight>() as u64,
            LightRecord::Compact => size_of::<GpuLightCompact>() as u64,
        }
    }

    /// `lights` in this layout, as the light buffer holds them.
    pub fn encode(self, lights: &[GpuLight]) -> crate::error::Result<Vec<u8>> {
        match self {
            LightRecord::Full => Ok(bytemuck::cast_slice(lights).to_vec()),
            LightRecord::Compact => {
                let c: Option<Vec<GpuLightCompact>> =
                    lights.iter().map(GpuLightCompact::of).collect();
                let c = c.ok_or_else(|| {
                    crate::Error::Invalid(
                        "a spot light cannot be written as a compact light record".into(),
                    )
                })?;
                Ok(bytemuck::cast_slice(&c).to_vec())
            }
        }
    }
}

/// Lights bounded together by the culling pass (cull.comp's `Run`, cull_records.glsl): 32
/// consecutive candidates, i.e. lights of the spatially ordered light buffer (built here) or
/// entries of a super tile's list (built by cull.comp). Every field bounds every member: the
/// box holds their positions, the attenuation coefficients are the smallest, the maxima and the
/// sums (rounded up) of their intensities are the largest.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuRun {
    /// xyz: smallest position; w: 1 where a member has no position (directional, ambient):
    /// such a run is never bounded as a whole.
    pub box_min: [f32; 4],
    /// xyz: largest position; w: largest L_a over members and channels.
    pub box_max_la: [f32; 4],
    /// xyz: smallest attenuation a, b, c; w: largest L_d.
    pub att_ld: [f32; 4],
    /// rgb: sum of L_a; w: largest L_s.
    pub sum_a_ls: [f32; 4],
    /// rgb: sum of L_d; w: smallest cos(theta) of the members' cones (-1 with a point light).
    pub sum_d_cos: [f32; 4],
    /// rgb: sum of L_s.
    pub sum_s: [f32; 4],
    /// xyz: unit axis of the members' spot axes (their normalized sum); w: the largest angle
    /// between it and a member's axis, rounded up (pi where a member is not a spot).
    pub spot_axis_spread: [f32; 4],
    /// x: the largest range R of the members' windows (0: a member has none); yzw: unused.
    pub range_pad: [f32; 4],
}
const _: () = assert!(size_of::<GpuRun>() == 128);
const _: () = assert!(offset_of!(GpuRun, box_max_la) == 16);
const _: () = assert!(offset_of!(GpuRun, att_ld) == 32);
const _: () = assert!(offset_of!(GpuRun, sum_a_ls) == 48);
const _: () = assert!(offset_of!(GpuRun, sum_d_cos) == 64);
const _: () = assert!(offset_of!(GpuRun, sum_s) == 80);
const _: () = assert!(offset_of!(GpuRun, spot_axis_spread) == 96);
const _: () = assert!(offset_of!(GpuRun, range_pad) == 112);

/// Bytes of one level-2 record's far-field expansion (far_field.glsl's FAR_VEC4S vec4s: the
/// centre and count, then 3 channels x 34 coefficients, then the specular midpoints of what
/// the tile left out and their sum's relative rounding).
pub const FAR_RECORD_BYTES: u64 = 16 * 28;

/// A node of the light hierarchy (cull_records.glsl's `Node`; [`crate::gpu::tree`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuNode {
    /// The bound of every light below (`run_bound` tests a node as a run).
    pub run: GpuRun,
    /// xyz: the lights' centroid Y (weighted by their summed diffuse channels); w: 1 if the
    /// far field may take the node (point lights, no range, one attenuation, finite moments).
    pub centre_flags: [f32; 4],
    /// xyz: the attenuation a, b, c every light shares (where w of `centre_flags` is 1).
    pub att: [f32; 4],
    /// x: first child, y: children (0: a leaf), z: first light, w: lights.
    pub links: [u32; 4],
    /// Per channel of L_d: `sum w s` (s = y - Y).
    pub s1: [[f32; 4]; 3],
    /// Per channel (two vec4s each): `sum w s s^T` as xx yy zz xy | xz yz.
    pub m2: [[f32; 4]; 6],
    /// Per channel: `sum w |s|`, `sum w |s|^2`, `sum w |s|^3`, `sum w` (rounded up).
    pub abs: [[f32; 4]; 3],
    /// Per channel (three vec4s each): `sum w s_j s_k s_l` as xxx yyy zzz xxy | xxz xyy yyz
    /// xzz | yzz xyz, then `sum w |s|^4` (rounded up) and 0: the third-order group expansion
    /// (`far_field::Moments3`, `eq:far-group-3`).
    pub m3: [[f32; 4]; 9],
    /// The lights' oriented box (`gpu::tree`, principal axes): three unit axes a_k (xyz) with
    /// half extents h_k (w), then the centre o (xyz); every light lies in
    /// `o + sum t_k a_k`, `|t_k| <= h_k`.
    pub obb: [[f32; 4]; 4],
    /// x: the node the per-pixel walk looks at after this one and everything below it (its
    /// next sibling, else its parent's `walk.x`; [`WALK_END`] after the last root): depth
    /// first in index order, with no stack, so that a walk is one index and resumes in the
    /// next dispatch (glsl/pixel_cut.glsl). y, z, w: 0.
    pub walk: [u32; 4],
}
const _: () = assert!(size_of::<GpuNode>() == 128 + 16 * 29);
const _: () = assert!(offset_of!(GpuNode, centre_flags) == 128);
const _: () = assert!(offset_of!(GpuNode, att) == 144);
const _: () = assert!(offset_of!(GpuNode, links) == 160);
const _: () = assert!(offset_of!(GpuNode, s1) == 176);
const _: () = assert!(offset_of!(GpuNode, m2) == 224);
const _: () = assert!(offset_of!(GpuNode, abs) == 320);
const _: () = assert!(offset_of!(GpuNode, m3) == 368);
const _: () = assert!(offset_of!(GpuNode, obb) == 512);
const _: () = assert!(offset_of!(GpuNode, walk) == 576);

/// [`GpuNode::walk`] after the last root: the walk is over (pixel_cut.glsl's WALK_END).
pub const WALK_END: u32 = u32::MAX;

/// One pixel's per-pixel-cut walk between dispatches (pixel_cut.glsl's `PixelWalk`, in
/// lighting_culled.comp's `walks`): written and read only by the GPU; the host sizes the
/// buffer by it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuPixelWalk {
    /// rgb: what the pixel has summed so far; a: the budget spent.
    pub sum_spent: [f32; 4],
    /// rgb: the bound certified so far; a: the weight of the nodes not yet looked at.
    pub bound_pending: [f32; 4],
    /// x: the next node ([`WALK_END`]: over); y: lights evaluated; z: groups taken; w: 1 once
    /// a node that could not be bounded was left out.
    pub state: [u32; 4],
}
const _: () = assert!(size_of::<GpuPixelWalk>() == 48);
const _: () = assert!(offset_of!(GpuPixelWalk, bound_pending) == 16);
const _: () = assert!(offset_of!(GpuPixelWalk, state) == 32);

/// The most dispatches the per-pixel cut's walk takes in a frame (`PIXEL_WALK_DISPATCHES`;
/// on llvmpipe each goes about 1,000 to 2,300 node looks: docs/many-lights.md, "Per-pixel
/// cut"): the first over every tile, each later one only where a walk went on past the one
/// before (indirect, so that unneeded ones cost an empty dispatch). The last drops what a walk
/// still has left with its bound.
pub const PIXEL_WALK_DISPATCHES: u32 = 64;

/// Candidates per [`GpuRun`] (cull.comp's RUN; one 32-bit word of verdict bits).
pub const RUN: usize = 32;

/// The smallest f32 at or above `x` (sums must stay upper bounds after rounding).
pub(crate) fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

impl GpuRun {
    /// The runs of `lights`, [`RUN`] at a time (the last one may be shorter).
    pub fn of(lights: &[GpuLight]) -> Vec<GpuRun> {
        lights
            .chunks(RUN)
            .map(|c| {
                let mut lo = [f32::MAX; 3];
                let mut hi = [f32::MIN; 3];
                let mut att = [f32::MAX; 3];
                let mut max = [0.0f32; 3];
                let mut sums = [[0.0f64; 3]; 3];
                let mut unbounded = false;
                let mut spots = true;
                let mut cos_min = 1.0f32;
                let mut axis = DVec3::ZERO;
                // 0 (no window) as soon as one member has none: the run bound needs the largest.
                let mut range = c.first().map_or(0.0, |l| l.c_pad[1]);
                let dir = |l: &GpuLight| {
                    let d = l.direction_cos;
                    DVec3::new(d[0] as f64, d[1] as f64, d[2] as f64)
                };
                for l in c {
                    let t = l.position_type[3] as u32;
                    unbounded |= t != LIGHT_POINT && t != LIGHT_SPOT;
                    spots &= t == LIGHT_SPOT;
                    cos_min = cos_min.min(l.direction_cos[3]);
                    axis += dir(l);
                    range = if range == 0.0 || l.c_pad[1] == 0.0 {
                        0.0
                    } else {
                        range.max(l.c_pad[1])
                    };
                    let parts = [l.ambient_exponent, l.diffuse_a, l.specular_b];
                    for a in 0..3 {
                        lo[a] = lo[a].min(l.position_type[a]);
                        hi[a] = hi[a].max(l.position_type[a]);
                        for (k, part) in parts.iter().enumerate() {
                            max[k] = max[k].max(part[a]);
                            sums[k][a] += part[a] as f64;
                        }
                    }
                    att[0] = att[0].min(l.diffuse_a[3]);
                    att[1] = att[1].min(l.specular_b[3]);
                    att[2] = att[2].min(l.c_pad[0]);
                }
                let up = |s: [f64; 3], w: f32| [f32_up(s[0]), f32_up(s[1]), f32_up(s[2]), w];
                // The axis cone: every member's axis within `spread` of `axis` (rounded up).
                let pi = std::f64::consts::PI;
                let (axis, spread) = match axis.try_normalize() {
                    Some(a) if spots => {
                        let s = c
                            .iter()
                            .map(|l| dir(l).normalize_or_zero().dot(a).clamp(-1.0, 1.0).acos())
                            .fold(0.0, f64::max);
                        (a, (s + 1e-6).min(pi))
                    }
                    _ => (DVec3::ZERO, pi),
                };
                let cos_min = if spots { cos_min } else { -1.0 };
                GpuRun {
                    box_min: [lo[0], lo[1], lo[2], unbounded as u32 as f32],
                    box_max_la: [hi[0], hi[1], hi[2], max[0]],
                    att_ld: [att[0], att[1], att[2], max[1]],
                    sum_a_ls: up(sums[0], max[2]),
                    sum_d_cos: up(sums[1], cos_min),
                    sum_s: up(sums[2], 0.0),
                    spot_axis_spread: [axis.x as f32, axis.y as f32, axis.z as f32, spread as f32],
                    range_pad: [range, 0.0, 0.0, 0.0],
                }
            })
            .collect()
    }
}

fn v4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

fn d4(v: DVec3, w: f64) -> [f64; 4] {
    [v.x, v.y, v.z, w]
}

/// The six vec4 fields of a light record (common.glsl's `Light`), in f64: the f32 record and
/// the f64 one ([`GpuLight64`]) are both made from this, so they cannot disagree.
fn light_fields(l: &Light) -> [[f64; 4]; 6] {
    let z = DVec3::ZERO;
    match l {
        Light::Ambient { intensity } => [
            d4(z, LIGHT_AMBIENT as f64),
            [0.0; 4],
            d4(*intensity, 0.0),
            [0.0; 4],
            [0.0; 4],
            [1.0, 0.0, 0.0, 0.0],
        ],
        Light::Point {
            position,
            color,
            attenuation: a,
        } => [
            d4(*position, LIGHT_POINT as f64),
            [0.0; 4],
            d4(color.ambient, 0.0),
            d4(color.diffuse, a.a),
            d4(color.specular, a.b),
            [a.c, a.range.unwrap_or(0.0), 0.0, 0.0],
        ],
        Light::Spot {
            position,
            direction,
            color,
            attenuation: a,
            cutoff_deg,
            exponent,
        } => [
            d4(*position, LIGHT_SPOT as f64),
            d4(*direction, cutoff_deg.to_radians().cos()),
            d4(color.ambient, *exponent),
            d4(color.diffuse, a.a),
            d4(color.specular, a.b),
            [a.c, a.range.unwrap_or(0.0), 0.0, 0.0],
        ],
        Light::Directional { direction, color } => [
            d4(z, LIGHT_DIRECTIONAL as f64),
            d4(*direction, 0.0),
            d4(color.ambient, 0.0),
            d4(color.diffuse, 0.0),
            d4(color.specular, 0.0),
            [1.0, 0.0, 0.0, 0.0],
        ],
    }
}

impl GpuLight {
    /// From a light already in view space.
    pub fn from_view(l: &Light) -> GpuLight {
        let f = light_fields(l).map(|v| v.map(|x| x as f32));
        GpuLight {
            position_type: f[0],
            direction_cos: f[1],
            ambient_exponent: f[2],
            diffuse_a: f[3],
            specular_b: f[4],
            c_pad: f[5],
        }
    }
}

/// `struct Light64` in surface64.glsl (std430): [`GpuLight`] in f64, for `precision = "f64"`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLight64 {
    pub position_type: [f64; 4],
    pub direction_cos: [f64; 4],
    pub ambient_exponent: [f64; 4],
    pub diffuse_a: [f64; 4],
    pub specular_b: [f64; 4],
    pub c_pad: [f64; 4],
}
const _: () = assert!(size_of::<GpuLight64>() == 192);
const _: () = assert!(offset_of!(GpuLight64, ambient_exponent) == 64);
const _: () = assert!(offset_of!(GpuLight64, c_pad) == 160);

impl GpuLight64 {
    pub fn from_view(l: &Light) -> GpuLight64 {
        let f = light_fields(l);
        GpuLight64 {
            position_type: f[0],
            direction_cos: f[1],
            ambient_exponent: f[2],
            diffuse_a: f[3],
            specular_b: f[4],
            c_pad: f[5],
        }
    }
}

/// `struct Material64` in surface64.glsl: [`GpuMaterial`] in f64.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuMaterial64 {
    pub ka: [f64; 4],
    pub kd: [f64; 4],
    pub ks_shininess: [f64; 4],
}
const _: () = assert!(size_of::<GpuMaterial64>() == 96);
const _: () = assert!(offset_of!(GpuMaterial64, ks_shininess) == 64);

impl From<&Material> for GpuMaterial64 {
    fn from(m: &Material) -> Self {
        GpuMaterial64 {
            ka: d4(m.ka, 0.0),
            kd: d4(m.kd, 0.0),
            ks_shininess: d4(m.ks, m.shininess),
        }
    }
}

/// `struct Object64` in surface64.glsl: what the f64 lighting needs to rebuild a pixel's
/// surface from its triangle (model-view, projection times model-view, normal matrix, and
/// where the object's indices and vertices start).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuObject64 {
    pub model_view: [[f64; 4]; 4],
    /// Projection times model-view: model space to clip space.
    pub clip: [[f64; 4]; 4],
    pub normal_matrix: [[f64; 4]; 3],
    /// x: first index in the index buffer; y: vertex offset; zw: 0.
    pub info: [u32; 4],
    pub pad: [u32; 4],
}
const _: () = assert!(size_of::<GpuObject64>() == 384);
const _: () = assert!(offset_of!(GpuObject64, clip) == 128);
const _: () = assert!(offset_of!(GpuObject64, normal_matrix) == 256);
const _: () = assert!(offset_of!(GpuObject64, info) == 352);

impl GpuObject64 {
    pub fn new(model_view: &DMat4, projection: &DMat4, normal: &DMat3, info: [u32; 4]) -> Self {
        GpuObject64 {
            model_view: model_view.to_cols_array_2d(),
            clip: (*projection * *model_view).to_cols_array_2d(),
            normal_matrix: [normal.x_axis, normal.y_axis, normal.z_axis].map(|c| d4(c, 0.0)),
            info,
            pad: [0; 4],
        }
    }
}

/// `struct Vertex64` in surface64.glsl: a prepared vertex in f64, model space.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuVertex64 {
    pub position: [f64; 4],
    pub normal: [f64; 4],
    pub shade_point: [f64; 4],
}
const _: () = assert!(size_of::<GpuVertex64>() == 96);

/// `struct Material` in common.glsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuMaterial {
    pub ka: [f32; 4],
    pub kd: [f32; 4],
    /// rgb: k_s; w: shininess alpha.
    pub ks_shininess: [f32; 4],
}
const _: () = assert!(size_of::<GpuMaterial>() == 48);
const _: () = assert!(offset_of!(GpuMaterial, kd) == 16);
const _: () = assert!(offset_of!(GpuMaterial, ks_shininess) == 32);

impl From<&Material> for GpuMaterial {
    fn from(m: &Material) -> Self {
        GpuMaterial {
            ka: v4(m.ka, 0.0),
            kd: v4(m.kd, 0.0),
            ks_shininess: v4(m.ks, m.shininess),
        }
    }
}

/// `struct Object` in common.glsl: one per draw.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuObject {
    /// Model-to-view, column-major.
    pub model_view: [[f32; 4]; 4],
    /// Normal matrix columns (inverse transpose of the model-view 3x3), padded to vec4.
    pub normal_matrix: [[f32; 4]; 3],
    /// x: material index; y: shading model code; z: object id + 1 (0 is background); w: 0.
    pub info: [u32; 4],
}
const _: () = assert!(size_of::<GpuObject>() == 128);
const _: () = assert!(offset_of!(GpuObject, normal_matrix) == 64);
const _: () = assert!(offset_of!(GpuObject, info) == 112);

impl GpuObject {
    pub fn new(model_view: &DMat4, normal: &DMat3, info: [u32; 4]) -> GpuObject {
        let m = model_view.to_cols_array_2d().map(|c| c.map(|x| x as f32));
        let n = [normal.x_axis, normal.y_axis, normal.z_axis].map(|c| v4(c, 0.0));
        GpuObject {
            model_view: m,
            normal_matrix: n,
            info,
        }
    }
}

/// `uniform Frame` in common.glsl (std140).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuFrame {
    /// View-to-clip, column-major.
    pub projection: [[f32; 4]; 4],
    /// rgb: background colour.
    pub background: [f32; 4],
    /// x: total light count; y: width; z: height; w: 0.
    pub counts: [u32; 4],
    /// rgb: sum of the ambient lights' intensities (the culled lighting path folds them).
    pub ambient: [f32; 4],
    /// (ax, bx, ay, by): the view ray through pixel centre (x, y) is
    /// `(ax x + bx, ay y + by, -1)` per unit of view depth (positions = "depth").
    pub unproject: [f32; 4],
}
const _: () = assert!(size_of::<GpuFrame>() == 128);
const _: () = assert!(offset_of!(GpuFrame, unproject) == 112);
const _: () = assert!(offset_of!(GpuFrame, background) == 64);
const _: () = assert!(offset_of!(GpuFrame, counts) == 80);
const _: () = assert!(offset_of!(GpuFrame, ambient) == 96);

/// `struct Tile` in cull_records.glsl (std430): one tile or cluster of the culling pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuTile {
    /// x: first list entry; y: count; z: `TILE_*` flags; w: lights tested.
    pub list: [u32; 4],
    /// xyz: view-space box of the lit points; w: nearest depth of the tile.
    pub box_min: [f32; 4],
    /// xyz: the other corner; w: farthest depth of the tile.
    pub box_max: [f32; 4],
    /// rgb: summed bounds of the dropped lights' att * spot * L_a (L_d, L_s below).
    pub dropped_a: [f32; 4],
    pub dropped_d: [f32; 4],
    pub dropped_s: [f32; 4],
}
const _: () = assert!(size_of::<GpuTile>() == 96);
const _: () = assert!(offset_of!(GpuTile, box_min) == 16);
const _: () = assert!(offset_of!(GpuTile, box_max) == 32);
const _: () = assert!(offset_of!(GpuTile, dropped_a) == 48);
const _: () = assert!(offset_of!(GpuTile, dropped_d) == 64);
const _: () = assert!(offset_of!(GpuTile, dropped_s) == 80);

/// Tile flag: no lit pixel.
pub const TILE_EMPTY: u32 = 1;
/// Tile flag: its list did not fit the list buffer; its pixels use the parent's list.
pub const TILE_OVERFLOW: u32 = 2;
/// Culling modes of cull.comp.
pub const CULL_EXACT: u32 = 0;
pub const CULL_CUTOFF: u32 = 1;
pub const CULL_BUDGET: u32 = 2;

/// Push constants of cull.comp.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct CullPush {
    pub mode: u32,
    /// The cutoff, or this level's budget.
    pub limit: f32,
    pub tile_px: u32,
    pub tiles_x: u32,
    pub out_base: u32,
    /// `u32::MAX` at level 1.
    pub parent_base: u32,
    pub parent_ratio: u32,
    pub parent_tiles_x: u32,
    pub capacity: u32,
    /// Level-2 tiles (not slices): the stride of the lighting's per-group tile lists.
    pub tiles_total: u32,
    /// `light_error_relative` (0: none).
    pub relative: f32,
    /// The light hierarchy's roots: first node and count (`LIGHT_TREE`).
    pub roots_first: u32,
    pub roots_count: u32,
    /// Level 2: the first row and column of tiles of this dispatch (with the tile cut level 2
    /// runs in chunks, one scratch region per tile of a chunk: `plan::culling::SCRATCH_SLOTS`).
    pub row_base: u32,
    pub col_base: u32,
}
const _: () = assert!(size_of::<CullPush>() == 60);

/// One vertex of the raster pass (vertex input, locations 0..2).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuVertex {
    /// Model-space position.
    pub position: [f32; 3],
    /// Model-space normal: the face normal for flat shading, else the averaged vertex normal.
    pub normal: [f32; 3],
    /// Model-space point where vertex lighting is evaluated: the face centroid for flat
    /// shading, the vertex itself otherwise.
    pub shade_point: [f32; 3],
}
const _: () = assert!(size_of::<GpuVertex>() == 36);
const _: () = assert!(offset_of!(GpuVertex, normal) == 12);
const _: () = assert!(offset_of!(GpuVertex, shade_point) == 24);

/// Push constants of lighting.comp.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct LightingPush {
    /// Lights in the bound batch (brute force); the culled path: 1 to sum the lights its
    /// pixels evaluated (lighting_culled.comp, binding 32).
    pub count: u32,
    /// 1 for the first batch (write), 0 for later ones (accumulate).
    pub first: u32,
    /// Culled path: first light of this dispatch's windows, level-2 tiles per row, first
    /// level-2 record, level-2 tiles per level-1 side, level-1 tiles per row.
    pub window_base: u32,
    pub tiles_x: u32,
    pub tiles_base: u32,
    pub parent_ratio: u32,
    pub parent_tiles_x: u32,
    /// Culled path: level-2 tiles (the stride of the per-group tile lists).
    pub tiles_total: u32,
    /// The per-pixel cut (`pixel_cut`): each pixel's budget, the hierarchy's first root node
    /// and roots, and which of the walk's dispatches this is (0: the first).
    pub limit: f32,
    pub roots_first: u32,
    pub roots_count: u32,
    pub walk_pass: u32,
}
const _: () = assert!(size_of::<LightingPush>() == 48);

/// The most light groups (of `LIGHT_WINDOWS` batches) culling hands out work for (cull.comp's
/// MAX_GROUPS): 2^20 lights need 129 with 682-light batches.
pub const MAX_LIGHT_GROUPS: u32 = 2048;

/// Uniform-buffer windows (light batches) one culled lighting dispatch binds (lighting.comp
/// names 12 blocks): lavapipe allows 15 uniform buffers per stage, and the pass uses one
/// more. A dispatch thus covers 12 x 682 = 8,184 lights, so a pixel walks at most that many
/// entries per list and dispatch, 4 lists (`CLUSTER_SLICES`) at most: below llvmpipe's
/// 65,535 loop iterations.
pub const LIGHT_WINDOWS: u32 = 12;

/// The constant `#define`s that tie GLSL codes to these Rust ones.
pub fn glsl_defines() -> Vec<(String, String)> {
    [
        ("LIGHT_AMBIENT", LIGHT_AMBIENT),
        ("LIGHT_POINT", LIGHT_POINT),
        ("LIGHT_SPOT", LIGHT_SPOT),
        ("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL),
        ("SHADING_FLAT", SHADING_FLAT),
        ("SHADING_GOURAUD", SHADING_GOURAUD),
        ("SHADING_PHONG", SHADING_PHONG),
        ("TILE_EMPTY", TILE_EMPTY),
        ("TILE_OVERFLOW", TILE_OVERFLOW),
        ("CULL_EXACT", CULL_EXACT),
        ("CULL_CUTOFF", CULL_CUTOFF),
        ("CULL_BUDGET", CULL_BUDGET),
        ("RUN", RUN as u32),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    // Sizes the shaders declare arrays with, as unsigned literals.
    .chain(
        [
            ("FAR_TERMS", crate::far_field::TERMS as u32),
            ("FAR_VEC4S", (FAR_RECORD_BYTES / 16) as u32),
            ("MAX_GROUPS", MAX_LIGHT_GROUPS),
            ("WALK_END", WALK_END),
            ("PIXEL_WALK_DISPATCHES", PIXEL_WALK_DISPATCHES),
        ]
        .map(|(k, v)| (k.to_string(), format!("{v}u"))),
    )
    .collect()
}

// A far-field record: (p0, far lights), then 3 channels x FAR_TERMS coefficients, in vec4s,
// then (specular midpoints rgb, their rounding).
const _: () =
    assert!(FAR_RECORD_BYTES == 16 * (2 + (3 * crate::far_field::TERMS as u64).div_ceil(4)));

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Attenuation, LightColor};

    #[test]
    fn compact_records_keep_every_field_a_non_spot_light_reads() {
        let color = LightColor {
            ambient: DVec3::new(0.1, 0.2, 0.3),
            diffuse: DVec3::new(1.0, 2.0, 3.0),
            specular: DVec3::new(4.0, 5.0, 6.0),
        };
        let point = GpuLight::from_view(&Light::Point {
            position: DVec3::new(1.0, 2.0, 3.0),
            color,
            attenuation: Attenuation {
                a: 0.5,
                b: 0.25,
                c: 2.0,
                range: None,
            },
        });
        let dir = GpuLight::from_view(&Light::Directional {
            direction: DVec3::new(0.0, -1.0, 0.0),
            color,
        });
        let bytes = LightRecord::Compact.encode(&[point, dir]).unwrap();
        assert_eq!(bytes.len() as u64, 2 * LightRecord::Compact.bytes());
        let c: Vec<GpuLightCompact> = bytemuck::pod_collect_to_vec(&bytes);
        assert_eq!(c[0].position_type, [1.0, 2.0, 3.0, LIGHT_POINT as f32]);
        assert_eq!(c[0].ambient_c, [0.1, 0.2, 0.3, 2.0]);
        assert_eq!(c[0].diffuse_a, [1.0, 2.0, 3.0, 0.5]);
        assert_eq!(c[0].specular_b, [4.0, 5.0, 6.0, 0.25]);
        // A directional light's direction takes the position's place.
        assert_eq!(
            c[1].position_type,
            [0.0, -1.0, 0.0, LIGHT_DIRECTIONAL as f32]
        );
        assert_eq!(
            LightRecord::Full.encode(&[point]).unwrap(),
            bytemuck::bytes_of(&point)
        );
        let spot = GpuLight::from_view(&Light::Spot {
            position: DVec3::ZERO,
            direction: DVec3::Z,
            color,
            attenuation: Attenuation {
                a: 0.0,
                b: 0.0,
                c: 1.0,
                range: None,
            },
            cutoff_deg: 30.0,
            exponent: 2.0,
        });
        assert!(LightRecord::Compact.encode(&[spot]).is_err());
    }
}
