//! A uniform grid over the lights with a range window, so that the f64 reference shades a
//! point with only the lights that can reach it: the reference that scales with range-limited
//! light counts (a million lights in a 320x180 `check`). Exact, not approximate: a light whose
//! distance `d` from the point is at least its range `R` contributes exactly 0 (the window is
//! 0 for `d / R >= 1`, and every other term is multiplied by it), and the lights are visited
//! in their scene order, so the sum is the very same f64 sum as over every light (adding an
//! exact 0 changes nothing). Lights without a range (and ambient and directional ones) are
//! always visited: for them there is no such shortcut (docs/many-lights.md, "Reference").

use std::collections::HashMap;

use glam::DVec3;

use crate::knob_error::{shade_of, Needs};
use crate::lighting::{shade_interval_of, Shaded};
use crate::math::dir_and_length;
use crate::scene::{Light, Material, SpecularModel};

/// Cells of side `cell` holding the indices of the ranged lights whose position is in them.
pub struct LightGrid<'a> {
    lights: &'a [Light],
    /// Lights visited at every point: no range, or no position.
    always: Vec<u32>,
    cells: HashMap<[i64; 3], Vec<u32>>,
    /// The largest range (the cell side), 0 without ranged lights.
    cell: f64,
    /// Whether it holds every light (none skipped).
    every: bool,
}

/// The position and range of a light with a range window.
fn ranged(l: &Light) -> Option<(DVec3, f64)> {
    match (l.position(), l.attenuation().and_then(|a| a.range)) {
        (Some(p), Some(r)) if p.is_finite() && r.is_finite() && r > 0.0 => Some((p, r)),
        _ => None,
    }
}

impl<'a> LightGrid<'a> {
    pub fn new(lights: &'a [Light]) -> LightGrid<'a> {
        LightGrid::except(lights, |_| false)
    }

    /// The grid over the lights `skip` does not take (the hierarchical reference sums those
    /// itself: `light_tree.rs`).
    pub fn except(lights: &'a [Light], skip: impl Fn(&Light) -> bool) -> LightGrid<'a> {
        let cell = lights
            .iter()
            .filter_map(ranged)
            .map(|(_, r)| r)
            .fold(0.0, f64::max);
        let mut grid = LightGrid {
            lights,
            always: Vec::new(),
            cells: HashMap::new(),
            cell,
            every: true,
        };
        for (i, l) in lights.iter().enumerate() {
            if skip(l) {
                grid.every = false;
                continue;
            }
            match ranged(l).and_then(|(p, _)| grid.key(p)) {
                Some(k) => grid.cells.entry(k).or_default().push(i as u32),
                None => grid.always.push(i as u32),
            }
        }
        grid
    }

    /// The cell of `p` (`None` where the coordinates would not fit an i64).
    fn key(&self, p: DVec3) -> Option<[i64; 3]> {
        let q = (p / self.cell).floor();
        let fits = |x: f64| x.abs() < 4e18;
        (fits(q.x) && fits(q.y) && fits(q.z)).then_some([q.x as i64, q.y as i64, q.z as i64])
    }

    /// Whether the grid skips anything (some light has a range).
    pub fn culls(&self) -> bool {
        self.cell > 0.0
    }

    /// The indices of the lights that may reach `p`, in scene order.
    fn near(&self, p: DVec3, out: &mut Vec<u32>) {
        out.clear();
        out.extend_from_slice(&self.always);
        if self.cell > 0.0 {
            let (Some(lo), Some(hi)) = (
                self.key(p - DVec3::splat(self.cell)),
                self.key(p + DVec3::splat(self.cell)),
            ) else {
                // a point beyond the grid's coordinates: every ranged light
                out.extend(self.cells.values().flatten());
                out.sort_unstable();
                return;
            };
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        if let Some(v) = self.cells.get(&[x, y, z]) {
                            for &i in v {
                                let Some((q, r)) = ranged(&self.lights[i as usize]) else {
                                    continue;
                                };
                                // the same distance as the shading's: beyond R it is exactly 0
                                let (_, d) = dir_and_length(q - p);
                                if d / r < 1.0 {
                                    out.push(i);
                                }
                            }
                        }
                    }
                }
            }
            out.sort_unstable();
        }
    }

    /// [`crate::lighting::shade_interval`] over every light, visiting only those that can reach `p`.
    pub fn shade_interval(
        &self,
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
    ) -> Shaded {
        self.shade_with(m, p, n, model, eps, &Needs::NONE)
    }

    /// [`Self::shade_interval`] with the knob errors `needs` asks for.
    pub fn shade_with(
        &self,
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
        needs: &Needs,
    ) -> Shaded {
        let sum = |lights: &mut dyn Iterator<Item = &Light>| {
            if needs.any() {
                shade_of(lights, m, p, n, model, eps, needs)
            } else {
                shade_interval_of(lights, m, p, n, model, eps)
            }
        };
        if !self.culls() {
            if self.every {
                return sum(&mut self.lights.iter());
            }
            let mut kept = self.always.iter().map(|&i| &self.lights[i as usize]);
            return sum(&mut kept);
        }
        let mut idx = Vec::new();
        self.near(p, &mut idx);
        let mut near = idx.iter().map(|&i| &self.lights[i as usize]);
        sum(&mut near)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::lighting::shade_interval;
    use crate::rng::SeededRng;
    use crate::scene::{Attenuation, LightColor};

    #[test]
    fn the_grid_gives_the_very_same_sum_as_every_light() {
        let mut rng = SeededRng::new(3);
        let mut lights: Vec<Light> = (0..3000)
            .map(|k| Light::Point {
                position: rng.in_box(DVec3::splat(-5.0), DVec3::splat(5.0)),
                color: LightColor {
                    ambient: DVec3::splat(0.01),
                    diffuse: DVec3::new(0.3, 0.2, 0.1),
                    specular: DVec3::splat(0.2),
                },
                attenuation: Attenuation {
                    a: 1.0,
                    b: 0.0,
                    c: 1.0,
                    // mixed ranges, and some lights without one
                    range: (k % 7 != 0).then_some(0.5 + (k % 5) as f64 * 0.4),
                },
            })
            .collect();
        lights.push(Light::Ambient {
            intensity: DVec3::splat(0.1),
        });
        let grid = LightGrid::new(&lights);
        assert!(grid.culls());
        let m = Material {
            name: "m".into(),
            ka: DVec3::splat(0.1),
            kd: DVec3::splat(0.6),
            ks: DVec3::splat(0.3),
            shininess: 16.0,
        };
        for _ in 0..200 {
            let p = rng.in_box(DVec3::splat(-6.0), DVec3::splat(6.0));
            let n = rng.in_box(DVec3::splat(-1.0), DVec3::ONE).normalize();
            for model in [SpecularModel::Phong, SpecularModel::Blinn] {
                let all = shade_interval(&lights, &m, p, n, model, 1e-9);
                let near = grid.shade_interval(&m, p, n, model, 1e-9);
                assert_eq!(all, near, "at {p}");
            }
        }
        // and it visits far fewer lights than there are
        let mut idx = Vec::new();
        grid.near(DVec3::ZERO, &mut idx);
        assert!(idx.len() < lights.len() / 2, "{}", idx.len());
    }
}
