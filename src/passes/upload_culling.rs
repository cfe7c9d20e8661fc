//! The streams only culling reads (the many-lights part, docs/many-lights.md): the lights
//! bounded `RUN` at a time ([`GpuRun::of`]) and the light hierarchy (`gpu::tree`), staged
//! beside the core's streams (upload.rs) and copied by the same pass; and the order of the
//! light buffer, which is culling's choice ([`spatial_permutation`]).

use ash::vk;

use super::staged::Staged;
use crate::error::Result;
use crate::gpu::layout::{GpuLight, GpuRun, LIGHT_POINT, LIGHT_SPOT};
use crate::vk::Context;

/// Culling's streams, and what the last tree build left.
pub struct CullStreams {
    /// The lights bounded `RUN` at a time, for culling ([`GpuRun::of`]).
    pub light_runs: Staged,
    /// The light hierarchy (`gpu::tree`), for frames whose culling walks it (else empty).
    pub light_tree: Staged,
    /// Its roots (first node, count), and the host milliseconds its build took.
    pub tree_roots: (u32, u32),
    pub tree_ms: f64,
    /// `light_tree` holds the tree of the lights last staged.
    tree_current: bool,
}

impl Default for CullStreams {
    fn default() -> Self {
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        CullStreams {
            light_runs: Staged::new("light runs", storage),
            light_tree: Staged::new("light tree", storage),
            tree_roots: (0, 0),
            tree_ms: 0.0,
            tree_current: false,
        }
    }
}

impl CullStreams {
    pub(super) fn all(&self) -> [&Staged; 2] {
        [&self.light_runs, &self.light_tree]
    }

    pub(super) fn all_mut(&mut self) -> [&mut Staged; 2] {
        [&mut self.light_runs, &mut self.light_tree]
    }

    /// Bytes of the light hierarchy last staged.
    pub fn light_tree_bytes(&self) -> u64 {
        self.light_tree.last.len() as u64
    }

    /// Stage the runs of `lights` (the light buffer's records, in its order) and, with
    /// `tree`, their hierarchy; `lights_unchanged`: the light records were the same as last
    /// frame's; `world_axes`: the scene's axes in view space (the tree's second boxes).
    pub(super) fn update(
        &mut self,
        ctx: &Context,
        lights: &[GpuLight],
        lights_unchanged: bool,
        tree: bool,
        world_axes: glam::DMat3,
    ) -> Result<()> {
        self.light_runs
            .update(ctx, bytemuck::cast_slice(&GpuRun::of(lights)))?;
        // Built where the lights changed since the tree last built (they move in view space
        // with the camera): the light records and runs hold everything the tree reads
        // (positions, types, intensities, attenuation, ranges: a shared range folded out of
        // compact records is in the runs), so where neither changed the tree is kept.
        let unchanged = lights_unchanged && self.light_runs.pending == 0;
        if !tree {
            self.tree_ms = 0.0;
            self.tree_roots = (0, 0);
            self.tree_current = false;
            self.light_tree.update(ctx, &[])?;
        } else if !(unchanged && self.tree_current) {
            let start = std::time::Instant::now();
            let t = crate::gpu::tree::build(lights, world_axes);
            self.tree_ms = start.elapsed().as_secs_f64() * 1e3;
            self.tree_roots = t.roots;
            self.tree_current = true;
            self.light_tree
                .update(ctx, bytemuck::cast_slice(&t.nodes))?;
        } else {
            self.light_tree.pending = 0;
        }
        Ok(())
    }
}

/// The lights in Morton (Z-curve) order of their view-space positions, lights without a
/// position (directional, ambient) last. The light buffer's order is free (every pass sums over
/// it), and this one makes a tile's light list a few runs of nearby indices instead of indices
/// scattered over the whole buffer: the culled lighting then skips, per tile, every dispatch of
/// uniform-buffer windows holding none of its lights, and both passes read lights that share
/// cache lines. One scale for all axes, so that a flat cloud of lights is ordered in its plane.
#[cfg(test)]
fn spatial_order(lights: Vec<GpuLight>) -> Vec<GpuLight> {
    spatial_permutation(&lights)
        .into_iter()
        .map(|i| lights[i])
        .collect()
}

/// The order [`spatial_order`] puts `lights` in, as indices into `lights` (the f64 light
/// records of `precision = "f64"` follow the same order as the f32 ones).
pub fn spatial_permutation(lights: &[GpuLight]) -> Vec<usize> {
    const BITS: u32 = 21; // 3 x 21 bits in a u64
    let positioned = |l: &GpuLight| {
        let t = l.position_type[3] as u32;
        let p = l.position_type;
        (t == LIGHT_POINT || t == LIGHT_SPOT) && p[..3].iter().all(|x| x.is_finite())
    };
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for l in lights.iter().filter(|l| positioned(l)) {
        for a in 0..3 {
            lo[a] = lo[a].min(l.position_type[a] as f64);
            hi[a] = hi[a].max(l.position_type[a] as f64);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    if lights.len() < 2 || !(extent > 0.0 && extent.is_finite()) {
        return (0..lights.len()).collect();
    }
    let cells = ((1u64 << BITS) - 1) as f64;
    // Spread the low 21 bits of x to every third bit.
    let spread = |x: u64| {
        let mut x = x & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        (x | x << 2) & 0x1249249249249249
    };
    let key = |l: &GpuLight| {
        if !positioned(l) {
            return u64::MAX;
        }
        (0..3).fold(0u64, |k, a| {
            let q = ((l.position_type[a] as f64 - lo[a]) / extent * cells).clamp(0.0, cells);
            k | spread(q as u64) << a
        })
    };
    let mut keyed: Vec<(u64, usize)> = lights
        .iter()
        .enumerate()
        .map(|(i, l)| (key(l), i))
        .collect();
    keyed.sort_by_key(|&(k, i)| (k, i));
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::gpu::layout::{LIGHT_DIRECTIONAL, RUN};

    fn light(kind: u32, p: [f32; 3], d: f32) -> GpuLight {
        GpuLight {
            position_type: [p[0], p[1], p[2], kind as f32],
            direction_cos: [0.0, -1.0, 0.0, 0.5],
            ambient_exponent: [0.0, 0.0, 0.0, 1.0],
            diffuse_a: [d, d * 0.5, d * 0.25, 1.0 + d],
            specular_b: [0.1, 0.2, 0.3, 0.5 * d],
            c_pad: [1.0 + d, 0.0, 0.0, 0.0],
        }
    }

    /// A seeded cloud over a plane, a directional light among them.
    fn cloud(n: usize) -> Vec<GpuLight> {
        let mut x = 12345u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut v: Vec<GpuLight> = (0..n)
            .map(|_| light(LIGHT_POINT, [next() * 50.0, next(), next() * 50.0], next()))
            .collect();
        v.insert(n / 2, light(LIGHT_DIRECTIONAL, [0.0; 3], 0.5));
        v
    }

    #[test]
    fn spatial_order_is_a_permutation_that_keeps_neighbours_together() {
        let before = cloud(4000);
        let after = spatial_order(before.clone());
        let key = |l: &GpuLight| bytemuck::bytes_of(l).to_vec();
        let mut a: Vec<_> = before.iter().map(key).collect();
        let mut b: Vec<_> = after.iter().map(key).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // lights without a position go last
        assert_eq!(
            after.last().unwrap().position_type[3] as u32,
            LIGHT_DIRECTIONAL
        );
        // consecutive lights lie far closer together than in the input order
        let step = |v: &[GpuLight]| {
            v.windows(2)
                .filter(|w| w.iter().all(|l| l.position_type[3] as u32 == LIGHT_POINT))
                .map(|w| {
                    let (p, q) = (w[0].position_type, w[1].position_type);
                    ((p[0] - q[0]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
                })
                .sum::<f32>()
        };
        assert!(
            step(&after) * 10.0 < step(&before),
            "{} {}",
            step(&after),
            step(&before)
        );
    }

    #[test]
    fn a_run_of_spots_has_a_cone_holding_every_axis() {
        let lights: Vec<GpuLight> = (0..40)
            .map(|k| {
                let mut l = light(LIGHT_SPOT, [k as f32, 0.0, 0.0], 0.5);
                let a = 0.01 * k as f32;
                l.direction_cos = [a.sin(), -a.cos(), 0.0, 0.9 + 0.001 * k as f32];
                l
            })
            .collect();
        let runs = GpuRun::of(&lights);
        for (r, members) in runs.iter().zip(lights.chunks(RUN)) {
            let axis = glam::Vec3::from_slice(&r.spot_axis_spread[..3]);
            assert!((axis.length() - 1.0).abs() < 1e-5);
            for l in members {
                let d = glam::Vec3::from_slice(&l.direction_cos[..3]);
                let angle = d.dot(axis).clamp(-1.0, 1.0).acos();
                assert!(
                    angle <= r.spot_axis_spread[3],
                    "{angle} {:?}",
                    r.spot_axis_spread
                );
                assert!(r.sum_d_cos[3] <= l.direction_cos[3]);
            }
        }
        // a point light among them: no cone
        let mut mixed = lights.clone();
        mixed[3].position_type[3] = LIGHT_POINT as f32;
        assert_eq!(GpuRun::of(&mixed)[0].sum_d_cos[3], -1.0);
    }

    #[test]
    fn runs_bound_every_member() {
        let lights = spatial_order(cloud(1000));
        let runs = GpuRun::of(&lights);
        assert_eq!(runs.len(), lights.len().div_ceil(RUN));
        for (r, members) in runs.iter().zip(lights.chunks(RUN)) {
            let positioned = members
                .iter()
                .all(|l| l.position_type[3] as u32 == LIGHT_POINT);
            assert_eq!(r.box_min[3] != 0.0, !positioned);
            // no spots among these: no axis cone
            assert_eq!(
                r.spot_axis_spread[3] as f64,
                std::f64::consts::PI as f32 as f64
            );
            assert_eq!(r.sum_d_cos[3], -1.0);
            let mut sums = [[0.0f64; 3]; 3];
            for l in members {
                let parts = [l.ambient_exponent, l.diffuse_a, l.specular_b];
                for a in 0..3 {
                    assert!(r.box_min[a] <= l.position_type[a]);
                    assert!(r.box_max_la[a] >= l.position_type[a]);
                    for k in 0..3 {
                        sums[k][a] += parts[k][a] as f64;
                    }
                }
                assert!(
                    r.box_max_la[3] >= l.ambient_exponent[..3].iter().cloned().fold(0.0, f32::max)
                );
                assert!(r.att_ld[3] >= l.diffuse_a[..3].iter().cloned().fold(0.0, f32::max));
                assert!(r.sum_a_ls[3] >= l.specular_b[..3].iter().cloned().fold(0.0, f32::max));
                assert!(r.att_ld[0] <= l.diffuse_a[3]);
                assert!(r.att_ld[1] <= l.specular_b[3]);
                assert!(r.att_ld[2] <= l.c_pad[0]);
            }
            for (a, ((&sa, &sd), &ss)) in r
                .sum_a_ls
                .iter()
                .zip(&r.sum_d_cos)
                .zip(&r.sum_s)
                .take(3)
                .enumerate()
            {
                assert!(sa as f64 >= sums[0][a]);
                assert!(sd as f64 >= sums[1][a]);
                assert!(ss as f64 >= sums[2][a]);
            }
        }
    }
}
