//! Host twins of the G-buffer and output encodings in glsl/gbuffer.glsl: what the read-back
//! texels mean for each `positions`, `normals` and `hdr` knob, so that `check`, `render
//! --gbuffer` and the tests see the values the lighting pass decoded.

use ash::vk;

use crate::error::{Error, Result};

/// IEEE binary16 to f32 (exact: every f16 is an f32).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = ((h >> 15) as u32) << 31;
    let exp = ((h >> 10) & 0x1f) as u32;
    let mant = (h & 0x3ff) as u32;
    let bits = match (exp, mant) {
        (0, 0) => sign,
        (0, m) => {
            // subnormal: m 2^-24
            let v = m as f32 * 2f32.powi(-24);
            return if sign != 0 { -v } else { v };
        }
        (0x1f, 0) => sign | 0x7f80_0000,
        (0x1f, m) => sign | 0x7fc0_0000 | (m << 13),
        (e, m) => sign | ((e + 127 - 15) << 23) | (m << 13),
    };
    f32::from_bits(bits)
}

/// The largest finite f16, where the lighting pass saturates an `hdr = "f16"` output.
pub const F16_MAX: f32 = 65504.0;

/// Output texels as RGBA f32. An f16 output saturated at [`F16_MAX`] (or Inf) reads as
/// `f32::MAX`, the saturation value every other path uses, so `saturated_pixels` means the same.
/// The ids texels (RG32UI: object id + 1, primitive id) as `[object id + 1, primitive id,
/// material, SHADING_*]`, the last two from `frame`'s object, as gbuffer.glsl's `load_ids`
/// reads them from the object's record; all 0 where nothing was drawn.
pub fn decode_ids(bytes: &[u8], frame: &crate::frame::Frame) -> Result<Vec<[u32; 4]>> {
    let texels: Vec<[u32; 2]> = bytemuck::pod_collect_to_vec(bytes);
    texels
        .into_iter()
        .map(|[id, prim]| {
            if id == 0 {
                return Ok([0; 4]);
            }
            let o = frame.objects.get(id as usize - 1).ok_or_else(|| {
                crate::Error::Invalid(format!("G-buffer names object {id}, which does not exist"))
            })?;
            let shading = crate::gpu::layout::shading_code(o.shading);
            Ok([id, prim, o.material as u32, shading])
        })
        .collect()
}

pub fn decode_hdr(bytes: &[u8], format: vk::Format) -> Result<Vec<[f32; 4]>> {
    match format {
        vk::Format::R32G32B32A32_SFLOAT => Ok(bytemuck::pod_collect_to_vec(bytes)),
        vk::Format::R16G16B16A16_SFLOAT => {
            let h: Vec<[u16; 4]> = bytemuck::pod_collect_to_vec(bytes);
            Ok(h.iter()
                .map(|t| {
                    t.map(|c| {
                        let x = f16_to_f32(c);
                        if x.abs() >= F16_MAX {
                            f32::MAX
                        } else {
                            x
                        }
                    })
                })
                .collect())
        }
        other => Err(Error::Invalid(format!("output format {other:?}"))),
    }
}

/// Positions as RGBA f32 (w = 1), from either layout. `rays` is `GpuFrame::unproject`.
pub fn decode_positions(
    bytes: &[u8],
    format: vk::Format,
    width: u32,
    rays: [f32; 4],
) -> Result<Vec<[f32; 4]>> {
    match format {
        vk::Format::R32G32B32A32_SFLOAT => Ok(bytemuck::pod_collect_to_vec(bytes)),
        vk::Format::R32_SFLOAT => {
            let d: Vec<f32> = bytemuck::pod_collect_to_vec(bytes);
            Ok(d.iter()
                .enumerate()
                .map(|(i, &d)| {
                    let x = (i as u32 % width) as f32 + 0.5;
                    let y = (i as u32 / width) as f32 + 0.5;
                    [
                        d * (rays[0] * x + rays[1]),
                        d * (rays[2] * y + rays[3]),
                        -d,
                        1.0,
                    ]
                })
                .collect())
        }
        other => Err(Error::Invalid(format!("position format {other:?}"))),
    }
}

/// Normals as RGBA f32 (w = 0), from either layout.
pub fn decode_normals(bytes: &[u8], format: vk::Format) -> Result<Vec<[f32; 4]>> {
    let n3 = |n: [f32; 3]| [n[0], n[1], n[2], 0.0];
    match format {
        vk::Format::R32G32B32A32_SFLOAT => Ok(bytemuck::pod_collect_to_vec(bytes)),
        vk::Format::R32_UINT => {
            let c: Vec<u32> = bytemuck::pod_collect_to_vec(bytes);
            Ok(c.iter().map(|&c| n3(unpack_oct16(c))).collect())
        }
        vk::Format::R16_UINT => {
            let c: Vec<u16> = bytemuck::pod_collect_to_vec(bytes);
            Ok(c.iter().map(|&c| n3(unpack_oct8(c))).collect())
        }
        other => Err(Error::Invalid(format!("normal format {other:?}"))),
    }
}

/// Whether `n` has a direction (NaN and zero do not).
#[cfg(feature = "lab")]
fn has_direction(n: [f32; 3]) -> bool {
    (n[0].abs() + n[1].abs() + n[2].abs()).partial_cmp(&0.0) == Some(std::cmp::Ordering::Greater)
}

fn sign_not_zero(x: f32) -> f32 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// gbuffer.glsl's `oct_encode`: a unit vector onto [-1, 1]^2.
#[cfg(feature = "lab")]
pub fn oct_encode(n: [f32; 3]) -> [f32; 2] {
    let s = n[0].abs() + n[1].abs() + n[2].abs();
    let (px, py) = (n[0] / s, n[1] / s);
    if n[2] >= 0.0 {
        [px, py]
    } else {
        [
            (1.0 - py.abs()) * sign_not_zero(px),
            (1.0 - px.abs()) * sign_not_zero(py),
        ]
    }
}

/// gbuffer.glsl's `oct_decode`.
pub fn oct_decode(e: [f32; 2]) -> [f32; 3] {
    let mut v = [e[0], e[1], 1.0 - e[0].abs() - e[1].abs()];
    if v[2] < 0.0 {
        let (x, y) = (v[0], v[1]);
        v[0] = (1.0 - y.abs()) * sign_not_zero(x);
        v[1] = (1.0 - x.abs()) * sign_not_zero(y);
    }
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / len)
}

/// GLSL packSnorm: round(clamp(x, -1, 1) * m).
#[cfg(feature = "lab")]
fn snorm(x: f32, m: f32) -> i32 {
    (x.clamp(-1.0, 1.0) * m).round() as i32
}

const OCT16_ZERO: u32 = 0x8000_8000;
const OCT8_ZERO: u16 = 0x8080;

/// gbuffer.glsl's `pack_normal` with NORMALS_OCT 16.
#[cfg(feature = "lab")]
pub fn pack_oct16(n: [f32; 3]) -> u32 {
    if !has_direction(n) {
        return OCT16_ZERO;
    }
    let e = oct_encode(n);
    (snorm(e[0], 32767.0) as u32 & 0xffff) | ((snorm(e[1], 32767.0) as u32 & 0xffff) << 16)
}

/// gbuffer.glsl's `unpack_normal` with NORMALS_OCT 16.
pub fn unpack_oct16(c: u32) -> [f32; 3] {
    if c == OCT16_ZERO {
        return [0.0; 3];
    }
    let f = |v: u32| ((v as u16 as i16) as f32 / 32767.0).max(-1.0);
    oct_decode([f(c & 0xffff), f(c >> 16)])
}

/// gbuffer.glsl's `pack_normal` with NORMALS_OCT 8.
#[cfg(feature = "lab")]
pub fn pack_oct8(n: [f32; 3]) -> u16 {
    if !has_direction(n) {
        return OCT8_ZERO;
    }
    let e = oct_encode(n);
    (snorm(e[0], 127.0) as u16 & 0xff) | ((snorm(e[1], 127.0) as u16 & 0xff) << 8)
}

/// gbuffer.glsl's `unpack_normal` with NORMALS_OCT 8.
pub fn unpack_oct8(c: u16) -> [f32; 3] {
    if c == OCT8_ZERO {
        return [0.0; 3];
    }
    let f = |v: u16| ((v as u8 as i8) as f32 / 127.0).max(-1.0);
    oct_decode([f(c & 0xff), f(c >> 8)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_take_material_and_shading_from_their_object() {
        let frame = crate::frame::Frame::new(&crate::scene::builtin_scene());
        let k = frame.objects.len() - 1;
        let texels: Vec<[u32; 2]> = vec![[0, 0], [k as u32 + 1, 7]];
        let ids = decode_ids(bytemuck::cast_slice(&texels), &frame).unwrap();
        assert_eq!(ids[0], [0; 4]);
        let o = &frame.objects[k];
        let shading = crate::gpu::layout::shading_code(o.shading);
        assert_eq!(ids[1], [k as u32 + 1, 7, o.material as u32, shading]);
        // An id past the objects is an error, not a guess.
        let bad: Vec<[u32; 2]> = vec![[frame.objects.len() as u32 + 1, 0]];
        assert!(decode_ids(bytemuck::cast_slice(&bad), &frame).is_err());
    }

    /// Angle in degrees between two directions (atan2 of |a x b| and a . b: acos of a dot
    /// product near 1 would turn the f32 rounding of the lengths into ~0.03 degrees).
    fn angle(a: [f32; 3], b: [f32; 3]) -> f64 {
        let (a, b) = (
            glam::Vec3::from(a).as_dvec3(),
            glam::Vec3::from(b).as_dvec3(),
        );
        a.cross(b).length().atan2(a.dot(b)).to_degrees()
    }

    /// Seeded directions over the whole sphere (uniform).
    fn directions(n: usize) -> Vec<[f32; 3]> {
        let mut rng = crate::rng::SeededRng::new(7);
        (0..n)
            .map(|_| {
                let z = 2.0 * rng.unit() - 1.0;
                let phi = std::f64::consts::TAU * rng.unit();
                let r = (1.0 - z * z).sqrt();
                [(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32]
            })
            .collect()
    }

    /// The documented errors (docs/knobs.md; settings.rs), measured here over 200k uniform
    /// directions: oct16 mean 0.0013, worst 0.0037 degrees; oct8 mean 0.34, worst 0.94.
    #[test]
    fn octahedral_normals_stay_within_their_documented_error() {
        let dirs = directions(200_000);
        let stats = |f: &dyn Fn([f32; 3]) -> [f32; 3]| {
            let a: Vec<f64> = dirs.iter().map(|&d| angle(d, f(d))).collect();
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            (mean, a.iter().copied().fold(0.0, f64::max))
        };
        let (m16, w16) = stats(&|d| unpack_oct16(pack_oct16(d)));
        let (m8, w8) = stats(&|d| unpack_oct8(pack_oct8(d)));
        assert!(w16 < 0.01, "oct16 worst {w16} (mean {m16})");
        assert!(
            (0.2..0.5).contains(&m8) && w8 < 1.5,
            "oct8 mean {m8}, worst {w8}"
        );
        assert_eq!(unpack_oct16(pack_oct16([0.0; 3])), [0.0; 3]);
        assert_eq!(unpack_oct8(pack_oct8([0.0; 3])), [0.0; 3]);
        // The poles and the folded edge decode to themselves.
        for d in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ] {
            assert!(angle(d, unpack_oct8(pack_oct8(d))) < 1e-3, "{d:?}");
        }
    }

    #[test]
    fn f16_conversion() {
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x7bff), 65504.0);
        assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24));
        assert_eq!(f16_to_f32(0x8001), -(2f32.powi(-24)));
        assert!(f16_to_f32(0x7c00).is_infinite());
        assert!(f16_to_f32(0x7e00).is_nan());
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
    }
}
