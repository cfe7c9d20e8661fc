//! The specular floor of a certified budget: the fewest lights a tile's list must hold when
//! every light it leaves out is certified by its own bound, with one value for the whole tile
//! (dropped: 0; shaded at the midpoint of an interval: a constant). That is how the culling
//! pass certifies each light it tests, and the far field replaces only the diffuse term, so
//! whatever a light cut or a tighter diffuse bound achieves, such a tile's list holds at least
//! this many lights (docs/many-lights.md, "The specular floor").
//!
//! Per light and channel, the least it can cost to leave out is half the range of its exact
//! specular factor `att (n . h)^alpha` over the tile's lit pixels (each pixel's `k_s` divided
//! out, its own shininess kept; f64, [`crate::lighting::shade`] with `k_a = k_d = 0`)
//! times the tile's largest `k_s`: the culling pass shades a left-out light at one factor for
//! the tile (each pixel times its own `k_s`) and charges the tile's largest `k_s` times half
//! an interval that holds every pixel's factor (the midpoint), or times its top (dropped).
//! The budget may spend all of itself on them (nothing on ambient, diffuse, rounding or the
//! cut), so the count is a floor, not an estimate: the smallest half ranges go first while
//! their sum fits, per channel, and the floor is the largest channel's count of what is left.
//! Directional lights are always kept (culling keeps them); ambient ones are folded.

use glam::DVec3;
use rayon::prelude::*;

use crate::frame::Frame;
use crate::lighting::shade;
use crate::renderer::RenderOutput;
use crate::scene::{Light, Material};

/// One lit pixel of a tile: view-space position, unit normal, material index.
pub type TilePixel = (DVec3, DVec3, usize);

/// The floor of one tile: the lights of `frame` its list must hold under the absolute budget
/// `e` (`e > 0`) at `pixels` (the module's header). 0 where no pixel is lit.
pub fn tile_floor(frame: &Frame, pixels: &[TilePixel], e: f64) -> u64 {
    if pixels.is_empty() {
        return 0;
    }
    let specular: Vec<Material> = frame
        .materials
        .iter()
        .map(|m| Material {
            ka: DVec3::ZERO,
            kd: DVec3::ZERO,
            ..m.clone()
        })
        .collect();
    let material = |k: usize| &specular[k.min(specular.len() - 1)];
    // What leaving each light out costs at least, per channel (infinite: it is always kept):
    // the largest k_s times half the range of the factor over the pixels with k_s > 0 (a
    // pixel without a specular term costs nothing whatever the light).
    let costs: Vec<[f64; 3]> = frame
        .lights
        .par_iter()
        .filter_map(|l| match l {
            Light::Ambient { .. } => None,
            Light::Directional { .. } => Some([f64::INFINITY; 3]),
            Light::Point { .. } | Light::Spot { .. } => {
                let one = std::slice::from_ref(l);
                let (mut lo, mut hi, mut ks) = ([f64::INFINITY; 3], [0.0f64; 3], [0.0f64; 3]);
                for &(p, n, m) in pixels {
                    let m = material(m);
                    let c = shade(one, m, p, n, frame.specular);
                    for ch in 0..3 {
                        if m.ks[ch] > 0.0 {
                            let f = c[ch] / m.ks[ch];
                            lo[ch] = lo[ch].min(f);
                            hi[ch] = hi[ch].max(f);
                            ks[ch] = ks[ch].max(m.ks[ch]);
                        }
                    }
                }
                Some(std::array::from_fn(|ch| {
                    if ks[ch] > 0.0 {
                        0.5 * ks[ch] * (hi[ch] - lo[ch])
                    } else {
                        0.0
                    }
                }))
            }
        })
        .collect();
    (0..3)
        .map(|ch| {
            let mut v: Vec<f64> = costs.iter().map(|c| c[ch]).collect();
            (v.len() - left_out_within(&mut v, e)) as u64
        })
        .max()
        .unwrap_or(0)
}

/// How many of `costs` a budget `e` leaves out, the smallest first while their sum fits
/// (sorts `costs`; culling's rule, which [`crate::tools::many_lights::lights_needed`] also
/// counts with).
pub fn left_out_within(costs: &mut [f64], e: f64) -> usize {
    costs.sort_by(f64::total_cmp);
    let mut sum = 0.0;
    costs
        .iter()
        .take_while(|&&x| {
            sum += x;
            sum <= e
        })
        .count()
}

/// The tiles of `tile` x `tile` pixels that hold a `mask`ed pixel of `out`, at most
/// `max_tiles` of them spread evenly over those (in row order), each with its lit pixels.
/// Empty without the G-buffer (`RenderOptions::read_gbuffer`).
pub fn sampled_tiles(
    out: &RenderOutput,
    mask: &[bool],
    tile: u32,
    max_tiles: usize,
) -> Vec<((u32, u32), Vec<TilePixel>)> {
    let Some(g) = out.gbuffer.as_ref() else {
        return Vec::new();
    };
    let (w, h) = (out.width, out.height);
    let mut tiles: Vec<(u32, u32)> = (0..mask.len())
        .filter(|&i| mask[i])
        .map(|i| ((i as u32 % w) / tile, (i as u32 / w) / tile))
        .collect();
    tiles.sort_unstable_by_key(|&(x, y)| (y, x));
    tiles.dedup();
    let step = tiles.len().div_ceil(max_tiles.max(1)).max(1);
    let v3 = |a: [f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    tiles
        .into_iter()
        .step_by(step)
        .map(|(tx, ty)| {
            let mut pixels = Vec::new();
            for y in ty * tile..((ty + 1) * tile).min(h) {
                for x in tx * tile..((tx + 1) * tile).min(w) {
                    let i = (y * w + x) as usize;
                    if g.lit_per_fragment(i) {
                        let n = v3(g.normal[i]).normalize_or_zero();
                        pixels.push((v3(g.position[i]), n, g.ids[i][2] as usize));
                    }
                }
            }
            ((tx, ty), pixels)
        })
        .collect()
}

/// The floors of the tiles [`specular_floor`] measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorSummary {
    pub mean: f64,
    pub max: u64,
    /// Tiles measured (those with a lit pixel).
    pub tiles: usize,
}

/// [`tile_floor`] over [`sampled_tiles`]; `None` where no tile has a lit pixel.
pub fn specular_floor(
    frame: &Frame,
    out: &RenderOutput,
    mask: &[bool],
    tile: u32,
    e: f64,
    max_tiles: usize,
) -> Option<FloorSummary> {
    let floors: Vec<u64> = sampled_tiles(out, mask, tile, max_tiles)
        .iter()
        .filter(|(_, px)| !px.is_empty())
        .map(|(_, px)| tile_floor(frame, px, e))
        .collect();
    let max = *floors.iter().max()?;
    let mean = floors.iter().sum::<u64>() as f64 / floors.len() as f64;
    Some(FloorSummary {
        mean,
        max,
        tiles: floors.len(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::scene::parse_scene;

    fn frame(ks: f64, lights: &str) -> Frame {
        let text = format!(
            r#"
[render]
width = 16
height = 16
[camera]
position = [0, 3, 4]
target = [0, 0, 0]
[[material]]
name = "m"
ks = {ks}
shininess = 16
[[object]]
primitive = "plane"
material = "m"
scale = 4
{lights}
"#
        );
        Frame::new(&parse_scene(&text, "floor test", std::path::Path::new(".")).unwrap())
    }

    /// Pixels of a small floor patch (view space: the frame's camera looks at the origin).
    fn patch(f: &Frame) -> Vec<TilePixel> {
        let view = f.view;
        let n = view.transform_vector3(DVec3::Y).normalize();
        (0..4)
            .flat_map(|i| (0..4).map(move |j| (i, j)))
            .map(|(i, j)| {
                let w = DVec3::new(0.1 * i as f64, 0.0, 0.1 * j as f64);
                (view.transform_point3(w), n, 0)
            })
            .collect()
    }

    const CLOUD: &str = r#"
[[light_cloud]]
count = 300
seed = 3
type = "point"
bounds_min = [-4, 0.1, -4]
bounds_max = [4, 1.0, 4]
diffuse = [0.02, 0.08]
specular = [0.02, 0.05]
attenuation = [1, 0, 1]
"#;

    /// No specular term, nothing to keep; a budget of nothing keeps every light that varies
    /// over the patch; a larger budget never keeps more, and a huge one keeps none.
    #[test]
    fn the_floor_follows_the_budget() {
        let f0 = frame(0.0, CLOUD);
        assert_eq!(tile_floor(&f0, &patch(&f0), 1e-6), 0);
        let f = frame(0.3, CLOUD);
        let px = patch(&f);
        let all = tile_floor(&f, &px, 1e-300);
        let tight = tile_floor(&f, &px, 1e-4);
        let loose = tile_floor(&f, &px, 1.0 / 256.0);
        assert_eq!(all, 300);
        assert!(tight > loose && loose > 0, "{all} {tight} {loose}");
        assert_eq!(tile_floor(&f, &px, 1e9), 0);
        assert_eq!(tile_floor(&f, &[], 1e-6), 0);
    }

    /// Where pixels of one factor differ only in k_s, one factor shades them all exactly: the
    /// floor charges the factor's range, not the contributions' (the same patch with two
    /// materials keeps no more than with the brighter one alone).
    #[test]
    fn mixed_materials_charge_the_factor_not_the_contribution() {
        let mut f = frame(0.3, CLOUD);
        let mut dim = f.materials[0].clone();
        dim.ks *= 0.5;
        f.materials.push(dim);
        let one: Vec<TilePixel> = patch(&f);
        let mut mixed = one.clone();
        for px in mixed.iter_mut().step_by(2) {
            px.2 = 1;
        }
        let e = 1.0 / 256.0;
        // two pixels at one point, the two materials: nothing to charge
        let (p, n, _) = one[5];
        assert_eq!(tile_floor(&f, &[(p, n, 0), (p, n, 1)], e), 0);
        assert!(tile_floor(&f, &mixed, e) <= tile_floor(&f, &one, e));
    }

    /// A directional light is always kept; an ambient one never counts.
    #[test]
    fn directional_lights_are_kept_and_ambient_ones_folded() {
        let lights = r#"
[[light]]
type = "directional"
direction = [0, -1, 0]
[[light]]
type = "ambient"
intensity = [0.1, 0.1, 0.1]
"#;
        let f = frame(0.3, lights);
        assert_eq!(tile_floor(&f, &patch(&f), 1e9), 1);
    }
}
