//! Is a pixel that `check` finds out of tolerance ill-conditioned, or wrong?
//!
//! The GPU computes in f32: every input it reads (the surface point and normal, each light's
//! position, direction, colours and attenuation, the material) is already rounded to f32, and
//! its arithmetic rounds again. A pixel is **ill-conditioned** when that much perturbation of
//! the inputs moves the f64 result by more than the tolerance: a light 1e-7 above a surface
//! 1000 units away (f32 cannot tell above from below), a highlight of shininess 1e6 on a normal
//! that f32 resolves to 6e-8. The GPU value is then as good as any f32 renderer can give, and
//! `check` counts the pixel as ill-conditioned instead of failing.
//!
//! The test: evaluate the f64 model at `SAMPLES` perturbed copies of the inputs (each vector
//! component moved by up to `ulps` f32 ulps of the vector's largest component, each scalar by
//! up to `ulps` relative ulps), take the union of the results' intervals, and ask whether the
//! GPU value is within the pixel's tolerance of it. The samples: two where every
//! surface-to-light vector is shortened, or lengthened, by the rounding of both its ends (the
//! falloff `1/d^2` peaks inside the box, where random samples rarely land), then alternately
//! random corners of the box (where a monotone term is extreme) and random points inside it.
//! Sampling can miss a peak, never invent one: a miss makes an ill-conditioned pixel count as
//! wrong, the safe direction. Only the unperturbed reference enters the
//! error statistics; perturbation decides the classification alone.
//!
//! It costs `SAMPLES` times a pixel's shading, so only out-of-tolerance pixels are tested, and
//! at most `budget` light evaluations per check (a broken shader can fail every pixel): pixels
//! past the budget count as wrong and as `pixels_unclassified`.

use glam::DVec3;

use crate::frame::Frame;
use crate::knob_error::f32_rounding_error;
use crate::lighting::{light_interval, shade_interval, Shaded};
use crate::reference::{saturated, vertex_inputs, Surface};
use crate::rng::SeededRng;
use crate::scene::{Attenuation, Light, LightColor, Material, SpecularModel};

/// Perturbed evaluations per classified pixel.
pub const SAMPLES: u32 = 24;

/// f32's unit roundoff, the size of one relative ulp step used here.
const U: f64 = f32::EPSILON as f64;

/// Decides ill-conditioned versus wrong for the out-of-tolerance pixels of one check.
pub struct Classifier {
    /// How far each input moves, in f32 ulps.
    pub ulps: f64,
    /// Light evaluations left.
    budget: u64,
}

/// How one perturbed sample is drawn.
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    /// Every light-to-surface vector shortened by its whole rounding box (distance falloff
    /// peaks inside the box, where random samples rarely land).
    Shrink,
    /// ... and lengthened by it.
    Grow,
    /// Each input at a random corner of its box.
    Corner,
    /// Each input at a random point inside its box.
    Inside,
}

/// One draw of perturbation factors in [-1, 1].
struct Draw<'a> {
    rng: &'a mut SeededRng,
    mode: Mode,
    ulps: f64,
    /// The surface point, for `Shrink` and `Grow`.
    p: DVec3,
}

impl Draw<'_> {
    fn t(&mut self) -> f64 {
        let u = self.rng.unit();
        if self.mode != Mode::Inside {
            if u < 0.5 {
                -1.0
            } else {
                1.0
            }
        } else {
            2.0 * u - 1.0
        }
    }

    /// A scalar moved by up to `ulps` relative ulps.
    fn scalar(&mut self, x: f64) -> f64 {
        x * (1.0 + self.t() * self.ulps * U)
    }

    fn color(&mut self, c: DVec3) -> DVec3 {
        DVec3::new(self.scalar(c.x), self.scalar(c.y), self.scalar(c.z))
    }

    /// A point or direction: each component moved by up to `ulps` ulps of the largest one
    /// (a transform mixes components, so its rounding scales with the vector's magnitude).
    fn vector(&mut self, v: DVec3) -> DVec3 {
        let m = v.abs().max_element() * self.ulps * U;
        v + DVec3::new(self.t(), self.t(), self.t()) * m
    }

    /// A light position: in `Shrink` and `Grow` mode the vector from the surface point moves
    /// towards or away from zero by the rounding of both ends; otherwise as any point.
    fn light_position(&mut self, l: DVec3) -> DVec3 {
        let r = (l.abs().max_element() + self.p.abs().max_element()) * self.ulps * U;
        let t = l - self.p;
        let moved = |c: f64| match self.mode {
            Mode::Shrink => c.signum() * (c.abs() - r).max(0.0),
            _ => c + c.signum() * r,
        };
        match self.mode {
            Mode::Shrink | Mode::Grow => self.p + DVec3::new(moved(t.x), moved(t.y), moved(t.z)),
            Mode::Corner | Mode::Inside => self.vector(l),
        }
    }

    fn attenuation(&mut self, a: &Attenuation) -> Attenuation {
        Attenuation {
            a: self.scalar(a.a),
            b: self.scalar(a.b),
            c: self.scalar(a.c),
            range: a.range.map(|r| self.scalar(r)),
        }
    }

    fn light_color(&mut self, c: &LightColor) -> LightColor {
        LightColor {
            ambient: self.color(c.ambient),
            diffuse: self.color(c.diffuse),
            specular: self.color(c.specular),
        }
    }

    fn light(&mut self, l: &Light) -> Light {
        match l {
            Light::Ambient { intensity } => Light::Ambient {
                intensity: self.color(*intensity),
            },
            Light::Point {
                position,
                color,
                attenuation,
            } => Light::Point {
                position: self.light_position(*position),
                color: self.light_color(color),
                attenuation: self.attenuation(attenuation),
            },
            Light::Spot {
                position,
                direction,
                color,
                attenuation,
                cutoff_deg,
                exponent,
            } => Light::Spot {
                position: self.light_position(*position),
                direction: crate::math::normalize_or_zero(self.vector(*direction)),
                color: self.light_color(color),
                attenuation: self.attenuation(attenuation),
                cutoff_deg: self.scalar(*cutoff_deg),
                exponent: self.scalar(*exponent),
            },
            Light::Directional { direction, color } => Light::Directional {
                direction: crate::math::normalize_or_zero(self.vector(*direction)),
                color: self.light_color(color),
            },
        }
    }

    fn material(&mut self, m: &Material) -> Material {
        Material {
            ka: self.color(m.ka),
            kd: self.color(m.kd),
            ks: self.color(m.ks),
            shininess: self.scalar(m.shininess),
            ..m.clone()
        }
    }
}

impl Classifier {
    /// A classifier moving inputs by `ulps` f32 ulps, allowed `budget` light evaluations.
    pub fn new(ulps: f64, budget: u64) -> Classifier {
        Classifier { ulps, budget }
    }

    /// The union of the f64 results over perturbed inputs of one fragment-lit point (view
    /// space), or `None` when the budget is spent. `seed` makes the draw reproducible.
    #[allow(clippy::too_many_arguments)]
    pub fn fragment_range(
        &mut self,
        lights: &[Light],
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
        seed: u64,
    ) -> Option<Shaded> {
        let cost = (SAMPLES as u64 + 1) * lights.len().max(1) as u64;
        if cost > self.budget {
            return None;
        }
        self.budget -= cost;
        let mut rng = SeededRng::new(seed);
        // The unperturbed sum, and the range f32 reaches by rounding its own results (an
        // aligned highlight whose base rounds to exactly 1), which no perturbation of the
        // inputs in f64 reaches: one pass over the lights.
        let mut out = Shaded::default();
        let mut rounding = DVec3::ZERO;
        for l in lights {
            let c = light_interval(l, m, p, n, model, eps);
            rounding += f32_rounding_error(l, m, p, n, model, c.value, self.ulps);
            out.add(&c);
        }
        let mut moved = Vec::with_capacity(lights.len());
        for s in 0..SAMPLES {
            let mode = match s {
                0 => Mode::Shrink,
                1 => Mode::Grow,
                _ if s % 2 == 0 => Mode::Corner,
                _ => Mode::Inside,
            };
            let mut d = Draw {
                rng: &mut rng,
                mode,
                ulps: self.ulps,
                p,
            };
            moved.clear();
            moved.extend(lights.iter().map(|l| d.light(l)));
            // Shrink and Grow move the light ends only, so the vectors move as stated.
            let pm = match mode {
                Mode::Shrink | Mode::Grow => p,
                Mode::Corner | Mode::Inside => d.vector(p),
            };
            let nm = crate::math::normalize_or_zero(d.vector(n));
            let mm = d.material(m);
            let c = shade_interval(&moved, &mm, pm, nm, model, eps);
            out.lo = out.lo.min(c.lo);
            out.hi = out.hi.max(c.hi);
            out.pow_err = out.pow_err.max(c.pow_err);
            out.spec_alpha = out.spec_alpha.max(c.spec_alpha);
        }
        out.lo = out.lo.min(out.value - rounding);
        out.hi = out.hi.max(out.value + rounding);
        Some(out)
    }

    /// The perturbed range of a reference pixel's value, from the inputs it was computed
    /// from; a vertex-lit pixel mixes its vertices' ranges by its (non-negative) weights.
    pub fn surface_range(
        &mut self,
        frame: &Frame,
        surface: &Surface,
        eps: f64,
        seed: u64,
    ) -> Option<Shaded> {
        match *surface {
            Surface::Background => None,
            Surface::Fragment { p, n, material } => {
                let m = frame.materials.get(material)?;
                self.fragment_range(&frame.lights, m, p, n, frame.specular, eps, seed)
            }
            Surface::Vertices {
                object,
                vertices,
                weights,
            } => {
                let o = frame.objects.get(object)?;
                let m = frame.materials.get(o.material)?;
                let mut out = Shaded::default();
                for (k, &i) in vertices.iter().enumerate() {
                    let (p, n) = vertex_inputs(frame, object, i);
                    let r = self.fragment_range(
                        &frame.lights,
                        m,
                        p,
                        n,
                        frame.specular,
                        eps,
                        seed.wrapping_add(k as u64),
                    )?;
                    let r = saturated(r);
                    let w = weights[k];
                    out.value += w * r.value;
                    out.lo += w * r.lo;
                    out.hi += w * r.hi;
                    out.pow_err += w * r.pow_err;
                    out.spec_alpha += w * r.spec_alpha;
                }
                Some(out)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Attenuation, LightColor};

    fn material() -> Material {
        Material {
            name: "m".into(),
            ka: DVec3::ZERO,
            kd: DVec3::splat(0.8),
            ks: DVec3::splat(0.5),
            shininess: 32.0,
        }
    }

    fn point(position: DVec3) -> Light {
        Light::Point {
            position,
            color: LightColor {
                ambient: DVec3::ZERO,
                diffuse: DVec3::ONE,
                specular: DVec3::ONE,
            },
            attenuation: Attenuation {
                a: 1.0,
                b: 0.0,
                c: 0.0,
                range: None,
            },
        }
    }

    /// A light 1e-5 above a surface 1000 units from the eye: f32 (ulp 6e-5 there) cannot
    /// tell above from below, so the perturbed range spans dark to lit.
    #[test]
    fn a_light_closer_than_an_ulp_is_ill_conditioned() {
        let p = DVec3::new(0.0, 0.0, -1000.0);
        let n = DVec3::Z;
        let lights = [point(p + DVec3::new(3e-6, 2e-6, 1e-5))];
        let mut c = Classifier::new(4.0, u64::MAX);
        let r = c
            .fragment_range(&lights, &material(), p, n, SpecularModel::Phong, 0.0, 1)
            .unwrap();
        assert!(r.value.x > 1e9, "{r:?}");
        assert_eq!(r.lo.x, 0.0, "{r:?}");
    }

    /// An ordinary point: the range stays within a few 1e-6 relative, far below a 1% error.
    #[test]
    fn a_well_conditioned_point_barely_moves() {
        let p = DVec3::new(0.3, -0.2, -4.0);
        let n = DVec3::new(0.1, 0.9, 0.3).normalize();
        let lights = [point(DVec3::new(1.0, 2.0, -2.0))];
        let mut c = Classifier::new(16.0, u64::MAX);
        let r = c
            .fragment_range(&lights, &material(), p, n, SpecularModel::Phong, 0.0, 1)
            .unwrap();
        let spread = (r.hi - r.lo).max_element() / r.value.max_element();
        assert!(spread > 0.0 && spread < 1e-4, "{spread}");
    }

    #[test]
    fn the_budget_is_kept() {
        let lights = vec![point(DVec3::ONE); 10];
        // Each classified pixel costs SAMPLES perturbed evaluations and one rounding range.
        let mut c = Classifier::new(4.0, (SAMPLES as u64 + 1) * 10 * 2);
        let args = (DVec3::new(0.0, 0.0, -1.0), DVec3::Z);
        for expect in [true, true, false] {
            let r = c.fragment_range(
                &lights,
                &material(),
                args.0,
                args.1,
                SpecularModel::Phong,
                0.0,
                0,
            );
            assert_eq!(r.is_some(), expect);
        }
    }
}
